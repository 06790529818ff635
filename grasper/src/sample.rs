//! Reading μ̂ at a point between voxel centres.

use nalgebra::Vector3;
use pcag_core::map_view::{floor_index, MapView};
use wire::grid::Voxel;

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
    match map.voxel_at([x.x, x.y, x.z]) {
        None => Reading::Outside,
        Some(v) if !v.is_observed() => Reading::Unobserved,
        Some(v) => Reading::Mu(refine(map, x, v, interpolate_below)),
    }
}

/// μ̂ at `x` from `voxel`, the observed voxel containing it: its value, or, where that is below
/// `interpolate_below`, μ̂ interpolated at `x` itself (the second half of [`read`], for a caller
/// that has the voxel already).
pub fn refine(map: &MapView, x: &Vector3<f64>, voxel: &Voxel, interpolate_below: f64) -> f64 {
    let mu = voxel.mu as f64;
    if mu >= interpolate_below {
        mu
    } else {
        trilinear(map, x).unwrap_or(mu)
    }
}

/// μ̂ at `x` interpolated trilinearly between the centres of the eight voxels around it
/// (observed ones only, their weights renormalised); `None` when none of them is observed.
fn trilinear(map: &MapView, x: &Vector3<f64>) -> Option<f64> {
    let g = map.to_grid([x.x, x.y, x.z]);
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
