//! Information gain on constructed maps: what the average entropy prefers and why it beats a
//! binary known/unknown gain.

use config::PlannerConfig;
use nalgebra::{Isometry3, Vector3};
use pcag_core::map_view::MapView;
use planner::candidates::ViewSphere;
use planner::gain::{GainEvaluator, GainKind, GainParams};
use planner::nbv::box_entropy;
use wire::grid::{GridLayout, Voxel};
use wire::MapGeometry;

const SIDE: usize = 48;
const VOXEL: f64 = 0.005;
const TRUNC: f64 = 0.02;
const HALF: [f64; 3] = [0.03, 0.03, 0.05];
const CENTRE: [f64; 3] = [0.0, 0.0, 0.05];

fn geometry() -> MapGeometry {
    MapGeometry {
        origin: [-0.12, -0.12, -0.03],
        voxel_size: VOXEL,
        truncation: TRUNC,
        side: SIDE as u32,
        reserved: 0,
        target_min: core::array::from_fn(|a| CENTRE[a] - HALF[a]),
        target_max: core::array::from_fn(|a| CENTRE[a] + HALF[a]),
    }
}

/// Signed distance to a 0.06 × 0.06 × 0.1 m box standing on the table plane z = 0.
fn sdf(p: [f64; 3]) -> f64 {
    let q: [f64; 3] = core::array::from_fn(|a| (p[a] - CENTRE[a]).abs() - HALF[a]);
    let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
    let inside = q[0].max(q[1]).max(q[2]).min(0.0);
    (outside + inside).min(p[2])
}

/// A map of the box where `variance(p)` gives 1/W of an observed voxel at `p`, or `None` for
/// unobserved. Voxels deeper than the truncation inside the object stay unobserved, as in
/// real integration.
fn map(variance: impl Fn([f64; 3]) -> Option<f64>) -> Vec<Voxel> {
    let g = geometry();
    let layout = GridLayout::new(SIDE).unwrap();
    let mut voxels = vec![Voxel::default(); layout.voxel_count()];
    for z in 0..SIDE {
        for y in 0..SIDE {
            for x in 0..SIDE {
                let c = g.voxel_centre(x, y, z);
                let d = sdf(c);
                if d < -TRUNC {
                    continue;
                }
                if let Some(var) = variance(c) {
                    voxels[layout.flat_index(x, y, z)] = Voxel {
                        mu: d.min(TRUNC) as f32,
                        weight: (1.0 / var) as f32,
                        tau2: 0.0,
                        v: 0.0,
                    };
                }
            }
        }
    }
    voxels
}

fn params() -> GainParams {
    let c = PlannerConfig::default();
    GainParams {
        ray_width: c.ray_width as usize,
        ray_height: c.ray_height as usize,
        vertical_fov_rad: 55f64.to_radians(),
        entropy_unit_m: c.entropy_unit_m,
        unobserved_std_m: c.unobserved_std_m,
        free_space_margin: c.free_space_margin,
    }
}

fn candidates() -> Vec<Isometry3<f64>> {
    let g = geometry();
    ViewSphere::around_box(g.target_min, g.target_max, 0.3).candidates(&PlannerConfig::default())
}

fn gains(voxels: &[Voxel], kind: GainKind) -> Vec<f64> {
    let g = geometry();
    let view = MapView::new(&g, voxels).unwrap();
    let mut evaluator = GainEvaluator::default();
    candidates()
        .iter()
        .map(|pose| evaluator.evaluate(&view, pose, kind, &params()).gain)
        .collect()
}

fn argmax(v: &[f64]) -> usize {
    (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap()
}

/// Indices 0 and 8 are the candidates at azimuth 0 (the +x side), 4 and 12 at azimuth 180°.
const PLUS_X: [usize; 2] = [0, 8];
const MINUS_X: [usize; 2] = [4, 12];

const CLEAN: f64 = 0.25e-6; // 1/W = 0.25 mm²: many clean observations
const NOISY: f64 = 25e-6; // 1/W = 25 mm²: a noisy surface seen once or twice

#[test]
fn the_candidate_facing_the_unobserved_side_has_the_highest_average_entropy() {
    let half = map(|p| (p[0] <= 0.0).then_some(CLEAN));
    let g = gains(&half, GainKind::AverageEntropy);
    let best = argmax(&g);
    assert!(
        PLUS_X.contains(&best),
        "best {best}, gains {g:?}: the +x side is unobserved"
    );
    for (p, m) in PLUS_X.iter().zip(MINUS_X) {
        assert!(g[*p] > g[m] + 0.2, "+x {} vs −x {}", g[*p], g[m]);
    }
}

#[test]
fn once_that_side_is_observed_its_gain_drops() {
    let half = map(|p| (p[0] <= 0.0).then_some(CLEAN));
    let full = map(|_| Some(CLEAN));
    let before = gains(&half, GainKind::AverageEntropy);
    let after = gains(&full, GainKind::AverageEntropy);
    for i in PLUS_X {
        assert!(
            after[i] < 0.5 * before[i],
            "candidate {i}: {} before, {} after",
            before[i],
            after[i]
        );
    }
    let g = geometry();
    let (b0, b1) = (
        box_entropy(&MapView::new(&g, &half).unwrap(), &params()),
        box_entropy(&MapView::new(&g, &full).unwrap(), &params()),
    );
    assert!(b1 < b0, "box entropy {b0} → {b1}");
}

#[test]
fn a_noisy_observed_patch_outranks_a_clean_one_where_a_binary_gain_sees_no_difference() {
    let mixed = map(|p| Some(if p[0] > 0.0 { NOISY } else { CLEAN }));
    let g = gains(&mixed, GainKind::AverageEntropy);
    for (p, m) in PLUS_X.iter().zip(MINUS_X) {
        assert!(g[*p] > g[m], "noisy +x {} vs clean −x {}", g[*p], g[m]);
    }
    assert!(PLUS_X.contains(&argmax(&g)));
    // A known/unknown gain (rear side: unobserved voxels behind a surface) cannot tell them
    // apart: both sides are equally known.
    let binary = gains(&mixed, GainKind::RearSide);
    for (p, m) in PLUS_X.iter().zip(MINUS_X) {
        assert_eq!(binary[*p], binary[m]);
    }
}

#[test]
fn summed_entropy_grows_with_the_visible_set_and_rear_side_counts_hidden_voxels() {
    let half = map(|p| (p[0] <= 0.0).then_some(CLEAN));
    let g = geometry();
    let view = MapView::new(&g, &half).unwrap();
    let mut e = GainEvaluator::default();
    let pose = candidates()[0];
    let avg = e.evaluate(&view, &pose, GainKind::AverageEntropy, &params());
    let sum = e.evaluate(&view, &pose, GainKind::SummedEntropy, &params());
    assert!(avg.voxels > 0 && avg.rays > 0);
    assert_eq!(avg.voxels, sum.voxels, "same visible set");
    assert!((sum.gain - avg.gain * avg.voxels as f64).abs() < 1e-9 * sum.gain);
    // Seen from −x the rays stop at the observed −x face; behind it lie the object's
    // unobserved interior and the unobserved +x half of the box.
    let from_minus_x = candidates()[4];
    let rear = e.evaluate(&view, &from_minus_x, GainKind::RearSide, &params());
    assert!(rear.gain > 0.0 && rear.gain == rear.voxels as f64);
}

#[test]
fn a_candidate_looking_away_from_the_box_sees_nothing() {
    let full = map(|_| Some(CLEAN));
    let g = geometry();
    let view = MapView::new(&g, &full).unwrap();
    let eye = Vector3::new(0.0, 0.0, 0.4);
    let away = pcag_core::geometry::look_at(&eye, &Vector3::new(0.0, 0.0, 1.0));
    let out = GainEvaluator::default().evaluate(&view, &away, GainKind::AverageEntropy, &params());
    assert_eq!((out.rays, out.voxels, out.gain), (0, 0, 0.0));
}

#[test]
fn a_best_candidate_the_arm_cannot_reach_is_never_chosen() {
    use config::{Config, RobotModel};
    use pcag_core::arm::PANDA_READY;
    use planner::nbv::NextBestView;

    let half = map(|p| (p[0] <= 0.0).then_some(CLEAN));
    let g = geometry();
    let view = MapView::new(&g, &half).unwrap();
    let camera = candidates()[MINUS_X[0]];
    // Without an arm the unobserved +x side wins, although the camera is on the −x side.
    let mut free = NextBestView::new(&Config::default());
    let plan = free.plan(&view, &camera, None);
    assert!(PLUS_X.contains(&plan.chosen), "chose {}", plan.chosen);
    assert_eq!(plan.unreachable, 0);
    let best = plan.chosen;

    // The arm's base 0.75 m out on the −x side: the +x side is beyond its reach.
    let mut config = Config::default();
    config.robot.model = RobotModel::Panda;
    config.robot.base_position_m = [-0.75, 0.0, 0.0];
    config.robot.base_yaw_deg = 0.0;
    let reach = config.robot.reach().unwrap();
    let q = reach
        .camera_at(&PANDA_READY, &camera)
        .expect("the camera's own view is reachable");
    assert!(reach.camera_at(&q, &candidates()[best]).is_none());
    let mut arm = NextBestView::new(&config);
    let plan = arm.plan(&view, &camera, Some(&q));
    assert!(plan.unreachable > 0);
    assert!(plan.views[plan.chosen].reachable, "chose {}", plan.chosen);
    assert_ne!(plan.chosen, best);
    for (i, v) in plan.views.iter().enumerate() {
        assert_eq!(v.reachable, reach.camera_at(&q, &v.pose).is_some(), "{i}");
    }
}
