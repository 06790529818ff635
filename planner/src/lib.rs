//! Next-best-view planning (paper §V) and the planner process.
//!
//! - [`candidates`]: view candidates on the upper hemisphere around the target box, each
//!   looking at its centre, and the central-angle motion cost (eq. 9).
//! - [`raycast`]: voxel-exact ray traversal of the grid.
//! - [`gain`]: information gain of a candidate by raycasting the map (eq. 7 and ablations).
//! - [`view_rays`]: a view's rays and the blocks and voxels they cross, kept from map to map.
//! - [`raycasts`]: the candidates' raycasts of one plan, on one thread or with a helper.
//! - [`utility`]: utility (eq. 8) and the next-best view (eq. 10).
//! - [`circular`]: the circular-trajectory baseline.
//! - [`nbv`]: the policies, one plan per map.
//! - [`process`]: the thin shell that reads each MapSnapshot in place and publishes a ViewPlan.

pub mod candidates;
pub mod circular;
pub mod gain;
pub mod nbv;
pub mod process;
pub mod raycast;
pub mod raycasts;
pub mod utility;
pub mod view_rays;
