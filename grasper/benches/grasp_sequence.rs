//! Grasp steps on every map of a recorded run, in the order the grasper met them: what a step
//! keeps from the maps before it counts as it does in the pipeline.
//!
//! Record every map of a lockstep run (`[grasper] record_steps_over_ms = 0.001`,
//! `record_max_maps` above the run's steps), then
//! `PCAG_GRASP_MAPS=<run>/hist/grasp-maps cargo bench -p grasper --bench grasp_sequence`. The
//! run's `config.toml` (two folders up) configures the evaluator when it is there. A pass runs a
//! pair of fresh evaluators over the maps in turn, and they take turns on each map; the first
//! runs as the pipeline's does, the second without one thing (`PCAG_AGAINST`):
//! - `forgetting` (the default): it forgets what it learnt for the next maps (the probes' points,
//!   [`grasper::probe_memory`], and the quadratures, [`grasper::quadrature_memo`]);
//! - `unclassified`: it reads each map without the blocks' classes the map carries
//!   ([`wire::truncated`]), classifying the blocks itself as it meets them;
//! - `point_by_point`: it reads every hand point of the collision checks one by one, without
//!   passing runs of points in free blocks as a whole ([`grasper::point_runs`]);
//! - `one_thread`: the first runs with `[grasper] threads = 2` (its helper scoring pairs and
//!   checking approaches ahead, [`grasper::approach_queue`]), the second with one thread.
//!
//! `PCAG_PASSES` passes (3 unless set) give each step's fastest time. Printed: the spread of
//! both, and the ratios of their sums. `PCAG_IDLE_MS` sleeps that long before each step, as a
//! stage idles between maps in the pipeline (a core woken from idle can be slower than one kept
//! busy).

use grasper::evaluate::GraspEvaluator;
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    // `cargo bench` passes `--bench`; a plain `cargo test` builds the target and runs it with
    // no arguments, where there is nothing to time.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let Some(dir) = std::env::var_os("PCAG_GRASP_MAPS").map(PathBuf::from) else {
        eprintln!(
            "grasp_sequence: nothing to replay; set PCAG_GRASP_MAPS to a folder of maps recorded \
             with [grasper] record_steps_over_ms"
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
    let against = match std::env::var("PCAG_AGAINST").as_deref() {
        Err(_) | Ok("forgetting") => Against::Forgetting,
        Ok("unclassified") => Against::Unclassified,
        Ok("point_by_point") => Against::PointByPoint,
        Ok("one_thread") => Against::OneThread,
        Ok(other) => panic!(
            "PCAG_AGAINST: forgetting, unclassified, point_by_point or one_thread, not {other:?}"
        ),
    };
    let config = grasper::record::run_config(&dir).unwrap_or_else(|e| panic!("{e}"));
    let mut maps = grasper::record::read_dir(&dir).unwrap_or_else(|e| panic!("{e}"));
    assert!(!maps.is_empty(), "no .map files in {}", dir.display());
    // Two evaluators step through the maps side by side: the first as the pipeline's does, the
    // second without what `PCAG_AGAINST` names (the memory of earlier maps, the map's block
    // classes, hidden for its turn only, or the runs of hand points). They take turns on each map, first one then the
    // other, so the machine's drift falls on both alike.
    let mut fastest = [
        vec![f64::INFINITY; maps.len()],
        vec![f64::INFINITY; maps.len()],
    ];
    let mut found = [(0, 0, 0); 2];
    let mut quadratures = [(0, 0); 2];
    for _ in 0..passes.max(1) {
        let mut evaluators = [0, 1].map(|e| {
            let mut grasper = config.grasper.clone();
            if against == Against::OneThread {
                grasper.threads = if e == 0 { 2 } else { 1 };
            }
            GraspEvaluator::new(&grasper).with_reach(config.robot.reach())
        });
        if against == Against::PointByPoint {
            evaluators[1].read_every_point();
        }
        found = [(0, 0, 0); 2];
        for (k, (_, map)) in maps.iter_mut().enumerate() {
            let complete = map.truncated.complete;
            for turn in 0..2 {
                let e = (k + turn) % 2;
                let evaluator = &mut evaluators[e];
                match against {
                    _ if e == 0 => {}
                    Against::Forgetting => evaluator.forget_earlier_maps(),
                    Against::Unclassified => map.truncated.complete = 0,
                    Against::PointByPoint | Against::OneThread => {}
                }
                if let Some(idle) = idle {
                    std::thread::sleep(idle);
                }
                let start = Instant::now();
                let step = evaluator.evaluate_snapshot(map);
                fastest[e][k] = fastest[e][k].min(start.elapsed().as_secs_f64() * 1e3);
                map.truncated.complete = complete;
                found[e].0 += usize::from(step.best.is_some());
                found[e].1 += step.pairs_checked;
                found[e].2 += step.recalled;
            }
        }
        quadratures = evaluators.each_ref().map(|e| e.quadratures());
    }
    let (first, second, versus) = match against {
        Against::Unclassified => (
            "with the map's block classes",
            "classifying the blocks itself",
            "with the classes against without",
        ),
        Against::Forgetting => (
            "remembering earlier maps",
            "each step as an episode's first",
            "remembering against not",
        ),
        Against::PointByPoint => (
            "passing runs of hand points in free blocks",
            "reading every hand point",
            "runs against every point",
        ),
        Against::OneThread => ("two threads", "one thread", "two threads against one"),
    };
    for (fastest, (grasps, pairs_checked, recalled), (answered, computed), how) in [
        (&fastest[0], found[0], quadratures[0], first),
        (&fastest[1], found[1], quadratures[1], second),
    ] {
        let mut sorted = fastest.clone();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let at = |q: f64| sorted[((n as f64 * q) as usize).min(n - 1)];
        eprintln!(
            "{n} maps in sequence, {how}, each step's fastest of {passes} passes, ms: p50 {:.2}, \
             p90 {:.2}, p99 {:.2}, max {:.2}, sum {:.1}; {grasps} with a grasp, {pairs_checked} \
             pairs' approaches checked, {recalled} poses collided where they had, {answered} of \
             {} quadratures kept from the map before",
            at(0.5),
            at(0.9),
            at(0.99),
            sorted[n - 1],
            sorted.iter().sum::<f64>(),
            answered + computed,
        );
    }
    let ratios: Vec<f64> = fastest[0]
        .iter()
        .zip(&fastest[1])
        .map(|(a, b)| a / b)
        .collect();
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    let sum = |v: &[f64]| v.iter().sum::<f64>();
    eprintln!(
        "{versus}: sum {:.3}, median step {:.3}, slowest tenth (by the second) {:.3}",
        sum(&fastest[0]) / sum(&fastest[1]),
        sorted[sorted.len() / 2],
        {
            let mut order: Vec<usize> = (0..ratios.len()).collect();
            order.sort_by(|&a, &b| fastest[1][b].total_cmp(&fastest[1][a]));
            let tenth = &order[..order.len().div_ceil(10)];
            tenth.iter().map(|&k| fastest[0][k]).sum::<f64>()
                / tenth.iter().map(|&k| fastest[1][k]).sum::<f64>()
        }
    );
}

/// What the second evaluator goes without.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Against {
    Forgetting,
    Unclassified,
    PointByPoint,
    OneThread,
}
