//! Probabilistic TSDF fusion (paper §IV, eqs. 1–6) and the integrator process.
//!
//! [`TsdfVolume`] owns the map: a cube of voxels in 8³ blocks placed on the target box at each
//! reset. [`TsdfVolume::integrate`] fuses one depth frame in a single pass over the blocks in the
//! camera frustum; [`fusion`] holds the per-voxel update and the choices the paper leaves open.
//! [`pose_history`] finds the camera pose at a frame's exposure in the robot's states.
//! [`process`] is the thin shell that receives frames, rejects malformed ones and publishes the
//! map in place at the policy rate.

mod band_kernel;
pub mod export;
pub mod frame;
pub mod fusion;
mod parallel;
pub mod pose_history;
pub mod process;
pub mod publish;
pub mod resume;
mod row_kernel;
mod subnormal;
pub mod volume;

pub use frame::{FrameCheck, FrameView, SigmaTable};
pub use fusion::FusionParams;
pub use publish::{MapHeader, MapWriter, WriteStats};
pub use volume::{IntegrationStats, TsdfVolume};

/// Flushes subnormal floats to zero on this thread until the returned guard is dropped (what
/// [`TsdfVolume::integrate`] does around each frame); for benchmarks of the parts.
pub fn flush_subnormals() -> impl Drop {
    subnormal::FlushSubnormals::new()
}
