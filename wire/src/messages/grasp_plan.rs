use super::{Header, RejectKind, Rejections, ZeroValid};
use crate::Pose;
use iceoryx2::prelude::ZeroCopySend;

/// The best grasp found in one map, published by the grasper once per map.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pcag.GraspPlan.v2")]
#[repr(C)]
pub struct GraspPlan {
    /// Episode; `seq` = the map's frame sequence; world time of that frame.
    pub header: Header,
    /// Sequence of the newest frame in the map this plan was computed from.
    pub map_frame_seq: u64,
    /// 1 when `pose` holds a collision-free grasp, else 0.
    pub found: u32,
    /// Collision-free grasps skipped because the arm cannot take the hand through their
    /// pre-grasp, grasp and lift poses from its joints at the map's newest frame.
    pub unreachable: u32,
    /// Hand pose (grasp frame: z approach, y closing, origin between the pads) in the world.
    pub pose: Pose,
    /// Distance between the two contacts, metres.
    pub width: f64,
    /// Success probability P = P₁·P₂ of the best grasp (0 when none).
    pub probability: f64,
    /// Surface points extracted from the map inside the target box.
    pub surface_points: u32,
    /// Antipodal pairs formed.
    pub pairs: u32,
    /// Pairs passing the probability threshold (eq. 20).
    pub passing: u32,
    /// 1 when a passing pair had a collision-free pose whose predicted finger contacts pass
    /// (the first such pair is taken), else 0.
    pub collision_free: u32,
    /// The grasper's counters for this episode.
    pub rejections: Rejections,
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for GraspPlan {}

impl GraspPlan {
    /// Checks what a plan carries: a probability in [0, 1] and, for a found grasp, a finite,
    /// non-negative width (`NonFiniteCommand`) and a rigid pose (`NonFinitePose`). Episode and
    /// sequence are the receiver's to check.
    pub fn check(&self) -> Result<(), RejectKind> {
        if !(0.0..=1.0).contains(&self.probability) {
            return Err(RejectKind::NonFiniteCommand);
        }
        if self.found != 0 {
            if !self.width.is_finite() || self.width < 0.0 {
                return Err(RejectKind::NonFiniteCommand);
            }
            if !self.pose.is_rigid() {
                return Err(RejectKind::NonFinitePose);
            }
        }
        Ok(())
    }
}
