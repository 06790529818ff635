//! The controller (paper §V, "Cartesian velocity controller") and its process.
//!
//! - [`gate`]: holds plans until lockstep allows their use, so episodes stay deterministic.
//! - [`motion`]: the exploration velocity law and the velocity/acceleration/workspace limits.
//! - [`episode`]: the per-episode state machine (explore, stop on stale plans, abort after the
//!   maximum number of views) producing one command per control step.
//! - [`joint_drive`]: for an arm, the twist as joint speeds (differential IK on the state's
//!   joints).
//! - [`process`]: the thin shell (lockstep: one reply per RobotState; real time: own timer).
//!
//! - [`logger`]: the loop's records go over a bounded channel to a histogram thread.
//!
//! - [`grasping`]: grasp execution (pre-grasp, approach, close, lift) once a grasp's probability
//!   reaches the threshold.

pub mod episode;
pub mod gate;
pub mod grasping;
pub mod joint_drive;
pub mod logger;
pub mod motion;
pub mod process;

pub use episode::{Command, Controller};
