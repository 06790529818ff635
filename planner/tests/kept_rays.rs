//! A view's rays kept from map to map change no gain: on clutter maps fused from one, two and
//! three views in turn, every candidate evaluated with the rays it kept from the maps before
//! gives the gain, counts and steps of the plain definition (every pixel's ray, every voxel
//! read, [`planner::raycast::traverse`]), bit for bit, for each kind of gain.

use config::{Config, NoiseModel};
use core::ops::ControlFlow;
use core::sync::atomic::AtomicBool;
use nalgebra::{Isometry3, Vector3};
use pcag_core::map_view::MapView;
use planner::candidates::ViewSphere;
use planner::gain::{FreeBlocks, GainEvaluator, GainKind, GainParams, ViewGain};
use planner::nbv::NextBestView;
use planner::raycast::{intersect_box, traverse};
use planner::view_rays::ViewRays;
use std::collections::HashSet;

/// The gain of eq. 7 and its ablations as `planner::gain` defines them, from scratch.
fn plain_gain(map: &MapView, pose: &Isometry3<f64>, kind: GainKind, p: &GainParams) -> ViewGain {
    let g = map.geometry();
    let side = map.side();
    let layout = map.layout();
    let unit2 = p.entropy_unit_m * p.entropy_unit_m;
    let entropy = |variance: f64| {
        0.5 * (2.0 * core::f64::consts::PI * core::f64::consts::E * variance / unit2).ln_1p()
    };
    let free_mu = (p.free_space_margin * g.truncation) as f32;
    let target = map.target_range();
    let (box_lo, box_hi) = (map.to_grid(g.target_min), map.to_grid(g.target_max));
    let origin = map.to_grid(pose.translation.vector.into());
    let (w, h) = (p.ray_width, p.ray_height);
    let f = 0.5 * h as f64 / (0.5 * p.vertical_fov_rad).tan();
    let (cx, cy) = (0.5 * w as f64, 0.5 * h as f64);
    let mut out = ViewGain::default();
    let (mut sum, mut seen) = (0.0, HashSet::new());
    for v in 0..h {
        for u in 0..w {
            let cam = Vector3::new((u as f64 + 0.5 - cx) / f, (v as f64 + 0.5 - cy) / f, 1.0);
            let d = pose.rotation * cam.normalize();
            let dir = [d.x, d.y, d.z];
            let Some((_, box_exit)) = intersect_box(origin, dir, box_lo, box_hi) else {
                continue;
            };
            let Some((t0, t1)) = intersect_box(origin, dir, [0.0; 3], [side as f64; 3]) else {
                continue;
            };
            out.rays += 1;
            let mut behind = false;
            out.steps += traverse(
                origin,
                dir,
                t0,
                t1.min(box_exit),
                side,
                |_| false,
                |q| {
                    let i = layout.flat_index(q[0], q[1], q[2]);
                    let voxel = &map.voxels()[i];
                    let observed = voxel.weight > 0.0;
                    let surface = observed && voxel.mu <= 0.0;
                    let in_box = target.contains(q);
                    if kind == GainKind::RearSide {
                        if surface {
                            behind = true;
                        } else if behind && !observed && in_box && seen.insert(i) {
                            out.voxels += 1;
                        }
                        return ControlFlow::Continue(());
                    }
                    let h = if !observed {
                        Some(entropy(p.unobserved_std_m.powi(2)))
                    } else if voxel.mu < free_mu {
                        Some(entropy(1.0 / voxel.weight as f64))
                    } else {
                        None
                    };
                    if let (true, Some(h)) = (in_box, h) {
                        if seen.insert(i) {
                            out.voxels += 1;
                            sum += h;
                        }
                    }
                    if surface || (in_box && !observed) {
                        ControlFlow::Break(())
                    } else {
                        ControlFlow::Continue(())
                    }
                },
            );
        }
    }
    out.gain = match kind {
        GainKind::AverageEntropy if out.voxels > 0 => sum / out.voxels as f64,
        GainKind::AverageEntropy => 0.0,
        GainKind::SummedEntropy => sum,
        GainKind::RearSide => out.voxels as f64,
    };
    out
}

#[test]
fn rays_kept_from_earlier_maps_change_no_gain() {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    let params = *NextBestView::new(&config).params();
    let maps: Vec<_> = (1..=3)
        .map(|views| pcag_tests::fixtures::fused_clutter_map(&config, 1, views))
        .collect();
    let first = MapView::new(maps[0].geometry(), maps[0].voxels()).expect("valid map");
    let g = first.geometry();
    let sphere = ViewSphere::around_box(g.target_min, g.target_max, config.planner.radius_margin_m);
    let candidates = sphere.candidates(&config.planner);
    assert!(candidates.len() >= 8);
    let never = AtomicBool::new(false);
    for kind in [
        GainKind::AverageEntropy,
        GainKind::SummedEntropy,
        GainKind::RearSide,
    ] {
        let mut kept: Vec<ViewRays> = candidates.iter().map(|_| ViewRays::default()).collect();
        let mut evaluator = GainEvaluator::default();
        let mut changed = 0;
        for (m, volume) in maps.iter().enumerate() {
            let map = MapView::new(volume.geometry(), volume.voxels()).expect("valid map");
            let mut scratch = Vec::new();
            let mut blocks = FreeBlocks::new(&map, &params, &mut scratch);
            for (pose, rays) in candidates.iter().zip(&mut kept) {
                let got = evaluator
                    .evaluate_view(&map, &mut blocks, rays, pose, kind, &params, &never)
                    .expect("never stopped");
                let expected = plain_gain(&map, pose, kind, &params);
                assert_eq!(
                    got.gain.to_bits(),
                    expected.gain.to_bits(),
                    "{kind:?} map {m}"
                );
                assert_eq!(got, expected, "{kind:?} map {m}");
                assert!(got.rays > 0 && got.voxels > 0, "{kind:?} map {m}: {got:?}");
                if m > 0 {
                    let before = MapView::new(maps[m - 1].geometry(), maps[m - 1].voxels())
                        .expect("valid map");
                    changed += usize::from(plain_gain(&before, pose, kind, &params) != got);
                }
            }
        }
        // The maps differ where the candidates look: the kept rays met new voxels.
        assert!(
            changed > 4,
            "{kind:?}: {changed} gains changed between maps"
        );
    }
}
