use super::{Header, Rejections, ZeroValid};
use crate::grid::{blocks_as_voxels, GridLayout, Voxel, VoxelBlock, MAX_BLOCKS};
use crate::truncated::TruncatedBlocks;
use crate::Pose;
use iceoryx2::prelude::ZeroCopySend;

/// Geometry of a map: where the grid sits and how coarse it is, and the target box it serves.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct MapGeometry {
    /// World position of the grid's corner (the outer corner of voxel (0, 0, 0)), metres.
    pub origin: [f64; 3],
    /// Voxel edge length, metres.
    pub voxel_size: f64,
    /// Truncation distance, metres.
    pub truncation: f64,
    /// Voxels along one side (a multiple of 8, ≤ 80).
    pub side: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// Target box minimum corner, world, metres.
    pub target_min: [f64; 3],
    /// Target box maximum corner, world, metres.
    pub target_max: [f64; 3],
}

impl MapGeometry {
    /// The grid layout, if `side` is valid.
    pub fn layout(&self) -> Option<GridLayout> {
        GridLayout::new(self.side as usize)
    }

    /// World position of the centre of voxel `(x, y, z)`.
    pub fn voxel_centre(&self, x: usize, y: usize, z: usize) -> [f64; 3] {
        let s = self.voxel_size;
        [
            self.origin[0] + (x as f64 + 0.5) * s,
            self.origin[1] + (y as f64 + 0.5) * s,
            self.origin[2] + (z as f64 + 0.5) * s,
        ]
    }

    /// Centre of the target box.
    pub fn target_centre(&self) -> [f64; 3] {
        core::array::from_fn(|i| 0.5 * (self.target_min[i] + self.target_max[i]))
    }
}

/// The fused map, published by the integrator at the policy rate and read in place.
#[derive(Debug, ZeroCopySend)]
#[type_name("pcag.MapSnapshot.v3")]
#[repr(C)]
pub struct MapSnapshot {
    /// Episode; `seq` = publication count; world time of the newest frame included.
    pub header: Header,
    /// Sequence of the newest frame included: the map contains exactly the accepted frames up
    /// to this one.
    pub frame_seq: u64,
    /// Frames fused into this map in this episode.
    pub frames_integrated: u64,
    /// Policy updates (views) so far in this episode, counting this one.
    pub update_index: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// Camera pose of the newest frame included.
    pub camera_pose: Pose,
    /// On an arm, its joints at that frame (`valid` 0 for the free-flying camera).
    pub camera_joints: crate::ArmJoints,
    /// Where the grid sits.
    pub geometry: MapGeometry,
    /// The integrator's rejection counters for this episode.
    pub rejections: Rejections,
    /// Which of the used blocks are at the truncation throughout, as the integrator found them
    /// when it wrote them ([`crate::truncated`]).
    pub truncated: TruncatedBlocks,
    /// Voxel blocks; the first `(side / 8)³` are used.
    pub blocks: [VoxelBlock; MAX_BLOCKS],
}

// SAFETY: plain numbers and arrays of them.
unsafe impl ZeroValid for MapSnapshot {}

impl MapSnapshot {
    /// The used voxels as one flat slice in block order, or `None` if the geometry is invalid.
    pub fn voxels(&self) -> Option<&[Voxel]> {
        let layout = self.geometry.layout()?;
        Some(blocks_as_voxels(&self.blocks[..layout.block_count()]))
    }
}

/// A restarted integrator's request (lockstep) for the map to resume from: the sim answers each
/// `nonce` once per episode on `MAP_RESTORE`, then sends the frames after that map again. The
/// integrator repeats the request until it is answered, so a request sent while the sim was
/// not listening is not lost.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pcag.ResumeRequest.v1")]
#[repr(C)]
pub struct ResumeRequest {
    /// Episode the integrator knows of (0: none), sequence of the request, world time 0.
    pub header: Header,
    /// Identifies the requesting integrator process (its pid and start time).
    pub nonce: u64,
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for ResumeRequest {}
