//! The TSDF collision check and the pose choice (paper §VIII, eq. 21).
//!
//! For a pair with centre c and axis p, the candidate poses put the grasp frame's origin at c
//! with y = p and the approach z on the upper semicircle perpendicular to p, 10° apart (19
//! poses, both ends included); "upper" means the approach has no upward component. The hand
//! (palm and fingers open at the largest opening) is a set of points at about the voxel spacing.
//! A pose is discarded when any point falls in an unobserved voxel or at negative SDF; of the
//! rest the one with the largest sum of SDF values wins. Points outside the grid count as free
//! at the truncation distance (the map covers the workspace around the target).
//!
//! Ours differs in two ways. The points cover the volume the hand sweeps on its straight
//! approach from the pre-grasp pose, not only the grasp pose (see [`HandPoints::swept`]). And a
//! point collides closer to a surface than a clearance the map earns ([`Clearance`]): a fixed
//! part plus a multiple of the surface's standard deviation where the point lies, so that a
//! gap seen with high variance is too narrow and the same gap seen clean is not.

use crate::point_lanes::{lanes_of, Group, Locator, PointLanes, LANES};
use crate::point_runs::{PointRuns, RUN};
use crate::sample::{refine_at_grid, GridPose};
use nalgebra::{Isometry3, Vector3};
use pcag_core::map_view::{floor_index, MapView};
use std::sync::atomic::{AtomicU8, Ordering};
use wire::grid::{Voxel, BLOCK_SIDE, BLOCK_VOXELS};
use wire::truncated::block_at_truncation;

/// Angle between neighbouring approach directions, degrees (paper: 10).
pub const APPROACH_STEP_DEG: f64 = 10.0;

/// Approach directions per pair ([`approach_directions`]): both ends of the semicircle.
pub const APPROACHES: usize = (180.0 / APPROACH_STEP_DEG) as usize + 1;

/// The hand as points in the grasp frame.
#[derive(Debug, Clone)]
pub struct HandPoints {
    points: Vec<Vector3<f64>>,
    /// Their runs' boxes.
    runs: PointRuns,
    /// The points in lanes, for locating four at a time.
    lanes: PointLanes,
    /// Every [`PROBE_STRIDE`]-th point in lanes: the sparse probe's.
    probe_lanes: PointLanes,
}

impl HandPoints {
    /// The palm and both fingers at `opening`, points at most `spacing` apart; finger points
    /// first (they meet obstacles first, and a colliding pose stops at its first bad point).
    pub fn new(opening: f64, spacing: f64) -> Self {
        Self::swept(opening, spacing, 0.0)
    }

    /// The volume the palm and both fingers at `opening` sweep on a straight approach of
    /// `back` m into the grasp pose, points at most `spacing` apart, finger points first.
    pub fn swept(opening: f64, spacing: f64, back: f64) -> Self {
        let mut points: Vec<Vector3<f64>> =
            pcag_core::hand::swept_hand_points(opening, spacing, back)
                .into_iter()
                .map(Vector3::from)
                .collect();
        let palm = pcag_core::hand::PALM.swept_back(back);
        let in_palm =
            |p: &Vector3<f64>| (0..3).all(|a| (p[a] - palm.centre[a]).abs() <= palm.half[a] + 1e-9);
        points.sort_by_key(|p| in_palm(p));
        let runs = PointRuns::new(&points);
        let lanes = PointLanes::new(&points);
        let probe_lanes = PointLanes::new(points.iter().step_by(PROBE_STRIDE));
        Self {
            points,
            runs,
            lanes,
            probe_lanes,
        }
    }

    /// The points.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }

    /// Their runs of [`RUN`] consecutive points (none: [`Self::without_runs`]).
    pub fn runs(&self) -> &PointRuns {
        &self.runs
    }

    /// The same points without runs: every check reads them one by one.
    pub fn without_runs(mut self) -> Self {
        self.runs = PointRuns::default();
        self
    }
}

/// The grasp frame at `centre` with closing axis `axis` and approach `approach`. The closing
/// axis's sign is free for a parallel gripper; y is chosen not to point up, which keeps the
/// eye-in-hand camera (mounted on the hand's −y side) above the grasp rather than under it.
pub fn grasp_pose(
    centre: &Vector3<f64>,
    axis: &Vector3<f64>,
    approach: &Vector3<f64>,
) -> Isometry3<f64> {
    let z = approach.normalize();
    let across = axis - z * axis.dot(&z);
    let closing = if across.z > 0.0 { -across } else { across };
    pcag_core::hand::grasp_frame(centre, &z, &closing)
}

/// The approach directions on the upper semicircle perpendicular to `axis`.
pub fn approach_directions(axis: &Vector3<f64>) -> Vec<Vector3<f64>> {
    let p = axis.normalize();
    let down = -Vector3::z();
    let mut d = down - p * down.dot(&p);
    if d.norm() < 1e-6 {
        // A vertical axis: every perpendicular approach is horizontal; start from x.
        d = Vector3::x() - p * p.x;
    }
    let d = d.normalize();
    let e = p.cross(&d);
    (0..APPROACHES)
        .map(|i| {
            let theta = (-90.0 + APPROACH_STEP_DEG * i as f64).to_radians();
            d * theta.cos() + e * theta.sin()
        })
        .collect()
}

/// How close to a surface a hand point may come: `base + sigmas · σ`, where σ² = 1/W + τ̂² of
/// the voxel the point lies in (the variance of the surface's estimated position plus its
/// learned measurement noise: high for a surface seen few times or noisily). Voxels at the
/// truncation distance (free space more than a band away from any surface) need no margin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    /// Fixed part, m.
    pub base: f64,
    /// Standard deviations of the surface added to it.
    pub sigmas: f64,
    /// Unobserved voxels whose centre lies above this height (world z, m) count as free
    /// space; `f64::INFINITY` for the grasp pose and its approach (unobserved is occupied).
    pub free_above_z: f64,
}

impl Clearance {
    /// The clearance a point in `voxel` (observed) needs, m.
    pub fn at(&self, voxel: &Voxel) -> f64 {
        if self.sigmas == 0.0 {
            return self.base;
        }
        let variance = 1.0 / voxel.weight as f64 + voxel.tau2 as f64;
        self.base + self.sigmas * variance.sqrt()
    }
}

/// What the transfer check needs to know about a map once: the top of everything it has seen
/// and which 8³ blocks are free space as a whole, so that most hand points cost one lookup in
/// a thousand flags rather than a voxel read from 8 MB.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FreeSpace {
    /// The height (world z, m) of the highest observed voxel inside a surface (μ̂ < 0), plus
    /// a truncation; −∞ when nothing is observed inside a surface. The views look down on the
    /// scene from above it, so an object reaching higher would have been seen; unobserved
    /// voxels up there are the grid's corners that no view covered.
    pub top: f64,
    /// Per block: every voxel observed at free-space distance, or unobserved above `top`.
    free: Vec<bool>,
}

impl FreeSpace {
    /// One pass over `map`'s blocks from the top down, stopping below the highest layer of
    /// blocks that holds a surface (the blocks further down are not marked free: their points
    /// are read one by one). Blocks that `known` has found at the truncation throughout are
    /// free without a read (the swept hand's checks classify most of those up there).
    pub fn of(map: &MapView, known: &TruncatedBlocks) -> Self {
        let g = map.geometry();
        let free_mu = (FREE_SPACE * g.truncation) as f32;
        let voxels = map.voxels();
        let layout = map.layout();
        let per_side = layout.blocks_per_side();
        let per_layer = per_side * per_side;
        let layer_z = |b: usize, layer: usize| {
            let z = (b / per_layer) * BLOCK_SIDE + layer;
            g.origin[2] + (z as f64 + 0.5) * g.voxel_size
        };
        // Per block: whether every observed voxel is at free-space distance, and the lowest
        // voxel layer holding an unobserved voxel (a block's z layers are 64 voxels each).
        let mut summary = vec![(false, f64::NEG_INFINITY); layout.block_count()];
        let mut top = f64::NEG_INFINITY;
        for block_layer in (0..per_side).rev() {
            for b in block_layer * per_layer..(block_layer + 1) * per_layer {
                if known.known_at_truncation(b) {
                    // Observed throughout, at free-space distance, no surface.
                    summary[b] = (true, f64::INFINITY);
                    continue;
                }
                let block = &voxels[b * BLOCK_VOXELS..(b + 1) * BLOCK_VOXELS];
                let (mut all_far, mut lowest_unobserved) = (true, f64::INFINITY);
                for (layer, plane) in block.chunks_exact(BLOCK_SIDE * BLOCK_SIDE).enumerate() {
                    let (unobserved, surface, near) = plane_summary(plane, free_mu);
                    all_far &= !near;
                    if unobserved && lowest_unobserved.is_infinite() {
                        lowest_unobserved = layer_z(b, layer);
                    }
                    if surface {
                        top = top.max(layer_z(b, layer));
                    }
                }
                summary[b] = (all_far, lowest_unobserved);
            }
            if top.is_finite() {
                break;
            }
        }
        let top = top + g.truncation;
        let free = summary
            .into_iter()
            .map(|(far, unobserved)| far && unobserved > top)
            .collect();
        Self { top, free }
    }

    /// True when the point at grid coordinates `g` lies in a block that is free space as a
    /// whole, or outside the grid (which the check counts as free): the plain definition that
    /// [`pose_nearest`]'s lanes are tested against.
    #[cfg(test)]
    fn is_free_at_grid(&self, map: &MapView, g: [f64; 3]) -> bool {
        let n = map.side() as f64;
        if g.iter().any(|&c| !(0.0..n).contains(&c)) {
            return true;
        }
        let (block, _) = map
            .layout()
            .locate(g[0] as usize, g[1] as usize, g[2] as usize);
        self.is_free_block(block)
    }

    /// True when block `block` is free space as a whole.
    #[inline]
    fn is_free_block(&self, block: usize) -> bool {
        self.free.get(block).copied().unwrap_or(false)
    }
}

/// Of one plane of voxels: whether one is unobserved, whether an observed one lies inside a
/// surface (μ̂ < 0), and whether an observed one is nearer a surface than `free_mu` (or has a NaN
/// μ̂). Branch-free, so that the compiler keeps the loop free of jumps: this pass over the top of
/// the map is a fifth of a grasp step that checks a transfer.
fn plane_summary(plane: &[Voxel], free_mu: f32) -> (bool, bool, bool) {
    let (mut unobserved, mut surface, mut near) = (0u8, 0u8, 0u8);
    for v in plane {
        let observed = u8::from(v.is_observed());
        unobserved |= observed ^ 1;
        surface |= observed & u8::from(v.mu < 0.0);
        near |= observed & (u8::from(v.mu >= free_mu) ^ 1);
    }
    (unobserved != 0, surface != 0, near != 0)
}

/// The smallest μ̂ of the hand points at `pose` (the truncation for points in blocks that
/// `space` knows to be free), `None` when one collides or lies in unknown space (as
/// [`pose_score`]).
pub fn pose_nearest(
    map: &MapView,
    hand: &HandPoints,
    pose: &Isometry3<f64>,
    clearance: &Clearance,
    space: &FreeSpace,
) -> Option<f64> {
    let truncation = map.geometry().truncation;
    let to_grid = GridPose::new(map, pose);
    let locator = Locator::new(map, &to_grid);
    let mut group = Group::default();
    let mut nearest = truncation;
    let points = hand.points();
    for run in 0..points.len().div_ceil(RUN) {
        // A run in free blocks has no point to read.
        if hand
            .runs()
            .all_in_blocks(run, map, &to_grid, |b| space.is_free_block(b))
        {
            continue;
        }
        let end = ((run + 1) * RUN).min(points.len());
        for start in (run * RUN..end).step_by(LANES) {
            locator.locate(&hand.lanes, start / LANES, &mut group);
            // Outside the grid is free, as is a point in a free block: the other lanes, in
            // order.
            let read = group.lanes_in_blocks(0..end - start, |b| !space.is_free_block(b));
            for j in lanes_of(read) {
                let g = group.coords(j);
                // NaN lies outside the grid here, as the plain definition has it.
                if g.iter().any(|c| c.is_nan()) {
                    continue;
                }
                let voxel = &map.voxels()[group.voxel[j]];
                let z = to_grid.world_z(&points[start + j]);
                nearest = nearest.min(voxel_mu(map, g, voxel, z, clearance)?);
            }
        }
    }
    Some(nearest)
}

// The transfer check's runs start at the start of a group of lanes.
const _: () = assert!(RUN.is_multiple_of(LANES));

/// Fraction of the truncation at and above which a voxel is free space for the clearance
/// (μ̂ is clipped there, so it says "at least a band away", not where a surface is).
pub const FREE_SPACE: f64 = 0.98;

/// Every this many hand points are read before the rest: a pose collides mostly over a region
/// of many points (the palm in a neighbour, a finger in the table), which the sparse pass meets
/// after a fraction of the reads a pass in order needs before it gets there (lockstep clutter:
/// a colliding pose read 29 % of the points in order before its first bad one, 8 % this way).
pub const PROBE_STRIDE: usize = 16;

/// The score of eq. 21 for the hand points at `pose`, `None` when one collides or lies in
/// unknown space. A point collides where μ̂ is below its [`Clearance`]; within a voxel of that,
/// μ̂ is interpolated at the point itself (see [`crate::sample::read`]).
///
/// Every [`PROBE_STRIDE`]-th point is read first ([`HandAt::probe`]), and only then μ̂ summed
/// over all points in their order ([`HandAt::sum`]). Whether a pose collides does not depend on
/// the order in which its points are read, and the score is the same sum in the same order, so
/// the result is that of one pass in order bit for bit; a free pose costs a sixteenth more
/// reads, a colliding one usually far fewer.
pub fn pose_score(
    map: &MapView,
    hand: &HandPoints,
    pose: &Isometry3<f64>,
    clearance: &Clearance,
    blocks: &TruncatedBlocks,
) -> Option<f64> {
    let at = HandAt::new(map, hand, pose, clearance, blocks);
    if !at.probe() {
        return None;
    }
    let mut score = PartialScore::default();
    at.sum(&mut score, usize::MAX)?;
    Some(score.sum)
}

/// Eq. 21's sum over the first points of the hand, in their order, to be carried on (see
/// [`HandAt::sum`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PartialScore {
    /// Points summed.
    pub points: usize,
    /// Their μ̂, summed in order.
    pub sum: f64,
}

impl PartialScore {
    /// An upper bound of the whole sum over `total` points of a map with `truncation`: each
    /// point's μ̂ lies in [0, truncation], and the bound allows for the rounding of the
    /// additions still to come (at most (1 + 2⁻⁵³)ⁿ, far below the factor used).
    pub fn bound(&self, total: usize, truncation: f64) -> f64 {
        if self.points >= total {
            return self.sum;
        }
        (self.sum + (total - self.points) as f64 * truncation) * (1.0 + 1e-9)
    }
}

/// The hand points at one pose on one map: what reads a point's μ̂ for eq. 21.
pub struct HandAt<'a> {
    map: &'a MapView<'a>,
    hand: &'a HandPoints,
    points: &'a [Vector3<f64>],
    runs: &'a PointRuns,
    to_grid: GridPose,
    clearance: &'a Clearance,
    blocks: &'a TruncatedBlocks,
}

impl<'a> HandAt<'a> {
    /// `hand` at `pose` on `map`, points needing `clearance`, `blocks` learnt as they are read.
    pub fn new(
        map: &'a MapView<'a>,
        hand: &'a HandPoints,
        pose: &Isometry3<f64>,
        clearance: &'a Clearance,
        blocks: &'a TruncatedBlocks,
    ) -> Self {
        Self {
            map,
            hand,
            points: hand.points(),
            runs: hand.runs(),
            to_grid: GridPose::new(map, pose),
            clearance,
            blocks,
        }
    }

    /// False when one of every [`PROBE_STRIDE`]-th point collides or lies in unknown space.
    pub fn probe(&self) -> bool {
        self.probe_from(&[]).is_none()
    }

    /// A point that collides or lies in unknown space, `None` when none of every
    /// [`PROBE_STRIDE`]-th does: the points `hints` first (the pose passes or fails as with
    /// [`Self::probe`], only sooner where a hint collides again).
    pub fn probe_from(&self, hints: &[usize]) -> Option<usize> {
        if let Some(&k) = hints
            .iter()
            .find(|&&k| k < self.points.len() && self.mu_at(&self.points[k]).is_none())
        {
            return Some(k);
        }
        let locator = Locator::new(self.map, &self.to_grid);
        let lanes = &self.hand.probe_lanes;
        let mut group = Group::default();
        for k in 0..lanes.groups() {
            locator.locate(lanes, k, &mut group);
            // Only a point whose voxel is read can collide; the lanes in order.
            for j in lanes_of(self.to_read(&group, 0..lanes.len() - k * LANES)) {
                let point = (k * LANES + j) * PROBE_STRIDE;
                if self.mu_in(&group, j, &self.points[point]).is_none() {
                    return Some(point);
                }
            }
        }
        None
    }

    /// Carries `score` on over at most `count` more points, `None` when one of them collides
    /// or lies in unknown space. Summed in the points' order, in pieces or at once: the same
    /// sum bit for bit. A whole run of points in blocks at the truncation (or outside the
    /// grid) adds the truncation once per point without reading them: the value each point's
    /// read would give.
    pub fn sum(&self, score: &mut PartialScore, count: usize) -> Option<()> {
        let end = score.points.saturating_add(count).min(self.points.len());
        let truncation = self.map.geometry().truncation;
        let mut k = score.points;
        while k < end {
            let run = k / RUN;
            let run_end = ((run + 1) * RUN).min(self.points.len());
            let stop = run_end.min(end);
            if k == run * RUN && stop == run_end && self.run_at_truncation(run) {
                for _ in k..stop {
                    score.sum += truncation;
                }
            } else {
                // The groups of lanes that hold points k..stop (a piece may start or end
                // inside one), each point's μ̂ added in order.
                let locator = Locator::new(self.map, &self.to_grid);
                let mut group = Group::default();
                let mut i = k;
                while i < stop {
                    let first = i / LANES * LANES;
                    let end = (first + LANES).min(stop);
                    locator.locate(&self.hand.lanes, first / LANES, &mut group);
                    let lanes = (i - first)..(end - first);
                    let mut mu = [truncation; LANES];
                    for j in lanes_of(self.to_read(&group, lanes.clone())) {
                        mu[j] = self.mu_in(&group, j, &self.points[first + j])?;
                    }
                    for mu in &mu[lanes] {
                        score.sum += mu;
                    }
                    i = end;
                }
            }
            k = stop;
        }
        score.points = end;
        Some(())
    }

    /// True when every point of run `run` lies in a block at the truncation throughout or
    /// outside the grid.
    fn run_at_truncation(&self, run: usize) -> bool {
        self.runs.all_in_blocks(run, self.map, &self.to_grid, |b| {
            self.blocks.at_truncation(self.map, b)
        })
    }

    /// μ̂ at hand point `p` (see [`voxel_mu`]): the truncation outside the grid, and without a
    /// read in a block that `blocks` knows to hold the truncation throughout (the value its
    /// voxel would give).
    #[inline]
    fn mu_at(&self, p: &Vector3<f64>) -> Option<f64> {
        let map = self.map;
        let g = self.to_grid.apply(p);
        let [x, y, z] = g.map(floor_index);
        let n = map.side() as isize;
        if !(x >= 0 && y >= 0 && z >= 0 && x < n && y < n && z < n) {
            return Some(map.geometry().truncation);
        }
        let (block, inner) = map.layout().locate(x as usize, y as usize, z as usize);
        self.mu_in_voxel(g, block * BLOCK_VOXELS + inner, p)
    }

    /// μ̂ at hand point `p`, at grid coordinates `g` inside the grid, in voxel `voxel` (its
    /// index in the flat slice): without a read where its block is at the truncation
    /// throughout (the value its voxel would give).
    #[inline]
    fn mu_in_voxel(&self, g: [f64; 3], voxel: usize, p: &Vector3<f64>) -> Option<f64> {
        let map = self.map;
        if self.blocks.at_truncation(map, voxel / BLOCK_VOXELS) {
            return Some(map.geometry().truncation);
        }
        let z = self.to_grid.world_z(p);
        voxel_mu(map, g, &map.voxels()[voxel], z, self.clearance)
    }

    /// The lanes among `lanes` of `group` whose μ̂ may need a read: inside the grid, in a block
    /// not known to be at the truncation throughout (the others' is the truncation).
    #[inline]
    fn to_read(&self, group: &Group, lanes: std::ops::Range<usize>) -> u8 {
        group.lanes_in_blocks(lanes, |b| !self.blocks.known_at_truncation(b))
    }

    /// [`Self::mu_at`] of hand point `p`, lane `j` of `group`, a lane inside the grid.
    #[inline]
    fn mu_in(&self, group: &Group, j: usize, p: &Vector3<f64>) -> Option<f64> {
        self.mu_in_voxel(group.coords(j), group.voxel[j], p)
    }
}

/// Which blocks of one map hold free space at the truncation in every voxel: observed, with μ̂
/// exactly the map's truncation (free space that no measurement ever put nearer a surface). A
/// hand point in such a block has μ̂ = the truncation and collides with nothing, whatever its
/// clearance, so the collision sum need not read its voxel: most of the swept hand lies in
/// free space above and beside the target, and those reads were a quarter of a grasp step.
/// The integrator classifies every block it publishes as it copies it ([`wire::truncated`]), so
/// on its maps no block is read to be classified. On a map without classes, each block is
/// classified the first time a point falls in it. The step's threads share the classes;
/// classifying is deterministic, so two threads that classify a block at once store the same
/// class.
pub struct TruncatedBlocks {
    /// Per block: 0 not classified yet, 1 at the truncation throughout, 2 not.
    class: Vec<AtomicU8>,
}

impl TruncatedBlocks {
    /// The blocks of `map` classified as its producer found them ([`MapView::truncated_block`],
    /// the integrator's maps), else nothing classified yet.
    pub fn new(map: &MapView) -> Self {
        Self {
            class: (0..map.layout().block_count())
                .map(|b| {
                    AtomicU8::new(match map.truncated_block(b) {
                        Some(true) => 1,
                        Some(false) => 2,
                        None => 0,
                    })
                })
                .collect(),
        }
    }

    /// How many blocks were classified so far: (at the truncation throughout, not).
    pub fn classified(&self) -> (usize, usize) {
        let count = |c: u8| {
            self.class
                .iter()
                .filter(|x| x.load(Ordering::Relaxed) == c)
                .count()
        };
        (count(1), count(2))
    }

    /// Whether block `block` was classified already and found at the truncation throughout.
    #[inline]
    pub fn known_at_truncation(&self, block: usize) -> bool {
        self.class[block].load(Ordering::Relaxed) == 1
    }

    /// Whether every voxel of block `block` of `map` is observed at exactly the truncation.
    #[inline]
    fn at_truncation(&self, map: &MapView, block: usize) -> bool {
        match self.class[block].load(Ordering::Relaxed) {
            1 => true,
            2 => false,
            _ => {
                let voxels = &map.voxels()[block * BLOCK_VOXELS..(block + 1) * BLOCK_VOXELS];
                let all = block_at_truncation(voxels, map.geometry().truncation);
                self.class[block].store(if all { 1 } else { 2 }, Ordering::Relaxed);
                all
            }
        }
    }
}

/// μ̂ at the hand point at grid coordinates `g` and world height `z` for eq. 21's sum (the
/// truncation outside the grid), `None` when the point collides or lies in unknown space.
/// μ̂ is capped at the truncation (a voxel's μ̂ can end a rounding above it), so that each
/// point adds at most the truncation to the sum ([`PartialScore::bound`]). The plain
/// definition, one point at a time, that the checks' lanes ([`crate::point_lanes`]) are tested
/// against.
#[cfg(test)]
fn point_mu(map: &MapView, g: [f64; 3], z: f64, clearance: &Clearance) -> Option<f64> {
    let voxel = map.voxel_checked(floor_index(g[0]), floor_index(g[1]), floor_index(g[2]));
    let Some(voxel) = voxel else {
        return Some(map.geometry().truncation);
    };
    voxel_mu(map, g, voxel, z, clearance)
}

/// μ̂ at the hand point at grid coordinates `g` inside the grid and world height `z` for eq.
/// 21's sum, from `voxel`, the voxel containing them; `None` when the point collides or lies
/// in unknown space. μ̂ is capped at the truncation (a voxel's μ̂ can end a rounding above it),
/// so that each point adds at most the truncation to the sum ([`PartialScore::bound`]).
#[inline]
fn voxel_mu(
    map: &MapView,
    g: [f64; 3],
    voxel: &Voxel,
    z: f64,
    clearance: &Clearance,
) -> Option<f64> {
    let truncation = map.geometry().truncation;
    if !voxel.is_observed() {
        return (z > clearance.free_above_z).then_some(truncation);
    }
    if voxel.mu as f64 >= FREE_SPACE * truncation {
        return Some((voxel.mu as f64).min(truncation));
    }
    let needed = clearance.at(voxel);
    let mu = refine_at_grid(map, g, voxel, needed + map.geometry().voxel_size);
    (mu >= needed).then_some(mu.min(truncation))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn approaches_are_perpendicular_to_the_axis_and_never_point_up() {
        for axis in [
            Vector3::x(),
            Vector3::new(1.0, 1.0, 0.3).normalize(),
            Vector3::z(),
        ] {
            let dirs = approach_directions(&axis);
            assert_eq!(dirs.len(), 19);
            for d in &dirs {
                assert!(d.dot(&axis).abs() < 1e-9);
                assert!(d.z <= 1e-9, "{d:?} points up");
                assert!((d.norm() - 1.0).abs() < 1e-9);
            }
            for w in dirs.windows(2) {
                assert!((w[0].angle(&w[1]).to_degrees() - 10.0).abs() < 1e-6);
            }
        }
        // A horizontal axis: the middle approach is straight down.
        assert!((approach_directions(&Vector3::x())[9] + Vector3::z()).norm() < 1e-9);
    }

    /// The plain definition of the score: every point in order, `None` at the first that
    /// collides.
    fn score_in_order(
        map: &MapView,
        hand: &HandPoints,
        pose: &Isometry3<f64>,
        clearance: &Clearance,
    ) -> Option<f64> {
        let to_grid = GridPose::new(map, pose);
        let mut sum = 0.0;
        for p in hand.points() {
            sum += point_mu(map, to_grid.apply(p), to_grid.world_z(p), clearance)?;
        }
        Some(sum)
    }

    #[test]
    fn the_score_probed_sparsely_first_is_the_score_in_order_bit_for_bit() {
        use crate::surface::tests::boxes_on_table;
        let size = 0.00375;
        let table = 0.03;
        let target = (
            Vector3::new(0.15, 0.15, table + 0.05),
            Vector3::new(0.025, 0.05, 0.05),
        );
        let neighbour = (
            Vector3::new(0.15, 0.26, table + 0.04),
            Vector3::new(0.03, 0.02, 0.04),
        );
        // The truncation an f32 holds, as a fused map's is, so that free space is at it exactly.
        let truncation = (4.0 * size) as f32 as f64;
        let (g, mut v) = boxes_on_table(size, table, &[target, neighbour], truncation, 1e8);
        // A pocket nobody saw, behind the target.
        let layout = wire::grid::GridLayout::new(80).unwrap();
        for (x, y, z) in voxels_of_box([20, 48, 10], [32, 60, 30]) {
            v[layout.flat_index(x, y, z)].weight = 0.0;
        }
        let map = MapView::new(&g, &v).unwrap();
        let hand = HandPoints::swept(0.08, size, 0.1);
        let clearance = Clearance {
            base: 0.002,
            sigmas: 2.0,
            free_above_z: f64::INFINITY,
        };
        let (mut free, mut colliding, mut hint_held, mut across_held) = (0, 0, 0, 0);
        let mut passed_runs = 0;
        let blocks = TruncatedBlocks::new(&map);
        // Per approach, the point that collided at the last pair (as the step keeps them).
        let mut across = [None; APPROACHES];
        for dx in [-0.03, 0.0, 0.02] {
            for dz in [0.02, 0.04] {
                let centre = target.0 + Vector3::new(dx, 0.0, dz);
                for axis in [
                    Vector3::x(),
                    Vector3::y(),
                    Vector3::new(1.0, 1.0, 0.2).normalize(),
                ] {
                    let mut collided = None;
                    for (index, approach) in approach_directions(&axis).into_iter().enumerate() {
                        let pose = grasp_pose(&centre, &axis, &approach);
                        let expected = score_in_order(&map, &hand, &pose, &clearance);
                        let got = pose_score(&map, &hand, &pose, &clearance, &blocks);
                        assert_eq!(got.map(f64::to_bits), expected.map(f64::to_bits));
                        // Summed in pieces that keep to the runs and in pieces that cut them
                        // (and the groups of lanes): the same sum.
                        let at = HandAt::new(&map, &hand, &pose, &clearance, &blocks);
                        for piece in [8 * RUN, 100, 7] {
                            let mut score = PartialScore::default();
                            let whole = loop {
                                if at.sum(&mut score, piece).is_none() {
                                    break None;
                                }
                                if score.points == hand.points().len() {
                                    break Some(score.sum);
                                }
                            };
                            assert_eq!(whole.map(f64::to_bits), expected.map(f64::to_bits));
                        }
                        passed_runs += (0..hand.runs().len())
                            .filter(|&r| at.run_at_truncation(r))
                            .count();
                        // The probe from the last approach's colliding point decides the same.
                        let at = HandAt::new(&map, &hand, &pose, &clearance, &blocks);
                        let hinted = at.probe_from(collided.as_slice());
                        assert_eq!(hinted.is_none(), at.probe());
                        assert_eq!(hinted.is_none(), expected.is_some());
                        hint_held += usize::from(hinted.is_some() && hinted == collided);
                        // And from the point that collided at this approach of the last pair.
                        let from_across = at.probe_from(across[index].as_slice());
                        assert_eq!(from_across.is_none(), expected.is_some());
                        across_held +=
                            usize::from(from_across.is_some() && from_across == across[index]);
                        across[index] = from_across.or(across[index]);
                        collided = hinted.or(collided);
                        match got {
                            Some(_) => free += 1,
                            None => colliding += 1,
                        }
                    }
                }
            }
        }
        assert!(
            free >= 4 && colliding >= 4,
            "{free} free, {colliding} colliding"
        );
        assert!(
            hint_held > colliding / 4,
            "the last colliding point collided again in {hint_held} of {colliding}"
        );
        assert!(
            across_held > colliding / 4,
            "the last pair's colliding point collided again in {across_held} of {colliding}"
        );
        // Many runs were passed whole.
        assert!(passed_runs > 1000, "{passed_runs} runs passed");
        // The hand swept through blocks both at the truncation throughout and not.
        let (truncated, other) = blocks.classified();
        assert!(
            truncated > 10 && other > 10,
            "{truncated} at the truncation, {other} not"
        );
    }

    /// A box on a table in an 80³ map whose truncation is an f32 value (as the integrator's),
    /// with the voxels of the boxes `unseen` (lo, hi) unobserved: (geometry, voxels, layout).
    fn box_with_unseen(
        unseen: &[([usize; 3], [usize; 3])],
    ) -> (wire::MapGeometry, Vec<Voxel>, wire::grid::GridLayout) {
        use crate::surface::tests::boxes_on_table;
        let size = 0.00375;
        let target = (
            Vector3::new(0.15, 0.15, 0.1),
            Vector3::new(0.025, 0.05, 0.05),
        );
        let truncation = (4.0 * size) as f32 as f64;
        let (g, mut v) = boxes_on_table(size, 0.03, &[target], truncation, 1e8);
        let layout = wire::grid::GridLayout::new(80).unwrap();
        for &(lo, hi) in unseen {
            for (x, y, z) in voxels_of_box(lo, hi) {
                v[layout.flat_index(x, y, z)].weight = 0.0;
            }
        }
        (g, v, layout)
    }

    #[test]
    fn the_nearest_mu_passing_runs_in_free_blocks_is_the_nearest_point_by_point() {
        // Unobserved corners up high, where no view reaches, and a pocket beside the box.
        let (g, v, _) =
            box_with_unseen(&[([0, 0, 70], [12, 80, 80]), ([50, 30, 20], [60, 40, 36])]);
        let map = MapView::new(&g, &v).unwrap();
        let blocks = TruncatedBlocks::new(&map);
        let space = FreeSpace::of(&map, &blocks);
        let hand = HandPoints::new(0.08, 2.0 * g.voxel_size);
        // Every point in order, as the transfer check read them before runs.
        let point_by_point = |pose: &Isometry3<f64>, clearance: &Clearance| {
            let to_grid = GridPose::new(&map, pose);
            let mut nearest = g.truncation;
            for p in hand.points() {
                let at = to_grid.apply(p);
                if !space.is_free_at_grid(&map, at) {
                    nearest = nearest.min(point_mu(&map, at, to_grid.world_z(p), clearance)?);
                }
            }
            Some(nearest)
        };
        let clearance = Clearance {
            base: 0.006,
            sigmas: 2.0,
            free_above_z: space.top,
        };
        let (mut clear, mut near, mut colliding) = (0, 0, 0);
        for k in 0..400 {
            let t = k as f64 / 400.0;
            // From above the scene down past the box, turning as it goes.
            let at = Vector3::new(0.05 + 0.25 * t, 0.3 - 0.2 * t, 0.32 - 0.25 * t);
            let turn = nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(
                std::f64::consts::PI + 0.3 * t,
                0.4 * t,
                2.0 * t,
            ));
            let pose = Isometry3::from_parts(at.into(), turn);
            let expected = point_by_point(&pose, &clearance);
            let got = pose_nearest(&map, &hand, &pose, &clearance, &space);
            assert_eq!(
                got.map(f64::to_bits),
                expected.map(f64::to_bits),
                "pose {k}"
            );
            match got {
                None => colliding += 1,
                Some(m) if m < FREE_SPACE * g.truncation => near += 1,
                Some(_) => clear += 1,
            }
        }
        assert!(
            clear > 50 && near > 10 && colliding > 50,
            "{clear} {near} {colliding}"
        );
    }

    #[test]
    fn free_space_is_the_same_with_blocks_known_at_the_truncation() {
        // Unobserved corners up high, where no view reaches, and a pocket beside the box.
        let (g, v, layout) =
            box_with_unseen(&[([0, 0, 70], [12, 80, 80]), ([50, 30, 20], [60, 40, 36])]);
        let map = MapView::new(&g, &v).unwrap();
        let unknown = TruncatedBlocks::new(&map);
        let known = TruncatedBlocks::new(&map);
        for b in 0..layout.block_count() {
            known.at_truncation(&map, b);
        }
        let (truncated, other) = known.classified();
        assert!(truncated > 100 && other > 100, "{truncated}, {other}");
        let plain = FreeSpace::of(&map, &unknown);
        assert_eq!(FreeSpace::of(&map, &known), plain);
        assert!(plain.free.iter().filter(|&&f| f).count() > truncated / 2);
    }

    #[test]
    fn the_classes_a_map_carries_are_those_its_blocks_get_when_read() {
        let (g, v, layout) = box_with_unseen(&[([0, 0, 70], [12, 80, 80])]);
        let truncation = g.truncation;
        let plain = MapView::new(&g, &v).unwrap();
        let read = TruncatedBlocks::new(&plain);
        assert_eq!(read.classified(), (0, 0), "a plain view carries no classes");
        for b in 0..layout.block_count() {
            read.at_truncation(&plain, b);
        }
        let classes = wire::truncated::TruncatedBlocks::of_voxels(&v, truncation);
        let carried = TruncatedBlocks::new(&plain.with_truncated(&classes));
        let (truncated, other) = read.classified();
        assert!(truncated > 100 && other > 100, "{truncated}, {other}");
        assert_eq!(carried.classified(), (truncated, other));
        for b in 0..layout.block_count() {
            assert_eq!(carried.known_at_truncation(b), read.known_at_truncation(b));
        }
        // Classes not marked complete are not used.
        let incomplete = wire::truncated::TruncatedBlocks {
            complete: 0,
            ..classes
        };
        let ignored = TruncatedBlocks::new(&plain.with_truncated(&incomplete));
        assert_eq!(ignored.classified(), (0, 0));
    }

    /// The voxel coordinates of the box `lo..hi`.
    fn voxels_of_box(lo: [usize; 3], hi: [usize; 3]) -> Vec<(usize, usize, usize)> {
        let mut out = Vec::new();
        for z in lo[2]..hi[2] {
            for y in lo[1]..hi[1] {
                for x in lo[0]..hi[0] {
                    out.push((x, y, z));
                }
            }
        }
        out
    }

    #[test]
    fn a_plane_summary_is_the_plain_definition() {
        let free_mu = 0.0147f32;
        let mus = [-0.01, -0.0, 0.0, 0.005, 0.0147, 0.015, f32::NAN];
        let weights = [0.0, 1e-3, 5.0];
        // Every voxel kind alone in a plane of far, observed voxels, and all of them together.
        let far = Voxel {
            mu: 0.015,
            weight: 3.0,
            ..Voxel::default()
        };
        let mut planes = Vec::new();
        for &mu in &mus {
            for &weight in &weights {
                let mut plane = vec![far; BLOCK_SIDE * BLOCK_SIDE];
                plane[17] = Voxel {
                    mu,
                    weight,
                    ..Voxel::default()
                };
                planes.push(plane);
            }
        }
        let all: Vec<Voxel> = mus
            .iter()
            .flat_map(|&mu| weights.iter().map(move |&weight| (mu, weight)))
            .map(|(mu, weight)| Voxel {
                mu,
                weight,
                ..Voxel::default()
            })
            .collect();
        planes.push(all);
        planes.push(vec![far; BLOCK_SIDE * BLOCK_SIDE]);
        for plane in &planes {
            let unobserved = plane.iter().any(|v| !v.is_observed());
            let surface = plane.iter().any(|v| v.is_observed() && v.mu < 0.0);
            let near = !plane.iter().all(|v| !v.is_observed() || v.mu >= free_mu);
            assert_eq!(plane_summary(plane, free_mu), (unobserved, surface, near));
        }
    }
}
