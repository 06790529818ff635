//! Domain models shared by the pcag stages, free of any process plumbing.
//!
//! - [`hand`]: the Franka Panda hand in the grasp frame (palm and finger boxes, the maximum
//!   opening, the grasp-frame construction, the pre-grasp and lift distances): the only place
//!   where gripper limits are defined.
//! - [`sensor`]: depth-sensor noise models (Nguyen et al. 2012, a RealSense D435 fit), used by
//!   the simulated camera to add noise and by the integrator to weight measurements (eq. 1).
//! - [`map_view`]: read access to a fused map snapshot (trilinear μ̂, gradients, voxel states)
//!   for the planner and the grasper.
//! - [`geometry`]: look-at orientation and norm clamping.
//!
//! (The crate is `pcag-core` because `core` is Rust's own.)

pub mod arm;
pub mod geometry;
pub mod hand;
pub mod map_view;
pub mod sensor;
