//! The arm between the controller and the world: a 7-DoF Franka Panda.
//!
//! - [`panda`]: the published modified-DH table, joint and Cartesian limits, the hand and the
//!   camera mount on the flange.
//! - [`kinematics`]: forward kinematics and the 6×7 geometric Jacobian.
//! - [`ik`]: differential inverse kinematics (damped least squares with faer, a null-space task
//!   away from the joint limits, every limit enforced by scaling the whole command).
//! - [`reach`]: whether the arm can put its tool at a pose (position-level IK from a given
//!   configuration, within the limits).

pub mod ik;
pub mod kinematics;
pub mod panda;
pub mod reach;

pub use kinematics::{Joints, Kinematics};
pub use panda::{JointLimits, DOF, PANDA_LIMITS, PANDA_READY};
