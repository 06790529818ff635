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

/// Surface points bucketed by voxel, for the nearest-point lookup: a dense box of cells over
/// the points' voxels, each cell's points in index order (counted, then filled).
#[derive(Debug, Default)]
pub struct PointIndex {
    /// The box's lowest cell and its size in cells.
    lo: [i32; 3],
    dims: [i32; 3],
    /// Where each cell's points start in `order` (one more entry than cells).
    starts: Vec<u32>,
    /// Point indices, cell by cell.
    order: Vec<u32>,
    /// Each point's cell, then its box slot, and the fill cursor per cell: scratch kept
    /// between maps for its capacity.
    cells: Vec<[i32; 3]>,
    slots: Vec<usize>,
    next: Vec<u32>,
}

impl PointIndex {
    /// Rebuilds the index over `points`.
    pub fn rebuild(&mut self, map: &MapView, points: &[SurfacePoint]) {
        self.cells.clear();
        self.cells
            .extend(points.iter().map(|p| cell(map, &p.position)));
        let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
        for c in &self.cells {
            for a in 0..3 {
                lo[a] = lo[a].min(c[a]);
                hi[a] = hi[a].max(c[a]);
            }
        }
        self.lo = lo;
        self.dims = if self.cells.is_empty() {
            [0; 3]
        } else {
            core::array::from_fn(|a| hi[a] - lo[a] + 1)
        };
        let count = self.dims.iter().map(|&d| d as usize).product::<usize>();
        self.starts.clear();
        self.starts.resize(count + 1, 0);
        let mut slots = std::mem::take(&mut self.slots);
        slots.clear();
        slots.extend(
            self.cells
                .iter()
                .map(|c| self.slot(c).expect("inside the box it spans")),
        );
        self.slots = slots;
        for &k in &self.slots {
            self.starts[k + 1] += 1;
        }
        for k in 0..count {
            self.starts[k + 1] += self.starts[k];
        }
        // Fill in point order, so that each cell lists its points by index.
        self.next.clear();
        self.next.extend_from_slice(&self.starts);
        self.order.clear();
        self.order.resize(points.len(), 0);
        for (i, &k) in self.slots.iter().enumerate() {
            self.order[self.next[k] as usize] = i as u32;
            self.next[k] += 1;
        }
    }

    /// The box slot of cell `c`, `None` outside the box.
    fn slot(&self, c: &[i32; 3]) -> Option<usize> {
        let mut k = 0usize;
        for a in (0..3).rev() {
            let d = c[a].checked_sub(self.lo[a])?;
            if d < 0 || d >= self.dims[a] {
                return None;
            }
            k = k * self.dims[a] as usize + d as usize;
        }
        Some(k)
    }

    /// The points in cell `c`, by index.
    fn in_cell(&self, c: &[i32; 3]) -> &[u32] {
        match self.slot(c) {
            Some(k) => &self.order[self.starts[k] as usize..self.starts[k + 1] as usize],
            None => &[],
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
                    let around = [
                        c[0].saturating_add(dx),
                        c[1].saturating_add(dy),
                        c[2].saturating_add(dz),
                    ];
                    for &i in self.in_cell(&around) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::tests::analytic_map;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_index_finds_the_nearest_point_as_a_search_over_all_of_them_does() {
        let size = 0.004;
        let (g, v) = analytic_map(32, size, [-0.05, 0.0, 0.0], 0.016, 1e6, |p| p.z - 0.06);
        let map = MapView::new(&g, &v).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut index = PointIndex::default();
        for round in 0..3 {
            // Clustered points, some in the same voxel, a different set each round (the index
            // is rebuilt in place).
            let points: Vec<SurfacePoint> = (0..400 + 100 * round)
                .map(|_| SurfacePoint {
                    position: Vector3::new(
                        rng.random_range(-0.01..0.03),
                        rng.random_range(0.02..0.05),
                        rng.random_range(0.05..0.07),
                    ),
                    mean: Vector3::z(),
                    var: Vector3::repeat(1e-4),
                })
                .collect();
            index.rebuild(&map, &points);
            for _ in 0..2000 {
                let x = Vector3::new(
                    rng.random_range(-0.02..0.04),
                    rng.random_range(0.01..0.06),
                    rng.random_range(0.04..0.08),
                );
                // Within a voxel, every point is in the 27 cells around x's: the index then
                // finds what a search over all points finds, the first at the least distance.
                let radius = size;
                let mut brute: Option<(usize, f64)> = None;
                for (i, p) in points.iter().enumerate() {
                    let d = (p.position - x).norm();
                    if d <= radius && brute.is_none_or(|(_, b)| d < b) {
                        brute = Some((i, d));
                    }
                }
                assert_eq!(
                    index.nearest(&map, &points, &x, radius),
                    brute.map(|b| b.0),
                    "round {round}, {x:?}"
                );
            }
        }
        index.rebuild(&map, &[]);
        assert_eq!(index.nearest(&map, &[], &Vector3::zeros(), 1.0), None);
    }
}
