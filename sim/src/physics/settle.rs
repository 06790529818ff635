//! Settling a scene before the episode: objects are placed from their bounds with their mesh's
//! own orientation, which is not always a resting pose (a pear on its side rolls, a strawberry
//! tips over). The physics lets them come to rest first, so that the camera renders, and the
//! grasp physics starts from, the same poses.

use super::engine::GraspWorld;
use crate::scene::{Scene, SceneObject};
use config::PhysicsConfig;
use nalgebra::Isometry3;

/// Longest time given to the objects to come to rest, s.
pub const SETTLE_MAX_S: f64 = 3.0;
/// Objects count as at rest below this speed (every point of their bounds), m/s …
pub const REST_SPEED_M_S: f64 = 1e-3;
/// … for this long, s.
pub const REST_FOR_S: f64 = 0.25;

/// Where the hand waits while the scene settles: far above everything.
fn hand_out_of_the_way() -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, 2.0)
}

/// Lets `objects` come to rest on the table (at most [`SETTLE_MAX_S`]) and moves them to the
/// poses they rest in; returns the simulated time, s.
pub fn settle(objects: &mut [SceneObject], cfg: &PhysicsConfig) -> f64 {
    if objects.is_empty() {
        return 0.0;
    }
    let scene = Scene {
        objects: objects.to_vec(),
        target: 0,
    };
    let mut w = GraspWorld::new(&scene, cfg, hand_out_of_the_way(), 0.0);
    let radius: Vec<f64> = objects
        .iter()
        .map(|o| {
            let (lo, hi) = o.aabb();
            0.5 * (0..3).map(|a| (hi[a] - lo[a]).powi(2)).sum::<f64>().sqrt()
        })
        .collect();
    let mut resting_s = 0.0;
    while w.time() < SETTLE_MAX_S && resting_s < REST_FOR_S {
        w.step(hand_out_of_the_way());
        let at_rest = (0..objects.len()).all(|i| {
            let (v, omega) = w.object_velocity(i);
            v.norm() + omega.norm() * radius[i] < REST_SPEED_M_S
        });
        resting_s = if at_rest { resting_s + w.dt() } else { 0.0 };
    }
    for (i, o) in objects.iter_mut().enumerate() {
        o.pose = w.object_pose(i);
    }
    w.time()
}
