//! Antipodal pairs (NOTES.md §5): from a surface point s₁, march into the object along its
//! negative mean gradient, at most half a voxel a step and up to the largest opening; the first
//! crossing back to free space (μ̂ > 0 after μ̂ < 0) is where s₂ lies, the surface point nearest
//! to that crossing. Inside the object unobserved voxels count as inside: a depth camera never
//! sees more than the truncation behind a surface, so the interior of anything wider than twice
//! the truncation (3 cm by default) is unobserved. A march that leaves the grid, meets unobserved
//! space before entering the object or never enters it gives no pair.

use crate::sample::{read, Reading};
use crate::surface::SurfacePoint;
use nalgebra::Vector3;
use pcag_core::map_view::{floor_index, MapView};
use std::collections::HashMap;

/// A pair of surface points across the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    /// Index of s₁.
    pub first: usize,
    /// Index of s₂.
    pub second: usize,
    /// Unit axis p = (s₂ − s₁)/|s₂ − s₁|.
    pub axis: Vector3<f64>,
    /// |s₂ − s₁|, m.
    pub width: f64,
}

/// Surface points bucketed by voxel, for the nearest-point lookup.
#[derive(Debug, Default)]
pub struct PointIndex {
    cells: HashMap<[i32; 3], Vec<u32>>,
}

impl PointIndex {
    /// Rebuilds the index over `points`.
    pub fn rebuild(&mut self, map: &MapView, points: &[SurfacePoint]) {
        self.cells.values_mut().for_each(Vec::clear);
        for (i, p) in points.iter().enumerate() {
            self.cells
                .entry(cell(map, &p.position))
                .or_default()
                .push(i as u32);
        }
    }

    /// The point nearest to `x` among the 27 cells around it, within `max_distance`.
    pub fn nearest(
        &self,
        map: &MapView,
        points: &[SurfacePoint],
        x: &Vector3<f64>,
        max_distance: f64,
    ) -> Option<usize> {
        let c = cell(map, x);
        let mut best: Option<(usize, f64)> = None;
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let Some(list) = self.cells.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                        continue;
                    };
                    for &i in list {
                        let d = (points[i as usize].position - x).norm();
                        if d <= max_distance && best.is_none_or(|(_, b)| d < b) {
                            best = Some((i as usize, d));
                        }
                    }
                }
            }
        }
        best.map(|(i, _)| i)
    }
}

fn cell(map: &MapView, x: &Vector3<f64>) -> [i32; 3] {
    let g = map.to_grid([x.x, x.y, x.z]);
    // Through isize, saturating as `floor() as i32` does.
    g.map(|c| floor_index(c).clamp(i32::MIN as isize, i32::MAX as isize) as i32)
}

/// The pair starting at point `first`, if the march finds one within `max_opening`.
pub fn march(
    map: &MapView,
    points: &[SurfacePoint],
    index: &PointIndex,
    first: usize,
    max_opening: f64,
) -> Option<Pair> {
    let s1 = &points[first];
    let norm = s1.mean.norm();
    if norm <= 0.0 {
        return None;
    }
    let dir = -s1.mean / norm;
    let size = map.geometry().voxel_size;
    let step = 0.5 * size;
    let steps = (max_opening / step).ceil() as usize;
    let mut inside = false;
    // The last sample: where, and its μ̂ (`None`: unobserved, inside the object).
    let mut prev = (s1.position, Some(0.0));
    for k in 1..=steps {
        let x = s1.position + dir * (step * k as f64);
        // The containing voxel's value, not interpolated.
        let mu = match read(map, &x, f64::NEG_INFINITY) {
            Reading::Outside => return None,
            Reading::Unobserved => None,
            Reading::Mu(mu) => Some(mu),
        };
        match mu {
            // The interior of an object wider than twice the truncation is never observed.
            None if inside => {}
            None => return None,
            Some(mu) if mu < 0.0 => inside = true,
            Some(mu) if inside => {
                // The zero between the last inside sample and this one (at this sample when
                // the last one was unobserved).
                let crossing = match prev.1 {
                    Some(m) => prev.0 + (x - prev.0) * (m / (m - mu)),
                    None => x,
                };
                let second = index.nearest(map, points, &crossing, 1.5 * size)?;
                let d = points[second].position - s1.position;
                let width = d.norm();
                if second == first || width <= 0.0 || width > max_opening {
                    return None;
                }
                return Some(Pair {
                    first,
                    second,
                    axis: d / width,
                    width,
                });
            }
            Some(_) if k > 4 => {
                // Two voxels without entering the object: the gradient does not point into it.
                return None;
            }
            Some(_) => {}
        }
        prev = (x, mu);
    }
    None
}
