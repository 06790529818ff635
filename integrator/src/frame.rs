//! Checking incoming frames and preparing them for fusion.

use nalgebra::{Isometry3, Vector3};
use shm_types::sensor::SensorModel;
use shm_types::{is_valid_depth, DepthFrame, Intrinsics, RejectKind, Rejections};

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
    /// Views a received frame; call after [`DepthFrame::check`] has accepted it.
    pub fn of(frame: &'a DepthFrame) -> Self {
        Self {
            width: frame.width as usize,
            height: frame.height as usize,
            intrinsics: frame.intrinsics,
            camera_to_world: frame.camera_pose.to_isometry(),
            depth: frame.pixels(),
        }
    }

    /// Number of pixels that are no measurement (NaN, ±inf, zero, negative).
    pub fn invalid_pixels(&self) -> u64 {
        self.depth.iter().filter(|d| !is_valid_depth(**d)).count() as u64
    }
}

/// Admission control for the frame stream of one episode: size, intrinsics, pose, episode and
/// sequence; every rejection is counted.
#[derive(Debug, Clone)]
pub struct FrameCheck {
    width: u32,
    height: u32,
    episode: u32,
    last_seq: Option<u64>,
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
            rejections: Rejections::default(),
        }
    }

    /// Starts a new episode: sequence numbers and counters start over.
    pub fn start_episode(&mut self, episode: u32) {
        self.episode = episode;
        self.last_seq = None;
        self.rejections = Rejections::default();
    }

    /// The current episode.
    pub fn episode(&self) -> u32 {
        self.episode
    }

    /// Accepts or rejects a frame (and counts the rejection and the frame's invalid pixels).
    pub fn admit(&mut self, frame: &DepthFrame) -> Result<(), RejectKind> {
        let verdict = self.verdict(frame);
        match verdict {
            Ok(()) => {
                self.last_seq = Some(frame.header.seq);
                self.rejections.invalid_pixels += FrameView::of(frame).invalid_pixels();
            }
            Err(kind) => self.rejections.reject(kind),
        }
        verdict
    }

    fn verdict(&self, frame: &DepthFrame) -> Result<(), RejectKind> {
        if frame.header.episode != self.episode {
            return Err(RejectKind::WrongEpisode);
        }
        if self.last_seq.is_some_and(|last| frame.header.seq <= last) {
            return Err(RejectKind::StaleSequence);
        }
        frame.check(self.width, self.height)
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

/// Pixel distance of the neighbours a normal is estimated from.
pub const NORMAL_STRIDE: usize = 3;

/// Fills `rows` (one entry per pixel, row-major, starting at image row `first_row`) inside
/// `rect` with (depth, σ_s²): the depth (NaN when it is no measurement) and the sensor variance
/// from the depth and the incidence angle θ of the surface normal estimated from the
/// neighbouring pixels on the same surface (no depth jump over 5 %). Pixels with cos θ below
/// [`MIN_COS_INCIDENCE`] become NaN (no measurement).
/// The values of a pixel sit side by side, so the voxel loop touches one cache line per pixel. Pixels outside `rect` are left untouched: callers read only pixels that
/// voxels project to.
pub fn prepare_rows(
    frame: &FrameView,
    sensor: &dyn SensorModel,
    rect: PixelRect,
    first_row: usize,
    rows: &mut [[f32; 2]],
) {
    let (w, h) = (frame.width, frame.height);
    let k = frame.intrinsics;
    let (ifx, ify) = (1.0 / k.fx as f32, 1.0 / k.fy as f32);
    let (cx, cy) = (k.cx as f32, k.cy as f32);
    let point = |u: usize, v: usize, d: f32| {
        Vector3::new(
            (u as f32 + 0.5 - cx) * ifx * d,
            (v as f32 + 0.5 - cy) * ify * d,
            d,
        )
    };
    let last_row = first_row + rows.len() / w.max(1);
    for v in rect.v0.max(first_row)..rect.v1.min(h).min(last_row) {
        for u in rect.u0..rect.u1.min(w) {
            let i = v * w + u;
            let out = i - first_row * w;
            let d = frame.depth[i];
            if !is_valid_depth(d) {
                rows[out] = [f32::NAN; 2];
                continue;
            }
            let p = point(u, v, d);
            let jump = 0.05 * d;
            let neighbour = |uu: Option<usize>, vv: Option<usize>| {
                let (uu, vv) = (uu?, vv?);
                if uu >= w || vv >= h {
                    return None;
                }
                let dn = frame.depth[vv * w + uu];
                (is_valid_depth(dn) && (dn - d).abs() < jump).then(|| point(uu, vv, dn) - p)
            };
            let (right, left) = (
                neighbour(Some(u + 1), Some(v)),
                neighbour(u.checked_sub(1), Some(v)),
            );
            let (down, up) = (
                neighbour(Some(u), Some(v + 1)),
                neighbour(Some(u), v.checked_sub(1)),
            );
            // A pixel beside a depth edge (a 4-neighbour inside the image that is missing or on
            // another surface) is no measurement: its ray may pass a silhouette by less than a
            // pixel, and fusing it would carve the limb of the nearer object.
            let inside = [u + 1 < w, u > 0, v + 1 < h, v > 0];
            let same = [
                right.is_some(),
                left.is_some(),
                down.is_some(),
                up.is_some(),
            ];
            let on_edge = inside.iter().zip(same).any(|(i, s)| *i && !s);
            // The normal from neighbours NORMAL_STRIDE pixels away (the adjacent ones where those
            // are not on the same surface): a wider baseline keeps depth noise from tilting it.
            let wide = |du: isize, dv: isize| {
                let uu = u.checked_add_signed(du * NORMAL_STRIDE as isize);
                let vv = v.checked_add_signed(dv * NORMAL_STRIDE as isize);
                neighbour(uu, vv)
            };
            let pairs = [
                (wide(1, 0), wide(0, 1)),
                (wide(-1, 0), wide(0, -1)),
                (wide(1, 0), wide(0, -1)),
                (wide(-1, 0), wide(0, 1)),
                (right, down),
                (left, up),
                (right, up),
                (left, down),
            ];
            let normal = pairs.into_iter().find_map(|(a, b)| Some(a?.cross(&b?)));
            let cos_theta = match normal {
                Some(n) if !on_edge && n.norm() * p.norm() > 0.0 => {
                    (n.dot(&p).abs() / (n.norm() * p.norm())).clamp(0.0, 1.0)
                }
                _ => 0.0,
            };
            if cos_theta < MIN_COS_INCIDENCE {
                rows[out] = [f32::NAN; 2];
                continue;
            }
            let s = sensor.axial_sigma(d as f64, (cos_theta as f64).acos());
            rows[out] = [d, (s * s) as f32];
        }
    }
}
