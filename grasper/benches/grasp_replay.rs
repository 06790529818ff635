//! Grasp steps replayed on maps the pipeline recorded (`[grasper] record_steps_over_ms`): the
//! slow steps of a run, run again one after another in this process, so that a change to the
//! step's tail can be timed on the maps that make it, A against B, without the pipeline's noise.
//! Each step starts as the first of an episode (what a step keeps for the next maps would
//! flatter a step run again on its own map); `--bench grasp_sequence` times steps in order.
//!
//! `PCAG_GRASP_MAPS=<run>/hist/grasp-maps cargo bench -p grasper --bench grasp_replay`; the
//! run's `config.toml` (two folders up) configures the evaluator when it is there. Each map's
//! step is first timed alone (the fastest of five) and the spread printed with what the step
//! found; then one iteration is a step on every map in turn.

use criterion::{criterion_group, criterion_main, Criterion};
use grasper::evaluate::GraspEvaluator;
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn bench(c: &mut Criterion) {
    let Some(dir) = std::env::var_os("PCAG_GRASP_MAPS").map(PathBuf::from) else {
        eprintln!(
            "grasp_replay: nothing to replay; set PCAG_GRASP_MAPS to a folder of maps recorded \
             with [grasper] record_steps_over_ms"
        );
        return;
    };
    let config = grasper::record::run_config(&dir).unwrap_or_else(|e| panic!("{e}"));
    let maps = grasper::record::read_dir(&dir).unwrap_or_else(|e| panic!("{e}"));
    assert!(!maps.is_empty(), "no .map files in {}", dir.display());
    let mut evaluator = GraspEvaluator::new(&config.grasper).with_reach(config.robot.reach());
    let mut timed: Vec<(Duration, &str, bool, u32, u32)> = maps
        .iter()
        .map(|(name, map)| {
            let mut fastest = Duration::MAX;
            let mut step = Default::default();
            for _ in 0..5 {
                evaluator.forget_earlier_maps();
                let start = Instant::now();
                step = evaluator.evaluate_snapshot(map);
                fastest = fastest.min(start.elapsed());
            }
            let step: grasper::evaluate::GraspStep = step;
            (
                fastest,
                name.as_str(),
                step.best.is_some(),
                step.contact_rejected,
                step.pairs_checked,
            )
        })
        .collect();
    timed.sort_by_key(|t| t.0);
    let ms = |k: usize| timed[k].0.as_secs_f64() * 1e3;
    let n = timed.len();
    eprintln!(
        "{n} maps, one step each (fastest of 5), ms: min {:.2}, p50 {:.2}, p90 {:.2}, max {:.2}, sum {:.1}; {} with a grasp, {} pairs' approaches checked, {} poses rejected at the finger contacts",
        ms(0),
        ms(n / 2),
        ms(n * 9 / 10),
        ms(n - 1),
        timed.iter().map(|t| t.0.as_secs_f64()).sum::<f64>() * 1e3,
        timed.iter().filter(|t| t.2).count(),
        timed.iter().map(|t| t.4).sum::<u32>(),
        timed.iter().map(|t| t.3).sum::<u32>(),
    );
    c.bench_function(&format!("grasp steps on {n} recorded maps"), |b| {
        b.iter(|| {
            for (_, map) in &maps {
                evaluator.forget_earlier_maps();
                std::hint::black_box(evaluator.evaluate_snapshot(map));
            }
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
