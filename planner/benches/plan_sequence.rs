//! Planning steps on every map of a recorded run, in order: the maps as the planner met them in
//! the pipeline (block classes from the integrator, the camera where it was), not one fixture.
//!
//! Record every map of a lockstep run (`[grasper] record_steps_over_ms = 0.001`,
//! `record_max_maps` above the run's steps: the grasper gets the same maps as the planner), then
//! `PCAG_MAPS=<run>/hist/grasp-maps cargo bench -p planner --bench plan_sequence`. The run's
//! `config.toml` (two folders up) configures the planner when it is there. `PCAG_PASSES` passes
//! (3 unless set) give each step's fastest time. Printed: their spread and sum, the rays and
//! steps, and a digest of every plan's chosen view and gains, so that two builds can be shown
//! to plan alike as well as timed against each other, and the time of each episode's start,
//! where the planner learns its candidates' rays, apart. `PCAG_IDLE_MS` sleeps that long before
//! each plan, as a stage idles between maps in the pipeline (a core woken from idle can be
//! slower than one kept busy).

use pcag_core::map_view::MapView;
use planner::nbv::NextBestView;
use std::hash::{Hash, Hasher};
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    // `cargo bench` passes `--bench`; a plain `cargo test` builds the target and runs it with
    // no arguments, where there is nothing to time.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let Some(dir) = std::env::var_os("PCAG_MAPS").map(PathBuf::from) else {
        eprintln!(
            "plan_sequence: nothing to replay; set PCAG_MAPS to a folder of maps recorded with \
             [grasper] record_steps_over_ms"
        );
        return;
    };
    let passes: usize = std::env::var("PCAG_PASSES")
        .ok()
        .map(|p| p.parse().expect("PCAG_PASSES: a number of passes"))
        .unwrap_or(3);
    let idle = std::env::var("PCAG_IDLE_MS").ok().map(|ms| {
        std::time::Duration::from_millis(ms.parse().expect("PCAG_IDLE_MS: milliseconds"))
    });
    let config = grasper::record::run_config(&dir).unwrap_or_else(|e| panic!("{e}"));
    let maps = grasper::record::read_dir(&dir).unwrap_or_else(|e| panic!("{e}"));
    assert!(!maps.is_empty(), "no .map files in {}", dir.display());
    let mut fastest = vec![f64::INFINITY; maps.len()];
    let (mut rays, mut steps) = (0u64, 0u64);
    let mut digest = std::collections::hash_map::DefaultHasher::new();
    // Each episode start's time (the candidates' rays learnt before the first map), every pass.
    let mut starts = Vec::new();
    for _ in 0..passes.max(1) {
        let mut nbv = NextBestView::new(&config);
        let mut episode = None;
        (rays, steps) = (0, 0);
        digest = Default::default();
        for (k, (name, map)) in maps.iter().enumerate() {
            let view = MapView::of_snapshot(map).unwrap_or_else(|| panic!("{name}: no map"));
            if episode != Some(map.header.episode) {
                let g = view.geometry();
                let start = Instant::now();
                nbv.start_episode(g.target_min, g.target_max);
                starts.push(start.elapsed().as_secs_f64() * 1e3);
                episode = Some(map.header.episode);
            }
            let camera = map.camera_pose.to_isometry();
            let joints = map.camera_joints.get();
            if let Some(idle) = idle {
                std::thread::sleep(idle);
            }
            let start = Instant::now();
            let plan = nbv.plan(&view, &camera, joints.as_ref());
            fastest[k] = fastest[k].min(start.elapsed().as_secs_f64() * 1e3);
            rays += u64::from(plan.totals.rays);
            steps += plan.totals.steps;
            plan.chosen.hash(&mut digest);
            for v in plan.views {
                v.gain.to_bits().hash(&mut digest);
                v.utility.to_bits().hash(&mut digest);
            }
        }
    }
    let mut sorted = fastest.clone();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let at = |q: f64| sorted[((n as f64 * q) as usize).min(n - 1)];
    eprintln!(
        "{n} maps in sequence, each plan's fastest of {passes} passes, ms: p50 {:.3}, p90 {:.3}, \
         p99 {:.3}, max {:.3}, sum {:.1}; {rays} rays, {steps} voxel steps; plans' digest {:016x}",
        at(0.5),
        at(0.9),
        at(0.99),
        sorted[n - 1],
        sorted.iter().sum::<f64>(),
        digest.finish(),
    );
    starts.sort_by(f64::total_cmp);
    if let (Some(first), Some(last)) = (starts.first(), starts.last()) {
        eprintln!(
            "{} episode starts (rays learnt before the first map), ms: fastest {first:.3}, \
             median {:.3}, slowest {last:.3}",
            starts.len(),
            starts[starts.len() / 2],
        );
    }
}
