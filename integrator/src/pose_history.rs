//! Where the camera was when a frame was exposed, from the robot's recent states.
//!
//! A camera driver stamps a frame with its capture time, not with a pose. The robot publishes
//! its state every control cycle; the integrator keeps a window of them and takes the camera
//! pose at a frame's exposure (its capture time less the configured camera latency):
//! - on an arm, the joints are interpolated linearly between the two states around that time,
//!   and the camera pose is their forward kinematics through the configured camera mount (the
//!   hand-eye transform);
//! - for the free-flying camera, the measured camera pose itself is interpolated (position
//!   linearly, orientation by slerp).
//!
//! At a state's own time the answer is that state's, exactly. A time before the episode's first
//! state is the first state's (the robot stood at its start before the episode began).

use nalgebra::Isometry3;
use pcag_core::arm::Kinematics;
use std::collections::VecDeque;
use wire::{ArmJoints, Pose, RobotState, ARM_JOINTS};

/// The camera at one moment: its pose and, on an arm, the joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraAt {
    /// Camera-to-world pose (optical frame).
    pub pose: Pose,
    /// The arm's joints (`valid` 0 for the free-flying camera).
    pub joints: ArmJoints,
}

/// What the history says about one moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lookup {
    /// The camera at that moment.
    At(CameraAt),
    /// No state at or after that moment has come in yet: wait for the next one.
    NotYet,
    /// The moment is older than the window (or the episode has no state yet and never will).
    Gone,
}

#[derive(Debug, Clone, Copy)]
struct Sample {
    t_ns: u64,
    pose: Pose,
    joints: Option<[f64; ARM_JOINTS]>,
}

/// The states of the current episode, newest last, at most `capacity` of them.
#[derive(Debug, Clone)]
pub struct PoseHistory {
    samples: VecDeque<Sample>,
    capacity: usize,
    episode: u32,
    kinematics: Option<Kinematics>,
}

impl PoseHistory {
    /// An empty history of at most `capacity` states; `kinematics` is the arm with the camera
    /// mount as its tool (`None` for the free-flying camera).
    pub fn new(capacity: usize, kinematics: Option<Kinematics>) -> Self {
        Self {
            samples: VecDeque::with_capacity(capacity),
            capacity: capacity.max(2),
            episode: 0,
            kinematics,
        }
    }

    /// Takes in one state: a state of a newer episode starts the history over; one of an older
    /// episode, or not newer than the newest, is ignored (a re-sent state). Returns whether it
    /// was taken.
    pub fn push(&mut self, state: &RobotState) -> bool {
        let episode = state.header.episode;
        if episode < self.episode {
            return false;
        }
        if episode > self.episode {
            self.episode = episode;
            self.samples.clear();
        }
        let t_ns = state.header.world_time_ns;
        if self.samples.back().is_some_and(|s| s.t_ns >= t_ns) {
            return false;
        }
        if self.samples.len() == self.capacity {
            self.samples.pop_front();
        }
        let joints = match (&self.kinematics, state.joints.valid) {
            (Some(_), 1) => Some(state.joints.q),
            _ => None,
        };
        self.samples.push_back(Sample {
            t_ns,
            pose: state.camera_pose,
            joints,
        });
        true
    }

    /// The episode of the states held.
    pub fn episode(&self) -> u32 {
        self.episode
    }

    /// Time of the newest state, if any.
    pub fn newest_ns(&self) -> Option<u64> {
        self.samples.back().map(|s| s.t_ns)
    }

    /// The camera at world time `t_ns` of `episode`.
    pub fn camera_at(&self, episode: u32, t_ns: u64) -> Lookup {
        if episode > self.episode {
            return Lookup::NotYet;
        }
        if episode < self.episode {
            return Lookup::Gone;
        }
        let (Some(first), Some(last)) = (self.samples.front(), self.samples.back()) else {
            return Lookup::NotYet;
        };
        if t_ns > last.t_ns {
            return Lookup::NotYet;
        }
        if t_ns <= first.t_ns {
            // Before the window: only the episode's start (time 0) stands for earlier times.
            return if t_ns == first.t_ns || first.t_ns == 0 {
                Lookup::At(self.exactly(first))
            } else {
                Lookup::Gone
            };
        }
        // The first state after t: samples are in time order.
        let after = self.samples.partition_point(|s| s.t_ns < t_ns);
        let b = &self.samples[after];
        if b.t_ns == t_ns {
            return Lookup::At(self.exactly(b));
        }
        let a = &self.samples[after - 1];
        let s = (t_ns - a.t_ns) as f64 / (b.t_ns - a.t_ns) as f64;
        Lookup::At(self.between(a, b, s))
    }

    fn exactly(&self, sample: &Sample) -> CameraAt {
        match (&self.kinematics, sample.joints) {
            (Some(kin), Some(q)) => arm_camera(kin, q),
            _ => CameraAt {
                pose: sample.pose,
                joints: ArmJoints::default(),
            },
        }
    }

    fn between(&self, a: &Sample, b: &Sample, s: f64) -> CameraAt {
        match (&self.kinematics, a.joints, b.joints) {
            (Some(kin), Some(qa), Some(qb)) => {
                arm_camera(kin, core::array::from_fn(|i| qa[i] + s * (qb[i] - qa[i])))
            }
            _ => CameraAt {
                pose: Pose::from_isometry(&interpolate(
                    &a.pose.to_isometry(),
                    &b.pose.to_isometry(),
                    s,
                )),
                joints: ArmJoints::default(),
            },
        }
    }
}

fn arm_camera(kin: &Kinematics, q: [f64; ARM_JOINTS]) -> CameraAt {
    CameraAt {
        pose: Pose::from_isometry(&kin.tool_pose(&q)),
        joints: ArmJoints {
            valid: 1,
            reserved: 0,
            q,
        },
    }
}

/// The pose a fraction `s` of the way from `a` to `b`: position linearly, orientation by slerp
/// (the shorter way; `a`'s when the two are opposite).
fn interpolate(a: &Isometry3<f64>, b: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    let translation = a.translation.vector.lerp(&b.translation.vector, s);
    let rotation = a
        .rotation
        .try_slerp(&b.rotation, s, 1e-12)
        .unwrap_or(a.rotation);
    Isometry3::from_parts(translation.into(), rotation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    use pcag_core::arm::panda::{camera_in_flange, PANDA_READY};

    fn arm() -> Kinematics {
        Kinematics::new(Isometry3::identity(), camera_in_flange())
    }

    fn arm_state(episode: u32, t_ns: u64, q: [f64; ARM_JOINTS]) -> RobotState {
        let mut s = RobotState::default();
        s.header.episode = episode;
        s.header.world_time_ns = t_ns;
        s.joints.valid = 1;
        s.joints.q = q;
        s.camera_pose = Pose::from_isometry(&arm().tool_pose(&q));
        s
    }

    fn moved(q: [f64; ARM_JOINTS], by: f64) -> [f64; ARM_JOINTS] {
        core::array::from_fn(|i| q[i] + by * (i as f64 + 1.0) * 0.01)
    }

    #[test]
    fn at_a_state_time_the_pose_is_that_states_forward_kinematics_exactly() {
        let mut h = PoseHistory::new(8, Some(arm()));
        let (q0, q1) = (PANDA_READY, moved(PANDA_READY, 1.0));
        h.push(&arm_state(1, 0, q0));
        h.push(&arm_state(1, 2_000_000, q1));
        let Lookup::At(at) = h.camera_at(1, 2_000_000) else {
            panic!("covered")
        };
        assert_eq!(at.pose, Pose::from_isometry(&arm().tool_pose(&q1)));
        assert_eq!(at.joints.q, q1);
    }

    #[test]
    fn between_two_states_the_joints_are_interpolated() {
        let mut h = PoseHistory::new(8, Some(arm()));
        let (q0, q1) = (PANDA_READY, moved(PANDA_READY, 1.0));
        h.push(&arm_state(1, 1_000_000, q0));
        h.push(&arm_state(1, 3_000_000, q1));
        let Lookup::At(at) = h.camera_at(1, 1_500_000) else {
            panic!("covered")
        };
        for i in 0..ARM_JOINTS {
            let expected = q0[i] + 0.25 * (q1[i] - q0[i]);
            assert!((at.joints.q[i] - expected).abs() < 1e-15);
        }
        let expected = arm().tool_pose(&at.joints.q);
        assert!(
            (at.pose.to_isometry().translation.vector - expected.translation.vector).norm() < 1e-12
        );
    }

    #[test]
    fn a_time_after_the_newest_state_waits_and_one_before_the_window_is_gone() {
        let mut h = PoseHistory::new(3, Some(arm()));
        assert_eq!(h.camera_at(1, 0), Lookup::NotYet, "no state yet");
        for k in 0..5u64 {
            h.push(&arm_state(
                1,
                1_000_000 + k * 1_000_000,
                moved(PANDA_READY, k as f64),
            ));
        }
        // The window holds 3, 4, 5 ms.
        assert_eq!(h.camera_at(1, 5_500_000), Lookup::NotYet);
        assert_eq!(h.camera_at(1, 2_500_000), Lookup::Gone);
        assert!(matches!(h.camera_at(1, 3_000_000), Lookup::At(_)));
        assert_eq!(h.camera_at(0, 3_000_000), Lookup::Gone, "an older episode");
        assert_eq!(h.camera_at(2, 0), Lookup::NotYet, "a newer episode");
    }

    #[test]
    fn before_the_episodes_first_state_the_robot_stood_at_its_start() {
        let mut h = PoseHistory::new(8, Some(arm()));
        h.push(&arm_state(4, 0, PANDA_READY));
        let Lookup::At(at) = h.camera_at(4, 0) else {
            panic!("covered")
        };
        assert_eq!(at.joints.q, PANDA_READY);
    }

    #[test]
    fn a_new_episode_starts_over_and_stale_or_repeated_states_are_ignored() {
        let mut h = PoseHistory::new(8, Some(arm()));
        assert!(h.push(&arm_state(1, 0, PANDA_READY)));
        assert!(h.push(&arm_state(1, 2_000_000, PANDA_READY)));
        assert!(!h.push(&arm_state(1, 2_000_000, PANDA_READY)), "re-sent");
        assert!(h.push(&arm_state(2, 0, moved(PANDA_READY, 2.0))));
        assert!(
            !h.push(&arm_state(1, 4_000_000, PANDA_READY)),
            "older episode"
        );
        assert_eq!(h.newest_ns(), Some(0));
        assert_eq!(h.episode(), 2);
    }

    #[test]
    fn the_free_flying_camera_interpolates_its_measured_pose() {
        let mut h = PoseHistory::new(8, None);
        let a = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.5), UnitQuaternion::identity());
        let b = Isometry3::from_parts(
            Translation3::new(0.1, 0.0, 0.5),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.2),
        );
        for (t, p) in [(0u64, a), (10_000_000, b)] {
            let mut s = RobotState::default();
            s.header.episode = 1;
            s.header.world_time_ns = t;
            s.camera_pose = Pose::from_isometry(&p);
            h.push(&s);
        }
        let Lookup::At(at) = h.camera_at(1, 5_000_000) else {
            panic!("covered")
        };
        let p = at.pose.to_isometry();
        assert!((p.translation.x - 0.05).abs() < 1e-12);
        assert!((p.rotation.angle() - 0.1).abs() < 1e-9);
        assert_eq!(at.joints.valid, 0);
        let Lookup::At(exact) = h.camera_at(1, 10_000_000) else {
            panic!("covered")
        };
        assert_eq!(
            exact.pose,
            Pose::from_isometry(&b),
            "a state's own pose, unchanged"
        );
    }
}
