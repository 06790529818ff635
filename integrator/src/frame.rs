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

/// Fills `sigma2` (one entry per pixel) with the sensor variance σ_s² of each valid pixel, from
/// its depth and the incidence angle of the surface normal estimated from the neighbouring
/// pixels; invalid pixels get NaN. `sigma2` must hold at least `width × height` entries.
pub fn sensor_variances(frame: &FrameView, sensor: &dyn SensorModel, sigma2: &mut [f32]) {
    let (w, h) = (frame.width, frame.height);
    let k = frame.intrinsics;
    let point = |u: usize, v: usize, d: f32| {
        let d = d as f64;
        Vector3::new(
            (u as f64 + 0.5 - k.cx) / k.fx * d,
            (v as f64 + 0.5 - k.cy) / k.fy * d,
            d,
        )
    };
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let d = frame.depth[i];
            if !is_valid_depth(d) {
                sigma2[i] = f32::NAN;
                continue;
            }
            let p = point(u, v, d);
            // Neighbours to the right/left and below/above, whichever is valid and close.
            let du = if u + 1 < w {
                Some(u + 1)
            } else {
                u.checked_sub(1)
            };
            let dv = if v + 1 < h {
                Some(v + 1)
            } else {
                v.checked_sub(1)
            };
            let mut theta = 0.0;
            if let (Some(u2), Some(v2)) = (du, dv) {
                let (d1, d2) = (frame.depth[v * w + u2], frame.depth[v2 * w + u]);
                let jump = 0.05 * d;
                if is_valid_depth(d1)
                    && is_valid_depth(d2)
                    && (d1 - d).abs() < jump
                    && (d2 - d).abs() < jump
                {
                    let n = (point(u2, v, d1) - p).cross(&(point(u, v2, d2) - p));
                    let norm = n.norm() * p.norm();
                    if norm > 0.0 {
                        theta = (n.dot(&p).abs() / norm).clamp(0.0, 1.0).acos();
                    }
                }
            }
            let s = sensor.axial_sigma(d as f64, theta);
            sigma2[i] = (s * s) as f32;
        }
    }
}
