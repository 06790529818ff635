//! A view's rays, kept from one map to the next.
//!
//! Which rays a candidate casts, where each starts in the grid and where it stops (the grid's
//! side or the target box's far face), and which blocks it crosses in which order, are
//! functions of the view's pose, the map's geometry and the ray image alone. The view sphere's
//! candidates keep their poses for a whole episode, so this is kept per pose: each ray's blocks
//! as its traversals meet them, each with the steps from the ray's first voxel to the block's
//! first. A map then asks only whether each block passes ([`crate::gain::FreeBlocks`]) and
//! reads the voxels of the blocks that do not; the voxels a ray crosses in a block are stepped
//! through the first time that block is not passed, and kept (flat index, and whether they lie
//! in the target box), so later maps read the list instead of stepping again. Beyond the last
//! block a ray has reached (where an earlier map stopped it), it is traversed as
//! [`crate::raycast::traverse`] does, from that block, and learns the blocks it meets and the
//! voxels of those it crosses to their end. [`ViewRays::learn`] learns all of it without a map,
//! so that the planner can do it at an episode's start, before the first map.
//!
//! The voxels visited, their order and the counts are those of [`crate::raycast::traverse`]
//! from the same ray, bit for bit: the same steps, only remembered.

use crate::gain::GainParams;
use crate::raycast::{intersect_box, Ray};
use core::ops::ControlFlow;
use nalgebra::{Isometry3, Point3, Vector3};
use pcag_core::map_view::{grid_coords, VoxelRange};
use wire::grid::{GridLayout, MAX_GRID_SIDE};
use wire::MapGeometry;

/// Marks a kept voxel that lies in the target box (flat indices stay below 2³¹: ≤ 80³ voxels).
const IN_BOX: u32 = 1 << 31;

// Flat indices below the in-box bit, steps per axis in a `u16`.
const _: () = assert!(
    MAX_GRID_SIDE * MAX_GRID_SIDE * MAX_GRID_SIDE < IN_BOX as usize
        && MAX_GRID_SIDE < u16::MAX as usize
);

/// A block entry whose voxels have not been stepped through yet.
const NOT_WALKED: u8 = u8::MAX;

/// What the rays of a view are a function of: the pose, the map's geometry and the ray image,
/// by their bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct ViewKey([u64; 21]);

impl ViewKey {
    fn of(g: &MapGeometry, pose: &Isometry3<f64>, params: &GainParams) -> Self {
        let t = pose.translation.vector;
        let q = pose.rotation.coords;
        let f = [
            t.x,
            t.y,
            t.z,
            q.x,
            q.y,
            q.z,
            q.w,
            g.origin[0],
            g.origin[1],
            g.origin[2],
            g.voxel_size,
            g.target_min[0],
            g.target_min[1],
            g.target_min[2],
            g.target_max[0],
            g.target_max[1],
            g.target_max[2],
            params.vertical_fov_rad,
        ];
        let mut key = [0u64; 21];
        for (k, v) in key.iter_mut().zip(f) {
            *k = v.to_bits();
        }
        key[18] = u64::from(g.side);
        key[19] = params.ray_width as u64;
        key[20] = params.ray_height as u64;
        Self(key)
    }
}

/// One cast ray: its traversal state at its first voxel, where it stops, the blocks it is
/// known to cross.
#[derive(Debug, Clone)]
struct CastRay {
    /// `None` for a ray that crosses no voxel of the grid.
    ray: Option<Ray>,
    t1: f64,
    /// The blocks from the first, as far as a traversal has reached.
    entries: Vec<BlockEntry>,
    /// Voxels crossed to its end, once a traversal has reached it.
    crossed: Option<u64>,
    /// The ray as cast (origin and direction in grid coordinates, `t0`), for the tests'
    /// reference traversal.
    #[cfg(test)]
    cast: ([f64; 3], [f64; 3], f64),
}

/// A block a ray enters, with the steps to its first voxel there and, once stepped through,
/// where its voxels are kept.
#[derive(Debug, Clone, Copy)]
struct BlockEntry {
    block: u32,
    k: [u16; 3],
    /// Σ k: the voxels crossed before the block's first.
    before: u32,
    /// Start of the block's voxels in [`ViewRays::voxels`].
    start: u32,
    /// How many; [`NOT_WALKED`] until stepped through.
    len: u8,
}

impl BlockEntry {
    fn new(block: usize, k: &[usize; 3]) -> Self {
        Self {
            block: block as u32,
            k: k.map(|s| s as u16),
            before: k.iter().sum::<usize>() as u32,
            start: 0,
            len: NOT_WALKED,
        }
    }

    fn steps(&self) -> [usize; 3] {
        self.k.map(usize::from)
    }
}

/// The rays of one view and what they cross, kept for the next map with the same key.
#[derive(Debug, Default)]
pub struct ViewRays {
    key: Option<ViewKey>,
    rays: Vec<CastRay>,
    /// How many of `rays` are this view's (the rest keep their capacity for another).
    count: usize,
    voxels: Vec<u32>,
    /// The grid's layout and the target box's voxels, once prepared.
    grid: Option<(GridLayout, VoxelRange)>,
}

impl ViewRays {
    /// Makes these the rays of a camera at `pose` (optical frame: z forward, x right, y down)
    /// on a map of geometry `g`: kept if they already are, found again otherwise (none for a
    /// geometry without a valid grid).
    pub fn prepare(&mut self, g: &MapGeometry, pose: &Isometry3<f64>, params: &GainParams) {
        let key = ViewKey::of(g, pose, params);
        if self.key == Some(key) {
            return;
        }
        self.key = None;
        self.count = 0;
        self.voxels.clear();
        self.grid = None;
        let Some(layout) = g.layout() else {
            self.key = Some(key);
            return;
        };
        self.grid = Some((layout, VoxelRange::target_of(g)));
        let side = layout.side();
        let box_lo = grid_coords(g, g.target_min);
        let box_hi = grid_coords(g, g.target_max);
        let grid_hi = [side as f64; 3];
        let origin = grid_coords(g, pose.translation.vector.into());
        let (w, h) = (params.ray_width, params.ray_height);
        let f = 0.5 * h as f64 / (0.5 * params.vertical_fov_rad).tan();
        let (cx, cy) = (0.5 * w as f64, 0.5 * h as f64);
        let (u_range, v_range) = projected_box(pose, g.target_min, g.target_max, f, cx, cy, w, h);
        for v in v_range.0..v_range.1 {
            for u in u_range.0..u_range.1 {
                let cam = Vector3::new((u as f64 + 0.5 - cx) / f, (v as f64 + 0.5 - cy) / f, 1.0);
                let d = pose.rotation * cam.normalize();
                let dir = [d.x, d.y, d.z];
                let Some((_, t_box_exit)) = intersect_box(origin, dir, box_lo, box_hi) else {
                    continue;
                };
                let Some((t0, t1)) = intersect_box(origin, dir, [0.0; 3], grid_hi) else {
                    continue;
                };
                let t1 = t1.min(t_box_exit);
                let ray = Ray::cast(origin, dir, t0, t1, side);
                let mut entries = match self.rays.get_mut(self.count) {
                    Some(old) => core::mem::take(&mut old.entries),
                    None => Vec::new(),
                };
                entries.clear();
                if let Some(ray) = &ray {
                    let first = layout.block_index(ray.first_block());
                    entries.push(BlockEntry::new(first, &[0; 3]));
                }
                let cast = CastRay {
                    // Without a ray it crosses no voxel (as `traverse` has it), but is cast.
                    crossed: if ray.is_none() { Some(0) } else { None },
                    ray,
                    t1,
                    entries,
                    #[cfg(test)]
                    cast: (origin, dir, t0),
                };
                match self.rays.get_mut(self.count) {
                    Some(slot) => *slot = cast,
                    None => self.rays.push(cast),
                }
                self.count += 1;
            }
        }
        self.key = Some(key);
    }

    /// Steps every ray through every block to its end and keeps what it crosses, without a
    /// map (as if no block passed and no voxel stopped a ray), so that maps read what they
    /// cross instead of stepping: work for before the first map, at an episode's start.
    pub fn learn(&mut self) {
        for r in 0..self.count {
            self.walk(r, |_| false, |_, _| ControlFlow::Continue(()));
        }
    }

    /// How many rays the view casts (those that meet the target box in the grid).
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether the view casts no ray.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Visits in order the voxels ray `r` crosses, but for those of blocks that `passes`
    /// (asked of each block entered, by flat block index), each as its flat index and whether
    /// it lies in the target box, until `visit` breaks. Returns how many voxels the ray
    /// crossed, passed ones included: what [`crate::raycast::traverse`] returns.
    pub fn walk(
        &mut self,
        r: usize,
        mut passes: impl FnMut(usize) -> bool,
        mut visit: impl FnMut(usize, bool) -> ControlFlow<()>,
    ) -> u64 {
        assert!(r < self.count, "ray {r} of {}", self.count);
        let Self {
            rays, voxels, grid, ..
        } = self;
        let Some((layout, target)) = grid else {
            return 0;
        };
        let cast = &mut rays[r];
        let Some(ray) = &cast.ray else {
            return 0;
        };
        let n = layout.side() as i64;
        let code = |p: [usize; 3]| {
            let flag = if target.contains(p) { IN_BOX } else { 0 };
            layout.flat_index(p[0], p[1], p[2]) as u32 | flag
        };
        for entry in &mut cast.entries {
            if passes(entry.block as usize) {
                continue;
            }
            if entry.len == NOT_WALKED {
                let start = voxels.len();
                ray.walk_block(entry.steps(), cast.t1, n, |p| voxels.push(code(p)));
                let len = voxels.len() - start;
                assert!(
                    len < NOT_WALKED as usize,
                    "a ray crosses {len} voxels of a block"
                );
                entry.start = start as u32;
                entry.len = len as u8;
            }
            let start = entry.start as usize;
            let kept = &voxels[start..start + entry.len as usize];
            for (j, &c) in kept.iter().enumerate() {
                if visit((c & !IN_BOX) as usize, c & IN_BOX != 0).is_break() {
                    return u64::from(entry.before) + j as u64 + 1;
                }
            }
        }
        if let Some(crossed) = cast.crossed {
            return crossed;
        }
        // Beyond the blocks known: on from the last (its voxels are visited above, so it is
        // left as if passed), learning the blocks met and keeping the voxels of each block
        // visited to its end.
        let Some(from) = cast.entries.last().map(BlockEntry::steps) else {
            return 0;
        };
        let entries = &mut cast.entries;
        let base = voxels.len();
        let pushed = core::cell::Cell::new(0usize);
        // The entry being visited and where its voxels start.
        let mut open: Option<(usize, usize)> = None;
        let close = |entries: &mut Vec<BlockEntry>, (e, start): (usize, usize), end: usize| {
            let len = end - start;
            assert!(
                len < NOT_WALKED as usize,
                "a ray crosses {len} voxels of a block"
            );
            entries[e].start = start as u32;
            entries[e].len = len as u8;
        };
        let mut broke = false;
        let crossed = ray.run(
            from,
            true,
            cast.t1,
            n,
            |b, k| {
                let end = base + pushed.get();
                if let Some(visited) = open.take() {
                    close(entries, visited, end);
                }
                let block = layout.block_index(b);
                entries.push(BlockEntry::new(block, k));
                let pass = passes(block);
                if !pass {
                    open = Some((entries.len() - 1, end));
                }
                pass
            },
            |p| {
                let c = code(p);
                voxels.push(c);
                pushed.set(pushed.get() + 1);
                let flow = visit((c & !IN_BOX) as usize, c & IN_BOX != 0);
                broke = flow.is_break();
                flow
            },
        );
        match open {
            // Stopped inside the block: its voxels are not all known.
            Some((_, start)) if broke => voxels.truncate(start),
            Some(visited) => close(entries, visited, voxels.len()),
            None => {}
        }
        if !broke {
            cast.crossed = Some(crossed);
        }
        crossed
    }
}

/// Pixel ranges `(u0, u1), (v0, v1)` (half-open) covering the target box's projection; the whole
/// image when a corner lies behind the camera.
#[allow(clippy::too_many_arguments)]
fn projected_box(
    pose: &Isometry3<f64>,
    min: [f64; 3],
    max: [f64; 3],
    f: f64,
    cx: f64,
    cy: f64,
    w: usize,
    h: usize,
) -> ((usize, usize), (usize, usize)) {
    let inverse = pose.inverse();
    let (mut u0, mut u1, mut v0, mut v1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for k in 0..8 {
        let corner = Point3::new(
            if k & 1 == 0 { min[0] } else { max[0] },
            if k & 2 == 0 { min[1] } else { max[1] },
            if k & 4 == 0 { min[2] } else { max[2] },
        );
        let c = inverse * corner;
        if c.z <= 1e-6 {
            return ((0, w), (0, h));
        }
        let (u, v) = (f * c.x / c.z + cx, f * c.y / c.z + cy);
        u0 = u0.min(u);
        u1 = u1.max(u);
        v0 = v0.min(v);
        v1 = v1.max(v);
    }
    let clip = |a: f64, n: usize| a.clamp(0.0, n as f64);
    (
        (clip(u0.floor(), w) as usize, clip(u1.ceil(), w) as usize),
        (clip(v0.floor(), h) as usize, clip(v1.ceil(), h) as usize),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raycast::traverse;
    use pcag_core::map_view::MapView;
    use rand::{Rng, SeedableRng};
    use wire::grid::Voxel;

    const SIDE: usize = 32;

    fn geometry() -> MapGeometry {
        MapGeometry {
            origin: [-0.08, -0.08, -0.02],
            voxel_size: 0.005,
            truncation: 0.02,
            side: SIDE as u32,
            reserved: 0,
            target_min: [-0.03, -0.025, 0.0],
            target_max: [0.035, 0.03, 0.07],
        }
    }

    fn test_params() -> GainParams {
        GainParams {
            ray_width: 40,
            ray_height: 30,
            vertical_fov_rad: 0.8,
            entropy_unit_m: 0.001,
            unobserved_std_m: 0.01,
            free_space_margin: 0.9,
        }
    }

    /// A camera at `eye` looking at `at` (optical frame: z forward, y down).
    fn looking(eye: [f64; 3], at: [f64; 3]) -> Isometry3<f64> {
        let (eye, at) = (Point3::from(eye), Point3::from(at));
        let z = (at - eye).normalize();
        let x = z.cross(&Vector3::z()).normalize();
        let y = z.cross(&x);
        let r = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
        Isometry3::from_parts(eye.coords.into(), r.into())
    }

    /// What `traverse` visits (flat index, in the box) and counts for ray `r`, with the same
    /// passes and the same voxels to break at.
    fn reference(
        rays: &ViewRays,
        r: usize,
        passes: &[bool],
        breaks: &[bool],
    ) -> (Vec<(usize, bool)>, u64) {
        let (layout, target) = rays.grid.expect("prepared");
        let (origin, dir, t0) = rays.rays[r].cast;
        let mut seen = Vec::new();
        let crossed = traverse(
            origin,
            dir,
            t0,
            rays.rays[r].t1,
            SIDE,
            |b| passes[layout.block_index(b)],
            |p| {
                let i = layout.flat_index(p[0], p[1], p[2]);
                seen.push((i, target.contains(p)));
                if breaks[i] {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            },
        );
        (seen, crossed)
    }

    /// What the kept ray `r` visits (flat index, in the box) and counts, with `passes` and
    /// the voxels to break at.
    fn walked(
        rays: &mut ViewRays,
        r: usize,
        passes: &[bool],
        breaks: &[bool],
    ) -> (Vec<(usize, bool)>, u64) {
        let mut seen = Vec::new();
        let crossed = rays.walk(
            r,
            |b| passes[b],
            |i, in_box| {
                seen.push((i, in_box));
                if breaks[i] {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            },
        );
        (seen, crossed)
    }

    /// Maps one after another, each with its own blocks passed and voxels that stop a ray:
    /// the kept rays visit, in order, what `traverse` visits, and count what it counts, as
    /// they learn blocks beyond where an earlier map stopped them and voxels of blocks not
    /// passed before.
    #[test]
    fn kept_rays_visit_and_count_what_traverse_does_map_after_map() {
        let g = geometry();
        let voxels = vec![Voxel::default(); SIDE.pow(3)];
        let map = MapView::new(&g, &voxels).expect("a valid map");
        let layout = map.layout();
        let params = test_params();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let centre = [0.0, 0.0, 0.035];
        let eyes = [
            [0.2, 0.05, 0.25],
            [-0.15, -0.18, 0.12],
            [0.01, 0.02, 0.3],
            // Inside the grid, close to the box.
            [0.05, -0.06, 0.09],
        ];
        let (mut visited, mut learnt, mut rounds_broken) = (0usize, 0usize, 0usize);
        for eye in eyes {
            let pose = looking(eye, centre);
            let mut rays = ViewRays::default();
            rays.prepare(&g, &pose, &params);
            assert!(rays.len() > 50, "{} rays from {eye:?}", rays.len());
            for round in 0..12 {
                // Prepared again for the same pose and geometry: kept, not found again.
                rays.prepare(&g, &pose, &params);
                let p_pass = [0.0, 0.3, 0.6, 0.9][round % 4];
                // Many stopped rays first, so that later maps go beyond where they stopped.
                let p_break = [0.1, 0.02, 0.002, 0.0][round / 3 % 4];
                let passes: Vec<bool> = (0..layout.block_count())
                    .map(|_| rng.random_bool(p_pass))
                    .collect();
                let breaks: Vec<bool> = (0..layout.voxel_count())
                    .map(|_| rng.random_bool(p_break))
                    .collect();
                let before: usize = rays.rays[..rays.len()]
                    .iter()
                    .map(|c| c.entries.len())
                    .sum();
                for r in 0..rays.len() {
                    let (expected, expected_crossed) = reference(&rays, r, &passes, &breaks);
                    let (seen, crossed) = walked(&mut rays, r, &passes, &breaks);
                    assert_eq!(seen, expected, "{eye:?} round {round} ray {r}");
                    assert_eq!(crossed, expected_crossed, "{eye:?} round {round} ray {r}");
                    visited += seen.len();
                    rounds_broken += usize::from(seen.last().is_some_and(|(i, _)| breaks[*i]));
                }
                let after: usize = rays.rays[..rays.len()]
                    .iter()
                    .map(|c| c.entries.len())
                    .sum();
                if round > 0 {
                    learnt += after - before;
                }
            }
        }
        assert!(
            visited > 100_000 && learnt > 1_000 && rounds_broken > 1_000,
            "{visited} visited, {learnt} blocks learnt after the first map, {rounds_broken} rays stopped"
        );
    }

    /// Learnt without a map, a view knows every block and voxel its rays cross, and its walks
    /// on maps are still `traverse`'s.
    #[test]
    fn learnt_rays_know_every_block_and_walk_as_traverse() {
        let g = geometry();
        let layout = g.layout().expect("a valid grid");
        let params = test_params();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut rays = ViewRays::default();
        rays.prepare(&g, &looking([-0.1, 0.2, 0.2], [0.0, 0.0, 0.035]), &params);
        rays.learn();
        let cast = &rays.rays[..rays.len()];
        assert!(cast.len() > 50);
        assert!(cast.iter().all(|c| c.crossed.is_some()));
        assert!(cast
            .iter()
            .all(|c| c.entries.iter().all(|e| e.len != NOT_WALKED)));
        let kept = rays.voxels.len();
        for _ in 0..4 {
            let passes: Vec<bool> = (0..layout.block_count())
                .map(|_| rng.random_bool(0.5))
                .collect();
            let breaks: Vec<bool> = (0..layout.voxel_count())
                .map(|_| rng.random_bool(0.01))
                .collect();
            for r in 0..rays.len() {
                let expected = reference(&rays, r, &passes, &breaks);
                let (seen, crossed) = walked(&mut rays, r, &passes, &breaks);
                assert_eq!((seen, crossed), expected, "ray {r}");
            }
        }
        assert_eq!(rays.voxels.len(), kept, "nothing more to learn");
    }

    #[test]
    fn another_pose_or_geometry_finds_the_rays_again() {
        let mut g = geometry();
        let params = test_params();
        let pose = looking([0.2, 0.05, 0.25], [0.0, 0.0, 0.035]);
        let mut rays = ViewRays::default();
        rays.prepare(&g, &pose, &params);
        let key = rays.key;
        let moved = looking([0.2, 0.05, 0.25 + 1e-12], [0.0, 0.0, 0.035]);
        rays.prepare(&g, &moved, &params);
        assert_ne!(rays.key, key, "a pose a picometre higher");
        g.target_max[2] += 0.01;
        let key = rays.key;
        rays.prepare(&g, &moved, &params);
        assert_ne!(rays.key, key, "a taller box");
        let key = rays.key;
        rays.prepare(&g, &moved, &params);
        assert_eq!(rays.key, key, "the same pose and geometry");
    }
}
