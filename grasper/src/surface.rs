//! Surface points of the TSDF with their gradient distributions (paper §VI, eqs. 11–13).
//!
//! A surface point lies between N6-adjacent voxels that are both observed and whose distance
//! estimates have opposite signs (μ̂₁·μ̂₂ < 0), at the linearly interpolated zero. Each of the two
//! voxels has a gradient by central differences over its N6 neighbours (eq. 11) with a diagonal
//! covariance 1/W(next) + 1/W(prev) per axis (eq. 12); the point's gradient blends both with the
//! interpolation weight (eq. 13). The SDF is positive in free space, so gradients point out of
//! the object. A voxel whose six neighbours are not all observed (or inside the grid) has no
//! gradient, and its crossings give no point.

use nalgebra::Vector3;
use pcag_core::map_view::{MapView, VoxelRange};
use wire::grid::{Voxel, BLOCK_SIDE};

/// One surface point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Position, world, m.
    pub position: Vector3<f64>,
    /// Gradient mean μ_g (differences of μ̂ over two voxels, m).
    pub mean: Vector3<f64>,
    /// Diagonal of the gradient covariance Σ_g, m².
    pub var: Vector3<f64>,
}

/// The gradient mean and covariance diagonal of voxel `(x, y, z)` (eqs. 11–12).
pub fn voxel_gradient(
    map: &MapView,
    x: usize,
    y: usize,
    z: usize,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let mut mean = Vector3::zeros();
    let mut var = Vector3::zeros();
    let c = [x as isize, y as isize, z as isize];
    for axis in 0..3 {
        let mut next = c;
        let mut prev = c;
        next[axis] += 1;
        prev[axis] -= 1;
        let n = map.voxel_checked(next[0], next[1], next[2])?;
        let p = map.voxel_checked(prev[0], prev[1], prev[2])?;
        if !(n.is_observed() && p.is_observed()) {
            return None;
        }
        mean[axis] = n.mu as f64 - p.mu as f64;
        var[axis] = 1.0 / n.weight as f64 + 1.0 / p.weight as f64;
    }
    Some((mean, var))
}

/// The surface points whose first voxel (the lower one along the axis) lies in `range`
/// (allocates its scratch; [`SurfaceScan`] keeps it between calls).
pub fn extract_surface(map: &MapView, range: &VoxelRange, out: &mut Vec<SurfacePoint>) {
    SurfaceScan::default().extract(map, range, out);
}

/// Finds surface points, keeping its scratch memory between calls.
///
/// The scan first writes one byte per voxel of the range (observed with μ̂ > 0, observed with
/// μ̂ < 0, or neither) into a dense grid in memory order, then looks for sign changes there:
/// most voxels are free space or unobserved, and this way each costs a byte compare instead of
/// three scattered voxel loads behind unpredictable branches. A candidate is then checked on
/// the voxels themselves exactly as before, so the points and their order are the same.
#[derive(Debug, Default)]
pub struct SurfaceScan {
    signs: Vec<u8>,
}

/// Sign codes: a crossing needs one of each (`POSITIVE | NEGATIVE`).
const POSITIVE: u8 = 1;
const NEGATIVE: u8 = 2;

impl SurfaceScan {
    /// The surface points whose first voxel (the lower one along the axis) lies in `range`.
    pub fn extract(&mut self, map: &MapView, range: &VoxelRange, out: &mut Vec<SurfacePoint>) {
        out.clear();
        let n = map.side();
        let (lo, hi) = (range.lo, range.hi);
        if (0..3).any(|a| hi[a] <= lo[a]) {
            return;
        }
        // The range and the neighbours one voxel up each axis, within the map.
        let ext: [usize; 3] = core::array::from_fn(|a| (hi[a] + 1).min(n) - lo[a]);
        let stride = [1, ext[0], ext[0] * ext[1]];
        fill_signs(map, lo, ext, &mut self.signs);
        for z in lo[2]..hi[2] {
            for y in lo[1]..hi[1] {
                let row = (z - lo[2]) * stride[2] + (y - lo[1]) * stride[1];
                for x in lo[0]..hi[0] {
                    let i = row + x - lo[0];
                    let sign_a = self.signs[i];
                    if sign_a == 0 {
                        continue;
                    }
                    let a = map.voxel(x, y, z);
                    let mut grad_a = None;
                    for axis in 0..3 {
                        let mut b_idx = [x, y, z];
                        b_idx[axis] += 1;
                        if b_idx[axis] >= n
                            || (sign_a | self.signs[i + stride[axis]]) != (POSITIVE | NEGATIVE)
                        {
                            continue;
                        }
                        let b = map.voxel(b_idx[0], b_idx[1], b_idx[2]);
                        if !(b.is_observed() && a.mu * b.mu < 0.0) {
                            continue;
                        }
                        if grad_a.is_none() {
                            grad_a = Some(voxel_gradient(map, x, y, z));
                        }
                        let (Some((ma, va)), Some((mb, vb))) = (
                            grad_a.flatten(),
                            voxel_gradient(map, b_idx[0], b_idx[1], b_idx[2]),
                        ) else {
                            continue;
                        };
                        // Zero of the linear interpolation, as a fraction t from a towards b.
                        let t = a.mu as f64 / (a.mu as f64 - b.mu as f64);
                        let mut g = [x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5];
                        g[axis] += t;
                        out.push(SurfacePoint {
                            position: Vector3::from(map.to_world(g)),
                            mean: ma * (1.0 - t) + mb * t,
                            var: va * (1.0 - t) + vb * t,
                        });
                    }
                }
            }
        }
    }
}

/// The sign code of every voxel of the box at `lo` with `ext` voxels per axis into `signs`, x
/// fastest. A grid row is contiguous within each block, so it is read run by run.
fn fill_signs(map: &MapView, lo: [usize; 3], ext: [usize; 3], signs: &mut Vec<u8>) {
    signs.clear();
    signs.resize(ext[0] * ext[1] * ext[2], 0);
    let (layout, voxels) = (map.layout(), map.voxels());
    for dz in 0..ext[2] {
        for dy in 0..ext[1] {
            let row = (dz * ext[1] + dy) * ext[0];
            let mut dx = 0;
            while dx < ext[0] {
                let x = lo[0] + dx;
                let run = (BLOCK_SIDE - x % BLOCK_SIDE).min(ext[0] - dx);
                let first = layout.flat_index(x, lo[1] + dy, lo[2] + dz);
                let out = &mut signs[row + dx..row + dx + run];
                for (sign, v) in out.iter_mut().zip(&voxels[first..first + run]) {
                    *sign = sign_of(v);
                }
                dx += run;
            }
        }
    }
}

/// A voxel's sign code: [`POSITIVE`], [`NEGATIVE`] or 0 (unobserved or exactly zero).
fn sign_of(v: &Voxel) -> u8 {
    let observed = v.is_observed();
    let positive = (observed & (v.mu > 0.0)) as u8 * POSITIVE;
    let negative = (observed & (v.mu < 0.0)) as u8 * NEGATIVE;
    positive | negative
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use wire::grid::{GridLayout, Voxel};
    use wire::MapGeometry;

    /// A map of side `n` and voxel `size` at `origin` filled from a signed distance function,
    /// truncated at `trunc`, every voxel observed with weight `w`.
    pub fn analytic_map(
        n: u32,
        size: f64,
        origin: [f64; 3],
        trunc: f64,
        w: f32,
        sdf: impl Fn(Vector3<f64>) -> f64,
    ) -> (MapGeometry, Vec<Voxel>) {
        let geometry = MapGeometry {
            origin,
            voxel_size: size,
            truncation: trunc,
            side: n,
            reserved: 0,
            target_min: origin,
            target_max: core::array::from_fn(|a| origin[a] + n as f64 * size),
        };
        let layout = GridLayout::new(n as usize).unwrap();
        let mut voxels = vec![Voxel::default(); layout.voxel_count()];
        for z in 0..n as usize {
            for y in 0..n as usize {
                for x in 0..n as usize {
                    let c = Vector3::from(geometry.voxel_centre(x, y, z));
                    voxels[layout.flat_index(x, y, z)] = Voxel {
                        mu: sdf(c).clamp(-trunc, trunc) as f32,
                        weight: w,
                        tau2: 0.0,
                        v: 0.0,
                    };
                }
            }
        }
        (geometry, voxels)
    }

    /// Signed distance of an axis-aligned box (centre `c`, half extents `h`).
    pub fn box_sdf(p: Vector3<f64>, c: Vector3<f64>, h: Vector3<f64>) -> f64 {
        let q = (p - c).abs() - h;
        let outside = q.sup(&Vector3::zeros()).norm();
        outside + q.max().min(0.0)
    }

    /// A table top at height `table` with boxes `(centre, half extents)` standing on it, in a
    /// map of 80³ voxels of `size` at the origin, truncated at `trunc`, every voxel observed with
    /// weight `w`. The first box is the target: the map's target bounds are its own.
    pub fn boxes_on_table(
        size: f64,
        table: f64,
        boxes: &[(Vector3<f64>, Vector3<f64>)],
        trunc: f64,
        w: f32,
    ) -> (MapGeometry, Vec<Voxel>) {
        let owned = boxes.to_vec();
        let sdf = move |p: Vector3<f64>| {
            owned
                .iter()
                .fold(p.z - table, |d, &(c, h)| d.min(box_sdf(p, c, h)))
        };
        let (mut geometry, voxels) = analytic_map(80, size, [0.0; 3], trunc, w, sdf);
        let (c, h) = boxes[0];
        geometry.target_min = (c - h).into();
        geometry.target_max = (c + h).into();
        (geometry, voxels)
    }

    fn points(geometry: &MapGeometry, voxels: &[Voxel]) -> Vec<SurfacePoint> {
        let map = MapView::new(geometry, voxels).unwrap();
        let mut out = Vec::new();
        extract_surface(&map, &map.target_range(), &mut out);
        out
    }

    #[test]
    fn signs_read_run_by_run_are_each_voxels_own_at_every_alignment() {
        let (g, v) = analytic_map(24, 0.004, [0.0; 3], 0.016, 1e6, |p| {
            (p - Vector3::new(0.05, 0.045, 0.04)).norm() - 0.03
        });
        let map = MapView::new(&g, &v).unwrap();
        let mut signs = Vec::new();
        for (lo, ext) in [
            ([0, 0, 0], [24, 24, 24]),
            ([3, 5, 7], [13, 2, 9]),
            ([7, 1, 0], [1, 1, 1]),
            ([8, 9, 15], [9, 15, 9]),
            ([5, 0, 3], [3, 24, 4]),
        ] {
            fill_signs(&map, lo, ext, &mut signs);
            let mut k = 0;
            for z in lo[2]..lo[2] + ext[2] {
                for y in lo[1]..lo[1] + ext[1] {
                    for x in lo[0]..lo[0] + ext[0] {
                        assert_eq!(signs[k], sign_of(map.voxel(x, y, z)), "{lo:?} {ext:?}");
                        k += 1;
                    }
                }
            }
            assert_eq!(k, signs.len());
        }
    }

    #[test]
    fn box_points_lie_on_the_faces_with_their_normals() {
        let (c, h) = (
            Vector3::new(0.16, 0.16, 0.16),
            Vector3::new(0.03, 0.05, 0.07),
        );
        let size = 0.005;
        let (g, v) = analytic_map(64, size, [0.0; 3], 0.02, 1e6, |p| box_sdf(p, c, h));
        let pts = points(&g, &v);
        let mut checked = 0;
        for p in &pts {
            let d = box_sdf(p.position, c, h);
            assert!(d.abs() < 0.25 * size, "point {:?} is {d} m off", p.position);
            // Away from the edges the true normal is the face's axis.
            let q = (p.position - c).abs() - h;
            let mut order = [0, 1, 2];
            order.sort_by(|&a, &b| q[b].total_cmp(&q[a]));
            if q[order[1]] > -2.0 * size {
                continue;
            }
            let mut normal = Vector3::zeros();
            normal[order[0]] = (p.position - c)[order[0]].signum();
            let angle = p.mean.angle(&normal).to_degrees();
            assert!(angle < 5.0, "gradient {:?} is {angle}° off", p.mean);
            checked += 1;
        }
        assert!(checked > 500, "{checked} face points checked");
    }

    #[test]
    fn cylinder_points_lie_on_the_surface_with_radial_normals() {
        let (c, r, hh) = (Vector3::new(0.16, 0.16, 0.16), 0.035, 0.06);
        let size = 0.005;
        let sdf = |p: Vector3<f64>| {
            let radial = (p.xy() - c.xy()).norm() - r;
            let axial = (p.z - c.z).abs() - hh;
            let outside = Vector3::new(radial.max(0.0), axial.max(0.0), 0.0).norm();
            outside + radial.max(axial).min(0.0)
        };
        let (g, v) = analytic_map(64, size, [0.0; 3], 0.02, 1e6, sdf);
        let pts = points(&g, &v);
        let mut checked = 0;
        for p in &pts {
            assert!(sdf(p.position).abs() < 0.25 * size + 1e-4);
            let radial = p.position.xy() - c.xy();
            if (p.position.z - c.z).abs() > hh - 2.0 * size || radial.norm() < r - 0.5 * size {
                continue;
            }
            let normal = Vector3::new(radial.x, radial.y, 0.0).normalize();
            let angle = p.mean.angle(&normal).to_degrees();
            assert!(angle < 5.0, "gradient {:?} is {angle}° off", p.mean);
            checked += 1;
        }
        assert!(checked > 300, "{checked} side points checked");
    }

    #[test]
    fn unobserved_voxels_give_no_points_and_weights_set_the_covariance() {
        let c = Vector3::new(0.08, 0.08, 0.08);
        let (g, mut v) = analytic_map(32, 0.005, [0.0; 3], 0.02, 400.0, |p| (p - c).norm() - 0.03);
        let pts = points(&g, &v);
        assert!(!pts.is_empty());
        // 1/W = 1/400 m² per voxel, two voxels per axis.
        assert!(pts
            .iter()
            .all(|p| (p.var - Vector3::repeat(0.005)).abs().max() < 1e-9));
        v.iter_mut().for_each(|x| x.weight = 0.0);
        assert!(points(&g, &v).is_empty());
    }
}
