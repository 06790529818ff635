//! Hand points located four at a time: the grid coordinates and voxel indices of four points in
//! one pass of 256-bit arithmetic (AVX2, detected at run time), where each point alone took a
//! matrix product, three floors and a block lookup in scalar code, the sparse probe's whole
//! cost at most of its points (nine in ten lie in blocks of free space, whose voxel is never
//! read). The coordinates are those of [`GridPose::apply`] bit for bit (the same products and
//! sums in the same order, without fused multiply-adds), so every check reads what it read.

use crate::sample::GridPose;
use nalgebra::Vector3;
use pcag_core::map_view::MapView;
use std::ops::Range;
use wire::grid::{GridLayout, BLOCK_SIDE, BLOCK_VOXELS};

// The 256-bit path divides and multiplies by the block's side with shifts of 3, 6 and 9.
const _: () = assert!(BLOCK_SIDE == 8);

/// Points per group.
pub const LANES: usize = 4;

/// Points as three coordinate arrays, padded to a multiple of [`LANES`] with copies of the last.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointLanes {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    len: usize,
}

impl PointLanes {
    /// `points` in lanes.
    pub fn new<'a>(points: impl IntoIterator<Item = &'a Vector3<f64>>) -> Self {
        let mut lanes = Self::default();
        for p in points {
            lanes.x.push(p.x);
            lanes.y.push(p.y);
            lanes.z.push(p.z);
        }
        lanes.len = lanes.x.len();
        if let (Some(&x), Some(&y), Some(&z)) = (lanes.x.last(), lanes.y.last(), lanes.z.last()) {
            while !lanes.x.len().is_multiple_of(LANES) {
                lanes.x.push(x);
                lanes.y.push(y);
                lanes.z.push(z);
            }
        }
        lanes
    }

    /// Points (without the padding).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there is no point.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Groups of [`LANES`] points (the last may be padded).
    pub fn groups(&self) -> usize {
        self.x.len() / LANES
    }
}

/// Where the four points of one group fall.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Group {
    /// Grid coordinates, per axis the four lanes'.
    pub g: [[f64; LANES]; 3],
    /// Bit j set: lane j lies inside the grid.
    pub inside: u8,
    /// Per lane inside the grid: the voxel's index in the flat slice of blocks' voxels.
    pub voxel: [usize; LANES],
}

impl Group {
    /// Grid coordinates of lane `j`.
    #[inline]
    pub fn coords(&self, j: usize) -> [f64; 3] {
        [self.g[0][j], self.g[1][j], self.g[2][j]]
    }

    /// The lanes among `lanes` that lie inside the grid in a block for which `read` holds, as
    /// bits: without a branch per lane, since which blocks hold follows no pattern. (A lane
    /// outside the grid keeps an earlier group's voxel index, or 0: in range, masked out.)
    #[inline]
    pub fn lanes_in_blocks(&self, lanes: Range<usize>, read: impl Fn(usize) -> bool) -> u8 {
        let mut bits = 0;
        for (j, &voxel) in self.voxel.iter().enumerate() {
            bits |= u8::from(read(voxel / BLOCK_VOXELS)) << j;
        }
        bits & self.inside & lane_mask(lanes)
    }
}

/// The bits of lanes `lanes` (within 0..[`LANES`]).
#[inline]
fn lane_mask(lanes: Range<usize>) -> u8 {
    let below = |n: usize| ((1u16 << n.min(LANES)) - 1) as u8;
    below(lanes.end) & !below(lanes.start)
}

/// The lanes whose bits `bits` holds, in order.
#[inline]
pub fn lanes_of(mut bits: u8) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (bits != 0).then(|| {
            let j = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            j
        })
    })
}

/// Locates groups of points at one pose on one map.
pub struct Locator<'a> {
    to_grid: &'a GridPose,
    layout: GridLayout,
    avx2: bool,
}

impl<'a> Locator<'a> {
    /// For points at `to_grid` on `map`.
    pub fn new(map: &MapView, to_grid: &'a GridPose) -> Self {
        Self {
            to_grid,
            layout: map.layout(),
            avx2: avx2(),
        }
    }

    /// The same locator without the 256-bit path (for tests: both paths agree).
    #[cfg(test)]
    fn scalar(mut self) -> Self {
        self.avx2 = false;
        self
    }

    /// Locates group `k` of `lanes` into `group` (written in place: a group returned by
    /// value from the 256-bit path was copied through memory, a sixteenth of a slow step).
    #[inline]
    pub fn locate(&self, lanes: &PointLanes, k: usize, group: &mut Group) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the CPU has AVX2, and group `k` lies within the padded arrays.
            if unsafe { self.locate_avx2(lanes, k, group) } {
                return;
            }
        }
        self.locate_scalar(lanes, k, group)
    }

    /// [`Self::locate`] one point at a time, as [`GridPose::apply`] and the map's `locate` do.
    fn locate_scalar(&self, lanes: &PointLanes, k: usize, group: &mut Group) {
        let n = self.layout.side() as isize;
        group.inside = 0;
        for j in 0..LANES {
            let i = k * LANES + j;
            let g = self
                .to_grid
                .apply(&Vector3::new(lanes.x[i], lanes.y[i], lanes.z[i]));
            for (axis, c) in group.g.iter_mut().zip(g) {
                axis[j] = c;
            }
            let [x, y, z] = g.map(pcag_core::map_view::floor_index);
            if x >= 0 && y >= 0 && z >= 0 && x < n && y < n && z < n {
                group.inside |= 1 << j;
                group.voxel[j] = self.layout.flat_index(x as usize, y as usize, z as usize);
            }
        }
    }

    /// [`Self::locate`] in 256-bit lanes; false, with `group` to be written again, where a
    /// coordinate is NaN (whose floor the scalar path takes as 0: it decides those).
    ///
    /// # Safety
    /// The CPU must have AVX2, and `k` must be below `lanes.groups()`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn locate_avx2(&self, lanes: &PointLanes, k: usize, group: &mut Group) -> bool {
        use std::arch::x86_64::*;
        let at = k * LANES;
        assert!(at + LANES <= lanes.x.len());
        // SAFETY: `at + LANES` is within each array (asserted).
        let p = unsafe {
            [
                _mm256_loadu_pd(lanes.x.as_ptr().add(at)),
                _mm256_loadu_pd(lanes.y.as_ptr().add(at)),
                _mm256_loadu_pd(lanes.z.as_ptr().add(at)),
            ]
        };
        let (m, o) = self.to_grid.parts();
        let n = _mm256_set1_pd(self.layout.side() as f64);
        let zero = _mm256_setzero_pd();
        let mut g = [zero; 3];
        let mut inside = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
        let mut nan = zero;
        for (r, g) in g.iter_mut().enumerate() {
            // ((m₀p₀ + m₁p₁) + m₂p₂) + o: the matrix product's order, then the origin.
            let mut sum = _mm256_mul_pd(_mm256_set1_pd(m[r][0]), p[0]);
            sum = _mm256_add_pd(sum, _mm256_mul_pd(_mm256_set1_pd(m[r][1]), p[1]));
            sum = _mm256_add_pd(sum, _mm256_mul_pd(_mm256_set1_pd(m[r][2]), p[2]));
            *g = _mm256_add_pd(sum, _mm256_set1_pd(o[r]));
            nan = _mm256_or_pd(nan, _mm256_cmp_pd::<_CMP_UNORD_Q>(*g, *g));
            inside = _mm256_and_pd(inside, _mm256_cmp_pd::<_CMP_GE_OQ>(*g, zero));
            inside = _mm256_and_pd(inside, _mm256_cmp_pd::<_CMP_LT_OQ>(*g, n));
        }
        if _mm256_movemask_pd(nan) != 0 {
            return false;
        }
        group.inside = _mm256_movemask_pd(inside) as u8;
        for (axis, g) in group.g.iter_mut().zip(g) {
            // SAFETY: four doubles into an array of four.
            unsafe { _mm256_storeu_pd(axis.as_mut_ptr(), g) };
        }
        if group.inside != 0 {
            // Inside the grid every coordinate lies in [0, side): its floor is its truncation.
            let v = g.map(|c| _mm256_cvttpd_epi32(c));
            let mask = _mm_set1_epi32(BLOCK_SIDE as i32 - 1);
            let per_side = _mm_set1_epi32(self.layout.blocks_per_side() as i32);
            let block = _mm_add_epi32(
                _mm_mullo_epi32(
                    _mm_add_epi32(
                        _mm_mullo_epi32(_mm_srai_epi32::<3>(v[2]), per_side),
                        _mm_srai_epi32::<3>(v[1]),
                    ),
                    per_side,
                ),
                _mm_srai_epi32::<3>(v[0]),
            );
            let inner = _mm_or_si128(
                _mm_or_si128(
                    _mm_slli_epi32::<6>(_mm_and_si128(v[2], mask)),
                    _mm_slli_epi32::<3>(_mm_and_si128(v[1], mask)),
                ),
                _mm_and_si128(v[0], mask),
            );
            let flat = _mm_or_si128(_mm_slli_epi32::<9>(block), inner);
            let mut out = [0i32; LANES];
            // SAFETY: four i32 into an array of four.
            unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), flat) };
            for (j, (voxel, flat)) in group.voxel.iter_mut().zip(out).enumerate() {
                if group.inside & (1 << j) != 0 {
                    *voxel = flat as usize;
                }
            }
        }
        true
    }
}

/// Whether the CPU has AVX2 (asked once).
pub(crate) fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        static AVX2: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        *AVX2.get_or_init(|| std::arch::is_x86_feature_detected!("avx2"))
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::HandPoints;
    use crate::surface::tests::analytic_map;
    use nalgebra::{Isometry3, UnitQuaternion};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn groups_are_located_as_each_point_alone_bit_for_bit() {
        let size = 0.00375;
        let (g, v) = analytic_map(80, size, [-0.1, -0.12, 0.0], 4.0 * size, 1e6, |p| {
            p.z - 0.05
        });
        let map = MapView::new(&g, &v).unwrap();
        let hand = HandPoints::swept(0.08, size, 0.1);
        let lanes = PointLanes::new(hand.points());
        assert_eq!(lanes.len(), hand.points().len());
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut inside = 0;
        for _ in 0..200 {
            let axis = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                1.0,
            );
            let rotation = UnitQuaternion::from_scaled_axis(axis * rng.random_range(0.0..3.0));
            let at = Vector3::new(
                rng.random_range(-0.15..0.25),
                rng.random_range(-0.15..0.25),
                rng.random_range(-0.05..0.35),
            );
            let to_grid = GridPose::new(&map, &Isometry3::from_parts(at.into(), rotation));
            let locator = Locator::new(&map, &to_grid);
            let scalar = Locator::new(&map, &to_grid).scalar();
            let (mut group, mut expected) = (Group::default(), Group::default());
            for k in 0..lanes.groups() {
                locator.locate(&lanes, k, &mut group);
                scalar.locate(&lanes, k, &mut expected);
                // Lanes outside the grid keep whatever voxel index they had.
                assert_eq!((group.g, group.inside), (expected.g, expected.inside));
                for j in 0..LANES {
                    let i = (k * LANES + j).min(lanes.len() - 1);
                    let p = hand.points()[i];
                    let g = to_grid.apply(&p);
                    assert_eq!(group.coords(j).map(f64::to_bits), g.map(f64::to_bits));
                    let voxel = map.voxel_checked(
                        pcag_core::map_view::floor_index(g[0]),
                        pcag_core::map_view::floor_index(g[1]),
                        pcag_core::map_view::floor_index(g[2]),
                    );
                    assert_eq!(group.inside & (1 << j) != 0, voxel.is_some());
                    if let Some(voxel) = voxel {
                        inside += 1;
                        assert!(std::ptr::eq(voxel, &map.voxels()[group.voxel[j]]));
                    }
                }
            }
        }
        assert!(inside > 100_000, "only {inside} points inside the grid");
    }

    #[test]
    fn a_nan_coordinate_is_located_as_the_scalar_path_does() {
        let size = 0.00375;
        let (g, v) = analytic_map(16, size, [0.0; 3], 4.0 * size, 1e6, |p| p.z - 0.02);
        let map = MapView::new(&g, &v).unwrap();
        let points = [
            Vector3::new(f64::NAN, 0.01, 0.01),
            Vector3::new(0.01, 0.01, 0.01),
            Vector3::new(0.5, 0.01, 0.01),
            Vector3::new(-0.01, 0.01, 0.01),
        ];
        let lanes = PointLanes::new(&points);
        let to_grid = GridPose::new(&map, &Isometry3::identity());
        let (mut group, mut scalar) = (Group::default(), Group::default());
        Locator::new(&map, &to_grid).locate(&lanes, 0, &mut group);
        Locator::new(&map, &to_grid)
            .scalar()
            .locate(&lanes, 0, &mut scalar);
        // NaN is not equal to itself: the coordinates compared as bits.
        assert_eq!(
            group.g.map(|g| g.map(f64::to_bits)),
            scalar.g.map(|g| g.map(f64::to_bits))
        );
        assert_eq!((group.inside, group.voxel), (scalar.inside, scalar.voxel));
        // NaN's floor is 0 in the scalar lookup: inside, at voxel (0, y, z).
        assert_eq!(group.inside, 0b0011);
    }
}
