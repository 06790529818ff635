//! Grasp execution in an episode: the physics follows the arm once the controller leaves
//! exploration, and the [`Judge`] decides the outcome from what happens.
//!
//! The controller drives everything with its own commands: the hand pose comes from the arm
//! (which integrates the controller's twists), the fingers from its gripper commands. The
//! physics world is built when the first execution phase (pre-grasp) or gripper close arrives;
//! until then the hand is far from the objects (the camera stays outside the view sphere) and
//! nothing moves on the table.

use crate::physics::{Body, GraspWorld, Gripper, HandContact, Judge, Verdict};
use crate::scene::Scene;
use config::PhysicsConfig;
use nalgebra::Isometry3;
use wire::{ApproachContact, ControllerPhase, ExecutedGrasp, Pose};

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
    /// The hand's first contact before closing, when it collided.
    pub contact: ApproachContact,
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
            contact: ApproachContact::default(),
        }
    }

    /// The objects' poses once the physics runs (the camera sees them move), in scene order.
    pub fn object_poses(&self) -> Option<Vec<Isometry3<f64>>> {
        self.physics
            .as_ref()
            .map(|(w, _)| (0..w.object_count()).map(|i| w.object_pose(i)).collect())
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
        if self.physics.is_none() && (phase.is_execution() || gripper.close.is_some()) {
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
            PreGrasp | Approach if self.grasp.executed == 0 => {
                let verdict = judge.approach(w);
                if let Some(c) = verdict.and_then(|v| v.contact) {
                    self.contact = record_contact(&c, phase);
                }
                verdict
            }
            Lift | Executed if !self.closed_judged => {
                self.closed_judged = true;
                judge.closed(w)
            }
            _ => None,
        }
        .or_else(|| (phase == Executed).then(|| judge.lifted(w, &self.cfg)))
    }
}

/// The wire record of a contact before closing.
fn record_contact(c: &HandContact, phase: ControllerPhase) -> ApproachContact {
    ApproachContact {
        touched: 1,
        part: c.part as u32,
        object: match c.body {
            Body::Object(i) => i as i32,
            Body::Table | Body::Hand => -1,
        },
        phase: phase as u32,
        point: c.point.coords.into(),
        depth: c.depth,
        hand_pose: Pose::from_isometry(&c.hand_pose),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::GraspAttempt;
    use crate::scene::{SceneObject, Shape};
    use nalgebra::{Translation3, Vector3};
    use wire::{Outcome, OutcomeReason};

    /// The controller's sequence at 500 Hz on `ex`: pre-grasp, approach, close, lift,
    /// executed.
    fn run_with(
        ex: &mut Execution,
        scene: &Scene,
        attempt: &GraspAttempt,
    ) -> (Option<Verdict>, ExecutedGrasp) {
        let dt = 0.002;
        let approach = attempt.pose.rotation * Vector3::z();
        let mut t = 0.0;
        let mut tick = |phase, pose, close: Option<f64>, t: &mut f64| {
            *t += dt;
            let input = GripperInput {
                opening: 0.08,
                close,
            };
            ex.tick(scene, phase, pose, input, *t)
        };
        for k in 0..=600 {
            let back = 0.06 * (1.0 - k as f64 / 600.0);
            let pose = Translation3::from(-approach * back) * attempt.pose;
            let phase = if k == 0 {
                ControllerPhase::PreGrasp
            } else {
                ControllerPhase::Approach
            };
            if let Some(v) = tick(phase, pose, None, &mut t) {
                return (Some(v), ex.grasp);
            }
        }
        tick(ControllerPhase::Close, attempt.pose, Some(20.0), &mut t);
        for _ in 0..500 {
            tick(ControllerPhase::Close, attempt.pose, None, &mut t);
        }
        for k in 0..=1000 {
            let pose = Translation3::new(0.0, 0.0, 0.1 * k as f64 / 1000.0) * attempt.pose;
            if let Some(v) = tick(ControllerPhase::Lift, pose, None, &mut t) {
                return (Some(v), ex.grasp);
            }
        }
        let top = Translation3::new(0.0, 0.0, 0.1) * attempt.pose;
        (tick(ControllerPhase::Executed, top, None, &mut t), ex.grasp)
    }

    #[test]
    fn the_physics_follows_the_controllers_phases_to_a_held_grasp() {
        let shape = Shape::Box {
            half: Vector3::new(0.025, 0.04, 0.05),
        };
        let o = SceneObject {
            shape,
            pose: Isometry3::translation(0.05, -0.02, 0.05),
            mass: 0.3,
            friction: 0.5,
            surface_noise: 0.0,
            shiny: None,
        };
        let scene = Scene {
            objects: vec![o.clone()],
            target: 0,
        };
        let attempt = GraspAttempt::top_down(&o, Vector3::zeros(), 0.03);
        let mut ex = Execution::new(&PhysicsConfig::default());
        assert_eq!(ex.object_poses(), None, "no physics before the execution");
        let (v, grasp) = run_with(&mut ex, &scene, &attempt);
        let v = v.expect("decided at Executed");
        // The camera would now see the box where the physics carried it: 10 cm up.
        let lifted = ex.object_poses().expect("physics running")[0];
        let rise = lifted.translation.z - o.pose.translation.z;
        assert!((rise - 0.1).abs() < 0.01, "rise {rise}");
        assert_eq!(
            (v.outcome, v.reason),
            (Outcome::Success, OutcomeReason::Held)
        );
        assert_eq!(grasp.executed, 1);
        assert!((grasp.opening - 0.08).abs() < 1e-6 && grasp.force == 20.0);
        let p = Pose::from_isometry(&attempt.pose).position;
        assert!((0..3).all(|i| (grasp.hand_pose.position[i] - p[i]).abs() < 1e-9));
        // Too deep: the palm meets the box's top on the approach, and the sim says so at once.
        let deep = GraspAttempt::top_down(&o, Vector3::zeros(), 0.06);
        let mut ex = Execution::new(&PhysicsConfig::default());
        let (v, grasp) = run_with(&mut ex, &scene, &deep);
        let v = v.expect("decided on the approach");
        assert_eq!(v.reason, OutcomeReason::CollisionOnApproach);
        assert_eq!(grasp.executed, 0);
        // The record names the palm, the box and the approach, at the box's top face.
        let c = ex.contact;
        assert_eq!((c.touched, c.object), (1, 0));
        assert_eq!(c.part, wire::HandPart::Palm as u32);
        assert_eq!(c.phase, ControllerPhase::Approach as u32);
        let top = o.pose.translation.z + 0.05;
        assert!((c.point[2] - top).abs() < 0.003, "contact at {:?}", c.point);
        let tolerance = PhysicsConfig::default().contact_tolerance_m;
        assert!((-tolerance..0.003).contains(&c.depth), "depth {}", c.depth);
    }
}
