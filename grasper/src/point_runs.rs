//! Runs of consecutive hand points, each with its bounding box in the hand frame, so that a run
//! whose box lies in blocks of free space at a pose is passed as a whole, without reading its
//! points one by one.
//!
//! Over every map of a lockstep run (clutter seeds 0–9), nine in ten of the hand points the
//! collision checks read lie in a block at the truncation or outside the grid, where μ̂ is the
//! truncation without a read; each still cost a transform, three floors and a block lookup. A
//! run's box costs one transform and the lookup of the few blocks it overlaps. The collision
//! sum ([`crate::collision::HandAt::sum`]) and the transfer check's nearest μ̂
//! ([`crate::collision::pose_nearest`]) pass such runs; the results are the same bit for bit,
//! since each point of a passed run would have given the truncation (or been skipped).

use crate::sample::GridPose;
use nalgebra::Vector3;
use pcag_core::map_view::{floor_index, MapView};
use wire::grid::BLOCK_SIDE;

/// Points per run. Small enough that a run's box stays within a few blocks (the points are
/// ordered along the hand's faces, a voxel apart), large enough that the box costs a fraction
/// of the points' reads. Over every map of a run (`--bench grasp_sequence`,
/// `PCAG_AGAINST=point_by_point`), the steps' sum was 0.93 of reading every point with runs of
/// 8, 0.88–0.89 with 16, 0.91 with 32 and 0.92 with 64. The collision sum's pieces are a
/// multiple of it, so they keep to whole runs.
///
/// The sparse probe reads every 16th point and mostly stops early at a colliding one: boxes of
/// 64 to 256 points passed there made the steps slower (sum 1.01–0.92 against 0.88 without).
pub const RUN: usize = 16;

/// How far beyond a run's box, in voxels, its blocks are looked up: far more than the rounding
/// by which a point's own transform can differ from the box's, far less than a voxel.
const MARGIN_VOXELS: f64 = 1e-6;

/// The hand-frame bounding boxes of a point set's runs of [`RUN`] consecutive points (the last
/// may be shorter).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointRuns {
    /// Per run: the box's centre and half extents.
    boxes: Vec<(Vector3<f64>, Vector3<f64>)>,
}

impl PointRuns {
    /// The runs of `points`, in order.
    pub fn new(points: &[Vector3<f64>]) -> Self {
        let boxes = points
            .chunks(RUN)
            .map(|run| {
                let (mut lo, mut hi) = (run[0], run[0]);
                for p in run {
                    lo = lo.inf(p);
                    hi = hi.sup(p);
                }
                ((lo + hi) * 0.5, (hi - lo) * 0.5)
            })
            .collect();
        Self { boxes }
    }

    /// Runs.
    pub fn len(&self) -> usize {
        self.boxes.len()
    }

    /// True when there is no run.
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// True when every point of run `run`, transformed by `to_grid`, lies outside `map`'s grid
    /// or in a block for which `free` holds (it is asked of each block the run's box overlaps
    /// inside the grid, until one fails). False for a pose whose transform is not finite, and
    /// for a run there is no box of (points without runs: [`HandPoints::without_runs`]), whose
    /// points are then read one by one.
    ///
    /// [`HandPoints::without_runs`]: crate::collision::HandPoints::without_runs
    pub fn all_in_blocks(
        &self,
        run: usize,
        map: &MapView,
        to_grid: &GridPose,
        mut free: impl FnMut(usize) -> bool,
    ) -> bool {
        let Some((centre, half)) = self.boxes.get(run) else {
            return false;
        };
        let (middle, reach) = to_grid.bounds(centre, half);
        let n = map.side();
        let mut range = [(0usize, 0usize); 3];
        for a in 0..3 {
            let (lo, hi) = (
                middle[a] - reach[a] - MARGIN_VOXELS,
                middle[a] + reach[a] + MARGIN_VOXELS,
            );
            if !(lo.is_finite() && hi.is_finite()) {
                return false;
            }
            if hi < 0.0 || lo >= n as f64 {
                // Every point lies outside the grid on this axis.
                return true;
            }
            let first = floor_index(lo).max(0) as usize;
            let last = (floor_index(hi) as usize).min(n - 1);
            range[a] = (first / BLOCK_SIDE, last / BLOCK_SIDE);
        }
        let per_side = map.layout().blocks_per_side();
        (range[2].0..=range[2].1).all(|bz| {
            (range[1].0..=range[1].1).all(|by| {
                (range[0].0..=range[0].1).all(|bx| free((bz * per_side + by) * per_side + bx))
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::HandPoints;
    use crate::surface::tests::analytic_map;
    use nalgebra::{Isometry3, UnitQuaternion};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The block of each point of a run that lies inside the grid, as the points' own lookups
    /// find it.
    fn blocks_of_points(
        map: &MapView,
        to_grid: &GridPose,
        points: &[Vector3<f64>],
    ) -> Vec<Option<usize>> {
        let n = map.side() as isize;
        points
            .iter()
            .map(|p| {
                let [x, y, z] = to_grid.apply(p).map(floor_index);
                (x >= 0 && y >= 0 && z >= 0 && x < n && y < n && z < n)
                    .then(|| map.layout().locate(x as usize, y as usize, z as usize).0)
            })
            .collect()
    }

    #[test]
    fn a_run_is_in_free_blocks_exactly_when_its_boxes_blocks_are_and_every_points_block_is_among_them(
    ) {
        let size = 0.004;
        let (g, v) = analytic_map(32, size, [-0.06; 3], 0.016, 1e6, |p| p.z);
        let map = MapView::new(&g, &v).unwrap();
        let hand = HandPoints::swept(0.08, size, 0.05);
        let runs = PointRuns::new(hand.points());
        assert_eq!(runs.len(), hand.points().len().div_ceil(RUN));
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut inside, mut outside, mut partly) = (0, 0, 0);
        for _ in 0..200 {
            let axis = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let at = Vector3::from_fn(|_, _| rng.random_range(-0.12..0.12));
            let pose =
                Isometry3::from_parts(at.into(), UnitQuaternion::from_scaled_axis(axis * 3.0));
            let to_grid = GridPose::new(&map, &pose);
            for (run, points) in hand.points().chunks(RUN).enumerate() {
                let mut asked = Vec::new();
                let all = runs.all_in_blocks(run, &map, &to_grid, |b| {
                    asked.push(b);
                    true
                });
                assert!(all, "every block free: the run is");
                let blocks = blocks_of_points(&map, &to_grid, points);
                // The box's blocks hold every point's block.
                for b in blocks.iter().flatten() {
                    assert!(asked.contains(b), "run {run}: block {b} not asked");
                }
                match blocks.iter().filter(|b| b.is_some()).count() {
                    0 => outside += 1,
                    k if k == points.len() => inside += 1,
                    _ => partly += 1,
                }
                // One block that a point lies in, not free: the run is not.
                if let Some(bad) = blocks.iter().flatten().next() {
                    assert!(!runs.all_in_blocks(run, &map, &to_grid, |b| b != *bad));
                }
            }
        }
        // Runs wholly inside, wholly outside and across the grid's boundary were all met.
        assert!(
            inside > 100 && outside > 100 && partly > 100,
            "{inside} {outside} {partly}"
        );
    }

    #[test]
    fn a_pose_that_is_not_finite_puts_no_run_in_free_blocks() {
        let (g, v) = analytic_map(16, 0.004, [0.0; 3], 0.016, 1e6, |p| p.z);
        let map = MapView::new(&g, &v).unwrap();
        let hand = HandPoints::new(0.08, 0.008);
        let runs = PointRuns::new(hand.points());
        let pose = Isometry3::translation(f64::NAN, 0.0, 0.0);
        let to_grid = GridPose::new(&map, &pose);
        assert!((0..runs.len()).all(|r| !runs.all_in_blocks(r, &map, &to_grid, |_| true)));
    }
}
