//! Information gain of a view candidate (paper §V, eq. 7) by raycasting the map.
//!
//! Rays come from a virtual pinhole image of `ray_width × ray_height` pixels with the camera's
//! field of view; only pixels inside the projected target box are cast, and only rays that hit
//! the box. Each ray is traversed voxel by voxel from where it enters the grid to where it
//! leaves the target box.
//!
//! Which voxels a ray sees (the *visible set*, each voxel counted once per view):
//! - an observed voxel with μ̂ ≤ 0 is a surface crossing: it is seen and the ray stops there;
//! - an observed voxel with μ̂ ≥ `free_space_margin`·trunc is free space: the ray passes and it
//!   is not counted (rounding puts free space just below +trunc, so the paper's |μ̂| < trunc
//!   needs a margin);
//! - an unobserved voxel in the target box is seen and ends the ray (**ours**): what lies behind
//!   unknown space cannot be assumed visible, and letting rays pass would add a whole column of
//!   never-observable object interior to the set of every ray that meets an unknown patch, so
//!   that the average would no longer tell a mostly known view from a mostly unknown one;
//!   unobserved voxels outside the box are passed (the ray has not reached the target yet);
//! - other observed voxels (near a surface) are seen if they lie in the target box.
//!
//! Entropy of a voxel (eq. 7): H = ½ ln(2πe(σ² + ε)) with ε = 1/(2πe), i.e. ½ ln(2πe σ² + 1),
//! σ² = 1/W in `entropy_unit_m`² (with metres, every σ² is tiny and H is linear in it). An
//! unobserved voxel has the prior variance `unobserved_std_m`² (**ours**: the paper does not say
//! how unknown space counts; with a prior as wide as the truncation band it attracts views).

use crate::view_rays::ViewRays;
use core::ops::ControlFlow;
use core::sync::atomic::{AtomicBool, Ordering};
use nalgebra::Isometry3;
use pcag_core::map_view::{MapView, VoxelRange};
use wire::grid::{GridLayout, Voxel, BLOCK_SIDE, BLOCK_VOXELS};

/// How a candidate's gain is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GainKind {
    /// Mean entropy of the visible set (the paper's eq. 7).
    AverageEntropy,
    /// Sum of the entropies of the visible set (ablation).
    SummedEntropy,
    /// Unobserved voxels in the box behind the first surface a ray meets (Breyer et al.'s
    /// rear-side count, ablation).
    RearSide,
}

/// Parameters of the gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainParams {
    /// Rays per image row.
    pub ray_width: usize,
    /// Ray rows.
    pub ray_height: usize,
    /// Vertical field of view of the ray image, rad.
    pub vertical_fov_rad: f64,
    /// Length unit of σ in the entropy, m.
    pub entropy_unit_m: f64,
    /// Prior standard deviation of an unobserved voxel, m.
    pub unobserved_std_m: f64,
    /// Observed voxels with μ̂ at or above this fraction of the truncation are free space.
    pub free_space_margin: f64,
}

/// What one candidate's raycast found.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ViewGain {
    /// The gain (meaning set by [`GainKind`]).
    pub gain: f64,
    /// Voxels in the visible set (or rear-side voxels for [`GainKind::RearSide`]).
    pub voxels: u32,
    /// Rays cast (those hitting the target box).
    pub rays: u32,
    /// Voxel steps taken.
    pub steps: u64,
}

/// Evaluates candidates against a map; holds the per-view scratch so that evaluation does not
/// allocate once warm.
#[derive(Debug, Default)]
pub struct GainEvaluator {
    /// Per-voxel stamp of the view that last counted it (dedup of the visible set).
    stamps: Vec<u32>,
    view: u32,
    /// The classes of [`FreeBlocks`] for [`GainEvaluator::evaluate`].
    block_classes: Vec<u8>,
    /// The rays of the last view evaluated without rays of its own.
    rays: ViewRays,
}

/// A voxel's entropy in nats, with `unit2` the squared length unit.
#[inline]
fn entropy(variance_m2: f64, unit2: f64) -> f64 {
    0.5 * (2.0 * core::f64::consts::PI * core::f64::consts::E * variance_m2 / unit2).ln_1p()
}

/// The entropy rule of the visible set for one voxel: `None` for free space, the prior entropy
/// for an unobserved voxel, H(1/W) otherwise.
#[derive(Debug, Clone, Copy)]
pub(crate) struct VoxelEntropy {
    free_mu: f32,
    unit2: f64,
    prior: f64,
}

impl VoxelEntropy {
    /// The rule for a map of truncation `truncation`.
    pub(crate) fn new(params: &GainParams, truncation: f64) -> Self {
        let unit2 = params.entropy_unit_m * params.entropy_unit_m;
        Self {
            free_mu: (params.free_space_margin * truncation) as f32,
            unit2,
            prior: entropy(params.unobserved_std_m.powi(2), unit2),
        }
    }

    /// The voxel's entropy, or `None` if it is free space.
    #[inline]
    pub(crate) fn of(&self, voxel: &Voxel) -> Option<f64> {
        if !voxel.is_observed() {
            Some(self.prior)
        } else if voxel.mu < self.free_mu {
            Some(entropy(1.0 / voxel.weight as f64, self.unit2))
        } else {
            None
        }
    }
}

/// Which blocks of one map a ray passes without effect: every voxel in the target box observed
/// free space (μ̂ at or above the free-space margin) and no voxel outside it a surface crossing
/// (observed, μ̂ ≤ 0). Such a voxel is neither counted nor stops a ray, for every kind of gain,
/// so the raycast need not read it. Most of a ray's steps lie on its way to the target, and
/// reading those voxels from the 8 MB map was most of the planner's time. A block the map's
/// producer found at the truncation throughout passes; any other block is classified the first
/// time a ray enters it, and the classes are kept for every view of the plan. Borrows the
/// map's voxels, so it cannot outlive them.
pub struct FreeBlocks<'m> {
    voxels: &'m [Voxel],
    layout: GridLayout,
    target: VoxelRange,
    free_mu: f32,
    /// Per block: 0 not classified yet, 1 passed without effect, 2 not.
    class: &'m mut Vec<u8>,
}

impl<'m> FreeBlocks<'m> {
    /// The blocks of `map` that its producer found at the truncation throughout
    /// ([`MapView::truncated_block`]) classified as passed without effect (observed, μ̂ above
    /// both the free-space margin and 0), the others not classified yet; `scratch` holds the
    /// classes (reused between plans).
    pub fn new(map: &MapView<'m>, params: &GainParams, scratch: &'m mut Vec<u8>) -> Self {
        let truncation = map.geometry().truncation;
        let free_mu = VoxelEntropy::new(params, truncation).free_mu;
        let passes_at_truncation = truncation as f32 >= free_mu && truncation > 0.0;
        scratch.clear();
        scratch.extend(
            (0..map.layout().block_count())
                .map(|b| u8::from(passes_at_truncation && map.truncated_block(b) == Some(true))),
        );
        Self {
            voxels: map.voxels(),
            layout: map.layout(),
            target: map.target_range(),
            free_mu,
            class: scratch,
        }
    }

    /// How many blocks were classified so far: (passed without effect, not).
    pub fn classified(&self) -> (usize, usize) {
        let count = |c: u8| self.class.iter().filter(|x| **x == c).count();
        (count(1), count(2))
    }

    /// Whether a ray passes block `block` without effect.
    #[inline]
    fn passes(&mut self, block: usize) -> bool {
        match self.class[block] {
            1 => true,
            2 => false,
            _ => {
                let passes = self.classify(block);
                self.class[block] = if passes { 1 } else { 2 };
                passes
            }
        }
    }

    fn classify(&self, block: usize) -> bool {
        let voxels = &self.voxels[block * BLOCK_VOXELS..(block + 1) * BLOCK_VOXELS];
        let (x, y, z) = self.layout.coords(block * BLOCK_VOXELS);
        let base = [x, y, z];
        let near_target =
            (0..3).all(|a| base[a] < self.target.hi[a] && base[a] + BLOCK_SIDE > self.target.lo[a]);
        voxels.iter().enumerate().all(|(i, v)| {
            let inner = [
                i % BLOCK_SIDE,
                i / BLOCK_SIDE % BLOCK_SIDE,
                i / (BLOCK_SIDE * BLOCK_SIDE),
            ];
            let in_box = near_target
                && self
                    .target
                    .contains(core::array::from_fn(|a| base[a] + inner[a]));
            if in_box {
                v.is_observed() && v.mu >= self.free_mu
            } else {
                !(v.is_observed() && v.mu <= 0.0)
            }
        })
    }
}

impl GainEvaluator {
    /// Starts a new view: stamps of earlier views no longer count.
    fn next_view(&mut self, voxel_count: usize) {
        if self.stamps.len() != voxel_count || self.view == u32::MAX {
            self.stamps.clear();
            self.stamps.resize(voxel_count, 0);
            self.view = 0;
        }
        self.view += 1;
    }

    /// The gain of a camera at `pose` (optical frame: z forward, x right, y down).
    pub fn evaluate(
        &mut self,
        map: &MapView,
        pose: &Isometry3<f64>,
        kind: GainKind,
        params: &GainParams,
    ) -> ViewGain {
        let mut scratch = core::mem::take(&mut self.block_classes);
        let mut blocks = FreeBlocks::new(map, params, &mut scratch);
        let gain = self.evaluate_with(map, &mut blocks, pose, kind, params);
        self.block_classes = scratch;
        gain
    }

    /// [`GainEvaluator::evaluate`] with the free blocks of `map` learnt by earlier views of it
    /// (the same gain bit for bit: a free voxel changes nothing).
    pub fn evaluate_with(
        &mut self,
        map: &MapView,
        blocks: &mut FreeBlocks,
        pose: &Isometry3<f64>,
        kind: GainKind,
        params: &GainParams,
    ) -> ViewGain {
        let never = AtomicBool::new(false);
        let gain = self.evaluate_until(map, blocks, pose, kind, params, &never);
        gain.expect("a raycast that is never stopped ends")
    }

    /// [`GainEvaluator::evaluate_with`], `None` once `stop` is found set before a ray (a
    /// helper that another thread no longer needs).
    pub fn evaluate_until(
        &mut self,
        map: &MapView,
        blocks: &mut FreeBlocks,
        pose: &Isometry3<f64>,
        kind: GainKind,
        params: &GainParams,
        stop: &AtomicBool,
    ) -> Option<ViewGain> {
        let mut rays = core::mem::take(&mut self.rays);
        let gain = self.evaluate_view(map, blocks, &mut rays, pose, kind, params, stop);
        self.rays = rays;
        gain
    }

    /// [`GainEvaluator::evaluate_until`] with the rays of `pose` kept in `rays` (from an
    /// earlier map of the same geometry, if `rays` holds that pose's; found again otherwise):
    /// the same gain bit for bit.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate_view(
        &mut self,
        map: &MapView,
        blocks: &mut FreeBlocks,
        rays: &mut ViewRays,
        pose: &Isometry3<f64>,
        kind: GainKind,
        params: &GainParams,
        stop: &AtomicBool,
    ) -> Option<ViewGain> {
        assert!(
            core::ptr::eq(blocks.voxels, map.voxels()),
            "the free blocks of another map"
        );
        let layout = map.layout();
        self.next_view(layout.voxel_count());
        let view = self.view;
        let g = map.geometry();
        let rule = VoxelEntropy::new(params, g.truncation);
        rays.prepare(map.geometry(), pose, params);
        let mut out = ViewGain::default();
        let mut sum = 0.0;
        let voxels = map.voxels();
        for r in 0..rays.len() {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            out.rays += 1;
            let mut behind = false;
            let passes = |b: usize| blocks.passes(b);
            out.steps += rays.walk(r, passes, |i, in_box| {
                let voxel: &Voxel = &voxels[i];
                let observed = voxel.is_observed();
                let surface = observed && voxel.mu <= 0.0;
                match kind {
                    GainKind::AverageEntropy | GainKind::SummedEntropy => {
                        if in_box && self.stamps[i] != view {
                            if let Some(h) = rule.of(voxel) {
                                self.stamps[i] = view;
                                out.voxels += 1;
                                sum += h;
                            }
                        }
                        if surface || (in_box && !observed) {
                            return ControlFlow::Break(());
                        }
                    }
                    GainKind::RearSide => {
                        if surface {
                            behind = true;
                        } else if behind && !observed && in_box && self.stamps[i] != view {
                            self.stamps[i] = view;
                            out.voxels += 1;
                        }
                    }
                }
                ControlFlow::Continue(())
            });
        }
        out.gain = match kind {
            GainKind::AverageEntropy if out.voxels > 0 => sum / out.voxels as f64,
            GainKind::AverageEntropy => 0.0,
            GainKind::SummedEntropy => sum,
            GainKind::RearSide => out.voxels as f64,
        };
        Some(out)
    }
}
