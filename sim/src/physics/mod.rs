//! Grasp physics (rapier3d): the sim, not our grasp model, decides whether a grasp holds.
//!
//! - [`engine`]: the rapier world of one grasp (table, objects, palm and two fingers).
//! - [`judge`]: the outcome rules (collision on approach, no contact, slipped, wrong object,
//!   held), shared by the scripted trial and the sim process.
//! - [`face_support`]: contacts over the whole of wide hull faces (a parry limit).
//! - [`mod@settle`]: the scene comes to rest before the episode.
//! - [`trial`]: a scripted grasp (pre-grasp, approach, close, lift, hold) for tests, benchmarks
//!   and replays.

pub mod engine;
pub mod face_support;
pub mod judge;
pub mod settle;
pub mod trial;

pub use engine::{Body, GraspWorld, Gripper};
pub use judge::{HandContact, Judge, Verdict};
pub use settle::settle;
pub use trial::{run_grasp, GraspAttempt, GraspReport, TrialMotion};
