//! Grasp execution: the controller's own motion once a grasp is good enough.
//!
//! Stages: the transfer to the pre-grasp pose `PRE_GRASP_M` back along the approach, a linear
//! approach to the grasp pose, close (a gripper command) and wait for the fingers, lift 10 cm,
//! hold, executed. The hand pose is servoed (speed proportional to the error up to the speed
//! limit, so that it arrives in bounded time rather than exponentially), and the hand's twist is
//! turned into the camera's twist of the rigid eye-in-hand mount. The transfer follows the path
//! the grasper checked ([`pcag_core::hand::transfer_pose`]): straight from where the hand was
//! when the execution began, turning in proportion to the way covered. The sim's physics
//! decides the outcome.

use nalgebra::{Isometry3, Translation3, Vector3};
use pcag_core::hand::{transfer_pose, LIFT_M, PRE_GRASP_M};
use wire::{ControllerMemory, ControllerPhase, Pose};

/// Time given to the fingers to close and settle, s.
pub const CLOSE_WAIT_S: f64 = 1.0;
/// Time held at the top before the grasp counts as executed, s.
pub const HOLD_S: f64 = 0.5;
/// Position gain of the hand servo, 1/s.
pub const POSITION_GAIN: f64 = 5.0;
/// Orientation gain of the hand servo, 1/s.
pub const ORIENTATION_GAIN: f64 = 3.0;
/// A pose counts as reached within this distance, m …
pub const REACHED_M: f64 = 0.001;
/// … and this angle, rad.
pub const REACHED_RAD: f64 = 0.02;
/// A stage that has not reached its pose after this long moves on anyway, s.
pub const STAGE_TIMEOUT_S: f64 = 10.0;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    PreGrasp,
    Approach,
    Close,
    Lift,
    Hold,
    Executed,
}

/// The stages in order (their index + 1 is [`ControllerMemory::execution_stage`]).
const STAGES: [Stage; 6] = [
    Stage::PreGrasp,
    Stage::Approach,
    Stage::Close,
    Stage::Lift,
    Stage::Hold,
    Stage::Executed,
];

/// One grasp being executed.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspExecution {
    grasp: Isometry3<f64>,
    stage: Stage,
    stage_start_s: Option<f64>,
    /// The hand pose the transfer started from.
    transfer_start: Option<Isometry3<f64>>,
}

/// What the execution asks for in one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecutionStep {
    /// Camera linear velocity, world, m/s (before the controller's limits).
    pub linear: Vector3<f64>,
    /// Angular velocity, world, rad/s.
    pub angular: Vector3<f64>,
    /// Phase to report.
    pub phase: ControllerPhase,
    /// Send the close command now.
    pub close: bool,
}

impl GraspExecution {
    /// Starts executing the grasp at `grasp` (grasp frame in the world).
    pub fn new(grasp: Isometry3<f64>) -> Self {
        Self {
            grasp,
            stage: Stage::PreGrasp,
            stage_start_s: None,
            transfer_start: None,
        }
    }

    fn goal(&self) -> Isometry3<f64> {
        let approach = self.grasp.rotation * Vector3::z();
        match self.stage {
            Stage::PreGrasp => Translation3::from(-approach * PRE_GRASP_M) * self.grasp,
            Stage::Approach | Stage::Close => self.grasp,
            Stage::Lift | Stage::Hold | Stage::Executed => {
                Translation3::new(0.0, 0.0, LIFT_M) * self.grasp
            }
        }
    }

    /// Writes the execution into the controller's memory (bit-exact poses).
    pub fn remember(&self, m: &mut ControllerMemory) {
        m.execution_stage = STAGES
            .iter()
            .position(|s| *s == self.stage)
            .map_or(0, |i| i as u32 + 1);
        m.execution_grasp = Pose::from_isometry(&self.grasp);
        m.has_stage_start = u32::from(self.stage_start_s.is_some());
        m.stage_start_s = self.stage_start_s.unwrap_or(0.0);
        m.has_transfer_start = u32::from(self.transfer_start.is_some());
        m.transfer_start = self
            .transfer_start
            .map_or(Pose::IDENTITY, |p| Pose::from_isometry(&p));
    }

    /// The execution a memory holds, if any.
    pub fn recall(m: &ControllerMemory) -> Option<Self> {
        let stage = *STAGES.get((m.execution_stage as usize).checked_sub(1)?)?;
        Some(Self {
            grasp: m.execution_grasp.to_isometry_exact(),
            stage,
            stage_start_s: (m.has_stage_start != 0).then_some(m.stage_start_s),
            transfer_start: (m.has_transfer_start != 0)
                .then(|| m.transfer_start.to_isometry_exact()),
        })
    }

    fn next(&mut self, stage: Stage) {
        self.stage = stage;
        self.stage_start_s = None;
    }

    /// The step for the hand at `hand` and the camera at `camera`, at world time `t` (s), with
    /// speed limit `max_speed` (m/s), and `transfer_speed` on the transfer into the pre-grasp
    /// pose.
    pub fn step(
        &mut self,
        hand: &Isometry3<f64>,
        camera: &Isometry3<f64>,
        t: f64,
        max_speed: f64,
        transfer_speed: f64,
    ) -> ExecutionStep {
        let start = *self.stage_start_s.get_or_insert(t);
        let elapsed = t - start;
        let goal = self.goal();
        let error = goal.translation.vector - hand.translation.vector;
        let turn = (goal.rotation * hand.rotation.inverse()).scaled_axis();
        let reached = error.norm() < REACHED_M && turn.norm() < REACHED_RAD;
        // On the transfer, the orientation follows the path's: the fraction of the way covered,
        // with the path's turn rate fed forward at the speed commanded below.
        let (path_turn, path_rate) = if self.stage == Stage::PreGrasp {
            let start = *self.transfer_start.get_or_insert(*hand);
            let length = (goal.translation.vector - start.translation.vector).norm();
            let s = if length > REACHED_M {
                (1.0 - error.norm() / length).clamp(0.0, 1.0)
            } else {
                1.0
            };
            let on_path = transfer_pose(&start, &goal, s).rotation;
            let whole = (goal.rotation * start.rotation.inverse()).scaled_axis();
            let rate = if s < 1.0 {
                whole / length
            } else {
                Vector3::zeros()
            };
            ((on_path * hand.rotation.inverse()).scaled_axis(), rate)
        } else {
            (turn, Vector3::zeros())
        };
        let timed_out = elapsed > STAGE_TIMEOUT_S;
        let mut close = false;
        match self.stage {
            Stage::PreGrasp if reached || timed_out => self.next(Stage::Approach),
            Stage::Approach if reached || timed_out => {
                self.next(Stage::Close);
                close = true;
            }
            Stage::Close if elapsed >= CLOSE_WAIT_S => self.next(Stage::Lift),
            Stage::Lift if reached || timed_out => self.next(Stage::Hold),
            Stage::Hold if elapsed >= HOLD_S => self.next(Stage::Executed),
            _ => {}
        }
        let still = matches!(self.stage, Stage::Close | Stage::Executed) || close;
        let (v_hand, w) = if still {
            (Vector3::zeros(), Vector3::zeros())
        } else {
            let n = error.norm();
            let limit = if self.stage == Stage::PreGrasp {
                transfer_speed
            } else {
                max_speed
            };
            let speed = (POSITION_GAIN * n).min(limit);
            let v = if n > 0.0 { error * (speed / n) } else { error };
            (v, path_turn * ORIENTATION_GAIN + path_rate * speed)
        };
        // The camera and the hand are one rigid body: v_hand = v_camera + ω × (p_hand − p_camera).
        let lever = hand.translation.vector - camera.translation.vector;
        let phase = match self.stage {
            Stage::PreGrasp => ControllerPhase::PreGrasp,
            Stage::Approach => ControllerPhase::Approach,
            Stage::Close => ControllerPhase::Close,
            Stage::Lift | Stage::Hold => ControllerPhase::Lift,
            Stage::Executed => ControllerPhase::Executed,
        };
        ExecutionStep {
            linear: v_hand - w.cross(&lever),
            angular: w,
            phase,
            close,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    /// The eye-in-hand mount: the hand's grasp frame in the camera frame.
    fn mount() -> Isometry3<f64> {
        Translation3::from(Vector3::from(pcag_core::hand::HAND_IN_CAMERA)).into()
    }

    /// A top-down grasp 7 cm above the table (approach −z).
    fn top_down_grasp() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.1, 0.0, 0.07),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        )
    }

    /// A kinematic hand on a camera with the sim's mount, following the steps exactly.
    #[test]
    fn the_stages_follow_each_other_and_the_hand_reaches_each_pose() {
        let (mount, grasp) = (mount(), top_down_grasp());
        let mut camera = Translation3::new(0.0, -0.2, 0.4) * grasp * mount.inverse();
        let mut ex = GraspExecution::new(grasp);
        let dt = 0.002;
        let mut phases = Vec::new();
        let mut closes = 0;
        let mut at_close = None;
        for i in 0..20_000 {
            let hand = camera * mount;
            let s = ex.step(&hand, &camera, i as f64 * dt, 0.05, 0.05);
            if s.close {
                closes += 1;
                at_close = Some(hand);
            }
            if phases.last() != Some(&s.phase) {
                phases.push(s.phase);
            }
            if s.phase == ControllerPhase::Executed {
                break;
            }
            assert!(
                s.linear.norm() < 0.05 + 0.05 * 0.25,
                "camera speed {}",
                s.linear.norm()
            );
            camera.translation.vector += s.linear * dt;
            camera.rotation = UnitQuaternion::from_scaled_axis(s.angular * dt) * camera.rotation;
        }
        use ControllerPhase::*;
        assert_eq!(phases, [PreGrasp, Approach, Close, Lift, Executed]);
        assert_eq!(closes, 1);
        let h = at_close.unwrap();
        assert!((h.translation.vector - grasp.translation.vector).norm() < 0.0015);
        let top = (camera * mount).translation.vector;
        assert!((top - grasp.translation.vector - Vector3::new(0.0, 0.0, LIFT_M)).norm() < 0.002);
    }

    /// At the arm's pace the transfer takes a fraction of the time, and only the transfer: the
    /// approach and the lift keep the careful speed.
    #[test]
    fn a_faster_transfer_shortens_the_transfer_alone() {
        let (mount, grasp) = (mount(), top_down_grasp());
        let time_in = |transfer: f64| {
            let mut camera = Translation3::new(0.0, -0.2, 0.4) * grasp * mount.inverse();
            let mut ex = GraspExecution::new(grasp);
            let dt = 0.002;
            let mut steps = std::collections::HashMap::new();
            for i in 0..20_000 {
                let hand = camera * mount;
                let s = ex.step(&hand, &camera, i as f64 * dt, 0.05, transfer);
                *steps.entry(s.phase as u32).or_insert(0u32) += 1;
                if s.phase == ControllerPhase::Executed {
                    break;
                }
                let limit = if s.phase == ControllerPhase::PreGrasp {
                    transfer
                } else {
                    0.05
                };
                assert!(s.linear.norm() < limit * 1.25 + 1e-9, "{:?}", s.phase);
                camera.translation.vector += s.linear * dt;
                camera.rotation =
                    UnitQuaternion::from_scaled_axis(s.angular * dt) * camera.rotation;
            }
            let of = |p: ControllerPhase| *steps.get(&(p as u32)).unwrap_or(&0) as f64 * dt;
            (of(ControllerPhase::PreGrasp), of(ControllerPhase::Approach))
        };
        let (slow_transfer, slow_approach) = time_in(0.05);
        let (fast_transfer, fast_approach) = time_in(0.25);
        assert!(
            fast_transfer < 0.4 * slow_transfer,
            "{fast_transfer} vs {slow_transfer}"
        );
        assert!(
            (fast_approach - slow_approach).abs() < 0.05,
            "{fast_approach} vs {slow_approach}"
        );
    }

    /// The transfer keeps to the path the grasper checks: on the segment, turned in proportion.
    #[test]
    fn the_transfer_follows_the_checked_path_while_it_turns() {
        // At the careful speed and at the arm's pace.
        for transfer in [0.05, 0.25] {
            transfer_keeps_to_the_path(transfer);
        }
    }

    fn transfer_keeps_to_the_path(transfer: f64) {
        let (mount, grasp) = (mount(), top_down_grasp());
        let start = Isometry3::from_parts(
            Translation3::new(0.25, -0.15, 0.35),
            UnitQuaternion::from_euler_angles(0.6, 0.4, 0.3) * grasp.rotation,
        );
        let pre = Translation3::from(-(grasp.rotation * Vector3::z()) * PRE_GRASP_M) * grasp;
        let mut camera = start * mount.inverse();
        let mut ex = GraspExecution::new(grasp);
        let dt = 0.002;
        let (mut worst_off, mut worst_turn) = (0.0f64, 0.0f64);
        for i in 0..20_000 {
            let hand = camera * mount;
            let s = ex.step(&hand, &camera, i as f64 * dt, 0.05, transfer);
            if s.phase != ControllerPhase::PreGrasp {
                break;
            }
            let d = pre.translation.vector - start.translation.vector;
            let f = ((hand.translation.vector - start.translation.vector).dot(&d)
                / d.norm_squared())
            .clamp(0.0, 1.0);
            let on_path = transfer_pose(&start, &pre, f);
            worst_off =
                worst_off.max((hand.translation.vector - on_path.translation.vector).norm());
            worst_turn = worst_turn.max(hand.rotation.angle_to(&on_path.rotation));
            camera.translation.vector += s.linear * dt;
            camera.rotation = UnitQuaternion::from_scaled_axis(s.angular * dt) * camera.rotation;
        }
        assert!(start.rotation.angle_to(&pre.rotation) > 0.5, "a real turn");
        assert!(
            worst_off < 0.001,
            "{transfer} m/s: off the segment by {worst_off} m"
        );
        assert!(
            worst_turn < 0.03,
            "{transfer} m/s: off the path's orientation by {worst_turn} rad"
        );
    }
}
