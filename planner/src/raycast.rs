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
/// `t` in `[t0, t1]`, until `visit` breaks. The caller clips `[t0, t1]` to the grid (see
/// [`intersect_box`]); voxels outside it are never visited.
pub fn traverse(
    origin: [f64; 3],
    dir: [f64; 3],
    t0: f64,
    t1: f64,
    side: usize,
    visit: impl FnMut([usize; 3]) -> ControlFlow<()>,
) {
    traverse_blocks(origin, dir, t0, t1, side, |_| false, visit);
}

/// All ones where `on`, else zero.
#[inline(always)]
fn mask(on: bool) -> u64 {
    (on as u64).wrapping_neg()
}

/// [`traverse`] over blocks of `BLOCK_SIDE³` voxels: each time the ray enters a block,
/// `passes` is asked once (with the block's coordinates, in blocks), and the voxels of a block
/// it passes are stepped over without `visit`. The steps are those of [`traverse`], in the same
/// order and with the same arithmetic, so the voxels visited are exactly its voxels outside
/// passed blocks. Returns how many voxels the ray crossed, passed ones included.
///
/// Each step picks its axis and advances without a branch: which axis comes next is as good as
/// random along a ray, and a mispredicted branch per voxel was most of a step's time.
pub fn traverse_blocks(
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
    let start: [f64; 3] = core::array::from_fn(|a| origin[a] + dir[a] * t0);
    let voxel: [i64; 3] = core::array::from_fn(|a| (start[a].floor() as i64).clamp(0, n - 1));
    let mut step = [0i64; 3];
    let mut t_max = [f64::INFINITY; 3];
    let mut t_delta = [f64::INFINITY; 3];
    for a in 0..3 {
        if dir[a] > 0.0 {
            step[a] = 1;
            t_delta[a] = 1.0 / dir[a];
            t_max[a] = t0 + ((voxel[a] + 1) as f64 - start[a]) / dir[a];
        } else if dir[a] < 0.0 {
            step[a] = -1;
            t_delta[a] = -1.0 / dir[a];
            t_max[a] = t0 + (voxel[a] as f64 - start[a]) / dir[a];
        }
    }
    let [mut x, mut y, mut z] = voxel;
    let [mut tx, mut ty, mut tz] = t_max;
    let [dx, dy, dz] = t_delta;
    let [sx, sy, sz] = step;
    let b = |c: i64| c as usize / BLOCK_SIDE;
    let (mut bx, mut by, mut bz) = (b(x), b(y), b(z));
    let mut pass = passes([bx, by, bz]);
    let mut crossed = 0u64;
    loop {
        crossed += 1;
        if !pass && visit([x as usize, y as usize, z as usize]).is_break() {
            return crossed;
        }
        // The axis of the nearest boundary, ties to the later axis.
        let x_lt_y = tx < ty;
        let on_x = x_lt_y & (tx < tz);
        let on_y = !x_lt_y & (ty < tz);
        let on_z = !(on_x | on_y);
        let (mx, my, mz) = (mask(on_x), mask(on_y), mask(on_z));
        let t_next =
            f64::from_bits((tx.to_bits() & mx) | (ty.to_bits() & my) | (tz.to_bits() & mz));
        if t_next > t1 {
            return crossed;
        }
        x += sx & mx as i64;
        y += sy & my as i64;
        z += sz & mz as i64;
        if (x | y | z) < 0 || x >= n || y >= n || z >= n {
            return crossed;
        }
        // The axis's step added, +0.0 (which changes no t) to the others.
        tx += f64::from_bits(dx.to_bits() & mx);
        ty += f64::from_bits(dy.to_bits() & my);
        tz += f64::from_bits(dz.to_bits() & mz);
        // Compared coordinate by coordinate: an array compared whole went through memory.
        if (b(x) != bx) | (b(y) != by) | (b(z) != bz) {
            (bx, by, bz) = (b(x), b(y), b(z));
            pass = passes([bx, by, bz]);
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
        traverse(origin, dir, t0, t1, side, |v| {
            out.push(v);
            ControlFlow::Continue(())
        });
        out
    }

    /// The textbook loop (Amanatides & Woo) that [`traverse_blocks`] must step exactly as.
    fn reference(origin: [f64; 3], dir: [f64; 3], t0: f64, t1: f64, side: usize) -> Vec<[i64; 3]> {
        let n = side as i64;
        let start: [f64; 3] = core::array::from_fn(|a| origin[a] + dir[a] * t0);
        let mut voxel: [i64; 3] =
            core::array::from_fn(|a| (start[a].floor() as i64).clamp(0, n - 1));
        let mut step = [0i64; 3];
        let mut t_max = [f64::INFINITY; 3];
        let mut t_delta = [f64::INFINITY; 3];
        for a in 0..3 {
            if dir[a] > 0.0 {
                step[a] = 1;
                t_delta[a] = 1.0 / dir[a];
                t_max[a] = t0 + ((voxel[a] + 1) as f64 - start[a]) / dir[a];
            } else if dir[a] < 0.0 {
                step[a] = -1;
                t_delta[a] = -1.0 / dir[a];
                t_max[a] = t0 + (voxel[a] as f64 - start[a]) / dir[a];
            }
        }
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
    fn passing_blocks_skips_their_voxels_and_steps_as_the_textbook_loop() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let side = 32;
        let blocks = side / BLOCK_SIDE;
        let (mut skipped, mut visited) = (0usize, 0usize);
        for case in 0..3000 {
            // Rays from outside and inside the grid, some along an axis or a face diagonal
            // (zero components and ties between the axes' boundaries).
            let origin: [f64; 3] = if case % 3 == 0 {
                core::array::from_fn(|_| rng.random_range(0.0..side as f64))
            } else {
                core::array::from_fn(|_| rng.random_range(-20.0..side as f64 + 20.0))
            };
            let mut dir: [f64; 3] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
            match case % 7 {
                0 => dir[case % 3] = 0.0,
                1 => dir[1] = dir[0],
                2 => dir = [0.0, 0.0, if case % 2 == 0 { 1.0 } else { -1.0 }],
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
            let crossed = traverse_blocks(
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
    fn a_visit_that_breaks_ends_the_count_at_its_voxel() {
        let mut seen = 0;
        let crossed = traverse_blocks(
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
        traverse([0.5, 0.5, -1.0], [0.0, 0.0, 1.0], 1.0, 9.0, 8, |_| {
            count += 1;
            if count == 3 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        assert_eq!(count, 3);
    }
}
