//! The approaches of passing pairs (eq. 21 with the finger contacts): which poses about each
//! pair touch where the grasp still holds and are collision-free.
//!
//! A pair's approaches depend on the map and the surface points only, so any thread may check
//! any pair ([`crate::approach_queue`] shares them between the step's thread and a helper).

use crate::antipodal::{Pair, PointIndex};
use crate::collision::{
    approach_directions, grasp_pose, Clearance, HandAt, HandPoints, PartialScore, TruncatedBlocks,
    APPROACHES,
};
use crate::contact::{first_touch, Pad, Touch, SAME_CONTACT_VOXELS};
use crate::pair_scoring::SideProbability;
use crate::probability::mean_in_cone;
use crate::probe_memory::{Collided, PairKey, ProbeMemory};
use crate::surface::SurfacePoint;
use config::GrasperConfig;
use nalgebra::{Isometry3, Vector3};
use pcag_core::map_view::MapView;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// What the approaches of one pair gave: the poses still open, whose scores are summed only
/// as far as their order needs ([`ApproachCheck::next_free`]).
#[derive(Debug, Clone, Default)]
pub struct Approaches {
    /// The poses whose sparse probe and finger contacts passed, in approach order.
    open: Vec<OpenPose>,
    /// Poses whose sparse probe passed and whose predicted finger contacts failed P ≥ P_thr:
    /// before the collision sum where the contacts' bounds tell, else once the pose is known to
    /// be collision-free and its turn has come (a colliding pose, or one never reached, is not
    /// counted).
    pub contact_rejected: u32,
    /// Per approach, the hand point at which the probe found the pose colliding: for the
    /// [`ProbeMemory`] of the next maps.
    pub collided: Collided,
    /// Poses found colliding at the point remembered from an earlier map.
    pub recalled: u32,
}

/// A pose about a pair not ruled out yet.
#[derive(Debug, Clone)]
struct OpenPose {
    pose: Isometry3<f64>,
    /// Position among the pair's approaches: equal scores keep this order.
    index: usize,
    /// The finger contacts (with `predict_finger_contacts`).
    contacts: Option<[Contact; 2]>,
    /// Eq. 21's sum so far.
    score: PartialScore,
}

/// Points summed at a time when poses compete for the best score: the first pieces (the
/// fingers, nearest the object) decide most orders.
const SUM_PIECE: usize = 256;
// Pieces of whole runs, which the sum passes where they lie in free blocks.
const _: () = assert!(SUM_PIECE.is_multiple_of(crate::point_runs::RUN));

/// One finger contact's side of P.
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// Per approach direction (in [`approach_directions`]' order), the hand point that collided
    /// at the last pair checked with that approach, `usize::MAX` for none yet.
    pub hints: &'a [AtomicUsize],
    /// What the probes of the pairs checked at earlier maps found.
    pub memory: &'a ProbeMemory,
}

/// [`ApproachCheck::hints`] of a step that has checked no pair yet.
pub fn no_hints() -> Vec<AtomicUsize> {
    (0..APPROACHES)
        .map(|_| AtomicUsize::new(usize::MAX))
        .collect()
}

impl ApproachCheck<'_> {
    /// The approaches of one pair, `None` when `stop` is found set before a pose: the poses
    /// whose sparse probe passes and whose finger contacts may hold. Their scores and the
    /// contacts' quadratures wait for [`Self::next_free`]: most poses of a pair never need
    /// them.
    pub fn of_pair_until(&self, pair: &Pair, stop: &AtomicBool) -> Option<Approaches> {
        let centre = self.centre(pair);
        let remembered = self.memory.recall(&self.key(pair));
        let mut out = Approaches::default();
        // Approaches 10° apart mostly collide where the last one did, the same approach of the
        // pair before (the ranking's neighbours are often alike) where it did, and the same
        // approach of this pair where it did at the last maps: those points are read first.
        let mut collided = None;
        for (index, approach) in approach_directions(&pair.axis).into_iter().enumerate() {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            let pose = grasp_pose(&centre, &pair.axis, &approach);
            // The probe first: it rules out most poses (nine in ten of the slow steps'), mostly
            // from points in free-space blocks that need no read, while closing the fingers
            // reads every voxel a pad point passes.
            let mut hints = [usize::MAX; 3];
            let mut count = 0;
            let across = self.hints.get(index).map(|h| h.load(Ordering::Relaxed));
            let before = remembered.and_then(|r| r[index]).map(usize::from);
            for hint in [before, collided, across].into_iter().flatten() {
                if hint != usize::MAX && !hints[..count].contains(&hint) {
                    hints[count] = hint;
                    count += 1;
                }
            }
            if let Some(k) = self.hand_at(&pose).probe_from(&hints[..count]) {
                collided = Some(k);
                out.collided[index] = u16::try_from(k).ok();
                out.recalled += u32::from(before == Some(k));
                if let Some(h) = self.hints.get(index) {
                    h.store(k, Ordering::Relaxed);
                }
                continue;
            }
            let contacts = if self.config.predict_finger_contacts {
                let Some(contacts) = self.contacts(&pose, pair) else {
                    out.contact_rejected += 1;
                    continue;
                };
                Some(contacts)
            } else {
                None
            };
            out.open.push(OpenPose {
                pose,
                index,
                contacts,
                score: PartialScore::default(),
            });
        }
        Some(out)
    }

    /// The next of the pair's collision-free poses whose finger contacts pass, by eq. 21's
    /// score, best first (equal scores in approach order): (pose, score, P at the contacts, or
    /// `p`, the pair's, without them), `None` when none is left.
    ///
    /// The poses are the ones [`Self::of_pair_until`] left open. The one with the highest bound
    /// of its score is summed a piece further, until the highest is a whole score; that pose is
    /// next, as no other can score more. The sequence is that of summing every pose and sorting
    /// them, bit for bit, but a pose is summed only until its bound falls below the one taken.
    pub fn next_free(
        &self,
        approaches: &mut Approaches,
        p: f64,
    ) -> Option<(Isometry3<f64>, f64, f64)> {
        let total = self.swept.points().len();
        let truncation = self.map.geometry().truncation;
        loop {
            let (k, top) = approaches
                .open
                .iter()
                .enumerate()
                .max_by(|(_, a), (_, b)| {
                    let (ba, bb) = (
                        a.score.bound(total, truncation),
                        b.score.bound(total, truncation),
                    );
                    ba.total_cmp(&bb).then(b.index.cmp(&a.index))
                })?;
            if top.score.points < total {
                let mut score = top.score;
                let pose = top.pose;
                match self.hand_at(&pose).sum(&mut score, SUM_PIECE) {
                    Some(()) => approaches.open[k].score = score,
                    None => {
                        approaches.open.remove(k);
                    }
                }
                continue;
            }
            let top = approaches.open.remove(k);
            let probability = match top.contacts {
                Some(contacts) => self.contact_probability(&contacts),
                None => p,
            };
            if probability < self.config.probability_threshold {
                approaches.contact_rejected += 1;
                continue;
            }
            return Some((top.pose, top.score.sum, probability));
        }
    }

    /// The centre of `pair`'s grasp: halfway between its points.
    fn centre(&self, pair: &Pair) -> Vector3<f64> {
        (self.points[pair.first].position + self.points[pair.second].position) * 0.5
    }

    /// How the [`ProbeMemory`] knows `pair`.
    pub fn key(&self, pair: &Pair) -> PairKey {
        PairKey::new(
            &self.centre(pair),
            &pair.axis,
            self.map.geometry().voxel_size,
        )
    }

    /// The swept hand at `pose`.
    fn hand_at(&self, pose: &Isometry3<f64>) -> HandAt<'_> {
        HandAt::new(self.map, self.swept, pose, &self.clearance, self.blocks)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::antipodal::PointIndex;
    use crate::collision::pose_score;
    use crate::surface::tests::boxes_on_table;
    use crate::surface::SurfaceScan;
    use pcag_core::map_view::VoxelRange;

    /// The plain definition: every approach's contacts, score and P, the collision-free ones
    /// whose P passes sorted by score, best first (a stable sort: equal scores in approach
    /// order).
    fn every_pose_sorted(
        check: &ApproachCheck,
        pair: &Pair,
        p: f64,
    ) -> Vec<(Isometry3<f64>, f64, f64)> {
        let centre = check.centre(pair);
        let mut free = Vec::new();
        for approach in approach_directions(&pair.axis) {
            let pose = grasp_pose(&centre, &pair.axis, &approach);
            let contacts = if check.config.predict_finger_contacts {
                let Some(contacts) = check.contacts(&pose, pair) else {
                    continue;
                };
                Some(contacts)
            } else {
                None
            };
            let Some(score) = pose_score(
                check.map,
                check.swept,
                &pose,
                &check.clearance,
                check.blocks,
            ) else {
                continue;
            };
            let probability = contacts.map_or(p, |c| check.contact_probability(&c));
            if probability >= check.config.probability_threshold {
                free.push((pose, score, probability));
            }
        }
        free.sort_by(|a, b| b.1.total_cmp(&a.1));
        free
    }

    #[test]
    fn poses_summed_as_far_as_their_order_needs_come_in_the_order_of_every_pose_sorted() {
        let size = 0.00375;
        let table = 0.03;
        let (c, h) = (
            Vector3::new(0.15, 0.15, table + 0.04),
            Vector3::new(0.02, 0.03, 0.04),
        );
        let neighbour = (
            Vector3::new(0.15, 0.23, table + 0.05),
            Vector3::new(0.03, 0.02, 0.05),
        );
        // The truncation an f32 holds, as a fused map's is.
        let truncation = (4.0 * size) as f32 as f64;
        let (g, v) = boxes_on_table(size, table, &[(c, h), neighbour], truncation, 1e6);
        let map = MapView::new(&g, &v).unwrap();
        let mut points = Vec::new();
        let range = VoxelRange {
            lo: [28, 28, 6],
            hi: [52, 52, 34],
        };
        SurfaceScan::default().extract(&map, &range, &mut points);
        let mut index = PointIndex::default();
        index.rebuild(&map, &points);
        // Pairs across the target's y faces and x faces, at several heights and offsets: each
        // point on a −y or −x face with the point nearest its mirror on the opposite face.
        let mut pairs = Vec::new();
        for (i, s) in points.iter().enumerate() {
            for axis in [Vector3::x(), Vector3::y()] {
                let a = if axis.x > 0.0 { 0 } else { 1 };
                let on_face = (s.position[a] - (c[a] - h[a])).abs() < 0.6 * size
                    && (0..3).all(|b| b == a || (s.position[b] - c[b]).abs() < h[b] - size);
                if !on_face || i % 7 != 0 {
                    continue;
                }
                let mirror = s.position + axis * 2.0 * h[a];
                let j = (0..points.len())
                    .min_by(|&x, &y| {
                        (points[x].position - mirror)
                            .norm()
                            .total_cmp(&(points[y].position - mirror).norm())
                    })
                    .unwrap();
                let d = points[j].position - s.position;
                pairs.push(Pair {
                    first: i,
                    second: j,
                    axis: d.normalize(),
                    width: d.norm(),
                });
            }
        }
        assert!(pairs.len() >= 8, "{} pairs", pairs.len());
        let sides = SideProbability::new(20f64.to_radians(), 0.85, (16, 12));
        let pad = Pad::new(size);
        let swept = HandPoints::swept(0.08, size, 0.1);
        let clearance = Clearance {
            base: 0.002,
            sigmas: 2.0,
            free_above_z: f64::INFINITY,
        };
        let (mut compared, mut pairs_with_many) = (0, 0);
        // The memory of earlier maps: none, the right one (this map's own first check), and a
        // mistaken one (each pair given the next pair's points).
        for (predict, memory) in [false, true]
            .into_iter()
            .flat_map(|p| (0..3).map(move |m| (p, m)))
        {
            let config = GrasperConfig {
                predict_finger_contacts: predict,
                ..GrasperConfig::default()
            };
            let blocks = TruncatedBlocks::new(&map);
            let hints = no_hints();
            let mut check = ApproachCheck {
                map: &map,
                points: &points,
                index: &index,
                sides: &sides,
                pad: &pad,
                swept: &swept,
                config: &config,
                clearance,
                blocks: &blocks,
                hints: &hints,
                memory: &ProbeMemory::default(),
            };
            let never = AtomicBool::new(false);
            let mut earlier = ProbeMemory::default();
            let (mut colliding, mut recalled) = (0, 0);
            if memory > 0 {
                let first: Vec<_> = pairs
                    .iter()
                    .map(|pair| check.of_pair_until(pair, &never).unwrap().collided)
                    .collect();
                colliding = first.iter().flatten().filter(|c| c.is_some()).count() as u32;
                assert!(colliding > 0, "no pose collided");
                for (k, pair) in pairs.iter().enumerate() {
                    let from = if memory == 1 {
                        k
                    } else {
                        (k + 1) % pairs.len()
                    };
                    earlier.remember(check.key(pair), first[from]);
                }
            }
            check.memory = &earlier;
            for pair in &pairs {
                let expected = every_pose_sorted(&check, pair, 0.9);
                let mut approaches = check.of_pair_until(pair, &never).unwrap();
                recalled += approaches.recalled;
                let mut got = Vec::new();
                while let Some(free) = check.next_free(&mut approaches, 0.9) {
                    got.push(free);
                }
                let bits = |v: &[(Isometry3<f64>, f64, f64)]| -> Vec<(Vec<u64>, u64, u64)> {
                    v.iter()
                        .map(|(pose, score, p)| {
                            let h = pose.to_homogeneous();
                            (
                                h.iter().map(|x| x.to_bits()).collect(),
                                score.to_bits(),
                                p.to_bits(),
                            )
                        })
                        .collect()
                };
                assert_eq!(
                    bits(&got),
                    bits(&expected),
                    "pair {pair:?}, contacts {predict}, memory {memory}"
                );
                compared += got.len();
                pairs_with_many += usize::from(got.len() >= 3);
            }
            // On the map remembered, every colliding pose collides at its remembered point,
            // which is read first.
            if memory == 1 {
                assert_eq!(recalled, colliding, "contacts {predict}");
            }
        }
        assert!(
            compared >= 120 && pairs_with_many >= 12,
            "{compared} poses, {pairs_with_many} pairs with three or more"
        );
    }
}
