//! Voxel-exact ray traversal (Amanatides & Woo 1987) in continuous grid coordinates, where voxel
//! `i` spans `[i, i + 1)` on each axis.

use core::ops::ControlFlow;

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
    mut visit: impl FnMut([usize; 3]) -> ControlFlow<()>,
) {
    if t0.is_nan() || t1.is_nan() || t0 > t1 || side == 0 {
        return;
    }
    let n = side as i64;
    let start: [f64; 3] = core::array::from_fn(|a| origin[a] + dir[a] * t0);
    let mut voxel: [i64; 3] = core::array::from_fn(|a| (start[a].floor() as i64).clamp(0, n - 1));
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
    loop {
        if visit([voxel[0] as usize, voxel[1] as usize, voxel[2] as usize]).is_break() {
            return;
        }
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
            return;
        }
        voxel[axis] += step[axis];
        if voxel[axis] < 0 || voxel[axis] >= n {
            return;
        }
        t_max[axis] += t_delta[axis];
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
