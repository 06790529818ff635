//! The approaches of passing pairs (eq. 21 with the finger contacts): which poses about each
//! pair touch where the grasp still holds and are collision-free.
//!
//! A pair's approaches depend on the map and the surface points only, so any thread may check
//! any pair ([`crate::approach_queue`] shares them between the step's thread and a helper).

use crate::antipodal::{Pair, PointIndex};
use crate::collision::{
    approach_directions, grasp_pose, pose_score, Clearance, HandPoints, TruncatedBlocks,
};
use crate::contact::{first_touch, Pad, Touch, SAME_CONTACT_VOXELS};
use crate::pair_scoring::SideProbability;
use crate::probability::mean_in_cone;
use crate::surface::SurfacePoint;
use config::GrasperConfig;
use nalgebra::{Isometry3, Vector3};
use pcag_core::map_view::MapView;
use std::sync::atomic::{AtomicBool, Ordering};

/// What the approaches of one pair gave.
#[derive(Debug, Clone, Default)]
pub struct Approaches {
    /// The collision-free poses whose finger contacts pass: (pose, score of eq. 21, P at the
    /// contacts), best score first.
    pub free: Vec<(Isometry3<f64>, f64, f64)>,
    /// Poses whose predicted finger contacts failed P ≥ P_thr: before the collision check where
    /// the contacts' bounds tell, else after it (a colliding pose is then not counted).
    pub contact_rejected: u32,
}

/// One finger contact's side of P.
#[derive(Debug, Clone, Copy)]
enum Contact {
    /// Known from its bounds.
    Known(f64),
    /// Its bounds leave it open (a quadrature gives it): the contact point and the direction
    /// towards the finger.
    Open(usize, Vector3<f64>),
}

/// What the approach check reads, shared by its threads.
pub struct ApproachCheck<'a> {
    /// The map.
    pub map: &'a MapView<'a>,
    /// Its surface points.
    pub points: &'a [SurfacePoint],
    /// Their index.
    pub index: &'a PointIndex,
    /// The probabilities.
    pub sides: &'a SideProbability,
    /// The finger pad.
    pub pad: &'a Pad,
    /// What the hand sweeps on its approach.
    pub swept: &'a HandPoints,
    /// The grasper's configuration.
    pub config: &'a GrasperConfig,
    /// The clearance the swept hand needs.
    pub clearance: Clearance,
    /// The map's blocks at the truncation throughout, learnt as the poses are checked.
    pub blocks: &'a TruncatedBlocks,
}

impl ApproachCheck<'_> {
    /// The approaches of one pair with P `p`, `None` when `stop` is found set before a pose.
    /// The finger contacts' quadratures, where their bounds leave P open, wait until the pose
    /// is known to be collision-free: a colliding pose needs none, and the free poses' P is the
    /// same bit for bit.
    pub fn of_pair_until(&self, pair: &Pair, p: f64, stop: &AtomicBool) -> Option<Approaches> {
        let centre = (self.points[pair.first].position + self.points[pair.second].position) * 0.5;
        let threshold = self.config.probability_threshold;
        let mut out = Approaches::default();
        for approach in approach_directions(&pair.axis) {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            let pose = grasp_pose(&centre, &pair.axis, &approach);
            let contacts = if self.config.predict_finger_contacts {
                let Some(contacts) = self.contacts(&pose, pair) else {
                    out.contact_rejected += 1;
                    continue;
                };
                Some(contacts)
            } else {
                None
            };
            let Some(score) = pose_score(self.map, self.swept, &pose, &self.clearance, self.blocks)
            else {
                continue;
            };
            let probability = match contacts {
                Some(contacts) => self.contact_probability(&contacts),
                None => p,
            };
            if probability < threshold {
                out.contact_rejected += 1;
                continue;
            }
            out.free.push((pose, score, probability));
        }
        out.free.sort_by(|a, b| b.1.total_cmp(&a.1));
        Some(out)
    }

    /// The contacts the fingers of the hand at `pose` will make, `None` when they rule the
    /// grasp out already: each finger closes to its first touch, and the surface point nearest
    /// to it must have its gradient in the cone about the direction from the object towards
    /// that finger. Ruled out when a finger touches unknown space, nothing, or no surface point
    /// of the target, or when the sides' P known from their bounds multiply to below P_thr
    /// (the others are at most 1).
    fn contacts(&self, pose: &Isometry3<f64>, pair: &Pair) -> Option<[Contact; 2]> {
        let map = self.map;
        let size = map.geometry().voxel_size;
        let y = pose.rotation * Vector3::y();
        let threshold = self.config.probability_threshold;
        let mut known = 1.0;
        // Filled in side order below (or the grasp is ruled out).
        let mut contacts = [Contact::Known(1.0); 2];
        for (k, side) in [1.0, -1.0].into_iter().enumerate() {
            let touch = first_touch(
                map,
                pose,
                self.pad,
                side,
                self.config.max_opening_m,
                0.5 * size,
            );
            let Touch::At { point, offset } = touch else {
                return None;
            };
            let centre = pose.translation.vector;
            let on_this_side = |i: usize| (self.points[i].position - centre).dot(&y) * side > 0.0;
            let own = if on_this_side(pair.first) {
                pair.first
            } else {
                pair.second
            };
            let reaches_own = offset <= 0.5 * pair.width + SAME_CONTACT_VOXELS * size;
            let contact = if reaches_own {
                Some(own)
            } else {
                self.index.nearest(map, self.points, &point, 1.5 * size)
            };
            let i = contact?;
            let s = &self.points[i];
            let towards_finger = y * side;
            if !mean_in_cone(&s.mean, &towards_finger, self.sides.cos_alpha) {
                return None;
            }
            contacts[k] = match self.sides.known_side(s, &towards_finger) {
                Some(value) => {
                    known *= value;
                    if known < threshold {
                        return None;
                    }
                    Contact::Known(value)
                }
                None => Contact::Open(i, towards_finger),
            };
        }
        Some(contacts)
    }

    /// P₁·P₂ at `contacts`, the quadratures of open sides computed here, the first before the
    /// second (which is skipped when the first rules the grasp out).
    fn contact_probability(&self, contacts: &[Contact; 2]) -> f64 {
        let mut probability = 1.0;
        for contact in contacts {
            probability *= match *contact {
                Contact::Known(value) => value,
                Contact::Open(i, towards_finger) => {
                    self.sides.quadrature(&self.points[i], &towards_finger)
                }
            };
            if probability < self.config.probability_threshold {
                return probability;
            }
        }
        probability
    }
}
