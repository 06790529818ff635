//! Grasp evaluation (paper §VI–VIII) and the grasper process.
//!
//! Built so far: [`surface`] counts the surface crossings of the map inside the target box (the
//! surface points of eq. 11–13 without their gradients). Antipodal pairs, the probabilistic
//! force-closure test and the collision check are not built yet, so the grasper publishes
//! "no grasp" with the real surface-point count.

pub mod process;
pub mod surface;
