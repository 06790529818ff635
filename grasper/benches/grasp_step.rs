//! One grasp step (surface points, pairs, eq. 20, finger contacts, collision check) on a
//! realistic map: clutter seed 1 fused from 4 views (as after a second of exploring), from 9,
//! and from 13 (with four low side views, as at a grasp decision), with Nguyen noise; each
//! with the transfer into the pre-grasp pose checked from the hand at the last view, as in the
//! pipeline, and (13 views) without it. None of these maps yields a grasp (the stricter check
//! waits for more views), so the transfer check itself is timed on seed 3 from 13 views with the
//! approach left unchecked, where a grasp is found and its transfer checked.

use config::{Config, NoiseModel};
use criterion::{criterion_group, criterion_main, Criterion};
use grasper::evaluate::GraspEvaluator;
use pcag_core::map_view::MapView;
use wire::Setup;

fn bench(c: &mut Criterion) {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    for (seed, views, check_approach) in [(1, 3, true), (1, 8, true), (1, 12, true), (3, 12, false)]
    {
        config.grasper.check_approach = check_approach;
        let (volume, camera) =
            pcag_tests::fixtures::fused_map_and_camera(&config, Setup::Clutter, seed, views);
        let hand = pcag_core::hand::hand_of_camera(&camera);
        let map = MapView::new(volume.geometry(), volume.voxels()).expect("valid map");
        let mut evaluator = GraspEvaluator::new(&config.grasper);
        let step = evaluator.evaluate_from(&map, Some(&hand), None);
        eprintln!(
        "seed {seed}, {} views: {} surface points, {} pairs, {} open to eq. 20, {} poses rejected at the finger contacts, {} at the transfer, {} collision-free, best P {:.3}, highest P {:.3}",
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
        let name = if check_approach {
            format!("grasp step, clutter map from {} views", views + 1)
        } else {
            format!(
                "grasp step, clutter seed {seed} from {} views, approach unchecked, one transfer",
                views + 1
            )
        };
        c.bench_function(&name, |b| {
            b.iter(|| evaluator.evaluate_from(&map, Some(&hand), None))
        });
        if views == 12 && check_approach {
            c.bench_function(
                "grasp step, clutter map from 13 views, transfer unchecked",
                |b| b.iter(|| evaluator.evaluate(&map)),
            );
            // All its passing pairs are checked: what a helper thread gains on a free core.
            let mut two = GraspEvaluator::new(&config::GrasperConfig {
                threads: 2,
                ..config.grasper.clone()
            });
            c.bench_function("grasp step, clutter map from 13 views, 2 threads", |b| {
                b.iter(|| two.evaluate_from(&map, Some(&hand), None))
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
