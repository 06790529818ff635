//! The planner process: for every MapSnapshot (read in place) it publishes a ViewPlan with
//! every candidate's pose, cost and (for now zero) gain and utility.

use crate::candidates::ViewSphere;
use crate::fixed_order::FixedOrder;
use nalgebra::Isometry3;
use shm_types::config::{PlannerConfig, PlannerPolicy};
use shm_types::ipc::{IpcError, Outbox};
use shm_types::services::{Stage, VIEW_PLAN};
use shm_types::stage::{run_map_consumer, MapConsumer, StageContext};
use shm_types::time::monotonic_ns;
use shm_types::{EpisodeStart, MapSnapshot, Pose, Rejections, ViewCandidate, ViewPlan};

/// The planner of one process.
struct Planner {
    config: PlannerConfig,
    fixed_order: FixedOrder,
    /// The episode's view sphere and candidates: they depend on the target box alone, so they
    /// are built once an episode, not once a map.
    views: Option<(ViewSphere, Vec<Isometry3<f64>>)>,
}

/// The view sphere and candidates of a target box.
fn views_for(
    config: &PlannerConfig,
    min: [f64; 3],
    max: [f64; 3],
) -> (ViewSphere, Vec<Isometry3<f64>>) {
    let sphere = ViewSphere::around_box(min, max, config.radius_margin_m);
    let poses = sphere.candidates(config);
    (sphere, poses)
}

impl MapConsumer for Planner {
    type Plan = ViewPlan;

    fn start_episode(&mut self, start: &EpisodeStart) {
        self.fixed_order.reset();
        self.views = Some(views_for(&self.config, start.target_min, start.target_max));
    }

    fn consume(
        &mut self,
        map: &MapSnapshot,
        rejections: &Rejections,
        out: &Outbox<ViewPlan>,
    ) -> Result<(), IpcError> {
        let g = &map.geometry;
        let config = &self.config;
        let (sphere, poses) = self
            .views
            .get_or_insert_with(|| views_for(config, g.target_min, g.target_max));
        let camera = map.camera_pose.translation();
        let chosen = match config.policy {
            PlannerPolicy::FixedOrder => {
                self.fixed_order
                    .choose(sphere, poses, &camera, config.reached_tolerance_m)
            }
        };
        out.send_with(|p| {
            p.header.episode = map.header.episode;
            p.header.seq = map.frame_seq;
            p.header.world_time_ns = map.header.world_time_ns;
            p.map_frame_seq = map.frame_seq;
            p.view_index = map.update_index;
            p.candidate_count = poses.len() as u32;
            p.chosen = chosen as u32;
            p.policy = config.policy as u32;
            p.look_at = sphere.centre.into();
            p.radius = sphere.radius;
            p.rejections = *rejections;
            p.map_rejections = map.rejections;
            for (slot, pose) in p.candidates.iter_mut().zip(poses.iter()) {
                *slot = ViewCandidate {
                    pose: Pose::from_isometry(pose),
                    gain: 0.0,
                    cost: sphere.central_angle(&camera, &pose.translation.vector),
                    utility: 0.0,
                };
            }
            p.header.sent_mono_ns = monotonic_ns();
        })
    }
}

/// Runs the planner until SIGINT/SIGTERM.
pub fn run(ctx: &StageContext) -> Result<(), Box<dyn std::error::Error>> {
    let mut planner = Planner {
        config: ctx.config.planner.clone(),
        fixed_order: FixedOrder::default(),
        views: None,
    };
    run_map_consumer(ctx, Stage::Planner, &VIEW_PLAN, "plan", &mut planner)
}
