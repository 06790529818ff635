//! Where the sim's camera really is when it exposes an image, as opposed to where the robot
//! says it is.
//!
//! Two errors a real setup has and its software does not see can be switched on:
//! - a **camera latency**: each image is exposed `[sim] camera_latency_s` before the capture
//!   time it is stamped with (rounded to control periods), so it shows the scene from where the
//!   camera was then;
//! - a **mount error**: the camera sits off the configured hand-eye transform by
//!   `[sim] camera_mount_error_mm` and `camera_mount_error_deg`, in its optical frame.
//!
//! The robot's states keep reporting the nominal camera pose; the integrator has to compensate
//! the latency (`[integrator] camera_latency_s`) and cannot see the mount error.

use config::SimConfig;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// The camera's past nominal poses, one per control step, and its mount error.
#[derive(Debug, Clone)]
pub struct CameraTruth {
    latency_steps: usize,
    mount_error: Isometry3<f64>,
    /// Nominal poses, newest last; the newest is the pose now.
    past: VecDeque<Isometry3<f64>>,
}

impl CameraTruth {
    /// A camera now at the nominal pose `start`, with the errors of `[sim]` for a control period
    /// of `control_period_s`.
    pub fn new(config: &SimConfig, control_period_s: f64, start: Isometry3<f64>) -> Self {
        let latency_steps = (config.camera_latency_s / control_period_s).round() as usize;
        let mut past = VecDeque::with_capacity(latency_steps + 1);
        past.push_back(start);
        Self {
            latency_steps,
            mount_error: mount_error(config),
            past,
        }
    }

    /// The nominal pose after one more control step.
    pub fn stepped(&mut self, nominal: Isometry3<f64>) {
        if self.past.len() > self.latency_steps {
            self.past.pop_front();
        }
        self.past.push_back(nominal);
    }

    /// The camera is at the nominal pose `pose` and always was (the latency's history starts
    /// over there).
    pub fn restart(&mut self, pose: Isometry3<f64>) {
        self.past.clear();
        self.past.push_back(pose);
    }

    /// Where the camera really is for an image stamped now: the nominal pose the latency ago
    /// (the start pose, where the robot stood before the episode, if that is earlier), moved by
    /// the mount error.
    pub fn exposure(&self) -> Isometry3<f64> {
        let then = self.past.front().expect("the start pose is never dropped");
        then * self.mount_error
    }
}

/// The mount error as a transform from the true camera frame to the nominal one.
fn mount_error(config: &SimConfig) -> Isometry3<f64> {
    let [x, y, z] = config.camera_mount_error_mm.map(|v| v * 1e-3);
    let [rx, ry, rz] = config.camera_mount_error_deg.map(f64::to_radians);
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rz)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), ry)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), rx);
    Isometry3::from_parts(Translation3::new(x, y, z), rotation)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at_x(x: f64) -> Isometry3<f64> {
        Isometry3::translation(x, 0.0, 0.5)
    }

    #[test]
    fn without_errors_the_camera_is_where_the_robot_says() {
        let mut t = CameraTruth::new(&SimConfig::default(), 0.002, at_x(0.0));
        t.stepped(at_x(0.1));
        assert_eq!(t.exposure(), at_x(0.1));
    }

    #[test]
    fn a_latency_shows_the_pose_that_many_control_periods_ago() {
        let config = SimConfig {
            camera_latency_s: 0.006,
            ..SimConfig::default()
        };
        let mut t = CameraTruth::new(&config, 0.002, at_x(0.0));
        // Before three steps have passed, the camera stood at its start.
        t.stepped(at_x(1.0));
        t.stepped(at_x(2.0));
        assert_eq!(t.exposure(), at_x(0.0));
        for k in 3..10 {
            t.stepped(at_x(k as f64));
            assert_eq!(t.exposure(), at_x(k as f64 - 3.0));
        }
    }

    #[test]
    fn a_mount_error_moves_the_camera_in_its_own_frame() {
        let config = SimConfig {
            camera_mount_error_mm: [2.0, 0.0, 0.0],
            camera_mount_error_deg: [0.0, 0.0, 90.0],
            ..SimConfig::default()
        };
        // The nominal camera turned by 90° about world z: its optical x is the world's y.
        let nominal = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.5),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let t = CameraTruth::new(&config, 0.002, nominal);
        let e = t.exposure();
        assert!((e.translation.vector - Vector3::new(0.0, 0.002, 0.5)).norm() < 1e-12);
        assert!(
            (e.rotation.angle_to(&nominal.rotation) - std::f64::consts::FRAC_PI_2).abs() < 1e-12
        );
    }
}
