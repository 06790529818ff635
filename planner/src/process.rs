//! The planner process: for every MapSnapshot (read in place) it publishes a ViewPlan with
//! every candidate's pose, gain, cost and utility and the chosen next-best view.

use crate::nbv::NextBestView;
use pcag_core::map_view::MapView;
use runtime::clock::monotonic_ns;
use runtime::ipc::{IpcError, Outbox};
use runtime::stage::{run_map_consumer, MapConsumer, StageContext};
use wire::services::{Stage, VIEW_PLAN};
use wire::{
    EpisodeStart, MapSnapshot, Pose, Rejections, ViewCandidate, ViewPlan, MAX_VIEW_CANDIDATES,
};

/// The planner of one process.
struct Planner {
    nbv: NextBestView,
    policy: u32,
}

impl MapConsumer for Planner {
    type Plan = ViewPlan;

    fn start_episode(&mut self, start: &EpisodeStart) {
        self.nbv.start_episode(start.target_min, start.target_max);
    }

    fn consume(
        &mut self,
        map: &MapSnapshot,
        rejections: &Rejections,
        out: &Outbox<ViewPlan>,
    ) -> Result<(), IpcError> {
        let Some(view) = MapView::of_snapshot(map) else {
            // run_map_consumer has rejected (and counted) maps with an invalid geometry, and a
            // snapshot always holds the voxels of a valid one.
            return Ok(());
        };
        let joints = map.camera_joints.get();
        let plan = self
            .nbv
            .plan(&view, &map.camera_pose.to_isometry(), joints.as_ref());
        let policy = self.policy;
        out.send_with(|p| {
            p.header.episode = map.header.episode;
            p.header.seq = map.frame_seq;
            p.header.world_time_ns = map.header.world_time_ns;
            p.map_frame_seq = map.frame_seq;
            p.view_index = map.update_index;
            p.candidate_count = plan.views.len().min(MAX_VIEW_CANDIDATES) as u32;
            p.chosen = plan.chosen as u32;
            p.policy = policy;
            p.look_at = plan.sphere.centre.into();
            p.radius = plan.sphere.radius;
            p.camera_pose = map.camera_pose;
            p.box_entropy = plan.box_entropy;
            p.rays = plan.totals.rays;
            p.voxels = plan.totals.voxels;
            p.unreachable = plan.unreachable as u32;
            p.rejections = *rejections;
            p.map_rejections = map.rejections;
            for (slot, v) in p.candidates.iter_mut().zip(plan.views) {
                *slot = ViewCandidate {
                    pose: Pose::from_isometry(&v.pose),
                    gain: v.gain,
                    cost: v.cost,
                    utility: v.utility,
                };
            }
            p.header.sent_mono_ns = monotonic_ns();
        })
    }

    fn malformed(&self, map: &MapSnapshot, index: u64, p: &mut ViewPlan) {
        // A plausible plan towards a pose half a metre above the map's camera, then broken.
        let mut far = map.camera_pose;
        far.position[2] += 0.5;
        p.header.episode = map.header.episode;
        p.header.seq = map.frame_seq;
        p.header.world_time_ns = map.header.world_time_ns;
        p.map_frame_seq = map.frame_seq;
        p.view_index = map.update_index;
        p.candidate_count = 1;
        p.look_at = map.camera_pose.position;
        p.radius = 0.3;
        p.camera_pose = map.camera_pose;
        p.candidates[0].pose = far;
        match index % 4 {
            0 => p.candidates[0].pose.position[0] = f64::NAN,
            1 => p.chosen = 7,
            2 => p.header.episode += 1_000,
            _ => p.map_frame_seq += 1_000_000,
        }
        p.header.sent_mono_ns = monotonic_ns();
    }
}

/// Runs the planner until SIGINT/SIGTERM.
pub fn run(ctx: &StageContext) -> Result<(), Box<dyn std::error::Error>> {
    runtime::realtime::apply(
        "planner",
        &runtime::realtime::RealtimeOptions::stage(
            ctx.config.planner.cpu,
            ctx.config.planner.sched_fifo_priority,
        ),
    );
    let mut planner = Planner {
        nbv: NextBestView::new(&ctx.config),
        policy: ctx.config.planner.policy as u32,
    };
    let inject = ctx.config.planner.inject_bad_plan_every;
    run_map_consumer(
        ctx,
        Stage::Planner,
        &VIEW_PLAN,
        "plan",
        inject,
        &mut planner,
    )
}
