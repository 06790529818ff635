use super::{Header, RejectKind, ZeroValid};
use iceoryx2::prelude::ZeroCopySend;

/// Largest supported image width in pixels.
pub const DEPTH_MAX_WIDTH: usize = 640;
/// Largest supported image height in pixels.
pub const DEPTH_MAX_HEIGHT: usize = 480;
/// Pixel capacity of a [`DepthFrame`].
pub const DEPTH_MAX_PIXELS: usize = DEPTH_MAX_WIDTH * DEPTH_MAX_HEIGHT;

/// Pinhole intrinsics in pixels (optical frame: z forward, x right, y down).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl Intrinsics {
    /// Intrinsics of a camera with square pixels, the given vertical field of view and the
    /// principal point at the image centre.
    pub fn from_vertical_fov(width: u32, height: u32, vertical_fov_rad: f64) -> Self {
        let f = 0.5 * height as f64 / (0.5 * vertical_fov_rad).tan();
        Self {
            fx: f,
            fy: f,
            cx: 0.5 * width as f64,
            cy: 0.5 * height as f64,
        }
    }

    /// True when focal lengths are positive and everything is finite.
    pub fn is_valid(&self) -> bool {
        [self.fx, self.fy, self.cx, self.cy]
            .iter()
            .all(|v| v.is_finite())
            && self.fx > 0.0
            && self.fy > 0.0
    }
}

/// One depth image as a camera driver delivers it: intrinsics, and in the header the capture
/// time on the robot's clock and the sequence number. It carries no pose, as a real camera
/// cannot know it: the integrator takes the camera's pose at the capture time from the robot's
/// state history (`integrator::pose_history`).
///
/// Depth is in metres along the optical axis, row-major, `width × height` of the capacity used;
/// NaN, ±inf, zero and negative values mean "no measurement".
#[derive(Debug, ZeroCopySend)]
#[type_name("pcag.DepthFrame.v3")]
#[repr(C)]
pub struct DepthFrame {
    /// Episode, frame sequence, capture time.
    pub header: Header,
    /// Image width in pixels (≤ [`DEPTH_MAX_WIDTH`]).
    pub width: u32,
    /// Image height in pixels (≤ [`DEPTH_MAX_HEIGHT`]).
    pub height: u32,
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// Depth in metres, row-major; only the first `width × height` entries are used.
    pub depth: [f32; DEPTH_MAX_PIXELS],
}

// SAFETY: plain numbers and arrays of them.
unsafe impl ZeroValid for DepthFrame {}

impl DepthFrame {
    /// The used part of the depth buffer.
    pub fn pixels(&self) -> &[f32] {
        let n = (self.width as usize * self.height as usize).min(DEPTH_MAX_PIXELS);
        &self.depth[..n]
    }

    /// Checks the frame's structure against the expected image size: size and intrinsics.
    /// Pixel values are not checked here: invalid depths are skipped one by one.
    pub fn check(&self, expected_width: u32, expected_height: u32) -> Result<(), RejectKind> {
        let n = self.width as usize * self.height as usize;
        if self.width != expected_width
            || self.height != expected_height
            || n > DEPTH_MAX_PIXELS
            || n == 0
        {
            return Err(RejectKind::FrameSize);
        }
        if !self.intrinsics.is_valid() {
            return Err(RejectKind::FrameIntrinsics);
        }
        Ok(())
    }
}

/// True when a depth value is a measurement (finite and positive).
#[inline]
pub fn is_valid_depth(d: f32) -> bool {
    d.is_finite() && d > 0.0
}
