use super::{Header, Rejections, ZeroValid};
use crate::Pose;
use iceoryx2::prelude::ZeroCopySend;

/// `RobotState::policy_seq` in real-time mode: every plan may be used as soon as it arrives.
pub const POLICY_SEQ_ANY: u64 = u64::MAX;

/// The robot's state at one control step, published by the sim (or an arm driver).
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pcag.RobotState.v1")]
#[repr(C)]
pub struct RobotState {
    /// Episode, state sequence (one per control step), world time.
    pub header: Header,
    /// Camera-to-world transform (optical frame).
    pub camera_pose: Pose,
    /// Hand (grasp frame: z approach, y closing, origin between the pads) to world.
    pub hand_pose: Pose,
    /// Measured camera twist in the world frame: linear (m/s) then angular (rad/s).
    pub twist: [f64; 6],
    /// Current finger opening, metres.
    pub gripper_opening: f64,
    /// Lockstep: plans computed from frames with sequence ≤ this may be used now.
    /// [`POLICY_SEQ_ANY`] in real-time mode.
    pub policy_seq: u64,
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for RobotState {}

wire_enum! {
    /// What the controller is doing; carried in every [`TwistCmd`].
    pub enum ControllerPhase {
        /// No episode yet, or waiting for the first plan.
        Idle = 0 => "idle",
        /// Moving the camera towards the next-best view.
        Explore = 1 => "explore",
        /// Decelerating to zero because inputs are stale.
        SafetyStop = 2 => "safety_stop",
        /// Moving to the pre-grasp pose.
        PreGrasp = 3 => "pre_grasp",
        /// Linear approach along the grasp axis.
        Approach = 4 => "approach",
        /// Closing the fingers.
        Close = 5 => "close",
        /// Lifting the object.
        Lift = 6 => "lift",
        /// Exploration ended without a grasp (maximum views): the episode is aborted.
        Aborted = 7 => "aborted",
        /// The grasp was executed; the sim decides the outcome.
        Executed = 8 => "executed",
    }
}

impl ControllerPhase {
    /// True for the phases of a grasp execution (pre-grasp to executed).
    pub fn is_execution(self) -> bool {
        use ControllerPhase::*;
        matches!(self, PreGrasp | Approach | Close | Lift | Executed)
    }
}

/// The grasp the controller decided to execute, as the grasper planned it. The controller
/// carries it in every command from the decision on, so that the sim records it in the
/// episode's result whatever happens next (a collision on the approach included).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct PlannedGrasp {
    /// 1 once a grasp was decided in this episode.
    pub decided: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// Sequence of the depth frame whose map the plan was computed from.
    pub map_frame_seq: u64,
    /// Grasp frame in the world (z approach, y closing, origin between the finger pads).
    pub pose: Pose,
    /// Planned opening of the fingers, metres.
    pub width: f64,
    /// The grasper's probability P for it.
    pub probability: f64,
}

/// A Cartesian velocity command for the camera, one per control step.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pcag.TwistCmd.v2")]
#[repr(C)]
pub struct TwistCmd {
    /// Episode, command sequence, world time of the state it answers.
    pub header: Header,
    /// Sequence of the [`RobotState`] this command answers (lockstep matches on it).
    pub reply_to_seq: u64,
    /// Linear velocity of the camera origin in the world frame, m/s.
    pub linear: [f64; 3],
    /// Angular velocity in the world frame, rad/s.
    pub angular: [f64; 3],
    /// [`ControllerPhase`] as u32.
    pub phase: u32,
    /// Views (released view plans) before the grasp decision; all of them without one.
    pub views: u32,
    /// View plans released after the grasp decision, while the grasp was being executed.
    pub execution_views: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// Best grasp probability seen so far in this episode.
    pub best_grasp_probability: f64,
    /// The grasp being executed (`decided` = 0 before the decision).
    pub planned_grasp: PlannedGrasp,
    /// The controller's counters for this episode.
    pub rejections: Rejections,
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for TwistCmd {}

impl TwistCmd {
    /// True when every velocity component is finite.
    pub fn is_finite(&self) -> bool {
        self.linear
            .iter()
            .chain(&self.angular)
            .all(|v| v.is_finite())
    }
}

wire_enum! {
    /// What the gripper should do.
    pub enum GripperAction {
        /// Open to `width`.
        Open = 0 => "open",
        /// Close until contact, then squeeze with `force`.
        Close = 1 => "close",
    }
}

/// A gripper command from the controller.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pcag.GripperCmd.v1")]
#[repr(C)]
pub struct GripperCmd {
    /// Episode, command sequence, world time.
    pub header: Header,
    /// [`GripperAction`] as u32.
    pub action: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// Target opening for `Open`, metres.
    pub width: f64,
    /// Squeezing force per finger for `Close`, newtons.
    pub force: f64,
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for GripperCmd {}
