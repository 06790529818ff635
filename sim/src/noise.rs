//! Sensor noise applied to rendered depth: the configured axial model at each pixel's depth and
//! incidence angle, plus the hit object's extra surface noise σ_m (the τ of eq. 1).
//!
//! Lateral jitter and grazing-angle dropouts belong to the simulator issue and are not applied
//! yet.

use crate::render::{Camera, Hit};
use nalgebra::Isometry3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use shm_types::sensor::SensorModel;

/// Adds noise to `depth` in place. `hits` are the noise-free hits of the same render; `sigma_m`
/// gives each object's extra surface noise (m).
pub fn apply(
    camera: &Camera,
    camera_to_world: &Isometry3<f64>,
    hits: &[Option<Hit>],
    sigma_m: &dyn Fn(usize) -> f64,
    sensor: &dyn SensorModel,
    rng: &mut ChaCha8Rng,
    depth: &mut [f32],
) {
    for v in 0..camera.height {
        for u in 0..camera.width {
            let i = v * camera.width + u;
            let Some(hit) = hits[i] else { continue };
            let ray = (camera_to_world.rotation * camera.pixel_ray(u, v)).normalize();
            let theta = (-ray.dot(&hit.normal)).clamp(-1.0, 1.0).acos();
            let axial = sensor.axial_sigma(hit.depth, theta);
            let extra = hit.object.map_or(0.0, sigma_m);
            let sigma = (axial * axial + extra * extra).sqrt();
            let n: f64 = rng.sample(StandardNormal);
            depth[i] = (hit.depth + sigma * n) as f32;
        }
    }
}
