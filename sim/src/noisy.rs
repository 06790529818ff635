//! The *noisy* setup: the paper's point, surfaces whose noise depends on where the camera looks.
//!
//! The layout is the clutter setup's (four upright boxes and cylinders placed from the seed, the
//! target the least visible one from the start view). Every object has a shiny top and one
//! pair of shiny sides, as a glossy or transparent finish looks to a depth camera: σ_m
//! [`SHINY_SIGMA_M`] and a [`SHINY_DROPOUT`] chance per pixel of no measurement; the other pair
//! of sides is matte (σ_m 0). The shiny pair is drawn per object: for a box its local ±x or ±y
//! faces, for a cylinder the side facing its local ±x or ±y (each within 45° of the axis, see
//! [`crate::scene::ShinyFaces`]). Seen from above, every object is noisy; a noise-aware policy
//! can find the clean sides and look at them.
//!
//! The parameters were fixed before any policy ran on this setup.

use crate::scene::{clutter_objects, SceneObject, ShinyFaces};
use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// σ_m of a shiny face, m (several mm: a glossy or transparent surface).
pub const SHINY_SIGMA_M: f64 = 0.006;
/// Probability that a pixel on a shiny face has no measurement.
pub const SHINY_DROPOUT: f64 = 0.4;

/// The objects of the noisy setup: `count` clutter objects in a square of `side`, each with a
/// shiny top and a shiny pair of sides.
pub fn noisy_objects(rng: &mut ChaCha8Rng, count: usize, side: f64) -> Vec<SceneObject> {
    let mut objects = clutter_objects(rng, count, side);
    for o in &mut objects {
        let axis = if rng.random_bool(0.5) {
            Vector3::x()
        } else {
            Vector3::y()
        };
        o.surface_noise = 0.0;
        o.shiny = Some(ShinyFaces {
            axis,
            top: true,
            sigma_m: SHINY_SIGMA_M,
            dropout: SHINY_DROPOUT,
        });
    }
    objects
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn every_object_has_a_shiny_top_and_pair_of_sides_and_matte_others() {
        for seed in 0..20 {
            let objects = noisy_objects(&mut ChaCha8Rng::seed_from_u64(seed), 4, 0.3);
            assert!(!objects.is_empty());
            for o in &objects {
                let f = o.shiny.expect("every object has shiny faces");
                let world_axis = o.pose.rotation * f.axis;
                assert_eq!(o.finish_at(&world_axis), (SHINY_SIGMA_M, SHINY_DROPOUT));
                assert_eq!(o.finish_at(&-world_axis), (SHINY_SIGMA_M, SHINY_DROPOUT));
                let across = o.pose.rotation * Vector3::z().cross(&f.axis);
                assert_eq!(
                    o.finish_at(&across),
                    (0.0, 0.0),
                    "the other sides are matte"
                );
                let top = o.finish_at(&Vector3::z());
                assert_eq!(top, (SHINY_SIGMA_M, SHINY_DROPOUT), "the top is shiny");
            }
        }
    }
}
