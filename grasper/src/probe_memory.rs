//! The hand points that collided in the last steps' probes, per pair and approach, kept from map
//! to map as the first points the next probes read.
//!
//! Five maps a second barely differ: a pair whose approaches all collided at one map is
//! usually checked again at the next, and each of its poses collides where it did. The steps
//! whose time is the pipeline's tail check 25–40 such pairs, and a failing pose that no other
//! hint catches reads a few hundred hand points before its colliding one. A remembered point
//! is only read first ([`crate::collision::HandAt::probe_from`]): a pose passes or fails as
//! without it, so the step is the same bit for bit whatever the memory holds, even for a pair
//! it mistakes for another.
//!
//! A pair is known by where its grasp is: the centre between its points, to the voxel, and its
//! axis, to an eighth in each component. The surface points behind it are renumbered at every
//! map, so their indices cannot name it.

use crate::collision::APPROACHES;
use nalgebra::Vector3;
use std::collections::HashMap;

/// A pair, by its grasp's centre and axis (see the module's doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PairKey {
    centre: [i32; 3],
    axis: [i8; 3],
}

impl PairKey {
    /// The key of the pair whose grasp centre is `centre` and axis `axis` on a map of voxels
    /// `voxel_size` wide.
    pub fn new(centre: &Vector3<f64>, axis: &Vector3<f64>, voxel_size: f64) -> Self {
        let axis = axis.normalize();
        Self {
            centre: [0, 1, 2].map(|a| (centre[a] / voxel_size).floor() as i32),
            axis: [0, 1, 2].map(|a| (axis[a] * 8.0).round() as i8),
        }
    }
}

/// Per approach, the hand point (its index among the swept hand's points) at which the probe
/// found the pose colliding, `None` where the pose passed the probe or was not probed.
pub type Collided = [Option<u16>; APPROACHES];

/// Most pairs remembered: beyond, the memory starts again (a step checks at most a few dozen
/// pairs, so this holds many maps' worth).
const MOST_PAIRS: usize = 1 << 14;

/// The probes' colliding points of the pairs checked in the last steps of one episode.
#[derive(Debug, Default)]
pub struct ProbeMemory {
    episode: Option<u32>,
    pairs: HashMap<PairKey, Collided>,
}

impl ProbeMemory {
    /// Forgets everything when `episode` is not the one remembered (another scene).
    pub fn start(&mut self, episode: u32) {
        if self.episode != Some(episode) {
            self.pairs.clear();
            self.episode = Some(episode);
        }
    }

    /// What the last check of `key`'s pair found, if it was checked.
    pub fn recall(&self, key: &PairKey) -> Option<&Collided> {
        self.pairs.get(key)
    }

    /// Keeps what a check of `key`'s pair found, in place of what an earlier one did.
    pub fn remember(&mut self, key: PairKey, collided: Collided) {
        if self.pairs.len() >= MOST_PAIRS && !self.pairs.contains_key(&key) {
            self.pairs.clear();
        }
        self.pairs.insert(key, collided);
    }

    /// Pairs remembered.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether no pair is remembered.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIZE: f64 = 0.00375;

    #[test]
    fn a_pair_is_known_by_its_grasp_to_the_voxel_and_an_eighth_of_its_axis() {
        let centre = Vector3::new(26.5, 53.5, 13.5) * SIZE;
        let axis = Vector3::new(1.0, 0.02, 0.0);
        let key = PairKey::new(&centre, &axis, SIZE);
        let nudged = Vector3::new(0.3, -0.3, 0.4) * SIZE;
        assert_eq!(
            PairKey::new(&(centre + nudged), &(axis * 3.0), SIZE),
            key,
            "the same voxel, the same direction"
        );
        assert_ne!(PairKey::new(&(centre.add_scalar(SIZE)), &axis, SIZE), key);
        assert_ne!(PairKey::new(&centre, &-axis, SIZE), key);
        assert_ne!(
            PairKey::new(&centre, &Vector3::new(1.0, 0.2, 0.0), SIZE),
            key
        );
    }

    #[test]
    fn what_a_pair_collided_at_is_kept_until_checked_again_or_another_episode() {
        let key = |x: f64| PairKey::new(&Vector3::new(x, 0.0, 0.0), &Vector3::x(), SIZE);
        let mut collided: Collided = [None; APPROACHES];
        collided[3] = Some(42);
        let mut memory = ProbeMemory::default();
        memory.start(1);
        memory.remember(key(0.0), collided);
        memory.remember(key(0.1), [None; APPROACHES]);
        memory.start(1);
        assert_eq!(memory.recall(&key(0.0)), Some(&collided));
        collided[3] = Some(7);
        memory.remember(key(0.0), collided);
        assert_eq!(memory.recall(&key(0.0)).unwrap()[3], Some(7));
        assert_eq!(memory.len(), 2);
        memory.start(2);
        assert!(memory.is_empty());
        assert_eq!(memory.recall(&key(0.0)), None);
    }

    #[test]
    fn a_full_memory_starts_again() {
        let mut memory = ProbeMemory::default();
        for i in 0..MOST_PAIRS + 1 {
            let key = PairKey::new(
                &Vector3::new((i as f64 + 0.5) * SIZE, 0.0, 0.0),
                &Vector3::x(),
                SIZE,
            );
            memory.remember(key, [None; APPROACHES]);
        }
        assert_eq!(memory.len(), 1);
    }
}
