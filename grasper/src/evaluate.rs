//! One grasp step on a map: surface points in the target box, antipodal pairs, the
//! probabilistic force-closure test (eq. 20), the collision check (eq. 21), the best grasp.

use crate::antipodal::{march, Pair, PointIndex};
use crate::collision::{approach_directions, grasp_pose, pose_score, HandPoints};
use crate::contact::{first_touch, Pad, Touch, SAME_CONTACT_VOXELS};
use crate::probability::{ball_lower_bound, mean_in_cone, ConeProbability};
use crate::surface::{extract_surface, SurfacePoint};
use config::GrasperConfig;
use nalgebra::{Isometry3, Vector3};
use pcag_core::map_view::{MapView, VoxelRange};

/// Quadrature nodes of the probability evaluator (outer × inner; ≤ 1e-4 error on NOTES §5).
pub const QUADRATURE_NODES: (usize, usize) = (32, 24);

/// A grasp ready to execute.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grasp {
    /// Grasp frame in the world (z approach, y closing, origin between the contacts).
    pub pose: Isometry3<f64>,
    /// Distance between the contacts, m.
    pub width: f64,
    /// P = P₁·P₂.
    pub probability: f64,
}

/// What one step found.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GraspStep {
    /// The collision-free grasp with the highest probability among those passing eq. 20.
    pub best: Option<Grasp>,
    /// Surface points whose first voxel lies in the target box.
    pub surface_points: u32,
    /// Pairs formed (from the subsampled start points).
    pub pairs: u32,
    /// Pairs with P ≥ P_thr.
    pub passing: u32,
    /// Passing pairs found with a collision-free pose whose finger contacts pass (checked
    /// best first, stopping at the first: 0 or 1).
    pub collision_free: u32,
    /// Poses whose predicted finger contacts failed P ≥ P_thr (not checked for collision).
    pub contact_rejected: u32,
    /// Highest P of any pair (collision not checked; a pair ruled out by a bound reports it).
    pub highest_probability: f64,
}

/// The grasp evaluator, with buffers reused between maps.
pub struct GraspEvaluator {
    config: GrasperConfig,
    alpha: f64,
    cos_alpha: f64,
    probability: ConeProbability,
    hand: Option<(f64, HandPoints, Pad)>,
    points: Vec<SurfacePoint>,
    starts: Vec<usize>,
    index: PointIndex,
    scored: Vec<(Pair, f64)>,
}

impl GraspEvaluator {
    /// An evaluator with the grasper's configuration.
    pub fn new(config: &GrasperConfig) -> Self {
        let alpha = config.friction_cone_deg.to_radians();
        Self {
            config: config.clone(),
            alpha,
            cos_alpha: alpha.cos(),
            probability: ConeProbability::new(alpha, QUADRATURE_NODES.0, QUADRATURE_NODES.1),
            hand: None,
            points: Vec::new(),
            starts: Vec::new(),
            index: PointIndex::default(),
            scored: Vec::new(),
        }
    }

    /// P₁·P₂ of a pair, or 0 as soon as a factor rules it out.
    fn pair_probability(&self, pair: &Pair) -> f64 {
        let (s1, s2) = (&self.points[pair.first], &self.points[pair.second]);
        let (a1, a2) = (-pair.axis, pair.axis);
        if !(mean_in_cone(&s1.mean, &a1, self.cos_alpha)
            && mean_in_cone(&s2.mean, &a2, self.cos_alpha))
        {
            return 0.0;
        }
        let p1 = self.side_probability(s1, &a1);
        if p1 < self.config.probability_threshold {
            // P₂ ≤ 1 cannot lift it over the threshold; P₂ ≤ ½ is not known, so report P₁·½.
            return p1 * 0.5;
        }
        p1 * self.side_probability(s2, &a2)
    }

    /// P of one side: the cheap ball bound when it is within 1e-4 of 1; the strip upper bound
    /// when that is below P_thr (it rules the side out as the quadrature would, at a thirtieth
    /// of the cost); else the quadrature.
    fn side_probability(&self, s: &SurfacePoint, axis: &Vector3<f64>) -> f64 {
        let lower = ball_lower_bound(&s.mean, &s.var, axis, self.alpha);
        if lower > 1.0 - 1e-4 {
            return lower;
        }
        let upper = self.probability.upper_bound(&s.mean, &s.var, axis);
        if upper < self.config.probability_threshold {
            return upper;
        }
        self.probability.probability(&s.mean, &s.var, axis)
    }

    /// P₁·P₂ at the contacts the fingers of the hand at `pose` will make: each finger closes
    /// to its first touch, and the surface point nearest to it must have its gradient in the
    /// cone about the direction from the object towards that finger. 0 when a finger touches
    /// unknown space, nothing, or no surface point of the target.
    fn contact_probability(&self, map: &MapView, pose: &Isometry3<f64>, pair: &Pair) -> f64 {
        let size = map.geometry().voxel_size;
        let pad = &self.hand.as_ref().expect("built by evaluate").2;
        let y = pose.rotation * Vector3::y();
        let mut probability = 1.0;
        for side in [1.0, -1.0] {
            let touch = first_touch(map, pose, pad, side, self.config.max_opening_m, 0.5 * size);
            let Touch::At { point, offset } = touch else {
                return 0.0;
            };
            let centre = pose.translation.vector;
            let on_this_side = |i: usize| (self.points[i].position - centre).dot(&y) * side > 0.0;
            let own = if on_this_side(pair.first) {
                pair.first
            } else {
                pair.second
            };
            let reaches_own = offset <= 0.5 * pair.width + SAME_CONTACT_VOXELS * size;
            let contact = if reaches_own {
                Some(own)
            } else {
                self.index.nearest(map, &self.points, &point, 1.5 * size)
            };
            let Some(i) = contact else {
                return 0.0;
            };
            let s = &self.points[i];
            let towards_finger = y * side;
            if !mean_in_cone(&s.mean, &towards_finger, self.cos_alpha) {
                return 0.0;
            }
            probability *= self.side_probability(s, &towards_finger);
            if probability < self.config.probability_threshold {
                return probability;
            }
        }
        probability
    }

    /// One step on `map`.
    pub fn evaluate(&mut self, map: &MapView) -> GraspStep {
        let mut step = GraspStep::default();
        let size = map.geometry().voxel_size;
        if self.hand.as_ref().is_none_or(|(s, _, _)| *s != size) {
            let hand = HandPoints::new(self.config.max_opening_m, size);
            self.hand = Some((size, hand, Pad::new(size)));
        }
        let target = map.target_range();
        // Second contacts lie on the target too, at most a voxel or two outside its box.
        let margin = 2;
        let n = map.side();
        let wide = VoxelRange {
            lo: target.lo.map(|v| v.saturating_sub(margin)),
            hi: target.hi.map(|v| (v + margin).min(n)),
        };
        extract_surface(map, &wide, &mut self.points);
        self.index.rebuild(map, &self.points);
        let g = map.geometry();
        let inside =
            |p: &Vector3<f64>| (0..3).all(|a| p[a] >= g.target_min[a] && p[a] <= g.target_max[a]);
        let points = &self.points;
        self.starts.clear();
        self.starts
            .extend((0..points.len()).filter(|&i| inside(&points[i].position)));
        step.surface_points = self.starts.len() as u32;
        // Deterministic subsampling to the budget: every k-th start point.
        let budget = self.config.max_start_points.max(1) as usize;
        let stride = self.starts.len().div_ceil(budget).max(1);
        self.scored.clear();
        for &i in self.starts.iter().step_by(stride) {
            let Some(pair) = march(map, &self.points, &self.index, i, self.config.max_opening_m)
            else {
                continue;
            };
            step.pairs += 1;
            let p = self.pair_probability(&pair);
            step.highest_probability = step.highest_probability.max(p);
            if p >= self.config.probability_threshold {
                self.scored.push((pair, p));
            }
        }
        step.passing = self.scored.len() as u32;
        self.scored.sort_by(|a, b| b.1.total_cmp(&a.1));
        let checks = self.config.max_collision_checks as usize;
        let hand = &self.hand.as_ref().expect("built above").1;
        let clearance = self.config.collision_clearance_m;
        for (pair, p) in self.scored.iter().take(checks) {
            let centre =
                (self.points[pair.first].position + self.points[pair.second].position) * 0.5;
            // Of the approaches whose fingers touch where the grasp still holds, the
            // collision-free one with the best score (eq. 21); the first pair that has one is
            // the most probable, so stop there.
            let mut best: Option<(Isometry3<f64>, f64, f64)> = None;
            for approach in approach_directions(&pair.axis) {
                let pose = grasp_pose(&centre, &pair.axis, &approach);
                let probability = if self.config.predict_finger_contacts {
                    self.contact_probability(map, &pose, pair)
                } else {
                    *p
                };
                if probability < self.config.probability_threshold {
                    step.contact_rejected += 1;
                    continue;
                }
                if let Some(score) = pose_score(map, hand, &pose, clearance) {
                    if best.is_none_or(|(_, s, _)| score > s) {
                        best = Some((pose, score, probability));
                    }
                }
            }
            if let Some((pose, _, probability)) = best {
                step.collision_free += 1;
                step.best = Some(Grasp {
                    pose,
                    width: pair.width,
                    probability,
                });
                break;
            }
        }
        step
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::tests::{analytic_map, box_sdf};
    use nalgebra::Point3;
    use wire::grid::Voxel;
    use wire::MapGeometry;

    const SIZE: f64 = 0.00375;
    const TABLE_Z: f64 = 0.03;

    /// A table top at z = 0.03 and a box on it (centre x, y = 0.15), plus optional extra solids,
    /// every voxel observed with σ = 0.1 mm (a clean, well-observed scene); the target box is
    /// the box's bounds.
    fn scene(
        half: Vector3<f64>,
        extra: &[(Vector3<f64>, Vector3<f64>)],
    ) -> (MapGeometry, Vec<Voxel>) {
        let c = Vector3::new(0.15, 0.15, TABLE_Z + half.z);
        let extra = extra.to_vec();
        let sdf = move |p: Vector3<f64>| {
            let mut d = box_sdf(p, c, half).min(p.z - TABLE_Z);
            for (ec, eh) in &extra {
                d = d.min(box_sdf(p, *ec, *eh));
            }
            d
        };
        let (mut g, v) = analytic_map(80, SIZE, [0.0; 3], 4.0 * SIZE, 1e8, sdf);
        g.target_min = (c - half).into();
        g.target_max = (c + half).into();
        (g, v)
    }

    fn evaluate(g: &MapGeometry, v: &[Voxel]) -> GraspStep {
        let map = MapView::new(g, v).unwrap();
        GraspEvaluator::new(&GrasperConfig::default()).evaluate(&map)
    }

    #[test]
    fn a_clean_box_is_grasped_across_its_narrow_side() {
        let (g, v) = scene(Vector3::new(0.025, 0.06, 0.05), &[]);
        let step = evaluate(&g, &v);
        let best = step.best.unwrap_or_else(|| panic!("no grasp: {step:?}"));
        assert!(best.probability >= 0.85, "{step:?}");
        let closing = best.pose.rotation * Vector3::y();
        assert!(closing.x.abs() > 0.95, "closing along {closing:?}");
        assert!(
            (best.width - 0.05).abs() < 0.5 * SIZE,
            "width {}",
            best.width
        );
        let approach = best.pose.rotation * Vector3::z();
        assert!(approach.z <= 0.0, "approach {approach:?} from below");
        assert!(step.passing > 0 && step.collision_free == 1, "{step:?}");
    }

    #[test]
    fn a_box_wider_than_the_opening_gives_no_grasp() {
        let (g, v) = scene(Vector3::new(0.05, 0.06, 0.05), &[]);
        let step = evaluate(&g, &v);
        assert!(step.surface_points > 0);
        assert_eq!(step.best, None, "{step:?}");
        assert_eq!(
            step.pairs, 0,
            "no march crosses 10 cm within the 8 cm opening"
        );
    }

    #[test]
    fn no_pose_puts_a_finger_into_a_wall_beside_the_box() {
        let half = Vector3::new(0.025, 0.06, 0.05);
        // A wall 1 cm thick, 1 cm beside the box's +x face, as tall and long as the box and more.
        let wall_c = Vector3::new(0.15 + half.x + 0.01 + 0.005, 0.15, TABLE_Z + 0.075);
        let wall_h = Vector3::new(0.005, 0.1, 0.075);
        let (g, v) = scene(half, &[(wall_c, wall_h)]);
        let step = evaluate(&g, &v);
        assert!(step.passing > 0, "pairs across x pass eq. 20: {step:?}");
        if let Some(best) = step.best {
            let hand = HandPoints::new(0.08, SIZE);
            for p in hand.points() {
                let w = best.pose * Point3::from(*p);
                let inside = (0..3).all(|a| (w[a] - wall_c[a]).abs() < wall_h[a]);
                assert!(!inside, "hand point {w:?} in the wall");
            }
        }
    }

    #[test]
    fn fingers_that_would_first_touch_a_slope_below_the_pair_reject_the_grasp() {
        // A 4 cm stem standing on a base whose sides flare out at 45° below it. The pairs lie
        // across the stem just above the base (the target box is that slab): their own points
        // are on flat faces and pass eq. 20, but every approach puts the pads' lower part,
        // which reaches at least 9 mm past the grasp centre, beside the flare, which the
        // closing pad meets first, with its normal 45° off the closing axis.
        let (cx, cy, a, b) = (0.15, 0.15, 0.02, 0.04);
        let (z0, z1) = (TABLE_Z, TABLE_Z + 0.03);
        let sdf = move |p: Vector3<f64>| {
            let q = Vector3::new(p.x - cx, p.y - cy, p.z);
            let stem = box_sdf(p, Vector3::new(cx, cy, z1 + 0.04), Vector3::new(a, b, 0.04));
            let flare = (z0 - q.z)
                .max(q.z - z1)
                .max((q.x.abs() - a - (z1 - q.z)) * std::f64::consts::FRAC_1_SQRT_2)
                .max(q.y.abs() - b);
            stem.min(flare).min(p.z - TABLE_Z)
        };
        let (mut g, v) = analytic_map(80, SIZE, [0.0; 3], 4.0 * SIZE, 1e8, sdf);
        g.target_min = [cx - a - 0.002, cy - b, z1 + 0.003];
        g.target_max = [cx + a + 0.002, cy + b, z1 + 0.008];
        let map = MapView::new(&g, &v).unwrap();
        let mut config = GrasperConfig {
            predict_finger_contacts: false,
            ..GrasperConfig::default()
        };
        let paper = GraspEvaluator::new(&config).evaluate(&map);
        assert!(paper.best.is_some(), "the pairs alone pass: {paper:?}");
        config.predict_finger_contacts = true;
        let ours = GraspEvaluator::new(&config).evaluate(&map);
        assert!(ours.passing > 0 && ours.contact_rejected > 0, "{ours:?}");
        assert_eq!(ours.best, None, "{ours:?}");
    }

    #[test]
    fn a_closing_pad_first_touches_a_flat_face_where_it_is() {
        let (g, v) = scene(Vector3::new(0.025, 0.06, 0.05), &[]);
        let map = MapView::new(&g, &v).unwrap();
        let c = Vector3::new(0.15, 0.15, TABLE_Z + 0.05);
        // Top-down, closing along x: the pads meet the faces at x = ±2.5 cm.
        let pose = pcag_core::hand::grasp_frame(&c, &-Vector3::z(), &Vector3::x());
        for side in [1.0, -1.0] {
            let touch = first_touch(&map, &pose, &Pad::new(SIZE), side, 0.08, 0.5 * SIZE);
            let Touch::At { point, offset } = touch else {
                panic!("side {side}: {touch:?}");
            };
            assert!((offset - 0.025).abs() < 0.1 * SIZE, "offset {offset}");
            assert!(
                (point.x - (c.x + side * 0.025)).abs() < 0.1 * SIZE,
                "{point:?}"
            );
        }
        // Closing on air: nothing.
        let away = pcag_core::hand::grasp_frame(
            &(c + Vector3::new(0.0, 0.0, 0.1)),
            &-Vector3::z(),
            &Vector3::x(),
        );
        let touch = first_touch(&map, &away, &Pad::new(SIZE), 1.0, 0.08, 0.5 * SIZE);
        assert_eq!(touch, Touch::Nothing);
    }

    #[test]
    fn pairs_cross_the_unobserved_interior_of_a_wide_box() {
        // 6 cm across x: a camera leaves everything deeper than the truncation (1.5 cm) behind
        // its faces unobserved, 3 cm of it here.
        let (g, mut v) = scene(Vector3::new(0.03, 0.06, 0.05), &[]);
        let c = Vector3::new(0.15, 0.15, TABLE_Z + 0.05);
        let half = Vector3::new(0.03, 0.06, 0.05);
        let layout = wire::grid::GridLayout::new(g.side as usize).unwrap();
        let mut hidden = 0;
        for z in 0..g.side as usize {
            for y in 0..g.side as usize {
                for x in 0..g.side as usize {
                    let p = Vector3::from(g.voxel_centre(x, y, z));
                    if box_sdf(p, c, half) < -g.truncation {
                        v[layout.flat_index(x, y, z)] = Voxel::default();
                        hidden += 1;
                    }
                }
            }
        }
        assert!(hidden > 0);
        let step = evaluate(&g, &v);
        let best = step.best.unwrap_or_else(|| panic!("no grasp: {step:?}"));
        let closing = best.pose.rotation * Vector3::y();
        assert!(closing.x.abs() > 0.95, "across the 6 cm side: {closing:?}");
        assert!(
            (best.width - 0.06).abs() < 0.5 * SIZE,
            "width {}",
            best.width
        );
    }
}
