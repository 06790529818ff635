//! The TSDF volume and the frustum-culled integration pass.

use crate::frame::{sensor_variances, FrameView};
use crate::fusion::{fuse, FusionParams};
use nalgebra::{Matrix3, Point3, Vector3};
use shm_types::config::IntegratorConfig;
use shm_types::grid::{blocks_as_voxels, GridLayout, Voxel, VoxelBlock, BLOCK_SIDE, BLOCK_VOXELS};
use shm_types::sensor::SensorModel;
use shm_types::{MapGeometry, DEPTH_MAX_PIXELS};

/// What one integration pass did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IntegrationStats {
    /// Blocks whose corners project into the image (visited).
    pub blocks_visited: usize,
    /// Voxels updated.
    pub voxels_updated: usize,
}

/// The map: a cube of voxels in 8³ blocks, placed on the target box.
pub struct TsdfVolume {
    layout: GridLayout,
    geometry: MapGeometry,
    params: FusionParams,
    blocks: Vec<VoxelBlock>,
    sigma2: Vec<f32>,
}

impl TsdfVolume {
    /// An empty volume of the configured size around the target box `[min, max]`: centred on
    /// the box in x and y, starting `below_base_m` below its base.
    pub fn new(config: &IntegratorConfig, target_min: [f64; 3], target_max: [f64; 3]) -> Self {
        let layout = GridLayout::new(config.resolution as usize).expect("validated resolution");
        let params = FusionParams::from_config(config);
        let mut v = Self {
            layout,
            geometry: MapGeometry::default(),
            params,
            blocks: vec![VoxelBlock::default(); layout.block_count()],
            sigma2: vec![0.0; DEPTH_MAX_PIXELS],
        };
        v.reset(config, target_min, target_max);
        v
    }

    /// Empties the volume and places it on a new target box (no allocation).
    pub fn reset(&mut self, config: &IntegratorConfig, target_min: [f64; 3], target_max: [f64; 3]) {
        let side = config.volume_side_m;
        let cx = 0.5 * (target_min[0] + target_max[0]);
        let cy = 0.5 * (target_min[1] + target_max[1]);
        self.geometry = MapGeometry {
            origin: [
                cx - 0.5 * side,
                cy - 0.5 * side,
                target_min[2] - config.below_base_m,
            ],
            voxel_size: side / config.resolution as f64,
            truncation: self.params.truncation as f64,
            side: config.resolution,
            reserved: 0,
            target_min,
            target_max,
        };
        let empty = self.params.unobserved();
        for b in &mut self.blocks {
            b.voxels.fill(empty);
        }
    }

    /// Where the grid sits.
    pub fn geometry(&self) -> &MapGeometry {
        &self.geometry
    }

    /// The layout.
    pub fn layout(&self) -> GridLayout {
        self.layout
    }

    /// The fusion parameters.
    pub fn params(&self) -> &FusionParams {
        &self.params
    }

    /// The blocks, in layout order.
    pub fn blocks(&self) -> &[VoxelBlock] {
        &self.blocks
    }

    /// All voxels as one flat slice in block order.
    pub fn voxels(&self) -> &[Voxel] {
        blocks_as_voxels(&self.blocks)
    }

    /// The voxel at grid coordinates.
    pub fn voxel(&self, x: usize, y: usize, z: usize) -> &Voxel {
        let (b, i) = self.layout.locate(x, y, z);
        &self.blocks[b].voxels[i]
    }

    /// Fuses one frame: one pass over the blocks in the camera frustum (blocks whose eight
    /// corners all lie behind the camera or outside the image are skipped). No allocation.
    pub fn integrate(&mut self, frame: &FrameView, sensor: &dyn SensorModel) -> IntegrationStats {
        let n = frame.width * frame.height;
        sensor_variances(frame, sensor, &mut self.sigma2[..n]);

        let world_to_cam = frame.camera_to_world.inverse();
        let r: Matrix3<f64> = world_to_cam.rotation.to_rotation_matrix().into_inner();
        let s = self.geometry.voxel_size;
        let o = Vector3::from(self.geometry.origin);
        let k = frame.intrinsics;
        let (w, h) = (frame.width as i64, frame.height as i64);
        let (fx, fy, cx, cy) = (k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32);
        // Camera coordinates of voxel (i, j, l) centre = c0 + i·dx + j·dy + l·dz.
        let c0 = world_to_cam * Point3::from(o + Vector3::repeat(0.5 * s));
        let (dx, dy, dz) = (r.column(0) * s, r.column(1) * s, r.column(2) * s);
        let f3 = |v: Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        let (dx32, dy32, dz32) = (f3(dx), f3(dy), f3(dz));
        let trunc = self.params.truncation;
        let bps = self.layout.blocks_per_side();
        let mut stats = IntegrationStats::default();

        for bz in 0..bps {
            for by in 0..bps {
                for bx in 0..bps {
                    let base = [bx * BLOCK_SIDE, by * BLOCK_SIDE, bz * BLOCK_SIDE];
                    let base_cam =
                        c0.coords + dx * base[0] as f64 + dy * base[1] as f64 + dz * base[2] as f64;
                    if !block_in_frustum(&base_cam, &dx, &dy, &dz, &k, w, h) {
                        continue;
                    }
                    stats.blocks_visited += 1;
                    let block_index = (bz * bps + by) * bps + bx;
                    let block = &mut self.blocks[block_index];
                    let b0 = f3(base_cam);
                    for iz in 0..BLOCK_SIDE {
                        for iy in 0..BLOCK_SIDE {
                            let row = [
                                b0[0] + dy32[0] * iy as f32 + dz32[0] * iz as f32,
                                b0[1] + dy32[1] * iy as f32 + dz32[1] * iz as f32,
                                b0[2] + dy32[2] * iy as f32 + dz32[2] * iz as f32,
                            ];
                            for ix in 0..BLOCK_SIDE {
                                let px = row[0] + dx32[0] * ix as f32;
                                let py = row[1] + dx32[1] * ix as f32;
                                let pz = row[2] + dx32[2] * ix as f32;
                                if pz <= 1e-3 {
                                    continue;
                                }
                                let u = (fx * px / pz + cx).floor() as i64;
                                let v = (fy * py / pz + cy).floor() as i64;
                                if u < 0 || v < 0 || u >= w || v >= h {
                                    continue;
                                }
                                let pixel = (v * w + u) as usize;
                                let d = frame.depth[pixel];
                                if !(d.is_finite() && d > 0.0) {
                                    continue;
                                }
                                let x = d - pz;
                                if x < -trunc {
                                    continue;
                                }
                                let inner = (iz * BLOCK_SIDE + iy) * BLOCK_SIDE + ix;
                                fuse(
                                    &mut block.voxels[inner],
                                    x,
                                    self.sigma2[pixel],
                                    &self.params,
                                );
                                stats.voxels_updated += 1;
                            }
                        }
                    }
                }
            }
        }
        stats
    }
}

/// True unless all eight corners of the block are behind the camera or all project to the same
/// side outside the image.
fn block_in_frustum(
    base: &Vector3<f64>,
    dx: &Vector3<f64>,
    dy: &Vector3<f64>,
    dz: &Vector3<f64>,
    k: &shm_types::Intrinsics,
    w: i64,
    h: i64,
) -> bool {
    let n = BLOCK_SIDE as f64;
    let (mut left, mut right, mut above, mut below, mut behind) = (0, 0, 0, 0, 0);
    for corner in 0..8 {
        // Corners of the voxel-centre box, widened by half a voxel.
        let fx = if corner & 1 == 0 { -0.5 } else { n - 0.5 };
        let fy = if corner & 2 == 0 { -0.5 } else { n - 0.5 };
        let fz = if corner & 4 == 0 { -0.5 } else { n - 0.5 };
        let p = base + dx * fx + dy * fy + dz * fz;
        if p.z <= 1e-3 {
            behind += 1;
            continue;
        }
        let u = k.fx * p.x / p.z + k.cx;
        let v = k.fy * p.y / p.z + k.cy;
        left += (u < 0.0) as i32;
        right += (u >= w as f64) as i32;
        above += (v < 0.0) as i32;
        below += (v >= h as f64) as i32;
    }
    let front = 8 - behind;
    !(behind == 8
        || (front > 0 && behind == 0 && (left == 8 || right == 8 || above == 8 || below == 8)))
}

/// Voxels in a block (re-exported for benchmarks and tests).
pub const VOXELS_PER_BLOCK: usize = BLOCK_VOXELS;
