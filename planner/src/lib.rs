//! Next-best-view planning (paper §V) and the planner process.
//!
//! - [`candidates`]: view candidates on the upper hemisphere around the target box, each
//!   looking at its centre, and the central-angle motion cost (eq. 9).
//! - [`fixed_order`]: the provisional policy until information gain lands: visit the
//!   candidates in a fixed order, advancing when the camera reaches the current one.
//! - [`process`]: the thin shell that reads each MapSnapshot in place and publishes a ViewPlan.

pub mod candidates;
pub mod fixed_order;
pub mod process;
