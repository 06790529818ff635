//! The quadratures of one map's sides kept for the next map of the same episode, by their
//! exact inputs.
//!
//! Five maps a second barely differ: a surface point whose voxels no new frame reached has the
//! same gradient law at the next map, bit for bit, and a pair of two such points the same axis,
//! so a side's P (eq. 20's nested quadrature, the dearest thing a grasp step computes) is asked
//! again with the same inputs. The slowest steps come in runs of maps a frame apart. P is a
//! function of the law and the axis alone, so an answer kept is the answer computed, and a step
//! is the same bit for bit with the memo or without it.

use nalgebra::Vector3;
use std::collections::HashMap;

/// A side's inputs as bits: the gradient law's mean and variances, and the cone's axis.
type Key = [u64; 9];

/// Most quadratures kept from one map: a step computes a few dozen to a few hundred; beyond,
/// the map's are not kept (the next step computes them again).
const MOST_KEPT: usize = 1 << 12;

/// The side quadratures of the current map and of the map before, in one episode.
#[derive(Debug, Default)]
pub struct QuadratureMemo {
    episode: Option<u32>,
    previous: HashMap<Key, f64>,
    current: HashMap<Key, f64>,
    /// Quadratures answered from the memo, and computed, since the memo was made.
    pub answered: u64,
    /// See `answered`.
    pub computed: u64,
}

impl QuadratureMemo {
    /// A new map of `episode`: the last map's quadratures are kept for it (and the current
    /// map's become the last's), all of them dropped when the episode is another.
    pub fn start_map(&mut self, episode: u32) {
        if self.episode != Some(episode) {
            self.forget();
            self.episode = Some(episode);
            return;
        }
        self.previous = std::mem::take(&mut self.current);
    }

    /// Drops every quadrature kept.
    pub fn forget(&mut self) {
        self.previous.clear();
        self.current.clear();
        self.episode = None;
    }

    /// P of the side with gradient law N(`mean`, diag(`var`)) about `axis`: kept from this map
    /// or the last, else `compute`d (and kept for this map and the next).
    pub fn get_or(
        &mut self,
        mean: &Vector3<f64>,
        var: &Vector3<f64>,
        axis: &Vector3<f64>,
        compute: impl FnOnce() -> f64,
    ) -> f64 {
        let key: Key = [
            mean.x, mean.y, mean.z, var.x, var.y, var.z, axis.x, axis.y, axis.z,
        ]
        .map(f64::to_bits);
        if let Some(&p) = self.current.get(&key) {
            self.answered += 1;
            return p;
        }
        let p = match self.previous.get(&key) {
            Some(&p) => {
                self.answered += 1;
                p
            }
            None => {
                self.computed += 1;
                compute()
            }
        };
        if self.current.len() < MOST_KEPT {
            self.current.insert(key, p);
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn side(k: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        (
            Vector3::new(0.1 * k, 0.2, 1.0),
            Vector3::new(0.01, 0.02, 0.03 * k),
            Vector3::z(),
        )
    }

    #[test]
    fn a_side_is_computed_once_per_map_and_kept_for_the_next_of_its_episode() {
        let mut memo = QuadratureMemo::default();
        let mut computed = 0;
        let mut ask = |memo: &mut QuadratureMemo, k: f64| {
            let (mean, var, axis) = side(k);
            memo.get_or(&mean, &var, &axis, || {
                computed += 1;
                k * 0.25
            })
        };
        memo.start_map(1);
        assert_eq!(ask(&mut memo, 1.0), 0.25);
        assert_eq!(ask(&mut memo, 1.0), 0.25);
        assert_eq!(ask(&mut memo, 2.0), 0.5);
        // The next map: both kept; a third side new.
        memo.start_map(1);
        assert_eq!(ask(&mut memo, 1.0), 0.25);
        assert_eq!(ask(&mut memo, 3.0), 0.75);
        // Two maps on, only what the map before asked for is kept (1 and 3, not 2).
        memo.start_map(1);
        assert_eq!(ask(&mut memo, 1.0), 0.25);
        assert_eq!(ask(&mut memo, 3.0), 0.75);
        assert_eq!(ask(&mut memo, 2.0), 0.5);
        // Another episode: nothing kept.
        memo.start_map(2);
        assert_eq!(ask(&mut memo, 1.0), 0.25);
        assert_eq!(computed, 5);
        assert_eq!((memo.answered, memo.computed), (4, 5));
    }

    #[test]
    fn inputs_a_bit_apart_are_different_sides() {
        let mut memo = QuadratureMemo::default();
        memo.start_map(0);
        let (mean, var, axis) = side(1.0);
        assert_eq!(memo.get_or(&mean, &var, &axis, || 0.5), 0.5);
        let nudged = Vector3::new(f64::from_bits(mean.x.to_bits() + 1), mean.y, mean.z);
        assert_eq!(memo.get_or(&nudged, &var, &axis, || 0.75), 0.75);
        assert_eq!(memo.get_or(&mean, &var, &-axis, || 0.125), 0.125);
        assert_eq!(memo.computed, 3);
    }
}
