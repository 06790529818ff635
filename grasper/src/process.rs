//! The grasper process: for every MapSnapshot (read in place) it runs one grasp step and
//! publishes a GraspPlan with the best collision-free grasp passing eq. 20, or "no grasp", and
//! the counts of every stage of the step.

use crate::evaluate::GraspEvaluator;
use pcag_core::map_view::MapView;
use runtime::clock::monotonic_ns;
use runtime::ipc::{IpcError, Outbox};
use runtime::stage::{run_map_consumer, MapConsumer, StageContext};
use wire::services::{Stage, GRASP_PLAN};
use wire::{EpisodeStart, GraspPlan, MapSnapshot, Pose, Rejections};

struct Grasper {
    evaluator: GraspEvaluator,
}

impl MapConsumer for Grasper {
    type Plan = GraspPlan;

    fn start_episode(&mut self, _start: &EpisodeStart) {}

    fn consume(
        &mut self,
        map: &MapSnapshot,
        rejections: &Rejections,
        out: &Outbox<GraspPlan>,
    ) -> Result<(), IpcError> {
        // The hand was where the map's last frame was taken from; the controller starts the
        // transfer close to there (a policy period later at most).
        let hand = map
            .camera_pose
            .is_rigid()
            .then(|| pcag_core::hand::hand_of_camera(&map.camera_pose.to_isometry()));
        let arm = map.camera_joints.get();
        let step = MapView::of_snapshot(map)
            .map(|view| {
                self.evaluator
                    .evaluate_from(&view, hand.as_ref(), arm.as_ref())
            })
            .unwrap_or_default();
        out.send_with(|p| {
            p.header.episode = map.header.episode;
            p.header.seq = map.frame_seq;
            p.header.world_time_ns = map.header.world_time_ns;
            p.map_frame_seq = map.frame_seq;
            match step.best {
                Some(g) => {
                    p.found = 1;
                    p.pose = Pose::from_isometry(&g.pose);
                    p.width = g.width;
                    p.probability = g.probability;
                }
                None => {
                    p.found = 0;
                    p.pose = Pose::IDENTITY;
                    p.width = 0.0;
                    p.probability = 0.0;
                }
            }
            p.surface_points = step.surface_points;
            p.pairs = step.pairs;
            p.passing = step.passing;
            p.collision_free = step.collision_free;
            p.unreachable = step.unreachable;
            p.rejections = *rejections;
            p.header.sent_mono_ns = monotonic_ns();
        })
    }

    fn malformed(&self, map: &MapSnapshot, index: u64, p: &mut GraspPlan) {
        // A grasp good enough to be executed at once, then broken.
        p.header.episode = map.header.episode;
        p.header.seq = map.frame_seq;
        p.header.world_time_ns = map.header.world_time_ns;
        p.map_frame_seq = map.frame_seq;
        p.found = 1;
        p.pose = map.camera_pose;
        p.width = 0.04;
        p.probability = 0.99;
        match index % 4 {
            0 => p.probability = 7.0,
            1 => p.pose.orientation_xyzw = [f64::NAN; 4],
            2 => p.header.episode += 1_000,
            _ => p.map_frame_seq += 1_000_000,
        }
        p.header.sent_mono_ns = monotonic_ns();
    }
}

/// Runs the grasper until SIGINT/SIGTERM.
pub fn run(ctx: &StageContext) -> Result<(), Box<dyn std::error::Error>> {
    runtime::realtime::apply(
        "grasper",
        &runtime::realtime::RealtimeOptions::stage(
            ctx.config.grasper.cpu,
            ctx.config.grasper.sched_fifo_priority,
        ),
    );
    let mut grasper = Grasper {
        evaluator: GraspEvaluator::new(&ctx.config.grasper).with_reach(ctx.config.robot.reach()),
    };
    let inject = ctx.config.grasper.inject_bad_plan_every;
    run_map_consumer(
        ctx,
        Stage::Grasper,
        &GRASP_PLAN,
        "evaluate",
        inject,
        &mut grasper,
    )
}
