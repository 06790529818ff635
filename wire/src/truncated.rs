//! Which blocks of a map hold free space at the truncation throughout, published with the map.
//!
//! A block whose every voxel is observed with μ̂ exactly the map's truncation is free space that
//! no measurement ever put nearer a surface. The grasper's collision checks give a hand point in
//! such a block the truncation without reading its voxel, and most of the swept hand lies in
//! them. Classifying a block reads all of its 8 KB; the integrator does it as it copies the block
//! into a sample (the block is then in the cache), once per block that changed, so that no
//! consumer reads a block only to learn that it need not read it.

use crate::grid::{Voxel, MAX_BLOCKS};
use iceoryx2::prelude::ZeroCopySend;

/// Words of [`TruncatedBlocks::bits`]: a bit per block of the largest map.
pub const TRUNCATED_WORDS: usize = MAX_BLOCKS.div_ceil(64);

/// Voxels tested at a time by [`block_at_truncation`]: enough for the compiler to test them
/// side by side, few enough that a block beside a surface stops soon.
const CHUNK: usize = 16;

/// Whether every voxel of `voxels` is observed with μ̂ exactly `truncation` (`v.weight > 0` and
/// `v.mu as f64 == truncation`), tested a chunk at a time without a branch per voxel. An f32
/// converts to `truncation` only if `truncation` is an f32 value, and then exactly when it
/// equals that f32.
pub fn block_at_truncation(voxels: &[Voxel], truncation: f64) -> bool {
    let t = truncation as f32;
    if t as f64 != truncation {
        return voxels.is_empty();
    }
    let chunks = voxels.chunks_exact(CHUNK);
    let rest = chunks.remainder();
    let chunk_at = |chunk: &[Voxel]| {
        chunk
            .iter()
            .fold(true, |all, v| all & (v.weight > 0.0) & (v.mu == t))
    };
    chunks.into_iter().all(chunk_at) && chunk_at(rest)
}

/// Per block of a map, whether it is at the truncation throughout ([`block_at_truncation`] with
/// the map's truncation), as its producer computed it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct TruncatedBlocks {
    /// 1 when `bits` hold the class of every block of the map; 0 when they were not computed
    /// (a consumer then classifies the blocks itself).
    pub complete: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// Bit `b % 64` of word `b / 64`: block `b` is at the truncation throughout. 0 beyond the
    /// map's blocks.
    pub bits: [u64; TRUNCATED_WORDS],
}

impl Default for TruncatedBlocks {
    fn default() -> Self {
        Self {
            complete: 0,
            reserved: 0,
            bits: [0; TRUNCATED_WORDS],
        }
    }
}

impl TruncatedBlocks {
    /// The classes of the blocks of `voxels` (in block order, 512 a block) under `truncation`,
    /// complete.
    pub fn of_voxels(voxels: &[Voxel], truncation: f64) -> Self {
        let mut out = Self {
            complete: 1,
            ..Self::default()
        };
        for (b, block) in voxels.chunks(crate::grid::BLOCK_VOXELS).enumerate() {
            out.set(b, block_at_truncation(block, truncation));
        }
        out
    }

    /// Whether block `block` is at the truncation throughout, `None` when the bits are not
    /// complete.
    #[inline]
    pub fn get(&self, block: usize) -> Option<bool> {
        (self.complete == 1).then(|| self.bits[block / 64] >> (block % 64) & 1 == 1)
    }

    /// Sets block `block`'s bit.
    #[inline]
    pub fn set(&mut self, block: usize, at_truncation: bool) {
        let (word, bit) = (block / 64, block % 64);
        self.bits[word] = self.bits[word] & !(1 << bit) | (u64::from(at_truncation) << bit);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::BLOCK_VOXELS;

    #[test]
    fn a_block_is_at_the_truncation_as_the_plain_definition_says() {
        let truncation = (4.0 * 0.00375f64) as f32 as f64;
        let t = truncation as f32;
        let far = Voxel {
            mu: t,
            weight: 3.0,
            ..Voxel::default()
        };
        let plain =
            |voxels: &[Voxel], t: f64| voxels.iter().all(|v| v.weight > 0.0 && v.mu as f64 == t);
        let odd = [
            (t, 0.0),
            (t, -1.0),
            (t, f32::NAN),
            (f32::from_bits(t.to_bits() - 1), 3.0),
            (f32::from_bits(t.to_bits() + 1), 3.0),
            (-t, 3.0),
            (0.0, 3.0),
            (f32::NAN, 3.0),
            (f32::INFINITY, 3.0),
        ];
        let mut blocks = vec![vec![far; BLOCK_VOXELS]];
        // Each odd voxel alone, at the first, a middle and the last place of a chunk and of the
        // block.
        for &(mu, weight) in &odd {
            for at in [0, 15, 16, 17, 250, 511] {
                let mut block = vec![far; BLOCK_VOXELS];
                block[at] = Voxel {
                    mu,
                    weight,
                    ..Voxel::default()
                };
                blocks.push(block);
            }
        }
        let mut at_truncation = 0;
        for block in &blocks {
            // Whole blocks, and lengths that leave a remainder after the chunks.
            for len in [BLOCK_VOXELS, 100, 7, 0] {
                // The map's truncation, one that is no f32 value, and another.
                for truncation in [truncation, 4.0 * 0.00375, 0.0] {
                    let voxels = &block[..len];
                    assert_eq!(
                        block_at_truncation(voxels, truncation),
                        plain(voxels, truncation),
                        "{len} voxels, truncation {truncation}"
                    );
                    at_truncation += usize::from(plain(voxels, truncation) && len > 0);
                }
            }
        }
        assert!(at_truncation >= 3, "the far blocks are at the truncation");
    }

    #[test]
    fn the_bits_of_voxels_hold_each_blocks_class_and_nothing_beyond() {
        let truncation = 0.015f32 as f64;
        let far = Voxel {
            mu: truncation as f32,
            weight: 1.0,
            ..Voxel::default()
        };
        // 130 blocks (three words), every third one not at the truncation.
        let mut voxels = vec![far; 130 * BLOCK_VOXELS];
        for b in (0..130).step_by(3) {
            voxels[b * BLOCK_VOXELS + b % BLOCK_VOXELS].mu = 0.0;
        }
        let classes = TruncatedBlocks::of_voxels(&voxels, truncation);
        for b in 0..130 {
            assert_eq!(classes.get(b), Some(b % 3 != 0), "block {b}");
        }
        assert!((130..MAX_BLOCKS).all(|b| classes.get(b) == Some(false)));
        let mut unknown = classes;
        unknown.complete = 0;
        assert_eq!(unknown.get(1), None);
        let mut set = TruncatedBlocks::default();
        set.set(64, true);
        set.set(65, true);
        set.set(64, false);
        assert_eq!(set.bits[1], 2);
    }
}
