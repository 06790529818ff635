//! The surface-band part of fusing one frame into a row of eight voxels: the voxels whose
//! measurement lies within the truncation of the surface or behind it, which the row kernel
//! ([`crate::row_kernel`]) leaves to this one. They are few (about 4 % of the voxels a frame
//! updates, four to a row where a surface passes), but each needs its pixel's incidence angle,
//! the two-dimensional σ_s² table and the full update with the noise estimate: one at a time
//! they took a third of the integration.
//!
//! Two implementations compute the same thing bit for bit: [`band_row`], portable, voxel by
//! voxel through [`pixel_cos_incidence`], [`SigmaTable::sigma2`] and [`fuse`]; and on x86-64
//! [`band_row_avx2`], all lanes of the row at once in AVX2, operation for operation as those
//! three (no fused multiply-adds), so the map is the same whichever runs. The tests check one
//! against the other.

use crate::frame::{pixel_cos_incidence, FrameView, SigmaTable, MIN_COS_INCIDENCE};
use crate::fusion::{fuse, FusionParams};
use crate::row_kernel::RowLanes;
use wire::grid::{Voxel, BLOCK_SIDE};

/// What the band update reads of one frame.
#[derive(Clone, Copy)]
pub(crate) struct BandInputs<'a> {
    /// The raw frame: normals come from its depths.
    pub frame: &'a FrameView<'a>,
    pub sigma: &'a SigmaTable,
    pub params: FusionParams,
}

/// Fuses the band lanes of a row (`lanes.band`) one by one; returns how many were updated (a
/// pixel seen at a grazing angle is no measurement for the band).
#[inline(always)]
pub(crate) fn band_row(
    inputs: &BandInputs,
    lanes: &RowLanes,
    voxels: &mut [Voxel; BLOCK_SIDE],
) -> usize {
    let mut updated = 0;
    let mut band = lanes.band;
    while band != 0 {
        let ix = band.trailing_zeros() as usize;
        band &= band - 1;
        let (u, v) = (lanes.pixel_u[ix] as usize, lanes.pixel_v[ix] as usize);
        let c = pixel_cos_incidence(inputs.frame, u, v);
        if c < MIN_COS_INCIDENCE {
            continue;
        }
        let (d, x) = (lanes.depth[ix], lanes.x[ix]);
        fuse(
            &mut voxels[ix],
            x,
            inputs.sigma.sigma2(d, c),
            &inputs.params,
        );
        updated += 1;
    }
    updated
}

/// [`band_row`] in AVX2 intrinsics, every lane of the row at once (the lanes outside the band
/// are computed on and discarded).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn band_row_avx2(
    inputs: &BandInputs,
    lanes: &RowLanes,
    voxels: &mut [Voxel; BLOCK_SIDE],
) -> usize {
    use std::arch::x86_64::*;
    let bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    let band = _mm256_castsi256_ps(_mm256_cmpeq_epi32(
        _mm256_and_si256(_mm256_set1_epi32(lanes.band as i32), bit),
        bit,
    ));
    // SAFETY: each load reads one array of eight 4-byte lanes.
    let (u, v, depth, x) = unsafe {
        (
            _mm256_loadu_si256(lanes.pixel_u.as_ptr() as *const __m256i),
            _mm256_loadu_si256(lanes.pixel_v.as_ptr() as *const __m256i),
            _mm256_loadu_ps(lanes.depth.as_ptr()),
            _mm256_loadu_ps(lanes.x.as_ptr()),
        )
    };
    // SAFETY: AVX2, as this function's.
    let c = unsafe { cos_incidence(inputs.frame, u, v, band) };
    let active = _mm256_andnot_ps(
        _mm256_cmp_ps::<_CMP_LT_OQ>(c, _mm256_set1_ps(MIN_COS_INCIDENCE)),
        band,
    );
    let active_bits = _mm256_movemask_ps(active);
    if active_bits == 0 {
        return 0;
    }
    // SAFETY: AVX2, as this function's.
    let sigma2 = unsafe { table_sigma2(inputs.sigma, depth, c) };
    // SAFETY: the eight voxels are 32 floats (`Voxel` is repr(C), four f32 fields).
    let old = unsafe { load_fields(voxels) };
    let new = fuse_lanes(&inputs.params, old, x, sigma2);
    let fields: [__m256; 4] = core::array::from_fn(|k| _mm256_blendv_ps(old[k], new[k], active));
    // SAFETY: as the load.
    unsafe { store_fields(voxels, fields) };
    active_bits.count_ones() as usize
}

/// [`pixel_cos_incidence`] for the eight pixels (`u`, `v`) at once; lanes outside `valid` read
/// no pixel and give a value of no meaning.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn cos_incidence(
    frame: &FrameView,
    u: std::arch::x86_64::__m256i,
    v: std::arch::x86_64::__m256i,
    valid: std::arch::x86_64::__m256,
) -> std::arch::x86_64::__m256 {
    use crate::frame::{DEPTH_JUMP, NORMAL_STRIDE};
    use std::arch::x86_64::*;
    let set = |x: f32| _mm256_set1_ps(x);
    let (w, h) = (frame.width as i32, frame.height as i32);
    assert!(frame.depth.len() >= frame.width * frame.height);
    let k = frame.intrinsics;
    let (ifx, ify) = (set(1.0 / k.fx as f32), set(1.0 / k.fy as f32));
    let (cx, cy) = (set(k.cx as f32), set(k.cy as f32));
    let zero = _mm256_setzero_ps();
    let width = _mm256_set1_epi32(w);
    let index = |u: __m256i, v: __m256i| _mm256_add_epi32(_mm256_mullo_epi32(v, width), u);
    // SAFETY (both gathers): a lane reads only where `mask` is set, and every such index is a
    // pixel inside the image, which `depth` holds.
    let gather = |i: __m256i, mask: __m256| unsafe {
        _mm256_mask_i32gather_ps::<4>(set(f32::NAN), frame.depth.as_ptr(), i, mask)
    };
    let d = gather(index(u, v), valid);
    // The pixel's point as `pixel_cos_incidence` forms it: ((u + 0.5 − cx)·(1/fx))·d.
    let coordinate = |p: __m256i, c: __m256, inv_f: __m256, d: __m256| {
        _mm256_mul_ps(
            _mm256_mul_ps(
                _mm256_sub_ps(_mm256_add_ps(_mm256_cvtepi32_ps(p), set(0.5)), c),
                inv_f,
            ),
            d,
        )
    };
    let p = [coordinate(u, cx, ifx, d), coordinate(v, cy, ify, d), d];
    let jump = _mm256_mul_ps(set(DEPTH_JUMP), d);
    let abs = |x: __m256| _mm256_andnot_ps(set(-0.0), x);
    // A positive, finite depth within the jump of the pixel's (+∞ fails the jump test).
    let same = |dn: __m256| {
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(dn, zero),
            _mm256_cmp_ps::<_CMP_LT_OQ>(abs(_mm256_sub_ps(dn, d)), jump),
        )
    };
    // Along one axis: the first of the candidates (stride ahead, stride behind, adjacent ahead,
    // adjacent behind) inside the image and on the surface, as the difference of its point to
    // the pixel's, pointing along +axis; with the lanes where one was found.
    let along = |along_u: bool| {
        let s = NORMAL_STRIDE as i32;
        let (at, len) = if along_u { (u, w) } else { (v, h) };
        let mut found = zero;
        let (mut pos, mut dn, mut behind) = (at, zero, zero);
        // Last candidate first, so that an earlier one found overrides it.
        for (step, ahead) in [(-1, false), (1, true), (-s, false), (s, true)] {
            let q = _mm256_add_epi32(at, _mm256_set1_epi32(step));
            let inside = if ahead {
                _mm256_cmpgt_epi32(_mm256_set1_epi32(len), q)
            } else {
                _mm256_cmpgt_epi32(q, _mm256_set1_epi32(-1))
            };
            let mask = _mm256_and_ps(_mm256_castsi256_ps(inside), valid);
            let i = if along_u { index(q, v) } else { index(u, q) };
            let dq = gather(i, mask);
            let ok = _mm256_and_ps(mask, same(dq));
            found = _mm256_or_ps(found, ok);
            pos = _mm256_castps_si256(_mm256_blendv_ps(
                _mm256_castsi256_ps(pos),
                _mm256_castsi256_ps(q),
                ok,
            ));
            dn = _mm256_blendv_ps(dn, dq, ok);
            behind = _mm256_blendv_ps(behind, if ahead { zero } else { set(-0.0) }, ok);
        }
        let point = if along_u {
            [coordinate(pos, cx, ifx, dn), coordinate(v, cy, ify, dn), dn]
        } else {
            [coordinate(u, cx, ifx, dn), coordinate(pos, cy, ify, dn), dn]
        };
        // Negation flips the sign bit, as `-a` does.
        let diff: [__m256; 3] =
            core::array::from_fn(|i| _mm256_xor_ps(_mm256_sub_ps(point[i], p[i]), behind));
        (diff, found)
    };
    let (a, found_a) = along(true);
    let (b, found_b) = along(false);
    let mul = |x: __m256, y: __m256| _mm256_mul_ps(x, y);
    // nalgebra's cross product and dot products, term by term.
    let n = [
        _mm256_sub_ps(mul(a[1], b[2]), mul(a[2], b[1])),
        _mm256_sub_ps(mul(a[2], b[0]), mul(a[0], b[2])),
        _mm256_sub_ps(mul(a[0], b[1]), mul(a[1], b[0])),
    ];
    let dot = |x: [__m256; 3], y: [__m256; 3]| {
        _mm256_add_ps(
            _mm256_add_ps(mul(x[0], y[0]), mul(x[1], y[1])),
            mul(x[2], y[2]),
        )
    };
    let denom = _mm256_sqrt_ps(mul(dot(n, n), dot(p, p)));
    // min(x, 1) gives 1 for a NaN x, as f32::min does.
    let c = _mm256_min_ps(_mm256_div_ps(abs(dot(n, p)), denom), set(1.0));
    let formed = _mm256_and_ps(
        _mm256_and_ps(found_a, found_b),
        _mm256_cmp_ps::<_CMP_GT_OQ>(denom, zero),
    );
    _mm256_and_ps(c, formed)
}

/// [`SigmaTable::sigma2`] for eight depths and cos θ at once (any value, NaN included, reads
/// inside the table).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn table_sigma2(
    table: &SigmaTable,
    z: std::arch::x86_64::__m256,
    c: std::arch::x86_64::__m256,
) -> std::arch::x86_64::__m256 {
    use crate::frame::TABLE_COS_NODES;
    use std::arch::x86_64::*;
    let set = |x: f32| _mm256_set1_ps(x);
    // clamp(x, 0, hi) as min then max: a NaN x becomes hi, in range.
    let clamp = |x: __m256, hi: f32| _mm256_max_ps(_mm256_min_ps(x, set(hi)), _mm256_setzero_ps());
    let fc = clamp(
        _mm256_mul_ps(_mm256_sub_ps(c, set(MIN_COS_INCIDENCE)), set(table.inv_dc)),
        (TABLE_COS_NODES - 2) as f32,
    );
    let fz = clamp(
        _mm256_mul_ps(_mm256_sub_ps(z, set(table.z0)), set(table.inv_dz)),
        (table.nz - 2) as f32,
    );
    let (ic, iz) = (_mm256_cvttps_epi32(fc), _mm256_cvttps_epi32(fz));
    let (tc, tz) = (
        _mm256_sub_ps(fc, _mm256_cvtepi32_ps(ic)),
        _mm256_sub_ps(fz, _mm256_cvtepi32_ps(iz)),
    );
    let nz = _mm256_set1_epi32(table.nz as i32);
    let row0 = _mm256_add_epi32(_mm256_mullo_epi32(ic, nz), iz);
    let row1 = _mm256_add_epi32(row0, nz);
    assert!(table.values.len() >= TABLE_COS_NODES * table.nz);
    let values = table.values.as_ptr();
    // SAFETY: ic ≤ nodes − 2 and iz ≤ nz − 2, so every index and the one after it are inside
    // the table.
    let at = |row: __m256i| unsafe {
        let (a, b) = (
            _mm256_i32gather_ps::<4>(values, row),
            _mm256_i32gather_ps::<4>(values.add(1), row),
        );
        _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(b, a), tz))
    };
    let (a, b) = (at(row0), at(row1));
    _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(b, a), tc))
}

/// [`fuse`] in eight lanes for measurements below the truncation (`x` < truncation, as in
/// the band): the voxels' fields `[mu, weight, tau2, v]` after fusing `x` with `sigma2`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn fuse_lanes(
    p: &FusionParams,
    fields: [std::arch::x86_64::__m256; 4],
    x: std::arch::x86_64::__m256,
    sigma2: std::arch::x86_64::__m256,
) -> [std::arch::x86_64::__m256; 4] {
    use std::arch::x86_64::*;
    let set = |x: f32| _mm256_set1_ps(x);
    let [mu, weight, tau2, v] = fields;
    let (zero, one, trunc) = (_mm256_setzero_ps(), set(1.0), set(p.truncation));
    let x = _mm256_min_ps(x, trunc);
    let sigma2 = _mm256_max_ps(sigma2, set(p.min_sigma2));
    let s = _mm256_add_ps(sigma2, tau2);
    let behind = _mm256_cmp_ps::<_CMP_LT_OQ>(x, set(-p.dropoff_start));
    let dropoff = _mm256_div_ps(
        set(p.truncation - p.dropoff_start),
        _mm256_max_ps(_mm256_add_ps(trunc, x), set(1e-9)),
    );
    let s = _mm256_blendv_ps(s, _mm256_mul_ps(s, dropoff), behind);
    let ws1 = _mm256_add_ps(one, _mm256_mul_ps(weight, s));
    let q = _mm256_div_ps(one, _mm256_mul_ps(s, ws1));
    let rho = _mm256_mul_ps(q, ws1);
    let first = _mm256_cmp_ps::<_CMP_LE_OQ>(weight, zero);
    let innovation = _mm256_sub_ps(x, mu);
    let moved = _mm256_add_ps(mu, _mm256_mul_ps(_mm256_mul_ps(q, s), innovation));
    // The noise estimate's update, where the voxel was observed before and x is not clipped.
    let known = _mm256_add_ps(sigma2, _mm256_div_ps(one, weight));
    let total = _mm256_add_ps(tau2, known);
    let beta = _mm256_div_ps(
        v,
        _mm256_add_ps(_mm256_mul_ps(_mm256_mul_ps(set(2.0), total), total), v),
    );
    let new_tau2 = _mm256_max_ps(
        _mm256_add_ps(
            _mm256_mul_ps(
                beta,
                _mm256_sub_ps(_mm256_mul_ps(innovation, innovation), known),
            ),
            _mm256_mul_ps(_mm256_sub_ps(one, beta), tau2),
        ),
        zero,
    );
    let new_v = _mm256_mul_ps(v, _mm256_sub_ps(one, beta));
    let noise = _mm256_andnot_ps(
        first,
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_LT_OQ>(x, trunc),
            _mm256_cmp_ps::<_CMP_GT_OQ>(x, set(-p.truncation)),
        ),
    );
    [
        _mm256_blendv_ps(moved, x, first),
        _mm256_blendv_ps(_mm256_add_ps(weight, rho), rho, first),
        _mm256_blendv_ps(tau2, new_tau2, noise),
        _mm256_blendv_ps(v, new_v, noise),
    ]
}

/// The eight voxels' fields as four registers, mu, weight, tau2 and v, voxel `i` in lane `i`:
/// four loads and a transpose.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn load_fields(voxels: &[Voxel; BLOCK_SIDE]) -> [std::arch::x86_64::__m256; 4] {
    use std::arch::x86_64::*;
    let at = voxels.as_ptr() as *const f32;
    // SAFETY: the eight voxels are 32 floats (`Voxel` is repr(C), four f32 fields); register
    // `k` holds voxels 2k and 2k + 1.
    let r = [0, 8, 16, 24].map(|i| unsafe { _mm256_loadu_ps(at.add(i)) });
    // Voxels 0|4, 1|5, 2|6, 3|7 (a 128-bit half each), then the 4×4 transpose in each half.
    let p0 = _mm256_permute2f128_ps::<0x20>(r[0], r[2]);
    let p1 = _mm256_permute2f128_ps::<0x31>(r[0], r[2]);
    let p2 = _mm256_permute2f128_ps::<0x20>(r[1], r[3]);
    let p3 = _mm256_permute2f128_ps::<0x31>(r[1], r[3]);
    let t0 = _mm256_unpacklo_ps(p0, p1);
    let t1 = _mm256_unpackhi_ps(p0, p1);
    let t2 = _mm256_unpacklo_ps(p2, p3);
    let t3 = _mm256_unpackhi_ps(p2, p3);
    [
        _mm256_shuffle_ps::<0x44>(t0, t2),
        _mm256_shuffle_ps::<0xEE>(t0, t2),
        _mm256_shuffle_ps::<0x44>(t1, t3),
        _mm256_shuffle_ps::<0xEE>(t1, t3),
    ]
}

/// Writes four registers of fields (as [`load_fields`] gives them) into the voxels.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn store_fields(voxels: &mut [Voxel; BLOCK_SIDE], fields: [std::arch::x86_64::__m256; 4]) {
    use std::arch::x86_64::*;
    let [mu, weight, tau2, v] = fields;
    let t0 = _mm256_unpacklo_ps(mu, weight);
    let t1 = _mm256_unpackhi_ps(mu, weight);
    let t2 = _mm256_unpacklo_ps(tau2, v);
    let t3 = _mm256_unpackhi_ps(tau2, v);
    // Voxels 0|4, 1|5, 2|6, 3|7.
    let p0 = _mm256_shuffle_ps::<0x44>(t0, t2);
    let p1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
    let p2 = _mm256_shuffle_ps::<0x44>(t1, t3);
    let p3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
    let r = [
        _mm256_permute2f128_ps::<0x20>(p0, p1),
        _mm256_permute2f128_ps::<0x20>(p2, p3),
        _mm256_permute2f128_ps::<0x31>(p0, p1),
        _mm256_permute2f128_ps::<0x31>(p2, p3),
    ];
    let at = voxels.as_mut_ptr() as *mut f32;
    for (k, r) in r.into_iter().enumerate() {
        // SAFETY: the eight voxels are 32 floats; register `k` holds voxels 2k and 2k + 1.
        unsafe { _mm256_storeu_ps(at.add(8 * k), r) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::row_kernel::tests::{bits as voxel_bits, params, random_voxels};
    use crate::row_kernel::{free_space_row, RowCamera};
    use nalgebra::Isometry3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use wire::Intrinsics;

    const W: usize = 64;
    const H: usize = 48;
    const F: f32 = 200.0;

    /// A tilted plane with noise, holes, a step to another surface and a few invalid
    /// depths; tilts up to grazing incidence.
    fn image(rng: &mut ChaCha8Rng) -> Vec<f32> {
        let (a, b) = (
            rng.random_range(-0.015..0.015),
            rng.random_range(-0.015..0.015),
        );
        let base = rng.random_range(0.3..0.6);
        let step = (rng.random_range(0..W), rng.random_range(0..H));
        (0..W * H)
            .map(|i| {
                let (u, v) = ((i % W) as f32, (i / W) as f32);
                match rng.random_range(0..40) {
                    0 => f32::NAN,
                    1 => f32::INFINITY,
                    2 => -0.2,
                    _ => {
                        let jump = if i % W > step.0 && i / W > step.1 {
                            0.1
                        } else {
                            0.0
                        };
                        base + a * (u - W as f32 / 2.0)
                            + b * (v - H as f32 / 2.0)
                            + jump
                            + rng.random_range(-0.0005..0.0005)
                    }
                }
            })
            .collect()
    }

    /// A row starting near the surface seen at a random pixel, so that most of its lanes
    /// fall in the band, in front of it or behind it; voxels from unobserved to well observed.
    fn row(
        rng: &mut ChaCha8Rng,
        depth: &[f32],
        p: &FusionParams,
    ) -> ([f32; 3], [f32; 3], [Voxel; BLOCK_SIDE]) {
        let (u, v) = (rng.random_range(0..W), rng.random_range(0..H));
        let d = depth[v * W + u];
        let z = if d.is_finite() && d > 0.0 { d } else { 0.45 } + rng.random_range(-0.02..0.02);
        let at = [
            (u as f32 + 0.5 - W as f32 / 2.0) / F * z,
            (v as f32 + 0.5 - H as f32 / 2.0) / F * z,
            z,
        ];
        let sx = [0, 1, 2].map(|_| rng.random_range(-0.004..0.004));
        (at, sx, random_voxels(rng, p))
    }

    fn bits(voxels: &[Voxel; BLOCK_SIDE]) -> [[u32; 4]; BLOCK_SIDE] {
        voxels.map(|v| voxel_bits(&v))
    }

    /// The AVX2 band update leaves every voxel of the row as the portable one does, bit for
    /// bit, with the same count; and the cases it must get right all occur: first
    /// observations, voxels behind the surface (weight dropping off), updates of the noise
    /// estimate, and band voxels skipped for a grazing pixel or no normal.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_avx2_band_is_the_portable_band_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("this CPU has no AVX2: the integrator runs the portable kernel only");
            return;
        }
        let table = SigmaTable::for_sensor(&pcag_core::sensor::Nguyen);
        let params = params();
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let (mut band, mut updated, mut first, mut behind, mut noise) = (0, 0, 0, 0, 0);
        for _ in 0..500 {
            let depth = image(&mut rng);
            let frame = FrameView {
                width: W,
                height: H,
                intrinsics: Intrinsics {
                    fx: F as f64,
                    fy: F as f64,
                    cx: W as f64 / 2.0,
                    cy: H as f64 / 2.0,
                },
                camera_to_world: Isometry3::identity(),
                depth: &depth,
            };
            let mut pixels = vec![f32::NAN; W * H];
            crate::frame::prepare_rows(&frame, crate::frame::PixelRect::full(W, H), 0, &mut pixels);
            let cam = RowCamera {
                fx: F,
                fy: F,
                cx: W as f32 / 2.0,
                cy: H as f32 / 2.0,
                width: W,
                height: H,
                pixels: &pixels,
                frontal: table.frontal(),
                params,
            };
            let inputs = BandInputs {
                frame: &frame,
                sigma: &table,
                params,
            };
            for _ in 0..40 {
                let (at, sx, mut voxels) = row(&mut rng, &depth, &params);
                let lanes = free_space_row(&cam, at, sx, &mut voxels);
                let (mut a, mut b) = (voxels, voxels);
                let n_portable = band_row(&inputs, &lanes, &mut a);
                // SAFETY: AVX2 was detected above.
                let n_avx2 = unsafe { band_row_avx2(&inputs, &lanes, &mut b) };
                assert_eq!(bits(&b), bits(&a), "lanes {lanes:?}");
                assert_eq!(n_avx2, n_portable);
                band += lanes.band.count_ones() as usize;
                updated += n_portable;
                for ix in 0..BLOCK_SIDE {
                    let moved = bits(&a)[ix] != bits(&voxels)[ix];
                    first += (moved && voxels[ix].weight == 0.0) as usize;
                    behind += (moved && lanes.x[ix] < -params.dropoff_start) as usize;
                    noise += (moved && a[ix].tau2 != voxels[ix].tau2) as usize;
                }
            }
        }
        eprintln!("band {band}, updated {updated}, first {first}, behind {behind}, noise {noise}");
        assert!(
            updated > 5000 && band - updated > 500,
            "band {band}, updated {updated}"
        );
        assert!(first > 500 && behind > 500 && noise > 1000);
    }
}
