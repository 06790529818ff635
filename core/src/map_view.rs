//! Read access to a fused map for its consumers (planner, grasper, tools): the geometry, the
//! block layout and the voxels together, with world ↔ grid conversions.

use wire::grid::{GridLayout, Voxel};
use wire::truncated::TruncatedBlocks;
use wire::MapGeometry;
use wire::MapSnapshot;

/// A borrowed map: geometry, layout and the flat block-ordered voxel slice, with its blocks'
/// classes where its producer computed them.
#[derive(Debug, Clone, Copy)]
pub struct MapView<'a> {
    geometry: &'a MapGeometry,
    layout: GridLayout,
    voxels: &'a [Voxel],
    truncated: Option<&'a TruncatedBlocks>,
}

/// Half-open voxel index ranges `lo[a]..hi[a]` per axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VoxelRange {
    /// First index per axis.
    pub lo: [usize; 3],
    /// One past the last index per axis.
    pub hi: [usize; 3],
}

impl VoxelRange {
    /// True if the voxel lies in the range.
    #[inline]
    pub fn contains(&self, v: [usize; 3]) -> bool {
        (0..3).all(|a| v[a] >= self.lo[a] && v[a] < self.hi[a])
    }

    /// Number of voxels in the range.
    pub fn count(&self) -> usize {
        (0..3)
            .map(|a| self.hi[a].saturating_sub(self.lo[a]))
            .product()
    }
}

impl<'a> MapView<'a> {
    /// A view of `voxels` under `geometry`; `None` if the side is invalid or the slice is short.
    pub fn new(geometry: &'a MapGeometry, voxels: &'a [Voxel]) -> Option<Self> {
        let layout = geometry.layout()?;
        (voxels.len() >= layout.voxel_count()
            && geometry.voxel_size.is_finite()
            && geometry.voxel_size > 0.0)
            .then(|| Self {
                geometry,
                layout,
                voxels: &voxels[..layout.voxel_count()],
                truncated: None,
            })
    }

    /// A view of a snapshot, `None` if its geometry is invalid; with the blocks' classes it
    /// carries when they are complete.
    pub fn of_snapshot(map: &'a MapSnapshot) -> Option<Self> {
        let view = Self::new(&map.geometry, map.voxels()?)?;
        Some(view.with_truncated(&map.truncated))
    }

    /// The same view with the blocks' classes `truncated` (ignored unless complete), which
    /// must be those of its voxels under its truncation ([`wire::truncated`]).
    pub fn with_truncated(mut self, truncated: &'a TruncatedBlocks) -> Self {
        self.truncated = (truncated.complete == 1).then_some(truncated);
        self
    }

    /// Whether block `block` is at the truncation throughout, as the map's producer found,
    /// `None` when the view has no classes.
    #[inline]
    pub fn truncated_block(&self, block: usize) -> Option<bool> {
        self.truncated.and_then(|t| t.get(block))
    }

    /// The geometry.
    pub fn geometry(&self) -> &'a MapGeometry {
        self.geometry
    }

    /// The layout.
    pub fn layout(&self) -> GridLayout {
        self.layout
    }

    /// Voxels along one side.
    #[inline]
    pub fn side(&self) -> usize {
        self.layout.side()
    }

    /// The flat voxel slice in block order.
    pub fn voxels(&self) -> &'a [Voxel] {
        self.voxels
    }

    /// Voxel `(x, y, z)`; the caller keeps the coordinates below the side.
    #[inline]
    pub fn voxel(&self, x: usize, y: usize, z: usize) -> &'a Voxel {
        &self.voxels[self.layout.flat_index(x, y, z)]
    }

    /// Voxel at signed coordinates, `None` outside the grid.
    #[inline]
    pub fn voxel_checked(&self, x: isize, y: isize, z: isize) -> Option<&'a Voxel> {
        let n = self.side() as isize;
        (x >= 0 && y >= 0 && z >= 0 && x < n && y < n && z < n)
            .then(|| self.voxel(x as usize, y as usize, z as usize))
    }

    /// The voxel containing world point `world`, `None` outside the grid.
    #[inline]
    pub fn voxel_at(&self, world: [f64; 3]) -> Option<&'a Voxel> {
        let g = self.to_grid(world);
        self.voxel_checked(floor_index(g[0]), floor_index(g[1]), floor_index(g[2]))
    }

    /// Continuous grid coordinates of a world point: voxel `i` spans `[i, i + 1)` on each axis.
    #[inline]
    pub fn to_grid(&self, world: [f64; 3]) -> [f64; 3] {
        grid_coords(self.geometry, world)
    }

    /// World point of continuous grid coordinates.
    #[inline]
    pub fn to_world(&self, grid: [f64; 3]) -> [f64; 3] {
        core::array::from_fn(|a| self.geometry.origin[a] + grid[a] * self.geometry.voxel_size)
    }

    /// The voxels whose centres lie inside the target box (clipped to the grid).
    pub fn target_range(&self) -> VoxelRange {
        VoxelRange::target_of(self.geometry)
    }
}

/// Continuous grid coordinates of a world point under `geometry` (voxel `i` spans `[i, i + 1)`
/// on each axis): [`MapView::to_grid`] without a map's voxels.
#[inline]
pub fn grid_coords(geometry: &MapGeometry, world: [f64; 3]) -> [f64; 3] {
    core::array::from_fn(|a| (world[a] - geometry.origin[a]) / geometry.voxel_size)
}

impl VoxelRange {
    /// The voxels whose centres lie inside `geometry`'s target box, clipped to its grid
    /// ([`MapView::target_range`] without a map's voxels).
    pub fn target_of(geometry: &MapGeometry) -> Self {
        let n = geometry.side as f64;
        let g = geometry;
        let lo = core::array::from_fn(|a| {
            ((g.target_min[a] - g.origin[a]) / g.voxel_size - 0.5)
                .ceil()
                .clamp(0.0, n) as usize
        });
        let hi = core::array::from_fn(|a| {
            (((g.target_max[a] - g.origin[a]) / g.voxel_size - 0.5).floor() + 1.0).clamp(0.0, n)
                as usize
        });
        Self { lo, hi }
    }
}

/// ⌊x⌋ as an integer: the same as `x.floor() as isize` for every f64 (NaN gives 0, values
/// beyond the range saturate), without the libm call that `floor` is on the baseline x86-64
/// target (it has no `roundsd`); every point lookup in the map takes three.
#[inline]
pub fn floor_index(x: f64) -> isize {
    let t = x as isize;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_index_is_floor_for_every_kind_of_value() {
        let mut xs = vec![
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            9.3e18,
            -9.3e18,
            4503599627370497.0,
            -4503599627370497.0,
        ];
        for i in -4000..4000 {
            let x = i as f64 / 64.0;
            xs.extend([x, x + 1e-12, x - 1e-12, f64::from_bits(x.to_bits() + 1)]);
        }
        for x in xs {
            assert_eq!(floor_index(x), x.floor() as isize, "⌊{x}⌋");
        }
    }

    fn geometry() -> MapGeometry {
        MapGeometry {
            origin: [-0.08, -0.08, -0.02],
            voxel_size: 0.01,
            truncation: 0.04,
            side: 16,
            reserved: 0,
            target_min: [-0.02, -0.02, 0.0],
            target_max: [0.0199, 0.0199, 0.1],
        }
    }

    #[test]
    fn target_range_holds_exactly_the_voxels_with_centres_in_the_box() {
        let g = geometry();
        let voxels = vec![Voxel::default(); 16 * 16 * 16];
        let view = MapView::new(&g, &voxels).unwrap();
        let r = view.target_range();
        for x in 0..16 {
            for y in 0..16 {
                for z in 0..16 {
                    let c = g.voxel_centre(x, y, z);
                    let inside = (0..3).all(|a| c[a] >= g.target_min[a] && c[a] <= g.target_max[a]);
                    assert_eq!(r.contains([x, y, z]), inside, "voxel {x} {y} {z}");
                }
            }
        }
        assert_eq!(r.count(), 4 * 4 * 10);
    }

    #[test]
    fn grid_and_world_coordinates_round_trip() {
        let g = geometry();
        let voxels = vec![Voxel::default(); 16 * 16 * 16];
        let view = MapView::new(&g, &voxels).unwrap();
        let p = [0.0123, -0.031, 0.07];
        let back = view.to_world(view.to_grid(p));
        assert!((0..3).all(|a| (back[a] - p[a]).abs() < 1e-12));
        assert_eq!(view.to_grid(g.origin), [0.0; 3]);
        assert!(view.voxel_checked(-1, 0, 0).is_none());
        assert!(view.voxel_checked(15, 15, 15).is_some());
        assert!(view.voxel_at(g.origin).is_some());
        assert!(view
            .voxel_at([g.origin[0] - 1e-6, g.origin[1], g.origin[2]])
            .is_none());
        assert!(
            MapView::new(&g, &voxels[..100]).is_none(),
            "short slice refused"
        );
    }
}
