//! One grasp step (surface points, pairs, eq. 20, finger contacts, collision check) on a
//! realistic map: clutter seed 1 fused from 4 views (as after a second of exploring), from 9,
//! and from 13 (with four low side views, as at a grasp decision), with Nguyen noise; each
//! with the transfer into the pre-grasp pose checked from the hand at the last view, as in the
//! pipeline, and (13 views) without it.

use config::{Config, NoiseModel};
use criterion::{criterion_group, criterion_main, Criterion};
use grasper::evaluate::GraspEvaluator;
use pcag_core::map_view::MapView;
use wire::Setup;

fn bench(c: &mut Criterion) {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    for views in [3, 8, 12] {
        let (volume, camera) =
            pcag_tests::fixtures::fused_map_and_camera(&config, Setup::Clutter, 1, views);
        let hand = pcag_core::hand::hand_of_camera(&camera);
        let map = MapView::new(volume.geometry(), volume.voxels()).expect("valid map");
        let mut evaluator = GraspEvaluator::new(&config.grasper);
        let step = evaluator.evaluate_from(&map, Some(&hand));
        eprintln!(
        "{} views: {} surface points, {} pairs, {} passing, {} poses rejected at the finger contacts, {} at the transfer, {} collision-free, best P {:.3}, highest P {:.3}",
        views + 1,
        step.surface_points,
        step.pairs,
        step.passing,
        step.contact_rejected,
        step.transfer_rejected,
        step.collision_free,
        step.best.map_or(0.0, |g| g.probability),
        step.highest_probability
    );
        c.bench_function(
            &format!("grasp step, clutter map from {} views", views + 1),
            |b| b.iter(|| evaluator.evaluate_from(&map, Some(&hand))),
        );
        if views == 12 {
            c.bench_function(
                "grasp step, clutter map from 13 views, transfer unchecked",
                |b| b.iter(|| evaluator.evaluate(&map)),
            );
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
