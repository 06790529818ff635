//! The grasper process: for every MapSnapshot (read in place) it publishes a GraspPlan. Until
//! grasp evaluation is built the plan says "no grasp" and carries the surface-point count.

use crate::surface::count_surface_crossings;
use shm_types::ipc::{IpcError, Outbox};
use shm_types::services::{Stage, GRASP_PLAN};
use shm_types::stage::{run_map_consumer, MapConsumer, StageContext};
use shm_types::time::monotonic_ns;
use shm_types::{EpisodeStart, GraspPlan, MapSnapshot, Pose, Rejections};

/// The provisional grasper: counts surface points, proposes nothing.
struct Grasper;

impl MapConsumer for Grasper {
    type Plan = GraspPlan;

    fn start_episode(&mut self, _start: &EpisodeStart) {}

    fn consume(
        &mut self,
        map: &MapSnapshot,
        rejections: &Rejections,
        out: &Outbox<GraspPlan>,
    ) -> Result<(), IpcError> {
        let surface_points = map
            .voxels()
            .map_or(0, |v| count_surface_crossings(&map.geometry, v));
        out.send_with(|p| {
            p.header.episode = map.header.episode;
            p.header.seq = map.frame_seq;
            p.header.world_time_ns = map.header.world_time_ns;
            p.map_frame_seq = map.frame_seq;
            p.found = 0;
            p.pose = Pose::IDENTITY;
            p.surface_points = surface_points;
            p.rejections = *rejections;
            p.header.sent_mono_ns = monotonic_ns();
        })
    }
}

/// Runs the grasper until SIGINT/SIGTERM.
pub fn run(ctx: &StageContext) -> Result<(), Box<dyn std::error::Error>> {
    run_map_consumer(ctx, Stage::Grasper, &GRASP_PLAN, "evaluate", &mut Grasper)
}
