//! The outcome rules of a grasp, applied to a [`GraspWorld`] as the grasp goes on.
//!
//! - Collision on approach: the palm or a finger touches anything (table or object) at the
//!   pre-grasp pose or on the way to the grasp pose, before closing.
//! - No contact: the fingers closed without touching any object.
//! - Held (success): after the lift both fingers still touch the target, and the target has
//!   risen by `success_rise_m` where the fingers hold it: the rise of the object's material
//!   point that was at the grasp frame's origin at closing. (The rise of its centre would count
//!   a long object that pivots in the fingers, like a hammer held off-centre, as dropped.)
//! - Wrong object: another object is held instead, or the fingers closed on other objects only.
//! - Slipped: a finger touched the target while closing but it is not held after the lift (it
//!   slid out of the fingers, was squeezed out, or fell).

use super::engine::{Body, GraspWorld};
use config::PhysicsConfig;
use nalgebra::{Isometry3, Point3};
use wire::{HandPart, Outcome, OutcomeReason};

/// Where the hand first touched something before closing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandContact {
    /// The part of the hand.
    pub part: HandPart,
    /// What it touched.
    pub body: Body,
    /// The contact point on the hand, world.
    pub point: Point3<f64>,
    /// How far the hand overlaps the body there (negative: a gap within the contact
    /// tolerance), m.
    pub depth: f64,
    /// The grasp frame then, world.
    pub hand_pose: Isometry3<f64>,
}

/// A decided grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// Success or failure.
    pub outcome: Outcome,
    /// Why.
    pub reason: OutcomeReason,
    /// How far the target rose where the fingers hold it (its centre before closing), m.
    pub target_rise: f64,
    /// For a collision on approach: the first contact.
    pub contact: Option<HandContact>,
}

/// Follows one grasp and decides it.
#[derive(Debug, Clone)]
pub struct Judge {
    target: usize,
    touched_at_close: Vec<Body>,
    /// Per object: the grasp frame's origin at closing, in the object's frame, and its height
    /// then (world), m.
    grasp_points: Vec<(Point3<f64>, f64)>,
}

impl Judge {
    /// A judge for a grasp on object `target`.
    pub fn new(target: usize) -> Self {
        Self {
            target,
            touched_at_close: Vec::new(),
            grasp_points: Vec::new(),
        }
    }

    /// How far object `i` has risen: at its grasp point once closed, at its centre before.
    fn rise(&self, w: &GraspWorld, i: usize) -> f64 {
        match self.grasp_points.get(i) {
            Some((local, z)) => (w.object_pose(i) * local).z - z,
            None => w.rise(i),
        }
    }

    fn fail(&self, w: &GraspWorld, reason: OutcomeReason) -> Verdict {
        Verdict {
            outcome: Outcome::Failure,
            reason,
            target_rise: self.rise(w, self.target),
            contact: None,
        }
    }

    /// Before closing (pre-grasp and approach): a collision verdict, with the first contact,
    /// once the hand touches anything.
    pub fn approach(&self, w: &GraspWorld) -> Option<Verdict> {
        let (part, body, point, depth) = w.first_hand_contact()?;
        Some(Verdict {
            contact: Some(HandContact {
                part,
                body,
                point,
                depth,
                hand_pose: w.palm_pose(),
            }),
            ..self.fail(w, OutcomeReason::CollisionOnApproach)
        })
    }

    /// Once the fingers have stopped: records the objects they touched while closing or touch
    /// now; a no-contact verdict when there are none.
    pub fn closed(&mut self, w: &GraspWorld) -> Option<Verdict> {
        let at = Point3::from(w.palm_pose().translation.vector);
        self.grasp_points = (0..w.object_count())
            .map(|i| (w.object_pose(i).inverse() * at, at.z))
            .collect();
        let [a, b] = w.finger_contacts();
        self.touched_at_close = w
            .closing_contacts()
            .iter()
            .copied()
            .chain(a)
            .chain(b)
            .filter(|b| matches!(b, Body::Object(_)))
            .collect();
        self.touched_at_close
            .is_empty()
            .then(|| self.fail(w, OutcomeReason::NoContact))
    }

    /// After the lift and hold: the final verdict.
    pub fn lifted(&self, w: &GraspWorld, cfg: &PhysicsConfig) -> Verdict {
        let [a, b] = w.finger_contacts();
        let held = |i: usize| {
            let o = Body::Object(i);
            a.contains(&o) && b.contains(&o) && self.rise(w, i) >= cfg.success_rise_m
        };
        if held(self.target) {
            return Verdict {
                outcome: Outcome::Success,
                reason: OutcomeReason::Held,
                target_rise: self.rise(w, self.target),
                contact: None,
            };
        }
        let other_held = a
            .iter()
            .any(|b| matches!(*b, Body::Object(i) if i != self.target && held(i)));
        let reason = if other_held {
            OutcomeReason::WrongObject
        } else if self.touched_at_close.contains(&Body::Object(self.target)) {
            OutcomeReason::Slipped
        } else if self.touched_at_close.is_empty() {
            OutcomeReason::NoContact
        } else {
            OutcomeReason::WrongObject
        };
        self.fail(w, reason)
    }
}
