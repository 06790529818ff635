//! The voxel-grid layout shared by the integrator and every map consumer.
//!
//! The grid is a cube of `n³` voxels (`n` a multiple of [`BLOCK_SIDE`]) stored as blocks of 8³
//! voxels, block-major: block `(bx, by, bz)` is at `(bz·B + by)·B + bx` with `B = n / 8`, and
//! voxel `(x, y, z)` inside its block at `(z % 8)·64 + (y % 8)·8 + x % 8`. The blocked layout
//! keeps neighbours close in memory and lets the map become sparse (only blocks near surfaces)
//! later without changing consumers that go through [`GridLayout`].

use iceoryx2::prelude::ZeroCopySend;

/// Voxels along one side of a block.
pub const BLOCK_SIDE: usize = 8;
/// Voxels in a block.
pub const BLOCK_VOXELS: usize = BLOCK_SIDE * BLOCK_SIDE * BLOCK_SIDE;
/// Largest supported grid side in voxels.
pub const MAX_GRID_SIDE: usize = 80;
/// Block capacity of a map: (80 / 8)³.
pub const MAX_BLOCKS: usize = (MAX_GRID_SIDE / BLOCK_SIDE).pow(3);

/// One voxel of the probabilistic TSDF (paper eq. 1–6).
///
/// `weight == 0` means unobserved: the other fields are then meaningless.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct Voxel {
    /// Signed distance estimate μ̂, metres; positive in free space, clipped to the truncation.
    pub mu: f32,
    /// Accumulated weight W, the inverse estimation variance (1/m²).
    pub weight: f32,
    /// Surface-noise estimate τ̂², m².
    pub tau2: f32,
    /// Variance v of the τ̂² estimate, m⁴.
    pub v: f32,
}

impl Voxel {
    /// True once at least one measurement was fused.
    #[inline]
    pub fn is_observed(&self) -> bool {
        self.weight > 0.0
    }
}

/// 8³ voxels, contiguous.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
pub struct VoxelBlock {
    /// The voxels in block order (see the module documentation).
    pub voxels: [Voxel; BLOCK_VOXELS],
}

impl Default for VoxelBlock {
    fn default() -> Self {
        Self {
            voxels: [Voxel::default(); BLOCK_VOXELS],
        }
    }
}

/// Index arithmetic of a cubic blocked grid of `side³` voxels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridLayout {
    side: usize,
    blocks_per_side: usize,
}

impl GridLayout {
    /// A layout of `side³` voxels; `side` must be a positive multiple of 8, at most
    /// [`MAX_GRID_SIDE`].
    pub fn new(side: usize) -> Option<Self> {
        (side > 0 && side.is_multiple_of(BLOCK_SIDE) && side <= MAX_GRID_SIDE).then_some(Self {
            side,
            blocks_per_side: side / BLOCK_SIDE,
        })
    }

    /// Voxels along one side.
    pub fn side(&self) -> usize {
        self.side
    }

    /// Blocks along one side.
    pub fn blocks_per_side(&self) -> usize {
        self.blocks_per_side
    }

    /// Number of blocks in use.
    pub fn block_count(&self) -> usize {
        self.blocks_per_side.pow(3)
    }

    /// Number of voxels.
    pub fn voxel_count(&self) -> usize {
        self.side.pow(3)
    }

    /// (block index, index inside the block) of voxel `(x, y, z)`; the caller keeps the
    /// coordinates below `side`.
    #[inline]
    pub fn locate(&self, x: usize, y: usize, z: usize) -> (usize, usize) {
        let block = self.block_index([x / BLOCK_SIDE, y / BLOCK_SIDE, z / BLOCK_SIDE]);
        let inner = ((z % BLOCK_SIDE) * BLOCK_SIDE + y % BLOCK_SIDE) * BLOCK_SIDE + x % BLOCK_SIDE;
        (block, inner)
    }

    /// Index of the block at block coordinates `b` (voxel coordinates over `BLOCK_SIDE`).
    #[inline]
    pub fn block_index(&self, b: [usize; 3]) -> usize {
        (b[2] * self.blocks_per_side + b[1]) * self.blocks_per_side + b[0]
    }

    /// Linear index of voxel `(x, y, z)` into a flat slice of blocks' voxels.
    #[inline]
    pub fn flat_index(&self, x: usize, y: usize, z: usize) -> usize {
        let (block, inner) = self.locate(x, y, z);
        block * BLOCK_VOXELS + inner
    }

    /// Inverse of [`GridLayout::flat_index`].
    #[inline]
    pub fn coords(&self, flat: usize) -> (usize, usize, usize) {
        let block = flat / BLOCK_VOXELS;
        let inner = flat % BLOCK_VOXELS;
        let b = self.blocks_per_side;
        let (bx, by, bz) = (block % b, (block / b) % b, block / (b * b));
        let (ix, iy, iz) = (
            inner % BLOCK_SIDE,
            (inner / BLOCK_SIDE) % BLOCK_SIDE,
            inner / (BLOCK_SIDE * BLOCK_SIDE),
        );
        (
            bx * BLOCK_SIDE + ix,
            by * BLOCK_SIDE + iy,
            bz * BLOCK_SIDE + iz,
        )
    }
}

/// Views a slice of blocks as a flat slice of voxels.
pub fn blocks_as_voxels(blocks: &[VoxelBlock]) -> &[Voxel] {
    // SAFETY: VoxelBlock is repr(C) and exactly BLOCK_VOXELS voxels with no padding.
    unsafe {
        core::slice::from_raw_parts(blocks.as_ptr().cast::<Voxel>(), blocks.len() * BLOCK_VOXELS)
    }
}

/// Views a mutable slice of blocks as a flat slice of voxels.
pub fn blocks_as_voxels_mut(blocks: &mut [VoxelBlock]) -> &mut [Voxel] {
    // SAFETY: as in `blocks_as_voxels`; the borrow is exclusive.
    unsafe {
        core::slice::from_raw_parts_mut(
            blocks.as_mut_ptr().cast::<Voxel>(),
            blocks.len() * BLOCK_VOXELS,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_index_is_a_bijection_with_coords() {
        let layout = GridLayout::new(16).unwrap();
        let mut seen = vec![false; layout.voxel_count()];
        for z in 0..16 {
            for y in 0..16 {
                for x in 0..16 {
                    let i = layout.flat_index(x, y, z);
                    assert!(!seen[i], "index {i} used twice");
                    seen[i] = true;
                    assert_eq!(layout.coords(i), (x, y, z));
                }
            }
        }
        assert!(seen.iter().all(|&s| s));
    }

    #[test]
    fn neighbours_along_x_inside_a_block_are_adjacent() {
        let layout = GridLayout::new(80).unwrap();
        assert_eq!(layout.flat_index(3, 5, 7) + 1, layout.flat_index(4, 5, 7));
        assert_eq!(layout.locate(8, 0, 0), (1, 0));
        assert_eq!(layout.locate(0, 8, 0), (10, 0));
        assert_eq!(layout.locate(0, 0, 8), (100, 0));
    }

    #[test]
    fn sides_that_are_not_multiples_of_eight_or_too_large_are_refused() {
        assert!(GridLayout::new(81).is_none());
        assert!(GridLayout::new(88).is_none());
        assert!(GridLayout::new(0).is_none());
        assert_eq!(GridLayout::new(80).unwrap().block_count(), MAX_BLOCKS);
    }
}
