//! A free-flying eye-in-hand camera: the camera follows Cartesian velocity commands within the
//! arm's speed and acceleration limits (a stand-in for a Panda under Cartesian velocity control).
//!
//! The hand frame is rigidly attached to the camera: same orientation (hand z = optical axis =
//! approach), the hand origin (between the finger pads) 0.05 m along camera +y and 0.1 m along
//! camera +z, so that the camera looks past the fingers at what the hand approaches.

use config::SimConfig;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use pcag_core::geometry::clamp_norm;

pub use pcag_core::hand::HAND_IN_CAMERA;

/// Arm limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmLimits {
    /// m/s.
    pub max_linear_speed: f64,
    /// rad/s.
    pub max_angular_speed: f64,
    /// m/s².
    pub max_linear_accel: f64,
    /// rad/s².
    pub max_angular_accel: f64,
}

impl ArmLimits {
    /// From the sim configuration.
    pub fn from_config(c: &SimConfig) -> Self {
        Self {
            max_linear_speed: c.arm_max_linear_speed_m_s,
            max_angular_speed: c.arm_max_angular_speed_rad_s,
            max_linear_accel: c.arm_max_linear_accel_m_s2,
            max_angular_accel: c.arm_max_angular_accel_rad_s2,
        }
    }
}

/// The arm's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    /// Camera-to-world pose (optical frame).
    pub camera_pose: Isometry3<f64>,
    /// Current linear velocity, world, m/s.
    pub linear: Vector3<f64>,
    /// Current angular velocity, world, rad/s.
    pub angular: Vector3<f64>,
    /// Limits.
    pub limits: ArmLimits,
    /// Commands that had to be limited.
    pub clamps: u64,
}

impl Arm {
    /// An arm at rest at `camera_pose`.
    pub fn new(camera_pose: Isometry3<f64>, limits: ArmLimits) -> Self {
        Self {
            camera_pose,
            linear: Vector3::zeros(),
            angular: Vector3::zeros(),
            limits,
            clamps: 0,
        }
    }

    /// The hand pose (grasp frame) implied by the camera pose.
    pub fn hand_pose(&self) -> Isometry3<f64> {
        pcag_core::hand::hand_of_camera(&self.camera_pose)
    }

    /// Advances by `dt` towards the commanded twist (world frame), within the limits; returns
    /// the distance the camera moved. Non-finite commands must be filtered by the caller.
    pub fn step(&mut self, linear_cmd: Vector3<f64>, angular_cmd: Vector3<f64>, dt: f64) -> f64 {
        let l = &self.limits;
        let (lin, c1) = clamp_norm(linear_cmd, l.max_linear_speed);
        let (ang, c2) = clamp_norm(angular_cmd, l.max_angular_speed);
        let (dl, c3) = clamp_norm(lin - self.linear, l.max_linear_accel * dt);
        let (da, c4) = clamp_norm(ang - self.angular, l.max_angular_accel * dt);
        if c1 || c2 || c3 || c4 {
            self.clamps += 1;
        }
        self.linear += dl;
        self.angular += da;
        let delta = self.linear * dt;
        self.camera_pose.translation.vector += delta;
        let rot = UnitQuaternion::from_scaled_axis(self.angular * dt);
        self.camera_pose.rotation = rot * self.camera_pose.rotation;
        self.camera_pose.rotation.renormalize();
        delta.norm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> ArmLimits {
        ArmLimits {
            max_linear_speed: 0.5,
            max_angular_speed: 1.0,
            max_linear_accel: 1.0,
            max_angular_accel: 10.0,
        }
    }

    #[test]
    fn acceleration_and_speed_are_limited() {
        let mut arm = Arm::new(Isometry3::identity(), limits());
        arm.step(Vector3::new(10.0, 0.0, 0.0), Vector3::zeros(), 0.01);
        assert!((arm.linear.x - 0.01).abs() < 1e-12, "one step of 1 m/s²");
        for _ in 0..1000 {
            arm.step(Vector3::new(10.0, 0.0, 0.0), Vector3::zeros(), 0.01);
        }
        assert!((arm.linear.norm() - 0.5).abs() < 1e-12);
        assert!(arm.clamps > 0);
    }

    #[test]
    fn rotation_follows_the_angular_velocity() {
        let mut arm = Arm::new(
            Isometry3::identity(),
            ArmLimits {
                max_angular_accel: 1e9,
                ..limits()
            },
        );
        for _ in 0..100 {
            arm.step(Vector3::zeros(), Vector3::new(0.0, 0.0, 0.5), 0.01);
        }
        assert!((arm.camera_pose.rotation.angle() - 0.5).abs() < 1e-9);
    }
}
