use super::{Header, RejectKind, Rejections, ZeroValid};
use crate::Pose;
use iceoryx2::prelude::ZeroCopySend;

/// `RobotState::policy_seq` in real-time mode: every plan may be used as soon as it arrives.
pub const POLICY_SEQ_ANY: u64 = u64::MAX;

/// The robot's state at one control step, published by the sim (or an arm driver).
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pcag.RobotState.v4")]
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
    /// The controller's memory as of its reply to the previous state (echoed by the sim), from
    /// which a restarted controller resumes; `valid` 0 before the first reply of the episode.
    pub controller_memory: ControllerMemory,
    /// The arm's joints (`valid` 0 for the free-flying camera).
    pub joints: JointState,
    /// Sequence of the newest depth frame sent: a plan computed from a later frame cannot
    /// exist, and is rejected.
    pub newest_frame_seq: u64,
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for RobotState {}

/// Number of arm joints a message carries.
pub const ARM_JOINTS: usize = 7;

/// The arm's joint state at the start of one robot cycle (libfranka's `q`, `dq_d`, `ddq_d`).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct JointState {
    /// 1 when the robot is an arm and the fields below hold.
    pub valid: u32,
    /// 1 once the robot is in a protective stop (it ignores commands and brakes to rest).
    pub protective_stop: u32,
    /// The robot cycle this state starts; the command for it must arrive before the cycle's
    /// deadline.
    pub cycle: u64,
    /// Joint positions, rad.
    pub q: [f64; ARM_JOINTS],
    /// The joint speeds applied in the last cycle, rad/s.
    pub dq: [f64; ARM_JOINTS],
    /// The joint accelerations of the last cycle, rad/s².
    pub ddq: [f64; ARM_JOINTS],
}

/// The arm's joint positions at one moment (a frame's capture, a map's newest frame).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct ArmJoints {
    /// 1 when `q` holds (the robot is an arm).
    pub valid: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// Joint positions, rad.
    pub q: [f64; ARM_JOINTS],
}

impl ArmJoints {
    /// The joints, when they are valid and finite.
    pub fn get(&self) -> Option<[f64; ARM_JOINTS]> {
        (self.valid == 1 && self.q.iter().all(|v| v.is_finite())).then_some(self.q)
    }
}

/// A joint-velocity command for one robot cycle, carried in [`TwistCmd`].
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct JointCommand {
    /// 1 when the command holds joint speeds (the robot is an arm).
    pub valid: u32,
    /// 1 when no single blend of the IK met the acceleration and jerk limits this cycle, so
    /// each joint was rate-limited alone.
    pub rate_limited: u32,
    /// The robot cycle it is for (the answered state's `joints.cycle`).
    pub cycle: u64,
    /// Joint speeds, rad/s.
    pub dq: [f64; ARM_JOINTS],
    /// Fraction of the Cartesian twist the IK achieved within the limits.
    pub task_scale: f64,
}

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
#[type_name("pcag.TwistCmd.v4")]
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
    /// Everything the controller remembers of the episode after this command; the sim echoes
    /// it in the next [`RobotState`].
    pub memory: ControllerMemory,
    /// The twist turned into joint speeds by the IK, for an arm.
    pub joints: JointCommand,
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for TwistCmd {}

/// What the controller remembers of an episode between two robot states: with it (and the
/// plans on their streams) a restarted controller gives the replies its predecessor would have
/// given. Poses are bit-exact copies (never renormalised).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct ControllerMemory {
    /// 1 when this memory holds a state of the episode.
    pub valid: u32,
    /// [`ControllerPhase`] of the last command, as u32.
    pub phase: u32,
    /// Plans up to this frame were released to the controller.
    pub released_seq: u64,
    /// 1 when a view target is held.
    pub has_view: u32,
    /// Its view index.
    pub view_index: u32,
    /// Its chosen camera pose.
    pub view_pose: Pose,
    /// What it looks at.
    pub view_look_at: [f64; 3],
    /// Its view sphere radius, m.
    pub view_radius: f64,
    /// World time of its plan's frame, ns.
    pub view_world_time_ns: u64,
    /// Best grasp probability seen.
    pub best_probability: f64,
    /// The decided grasp (`decided` 0: none).
    pub decision: PlannedGrasp,
    /// Views when the grasp was decided.
    pub decision_views: u32,
    /// Stage of the grasp execution + 1 (0: no execution).
    pub execution_stage: u32,
    /// The executed grasp frame, world.
    pub execution_grasp: Pose,
    /// 1 when the current stage's start time is set.
    pub has_stage_start: u32,
    /// 1 when the transfer's start pose is set.
    pub has_transfer_start: u32,
    /// World time at which the current stage began, s.
    pub stage_start_s: f64,
    /// The hand pose the transfer started from.
    pub transfer_start: Pose,
    /// The controller's counters for this episode.
    pub rejections: Rejections,
}

impl TwistCmd {
    /// True when every velocity component is finite.
    pub fn is_finite(&self) -> bool {
        self.linear
            .iter()
            .chain(&self.angular)
            .all(|v| v.is_finite())
    }

    /// Checks what a command carries: finite velocities and joint speeds, a known phase
    /// (`NonFiniteCommand` otherwise). Episode and sequence are the receiver's to check.
    pub fn check(&self) -> Result<(), RejectKind> {
        let joints_finite = self.joints.valid == 0 || self.joints.dq.iter().all(|v| v.is_finite());
        if !self.is_finite()
            || !joints_finite
            || ControllerPhase::from_u32(self.phase).is_none()
            || !self.best_grasp_probability.is_finite()
        {
            return Err(RejectKind::NonFiniteCommand);
        }
        Ok(())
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

impl GripperCmd {
    /// Checks what a command carries: a known action with a finite, non-negative opening (open)
    /// or a finite, positive force (close); `NonFiniteCommand` otherwise.
    pub fn check(&self) -> Result<(), RejectKind> {
        let valid = match GripperAction::from_u32(self.action) {
            Some(GripperAction::Open) => self.width.is_finite() && self.width >= 0.0,
            Some(GripperAction::Close) => self.force.is_finite() && self.force > 0.0,
            None => false,
        };
        if valid {
            Ok(())
        } else {
            Err(RejectKind::NonFiniteCommand)
        }
    }
}
