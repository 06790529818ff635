//! Sensor noise applied to rendered depth, per pixel, seeded:
//!
//! 1. **Lateral**: the pixel reports the surface seen through a pixel displaced by Gaussian
//!    jitter of the model's lateral σ_L (pixels, rounded to the nearest pixel): edges fray as
//!    on a real structured-light camera.
//! 2. **Dropout**: with probability `grazing_dropout`·(1 − cos θ) the pixel is missing (NaN),
//!    θ the incidence angle of the surface it sees, plus the surface's own dropout (a shiny
//!    face's, see `scene::ShinyFaces`).
//! 3. **Axial**: Gaussian depth noise of σ = √(σ_z(z, θ)² + σ_m²), σ_z from the sensor model
//!    and σ_m the surface's extra noise (the τ of eq. 1).
//!
//! Random numbers are drawn in a fixed order per pixel, so a seed gives the same image.

use crate::render::{Camera, Hit};
use nalgebra::Isometry3;
use pcag_core::sensor::SensorModel;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// What noise to apply.
pub struct NoiseSettings<'a> {
    /// Axial and lateral model.
    pub sensor: &'a dyn SensorModel,
    /// Dropout factor on (1 − cos θ).
    pub grazing_dropout: f64,
}

/// Incidence angle (rad) of the ray of pixel (u, v) on `hit`'s surface.
fn incidence(camera: &Camera, pose: &Isometry3<f64>, u: usize, v: usize, hit: &Hit) -> f64 {
    let ray = (pose.rotation * camera.pixel_ray(u, v)).normalize();
    (-ray.dot(&hit.normal)).clamp(-1.0, 1.0).acos()
}

/// The incidence angle of every pixel's hit into `out` (NaN where nothing is hit), computed
/// once per frame: [`apply`] reads a pixel both as its own and as the one a neighbour's jitter
/// lands on.
pub fn incidences(
    camera: &Camera,
    camera_to_world: &Isometry3<f64>,
    hits: &[Option<Hit>],
    out: &mut Vec<f64>,
) {
    out.clear();
    out.extend(hits.iter().enumerate().map(|(i, hit)| {
        hit.map_or(f64::NAN, |hit| {
            incidence(
                camera,
                camera_to_world,
                i % camera.width,
                i / camera.width,
                &hit,
            )
        })
    }));
}

/// Writes noisy depth into `depth` from the noise-free `hits` of the same render and their
/// [`incidences`]; `finish` gives the surface hit's extra noise σ_m (m) and extra dropout
/// probability.
pub fn apply(
    camera: &Camera,
    hits: &[Option<Hit>],
    incidences: &[f64],
    finish: &dyn Fn(&Hit) -> (f64, f64),
    settings: &NoiseSettings,
    rng: &mut ChaCha8Rng,
    depth: &mut [f32],
) {
    let (w, h) = (camera.width as i64, camera.height as i64);
    for v in 0..camera.height {
        for u in 0..camera.width {
            let i = v * camera.width + u;
            let (du, dv, drop, axial): (f64, f64, f64, f64) = (
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
                rng.random(),
                rng.sample(StandardNormal),
            );
            let Some(own) = hits[i] else {
                depth[i] = f32::NAN;
                continue;
            };
            let lateral = settings.sensor.lateral_sigma_px(own.depth, incidences[i]);
            let su = (u as i64 + (du * lateral).round() as i64).clamp(0, w - 1) as usize;
            let sv = (v as i64 + (dv * lateral).round() as i64).clamp(0, h - 1) as usize;
            let seen_at = sv * camera.width + su;
            let Some(seen) = hits[seen_at] else {
                depth[i] = f32::NAN;
                continue;
            };
            let theta = incidences[seen_at];
            let (extra, dropout) = finish(&seen);
            if drop < settings.grazing_dropout * (1.0 - theta.cos()) + dropout {
                depth[i] = f32::NAN;
                continue;
            }
            let sz = settings.sensor.axial_sigma(seen.depth, theta);
            let sigma = (sz * sz + extra * extra).sqrt();
            depth[i] = (seen.depth + sigma * axial) as f32;
        }
    }
}
