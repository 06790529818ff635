//! What renders an episode's depth frames: the camera, the noise model with its random stream,
//! and scratch for the ray hits and their incidence angles. It is apart from the world so that in real time it can render on
//! its own thread while the robot loop keeps its cycle.

use crate::noise;
use crate::render::{render, Camera, Hit};
use crate::scene::SceneObject;
use config::NoiseModel;
use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Renders noisy depth frames of one episode.
#[derive(Debug, Clone)]
pub struct DepthRenderer {
    camera: Camera,
    noise: NoiseModel,
    grazing_dropout: f64,
    noise_rng: ChaCha8Rng,
    hits: Vec<Option<Hit>>,
    incidences: Vec<f64>,
}

impl DepthRenderer {
    /// A renderer for `camera` with `noise`; the noise stream is seeded by the episode's seed.
    pub fn new(camera: Camera, noise: NoiseModel, grazing_dropout: f64, seed: u64) -> Self {
        Self {
            camera,
            noise,
            grazing_dropout,
            noise_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15),
            hits: vec![None; camera.width * camera.height],
            incidences: Vec::with_capacity(camera.width * camera.height),
        }
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Renders `objects` from `pose` with noise into `depth` (`width × height` entries); with
    /// `moved`, the objects stand where the grasp physics has moved them.
    pub fn render(
        &mut self,
        objects: &[SceneObject],
        moved: Option<&[Isometry3<f64>]>,
        pose: &Isometry3<f64>,
        depth: &mut [f32],
    ) {
        let moved: Option<Vec<SceneObject>> = moved.map(|poses| {
            let mut objects = objects.to_vec();
            for (o, p) in objects.iter_mut().zip(poses) {
                o.pose = *p;
            }
            objects
        });
        let objects = moved.as_deref().unwrap_or(objects);
        render(&self.camera, objects, pose, depth, Some(&mut self.hits));
        if self.noise != NoiseModel::None {
            let finish = |hit: &Hit| {
                hit.object
                    .map_or((0.0, 0.0), |i| objects[i].finish_at(&hit.normal))
            };
            let settings = noise::NoiseSettings {
                sensor: self.noise.sensor(),
                grazing_dropout: self.grazing_dropout,
            };
            noise::incidences(&self.camera, pose, &self.hits, &mut self.incidences);
            noise::apply(
                &self.camera,
                &self.hits,
                &self.incidences,
                &finish,
                &settings,
                &mut self.noise_rng,
                depth,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{SceneObject, Shape, ShinyFaces};
    use nalgebra::Vector3;
    use pcag_core::geometry::look_at;

    /// The fraction of the box's pixels with no measurement, seen head-on along −x, with the
    /// box's ±x faces shiny or not.
    fn missing_on_the_box(shiny: bool) -> f64 {
        let camera = Camera::from_config(&config::CameraConfig::default());
        let mut o = SceneObject::procedural(
            Shape::Box {
                half: Vector3::new(0.03, 0.06, 0.06),
            },
            0.0,
            0.0,
            0.0,
            0.0,
        );
        o.shiny = shiny.then_some(ShinyFaces {
            axis: Vector3::x(),
            top: false,
            sigma_m: 0.006,
            dropout: 0.4,
        });
        let pose = look_at(&Vector3::new(0.4, 0.0, 0.06), &Vector3::new(0.0, 0.0, 0.06));
        let objects = [o];
        let n = camera.width * camera.height;
        let (mut clean, mut hits) = (vec![0.0; n], vec![None; n]);
        render(&camera, &objects, &pose, &mut clean, Some(&mut hits));
        let mut r = DepthRenderer::new(camera, config::NoiseModel::Nguyen, 0.5, 7);
        let mut noisy = vec![0.0; n];
        r.render(&objects, None, &pose, &mut noisy);
        // Pixels that see the box's front face, head-on.
        let on_box: Vec<usize> = (0..n)
            .filter(|&i| hits[i].is_some_and(|h: Hit| h.object == Some(0) && h.normal.x > 0.99))
            .collect();
        assert!(on_box.len() > 500, "{} pixels on the box", on_box.len());
        on_box.iter().filter(|&&i| noisy[i].is_nan()).count() as f64 / on_box.len() as f64
    }

    #[test]
    fn a_shiny_face_drops_pixels_and_a_matte_one_does_not() {
        let matte = missing_on_the_box(false);
        let shiny = missing_on_the_box(true);
        assert!(matte < 0.05, "matte: {matte}");
        assert!((shiny - 0.4).abs() < 0.06, "shiny: {shiny}");
    }
}
