//! The TSDF volume and the frustum-culled integration pass.

#[cfg(target_arch = "x86_64")]
use crate::band_kernel::band_row_avx2;
use crate::band_kernel::{band_row, BandInputs};
use crate::frame::{prepare_rows, FrameView, PixelRect, SigmaTable};
use crate::fusion::FusionParams;
use crate::parallel::Worker;
#[cfg(target_arch = "x86_64")]
use crate::row_kernel::free_space_row_avx2;
use crate::row_kernel::{free_space_row, RowCamera};
use config::IntegratorConfig;
use nalgebra::{Matrix3, Point3, Vector3};
use wire::grid::{blocks_as_voxels, GridLayout, Voxel, VoxelBlock, BLOCK_SIDE, BLOCK_VOXELS};
use wire::{MapGeometry, DEPTH_MAX_HEIGHT, DEPTH_MAX_PIXELS, DEPTH_MAX_WIDTH};

/// What one integration pass did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IntegrationStats {
    /// Blocks whose corners project into the image (visited).
    pub blocks_visited: usize,
    /// Voxels updated.
    pub voxels_updated: usize,
    /// Blocks with at least one voxel updated (their version moved).
    pub blocks_changed: usize,
}

/// Source of [`TsdfVolume::id`].
static NEXT_VOLUME_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// The map: a cube of voxels in 8³ blocks, placed on the target box.
pub struct TsdfVolume {
    layout: GridLayout,
    geometry: MapGeometry,
    params: FusionParams,
    blocks: Vec<VoxelBlock>,
    /// Per block, the [`TsdfVolume::version`] at which it last changed.
    block_versions: Vec<u64>,
    /// Counts every change of the map (a fused frame, a reset, a load); never goes back, so a
    /// copy of the map stamped with a version knows which blocks it lacks.
    version: u64,
    /// Unique among the volumes of this process, so that versions of two volumes never mix.
    id: u64,
    pixels: Vec<f32>,
    /// The second thread that fuses each frame with the calling one (`[integrator] threads`
    /// > 1), started with the volume.
    worker: Option<Worker>,
    tiles: DepthTiles,
    /// Run the AVX2 kernels where the CPU has them; false only in tests of the portable ones.
    simd: bool,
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
            block_versions: vec![0; layout.block_count()],
            version: 0,
            id: NEXT_VOLUME_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            pixels: vec![f32::NAN; DEPTH_MAX_PIXELS],
            worker: (config.threads > 1)
                .then(|| Worker::start().expect("start the integration's second thread")),
            tiles: DepthTiles::new(),
            simd: true,
        };
        v.reset(config, target_min, target_max);
        v
    }

    /// Empties the volume and places it on a new target box (no allocation).
    pub fn reset(&mut self, config: &IntegratorConfig, target_min: [f64; 3], target_max: [f64; 3]) {
        // The truncation the fusion works with (its parameters may be set apart from the
        // configuration's).
        self.geometry = MapGeometry {
            truncation: self.params.truncation as f64,
            ..config.map_geometry(target_min, target_max)
        };
        let empty = self.params.unobserved();
        for b in &mut self.blocks {
            b.voxels.fill(empty);
        }
        self.touch_all();
    }

    /// Marks every block changed at a new version.
    fn touch_all(&mut self) {
        self.version += 1;
        self.block_versions.fill(self.version);
    }

    /// This volume's identity within the process (see [`TsdfVolume::version`]).
    pub fn id(&self) -> u64 {
        self.id
    }

    /// The map's version: it grows with every fused frame, reset and load.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Per block (layout order), the version at which it last changed. A copy of the map taken
    /// at version `v` differs from the map at most in the blocks whose version is above `v`.
    pub fn block_versions(&self) -> &[u64] {
        &self.block_versions
    }

    /// Replaces the whole state with a published map's voxels (a restarted integrator resumes
    /// from the last MapSnapshot). The geometry must have this volume's side.
    pub fn load(&mut self, geometry: &MapGeometry, blocks: &[VoxelBlock]) -> Result<(), String> {
        if geometry.side as usize != self.layout.side() || blocks.len() < self.blocks.len() {
            return Err(format!(
                "a map of side {} with {} blocks cannot be loaded into a volume of side {}",
                geometry.side,
                blocks.len(),
                self.layout.side()
            ));
        }
        self.geometry = *geometry;
        let n = self.blocks.len();
        self.blocks.copy_from_slice(&blocks[..n]);
        self.touch_all();
        Ok(())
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
    pub fn integrate(&mut self, frame: &FrameView, sigma: &SigmaTable) -> IntegrationStats {
        let _flush = crate::subnormal::FlushSubnormals::new();
        let projection = Projection::new(frame, &self.geometry, self.params);
        let rect = projection.grid_footprint(self.layout.side());
        let bps = self.layout.blocks_per_side();
        let n = frame.width * frame.height;
        // With two threads, the pixels and their tiles are prepared in two halves of rows
        // split on a tile row, and the blocks are claimed a run at a time by both threads.
        if let Some(worker) = &self.worker {
            let mid_tile = (rect.v0 + rect.v1) / 2 / TILE;
            let (top, bottom) = self.pixels[..n].split_at_mut(mid_tile * TILE * frame.width);
            let (tiles_top, tiles_bottom) = self.tiles.rows(frame.width, frame.height, mid_tile);
            worker.join(
                || {
                    prepare_rows(frame, rect, mid_tile * TILE, bottom);
                    tiles_bottom.fill(bottom, frame.width, rect);
                },
                || {
                    prepare_rows(frame, rect, 0, top);
                    tiles_top.fill(top, frame.width, rect);
                },
            );
        } else {
            prepare_rows(frame, rect, 0, &mut self.pixels[..n]);
            let (all, _) = self.tiles.rows(frame.width, frame.height, usize::MAX);
            all.fill(&self.pixels[..n], frame.width, rect);
        }
        self.version += 1;
        let inputs = FrameInputs {
            frame,
            sigma,
            pixels: &self.pixels[..n],
            tiles: &self.tiles,
            version: self.version,
            simd: self.simd,
        };
        let Some(worker) = &self.worker else {
            let whole = BlockRange {
                first: 0,
                blocks: &mut self.blocks,
                versions: &mut self.block_versions,
            };
            return integrate_blocks(&projection, &inputs, bps, whole);
        };
        // The blocks that need work are not spread evenly over the grid (a fixed split gave one
        // thread 58 % of the updates on the benchmark frame), so each thread claims the next
        // run of blocks until none is left. Each voxel's update depends only on the voxel and
        // the frame: the map is the same whichever thread fuses a block.
        let runs = std::sync::Mutex::new(
            self.blocks
                .chunks_mut(CLAIMED_BLOCKS)
                .zip(self.block_versions.chunks_mut(CLAIMED_BLOCKS))
                .enumerate(),
        );
        let claim_and_fuse = || {
            let mut stats = IntegrationStats::default();
            loop {
                // Nothing panics while the lock is held, so a poisoned lock still holds a
                // consistent iterator.
                let next = runs
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .next();
                let Some((run, (blocks, versions))) = next else {
                    return stats;
                };
                let range = BlockRange {
                    first: run * CLAIMED_BLOCKS,
                    blocks,
                    versions,
                };
                stats.add(integrate_blocks(&projection, &inputs, bps, range));
            }
        };
        let (there, here) = worker.join(claim_and_fuse, claim_and_fuse);
        let mut stats = here;
        stats.add(there);
        stats
    }
}

/// Blocks a thread claims at a time when two threads fuse a frame: a tenth of a 80³ map's
/// blocks per run, few enough claims to cost nothing, small enough to even out the work.
const CLAIMED_BLOCKS: usize = 16;

impl IntegrationStats {
    fn add(&mut self, other: IntegrationStats) {
        self.blocks_visited += other.blocks_visited;
        self.voxels_updated += other.voxels_updated;
        self.blocks_changed += other.blocks_changed;
    }
}

/// Everything the voxel loop needs of one frame.
struct Projection {
    /// Camera coordinates of the centre of voxel (0, 0, 0).
    c0: [f64; 3],
    /// Camera-frame step of one voxel along grid x, y, z.
    steps: [[f64; 3]; 3],
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    width: i32,
    height: i32,
    params: FusionParams,
}

impl Projection {
    fn new(frame: &FrameView, geometry: &MapGeometry, params: FusionParams) -> Self {
        let world_to_cam = frame.camera_to_world.inverse();
        let r: Matrix3<f64> = world_to_cam.rotation.to_rotation_matrix().into_inner();
        let s = geometry.voxel_size;
        let o = Vector3::from(geometry.origin);
        let c0 = world_to_cam * Point3::from(o + Vector3::repeat(0.5 * s));
        let col = |i: usize| {
            let c = r.column(i) * s;
            [c.x, c.y, c.z]
        };
        let k = frame.intrinsics;
        Self {
            c0: [c0.x, c0.y, c0.z],
            steps: [col(0), col(1), col(2)],
            fx: k.fx as f32,
            fy: k.fy as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
            width: frame.width as i32,
            height: frame.height as i32,
            params,
        }
    }

    /// Camera coordinates of grid point (x, y, z) in voxel units (voxel centres are integers).
    fn at(&self, x: f64, y: f64, z: f64) -> [f64; 3] {
        let [a, b, c] = self.steps;
        core::array::from_fn(|i| self.c0[i] + a[i] * x + b[i] * y + c[i] * z)
    }

    fn project(&self, p: [f64; 3]) -> (f64, f64) {
        (
            self.fx as f64 * p[0] / p[2] + self.cx as f64,
            self.fy as f64 * p[1] / p[2] + self.cy as f64,
        )
    }

    /// The pixels the grid can project to (the whole image if a corner is behind the camera).
    fn grid_footprint(&self, side: usize) -> PixelRect {
        let full = PixelRect::full(self.width as usize, self.height as usize);
        let n = side as f64 - 0.5;
        let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for corner in 0..8 {
            let pick = |bit: usize| if corner & bit == 0 { -0.5 } else { n };
            let p = self.at(pick(1), pick(2), pick(4));
            if p[2] <= 1e-3 {
                return full;
            }
            let (u, v) = self.project(p);
            u0 = u0.min(u);
            u1 = u1.max(u);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        let clip = |x: f64, hi: i32| x.clamp(0.0, hi as f64) as usize;
        PixelRect {
            u0: clip(u0.floor(), self.width),
            u1: clip(u1.floor() + 2.0, self.width),
            v0: clip(v0.floor(), self.height),
            v1: clip(v1.floor() + 2.0, self.height),
        }
    }

    /// Whether the block at voxel `base` can receive a measurement: not when all eight corners
    /// are behind the camera or all project to the same side outside the image, and not when
    /// every pixel it projects to sees a surface more than the truncation in front of its
    /// nearest corner (occluded: every voxel would get x < −truncation).
    fn block_needs_work(&self, base: [usize; 3], tiles: &DepthTiles) -> bool {
        let n = BLOCK_SIDE as f64;
        let (mut left, mut right, mut above, mut below, mut behind) = (0, 0, 0, 0, 0);
        let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let mut z_near = f64::MAX;
        for corner in 0..8 {
            let pick =
                |bit: usize, b: usize| b as f64 + if corner & bit == 0 { -0.5 } else { n - 0.5 };
            let p = self.at(pick(1, base[0]), pick(2, base[1]), pick(4, base[2]));
            if p[2] <= 1e-3 {
                behind += 1;
                continue;
            }
            z_near = z_near.min(p[2]);
            let (u, v) = self.project(p);
            left += (u < 0.0) as i32;
            right += (u >= self.width as f64) as i32;
            above += (v < 0.0) as i32;
            below += (v >= self.height as f64) as i32;
            (u0, u1, v0, v1) = (u0.min(u), u1.max(u), v0.min(v), v1.max(v));
        }
        if behind == 8 || (behind == 0 && (left == 8 || right == 8 || above == 8 || below == 8)) {
            return false;
        }
        if behind > 0 {
            return true;
        }
        let far = tiles.max_depth(u0, u1, v0, v1);
        far >= (z_near - self.params.truncation as f64) as f32
    }
}

/// The largest prepared (valid) depth of each 8×8 pixel tile, for culling occluded blocks.
pub(crate) struct DepthTiles {
    tiles_w: usize,
    tiles_h: usize,
    max: Vec<f32>,
}

/// Pixels per side of a [`DepthTiles`] tile.
const TILE: usize = 8;

impl DepthTiles {
    fn new() -> Self {
        let (tw, th) = (
            DEPTH_MAX_WIDTH.div_ceil(TILE),
            DEPTH_MAX_HEIGHT.div_ceil(TILE),
        );
        Self {
            tiles_w: tw,
            tiles_h: th,
            max: vec![f32::NEG_INFINITY; tw * th],
        }
    }

    /// Sizes the tiles for a `width × height` image and hands out its tile rows in two parts
    /// to fill, split before tile row `split` (clamped to the rows there are).
    fn rows(&mut self, width: usize, height: usize, split: usize) -> (TileRows<'_>, TileRows<'_>) {
        self.tiles_w = width.div_ceil(TILE);
        self.tiles_h = height.div_ceil(TILE);
        let split = split.min(self.tiles_h);
        let (a, b) = self.max[..self.tiles_w * self.tiles_h].split_at_mut(split * self.tiles_w);
        let tiles_w = self.tiles_w;
        (
            TileRows {
                tiles_w,
                first_row: 0,
                max: a,
            },
            TileRows {
                tiles_w,
                first_row: split,
                max: b,
            },
        )
    }

    /// The largest depth over the pixels of the rectangle (image coordinates, clipped).
    fn max_depth(&self, u0: f64, u1: f64, v0: f64, v1: f64) -> f32 {
        let clip = |x: f64, n: usize| (x.max(0.0) as usize / TILE).min(n - 1);
        let (tu0, tu1) = (clip(u0, self.tiles_w), clip(u1, self.tiles_w));
        let (tv0, tv1) = (clip(v0, self.tiles_h), clip(v1, self.tiles_h));
        let mut m = f32::NEG_INFINITY;
        for tv in tv0..=tv1 {
            for &t in &self.max[tv * self.tiles_w + tu0..=tv * self.tiles_w + tu1] {
                m = m.max(t);
            }
        }
        m
    }
}

/// Consecutive tile rows of [`DepthTiles`], from tile row `first_row` on.
struct TileRows<'a> {
    tiles_w: usize,
    first_row: usize,
    max: &'a mut [f32],
}

impl TileRows<'_> {
    /// Recomputes these tile rows over `rect` from `pixels`, the prepared pixels (NaN = no
    /// measurement) of the image rows from this part's first on, `width` to a row.
    fn fill(self, pixels: &[f32], width: usize, rect: PixelRect) {
        self.max.fill(f32::NEG_INFINITY);
        let (u0, u1) = (rect.u0, rect.u1.min(width));
        if u0 >= u1 || self.tiles_w == 0 {
            return;
        }
        let first = self.first_row * TILE;
        let end = first + pixels.len() / width;
        // Per tile row, the largest depth of each column over the tile row's pixel rows (in
        // SIMD lanes), then of each tile's columns. NaN compares false and leaves a maximum
        // as it is.
        let larger = |m: f32, d: f32| if d > m { d } else { m };
        let mut columns = [f32::NEG_INFINITY; DEPTH_MAX_WIDTH];
        let columns = &mut columns[u0..u1];
        for (t, tiles) in self.max.chunks_exact_mut(self.tiles_w).enumerate() {
            let v0 = (first + t * TILE).max(rect.v0);
            let v1 = (first + (t + 1) * TILE).min(rect.v1).min(end);
            if v0 >= v1 {
                continue;
            }
            columns.fill(f32::NEG_INFINITY);
            for v in v0..v1 {
                let line = &pixels[(v - first) * width + u0..(v - first) * width + u1];
                for (m, &d) in columns.iter_mut().zip(line) {
                    *m = larger(*m, d);
                }
            }
            for (tu, tile) in tiles
                .iter_mut()
                .enumerate()
                .take(u1.div_ceil(TILE))
                .skip(u0 / TILE)
            {
                let (a, b) = ((tu * TILE).max(u0), ((tu + 1) * TILE).min(u1));
                *tile = columns[a - u0..b - u0]
                    .iter()
                    .copied()
                    .fold(f32::NEG_INFINITY, larger);
            }
        }
    }
}

/// What the voxel loop reads of one frame besides the projection.
#[derive(Clone, Copy)]
struct FrameInputs<'a> {
    frame: &'a FrameView<'a>,
    sigma: &'a SigmaTable,
    /// The depth of each pixel that is a measurement, NaN otherwise.
    pixels: &'a [f32],
    tiles: &'a DepthTiles,
    /// The version a block that this frame changes gets.
    version: u64,
    /// See [`TsdfVolume`]'s field.
    simd: bool,
}

/// A run of consecutive blocks of the volume and their versions.
struct BlockRange<'a> {
    /// Block-major index of the first block.
    first: usize,
    blocks: &'a mut [VoxelBlock],
    versions: &'a mut [u64],
}

/// Integrates the blocks of `range`; `inputs.pixels` holds the measured depth per pixel.
///
/// On x86-64 with AVX2 (detected at run time) the loop is compiled for AVX2 and runs the row
/// and band kernels' AVX2 versions; elsewhere the portable ones. Both give the same map bit for
/// bit (see `row_kernel`, `band_kernel` and the test here).
fn integrate_blocks(
    p: &Projection,
    inputs: &FrameInputs,
    blocks_per_side: usize,
    range: BlockRange,
) -> IntegrationStats {
    #[cfg(target_arch = "x86_64")]
    if inputs.simd && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { integrate_blocks_avx2(p, inputs, blocks_per_side, range) };
    }
    integrate_blocks_with::<false>(p, inputs, blocks_per_side, range)
}

/// [`integrate_blocks_with`] compiled with AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn integrate_blocks_avx2(
    p: &Projection,
    inputs: &FrameInputs,
    blocks_per_side: usize,
    range: BlockRange,
) -> IntegrationStats {
    integrate_blocks_with::<true>(p, inputs, blocks_per_side, range)
}

/// The body of [`integrate_blocks`], inlined into each instruction-set variant.
#[inline(always)]
fn integrate_blocks_with<const AVX2: bool>(
    p: &Projection,
    inputs: &FrameInputs,
    blocks_per_side: usize,
    range: BlockRange,
) -> IntegrationStats {
    let (tiles, version) = (inputs.tiles, inputs.version);
    let BlockRange {
        first: first_block,
        blocks,
        versions,
    } = range;
    let mut stats = IntegrationStats::default();
    let f = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32];
    let [sx, sy, sz] = [f(p.steps[0]), f(p.steps[1]), f(p.steps[2])];
    let b = blocks_per_side;
    let camera = RowCamera {
        fx: p.fx,
        fy: p.fy,
        cx: p.cx,
        cy: p.cy,
        width: p.width as usize,
        height: p.height as usize,
        pixels: inputs.pixels,
        frontal: inputs.sigma.frontal(),
        params: p.params,
    };
    let band = BandInputs {
        frame: inputs.frame,
        sigma: inputs.sigma,
        params: p.params,
    };
    for (offset, block) in blocks.iter_mut().enumerate() {
        let index = first_block + offset;
        let base = [
            (index % b) * BLOCK_SIDE,
            (index / b % b) * BLOCK_SIDE,
            (index / (b * b)) * BLOCK_SIDE,
        ];
        if !p.block_needs_work(base, tiles) {
            continue;
        }
        stats.blocks_visited += 1;
        let updated_before = stats.voxels_updated;
        let b0 = f(p.at(base[0] as f64, base[1] as f64, base[2] as f64));
        for iz in 0..BLOCK_SIDE {
            for iy in 0..BLOCK_SIDE {
                let (fy, fz) = (iy as f32, iz as f32);
                let row = [
                    b0[0] + sy[0] * fy + sz[0] * fz,
                    b0[1] + sy[1] * fy + sz[1] * fz,
                    b0[2] + sy[2] * fy + sz[2] * fz,
                ];
                let row_start = (iz * BLOCK_SIDE + iy) * BLOCK_SIDE;
                let voxels: &mut [Voxel; BLOCK_SIDE] = (&mut block.voxels
                    [row_start..row_start + BLOCK_SIDE])
                    .try_into()
                    .expect("a block row has BLOCK_SIDE voxels");
                stats.voxels_updated += fuse_row::<AVX2>(&camera, &band, row, sx, voxels);
            }
        }
        if stats.voxels_updated > updated_before {
            versions[offset] = version;
            stats.blocks_changed += 1;
        }
    }
    stats
}

/// Fuses one frame into the eight voxels of a block row along grid x, whose first voxel centre
/// is at camera coordinates `row` (`sx`: one voxel along x); returns how many were updated.
/// The free-space voxels go through the row kernel, the few in the surface band and behind it
/// (which need the pixel's incidence angle) through the band kernel; AVX2 versions of both
/// when `AVX2`.
#[inline(always)]
fn fuse_row<const AVX2: bool>(
    cam: &RowCamera,
    band: &BandInputs,
    row: [f32; 3],
    sx: [f32; 3],
    voxels: &mut [Voxel; BLOCK_SIDE],
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: `AVX2` only where the CPU has it (see `integrate_blocks`).
        let lanes = unsafe { free_space_row_avx2(cam, row, sx, voxels) };
        // Most rows have no voxel in the band: one predictable test.
        if lanes.band == 0 {
            return lanes.free;
        }
        // SAFETY: as above.
        return lanes.free + unsafe { band_row_avx2(band, &lanes, voxels) };
    }
    let lanes = free_space_row(cam, row, sx, voxels);
    lanes.free + band_row(band, &lanes, voxels)
}

/// Voxels in a block (re-exported for benchmarks and tests).
pub const VOXELS_PER_BLOCK: usize = BLOCK_VOXELS;

impl TsdfVolume {
    /// Admits a received frame taken from `camera` (as the robot's states gave it, `None` if
    /// they gave none) through `check` and fuses it if accepted; a rejected frame never touches
    /// the map. This is the integrator process's whole per-frame rule.
    pub fn ingest(
        &mut self,
        check: &mut crate::frame::FrameCheck,
        frame: &wire::DepthFrame,
        camera: Option<&wire::Pose>,
        sigma: &SigmaTable,
    ) -> Result<IntegrationStats, wire::RejectKind> {
        check.admit(frame, camera)?;
        let camera = camera.expect("an admitted frame has its pose");
        Ok(self.integrate(&FrameView::of(frame, camera), sigma))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pcag_core::geometry::look_at;
    use rand::{Rng, SeedableRng};

    /// The map is placed where `[integrator]` says a consumer will find it before it comes
    /// (the planner learns its rays there), for several configurations and boxes, after a
    /// reset too.
    #[test]
    fn the_map_lies_where_the_configuration_places_it() {
        let mut config = IntegratorConfig::default();
        let boxes = [
            ([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]),
            ([0.31, -0.12, 0.02], [0.37, -0.02, 0.19]),
        ];
        for (side, resolution, truncation) in [(0.3, 80, 4.0), (0.4, 64, 3.0), (0.25, 40, 5.5)] {
            config.volume_side_m = side;
            config.resolution = resolution;
            config.truncation_voxels = truncation;
            let mut volume = TsdfVolume::new(&config, boxes[0].0, boxes[0].1);
            assert_eq!(volume.geometry, config.map_geometry(boxes[0].0, boxes[0].1));
            volume.reset(&config, boxes[1].0, boxes[1].1);
            assert_eq!(volume.geometry, config.map_geometry(boxes[1].0, boxes[1].1));
            assert!(volume.geometry.truncation > 0.0);
        }
    }

    /// The portable kernels fuse the map of the AVX2 ones (where the CPU has AVX2), bit for bit,
    /// over views of a tilted plane with noise and holes, from afar and from so close that
    /// part of the grid lies behind the camera.
    #[test]
    fn the_portable_kernels_fuse_the_map_of_the_simd_ones() {
        let config = IntegratorConfig::default();
        let (box_min, box_max) = ([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]);
        let mut simd = TsdfVolume::new(&config, box_min, box_max);
        let mut portable = TsdfVolume::new(&config, box_min, box_max);
        portable.simd = false;
        let sigma = SigmaTable::for_sensor(&pcag_core::sensor::Nguyen);
        let k = wire::Intrinsics::from_vertical_fov(160, 120, 55f64.to_radians());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let centre = Vector3::new(0.0, 0.0, 0.03);
        for eye in [
            [0.02, 0.0, 0.5],
            [0.2, 0.1, 0.3],
            [-0.25, 0.05, 0.2],
            [0.01, 0.02, 0.12],
        ] {
            let pose = look_at(&(Vector3::from(eye) + centre), &centre);
            // The plane z = 0.03 + 0.2·x, seen along each pixel's ray.
            let (o, r) = (pose.translation.vector, pose.rotation);
            let depth: Vec<f32> = (0..160 * 120)
                .map(|i| {
                    let ray = Vector3::new(
                        ((i % 160) as f64 + 0.5 - k.cx) / k.fx,
                        ((i / 160) as f64 + 0.5 - k.cy) / k.fy,
                        1.0,
                    );
                    let d = r * ray;
                    let t = (0.03 + 0.2 * o.x - o.z) / (d.z - 0.2 * d.x);
                    if t > 0.0 && !rng.random_bool(0.02) {
                        (t + rng.random_range(-0.001..0.001)) as f32
                    } else {
                        f32::NAN
                    }
                })
                .collect();
            let frame = FrameView {
                width: 160,
                height: 120,
                intrinsics: k,
                camera_to_world: pose,
                depth: &depth,
            };
            let (a, b) = (
                simd.integrate(&frame, &sigma),
                portable.integrate(&frame, &sigma),
            );
            assert_eq!(a, b, "eye {eye:?}");
            assert!(a.voxels_updated > 1000, "eye {eye:?}: {a:?}");
            let bits = |v: &TsdfVolume| {
                v.voxels()
                    .iter()
                    .map(|x| [x.mu, x.weight, x.tau2, x.v].map(f32::to_bits))
                    .collect::<Vec<_>>()
            };
            assert!(
                bits(&simd) == bits(&portable),
                "voxels differ after eye {eye:?}"
            );
        }
    }

    /// The tiles, filled in one part or in two split on any tile row, hold for every tile the
    /// largest valid depth of its pixels inside the rectangle (−∞ for none), as the plain
    /// per-pixel rule gives it, over images with holes and rectangles of every shape.
    #[test]
    fn tiles_hold_the_largest_depth_of_their_pixels() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut tiles = DepthTiles::new();
        for (w, h) in [(640, 480), (37, 23), (8, 8), (1, 1)] {
            for _ in 0..10 {
                let pixels: Vec<f32> = (0..w * h)
                    .map(|_| {
                        if rng.random_bool(0.3) {
                            f32::NAN
                        } else {
                            rng.random_range(0.05..2.0)
                        }
                    })
                    .collect();
                let (ua, ub) = (rng.random_range(0..=w), rng.random_range(0..=w));
                let (va, vb) = (rng.random_range(0..=h), rng.random_range(0..=h));
                let rect = PixelRect {
                    u0: ua.min(ub),
                    u1: ua.max(ub),
                    v0: va.min(vb),
                    v1: va.max(vb),
                };
                let (tw, th) = (w.div_ceil(TILE), h.div_ceil(TILE));
                let mut expected = vec![f32::NEG_INFINITY; tw * th];
                for v in rect.v0..rect.v1 {
                    for u in rect.u0..rect.u1 {
                        let (d, t) = (pixels[v * w + u], (v / TILE) * tw + u / TILE);
                        if d > expected[t] {
                            expected[t] = d;
                        }
                    }
                }
                for split in [usize::MAX, 0, rng.random_range(0..=th)] {
                    let (a, b) = tiles.rows(w, h, split);
                    let at = (a.max.len() / tw * TILE * w).min(pixels.len());
                    let (top, bottom) = pixels.split_at(at);
                    a.fill(top, w, rect);
                    b.fill(bottom, w, rect);
                    assert_eq!(
                        tiles.max[..tw * th],
                        expected[..],
                        "{w}x{h} {rect:?} split {split}"
                    );
                }
            }
        }
    }
}
