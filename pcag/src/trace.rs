//! What the launcher saw of one episode's plans (`trace-<seed>.json` in the run folder): every
//! view plan (camera position, candidates, chosen view, box entropy) and every grasp plan, by
//! world time. The report draws the camera path and the policy timeline from it.

use serde::{Deserialize, Serialize};
use wire::{GraspPlan, ViewPlan};

/// One view candidate of a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateRecord {
    /// Camera position of the candidate, world, m.
    pub position: [f64; 3],
    /// Its utility (eq. 8).
    pub utility: f64,
}

/// One view plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewRecord {
    /// World time of the plan's frame, s.
    pub world_time_s: f64,
    /// The frame the map ended with.
    pub map_frame_seq: u64,
    /// Views so far (the planner's count).
    pub view_index: u32,
    /// Index of the chosen candidate.
    pub chosen: u32,
    /// Camera position when the frame was taken, world, m.
    pub camera: [f64; 3],
    /// Mean entropy of the target box (nats).
    pub box_entropy: f64,
    /// The candidates.
    pub candidates: Vec<CandidateRecord>,
}

/// One grasp plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspRecord {
    /// World time of the plan's frame, s.
    pub world_time_s: f64,
    /// The frame the map ended with.
    pub map_frame_seq: u64,
    /// A collision-free grasp was found.
    pub found: bool,
    /// Its probability (0 without one).
    pub probability: f64,
    /// Grasp frame origin, world, m.
    pub position: [f64; 3],
    /// Closing direction (grasp frame y axis), world.
    pub closing: [f64; 3],
    /// Planned width, m.
    pub width: f64,
}

/// The plans of one episode, in the order they arrived.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeTrace {
    /// Seed of the episode.
    pub seed: u64,
    /// View plans.
    pub views: Vec<ViewRecord>,
    /// Grasp plans.
    pub grasps: Vec<GraspRecord>,
}

impl EpisodeTrace {
    /// An empty trace for `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            ..Self::default()
        }
    }

    /// Records a view plan (a repeated frame is recorded once).
    pub fn record_view(&mut self, v: &ViewPlan) {
        if self
            .views
            .last()
            .is_some_and(|last| last.map_frame_seq >= v.map_frame_seq)
        {
            return;
        }
        let n = (v.candidate_count as usize).min(v.candidates.len());
        self.views.push(ViewRecord {
            world_time_s: v.header.world_time_ns as f64 * 1e-9,
            map_frame_seq: v.map_frame_seq,
            view_index: v.view_index,
            chosen: v.chosen,
            camera: v.camera_pose.position,
            box_entropy: v.box_entropy,
            candidates: v.candidates[..n]
                .iter()
                .map(|c| CandidateRecord {
                    position: c.pose.position,
                    utility: c.utility,
                })
                .collect(),
        });
    }

    /// Records a grasp plan (a repeated frame is recorded once).
    pub fn record_grasp(&mut self, g: &GraspPlan) {
        if self
            .grasps
            .last()
            .is_some_and(|last| last.map_frame_seq >= g.map_frame_seq)
        {
            return;
        }
        let closing = if g.found != 0 && g.pose.is_rigid() {
            (g.pose.to_isometry().rotation * nalgebra::Vector3::y()).into()
        } else {
            [0.0; 3]
        };
        self.grasps.push(GraspRecord {
            world_time_s: g.header.world_time_ns as f64 * 1e-9,
            map_frame_seq: g.map_frame_seq,
            found: g.found != 0,
            probability: if g.found != 0 { g.probability } else { 0.0 },
            position: g.pose.position,
            closing,
            width: g.width,
        });
    }
}
