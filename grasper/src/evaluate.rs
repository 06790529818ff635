//! One grasp step on a map: surface points in the target box, antipodal pairs, the
//! probabilistic force-closure test (eq. 20), the collision check (eq. 21), the best grasp.

use crate::antipodal::{Pair, PointIndex};
use crate::approach_check::ApproachCheck;
use crate::approach_queue::ApproachQueue;
use crate::collision::{
    pose_nearest, Clearance, FreeSpace, HandPoints, TruncatedBlocks, FREE_SPACE,
};
use crate::contact::Pad;
use crate::pair_scoring::{PairScoring, SideProbability};
use crate::probe_memory::ProbeMemory;
use crate::ranking::Ranking;
use crate::surface::{SurfacePoint, SurfaceScan};
use config::GrasperConfig;
use nalgebra::{Isometry3, Translation3, Vector3};
use pcag_core::arm::reach::ArmReach;
use pcag_core::arm::Joints;
use pcag_core::hand::{transfer_path_length, transfer_pose, PRE_GRASP_M};
use pcag_core::map_view::{MapView, VoxelRange};
use std::sync::atomic::AtomicBool;
use wire::MapSnapshot;

/// Distance from the grasp frame's origin beyond which no part of the hand reaches, m (the
/// palm's far corner lies about 0.16 m out).
const HAND_REACH_M: f64 = 0.17;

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
    /// Pairs whose bounds leave P ≥ P_thr open (P is computed only for as many of them, most
    /// probable first, as the step takes; see [`crate::ranking`]).
    pub passing: u32,
    /// Passing pairs whose approaches the step checked, most probable first, until one had a
    /// pose to take or the checks ran out.
    pub pairs_checked: u32,
    /// Passing pairs found with a collision-free pose whose finger contacts pass (checked
    /// best first, stopping at the first: 0 or 1).
    pub collision_free: u32,
    /// Poses that passed the sparse collision probe and whose predicted finger contacts failed
    /// P ≥ P_thr: before the collision sum where the contacts' bounds tell, else after it (a
    /// colliding pose is then not counted).
    pub contact_rejected: u32,
    /// Collision-free poses whose transfer from the hand's pose into the pre-grasp pose would
    /// collide or cross unknown space.
    pub transfer_rejected: u32,
    /// Collision-free poses the arm cannot take the hand through (pre-grasp, grasp, lift).
    pub unreachable: u32,
    /// Poses whose probe found them colliding at the point where the same pair's pose
    /// collided at an earlier map ([`crate::probe_memory`]).
    pub recalled: u32,
    /// P of the most probable pair passing eq. 20 (collision not checked), or, when none
    /// passes, the highest bound of a pair ruled out.
    pub highest_probability: f64,
}

/// The hand as the checks see it, built for one voxel size.
struct HandModel {
    /// Voxel size it was built for, m.
    voxel_size: f64,
    /// The volume the hand sweeps on its approach (the grasp pose alone when the approach is
    /// not checked), points a voxel apart.
    swept: HandPoints,
    /// The hand alone, points two voxels apart (for the transfer).
    transfer: HandPoints,
    /// The finger pad, points a voxel apart.
    pad: Pad,
}

/// The grasp evaluator, with buffers reused between maps.
pub struct GraspEvaluator {
    config: GrasperConfig,
    sides: SideProbability,
    hand: Option<HandModel>,
    points: Vec<SurfacePoint>,
    scan: SurfaceScan,
    starts: Vec<usize>,
    index: PointIndex,
    reach: Option<ArmReach>,
    memory: ProbeMemory,
    /// Whether the collision checks pass runs of hand points in free blocks as a whole.
    point_runs: bool,
}

/// What the choice of a pose reads in one step, and what its transfer checks carry from pair
/// to pair.
struct PoseChoice<'a> {
    map: &'a MapView<'a>,
    /// The hand's pose at the map's last frame: the transfer from there is checked.
    hand_start: Option<&'a Isometry3<f64>>,
    /// The arm's joints then: a pose the arm cannot reach is skipped.
    arm: Option<&'a Joints>,
    clearance: Clearance,
    /// Transfer checks made so far.
    transfers: u32,
    /// The map's free space, computed at the first transfer check.
    space: Option<FreeSpace>,
    /// The blocks the approach checks found at the truncation throughout.
    blocks: &'a TruncatedBlocks,
}

impl GraspEvaluator {
    /// An evaluator with the grasper's configuration.
    pub fn new(config: &GrasperConfig) -> Self {
        Self {
            config: config.clone(),
            sides: SideProbability::new(
                config.friction_cone_deg.to_radians(),
                config.probability_threshold,
                QUADRATURE_NODES,
            ),
            hand: None,
            points: Vec::new(),
            scan: SurfaceScan::default(),
            starts: Vec::new(),
            index: PointIndex::default(),
            reach: None,
            memory: ProbeMemory::default(),
            point_runs: true,
        }
    }

    /// Forgets what the probes found at earlier maps ([`crate::probe_memory`]) and the
    /// quadratures of the last map ([`crate::quadrature_memo`]): the next step runs as the
    /// first of an episode would.
    pub fn forget_earlier_maps(&mut self) {
        self.memory = ProbeMemory::default();
        self.sides.forget_quadratures();
    }

    /// Quadratures of eq. 20 answered from the last map's ([`crate::quadrature_memo`]) and
    /// computed, over the steps so far.
    pub fn quadratures(&self) -> (u64, u64) {
        self.sides.quadratures()
    }

    /// From now on reads every hand point one by one, without passing runs of points in free
    /// blocks as a whole ([`crate::point_runs`]): the same results, by the reads that the runs
    /// spare (for benches that measure the runs).
    pub fn read_every_point(&mut self) {
        self.point_runs = false;
        self.hand = None;
    }

    /// The same evaluator that also skips grasps the arm cannot reach.
    pub fn with_reach(mut self, reach: Option<ArmReach>) -> Self {
        self.reach = reach;
        self
    }

    /// True when the hand's transfer from `start` into the pre-grasp pose of `grasp` (the path
    /// the controller follows, [`pcag_core::hand::transfer_pose`]) stays clear, sampled so that
    /// no hand point moves more than two voxels between samples near surfaces and about six
    /// (with a truncation of four voxels) in free space, from the pre-grasp end (where the
    /// neighbours are) back; samples whose hand cannot reach the map are skipped.
    /// Unobserved voxels above everything the map has seen ([`FreeSpace::top`]) count as free
    /// here: the transfer passes through the grid's upper corners, which no view covers.
    ///
    /// The hand's points lie two voxels apart here (a quarter of the work), and the clearance
    /// grows by the extra distance an obstacle can keep from the nearest point, (2 − 1)/√2
    /// voxels. The controller starts from where the hand is at the decision, up to
    /// `transfer_start_tolerance_m` from `start`, and its path differs from this one by that much
    /// at the start and by nothing at the pre-grasp pose: the clearance grows by it in
    /// proportion. The pre-grasp pose itself belongs to the swept approach, checked before.
    fn transfer_clear(
        &self,
        map: &MapView,
        start: &Isometry3<f64>,
        grasp: &Isometry3<f64>,
        clearance: &Clearance,
        space: &FreeSpace,
    ) -> bool {
        let hand = &self.hand.as_ref().expect("built by evaluate").transfer;
        let g = map.geometry();
        let approach = grasp.rotation * Vector3::z();
        let pre = Translation3::from(-approach * PRE_GRASP_M) * grasp;
        // How far a hand point moves per unit of the path parameter, at most.
        let per_unit = transfer_path_length(start, &pre, HAND_REACH_M).max(1e-9);
        let tolerance = self.config.transfer_start_tolerance_m;
        let coarse = g.voxel_size * std::f64::consts::FRAC_1_SQRT_2;
        let grid_max = g.origin.map(|o| o + g.side as f64 * g.voxel_size);
        let reaches_map = |p: &Vector3<f64>| {
            let outside: f64 = (0..3)
                .map(|a| {
                    (g.origin[a] - p[a])
                        .max(p[a] - grid_max[a])
                        .max(0.0)
                        .powi(2)
                })
                .sum();
            outside.sqrt() <= HAND_REACH_M
        };
        let near_step = 2.0 * g.voxel_size;
        // In free space every point is at least 0.98 truncation from any surface at its voxel's
        // centre, less half a voxel diagonal at the point: twice that between samples is safe.
        let far_step =
            (2.0 * (FREE_SPACE * g.truncation - 0.5 * 3f64.sqrt() * g.voxel_size)).max(near_step);
        let mut s = 1.0 - near_step / per_unit;
        while s > 0.0 {
            let pose = transfer_pose(start, &pre, s);
            let mut step = far_step;
            if reaches_map(&pose.translation.vector) {
                let wider = Clearance {
                    base: clearance.base + coarse + tolerance * (1.0 - s),
                    free_above_z: space.top,
                    ..*clearance
                };
                let Some(nearest) = pose_nearest(map, hand, &pose, &wider, space) else {
                    return false;
                };
                // Near a surface, neighbouring samples move a point at most two voxels (an
                // obstacle between them would come closer than the clearance to one).
                if nearest < FREE_SPACE * g.truncation {
                    step = near_step;
                }
            }
            s -= step / per_unit;
        }
        true
    }

    /// Of a pair's collision-free poses (from `next`, best score first), the first that the
    /// arm, if any, reaches and whose transfer from the hand's start, if given, is clear:
    /// (pose, P). Counts what it rules out in `step`.
    fn choose(
        &self,
        choice: &mut PoseChoice,
        mut next: impl FnMut() -> Option<(Isometry3<f64>, f64)>,
        step: &mut GraspStep,
    ) -> Option<(Isometry3<f64>, f64)> {
        let map = choice.map;
        // With an arm, a pose as the arm takes it best (or not at all), checked lazily.
        let reach = self.reach.as_ref().zip(choice.arm);
        while let Some((pose, probability)) = next() {
            let pose = match reach {
                Some((reach, q)) => match reach.best_grasp(q, &pose) {
                    Some(best) => best,
                    None => {
                        step.unreachable += 1;
                        continue;
                    }
                },
                None => pose,
            };
            if let Some(start) = choice.hand_start {
                if choice.transfers >= self.config.max_transfer_checks {
                    return None;
                }
                choice.transfers += 1;
                let space = choice
                    .space
                    .get_or_insert_with(|| FreeSpace::of(map, choice.blocks));
                let clear = self.transfer_clear(map, start, &pose, &choice.clearance, space);
                step.transfer_rejected += u32::from(!clear);
                if !clear {
                    continue;
                }
            }
            return Some((pose, probability));
        }
        None
    }

    /// One step on a published map as the grasper process runs it: the transfer checked from
    /// where the hand was at the map's last frame (the controller starts it close to there, a
    /// policy period later at most), grasps the arm cannot reach skipped when the map carries
    /// its joints; a map whose geometry is invalid yields no grasp.
    pub fn evaluate_snapshot(&mut self, map: &MapSnapshot) -> GraspStep {
        let hand = map
            .camera_pose
            .is_rigid()
            .then(|| pcag_core::hand::hand_of_camera(&map.camera_pose.to_isometry()));
        let arm = map.camera_joints.get();
        self.memory.start(map.header.episode);
        self.sides.start_map(map.header.episode);
        MapView::of_snapshot(map)
            .map(|view| self.step(&view, hand.as_ref(), arm.as_ref()))
            .unwrap_or_default()
    }

    /// One step on `map`, without checking the transfer into the pre-grasp pose.
    pub fn evaluate(&mut self, map: &MapView) -> GraspStep {
        self.evaluate_from(map, None, None)
    }

    /// One step on `map`; with `hand_start` (the hand's pose when the map's last frame was
    /// taken), the chosen grasp's transfer from there is checked too, and with `arm` (the
    /// arm's joints then) a grasp the arm cannot reach is skipped.
    /// The quadratures of earlier maps are not used here: a map without its episode is taken
    /// as unrelated to the one before, and a bench that steps on one map again and again
    /// would find every quadrature kept. (The probes' hints of earlier maps are used: they
    /// only change the order of the reads, see [`crate::probe_memory`].)
    pub fn evaluate_from(
        &mut self,
        map: &MapView,
        hand_start: Option<&Isometry3<f64>>,
        arm: Option<&Joints>,
    ) -> GraspStep {
        self.sides.forget_quadratures();
        self.step(map, hand_start, arm)
    }

    /// [`Self::evaluate_from`] with the quadratures kept as they are.
    fn step(
        &mut self,
        map: &MapView,
        hand_start: Option<&Isometry3<f64>>,
        arm: Option<&Joints>,
    ) -> GraspStep {
        let mut step = GraspStep::default();
        let size = map.geometry().voxel_size;
        if self.hand.as_ref().is_none_or(|h| h.voxel_size != size) {
            let back = if self.config.check_approach {
                PRE_GRASP_M
            } else {
                0.0
            };
            let opening = self.config.max_opening_m;
            let mut swept = HandPoints::swept(opening, size, back);
            let mut transfer = HandPoints::new(opening, 2.0 * size);
            if !self.point_runs {
                swept = swept.without_runs();
                transfer = transfer.without_runs();
            }
            self.hand = Some(HandModel {
                voxel_size: size,
                swept,
                transfer,
                pad: Pad::new(size),
            });
        }
        let target = map.target_range();
        // Second contacts lie on the target too, at most a voxel or two outside its box.
        let margin = 2;
        let n = map.side();
        let wide = VoxelRange {
            lo: target.lo.map(|v| v.saturating_sub(margin)),
            hi: target.hi.map(|v| (v + margin).min(n)),
        };
        self.scan.extract(map, &wide, &mut self.points);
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
        let mut k = 0;
        self.starts.retain(|_| {
            k += 1;
            (k - 1) % stride == 0
        });
        let scored = PairScoring {
            map,
            points: &self.points,
            index: &self.index,
            sides: &self.sides,
            max_opening: self.config.max_opening_m,
        }
        .score(&self.starts, self.config.threads as usize);
        step.pairs = scored.pairs;
        step.passing = scored.open.len() as u32;
        step.highest_probability = scored.highest_ruled_out;
        let checks = self.config.max_collision_checks as usize;
        let queue = ApproachQueue::new(
            Ranking::new(&self.sides, &self.points, scored.open),
            checks,
            self.config.threads > 1,
        );
        let hand_model = self.hand.as_ref().expect("built above");
        let clearance = Clearance {
            base: self.config.collision_clearance_m,
            sigmas: self.config.clearance_sigmas,
            free_above_z: f64::INFINITY,
        };
        let blocks = TruncatedBlocks::new(map);
        let hints = crate::approach_check::no_hints();
        let approaches = ApproachCheck {
            map,
            points: &self.points,
            index: &self.index,
            sides: &self.sides,
            pad: &hand_model.pad,
            swept: &hand_model.swept,
            config: &self.config,
            clearance,
            blocks: &blocks,
            hints: &hints,
            memory: &self.memory,
        };
        let mut checked_pairs = Vec::new();
        let check = |pair: &Pair, stop: &AtomicBool| approaches.of_pair_until(pair, stop);
        std::thread::scope(|scope| {
            // The first pair alone; a helper from the second on (see `approach_queue`), joined
            // when the scope ends, after the stop (on unwinding too).
            let _stop = queue.stop_when_dropped();
            let mut choice = PoseChoice {
                map,
                hand_start,
                arm,
                clearance,
                transfers: 0,
                space: None,
                blocks: &blocks,
            };
            for k in 0..checks {
                if hand_start.is_some() && choice.transfers >= self.config.max_transfer_checks {
                    // No pose can be chosen without a transfer check: the rest would be wasted.
                    break;
                }
                if k == 1 && self.config.threads > 1 {
                    let (queue, check) = (&queue, &check);
                    scope.spawn(move || {
                        runtime::realtime::demote_to_helper();
                        queue.help(check)
                    });
                }
                let Some(((pair, p), checked)) = queue.get(k, &check) else {
                    break;
                };
                step.pairs_checked += 1;
                if k == 0 {
                    step.highest_probability = p;
                }
                // Of the approaches whose fingers touch where the grasp still holds, the
                // collision-free one with the best score (eq. 21) whose transfer is clear; the
                // first pair that has one is the most probable, so stop there.
                let mut checked = checked.clone();
                checked_pairs.push((approaches.key(&pair), checked.collided));
                step.recalled += checked.recalled;
                let next = || {
                    approaches
                        .next_free(&mut checked, p)
                        .map(|(pose, _, probability)| (pose, probability))
                };
                let chosen = self.choose(&mut choice, next, &mut step);
                step.contact_rejected += checked.contact_rejected;
                if let Some((pose, probability)) = chosen {
                    step.collision_free += 1;
                    step.best = Some(Grasp {
                        pose,
                        width: pair.width,
                        probability,
                    });
                    break;
                }
            }
        });
        for (key, collided) in checked_pairs {
            self.memory.remember(key, collided);
        }
        step
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::{grasp_pose, pose_score, Clearance, TruncatedBlocks};
    use crate::contact::{first_touch, Touch};
    use crate::surface::tests::{analytic_map, box_sdf, boxes_on_table};
    use nalgebra::Point3;
    use pcag_core::hand::transfer_samples;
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
        scene_truncated_at(half, extra, 4.0 * SIZE)
    }

    /// [`scene`] with the map's truncation `truncation`, m.
    fn scene_truncated_at(
        half: Vector3<f64>,
        extra: &[(Vector3<f64>, Vector3<f64>)],
        truncation: f64,
    ) -> (MapGeometry, Vec<Voxel>) {
        let target = (Vector3::new(0.15, 0.15, TABLE_Z + half.z), half);
        let boxes: Vec<_> = std::iter::once(target)
            .chain(extra.iter().copied())
            .collect();
        boxes_on_table(SIZE, TABLE_Z, &boxes, truncation, 1e8)
    }

    /// A wall 1 cm thick, 1 cm beside the +x face of the box of half extents `half`, as tall and
    /// long as the box and more: (centre, half extents).
    fn wall_beside(half: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        (
            Vector3::new(0.15 + half.x + 0.01 + 0.005, 0.15, TABLE_Z + 0.075),
            Vector3::new(0.005, 0.1, 0.075),
        )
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
    fn a_step_with_the_classes_the_map_carries_is_the_step_without_bit_for_bit() {
        let half = Vector3::new(0.025, 0.06, 0.05);
        // A truncation that is an f32 value, as the integrator's: blocks can be at it.
        let truncation = (4.0 * SIZE) as f32 as f64;
        let mut grasped = 0;
        for extra in [vec![], vec![wall_beside(&half)]] {
            let (g, v) = scene_truncated_at(half, &extra, truncation);
            let classes = wire::truncated::TruncatedBlocks::of_voxels(&v, truncation);
            assert!(
                classes.bits.iter().any(|&w| w != 0),
                "blocks at the truncation"
            );
            let plain = MapView::new(&g, &v).unwrap();
            let carried = plain.with_truncated(&classes);
            let config = GrasperConfig::default();
            let without = GraspEvaluator::new(&config).evaluate(&plain);
            let with = GraspEvaluator::new(&config).evaluate(&carried);
            assert!(without.pairs_checked > 0, "{without:?}");
            assert_eq!(with, without);
            grasped += usize::from(without.best.is_some());
        }
        assert!(grasped > 0, "a scene with a grasp");
    }

    #[test]
    fn no_pose_puts_a_finger_into_a_wall_beside_the_box() {
        let half = Vector3::new(0.025, 0.06, 0.05);
        let (wall_c, wall_h) = wall_beside(&half);
        let (g, v) = scene(half, &[(wall_c, wall_h)]);
        let step = evaluate(&g, &v);
        assert!(step.passing > 0, "pairs across x pass eq. 20: {step:?}");
        if let Some(best) = step.best {
            let hand = HandPoints::new(0.08, SIZE);
            assert!(
                !hand_in_box(&hand, &best.pose, wall_c, wall_h),
                "hand in the wall"
            );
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

    /// True when a point of `hand` at `pose` lies inside the box at `c` with half extents `h`.
    fn hand_in_box(
        hand: &HandPoints,
        pose: &Isometry3<f64>,
        c: Vector3<f64>,
        h: Vector3<f64>,
    ) -> bool {
        hand.points().iter().any(|p| {
            let w = pose * Point3::from(*p);
            (0..3).all(|a| (w[a] - c[a]).abs() < h[a])
        })
    }

    /// True when the hand on its straight approach into `pose` (from the pre-grasp pose)
    /// enters the box at `c` with half extents `h` (the true geometry, points 2 mm apart).
    fn approach_enters(pose: &Isometry3<f64>, c: Vector3<f64>, h: Vector3<f64>) -> bool {
        hand_in_box(&HandPoints::swept(0.08, 0.002, PRE_GRASP_M), pose, c, h)
    }

    #[test]
    fn no_grasp_is_chosen_whose_approach_passes_through_a_neighbour() {
        // A 10 cm tall box with a plate floating above it: a top-down grasp pose leaves the
        // palm below the plate, but the approach from the pre-grasp pose passes through it.
        let half = Vector3::new(0.025, 0.06, 0.05);
        let plate_c = Vector3::new(0.15, 0.15, 0.275);
        let plate_h = Vector3::new(0.12, 0.12, 0.005);
        let (g, v) = scene(half, &[(plate_c, plate_h)]);
        let map = MapView::new(&g, &v).unwrap();
        let defaults = GrasperConfig::default();
        let clearance = Clearance {
            base: defaults.collision_clearance_m,
            sigmas: defaults.clearance_sigmas,
            free_above_z: f64::INFINITY,
        };
        let top = Vector3::new(0.15, 0.15, TABLE_Z + 2.0 * half.z - 0.02);
        let down = grasp_pose(&top, &Vector3::x(), &-Vector3::z());
        let at_pose = HandPoints::new(0.08, SIZE);
        assert!(!hand_in_box(&at_pose, &down, plate_c, plate_h));
        let swept = HandPoints::swept(0.08, SIZE, PRE_GRASP_M);
        let blocks = TruncatedBlocks::new(&map);
        assert!(pose_score(&map, &at_pose, &down, &clearance, &blocks).is_some());
        assert!(approach_enters(&down, plate_c, plate_h));
        assert_eq!(pose_score(&map, &swept, &down, &clearance, &blocks), None);
        // The evaluator never chooses an approach through the plate.
        let step = evaluate(&g, &v);
        assert!(step.passing > 0, "the pairs pass eq. 20: {step:?}");
        if let Some(b) = step.best {
            assert!(!approach_enters(&b.pose, plate_c, plate_h), "{b:?}");
        }
    }

    /// True when the hand's transfer from `start` into the pre-grasp pose of `grasp` enters
    /// the box at `c` with half extents `h` (true geometry, 2 mm steps and points).
    fn transfer_enters(
        start: &Isometry3<f64>,
        grasp: &Isometry3<f64>,
        c: Vector3<f64>,
        h: Vector3<f64>,
    ) -> bool {
        let pre = Translation3::from(-(grasp.rotation * Vector3::z()) * PRE_GRASP_M) * grasp;
        let hand = HandPoints::new(0.08, 0.002);
        let n = transfer_samples(start, &pre, HAND_REACH_M, 0.002);
        (0..=n).any(|k| {
            hand_in_box(
                &hand,
                &transfer_pose(start, &pre, k as f64 / n as f64),
                c,
                h,
            )
        })
    }

    #[test]
    fn no_grasp_is_chosen_whose_transfer_from_the_hand_passes_through_a_neighbour() {
        // The hand starts level with the top-down pre-grasp pose, 14 cm to the +y side, and a
        // block stands in between, clear of the grasp and of its straight approach.
        let half = Vector3::new(0.025, 0.06, 0.05);
        let block_c = Vector3::new(0.15, 0.24, 0.21);
        let block_h = Vector3::new(0.05, 0.005, 0.04);
        let (g, v) = scene(half, &[(block_c, block_h)]);
        let map = MapView::new(&g, &v).unwrap();
        let start = grasp_pose(
            &Vector3::new(0.15, 0.29, 0.21),
            &Vector3::x(),
            &-Vector3::z(),
        );
        let mut evaluator = GraspEvaluator::new(&GrasperConfig::default());
        let unchecked = evaluator.evaluate(&map);
        let b = unchecked.best.unwrap_or_else(|| panic!("{unchecked:?}"));
        assert!(
            transfer_enters(&start, &b.pose, block_c, block_h),
            "without the transfer check the chosen grasp's transfer crosses the block: {b:?}"
        );
        let checked = evaluator.evaluate_from(&map, Some(&start), None);
        assert!(checked.transfer_rejected > 0, "{checked:?}");
        if let Some(b) = checked.best {
            assert!(!transfer_enters(&start, &b.pose, block_c, block_h), "{b:?}");
        }
    }

    #[test]
    fn a_narrow_gap_seen_with_high_variance_is_rejected_and_seen_clean_accepted() {
        // A box 5 cm across x (10 cm along y, too long to grasp across) between two walls
        // whose inner faces are 4 mm outside the open fingers' outer faces (pads at ±4 cm,
        // fingers 2.6 cm thick): only a top-down grasp fits, with 4 mm to spare on each side.
        let half = Vector3::new(0.025, 0.05, 0.05);
        let gap = 0.004;
        let wall_h = Vector3::new(0.005, 0.08, 0.05);
        let inner = 0.04 + pcag_core::hand::FINGER_SIZE[1] + gap;
        let walls: Vec<_> = [1.0, -1.0]
            .iter()
            .map(|s| {
                let c = Vector3::new(0.15 + s * (inner + wall_h.x), 0.15, TABLE_Z + wall_h.z);
                (c, wall_h)
            })
            .collect();
        let (g, clean) = scene(half, &walls);
        // Only grasps high on the box clear the walls with the palm, and pairs of equal P are
        // checked bottom first: check them all.
        let config = GrasperConfig {
            max_collision_checks: 1000,
            ..GrasperConfig::default()
        };
        let run = |voxels: &[Voxel], config: &GrasperConfig| {
            GraspEvaluator::new(config).evaluate(&MapView::new(&g, voxels).unwrap())
        };
        let step = run(&clean, &config);
        let best = step.best.unwrap_or_else(|| panic!("clean walls: {step:?}"));
        let closing = best.pose.rotation * Vector3::y();
        assert!(closing.x.abs() > 0.99, "between the walls: {closing:?}");
        // The same walls seen noisily: σ = 2 mm (W = 1/σ²) with τ̂ = 1 mm where a wall is the
        // nearest surface, so each needs 2 mm + 2·2.2 mm > 4 mm.
        let layout = wire::grid::GridLayout::new(g.side as usize).unwrap();
        let mut noisy = clean.clone();
        let mut seen_noisy = 0;
        for z in 0..g.side as usize {
            for y in 0..g.side as usize {
                for x in 0..g.side as usize {
                    let p = Vector3::from(g.voxel_centre(x, y, z));
                    let to_wall = walls
                        .iter()
                        .map(|(c, h)| box_sdf(p, *c, *h))
                        .fold(f64::INFINITY, f64::min);
                    if to_wall < g.truncation {
                        let v = &mut noisy[layout.flat_index(x, y, z)];
                        v.weight = 1.0 / (0.002f32 * 0.002);
                        v.tau2 = 0.001 * 0.001;
                        seen_noisy += 1;
                    }
                }
            }
        }
        assert!(seen_noisy > 0);
        let step = run(&noisy, &config);
        assert!(step.passing > 0, "the target's own pairs pass: {step:?}");
        assert_eq!(step.best, None, "noisy walls leave no room: {step:?}");
        // Without the earned margin (the fixed 2 mm alone) the noisy gap would be accepted.
        let fixed = GrasperConfig {
            clearance_sigmas: 0.0,
            ..config
        };
        assert!(run(&noisy, &fixed).best.is_some());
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
