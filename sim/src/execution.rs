//! Grasp execution in an episode: the physics follows the arm once the controller leaves
//! exploration, and the [`Judge`] decides the outcome from what happens.
//!
//! The controller drives everything with its own commands: the hand pose comes from the arm
//! (which integrates the controller's twists), the fingers from its gripper commands. The
//! physics world is built when the first execution phase (pre-grasp) or gripper close arrives;
//! until then the hand is far from the objects (the camera stays outside the view sphere) and
//! nothing moves on the table.

use crate::physics::{GraspWorld, Gripper, Judge, Verdict};
use crate::scene::Scene;
use nalgebra::Isometry3;
use shm_types::config::PhysicsConfig;
use shm_types::{ControllerPhase, ExecutedGrasp, Pose};

/// What the sim knows about the gripper commands of this tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GripperInput {
    /// The opening the controller last commanded, m.
    pub opening: f64,
    /// A close command arrived with this force per finger, N.
    pub close: Option<f64>,
}

/// One episode's grasp execution.
pub struct Execution {
    cfg: PhysicsConfig,
    physics: Option<(GraspWorld, Judge)>,
    /// Physics time already simulated, counted from the world time it started at, s.
    started_at_s: f64,
    closed_judged: bool,
    /// The executed grasp (filled at closing).
    pub grasp: ExecutedGrasp,
}

impl Execution {
    /// Nothing executed yet.
    pub fn new(cfg: &PhysicsConfig) -> Self {
        Self {
            cfg: cfg.clone(),
            physics: None,
            started_at_s: 0.0,
            closed_judged: false,
            grasp: ExecutedGrasp::default(),
        }
    }

    /// The fingers' opening once the physics follows the hand, m.
    pub fn opening(&self) -> Option<f64> {
        self.physics.as_ref().map(|(w, _)| w.opening())
    }

    /// Advances the physics to `world_time_s` with the hand at `hand_pose` and applies the
    /// controller's phase and gripper commands; returns the verdict once the grasp is decided.
    pub fn tick(
        &mut self,
        scene: &Scene,
        phase: ControllerPhase,
        hand_pose: Isometry3<f64>,
        gripper: GripperInput,
        world_time_s: f64,
    ) -> Option<Verdict> {
        use ControllerPhase::*;
        let executing = matches!(phase, PreGrasp | Approach | Close | Lift | Executed);
        if self.physics.is_none() && (executing || gripper.close.is_some()) {
            let w = GraspWorld::new(scene, &self.cfg, hand_pose, gripper.opening);
            self.physics = Some((w, Judge::new(scene.target)));
            self.started_at_s = world_time_s;
        }
        let (w, judge) = self.physics.as_mut()?;
        if let Some(force) = gripper.close {
            if matches!(w.gripper(), Gripper::Open(_)) {
                self.grasp = ExecutedGrasp {
                    executed: 1,
                    hand_pose: Pose::from_isometry(&hand_pose),
                    opening: w.opening(),
                    force,
                    ..ExecutedGrasp::default()
                };
                w.close(force);
            }
        } else if let Gripper::Open(o) = w.gripper() {
            if (o - gripper.opening).abs() > 1e-6 {
                w.open(gripper.opening);
            }
        }
        while self.started_at_s + w.time() + w.dt() <= world_time_s + 1e-9 {
            w.step(hand_pose);
        }
        match phase {
            PreGrasp | Approach if self.grasp.executed == 0 => judge.approach(w),
            Lift | Executed if !self.closed_judged => {
                self.closed_judged = true;
                judge.closed(w)
            }
            _ => None,
        }
        .or_else(|| (phase == Executed).then(|| judge.lifted(w, &self.cfg)))
    }
}
