//! What renders an episode's depth frames: the camera, the noise model with its random stream,
//! and a scratch of ray hits. It is apart from the world so that in real time it can render on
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
        render(
            &self.camera,
            moved.as_deref().unwrap_or(objects),
            pose,
            depth,
            Some(&mut self.hits),
        );
        if self.noise != NoiseModel::None {
            let sigma_m = |i: usize| objects[i].surface_noise;
            let settings = noise::NoiseSettings {
                sensor: self.noise.sensor(),
                grazing_dropout: self.grazing_dropout,
            };
            noise::apply(
                &self.camera,
                pose,
                &self.hits,
                &sigma_m,
                &settings,
                &mut self.noise_rng,
                depth,
            );
        }
    }
}
