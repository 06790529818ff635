//! A planner with a helper thread (`[planner] threads = 2`) plans exactly as one without: on
//! fused clutter maps of several seeds and view counts, for every gain policy, each
//! candidate's gain, cost and utility, the chosen view and the raycasts' totals are the same
//! bit for bit, plan after plan (each thread's stamps and block classes carry over between
//! plans). A raycast told to stop gives up before its first ray.

use config::{Config, NoiseModel, PlannerPolicy};
use pcag_core::map_view::MapView;
use planner::candidates::ViewSphere;
use planner::gain::{FreeBlocks, GainEvaluator, GainKind};
use planner::nbv::{NextBestView, ScoredView};
use std::sync::atomic::AtomicBool;

/// A plan's scored views as bits, so that equal means bit for bit.
fn bits(views: &[ScoredView]) -> Vec<[u64; 4]> {
    views
        .iter()
        .map(|v| {
            [
                v.gain.to_bits(),
                v.cost.to_bits(),
                v.utility.to_bits(),
                u64::from(v.reachable),
            ]
        })
        .collect()
}

#[test]
fn a_planner_with_a_helper_thread_plans_as_one_without() {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    let maps: Vec<_> = [(1, 1), (1, 3), (2, 2), (4, 4)]
        .into_iter()
        .map(|(seed, views)| {
            pcag_tests::fixtures::fused_map_and_camera(&config, wire::Setup::Clutter, seed, views)
        })
        .collect();
    for policy in [
        PlannerPolicy::AverageEntropy,
        PlannerPolicy::SummedEntropy,
        PlannerPolicy::RearSide,
    ] {
        config.planner.policy = policy;
        config.planner.threads = 1;
        let mut alone = NextBestView::new(&config);
        config.planner.threads = 2;
        let mut helped = NextBestView::new(&config);
        let mut gains = 0;
        // Twice over the maps, so that scratch kept from another map is reused.
        for (volume, camera) in maps.iter().chain(&maps) {
            let map = MapView::new(volume.geometry(), volume.voxels()).expect("valid map");
            let a = alone.plan(&map, camera, None);
            let (a_views, a_chosen, a_totals) = (bits(a.views), a.chosen, a.totals);
            let b = helped.plan(&map, camera, None);
            assert_eq!(bits(b.views), a_views, "{policy:?}");
            assert_eq!((b.chosen, b.totals), (a_chosen, a_totals), "{policy:?}");
            assert_eq!(b.views.len(), 16);
            gains += b.views.iter().filter(|v| v.gain > 0.0).count();
        }
        assert!(
            gains > 64,
            "{policy:?}: only {gains} candidates with a gain"
        );
    }
}

#[test]
fn a_raycast_told_to_stop_gives_up_and_one_not_told_is_the_plain_one() {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    let volume = pcag_tests::fixtures::fused_clutter_map(&config, 1, 2);
    let map = MapView::new(volume.geometry(), volume.voxels()).expect("valid map");
    let params = *NextBestView::new(&config).params();
    let g = map.geometry();
    let sphere = ViewSphere::around_box(g.target_min, g.target_max, 0.3);
    let pose = sphere.candidates(&config.planner)[3];
    let kind = GainKind::AverageEntropy;
    let mut scratch = Vec::new();
    let mut blocks = FreeBlocks::new(&map, &params, &mut scratch);
    let mut evaluator = GainEvaluator::default();
    let stopped = AtomicBool::new(true);
    assert_eq!(
        evaluator.evaluate_until(&map, &mut blocks, &pose, kind, &params, &stopped),
        None
    );
    let going = AtomicBool::new(false);
    let until = evaluator.evaluate_until(&map, &mut blocks, &pose, kind, &params, &going);
    let plain = GainEvaluator::default().evaluate(&map, &pose, kind, &params);
    assert!(plain.rays > 0, "{plain:?}");
    assert_eq!(until, Some(plain));
}
