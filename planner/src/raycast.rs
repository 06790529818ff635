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
/// (with the block's coordinates, in blocks); the voxels of a block it passes are stepped over
/// without `visit`, with the same arithmetic, so the voxels visited are exactly the others, in
/// the same order (`|_| false` visits every voxel). Returns how many voxels the ray crossed,
/// passed ones included.
///
/// A ray without a direction, or with a NaN origin, crosses only its first voxel.
///
/// A passed block costs a few sums per axis instead of a step per voxel (see [`leave_block`]):
/// most of a ray's voxels lie in free space on its way to the target.
pub fn traverse(
    origin: [f64; 3],
    dir: [f64; 3],
    t0: f64,
    t1: f64,
    side: usize,
    mut passes: impl FnMut([usize; 3]) -> bool,
    mut visit: impl FnMut([usize; 3]) -> ControlFlow<()>,
) -> u64 {
    if t0.is_nan() || t1.is_nan() || t0 > t1 || side == 0 {
        return 0;
    }
    let n = side as i64;
    let Start {
        mut voxel,
        step,
        mut t_max,
        t_delta,
    } = Start::of(origin, dir, t0, n);
    let b = |c: i64| c as usize / BLOCK_SIDE;
    let mut block = voxel.map(b);
    let mut pass = passes(block);
    // A NaN parameter (from a NaN origin) would break the order `leave_block` relies on;
    // such a ray takes the voxel path, which ends it at its first voxel.
    let skip = !t_max.iter().any(|t| t.is_nan());
    let mut crossed = 0u64;
    loop {
        crossed += 1;
        if pass && skip {
            match leave_block(&mut voxel, &mut t_max, block, step, t_delta, t1) {
                Err(inside) => return crossed + inside,
                Ok(inside) => crossed += inside,
            }
            if voxel.iter().any(|&c| c < 0 || c >= n) {
                return crossed;
            }
            block = voxel.map(b);
            pass = passes(block);
            continue;
        }
        if !pass && visit(voxel.map(|c| c as usize)).is_break() {
            return crossed;
        }
        // The axis of the nearest boundary, ties to the later axis. Branches, not masks: the
        // steps near a surface read voxels, and a predicted branch lets the CPU run ahead to
        // the next voxels' reads while the last ones miss the cache (masks were faster on
        // maps replayed from the heap and slower in the pipeline).
        let axis = if t_max[0] < t_max[1] {
            if t_max[0] < t_max[2] {
                0
            } else {
                2
            }
        } else if t_max[1] < t_max[2] {
            1
        } else {
            2
        };
        // Not only `t_max > t1`: a ray without a direction (every t infinite) or with a NaN
        // parameter ends here instead of stepping in place for ever.
        let next = t_max[axis];
        if next > t1 || next.is_nan() || next == f64::INFINITY {
            return crossed;
        }
        voxel[axis] += step[axis];
        if voxel[axis] < 0 || voxel[axis] >= n {
            return crossed;
        }
        t_max[axis] += t_delta[axis];
        // Only the stepped axis can have entered another block.
        let entered = b(voxel[axis]);
        if entered != block[axis] {
            block[axis] = entered;
            pass = passes(block);
        }
    }
}

/// Where a traversal starts: the voxel at `t0`, the step along each axis (−1, 0, 1), the
/// parameter of the next boundary on each axis and the parameter between two boundaries.
struct Start {
    voxel: [i64; 3],
    step: [i64; 3],
    t_max: [f64; 3],
    t_delta: [f64; 3],
}

impl Start {
    /// The start of the ray `origin + t·dir` at `t0` in a grid of `n` voxels a side.
    fn of(origin: [f64; 3], dir: [f64; 3], t0: f64, n: i64) -> Self {
        let start: [f64; 3] = core::array::from_fn(|a| origin[a] + dir[a] * t0);
        let voxel: [i64; 3] = core::array::from_fn(|a| (start[a].floor() as i64).clamp(0, n - 1));
        let mut out = Self {
            voxel,
            step: [0; 3],
            t_max: [f64::INFINITY; 3],
            t_delta: [f64::INFINITY; 3],
        };
        for a in 0..3 {
            if dir[a] > 0.0 {
                out.step[a] = 1;
                out.t_delta[a] = 1.0 / dir[a];
                out.t_max[a] = t0 + ((voxel[a] + 1) as f64 - start[a]) / dir[a];
            } else if dir[a] < 0.0 {
                out.step[a] = -1;
                out.t_delta[a] = -1.0 / dir[a];
                out.t_max[a] = t0 + (voxel[a] as f64 - start[a]) / dir[a];
            }
        }
        out
    }
}

/// The steps of [`traverse`] from voxel `c` (with boundary parameters `t`) in block
/// `block` to the first voxel past the block, at once: `Ok(voxels)` with `c` and `t` moved
/// there (`c` may lie outside the grid) and `voxels` the block's voxels crossed after `c`, or
/// `Err(voxels)` if the ray ends (`t1`) inside the block.
///
/// Stepping picks the axis of the smallest `t`, ties to the later axis: a total order on the
/// pairs (t, axis). Each axis's parameters are its own running sums `t + δ + δ + …`, the same
/// floats stepping would add, so the steps are these sequences merged in that order, and where
/// the ray leaves the block (and how far each axis got) follows from comparing them with the
/// first axis to reach its block boundary, without taking the steps one by one.
fn leave_block(
    c: &mut [i64; 3],
    t: &mut [f64; 3],
    block: [usize; 3],
    step: [i64; 3],
    delta: [f64; 3],
    t1: f64,
) -> Result<u64, u64> {
    let side = BLOCK_SIDE as i64;
    // Steps on each axis to its block boundary (the last one crosses it), and the parameter
    // at which it takes that last step; 0 steps for an axis the ray does not move along.
    let mut to_leave = [0i64; 3];
    let mut crossing = [f64::INFINITY; 3];
    let mut exit: Option<usize> = None;
    for a in 0..3 {
        if step[a] == 0 {
            continue;
        }
        let first = block[a] as i64 * side;
        to_leave[a] = if step[a] > 0 {
            first + side - c[a]
        } else {
            c[a] - first + 1
        };
        let mut s = t[a];
        for _ in 1..to_leave[a] {
            s += delta[a];
        }
        crossing[a] = s;
        // Ties go to the later axis: `<=` against an earlier one.
        if exit.is_none_or(|e| s <= crossing[e]) {
            exit = Some(a);
        }
    }
    let Some(e) = exit else {
        // Moving along no axis: stepping would end at the first step.
        return Err(0);
    };
    if crossing[e] > t1 {
        // The ray ends inside: every step at a parameter up to `t1` comes first, and the one
        // out of the block is not among them.
        let mut inside = 0;
        for a in 0..3 {
            let (mut s, mut taken) = (t[a], 0);
            while taken < to_leave[a] && s <= t1 {
                s += delta[a];
                taken += 1;
            }
            inside += taken as u64;
        }
        return Err(inside);
    }
    let out = crossing[e];
    let mut inside = to_leave[e] as u64 - 1;
    for a in 0..3 {
        if a == e || step[a] == 0 {
            continue;
        }
        // Steps of axis a before the crossing: at a smaller parameter, or at the same one if
        // a comes later (ties to the later axis); fewer than its own `to_leave`, as e's
        // crossing comes first.
        let mut taken = 0;
        while taken < to_leave[a] && (t[a] < out || (t[a] == out && a > e)) {
            t[a] += delta[a];
            taken += 1;
        }
        inside += taken as u64;
        c[a] += step[a] * taken;
    }
    c[e] += step[e] * to_leave[e];
    t[e] = out + delta[e];
    Ok(inside)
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

    /// The textbook loop (Amanatides & Woo) that [`traverse`] must step exactly as,
    /// from the same start.
    fn reference(origin: [f64; 3], dir: [f64; 3], t0: f64, t1: f64, side: usize) -> Vec<[i64; 3]> {
        let n = side as i64;
        let Start {
            mut voxel,
            step,
            mut t_max,
            t_delta,
        } = Start::of(origin, dir, t0, n);
        let mut out = Vec::new();
        loop {
            out.push(voxel);
            let axis = if t_max[0] < t_max[1] {
                if t_max[0] < t_max[2] {
                    0
                } else {
                    2
                }
            } else if t_max[1] < t_max[2] {
                1
            } else {
                2
            };
            if t_max[axis] > t1 {
                return out;
            }
            voxel[axis] += step[axis];
            if voxel[axis] < 0 || voxel[axis] >= n {
                return out;
            }
            t_max[axis] += t_delta[axis];
        }
    }

    #[test]
    fn passed_blocks_are_left_at_once_and_the_rest_steps_as_the_textbook_loop() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let side = 32;
        let blocks = side / BLOCK_SIDE;
        let (mut skipped, mut visited) = (0usize, 0usize);
        for case in 0..3000 {
            // Rays from outside and inside the grid, some along an axis or a face diagonal
            // (zero components and ties between the axes' boundaries).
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
        }
        assert!(
            skipped > 10_000 && visited > 10_000,
            "{skipped} skipped, {visited} visited"
        );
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
