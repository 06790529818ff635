//! One planning step (16 candidates, default ray image) on a realistic map: a clutter scene
//! fused from the start view and three views on the sphere, as after a second of exploring.

use config::{Config, NoiseModel, PlannerPolicy};
use criterion::{criterion_group, criterion_main, Criterion};
use pcag_core::map_view::MapView;
use planner::nbv::NextBestView;
use rand::SeedableRng;

fn bench(c: &mut Criterion) {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    let volume = pcag_tests::fixtures::fused_clutter_map(&config, 1, 3);
    let map = MapView::new(volume.geometry(), volume.voxels()).expect("valid map");
    let camera = sim::world::start_pose(&mut rand_chacha::ChaCha8Rng::seed_from_u64(0), 0.0);
    for policy in [
        PlannerPolicy::AverageEntropy,
        PlannerPolicy::SummedEntropy,
        PlannerPolicy::RearSide,
    ] {
        config.planner.policy = policy;
        let mut nbv = NextBestView::new(&config);
        let plan = nbv.plan(&map, &camera, None);
        eprintln!(
            "{policy:?}: chosen {}, {} rays, {} voxels, {} steps",
            plan.chosen, plan.totals.rays, plan.totals.voxels, plan.totals.steps
        );
        c.bench_function(&format!("plan 16 views, {policy:?}"), |b| {
            b.iter(|| nbv.plan(&map, &camera, None).chosen)
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
