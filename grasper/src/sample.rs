//! Reading μ̂ at a point between voxel centres.

use nalgebra::{Isometry3, Matrix3, Vector3};
use pcag_core::map_view::{floor_index, MapView};
use wire::grid::Voxel;

/// A pose as a map from the hand frame straight to the map's continuous grid coordinates: one
/// matrix product per hand point instead of a quaternion rotation, a translation and three
/// divisions.
pub struct GridPose {
    /// Rotation over the voxel size.
    scaled: Matrix3<f64>,
    /// The pose's origin in grid coordinates.
    origin: Vector3<f64>,
    /// The rotation's last row and the translation's z: world height of a hand point.
    z_row: Vector3<f64>,
    z: f64,
}

impl GridPose {
    /// `pose` (hand frame → world) for `map`.
    pub fn new(map: &MapView, pose: &Isometry3<f64>) -> Self {
        let g = map.geometry();
        let rotation = pose.rotation.to_rotation_matrix().into_inner();
        let t = pose.translation.vector;
        Self {
            scaled: rotation / g.voxel_size,
            origin: Vector3::from(map.to_grid([t.x, t.y, t.z])),
            z_row: rotation.row(2).transpose(),
            z: t.z,
        }
    }

    /// Grid coordinates of hand point `p`.
    #[inline]
    pub fn apply(&self, p: &Vector3<f64>) -> [f64; 3] {
        (self.scaled * p + self.origin).into()
    }

    /// The grid-coordinate box that holds the hand-frame box of `centre` and `half` extents at
    /// this pose: its centre and half extents (the rotated box's axis-aligned bounds).
    pub fn bounds(&self, centre: &Vector3<f64>, half: &Vector3<f64>) -> ([f64; 3], [f64; 3]) {
        (
            (self.scaled * centre + self.origin).into(),
            (self.scaled.abs() * half).into(),
        )
    }

    /// The map from the hand frame to grid coordinates as rows of the scaled rotation and the
    /// origin: `apply` gives ((m₀·p₀ + m₁·p₁) + m₂·p₂) + o per row, without fused
    /// multiply-adds ([`crate::point_lanes`] computes the same).
    pub fn parts(&self) -> ([[f64; 3]; 3], [f64; 3]) {
        let m = &self.scaled;
        (
            core::array::from_fn(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]]),
            self.origin.into(),
        )
    }

    /// World height of hand point `p`, m.
    #[inline]
    pub fn world_z(&self, p: &Vector3<f64>) -> f64 {
        self.z_row.dot(p) + self.z
    }
}

/// What the map says at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// The point is outside the grid.
    Outside,
    /// The voxel containing it is unobserved.
    Unobserved,
    /// μ̂ there, m.
    Mu(f64),
}

/// μ̂ at world point `x`: the value of the voxel containing it, or, where that is below
/// `interpolate_below`, μ̂ interpolated at `x` itself (a voxel's value is its centre's, up to
/// √3/2 voxel away, which matters near surfaces).
pub fn read(map: &MapView, x: &Vector3<f64>, interpolate_below: f64) -> Reading {
    read_at_grid(map, map.to_grid([x.x, x.y, x.z]), interpolate_below)
}

/// [`read`] at continuous grid coordinates `g` (see [`MapView::to_grid`]).
pub fn read_at_grid(map: &MapView, g: [f64; 3], interpolate_below: f64) -> Reading {
    match map.voxel_checked(floor_index(g[0]), floor_index(g[1]), floor_index(g[2])) {
        None => Reading::Outside,
        Some(v) if !v.is_observed() => Reading::Unobserved,
        Some(v) => Reading::Mu(refine_at_grid(map, g, v, interpolate_below)),
    }
}

/// μ̂ at grid coordinates `g` from `voxel`, the observed voxel containing them: its value, or,
/// where that is below `interpolate_below`, μ̂ interpolated at `g` itself (the second half of
/// [`read_at_grid`], for a caller that has the voxel already).
pub fn refine_at_grid(map: &MapView, g: [f64; 3], voxel: &Voxel, interpolate_below: f64) -> f64 {
    let mu = voxel.mu as f64;
    if mu >= interpolate_below {
        mu
    } else {
        trilinear_at_grid(map, g).unwrap_or(mu)
    }
}

/// μ̂ at grid coordinates `g` interpolated trilinearly between the centres of the eight voxels
/// around them (observed ones only, their weights renormalised); `None` when none of them is
/// observed.
fn trilinear_at_grid(map: &MapView, g: [f64; 3]) -> Option<f64> {
    // Voxel i's value lives at its centre, i + 0.5.
    let base = g.map(|c| floor_index(c - 0.5) as f64);
    let frac: [f64; 3] = core::array::from_fn(|a| g[a] - 0.5 - base[a]);
    let (mut sum, mut weight) = (0.0, 0.0);
    for corner in 0..8 {
        let d = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let Some(v) = map.voxel_checked(
            base[0] as isize + d[0] as isize,
            base[1] as isize + d[1] as isize,
            base[2] as isize + d[2] as isize,
        ) else {
            continue;
        };
        if !v.is_observed() {
            continue;
        }
        let w: f64 = (0..3)
            .map(|a| if d[a] == 1 { frac[a] } else { 1.0 - frac[a] })
            .product();
        sum += w * v.mu as f64;
        weight += w;
    }
    (weight > 1e-9).then(|| sum / weight)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::tests::analytic_map;

    #[test]
    fn a_grid_pose_puts_hand_points_where_the_world_pose_does() {
        use crate::collision::HandPoints;
        use nalgebra::{Point3, UnitQuaternion};
        let (g, v) = analytic_map(16, 0.004, [-0.03, 0.01, 0.02], 0.016, 1e6, |p| p.z - 0.05);
        let map = MapView::new(&g, &v).unwrap();
        let hand = HandPoints::swept(0.08, 0.004, 0.05);
        for (k, axis) in [Vector3::x(), Vector3::new(0.3, -1.0, 0.4), Vector3::z()]
            .into_iter()
            .enumerate()
        {
            let rotation = UnitQuaternion::from_scaled_axis(axis * (0.7 + k as f64));
            let pose = Isometry3::from_parts(Vector3::new(0.01, 0.04, 0.09).into(), rotation);
            let to_grid = GridPose::new(&map, &pose);
            for p in hand.points() {
                let w = pose * Point3::from(*p);
                let direct = map.to_grid([w.x, w.y, w.z]);
                let g = to_grid.apply(p);
                for a in 0..3 {
                    assert!((g[a] - direct[a]).abs() < 1e-9, "{g:?} vs {direct:?}");
                }
                assert!((to_grid.world_z(p) - w.z).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn a_plane_is_read_exactly_between_voxel_centres() {
        let size = 0.004;
        let (g, v) = analytic_map(32, size, [0.0; 3], 0.02, 1e6, |p| p.z - 0.0503);
        let map = MapView::new(&g, &v).unwrap();
        for z in [0.047, 0.0503, 0.0519, 0.0561] {
            let x = Vector3::new(0.0611, 0.0702, z);
            let Reading::Mu(mu) = read(&map, &x, f64::INFINITY) else {
                panic!("at z {z}: not observed");
            };
            assert!((mu - (z - 0.0503)).abs() < 1e-6, "at z {z}: {mu}");
        }
        assert_eq!(
            read(&map, &Vector3::new(-0.01, 0.05, 0.05), f64::INFINITY),
            Reading::Outside
        );
    }
}
