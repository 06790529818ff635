//! Checking incoming frames and preparing them for fusion.

use nalgebra::{Isometry3, Vector3};
use pcag_core::sensor::SensorModel;
use wire::{is_valid_depth, DepthFrame, Intrinsics, Pose, RejectKind, Rejections};

/// A depth image ready to fuse, borrowed from wherever it lives (shared memory or a test).
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// Camera-to-world transform (optical frame).
    pub camera_to_world: Isometry3<f64>,
    /// Depth in metres, row-major, `width × height`.
    pub depth: &'a [f32],
}

impl<'a> FrameView<'a> {
    /// Views a received frame taken from `camera` (camera to world); call after
    /// [`DepthFrame::check`] has accepted it.
    pub fn of(frame: &'a DepthFrame, camera: &Pose) -> Self {
        Self {
            width: frame.width as usize,
            height: frame.height as usize,
            intrinsics: frame.intrinsics,
            camera_to_world: camera.to_isometry(),
            depth: frame.pixels(),
        }
    }

    /// Number of pixels that are no measurement (NaN, ±inf, zero, negative).
    pub fn invalid_pixels(&self) -> u64 {
        invalid_pixels(self.depth)
    }
}

fn invalid_pixels(depth: &[f32]) -> u64 {
    depth.iter().filter(|d| !is_valid_depth(**d)).count() as u64
}

/// Admission control for the frame stream of one episode: episode, sequence, size, intrinsics
/// and the camera pose found for it; every rejection is counted.
#[derive(Debug, Clone)]
pub struct FrameCheck {
    width: u32,
    height: u32,
    episode: u32,
    last_seq: Option<u64>,
    last_time_ns: Option<u64>,
    /// Counters of this episode.
    pub rejections: Rejections,
}

impl FrameCheck {
    /// Accepts frames of `width × height` for episode 0 until [`FrameCheck::start_episode`].
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            episode: 0,
            last_seq: None,
            last_time_ns: None,
            rejections: Rejections::default(),
        }
    }

    /// Starts a new episode: sequence numbers and counters start over.
    pub fn start_episode(&mut self, episode: u32) {
        self.episode = episode;
        self.last_seq = None;
        self.last_time_ns = None;
        self.rejections = Rejections::default();
    }

    /// Takes up an episode where a published map left it: frames up to `last_seq` (at
    /// world time `last_time_ns`) are in, and `rejections` were counted.
    pub fn resume(
        &mut self,
        episode: u32,
        last_seq: u64,
        last_time_ns: u64,
        rejections: Rejections,
    ) {
        self.episode = episode;
        self.last_seq = Some(last_seq);
        self.last_time_ns = Some(last_time_ns);
        self.rejections = rejections;
    }

    /// The current episode.
    pub fn episode(&self) -> u32 {
        self.episode
    }

    /// Accepts or rejects a frame taken from `camera` (`None`: the robot's states gave no pose
    /// for it), and counts the rejection or the frame's invalid pixels.
    pub fn admit(&mut self, frame: &DepthFrame, camera: Option<&Pose>) -> Result<(), RejectKind> {
        let verdict = self.verdict(frame, camera);
        match verdict {
            Ok(()) => {
                self.last_seq = Some(frame.header.seq);
                self.last_time_ns = Some(frame.header.world_time_ns);
                self.rejections.invalid_pixels += invalid_pixels(frame.pixels());
            }
            Err(kind) => self.rejections.reject(kind),
        }
        verdict
    }

    fn verdict(&self, frame: &DepthFrame, camera: Option<&Pose>) -> Result<(), RejectKind> {
        if frame.header.episode != self.episode {
            return Err(RejectKind::WrongEpisode);
        }
        let stale_seq = self.last_seq.is_some_and(|last| frame.header.seq <= last);
        let stale_time = self
            .last_time_ns
            .is_some_and(|last| frame.header.world_time_ns < last);
        if stale_seq || stale_time {
            return Err(RejectKind::StaleSequence);
        }
        frame.check(self.width, self.height)?;
        match camera {
            None => Err(RejectKind::PoseUnavailable),
            Some(pose) if !pose.is_rigid() => Err(RejectKind::NonFinitePose),
            Some(_) => Ok(()),
        }
    }
}

/// A rectangle of pixels, `[u0, u1) × [v0, v1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    /// First column.
    pub u0: usize,
    /// One past the last column.
    pub u1: usize,
    /// First row.
    pub v0: usize,
    /// One past the last row.
    pub v1: usize,
}

impl PixelRect {
    /// The whole image.
    pub fn full(width: usize, height: usize) -> Self {
        Self {
            u0: 0,
            u1: width,
            v0: 0,
            v1: height,
        }
    }
}

/// Smallest cos θ of a pixel that is fused (θ ≤ 78°). Pixels seen at more grazing angles, and
/// edge pixels without a neighbour on the same surface, are treated as no measurement: behind
/// a grazing hit the chord through the object is short, so voxels on its far side would get a
/// projective distance inside the truncation band and pull the far surface outwards.
pub const MIN_COS_INCIDENCE: f32 = 0.2;

/// Pixel distance of the neighbours a normal is estimated from: a wider baseline keeps depth
/// noise from tilting it.
pub const NORMAL_STRIDE: usize = 3;

/// Relative depth step between neighbours above which they lie on different surfaces.
pub const DEPTH_JUMP: f32 = 0.05;

/// σ_s² of a sensor model tabulated over depth and cos θ, built once: evaluating the model
/// (an arccos, a square root, powers) per pixel cost more than fusing the pixel's voxels.
/// Interpolated bilinearly between depth nodes 5 mm apart and 128 cos θ nodes between
/// [`MIN_COS_INCIDENCE`] and 1.
pub struct SigmaTable {
    /// Depth of the first node, m.
    pub(crate) z0: f32,
    /// Depth nodes per metre.
    pub(crate) inv_dz: f32,
    /// Depth nodes per cos θ node.
    pub(crate) nz: usize,
    /// cos θ nodes per unit of cos θ.
    pub(crate) inv_dc: f32,
    /// σ_s² at cos θ node `ic` and depth node `iz`: `values[ic * nz + iz]`.
    pub(crate) values: Vec<f32>,
}

/// cos θ nodes of a [`SigmaTable`].
pub(crate) const TABLE_COS_NODES: usize = 128;
const TABLE_DEPTH_STEP: f32 = 0.005;

impl SigmaTable {
    /// Tabulates `sensor` for depths in `[z_min, z_max]` (clamped outside).
    pub fn new(sensor: &dyn SensorModel, z_min: f32, z_max: f32) -> Self {
        let nz = (((z_max - z_min) / TABLE_DEPTH_STEP).ceil() as usize + 2).max(2);
        let dc = (1.0 - MIN_COS_INCIDENCE) / (TABLE_COS_NODES - 1) as f32;
        let mut values = vec![0.0; nz * TABLE_COS_NODES];
        for ic in 0..TABLE_COS_NODES {
            let theta = ((MIN_COS_INCIDENCE + ic as f32 * dc) as f64)
                .min(1.0)
                .acos();
            for iz in 0..nz {
                let z = (z_min + iz as f32 * TABLE_DEPTH_STEP) as f64;
                let sigma = sensor.axial_sigma(z, theta);
                values[ic * nz + iz] = (sigma * sigma) as f32;
            }
        }
        Self {
            z0: z_min,
            inv_dz: 1.0 / TABLE_DEPTH_STEP,
            nz,
            inv_dc: 1.0 / dc,
            values,
        }
    }

    /// The table of `sensor` over the depths a camera can measure (0.05 to 4 m).
    pub fn for_sensor(sensor: &dyn SensorModel) -> Self {
        Self::new(sensor, 0.05, 4.0)
    }

    /// σ_s² at depth `z` at normal incidence (cos θ = 1), linear in depth.
    #[inline]
    pub fn frontal_sigma2(&self, z: f32) -> f32 {
        self.frontal().sigma2(z)
    }

    /// The normal-incidence row of the table, for the voxel loop's own lookups.
    pub(crate) fn frontal(&self) -> FrontalSigma<'_> {
        let row = (TABLE_COS_NODES - 1) * self.nz;
        FrontalSigma {
            z0: self.z0,
            inv_dz: self.inv_dz,
            last: (self.nz - 2) as f32,
            values: &self.values[row..row + self.nz],
        }
    }

    /// σ_s² at depth `z` and incidence cos θ = `c` (≥ [`MIN_COS_INCIDENCE`]), bilinear.
    #[inline]
    pub fn sigma2(&self, z: f32, c: f32) -> f32 {
        let fc = ((c - MIN_COS_INCIDENCE) * self.inv_dc).clamp(0.0, (TABLE_COS_NODES - 2) as f32);
        let ic = fc as usize;
        let tc = fc - ic as f32;
        let fz = ((z - self.z0) * self.inv_dz).clamp(0.0, (self.nz - 2) as f32);
        let iz = fz as usize;
        let tz = fz - iz as f32;
        let at = |row: usize| {
            let r = &self.values[row * self.nz + iz..row * self.nz + iz + 2];
            r[0] + (r[1] - r[0]) * tz
        };
        let (a, b) = (at(ic), at(ic + 1));
        a + (b - a) * tc
    }
}

/// σ_s² at normal incidence over depth: `values[i]` at depth `z0 + i / inv_dz`, linear
/// between, clamped to the nodes `0..=last + 1`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrontalSigma<'a> {
    pub z0: f32,
    pub inv_dz: f32,
    /// The last node at which an interval starts, as f32.
    pub last: f32,
    pub values: &'a [f32],
}

impl FrontalSigma<'_> {
    /// σ_s² at depth `z` (an out-of-range or NaN depth gives a value of no meaning, without
    /// reading outside the table).
    #[inline(always)]
    pub fn sigma2(&self, z: f32) -> f32 {
        let fz = ((z - self.z0) * self.inv_dz).clamp(0.0, self.last);
        let iz = fz as usize;
        let (a, b) = (self.values[iz], self.values[iz + 1]);
        a + (b - a) * (fz - iz as f32)
    }
}

/// Fills `rows` (one entry per pixel, row-major, starting at image row `first_row`) inside
/// `rect` with the depth of each pixel that is a measurement, NaN otherwise: a pixel is no
/// measurement when its depth is not a positive finite value or when a 4-neighbour inside the
/// image is missing or on another surface (relative step over [`DEPTH_JUMP`]): its ray may pass
/// a silhouette by less than a pixel and would carve the limb of the nearer object. The voxel
/// loop looks up σ_s² from the depth itself (only for the voxels it updates) and computes the
/// incidence angle ([`pixel_cos_incidence`], or its AVX2 form) only for voxels in the surface
/// band (about 4 % of them); so a pixel is 4 bytes, and the image stays in the core's cache while
/// the voxels stream past. Pixels outside `rect` are left untouched: callers read only pixels
/// that voxels project to.
pub fn prepare_rows(frame: &FrameView, rect: PixelRect, first_row: usize, rows: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { prepare_rows_avx2(frame, rect, first_row, rows) };
    }
    prepare_rows_with(frame, rect, first_row, rows)
}

/// [`prepare_rows_with`] compiled for AVX2 (8 pixels a step; the same result).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn prepare_rows_avx2(
    frame: &FrameView,
    rect: PixelRect,
    first_row: usize,
    rows: &mut [f32],
) {
    prepare_rows_with(frame, rect, first_row, rows)
}

/// The body of [`prepare_rows`]: the pixels inside the image's border without a branch (so the
/// compiler does them in SIMD lanes), the border pixels, which lack neighbours, one by one.
#[inline(always)]
fn prepare_rows_with(frame: &FrameView, rect: PixelRect, first_row: usize, rows: &mut [f32]) {
    let (w, h) = (frame.width, frame.height);
    let depth = frame.depth;
    let last_row = first_row + rows.len() / w.max(1);
    let measured = |d: f32| d.is_finite() & (d > 0.0);
    // The neighbour `n` of depth `d` is on the same surface.
    let same = |d: f32, n: f32| measured(n) & ((n - d).abs() < DEPTH_JUMP * d);
    let (u0, u1) = (rect.u0, rect.u1.min(w));
    for v in rect.v0.max(first_row)..rect.v1.min(h).min(last_row) {
        let i0 = v * w;
        let out = &mut rows[i0 - first_row * w..i0 - first_row * w + w];
        let one_by_one = |u: usize| {
            let i = i0 + u;
            let d = depth[i];
            let valid = measured(d)
                && (u + 1 >= w || same(d, depth[i + 1]))
                && (u == 0 || same(d, depth[i - 1]))
                && (v + 1 >= h || same(d, depth[i + w]))
                && (v == 0 || same(d, depth[i - w]));
            if valid {
                d
            } else {
                f32::NAN
            }
        };
        if v == 0 || v + 1 >= h || w < 3 {
            for (u, o) in out.iter_mut().enumerate().take(u1).skip(u0) {
                *o = one_by_one(u);
            }
            continue;
        }
        // Columns 1..w-1 have all four neighbours.
        let (a, b) = (u0.max(1), u1.min(w - 1));
        if a < b {
            let row = &depth[i0..i0 + w];
            let up = &depth[i0 - w..i0];
            let down = &depth[i0 + w..i0 + 2 * w];
            for u in a..b {
                let d = row[u];
                let valid = measured(d)
                    & same(d, row[u + 1])
                    & same(d, row[u - 1])
                    & same(d, down[u])
                    & same(d, up[u]);
                out[u] = if valid { d } else { f32::NAN };
            }
        }
        for u in [0, w - 1] {
            if (u0..u1).contains(&u) {
                out[u] = one_by_one(u);
            }
        }
    }
}

/// cos θ of the incidence angle at pixel (u, v) of a valid pixel: the normal from neighbours
/// [`NORMAL_STRIDE`] pixels away on the same surface (or the adjacent ones), 0 when no normal
/// can be formed.
pub fn pixel_cos_incidence(frame: &FrameView, u: usize, v: usize) -> f32 {
    let (w, h) = (frame.width, frame.height);
    let k = frame.intrinsics;
    let (ifx, ify) = (1.0 / k.fx as f32, 1.0 / k.fy as f32);
    let (cx, cy) = (k.cx as f32, k.cy as f32);
    let depth = frame.depth;
    let d = depth[v * w + u];
    let point = |u: usize, v: usize, d: f32| {
        Vector3::new(
            (u as f32 + 0.5 - cx) * ifx * d,
            (v as f32 + 0.5 - cy) * ify * d,
            d,
        )
    };
    let p = point(u, v, d);
    let jump = DEPTH_JUMP * d;
    let at = |uu: usize, vv: usize, sign: f32| {
        let dn = depth[vv * w + uu];
        (dn.is_finite() && dn > 0.0 && (dn - d).abs() < jump)
            .then(|| (point(uu, vv, dn) - p) * sign)
    };
    // The first neighbour on the same surface along one image axis: the stride ahead, the
    // stride behind, then the adjacent ones; the difference always points along +axis.
    let s = NORMAL_STRIDE as isize;
    let along = |du: isize, dv: isize| {
        [(s, 1.0), (-s, -1.0), (1, 1.0), (-1, -1.0)]
            .into_iter()
            .find_map(|(k, sign)| {
                let uu = u.checked_add_signed(du * k).filter(|x| *x < w)?;
                let vv = v.checked_add_signed(dv * k).filter(|x| *x < h)?;
                at(uu, vv, sign)
            })
    };
    let (Some(a), Some(b)) = (along(1, 0), along(0, 1)) else {
        return 0.0;
    };
    let n = a.cross(&b);
    let denom = (n.norm_squared() * p.norm_squared()).sqrt();
    if denom > 0.0 {
        (n.dot(&p).abs() / denom).min(1.0)
    } else {
        0.0
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use pcag_core::sensor::Nguyen;

    #[test]
    fn the_sigma_table_matches_the_model_within_half_a_percent() {
        let table = SigmaTable::for_sensor(&Nguyen);
        for z in [0.12f32, 0.4, 0.63, 1.0, 2.7] {
            for c in [0.2f32, 0.5, 0.8, 0.99, 1.0] {
                let exact = Nguyen.axial_sigma(z as f64, (c as f64).acos()).powi(2);
                let got = table.sigma2(z, c) as f64;
                assert!(
                    ((got - exact) / exact).abs() < 0.005,
                    "z {z} c {c}: {got} vs {exact}"
                );
            }
        }
    }

    /// The rule of [`prepare_rows`] for one pixel, written out plainly.
    fn reference(depth: &[f32], w: usize, h: usize, u: usize, v: usize) -> f32 {
        let i = v * w + u;
        let d = depth[i];
        let same = |j: usize| {
            let n = depth[j];
            n.is_finite() && n > 0.0 && (n - d).abs() < DEPTH_JUMP * d
        };
        let valid = d.is_finite()
            && d > 0.0
            && (u + 1 >= w || same(i + 1))
            && (u == 0 || same(i - 1))
            && (v + 1 >= h || same(i + w))
            && (v == 0 || same(i - w));
        if valid {
            d
        } else {
            f32::NAN
        }
    }

    /// The branch-free interior and the border pixels give the plain rule's result for every
    /// pixel inside the rectangle (holes, infinities, jumps, negative depths, every border),
    /// in one call and split in two halves of rows, and leave the pixels outside it alone.
    #[test]
    fn prepared_pixels_follow_the_plain_rule_everywhere() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for (w, h) in [(37, 23), (2, 5), (64, 1), (1, 1)] {
            let depth: Vec<f32> = (0..w * h)
                .map(|_| match rng.random_range(0..10) {
                    0 => f32::NAN,
                    1 => f32::INFINITY,
                    2 => -0.3,
                    3 => 0.0,
                    4 => 0.9,
                    _ => 0.5 + rng.random_range(-0.01..0.01),
                })
                .collect();
            let frame = FrameView {
                width: w,
                height: h,
                intrinsics: Intrinsics::default(),
                camera_to_world: Isometry3::identity(),
                depth: &depth,
            };
            for rect in [
                PixelRect::full(w, h),
                PixelRect {
                    u0: 1.min(w),
                    u1: w.saturating_sub(1),
                    v0: h / 3,
                    v1: h,
                },
            ] {
                let mut whole = vec![-7.0f32; w * h];
                prepare_rows(&frame, rect, 0, &mut whole);
                let mid = h / 2;
                let mut halves = vec![-7.0f32; w * h];
                let (top, bottom) = halves.split_at_mut(mid * w);
                prepare_rows(&frame, rect, 0, top);
                prepare_rows(&frame, rect, mid, bottom);
                for v in 0..h {
                    for u in 0..w {
                        let inside =
                            (rect.u0..rect.u1).contains(&u) && (rect.v0..rect.v1).contains(&v);
                        let expected = if inside {
                            reference(&depth, w, h, u, v)
                        } else {
                            -7.0
                        };
                        for got in [whole[v * w + u], halves[v * w + u]] {
                            assert_eq!(got.to_bits(), expected.to_bits(), "{w}x{h} ({u}, {v})");
                        }
                    }
                }
            }
        }
    }
}
