//! Grasp steps replayed on maps the pipeline recorded (`[grasper] record_steps_over_ms`): the
//! slow steps of a run, run again one after another in this process, so that a change to the
//! step's tail can be timed on the maps that make it, A against B, without the pipeline's noise.
//!
//! `PCAG_GRASP_MAPS=<run>/hist/grasp-maps cargo bench -p grasper --bench grasp_replay`; the
//! run's `config.toml` (two folders up) configures the evaluator when it is there. Each map's
//! step is first timed alone (the fastest of five) and the spread printed with what the step
//! found; then one iteration is a step on every map in turn.

use config::Config;
use criterion::{criterion_group, criterion_main, Criterion};
use grasper::evaluate::GraspEvaluator;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use wire::MapSnapshot;

/// The recorded maps of `dir`, in name order.
fn maps_in(dir: &Path) -> Vec<(String, Box<MapSnapshot>)> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "map"))
        .collect();
    paths.sort();
    paths
        .iter()
        .map(|p| {
            let name = p.file_name().unwrap_or_default().to_string_lossy().into();
            (
                name,
                grasper::record::read(p).unwrap_or_else(|e| panic!("{e}")),
            )
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let Some(dir) = std::env::var_os("PCAG_GRASP_MAPS").map(PathBuf::from) else {
        eprintln!(
            "grasp_replay: nothing to replay; set PCAG_GRASP_MAPS to a folder of maps recorded \
             with [grasper] record_steps_over_ms"
        );
        return;
    };
    let run_config = dir.join("../../config.toml");
    let config = if run_config.exists() {
        Config::from_file(&run_config).unwrap_or_else(|e| panic!("{}: {e}", run_config.display()))
    } else {
        Config::default()
    };
    let maps = maps_in(&dir);
    assert!(!maps.is_empty(), "no .map files in {}", dir.display());
    let mut evaluator = GraspEvaluator::new(&config.grasper).with_reach(config.robot.reach());
    let mut timed: Vec<(Duration, &str, bool, u32, u32)> = maps
        .iter()
        .map(|(name, map)| {
            let mut fastest = Duration::MAX;
            let mut step = Default::default();
            for _ in 0..5 {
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
