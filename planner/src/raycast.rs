//! Voxel-exact ray traversal (Amanatides & Woo 1987) in continuous grid coordinates, where voxel
//! `i` spans `[i, i + 1)` on each axis.

use core::ops::ControlFlow;
use wire::grid::BLOCK_SIDE;

/// Parameters `(t_enter, t_exit)` at which the ray `origin + t·dir` is inside the box `[lo, hi]`
/// (slab test), or `None` if it misses or the box lies behind `t = 0`.
pub fn intersect_box(
    origin: [f64; 3],
    dir: [f64; 3],
    lo: [f64; 3],
    hi: [f64; 3],
) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for a in 0..3 {
        if dir[a] == 0.0 {
            if origin[a] < lo[a] || origin[a] > hi[a] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / dir[a];
        let (mut ta, mut tb) = ((lo[a] - origin[a]) * inv, (hi[a] - origin[a]) * inv);
        if ta > tb {
            core::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
    }
    (t0 <= t1).then_some((t0, t1))
}

/// Visits, in order, every voxel of a `side³` grid that the ray `origin + t·dir` crosses for
/// `t` in `[t0, t1]`, until `visit` breaks, but for the voxels of blocks the ray passes. The
/// caller clips `[t0, t1]` to the grid (see [`intersect_box`]); voxels outside it are never
/// visited. Each time the ray enters a block of `BLOCK_SIDE³` voxels, `passes` is asked once
/// (with the block's coordinates, in blocks); the voxels of a block it passes are not visited
/// and the voxels visited are exactly the others, in the same order (`|_| false` visits every
/// voxel). Returns how many voxels the ray crossed, passed ones included.
///
/// The ray crosses the `j`-th boundary (from 0) along axis `a` at `T_a(j) = T_a(0) + j·δ_a`,
/// computed as written (not as a running sum), and steps through the boundary of smallest
/// parameter first, ties to the later axis. So any boundary's parameter is known without the
/// steps before it, and the ray passes a run of passed blocks a block at a time: the blocks'
/// own boundaries are some of the voxels' boundaries, with the same parameters, so they come
/// in the same order as stepping would take them.
///
/// A ray without a direction, or with a NaN origin, crosses only its first voxel.
pub fn traverse(
    origin: [f64; 3],
    dir: [f64; 3],
    t0: f64,
    t1: f64,
    side: usize,
    mut passes: impl FnMut([usize; 3]) -> bool,
    visit: impl FnMut([usize; 3]) -> ControlFlow<()>,
) -> u64 {
    let Some(ray) = Ray::cast(origin, dir, t0, t1, side) else {
        return 0;
    };
    let pass = passes(ray.first_block());
    ray.run([0; 3], pass, t1, side as i64, |b, _| passes(b), visit)
}

/// The axis of the smallest parameter, ties to the later axis.
#[inline]
fn nearest(t: &[f64; 3]) -> usize {
    if t[0] < t[1] {
        if t[0] < t[2] {
            0
        } else {
            2
        }
    } else if t[1] < t[2] {
        1
    } else {
        2
    }
}

/// How a run of passed blocks ended.
enum Passed {
    /// The ray ended (`t1`, or out of the grid) in the run.
    Ended,
    /// The ray entered a block that is not passed, with the steps to its first voxel taken.
    Entered,
}

/// A ray in grid coordinates: the voxel at `t0`, the step along each axis (−1, 0, 1), the
/// parameter of the first boundary on each axis and the parameter between two boundaries (0
/// on an axis the ray does not move along, whose boundaries are all at infinity).
#[derive(Debug, Clone)]
pub(crate) struct Ray {
    voxel: [i64; 3],
    step: [i64; 3],
    boundary: [f64; 3],
    delta: [f64; 3],
    /// `1/δ` per axis (0 where δ is), for a first guess at a boundary's number.
    per_t: [f64; 3],
}

impl Ray {
    /// The ray `origin + t·dir` over `[t0, t1]` in a `side³` grid, if it crosses a voxel
    /// there (`None` for an empty or NaN interval, or an empty grid).
    pub(crate) fn cast(
        origin: [f64; 3],
        dir: [f64; 3],
        t0: f64,
        t1: f64,
        side: usize,
    ) -> Option<Self> {
        if t0.is_nan() || t1.is_nan() || t0 > t1 || side == 0 {
            return None;
        }
        Some(Self::of(origin, dir, t0, side as i64))
    }

    /// The block of the ray's first voxel, in blocks.
    pub(crate) fn first_block(&self) -> [usize; 3] {
        self.voxel.map(|c| c as usize / BLOCK_SIDE)
    }

    /// The traversal of [`traverse`] from the voxel `k` steps from the first, which lies in a
    /// block that passes if `pass` (its voxels are then not visited), in a grid of `n` a side;
    /// every block entered after it is asked of `passes` with the steps to its first voxel.
    /// Returns how many voxels the ray crossed from its first, passed ones included.
    pub(crate) fn run(
        &self,
        mut k: [usize; 3],
        mut pass: bool,
        t1: f64,
        n: i64,
        mut passes: impl FnMut([usize; 3], &[usize; 3]) -> bool,
        mut visit: impl FnMut([usize; 3]) -> ControlFlow<()>,
    ) -> u64 {
        // Steps taken along each axis; the voxel is `self.voxel + self.step·k` and every voxel
        // step moves one axis, so the voxels crossed are `1 + Σ k`.
        let crossed = |k: &[usize; 3]| 1 + k.iter().sum::<usize>() as u64;
        let mut voxel = self.voxel_after(&k);
        let mut t_max = core::array::from_fn(|a| self.at(a, k[a]));
        let b = |c: i64| c as usize / BLOCK_SIDE;
        let mut block = voxel.map(b);
        // A NaN parameter (from a NaN origin) would break the order the passes rely on; such a
        // ray takes the voxel path, which ends it at its first voxel.
        let skip = !self.boundary.iter().any(|t| t.is_nan());
        loop {
            if pass && skip {
                match self.pass_blocks(&mut k, &mut block, t1, n, &mut passes) {
                    Passed::Ended => return crossed(&k),
                    Passed::Entered => {
                        voxel = self.voxel_after(&k);
                        t_max = core::array::from_fn(|a| self.at(a, k[a]));
                        pass = false;
                    }
                }
            }
            if !pass && visit(voxel.map(|c| c as usize)).is_break() {
                return crossed(&k);
            }
            let Some(axis) = self.advance(&mut voxel, &mut k, &mut t_max, t1, n) else {
                return crossed(&k);
            };
            // Only the stepped axis can have entered another block.
            let entered = b(voxel[axis]);
            if entered != block[axis] {
                block[axis] = entered;
                pass = passes(block, &k);
            }
        }
    }

    /// The ray `origin + t·dir` from `t0` in a grid of `n` voxels a side.
    fn of(origin: [f64; 3], dir: [f64; 3], t0: f64, n: i64) -> Self {
        let start: [f64; 3] = core::array::from_fn(|a| origin[a] + dir[a] * t0);
        let voxel: [i64; 3] = core::array::from_fn(|a| (start[a].floor() as i64).clamp(0, n - 1));
        let mut out = Self {
            voxel,
            step: [0; 3],
            boundary: [f64::INFINITY; 3],
            delta: [0.0; 3],
            per_t: [0.0; 3],
        };
        for a in 0..3 {
            if dir[a] > 0.0 {
                out.step[a] = 1;
                out.delta[a] = 1.0 / dir[a];
                out.boundary[a] = t0 + ((voxel[a] + 1) as f64 - start[a]) / dir[a];
            } else if dir[a] < 0.0 {
                out.step[a] = -1;
                out.delta[a] = -1.0 / dir[a];
                out.boundary[a] = t0 + (voxel[a] as f64 - start[a]) / dir[a];
            }
            out.per_t[a] = dir[a].abs();
        }
        out
    }

    /// The parameter of the `j`-th boundary along axis `a`.
    #[inline]
    fn at(&self, a: usize, j: usize) -> f64 {
        self.boundary[a] + j as f64 * self.delta[a]
    }

    /// One step from `voxel`, `k` steps from the first, with `t_max` the parameters of the
    /// next boundaries: through the nearest boundary (ties to the later axis), the axis
    /// stepped; `None` where the ray ends first (at `t1` or the grid's side `n`).
    #[inline(always)]
    fn advance(
        &self,
        voxel: &mut [i64; 3],
        k: &mut [usize; 3],
        t_max: &mut [f64; 3],
        t1: f64,
        n: i64,
    ) -> Option<usize> {
        // Branches, not masks: the steps near a surface read voxels, and a predicted branch
        // lets the CPU run ahead to the next voxels' reads while the last ones miss the cache
        // (masks were faster on maps replayed from the heap and slower in the pipeline).
        let axis = nearest(t_max);
        // Not only `t_max > t1`: a ray without a direction (every t infinite) or with a NaN
        // parameter ends here instead of stepping in place for ever.
        let next = t_max[axis];
        if next > t1 || next.is_nan() || next == f64::INFINITY {
            return None;
        }
        voxel[axis] += self.step[axis];
        if voxel[axis] < 0 || voxel[axis] >= n {
            return None;
        }
        k[axis] += 1;
        t_max[axis] = self.at(axis, k[axis]);
        Some(axis)
    }

    /// Visits, in order, the voxels the ray crosses in one block, from its voxel `k` steps
    /// from the first (up to `t1`, in a grid of `n` a side) until it leaves that block or ends:
    /// the voxels [`traverse`] visits there when the block is not passed.
    pub(crate) fn walk_block(
        &self,
        mut k: [usize; 3],
        t1: f64,
        n: i64,
        mut visit: impl FnMut([usize; 3]),
    ) {
        let mut voxel = self.voxel_after(&k);
        let mut t_max = core::array::from_fn(|a| self.at(a, k[a]));
        let block = voxel.map(|c| c as usize / BLOCK_SIDE);
        loop {
            visit(voxel.map(|c| c as usize));
            let Some(axis) = self.advance(&mut voxel, &mut k, &mut t_max, t1, n) else {
                return;
            };
            if voxel[axis] as usize / BLOCK_SIDE != block[axis] {
                return;
            }
        }
    }

    /// The voxel after `k` steps along each axis.
    #[inline]
    fn voxel_after(&self, k: &[usize; 3]) -> [i64; 3] {
        core::array::from_fn(|a| self.voxel[a] + self.step[a] * k[a] as i64)
    }

    /// The first boundary `j` in `from..=to` along axis `a` for which `before` fails, given
    /// that it holds for a first run of them (the parameters only grow) and fails at `to`.
    #[inline]
    fn first_not(
        &self,
        a: usize,
        from: usize,
        to: usize,
        x: f64,
        before: impl Fn(f64) -> bool,
    ) -> usize {
        // A guess from the parameter `x` that `before` compares with, then the exact count.
        let guess = ((x - self.boundary[a]) * self.per_t[a]).max(0.0);
        let mut j = if guess.is_finite() {
            (guess as usize).clamp(from, to)
        } else {
            from
        };
        while j > from && !before(self.at(a, j - 1)) {
            j -= 1;
        }
        while j < to && before(self.at(a, j)) {
            j += 1;
        }
        j
    }

    /// From the voxel after `k` steps, in passed block `block`, through every passed block
    /// that follows, a block at a time: ends the ray (with `k` the steps it took) or enters
    /// the first block that is not passed (with `block` that block and `k` the steps to its
    /// first voxel).
    fn pass_blocks(
        &self,
        k: &mut [usize; 3],
        block: &mut [usize; 3],
        t1: f64,
        n: i64,
        passes: &mut impl FnMut([usize; 3], &[usize; 3]) -> bool,
    ) -> Passed {
        let side = BLOCK_SIDE as i64;
        let voxel = self.voxel_after(k);
        // Per axis, the boundary that leaves the block and its parameter.
        let mut leave = [0usize; 3];
        let mut t = [f64::INFINITY; 3];
        for a in 0..3 {
            if self.step[a] == 0 {
                continue;
            }
            let first = block[a] as i64 * side;
            let to_leave = if self.step[a] > 0 {
                first + side - voxel[a]
            } else {
                voxel[a] - first + 1
            };
            leave[a] = k[a] + to_leave as usize - 1;
            t[a] = self.at(a, leave[a]);
        }
        loop {
            let e = nearest(&t);
            let out = t[e];
            if out > t1 || out.is_nan() || out == f64::INFINITY {
                // The ray ends in this block: it takes every step up to `t1` (those that
                // leave the block are later).
                for a in 0..3 {
                    if self.step[a] != 0 {
                        k[a] = self.first_not(a, k[a], leave[a], t1, |s| s <= t1);
                    }
                }
                return Passed::Ended;
            }
            // Steps before the crossing of e: at a smaller parameter, or at the same one on a
            // later axis.
            for a in 0..3 {
                if a != e && self.step[a] != 0 {
                    let before = |s: f64| s < out || (s == out && a > e);
                    k[a] = self.first_not(a, k[a], leave[a], out, before);
                }
            }
            let c = self.voxel[e] + self.step[e] * (leave[e] as i64 + 1);
            if c < 0 || c >= n {
                // The crossing leaves the grid: it is not a step to a voxel.
                k[e] = leave[e];
                return Passed::Ended;
            }
            block[e] = c as usize / BLOCK_SIDE;
            k[e] = leave[e] + 1;
            if !passes(*block, k) {
                return Passed::Entered;
            }
            leave[e] += BLOCK_SIDE;
            t[e] = self.at(e, leave[e]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn collect(origin: [f64; 3], dir: [f64; 3], side: usize) -> Vec<[usize; 3]> {
        let n = side as f64;
        let (t0, t1) = intersect_box(origin, dir, [0.0; 3], [n; 3]).unwrap();
        let mut out = Vec::new();
        traverse(
            origin,
            dir,
            t0,
            t1,
            side,
            |_| false,
            |v| {
                out.push(v);
                ControlFlow::Continue(())
            },
        );
        out
    }

    /// The textbook loop (Amanatides & Woo), each boundary's parameter `T(0) + j·δ`, that
    /// [`traverse`] must step exactly as, from the same start.
    fn reference(origin: [f64; 3], dir: [f64; 3], t0: f64, t1: f64, side: usize) -> Vec<[i64; 3]> {
        let n = side as i64;
        let ray = Ray::of(origin, dir, t0, n);
        let mut voxel = ray.voxel;
        let mut k = [0usize; 3];
        let mut out = Vec::new();
        loop {
            out.push(voxel);
            let t: [f64; 3] =
                core::array::from_fn(|a| ray.boundary[a] + k[a] as f64 * ray.delta[a]);
            // Ties to the later axis, written out rather than taken from the code under test.
            let axis = if t[0] < t[1] {
                if t[0] < t[2] {
                    0
                } else {
                    2
                }
            } else if t[1] < t[2] {
                1
            } else {
                2
            };
            if t[axis] > t1 || t[axis] == f64::INFINITY {
                return out;
            }
            voxel[axis] += ray.step[axis];
            if voxel[axis] < 0 || voxel[axis] >= n {
                return out;
            }
            k[axis] += 1;
        }
    }

    /// A ray of the tests: origin, direction and its parameters in a `side³` grid.
    struct TestRay {
        origin: [f64; 3],
        dir: [f64; 3],
        t0: f64,
        t1: f64,
    }

    /// Rays from outside and inside a `side³` grid, some along an axis or a face diagonal
    /// (zero components and ties between the axes' boundaries), some ending inside it; with
    /// `rng` drawn from once more per ray for the caller.
    fn test_rays(
        rng: &mut rand_chacha::ChaCha8Rng,
        side: usize,
        count: usize,
        mut then: impl FnMut(&mut rand_chacha::ChaCha8Rng, usize, TestRay),
    ) {
        use rand::Rng;
        for case in 0..count {
            let mut origin: [f64; 3] = if case % 3 == 0 {
                core::array::from_fn(|_| rng.random_range(0.0..side as f64))
            } else {
                core::array::from_fn(|_| rng.random_range(-20.0..side as f64 + 20.0))
            };
            let mut dir: [f64; 3] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
            match case % 7 {
                0 => dir[case % 3] = 0.0,
                1 => dir[1] = dir[0],
                2 => dir = [0.0, 0.0, if case % 2 == 0 { 1.0 } else { -1.0 }],
                // From a voxel corner along a cube diagonal: every boundary is a three-way tie.
                3 => {
                    origin = origin.map(f64::round);
                    dir = dir.map(|d| if d < 0.0 { -1.0 } else { 1.0 });
                }
                // Along a face diagonal from a voxel edge: two-way ties throughout.
                4 => {
                    origin = origin.map(f64::round);
                    dir = [dir[0].signum(), dir[1].signum(), 0.0];
                }
                _ => {}
            }
            let Some((t0, t1)) = intersect_box(origin, dir, [0.0; 3], [side as f64; 3]) else {
                continue;
            };
            let t1 = if case % 5 == 0 {
                t0 + 0.5 * (t1 - t0)
            } else {
                t1
            };
            then(
                rng,
                case,
                TestRay {
                    origin,
                    dir,
                    t0,
                    t1,
                },
            );
        }
    }

    #[test]
    fn passed_blocks_are_left_at_once_and_the_rest_steps_as_the_textbook_loop() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let side = 32;
        let blocks = side / BLOCK_SIDE;
        let (mut skipped, mut visited) = (0usize, 0usize);
        test_rays(&mut rng, side, 3000, |rng, case, ray| {
            let TestRay {
                origin,
                dir,
                t0,
                t1,
            } = ray;
            let passing: Vec<bool> = (0..blocks.pow(3)).map(|_| rng.random_bool(0.5)).collect();
            let index = |b: [usize; 3]| (b[2] * blocks + b[1]) * blocks + b[0];
            let expected = reference(origin, dir, t0, t1, side);
            let mut asked = Vec::new();
            let mut got = Vec::new();
            let crossed = traverse(
                origin,
                dir,
                t0,
                t1,
                side,
                |b| {
                    asked.push(b);
                    passing[index(b)]
                },
                |p| {
                    got.push(p.map(|c| c as i64));
                    ControlFlow::Continue(())
                },
            );
            assert_eq!(crossed as usize, expected.len(), "case {case}");
            let block = |v: &[i64; 3]| v.map(|c| c as usize / BLOCK_SIDE);
            let kept: Vec<[i64; 3]> = expected
                .iter()
                .copied()
                .filter(|v| !passing[index(block(v))])
                .collect();
            assert_eq!(got, kept, "case {case}");
            let mut entered: Vec<[usize; 3]> = expected.iter().map(block).collect();
            entered.dedup();
            assert_eq!(asked, entered, "case {case}: asked once per block entered");
            skipped += expected.len() - kept.len();
            visited += kept.len();
        });
        assert!(
            skipped > 10_000 && visited > 10_000,
            "{skipped} skipped, {visited} visited"
        );
    }

    /// The loop with each axis's parameter a running sum `T(0) + δ + δ + …`, as the traversal
    /// computed it until 2026-12-17.
    fn running_sums(
        origin: [f64; 3],
        dir: [f64; 3],
        t0: f64,
        t1: f64,
        side: usize,
    ) -> Vec<[i64; 3]> {
        let n = side as i64;
        let ray = Ray::of(origin, dir, t0, n);
        let (mut voxel, mut t) = (ray.voxel, ray.boundary);
        let mut out = Vec::new();
        loop {
            out.push(voxel);
            let axis = nearest(&t);
            if t[axis] > t1 || t[axis] == f64::INFINITY {
                return out;
            }
            voxel[axis] += ray.step[axis];
            if voxel[axis] < 0 || voxel[axis] >= n {
                return out;
            }
            t[axis] += ray.delta[axis];
        }
    }

    #[test]
    fn parameters_as_written_step_as_the_running_sums_did() {
        // Both are the exact parameters up to rounding, which decides an order only where two
        // boundaries, or a boundary and the ray's end, lie within a few ulps of each other: on
        // none of these rays that end on the grid's faces, the constructed ties between axes
        // included (their parameters are equal either way). The rays that `test_rays` ends
        // halfway are left out: for a ray that enters and leaves through opposite faces of one
        // axis, halfway is on a boundary of that axis, and the two may end a voxel apart.
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut voxels = 0;
        test_rays(&mut rng, 80, 20_000, |_, case, r| {
            if case % 5 == 0 {
                return;
            }
            let sums = running_sums(r.origin, r.dir, r.t0, r.t1, 80);
            let written = reference(r.origin, r.dir, r.t0, r.t1, 80);
            assert_eq!(written, sums, "case {case}");
            voxels += sums.len();
        });
        assert!(voxels > 400_000, "{voxels} voxels");
    }

    #[test]
    fn a_ray_without_a_direction_or_with_a_nan_origin_crosses_one_voxel() {
        for pass in [false, true] {
            for (origin, dir) in [
                ([3.5, 3.5, 3.5], [0.0; 3]),
                ([3.5, 3.5, f64::NAN], [0.0, 0.0, 1.0]),
            ] {
                let mut visits = 0;
                let crossed = traverse(
                    origin,
                    dir,
                    0.0,
                    f64::INFINITY,
                    16,
                    |_| pass,
                    |_| {
                        visits += 1;
                        ControlFlow::Continue(())
                    },
                );
                assert_eq!(
                    (crossed, visits),
                    (1, u32::from(!pass)),
                    "{origin:?} {dir:?}"
                );
            }
        }
    }

    #[test]
    fn a_visit_that_breaks_ends_the_count_at_its_voxel() {
        let mut seen = 0;
        let crossed = traverse(
            [0.5, 0.5, -1.0],
            [0.0, 0.0, 1.0],
            1.0,
            17.0,
            16,
            |b| b[2] == 0,
            |_| {
                seen += 1;
                ControlFlow::Break(())
            },
        );
        // The first block (z 0..8) is passed, the visit breaks at the first voxel after it.
        assert_eq!((seen, crossed), (1, 9));
    }

    #[test]
    fn an_axis_ray_visits_one_row() {
        let v = collect([-2.0, 3.5, 4.5], [1.0, 0.0, 0.0], 8);
        assert_eq!(v.len(), 8);
        assert!(v.iter().enumerate().all(|(i, p)| *p == [i, 3, 4]));
    }

    #[test]
    fn a_diagonal_ray_visits_face_connected_voxels_that_it_really_crosses() {
        let origin = [-1.0, 0.3, 0.2];
        let d = [1.0, 0.7, 0.45];
        let norm: f64 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let dir = d.map(|x| x / norm.sqrt());
        let v = collect(origin, dir, 16);
        assert!(v.len() > 16);
        for w in v.windows(2) {
            let diff: usize = (0..3).map(|a| w[0][a].abs_diff(w[1][a])).sum();
            assert_eq!(diff, 1, "consecutive voxels share a face: {:?}", w);
        }
        // Every visited voxel is crossed: the ray passes within the voxel's cube.
        for p in &v {
            let lo = p.map(|x| x as f64);
            let hi = p.map(|x| x as f64 + 1.0);
            assert!(intersect_box(origin, dir, lo, hi).is_some(), "{p:?}");
        }
        // And a dense sampling of the ray finds no voxel that was skipped.
        let (t0, t1) = intersect_box(origin, dir, [0.0; 3], [16.0; 3]).unwrap();
        for k in 0..10_000 {
            let t = t0 + (t1 - t0) * (k as f64 + 0.5) / 10_000.0;
            let p: [usize; 3] = core::array::from_fn(|a| (origin[a] + dir[a] * t).floor() as usize);
            assert!(v.contains(&p), "{p:?} at t {t} not visited");
        }
    }

    #[test]
    fn a_ray_that_misses_or_points_away_gives_no_interval() {
        assert!(intersect_box([-1.0, 10.0, 0.5], [1.0, 0.0, 0.0], [0.0; 3], [8.0; 3]).is_none());
        assert!(intersect_box([-1.0, 0.5, 0.5], [-1.0, 0.0, 0.0], [0.0; 3], [8.0; 3]).is_none());
    }

    #[test]
    fn breaking_stops_the_traversal() {
        let mut count = 0;
        traverse(
            [0.5, 0.5, -1.0],
            [0.0, 0.0, 1.0],
            1.0,
            9.0,
            8,
            |_| false,
            |_| {
                count += 1;
                if count == 3 {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            },
        );
        assert_eq!(count, 3);
    }
}
