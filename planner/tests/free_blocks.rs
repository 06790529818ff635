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

#[test]
fn blocks_a_map_carries_at_the_truncation_pass_and_change_no_gain() {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    let volume = pcag_tests::fixtures::fused_clutter_map(&config, 1, 3);
    let g = volume.geometry();
    let classes = wire::truncated::TruncatedBlocks::of_voxels(volume.voxels(), g.truncation);
    let plain = MapView::new(g, volume.voxels()).expect("valid map");
    let carried = plain.with_truncated(&classes);
    let params = *NextBestView::new(&config).params();
    // Every block the map carries at the truncation is one the planner finds passed without
    // effect when it reads it, and it starts so classified.
    let mut scratch = Vec::new();
    let prefilled = FreeBlocks::new(&carried, &params, &mut scratch).classified();
    let at_truncation = (0..plain.layout().block_count())
        .filter(|&b| classes.get(b) == Some(true))
        .count();
    assert!(
        at_truncation > 20,
        "{at_truncation} blocks at the truncation"
    );
    assert_eq!(prefilled, (at_truncation, 0));
    let mut read = Vec::new();
    let mut by_reading = FreeBlocks::new(&plain, &params, &mut read);
    assert_eq!(
        by_reading.classified(),
        (0, 0),
        "a plain view carries no classes"
    );
    let sphere = ViewSphere::around_box(g.target_min, g.target_max, config.planner.radius_margin_m);
    let candidates = sphere.candidates(&config.planner);
    let mut scratch = Vec::new();
    let mut with = FreeBlocks::new(&carried, &params, &mut scratch);
    let (mut a, mut b) = (GainEvaluator::default(), GainEvaluator::default());
    for pose in &candidates {
        let kind = GainKind::AverageEntropy;
        let x = a.evaluate_with(&carried, &mut with, pose, kind, &params);
        let y = b.evaluate_with(&plain, &mut by_reading, pose, kind, &params);
        assert_eq!(x, y, "{pose:?}");
        assert_eq!(x.gain.to_bits(), y.gain.to_bits());
    }
    // The blocks the rays read were classified alike with or without the carried classes.
    assert!(by_reading.classified().0 > 20);
    for (b, class) in read.iter().enumerate() {
        if classes.get(b) == Some(true) {
            assert_ne!(
                *class, 2,
                "block {b} at the truncation classified as not passed"
            );
        }
    }
}
