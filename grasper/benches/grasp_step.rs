//! One grasp step (surface points, pairs, eq. 20, collision check) on a realistic map: clutter
//! seed 1 fused from four views with Nguyen noise, as after a second of exploring.

use criterion::{criterion_group, criterion_main, Criterion};
use grasper::evaluate::GraspEvaluator;
use shm_types::config::{Config, NoiseModel};
use shm_types::map_view::MapView;

fn bench(c: &mut Criterion) {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    let volume = pcag_tests::fixtures::fused_clutter_map(&config, 1);
    let map = MapView::new(volume.geometry(), volume.voxels()).expect("valid map");
    let mut evaluator = GraspEvaluator::new(&config.grasper);
    let step = evaluator.evaluate(&map);
    eprintln!(
        "{} surface points, {} pairs, {} passing, {} collision-free, best P {:.3}, highest P {:.3}",
        step.surface_points,
        step.pairs,
        step.passing,
        step.collision_free,
        step.best.map_or(0.0, |g| g.probability),
        step.highest_probability
    );
    c.bench_function("grasp step, clutter map from 4 views", |b| {
        b.iter(|| evaluator.evaluate(&map))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
