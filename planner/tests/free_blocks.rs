//! Skipping the voxels of blocks that a ray passes without effect changes no view's gain: on a
//! fused clutter map, every candidate evaluated with the free blocks learnt by the views
//! before it gives the gain, counts and steps of a fresh evaluation, bit for bit, for each kind
//! of gain.

use config::{Config, NoiseModel};
use pcag_core::map_view::MapView;
use planner::candidates::ViewSphere;
use planner::gain::{FreeBlocks, GainEvaluator, GainKind};
use planner::nbv::NextBestView;

#[test]
fn free_blocks_change_no_gain() {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    let volume = pcag_tests::fixtures::fused_clutter_map(&config, 1, 3);
    let map = MapView::new(volume.geometry(), volume.voxels()).expect("valid map");
    let params = *NextBestView::new(&config).params();
    let p = &config.planner;
    let g = map.geometry();
    let sphere = ViewSphere::around_box(g.target_min, g.target_max, p.radius_margin_m);
    let candidates = sphere.candidates(p);
    assert!(candidates.len() >= 8);
    for kind in [
        GainKind::AverageEntropy,
        GainKind::SummedEntropy,
        GainKind::RearSide,
    ] {
        let mut scratch = Vec::new();
        let mut blocks = FreeBlocks::new(&map, &params, &mut scratch);
        let (mut shared, mut fresh) = (GainEvaluator::default(), GainEvaluator::default());
        for pose in &candidates {
            let a = shared.evaluate_with(&map, &mut blocks, pose, kind, &params);
            let b = fresh.evaluate(&map, pose, kind, &params);
            assert_eq!(a.gain.to_bits(), b.gain.to_bits(), "{kind:?} {pose:?}");
            assert_eq!(a, b, "{kind:?}");
            assert!(a.rays > 0 && a.steps > 0, "{kind:?}: {a:?}");
        }
        let (free, other) = blocks.classified();
        assert!(
            free > 100 && other > 20,
            "{kind:?}: free {free}, not free {other}"
        );
    }
}
