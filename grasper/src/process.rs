//! The grasper process: for every MapSnapshot (read in place) it runs one grasp step and
//! publishes a GraspPlan with the best collision-free grasp passing eq. 20, or "no grasp", and
//! the counts of every stage of the step.

use crate::evaluate::GraspEvaluator;
use runtime::clock::monotonic_ns;
use runtime::ipc::{IpcError, Outbox};
use runtime::stage::{run_map_consumer, MapConsumer, StageContext};
use std::path::PathBuf;
use wire::services::{Stage, GRASP_PLAN};
use wire::{EpisodeStart, GraspPlan, MapSnapshot, Pose, Rejections};

struct Grasper {
    evaluator: GraspEvaluator,
    recorder: Option<Recorder>,
}

/// Writes the maps of slow steps ([`crate::record`]).
struct Recorder {
    dir: PathBuf,
    over_ns: u64,
    restart: u32,
    /// Maps written so far, and at most.
    written: u32,
    max: u32,
}

impl Recorder {
    /// The recorder of `ctx`'s configuration, if it asks for one and has an output folder.
    fn of(ctx: &StageContext) -> Option<Self> {
        let over_ms = ctx.config.grasper.record_steps_over_ms;
        let out = ctx.out_dir.as_ref().filter(|_| over_ms > 0.0)?;
        Some(Self {
            dir: out.join("grasp-maps"),
            over_ns: (over_ms * 1e6) as u64,
            restart: ctx.restart,
            written: 0,
            max: ctx.config.grasper.record_max_maps,
        })
    }

    /// Writes `map` if its step took longer than the threshold, up to the most it writes.
    fn step_took(&mut self, map: &MapSnapshot, elapsed_ns: u64) {
        if elapsed_ns <= self.over_ns || self.written >= self.max {
            return;
        }
        self.written += 1;
        let name = format!(
            "r{}-e{}-u{}-s{}.map",
            self.restart, map.header.episode, map.update_index, map.header.seq
        );
        let written = std::fs::create_dir_all(&self.dir)
            .and_then(|()| crate::record::write(&self.dir.join(&name), map));
        if let Err(e) = written {
            eprintln!("grasper: recording {name} in {}: {e}", self.dir.display());
        }
    }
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
        let start = monotonic_ns();
        let step = self.evaluator.evaluate_snapshot(map);
        let took = monotonic_ns().saturating_sub(start);
        let sent = out.send_with(|p| {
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
        });
        // After the plan is out: the write takes milliseconds.
        if let Some(recorder) = &mut self.recorder {
            recorder.step_took(map, took);
        }
        sent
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
        recorder: Recorder::of(ctx),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_steps_over_the_threshold_are_recorded_up_to_the_cap() {
        let dir = tempfile::tempdir().unwrap();
        let mut recorder = Recorder {
            dir: dir.path().join("grasp-maps"),
            over_ns: 5_000_000,
            restart: 1,
            written: 0,
            max: 3,
        };
        // SAFETY: MapSnapshot is `wire::ZeroValid`.
        let mut map: Box<MapSnapshot> = unsafe { Box::new_zeroed().assume_init() };
        map.header.episode = 3;
        for update in 0..10 {
            map.update_index = update;
            // Every other step is slow; the one at the threshold is not.
            let took = if update % 2 == 0 {
                5_000_001
            } else {
                5_000_000
            };
            recorder.step_took(&map, took);
        }
        let mut names: Vec<String> = std::fs::read_dir(&recorder.dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(
            names,
            ["r1-e3-u0-s0.map", "r1-e3-u2-s0.map", "r1-e3-u4-s0.map"]
        );
        let back = crate::record::read(&recorder.dir.join("r1-e3-u2-s0.map")).unwrap();
        assert_eq!(back.update_index, 2);
    }
}
