//! The candidates' raycasts of one plan, on the planner's thread and, with `[planner] threads =
//! 2`, on a helper below the stages ([`runtime::helper::with_helper`]), which takes candidates
//! only with core time the stages leave idle (in the pipeline, once the grasper's step is done
//! before the plan) and never holds the plan up.

use crate::gain::{FreeBlocks, GainEvaluator, GainKind, GainParams, ViewGain};
use crate::view_rays::ViewRays;
use core::sync::atomic::AtomicBool;
use nalgebra::Isometry3;
use pcag_core::map_view::MapView;
use std::sync::{Mutex, PoisonError};
use wire::MapGeometry;

/// One thread's scratch: its stamps and the map's block classes as its rays learn them.
#[derive(Debug, Default)]
struct Scratch {
    evaluator: GainEvaluator,
    block_classes: Vec<u8>,
}

/// Each thread's scratch, each candidate's rays (kept from plan to plan: the candidates' poses
/// stay for an episode) and the gains of the last plan.
#[derive(Debug, Default)]
pub struct Raycasts {
    mine: Scratch,
    helper: Option<Scratch>,
    views: Vec<Mutex<ViewRays>>,
    gains: Vec<ViewGain>,
}

impl Raycasts {
    /// Raycasts on `threads` threads (1 or 2; more count as 2).
    pub fn new(threads: usize) -> Self {
        Self {
            helper: (threads > 1).then(Scratch::default),
            ..Self::default()
        }
    }

    /// Finds and learns ([`ViewRays::learn`]) the rays of each of `poses` on a map of
    /// geometry `geometry`, for the casts of the maps to come.
    pub fn learn(&mut self, geometry: &MapGeometry, poses: &[Isometry3<f64>], params: &GainParams) {
        self.views.resize_with(poses.len(), Mutex::default);
        for (pose, view) in poses.iter().zip(&mut self.views) {
            let rays = view.get_mut().unwrap_or_else(PoisonError::into_inner);
            rays.prepare(geometry, pose, params);
            rays.learn();
        }
    }

    /// The raycast of each of `poses` on `map`, in their order. Each is a function of the map
    /// and its pose alone, so the gains are the same bit for bit whichever thread cast them,
    /// and whether their rays were kept from an earlier plan or not.
    pub fn cast(
        &mut self,
        map: &MapView,
        poses: &[Isometry3<f64>],
        params: &GainParams,
        kind: GainKind,
    ) -> &[ViewGain] {
        let mut blocks = FreeBlocks::new(map, params, &mut self.mine.block_classes);
        self.gains.clear();
        self.views.resize_with(poses.len(), Mutex::default);
        let never = AtomicBool::new(false);
        let Some(helper) = self.helper.as_mut() else {
            for (pose, view) in poses.iter().zip(&mut self.views) {
                let rays = view.get_mut().unwrap_or_else(PoisonError::into_inner);
                let gain = self.mine.evaluator.evaluate_view(
                    map,
                    &mut blocks,
                    rays,
                    pose,
                    kind,
                    params,
                    &never,
                );
                self.gains
                    .push(gain.expect("a raycast that is never stopped ends"));
            }
            return &self.gains;
        };
        let helpers = FreeBlocks::new(map, params, &mut helper.block_classes);
        let mut mine = (&mut self.mine.evaluator, blocks);
        let mut theirs = (&mut helper.evaluator, helpers);
        let views = &self.views;
        let gains = runtime::helper::with_helper(
            poses.len(),
            &mut mine,
            &mut theirs,
            |(evaluator, blocks), i, stop| {
                // The other thread may still be on this candidate (this one takes over what
                // the helper has not finished, and never waits for it): then without its kept
                // rays, found again in the evaluator's own.
                match views[i].try_lock() {
                    Ok(mut rays) => evaluator
                        .evaluate_view(map, blocks, &mut rays, &poses[i], kind, params, stop),
                    Err(_) => evaluator.evaluate_until(map, blocks, &poses[i], kind, params, stop),
                }
            },
        );
        self.gains.extend(gains);
        &self.gains
    }
}
