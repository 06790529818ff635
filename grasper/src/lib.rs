//! Grasp evaluation (paper §VI–VIII) and the grasper process.
//!
//! - [`surface`]: surface points and their gradient distributions (eqs. 11–13).
//! - [`probability`]: the Gaussian mass of a gradient inside a friction cone (NOTES.md §5).
//! - [`antipodal`]: antipodal pairs by marching into the object.
//! - [`pair_scoring`]: the pairs of many start points and the bounds of eq. 20, shared with a helper thread.
//! - [`ranking`]: the pairs that may pass in order of P, each P computed when the order needs it.
//! - [`approach_check`]: the approaches of a passing pair (contacts, collision).
//! - [`approach_queue`]: the ranked pairs' approaches in order, with a helper thread checking
//!   ahead.
//! - [`probe_memory`]: where each pair's poses collided at the last maps, read first at the next.
//! - [`quadrature_memo`]: the sides' quadratures of the last map, by their exact inputs.
//! - [`quadrature_lanes`]: the cone probability's loops over nodes in SIMD lanes, with
//!   [`lane_math`]'s exp, sin/cos and Φ.
//! - [`collision`]: the TSDF collision check of the Panda hand and the pose choice (eq. 21).
//! - [`point_lanes`]: hand points located four at a time (AVX2).
//! - [`point_runs`]: runs of consecutive hand points, passed as a whole where they lie in free
//!   blocks.
//! - [`contact`]: where each finger pad first touches when it closes (ours).
//! - [`sample`]: μ̂ interpolated between voxel centres.
//! - [`evaluate`]: one grasp step on a map: surface → pairs → eq. 20 → collision → best grasp.
//! - [`process`]: the grasper process.
//! - [`record`]: the inputs of slow steps written to files, for replay.

pub mod antipodal;
pub mod approach_check;
pub mod approach_queue;
pub mod collision;
pub mod contact;
pub mod evaluate;
pub mod lane_math;
pub mod pair_scoring;
pub mod point_lanes;
pub mod point_runs;
pub mod probability;
pub mod probe_memory;
pub mod process;
pub mod quadrature_lanes;
pub mod quadrature_memo;
pub mod ranking;
pub mod record;
pub mod sample;
pub mod surface;
