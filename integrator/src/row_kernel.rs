//! The free-space part of fusing one frame into a row of eight voxels (one block row along grid
//! x): projection, the pixel lookup, and the update of every voxel whose measurement is clipped
//! to +truncation (most of the updated ones).
//!
//! Two implementations compute the same thing bit for bit: [`free_space_row`], portable and
//! written lane by lane without a branch, and on x86-64 [`free_space_row_avx2`] in 8-lane AVX2
//! intrinsics (with AVX2's gathers for the pixels), which the compiler does not find on its
//! own. Both apply the arithmetic of [`crate::fusion::fuse`] for x ≥ truncation operation for
//! operation and without fused multiply-adds, so the map is the same whichever runs; the tests
//! check both against `fuse` and against each other. The voxels in the surface band and behind
//! it need the pixel's incidence angle and are left to the caller, which gets the lanes'
//! measurements in [`RowLanes`].

use crate::frame::FrontalSigma;
use crate::fusion::FusionParams;
use wire::grid::{Voxel, BLOCK_SIDE};

/// What the row kernel needs of the camera and the frame.
#[derive(Clone, Copy)]
pub(crate) struct RowCamera<'a> {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub width: usize,
    pub height: usize,
    /// The depth per pixel, NaN for no measurement; at least `width × height` entries.
    pub pixels: &'a [f32],
    /// σ_s² at normal incidence, which free space takes.
    pub frontal: FrontalSigma<'a>,
    pub params: FusionParams,
}

/// The lanes of a row after the free-space update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RowLanes {
    /// The measured depth at each voxel's pixel, NaN where there is none (behind the camera,
    /// outside the image, no measurement).
    pub depth: [f32; BLOCK_SIDE],
    /// The projective signed distance, depth − the voxel's depth (NaN without a measurement).
    pub x: [f32; BLOCK_SIDE],
    /// Each voxel's pixel (0, 0 where outside the image).
    pub pixel_u: [i32; BLOCK_SIDE],
    pub pixel_v: [i32; BLOCK_SIDE],
    /// Free-space voxels updated.
    pub free: usize,
    /// Bit `ix` set: voxel `ix` has a measurement with −truncation ≤ x < truncation (the
    /// surface band and behind it, left to the caller).
    pub band: u32,
}

/// Projects the row whose first voxel centre is at camera coordinates `row` (`sx`: one voxel
/// along grid x), looks up the pixels and fuses the free-space voxels. Portable.
#[inline(always)]
pub(crate) fn free_space_row(
    cam: &RowCamera,
    row: [f32; 3],
    sx: [f32; 3],
    voxels: &mut [Voxel; BLOCK_SIDE],
) -> RowLanes {
    let params = &cam.params;
    let trunc = params.truncation;
    let (wf, hf) = (cam.width as f32, cam.height as f32);
    let mut pz = [0.0f32; BLOCK_SIDE];
    let mut inside = [false; BLOCK_SIDE];
    let mut lanes = RowLanes {
        depth: [f32::NAN; BLOCK_SIDE],
        x: [0.0; BLOCK_SIDE],
        pixel_u: [0; BLOCK_SIDE],
        pixel_v: [0; BLOCK_SIDE],
        free: 0,
        band: 0,
    };
    for ix in 0..BLOCK_SIDE {
        let fx = ix as f32;
        pz[ix] = row[2] + sx[2] * fx;
        // A voxel behind the camera gets a NaN pixel position, which fails the image test.
        let inv_z = if pz[ix] > 1e-3 {
            1.0 / pz[ix]
        } else {
            f32::NAN
        };
        let u = cam.fx * (row[0] + sx[0] * fx) * inv_z + cam.cx;
        let v = cam.fy * (row[1] + sx[1] * fx) * inv_z + cam.cy;
        inside[ix] = u >= 0.0 && v >= 0.0 && u < wf && v < hf;
        let (u, v) = if inside[ix] { (u, v) } else { (0.0, 0.0) };
        // SAFETY: 0 ≤ u < width and 0 ≤ v < height here, so both fit an i32; the conversion
        // truncates, which for these is floor.
        (lanes.pixel_u[ix], lanes.pixel_v[ix]) =
            unsafe { (u.to_int_unchecked(), v.to_int_unchecked()) };
    }
    let mut frontal = [0.0f32; BLOCK_SIDE];
    for ix in 0..BLOCK_SIDE {
        let pixel = lanes.pixel_v[ix] as usize * cam.width + lanes.pixel_u[ix] as usize;
        lanes.depth[ix] = if inside[ix] {
            cam.pixels[pixel]
        } else {
            f32::NAN
        };
        frontal[ix] = cam.frontal.sigma2(lanes.depth[ix]);
        lanes.x[ix] = lanes.depth[ix] - pz[ix];
    }
    for ix in 0..BLOCK_SIDE {
        // NaN depths fail.
        let (measured, x) = (lanes.depth[ix] > 0.0, lanes.x[ix]);
        let free = measured & (x >= trunc);
        lanes.free += free as usize;
        lanes.band |= ((measured & (x >= -trunc) & (x < trunc)) as u32) << ix;
        let voxel = &mut voxels[ix];
        let (mu, weight) = (voxel.mu, voxel.weight);
        let s =
            (frontal[ix].max(params.min_sigma2) + voxel.tau2) * params.free_space_variance_factor;
        let ws1 = 1.0 + weight * s;
        let q = 1.0 / (s * ws1);
        let rho = q * ws1;
        let first = weight <= 0.0;
        let new_mu = if first {
            trunc
        } else {
            mu + q * s * (trunc - mu)
        };
        let new_weight = if first { rho } else { weight + rho };
        voxel.mu = if free { new_mu } else { mu };
        voxel.weight = if free { new_weight } else { weight };
    }
    lanes
}

/// [`free_space_row`] in AVX2 intrinsics.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn free_space_row_avx2(
    cam: &RowCamera,
    row: [f32; 3],
    sx: [f32; 3],
    voxels: &mut [Voxel; BLOCK_SIDE],
) -> RowLanes {
    use std::arch::x86_64::*;
    let params = &cam.params;
    let set = |x: f32| _mm256_set1_ps(x);
    let lane = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
    let zero = _mm256_setzero_ps();
    let one = set(1.0);
    let nan = set(f32::NAN);
    let trunc = set(params.truncation);
    // row + s·fx, as in the portable code (no fused multiply-add).
    let along = |r: f32, s: f32| _mm256_add_ps(set(r), _mm256_mul_ps(set(s), lane));
    let pz = along(row[2], sx[2]);
    let near = _mm256_cmp_ps::<_CMP_GT_OQ>(pz, set(1e-3));
    let inv_z = _mm256_blendv_ps(nan, _mm256_div_ps(one, pz), near);
    let project = |f: f32, r: f32, s: f32, c: f32| {
        _mm256_add_ps(
            _mm256_mul_ps(_mm256_mul_ps(set(f), along(r, s)), inv_z),
            set(c),
        )
    };
    let u = project(cam.fx, row[0], sx[0], cam.cx);
    let v = project(cam.fy, row[1], sx[1], cam.cy);
    // Ordered comparisons: NaN positions are outside.
    let inside = _mm256_and_ps(
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(u, zero),
            _mm256_cmp_ps::<_CMP_GE_OQ>(v, zero),
        ),
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_LT_OQ>(u, set(cam.width as f32)),
            _mm256_cmp_ps::<_CMP_LT_OQ>(v, set(cam.height as f32)),
        ),
    );
    // Outside the image: pixel (0, 0), masked below.
    let pu = _mm256_cvttps_epi32(_mm256_and_ps(u, inside));
    let pv = _mm256_cvttps_epi32(_mm256_and_ps(v, inside));
    let pixel = _mm256_add_epi32(
        _mm256_mullo_epi32(pv, _mm256_set1_epi32(cam.width as i32)),
        pu,
    );
    assert!(cam.pixels.len() >= cam.width * cam.height);
    // SAFETY: every pixel index is inside the image, within `pixels`.
    let d = unsafe { _mm256_i32gather_ps::<4>(cam.pixels.as_ptr(), pixel) };
    let depth = _mm256_blendv_ps(nan, d, inside);
    let x = _mm256_sub_ps(depth, pz);
    // σ_s² at normal incidence, as `FrontalSigma::sigma2`. The clamp as min then max: a NaN
    // depth (a lane without a measurement, discarded below) becomes the last node, in range.
    let table = &cam.frontal;
    let fz = _mm256_max_ps(
        _mm256_min_ps(
            _mm256_mul_ps(_mm256_sub_ps(depth, set(table.z0)), set(table.inv_dz)),
            set(table.last),
        ),
        zero,
    );
    let iz = _mm256_cvttps_epi32(fz);
    assert!(table.values.len() >= table.last as usize + 2);
    // SAFETY: 0 ≤ iz ≤ last, and the table has last + 2 values.
    let (a, b) = unsafe {
        (
            _mm256_i32gather_ps::<4>(table.values.as_ptr(), iz),
            _mm256_i32gather_ps::<4>(table.values.as_ptr().add(1), iz),
        )
    };
    let s2 = _mm256_add_ps(
        a,
        _mm256_mul_ps(
            _mm256_sub_ps(b, a),
            _mm256_sub_ps(fz, _mm256_cvtepi32_ps(iz)),
        ),
    );
    let free = _mm256_and_ps(
        _mm256_cmp_ps::<_CMP_GT_OQ>(depth, zero),
        _mm256_cmp_ps::<_CMP_GE_OQ>(x, trunc),
    );
    // The voxels' fields, 4 floats apart.
    let stride = _mm256_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28);
    let fields = voxels.as_ptr() as *const f32;
    // SAFETY: the eight voxels are 32 floats; mu, weight and tau2 are their first three fields
    // (`Voxel` is repr(C)).
    let (mu, weight, tau2) = unsafe {
        (
            _mm256_i32gather_ps::<4>(fields, stride),
            _mm256_i32gather_ps::<4>(fields.add(1), stride),
            _mm256_i32gather_ps::<4>(fields.add(2), stride),
        )
    };
    let s = _mm256_mul_ps(
        _mm256_add_ps(_mm256_max_ps(s2, set(params.min_sigma2)), tau2),
        set(params.free_space_variance_factor),
    );
    let ws1 = _mm256_add_ps(one, _mm256_mul_ps(weight, s));
    let q = _mm256_div_ps(one, _mm256_mul_ps(s, ws1));
    let rho = _mm256_mul_ps(q, ws1);
    let first = _mm256_cmp_ps::<_CMP_LE_OQ>(weight, zero);
    let moved = _mm256_add_ps(
        mu,
        _mm256_mul_ps(_mm256_mul_ps(q, s), _mm256_sub_ps(trunc, mu)),
    );
    let new_mu = _mm256_blendv_ps(moved, trunc, first);
    let new_weight = _mm256_blendv_ps(_mm256_add_ps(weight, rho), rho, first);
    let mut out_mu = [0.0f32; BLOCK_SIDE];
    let mut out_weight = [0.0f32; BLOCK_SIDE];
    let mut lanes = RowLanes {
        depth: [0.0; BLOCK_SIDE],
        x: [0.0; BLOCK_SIDE],
        pixel_u: [0; BLOCK_SIDE],
        pixel_v: [0; BLOCK_SIDE],
        free: (_mm256_movemask_ps(free) as u32).count_ones() as usize,
        band: _mm256_movemask_ps(_mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(depth, zero),
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(x, _mm256_sub_ps(zero, trunc)),
                _mm256_cmp_ps::<_CMP_LT_OQ>(x, trunc),
            ),
        )) as u32,
    };
    // SAFETY: every store writes one 32-byte array.
    unsafe {
        _mm256_storeu_ps(out_mu.as_mut_ptr(), _mm256_blendv_ps(mu, new_mu, free));
        _mm256_storeu_ps(
            out_weight.as_mut_ptr(),
            _mm256_blendv_ps(weight, new_weight, free),
        );
        _mm256_storeu_ps(lanes.depth.as_mut_ptr(), depth);
        _mm256_storeu_ps(lanes.x.as_mut_ptr(), x);
        _mm256_storeu_si256(lanes.pixel_u.as_mut_ptr() as *mut __m256i, pu);
        _mm256_storeu_si256(lanes.pixel_v.as_mut_ptr() as *mut __m256i, pv);
    }
    for ix in 0..BLOCK_SIDE {
        (voxels[ix].mu, voxels[ix].weight) = (out_mu[ix], out_weight[ix]);
    }
    lanes
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::frame::SigmaTable;
    use crate::fusion::fuse;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const W: usize = 64;
    const H: usize = 48;

    /// The fusion tests' parameters, with free space weighted down as by default.
    pub(crate) fn params() -> FusionParams {
        FusionParams {
            free_space_variance_factor: 10.0,
            ..crate::fusion::tests::params()
        }
    }

    /// A depth image with holes (NaN) around 0.5 m, and random rows of voxels, some behind the
    /// camera or outside the image, with states from unobserved to well observed.
    struct Case {
        pixels: Vec<f32>,
        row: [f32; 3],
        sx: [f32; 3],
        voxels: [Voxel; BLOCK_SIDE],
    }

    /// A row of voxel states from unobserved to well observed under `p`.
    pub(crate) fn random_voxels(rng: &mut ChaCha8Rng, p: &FusionParams) -> [Voxel; BLOCK_SIDE] {
        core::array::from_fn(|_| {
            if rng.random_bool(0.3) {
                p.unobserved()
            } else {
                Voxel {
                    mu: rng.random_range(-p.truncation..=p.truncation),
                    weight: rng.random_range(1e3..1e8),
                    tau2: rng.random_range(0.0..4e-6),
                    v: rng.random_range(0.0..4e-14),
                }
            }
        })
    }

    fn case(rng: &mut ChaCha8Rng, pixels: Vec<f32>) -> Case {
        let voxels = random_voxels(rng, &params());
        Case {
            pixels,
            row: [
                rng.random_range(-0.15..0.15),
                rng.random_range(-0.12..0.12),
                rng.random_range(-0.02..0.6),
            ],
            sx: [
                rng.random_range(-0.004..0.004),
                rng.random_range(-0.004..0.004),
                rng.random_range(-0.004..0.004),
            ],
            voxels,
        }
    }

    /// Depths around 0.5 m with holes (NaN), some nearer than the σ table begins.
    fn image(rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..W * H)
            .map(|_| {
                if rng.random_bool(0.1) {
                    f32::NAN
                } else {
                    rng.random_range(0.01..0.7)
                }
            })
            .collect()
    }

    fn table() -> SigmaTable {
        SigmaTable::for_sensor(&pcag_core::sensor::Nguyen)
    }

    fn camera<'a>(pixels: &'a [f32], table: &'a SigmaTable) -> RowCamera<'a> {
        RowCamera {
            fx: 60.0,
            fy: 60.0,
            cx: 32.0,
            cy: 24.0,
            width: W,
            height: H,
            pixels,
            frontal: table.frontal(),
            params: params(),
        }
    }

    /// A voxel's fields as bits, for comparisons that tell −0 from +0 and NaN from NaN.
    pub(crate) fn bits(v: &Voxel) -> [u32; 4] {
        [v.mu, v.weight, v.tau2, v.v].map(f32::to_bits)
    }

    /// Each free-space voxel ends exactly as `fuse` leaves it, every other voxel is untouched,
    /// and every case of the row (free space, band, behind, outside, no measurement) occurs.
    #[test]
    fn free_space_row_matches_fuse() {
        let table = table();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut free, mut other) = (0, 0);
        for _ in 0..2000 {
            let pixels = image(&mut rng);
            let c = case(&mut rng, pixels);
            let cam = camera(&c.pixels, &table);
            let mut voxels = c.voxels;
            let lanes = free_space_row(&cam, c.row, c.sx, &mut voxels);
            let mut counted = 0;
            for (ix, voxel) in voxels.iter().enumerate() {
                let (d, x) = (lanes.depth[ix], lanes.x[ix]);
                let mut expected = c.voxels[ix];
                let trunc = cam.params.truncation;
                let band = d > 0.0 && x >= -trunc && x < trunc;
                assert_eq!(lanes.band >> ix & 1 == 1, band, "lane {ix}");
                if d > 0.0 && x >= trunc {
                    let pixel = lanes.pixel_v[ix] as usize * W + lanes.pixel_u[ix] as usize;
                    let s2 = table.frontal_sigma2(c.pixels[pixel]);
                    fuse(&mut expected, x, s2, &cam.params);
                    counted += 1;
                    free += 1;
                } else {
                    other += 1;
                }
                assert_eq!(bits(voxel), bits(&expected), "lane {ix}");
            }
            assert_eq!(lanes.free, counted);
        }
        assert!(free > 1000 && other > 1000, "free {free}, other {other}");
    }

    /// The AVX2 kernel gives the portable kernel's lanes and voxels, bit for bit.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_avx2_row_is_the_portable_row_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("this CPU has no AVX2: the integrator runs the portable kernel only");
            return;
        }
        let table = table();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..5000 {
            let pixels = image(&mut rng);
            let c = case(&mut rng, pixels);
            let cam = camera(&c.pixels, &table);
            let (mut a, mut b) = (c.voxels, c.voxels);
            let portable = free_space_row(&cam, c.row, c.sx, &mut a);
            // SAFETY: AVX2 was detected above.
            let avx2 = unsafe { free_space_row_avx2(&cam, c.row, c.sx, &mut b) };
            let lane_bits = |l: &RowLanes| {
                (
                    l.depth.map(f32::to_bits),
                    l.x.map(f32::to_bits),
                    l.pixel_u,
                    l.pixel_v,
                    l.free,
                    l.band,
                )
            };
            assert_eq!(lane_bits(&avx2), lane_bits(&portable));
            assert_eq!(a.map(|v| bits(&v)), b.map(|v| bits(&v)));
        }
    }
}
