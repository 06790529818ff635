//! The simulated world that plays the robot and the camera.
//!
//! - [`scene`]: the clutter setup generated from a seed (upright boxes and cylinders on a
//!   table, resampled on collision; the target is the visible object with the fewest pixels).
//! - [`occluded`]: the occluded setup (a short target ringed by taller neighbours, two openings).
//! - [`noisy`]: the noisy setup (clutter whose objects each have a shiny pair of faces).
//! - [`convex`]: convex parts, the geometry of meshes and built-in objects.
//! - [`procedural`]: the built-in household objects (bottle, can, mug, bowl, banana).
//! - [`mesh`]: OBJ mesh folders (one convex hull per part) with their URDF values.
//! - [`render`]: a pinhole depth camera rendered by raycasting the scene.
//! - [`render_thread`]: real time renders on a thread of its own, off the robot loop.
//! - [`noise`]: the sensor noise applied to rendered depth.
//! - [`camera_truth`]: where the camera really is at an exposure (camera latency, mount error).
//! - [`surface_error`]: how far a fused map's surface lies from the true one.
//! - [`depth_renderer`]: an episode's depth frames (camera, noise stream), apart from the world
//!   so that real time renders on its own thread.
//! - [`arm`]: the free-flying eye-in-hand camera that follows velocity commands within limits.
//! - [`physics`]: grasp physics (rapier3d) and the outcome rules.
//! - [`execution`]: the physics following the controller through a grasp in an episode.
//! - [`world`]: one episode's world: scene, arm, camera, and the result record.
//! - [`lockstep`]: the lockstep protocol as a state machine (policy frames, replies, stalls).
//! - [`restore`]: what the sim keeps for a restarted integrator (lockstep).
//! - `process`'s parts: `ports` (the streams), `observed` (what the stages sent, admitted or
//!   rejected), `publish` (frames, states and the result it sends).
//! - [`robot`]: the robot side of the cycle contract for the Panda (misses, refusals, the
//!   protective stop, joint integration within the limits).
//! - [`process`]: the sim process (lockstep and real-time loops).

pub mod arm;
pub mod camera_truth;
pub mod convex;
pub mod depth_renderer;
pub mod execution;
pub mod lockstep;
pub mod mesh;
pub mod noise;
pub mod noisy;
mod observed;
pub mod occluded;
pub mod physics;
mod ports;
pub mod procedural;
pub mod process;
mod publish;
pub mod render;
pub mod render_thread;
pub mod restore;
pub mod robot;
pub mod scene;
pub mod surface_error;
pub mod world;
