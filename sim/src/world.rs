//! One episode's world: the scene, the arm with its camera, the noise stream, and the record of
//! what happened (path length, decision time) that becomes the EpisodeResult.

use crate::arm::{Arm, ArmLimits};
use crate::camera_truth::CameraTruth;
use crate::depth_renderer::DepthRenderer;
use crate::execution::{Execution, GripperInput};
use crate::physics::Verdict;
use crate::render::{visible_pixels, Camera};
use crate::robot::{CycleOutcome, JointRobot, Recovery};
use crate::scene::{clutter_objects, single_object, Scene, SceneObject, SingleObjects};
use config::{Config, RobotModel};
use nalgebra::{Isometry3, Vector3};
use pcag_core::arm::reach::{solve_pose, ReachConfig};
use pcag_core::arm::{Joints, PANDA_LIMITS, PANDA_READY};
use pcag_core::geometry::look_at;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wire::{EpisodeResult, Outcome, OutcomeReason, Rejections, Setup, MAX_SCENE_OBJECTS};

/// Where the start view looks: the centre of the object square, a little above the table.
pub const WORKSPACE_CENTRE: [f64; 3] = [0.0, 0.0, 0.05];
/// Distance of the start pose from [`WORKSPACE_CENTRE`], m. With [`START_POLAR`] it keeps the
/// camera beyond every target's view sphere (radius ≤ 0.3 m + half the tallest object,
/// 0.075 m) from anywhere in the object square, by at least 0.05 m (a test checks it), while
/// staying close enough that reaching the sphere takes seconds, not the whole episode.
pub const START_DISTANCE: f64 = 0.5;
/// Polar angle of the start pose, rad.
pub const START_POLAR: f64 = 25.0 * std::f64::consts::PI / 180.0;

/// A world that could not be built.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldError(pub String);

/// One episode's world.
pub struct World {
    /// Setup.
    pub setup: Setup,
    /// Seed.
    pub seed: u64,
    /// Episode identifier.
    pub episode: u32,
    /// The camera.
    pub camera: Camera,
    /// The scene.
    pub scene: Scene,
    /// The camera's carrier: its pose and measured twist (for an arm, set from its joints).
    pub arm: Arm,
    /// The 7-DoF arm under joint-velocity control (`None`: the camera flies freely).
    pub robot: Option<JointRobot>,
    /// World time, ns.
    pub time_ns: u64,
    /// Camera path length so far, m.
    pub distance: f64,
    /// The grasp execution (physics once the controller leaves exploration).
    pub execution: Execution,
    renderer: Option<DepthRenderer>,
    truth: CameraTruth,
}

/// The arm in the configuration that puts the camera at `camera_pose`, found from Franka's
/// ready pose.
fn start_robot(config: &Config, camera_pose: &Isometry3<f64>) -> Result<JointRobot, String> {
    let kin = config.robot.camera_kinematics();
    let q = solve_pose(
        &kin,
        &PANDA_LIMITS,
        &PANDA_READY,
        camera_pose,
        &ReachConfig::default(),
    )
    .map_err(|e| {
        format!(
            "the arm cannot reach the start view ({:.3} m and {:.3} rad from it)",
            e.position_error, e.angle_error
        )
    })?;
    Ok(JointRobot::new(
        kin,
        PANDA_LIMITS,
        q,
        config.robot.miss_limit,
        config.robot.brake_accel_fraction,
    )
    .with_recovery(Recovery {
        after_cycles: config.robot.recovery_cycles,
        max_stops: config.robot.max_protective_stops,
    }))
}

/// The start pose: outside the view sphere, looking at the workspace, perturbed by the seed.
pub fn start_pose(rng: &mut ChaCha8Rng, perturbation: f64) -> Isometry3<f64> {
    let c = Vector3::from(WORKSPACE_CENTRE);
    let dir = Vector3::new(0.0, -START_POLAR.sin(), START_POLAR.cos());
    let mut eye = c + dir * START_DISTANCE;
    if perturbation > 0.0 {
        for i in 0..3 {
            eye[i] += rng.random_range(-perturbation..perturbation);
        }
    }
    look_at(&eye, &c)
}

impl World {
    /// Builds the world of `setup` and `seed`: the scene from the seed's first stream, the start
    /// pose from the same, the noise from a second stream.
    pub fn new(
        config: &Config,
        setup: Setup,
        seed: u64,
        episode: u32,
    ) -> Result<World, WorldError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let camera = Camera::from_config(&config.camera);
        let objects = match setup {
            Setup::Clutter => clutter_objects(
                &mut rng,
                config.sim.clutter_objects as usize,
                config.sim.workspace_side_m,
            ),
            Setup::Single => {
                let source = if config.sim.single_mesh_dir.is_empty() {
                    SingleObjects::Builtin
                } else {
                    SingleObjects::Meshes(config.sim.single_mesh_dir.clone().into())
                };
                vec![
                    single_object(&mut rng, &source, config.sim.workspace_side_m)
                        .map_err(|e| WorldError(format!("seed {seed}: {e}")))?,
                ]
            }
            Setup::Occluded => crate::occluded::occluded_objects(&mut rng),
            Setup::Noisy => crate::noisy::noisy_objects(
                &mut rng,
                config.sim.clutter_objects as usize,
                config.sim.workspace_side_m,
            ),
        };
        let mut objects: Vec<SceneObject> = objects.into_iter().take(MAX_SCENE_OBJECTS).collect();
        crate::physics::settle(&mut objects, &config.physics);
        let mut camera_pose = start_pose(&mut rng, config.sim.start_perturbation_m);
        let robot = match config.robot.model {
            RobotModel::FreeFlying => None,
            RobotModel::Panda => {
                let robot = start_robot(config, &camera_pose)
                    .map_err(|e| WorldError(format!("seed {seed}: {e}")))?;
                camera_pose = robot.camera_pose();
                Some(robot)
            }
        };
        let pixels = visible_pixels(&camera, &objects, &camera_pose);
        let scene = if setup == Setup::Occluded {
            // The short object in the middle, whether or not the start view sees it.
            Scene { objects, target: 0 }
        } else {
            Scene::choose_target(objects, &pixels).ok_or_else(|| {
                WorldError(format!(
                    "seed {seed}: no object is visible from the start view"
                ))
            })?
        };
        Ok(World {
            setup,
            seed,
            episode,
            camera,
            scene,
            arm: Arm::new(camera_pose, ArmLimits::from_config(&config.sim)),
            robot,
            time_ns: 0,
            distance: 0.0,
            execution: Execution::new(&config.physics),
            truth: CameraTruth::new(
                &config.sim,
                config.control_period_ns() as f64 * 1e-9,
                camera_pose,
            ),
            renderer: Some(DepthRenderer::new(
                camera,
                config.camera.noise,
                config.camera.grazing_dropout,
                seed,
            )),
        })
    }

    /// Renders the image stamped now with noise into `depth` (`width × height` entries), from
    /// [`World::exposure_pose`]; once the grasp physics runs, with the objects where it has
    /// moved them.
    ///
    /// # Panics
    /// If the renderer was taken ([`World::take_renderer`]).
    pub fn render_depth(&mut self, depth: &mut [f32]) {
        let moved = self.execution.object_poses();
        let renderer = self.renderer.as_mut().expect("the renderer was taken");
        renderer.render(
            &self.scene.objects,
            moved.as_deref(),
            &self.truth.exposure(),
            depth,
        );
    }

    /// Where the camera really is for an image stamped now (see [`crate::camera_truth`]): the
    /// nominal camera pose unless a camera latency or mount error is configured.
    pub fn exposure_pose(&self) -> Isometry3<f64> {
        self.truth.exposure()
    }

    /// The renderer, for a thread of its own (real time); [`World::render_depth`] cannot be
    /// used after.
    pub fn take_renderer(&mut self) -> Option<DepthRenderer> {
        self.renderer.take()
    }

    /// Applies the controller's phase and gripper commands to the grasp physics after a step;
    /// the verdict once the grasp is decided.
    pub fn execute(
        &mut self,
        phase: wire::ControllerPhase,
        gripper: GripperInput,
    ) -> Option<Verdict> {
        let hand = self.arm.hand_pose();
        let t = self.time_ns as f64 * 1e-9;
        self.execution.tick(&self.scene, phase, hand, gripper, t)
    }

    /// Advances the arm by one control period with the commanded twist.
    pub fn step(&mut self, linear: Vector3<f64>, angular: Vector3<f64>, dt_ns: u64) {
        self.distance += self.arm.step(linear, angular, dt_ns as f64 * 1e-9);
        self.time_ns += dt_ns;
        self.truth.stepped(self.arm.camera_pose);
    }

    /// Advances an arm by one robot cycle with this cycle's joint command (`None`: none came
    /// in time); the camera follows its forward kinematics. `None` for the free-flying camera.
    pub fn step_robot(&mut self, cmd: Option<&Joints>, dt_ns: u64) -> Option<CycleOutcome> {
        let robot = self.robot.as_mut()?;
        let dt = dt_ns as f64 * 1e-9;
        let outcome = robot.cycle(cmd, dt);
        let before = self.arm.camera_pose;
        let after = robot.camera_pose();
        let shift = after.translation.vector - before.translation.vector;
        self.arm.linear = shift / dt;
        self.arm.angular = (after.rotation * before.rotation.inverse()).scaled_axis() / dt;
        self.arm.camera_pose = after;
        self.distance += shift.norm();
        self.time_ns += dt_ns;
        self.truth.stepped(after);
        Some(outcome)
    }

    /// Puts the free-flying camera at `pose` at once, as if it had always stood there: the
    /// next image is rendered from it (through the configured mount error). For tests and
    /// benchmarks that render chosen views; writing `arm.camera_pose` alone moves only the
    /// reported pose, not the camera that renders.
    pub fn place_camera(&mut self, pose: Isometry3<f64>) {
        self.arm.camera_pose = pose;
        self.truth.restart(pose);
    }

    /// Lets one control period pass with the arm holding still (before its motion starts).
    pub fn hold(&mut self, dt_ns: u64) {
        self.time_ns += dt_ns;
        self.truth.stepped(self.arm.camera_pose);
    }

    /// Writes the result record of this episode into `r` (in place: the record is large).
    #[allow(clippy::too_many_arguments)]
    pub fn write_result(
        &self,
        r: &mut EpisodeResult,
        outcome: Outcome,
        reason: OutcomeReason,
        views: u32,
        grasp_probability: f64,
        decision: (u64, f64),
        counts: (u64, u64),
        sim_rejections: &Rejections,
        controller_rejections: &Rejections,
    ) {
        r.header.episode = self.episode;
        r.header.world_time_ns = self.time_ns;
        r.outcome = outcome as u32;
        r.reason = reason as u32;
        r.setup = self.setup as u32;
        r.views = views;
        r.seed = self.seed;
        r.search_time_s = decision.0 as f64 * 1e-9;
        r.distance_m = decision.1;
        r.grasp_probability = grasp_probability;
        r.object_count = self.scene.objects.len() as u32;
        r.target_index = self.scene.target as u32;
        for (i, o) in self.scene.objects.iter().enumerate() {
            r.objects[i] = o.record(i == self.scene.target);
        }
        r.frames = counts.0;
        r.control_steps = counts.1;
        r.sim_rejections = *sim_rejections;
        r.controller_rejections = *controller_rejections;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::render;

    /// A placed camera renders from where it was placed (a test or bench that writes only the
    /// reported pose would fuse every frame as seen from the start).
    #[test]
    fn a_placed_camera_renders_from_its_new_pose() {
        let mut c = Config::default();
        c.camera.noise = config::NoiseModel::None;
        let mut w = World::new(&c, Setup::Clutter, 3, 1).unwrap();
        let n = (c.camera.width * c.camera.height) as usize;
        let (mut start, mut placed, mut back) = (vec![0.0f32; n], vec![0.0f32; n], vec![0.0; n]);
        let first = w.arm.camera_pose;
        w.render_depth(&mut start);
        let (tmin, tmax) = w.scene.target_box();
        let centre = Vector3::from(core::array::from_fn::<f64, 3, _>(|i| {
            0.5 * (tmin[i] + tmax[i])
        }));
        w.place_camera(pcag_core::geometry::look_at(
            &(centre + Vector3::new(0.0, 0.0, 0.4)),
            &centre,
        ));
        w.render_depth(&mut placed);
        let differing = start
            .iter()
            .zip(&placed)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count();
        assert!(differing > n / 4, "{differing} of {n} pixels changed");
        w.place_camera(first);
        w.render_depth(&mut back);
        assert!(start
            .iter()
            .zip(&back)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn the_start_pose_is_outside_every_possible_view_sphere() {
        let eye = start_pose(&mut ChaCha8Rng::seed_from_u64(0), 0.0)
            .translation
            .vector;
        let half = 0.5 * config::SimConfig::default().workspace_side_m;
        let tallest_half = 0.075;
        let radius = tallest_half + 0.3;
        for ix in 0..=20 {
            for iy in 0..=20 {
                for iz in 0..=10 {
                    let centre = Vector3::new(
                        -half + 2.0 * half * ix as f64 / 20.0,
                        -half + 2.0 * half * iy as f64 / 20.0,
                        tallest_half * iz as f64 / 10.0,
                    );
                    let d = (eye - centre).norm();
                    assert!(
                        d > radius + 0.05
                            - config::SimConfig::default().start_perturbation_m * 3f64.sqrt(),
                        "start {d:.3} m from a target centre at {centre:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_same_seed_builds_the_same_scene_and_different_seeds_differ() {
        let c = Config::default();
        let a = World::new(&c, Setup::Clutter, 7, 1).unwrap();
        let b = World::new(&c, Setup::Clutter, 7, 2).unwrap();
        let other = World::new(&c, Setup::Clutter, 8, 1).unwrap();
        assert_eq!(a.scene, b.scene);
        assert_eq!(a.arm.camera_pose, b.arm.camera_pose);
        assert_ne!(a.scene, other.scene);
    }

    #[test]
    fn clutter_objects_never_overlap_and_the_target_is_visible() {
        let c = Config::default();
        for seed in 0..30 {
            let w = World::new(&c, Setup::Clutter, seed, 1).unwrap();
            let objs = &w.scene.objects;
            assert!(!objs.is_empty());
            for i in 0..objs.len() {
                for j in i + 1..objs.len() {
                    let d = (objs[i].pose.translation.vector.xy()
                        - objs[j].pose.translation.vector.xy())
                    .norm();
                    assert!(
                        d > objs[i].shape.footprint_radius() + objs[j].shape.footprint_radius()
                    );
                }
            }
            let pixels = visible_pixels(&w.camera, objs, &w.arm.camera_pose);
            assert!(
                pixels[w.scene.target] > 0,
                "seed {seed}: target not visible"
            );
            let fewest = pixels.iter().filter(|&&n| n > 0).min().unwrap();
            assert_eq!(pixels[w.scene.target], *fewest);
        }
    }

    #[test]
    fn noisy_depth_is_reproducible_per_seed_and_differs_from_the_clean_render() {
        let c = Config::default();
        let mut a = World::new(&c, Setup::Clutter, 3, 1).unwrap();
        let mut b = World::new(&c, Setup::Clutter, 3, 2).unwrap();
        let n = a.camera.width * a.camera.height;
        let (mut da, mut db, mut clean) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        a.render_depth(&mut da);
        b.render_depth(&mut db);
        render(
            &a.camera,
            &a.scene.objects,
            &a.arm.camera_pose,
            &mut clean,
            None,
        );
        assert!(da.iter().zip(&db).all(|(x, y)| x.to_bits() == y.to_bits()));
        let changed = da.iter().zip(&clean).filter(|(x, y)| x != y).count();
        assert!(changed > n / 2, "{changed} of {n} pixels noisy");
    }
}
