//! A scripted grasp: pre-grasp, linear approach, close, squeeze, lift, hold; the same motion
//! the controller commands in an episode, run directly on a [`GraspWorld`] for tests,
//! benchmarks and replays.

use super::engine::{GraspWorld, Gripper};
use super::judge::{Judge, Verdict};
use crate::scene::{Scene, SceneObject};
use config::PhysicsConfig;
use nalgebra::{Isometry3, Translation3, Vector3};
use pcag_core::hand::grasp_frame;

/// A grasp to execute.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspAttempt {
    /// Grasp frame (z approach, y closing, origin between the pads) at closing, world.
    pub pose: Isometry3<f64>,
    /// Opening before closing, m.
    pub opening: f64,
}

impl GraspAttempt {
    /// A top-down grasp of `o`, fully open, closing along the object's own x axis (the narrow
    /// side of the clutter boxes), `depth` below its top, shifted by `offset` (world).
    pub fn top_down(o: &SceneObject, offset: Vector3<f64>, depth: f64) -> Self {
        let c = o.pose.translation.vector;
        let top = c.z + o.shape.half_height();
        let at = Vector3::new(c.x, c.y, top - depth) + offset;
        Self {
            pose: grasp_frame(&at, &-Vector3::z(), &(o.pose.rotation * Vector3::x())),
            opening: pcag_core::hand::MAX_OPENING,
        }
    }
}

/// How the hand moves through a grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialMotion {
    /// Pre-grasp distance back along the approach, m (paper: 0.06).
    pub pre_grasp_m: f64,
    /// Approach speed, m/s.
    pub approach_speed_m_s: f64,
    /// Time squeezing before the lift, s.
    pub settle_s: f64,
    /// Lift height, m (paper: 0.1).
    pub lift_m: f64,
    /// Lift speed, m/s.
    pub lift_speed_m_s: f64,
    /// Time held at the top before the verdict, s.
    pub hold_s: f64,
}

impl Default for TrialMotion {
    fn default() -> Self {
        Self {
            pre_grasp_m: pcag_core::hand::PRE_GRASP_M,
            approach_speed_m_s: 0.05,
            settle_s: 0.25,
            lift_m: pcag_core::hand::LIFT_M,
            lift_speed_m_s: 0.05,
            hold_s: 0.5,
        }
    }
}

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspReport {
    /// The verdict.
    pub verdict: Verdict,
    /// Physics steps run.
    pub steps: u64,
    /// Opening when the fingers stopped (0 if they never closed), m.
    pub closed_opening: f64,
}

/// Longest the fingers may take to close, s.
const CLOSE_TIMEOUT_S: f64 = 2.0;

/// Runs `attempt` on `scene` (target = `scene.target`) with physics `cfg`.
pub fn run_grasp(
    scene: &Scene,
    attempt: &GraspAttempt,
    cfg: &PhysicsConfig,
    motion: &TrialMotion,
) -> GraspReport {
    let approach = attempt.pose.rotation * Vector3::z();
    let pre = Translation3::from(-approach * motion.pre_grasp_m) * attempt.pose;
    let mut w = GraspWorld::new(scene, cfg, pre, attempt.opening);
    let mut judge = Judge::new(scene.target);
    let report = |w: &GraspWorld, verdict: Verdict, closed_opening: f64| GraspReport {
        verdict,
        steps: (w.time() / w.dt()).round() as u64,
        closed_opening,
    };
    if let Some(v) = judge.approach(&w) {
        return report(&w, v, 0.0);
    }
    let dt = w.dt();
    let approach_steps = (motion.pre_grasp_m / (motion.approach_speed_m_s * dt)).ceil() as usize;
    for k in 1..=approach_steps {
        let s = motion.pre_grasp_m * k as f64 / approach_steps as f64;
        w.step(Translation3::from(approach * s) * pre);
        if let Some(v) = judge.approach(&w) {
            return report(&w, v, 0.0);
        }
    }
    w.close(cfg.finger_force_n);
    let close_start = w.time();
    while w.gripper() == Gripper::Closing && w.time() - close_start < CLOSE_TIMEOUT_S {
        w.step(attempt.pose);
    }
    let closed_opening = w.opening();
    for _ in 0..(motion.settle_s / dt).ceil() as usize {
        w.step(attempt.pose);
    }
    if let Some(v) = judge.closed(&w) {
        return report(&w, v, closed_opening);
    }
    let lift_steps = (motion.lift_m / (motion.lift_speed_m_s * dt)).ceil() as usize;
    for k in 1..=lift_steps {
        let h = motion.lift_m * k as f64 / lift_steps as f64;
        w.step(Translation3::new(0.0, 0.0, h) * attempt.pose);
    }
    let top = Translation3::new(0.0, 0.0, motion.lift_m) * attempt.pose;
    for _ in 0..(motion.hold_s / dt).ceil() as usize {
        w.step(top);
    }
    let verdict = judge.lifted(&w, cfg);
    report(&w, verdict, closed_opening)
}
