use super::{Header, RejectKind, Rejections, ZeroValid};
use crate::Pose;
use iceoryx2::prelude::ZeroCopySend;

/// Largest number of view candidates a plan can carry.
pub const MAX_VIEW_CANDIDATES: usize = 64;

/// One view candidate with its score.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct ViewCandidate {
    /// Camera-to-world pose of the candidate (optical frame, looking at the target centre).
    pub pose: Pose,
    /// Information gain (meaning set by the planner's policy).
    pub gain: f64,
    /// Motion cost (central angle from the current camera position, rad).
    pub cost: f64,
    /// Utility (eq. 8); the chosen view has the largest.
    pub utility: f64,
}

/// The next-best view and the score of every candidate, published by the planner once per map.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("pcag.ViewPlan.v4")]
#[repr(C)]
pub struct ViewPlan {
    /// Episode; `seq` = the map's frame sequence; world time of that frame.
    pub header: Header,
    /// Sequence of the newest frame in the map this plan was computed from.
    pub map_frame_seq: u64,
    /// Views (policy updates) so far in this episode.
    pub view_index: u32,
    /// Number of valid entries in `candidates`.
    pub candidate_count: u32,
    /// Index of the chosen candidate.
    pub chosen: u32,
    /// The planner's policy (see the planner crate), as u32.
    pub policy: u32,
    /// Target box centre the views look at, world, metres.
    pub look_at: [f64; 3],
    /// View sphere radius, metres.
    pub radius: f64,
    /// Camera pose of the map's newest frame: where the camera was when it took the frame
    /// this plan was computed from (the motion costs start there).
    pub camera_pose: Pose,
    /// Mean entropy of the target box's voxels that are not free space (nats): how uncertain
    /// the box still is; falls as the episode explores.
    pub box_entropy: f64,
    /// Rays cast for this plan, over all candidates.
    pub rays: u32,
    /// Voxels counted by the gains, over all candidates.
    pub voxels: u32,
    /// Candidates the arm cannot reach from its joints at the map's newest frame (never
    /// chosen by the gain policies while another is reachable).
    pub unreachable: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// The planner's counters for this episode.
    pub rejections: Rejections,
    /// The integrator's counters, as carried by the map this plan was computed from.
    pub map_rejections: Rejections,
    /// Candidates; the first `candidate_count` are valid.
    pub candidates: [ViewCandidate; MAX_VIEW_CANDIDATES],
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for ViewPlan {}

impl ViewPlan {
    /// The chosen candidate, if the indices are consistent.
    pub fn chosen_view(&self) -> Option<&ViewCandidate> {
        let n = (self.candidate_count as usize).min(MAX_VIEW_CANDIDATES);
        self.candidates[..n].get(self.chosen as usize)
    }

    /// Checks what a plan carries: consistent counts and indices (`BadCount`), a rigid chosen
    /// pose and a finite view sphere (`NonFinitePose`). Episode and sequence are
    /// the receiver's to check.
    pub fn check(&self) -> Result<(), RejectKind> {
        if self.candidate_count as usize > MAX_VIEW_CANDIDATES {
            return Err(RejectKind::BadCount);
        }
        let Some(chosen) = self.chosen_view() else {
            return Err(RejectKind::BadCount);
        };
        if !chosen.pose.is_rigid()
            || !self.look_at.iter().all(|v| v.is_finite())
            || !self.radius.is_finite()
        {
            return Err(RejectKind::NonFinitePose);
        }
        Ok(())
    }
}
