//! The candidates' raycasts of one plan, on the planner's thread and, with `[planner] threads =
//! 2`, on a helper below the stages ([`runtime::helper::with_helper`]), which takes candidates
//! only with core time the stages leave idle (in the pipeline, once the grasper's step is done
//! before the plan) and never holds the plan up.

use crate::gain::{FreeBlocks, GainEvaluator, GainKind, GainParams, ViewGain};
use nalgebra::Isometry3;
use pcag_core::map_view::MapView;

/// One thread's scratch: its stamps and the map's block classes as its rays learn them.
#[derive(Debug, Default)]
struct Scratch {
    evaluator: GainEvaluator,
    block_classes: Vec<u8>,
}

/// Each thread's scratch and the gains of the last plan, reused between plans.
#[derive(Debug, Default)]
pub struct Raycasts {
    mine: Scratch,
    helper: Option<Scratch>,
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

    /// The raycast of each of `poses` on `map`, in their order. Each is a function of the map
    /// and its pose alone, so the gains are the same bit for bit whichever thread cast them.
    pub fn cast(
        &mut self,
        map: &MapView,
        poses: &[Isometry3<f64>],
        params: &GainParams,
        kind: GainKind,
    ) -> &[ViewGain] {
        let mut blocks = FreeBlocks::new(map, params, &mut self.mine.block_classes);
        self.gains.clear();
        let Some(helper) = self.helper.as_mut() else {
            for pose in poses {
                let gain = self
                    .mine
                    .evaluator
                    .evaluate_with(map, &mut blocks, pose, kind, params);
                self.gains.push(gain);
            }
            return &self.gains;
        };
        let helpers = FreeBlocks::new(map, params, &mut helper.block_classes);
        let mut mine = (&mut self.mine.evaluator, blocks);
        let mut theirs = (&mut helper.evaluator, helpers);
        let gains = runtime::helper::with_helper(
            poses.len(),
            &mut mine,
            &mut theirs,
            |(evaluator, blocks), i, stop| {
                evaluator.evaluate_until(map, blocks, &poses[i], kind, params, stop)
            },
        );
        self.gains.extend(gains);
        &self.gains
    }
}
