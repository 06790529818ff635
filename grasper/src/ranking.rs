//! The pairs that may pass eq. 20 in order of P, each P computed only when the order needs it.
//!
//! A grasp step takes the most probable pairs first and usually stops at the first or second,
//! while some tens of pairs pass. Their P costs a quadrature per side unless the cheap ball
//! bound gives it. So the ranking keeps every open pair under its upper bound, takes the
//! highest, computes its P if it is only a bound, and puts it back under its P: a pair whose P
//! is known and heads the queue is the most probable left. The order is the one that sorting
//! all the pairs by P would give, ties in the order of their start points, bit for bit.
//!
//! A bound is itself a quadrature. Where a side's mass lies almost all inside its cone, P (32 × 24
//! nodes) can exceed its strip bound (32 nodes) by the inner quadrature's error, more than the
//! gap to the next pair. In 40 lockstep episodes (3482 maps, clutter and single YCB), 822 maps
//! had a pair whose P exceeded its bound, by at most 6.7e-5, and without a slack the order
//! changed in some maps. So a bound enters the queue raised by [`BOUND_SLACK`].

use crate::antipodal::Pair;
use crate::pair_scoring::{PairBounds, SideProbability};
use crate::surface::SurfacePoint;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// What a bound is raised by in the queue: 15 times the most P was seen to exceed its bound
/// by, and a small part of the usual gap between a bound and P (a few 1e-3 to 1e-2).
pub const BOUND_SLACK: f64 = 1e-3;

/// The open pairs of one grasp step, most probable first.
pub struct Ranking<'a> {
    sides: &'a SideProbability,
    points: &'a [SurfacePoint],
    queue: BinaryHeap<Entry>,
    computed: u32,
}

/// A pair under its upper bound or its P.
struct Entry {
    /// The bound raised by [`BOUND_SLACK`], or P once `exact`.
    key: f64,
    exact: bool,
    /// Its place among the open pairs (start point order).
    order: usize,
    pair: Pair,
    bounds: PairBounds,
}

impl Ord for Entry {
    /// The larger key first; at equal keys a bound before a P (the bound's P may equal it and
    /// come earlier in start order), then the earlier start point.
    fn cmp(&self, other: &Self) -> Ordering {
        self.key
            .total_cmp(&other.key)
            .then(other.exact.cmp(&self.exact))
            .then(other.order.cmp(&self.order))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Entry {}

impl<'a> Ranking<'a> {
    /// The ranking of `open` (pairs of `points` with their bounds, in start point order).
    pub fn new(
        sides: &'a SideProbability,
        points: &'a [SurfacePoint],
        open: Vec<(Pair, PairBounds)>,
    ) -> Self {
        let queue = open
            .into_iter()
            .enumerate()
            .map(|(order, (pair, bounds))| {
                let exact = bounds.is_exact();
                Entry {
                    key: if exact {
                        bounds.most()
                    } else {
                        bounds.most() + BOUND_SLACK
                    },
                    exact,
                    order,
                    pair,
                    bounds,
                }
            })
            .collect();
        Self {
            sides,
            points,
            queue,
            computed: 0,
        }
    }

    /// Pairs whose P took a quadrature so far.
    pub fn computed(&self) -> u32 {
        self.computed
    }
}

impl Iterator for Ranking<'_> {
    /// A pair with P ≥ P_thr and its P.
    type Item = (Pair, f64);

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let mut top = self.queue.pop()?;
            if top.exact {
                return Some((top.pair, top.key));
            }
            self.computed += 1;
            let p = self.sides.finish(self.points, &top.pair, &top.bounds);
            debug_assert!(p <= top.key, "P {p} above its raised bound {}", top.key);
            if p >= self.sides.threshold() {
                top.key = p;
                top.exact = true;
                self.queue.push(top);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pair_scoring::tests::random_point;
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_ranking_is_the_sorted_order_of_the_passing_pairs_bit_for_bit() {
        let sides = SideProbability::new(20f64.to_radians(), 0.6, (32, 24));
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for case in 0..40 {
            let mut points = Vec::new();
            let mut pairs = Vec::new();
            for k in 0..60 {
                let axis = Vector3::new(1.0, rng.random_range(-0.2..0.2), 0.0).normalize();
                if k % 7 == 3 && !pairs.is_empty() {
                    // The same pair again, told apart by its width (P ignores it): a tie, to be
                    // kept in start order.
                    let mut again: Pair = pairs[rng.random_range(0..pairs.len())];
                    again.width += k as f64;
                    pairs.push(again);
                    continue;
                }
                points.push(random_point(&mut rng, -axis));
                points.push(random_point(&mut rng, axis));
                let n = points.len();
                pairs.push(Pair {
                    first: n - 2,
                    second: n - 1,
                    axis,
                    width: 0.05,
                });
            }
            // Every pair's P, those passing, sorted as the step sorted them before the ranking.
            let mut sorted: Vec<(usize, f64)> = pairs
                .iter()
                .map(|p| sides.pair(&points, p))
                .enumerate()
                .filter(|&(_, p)| p >= sides.threshold())
                .collect();
            sorted.sort_by(|a, b| b.1.total_cmp(&a.1));
            let open: Vec<(Pair, PairBounds)> = pairs
                .iter()
                .filter_map(|p| sides.bounds(&points, p).ok().map(|b| (*p, b)))
                .collect();
            let ranked: Vec<(Pair, f64)> = Ranking::new(&sides, &points, open).collect();
            assert_eq!(ranked.len(), sorted.len(), "case {case}");
            for ((pair, p), (i, q)) in ranked.iter().zip(&sorted) {
                assert_eq!(p.to_bits(), q.to_bits(), "case {case}");
                assert_eq!(pair, &pairs[*i], "case {case}");
            }
            // Taking only the first computes fewer P than there are open pairs.
            let open: Vec<(Pair, PairBounds)> = pairs
                .iter()
                .filter_map(|p| sides.bounds(&points, p).ok().map(|b| (*p, b)))
                .collect();
            let opened = open.len();
            let mut lazy = Ranking::new(&sides, &points, open);
            let first = lazy.next();
            assert_eq!(
                first.map(|f| f.1.to_bits()),
                sorted.first().map(|s| s.1.to_bits())
            );
            assert!(
                (lazy.computed() as usize) < opened,
                "case {case}: {} of {opened}",
                lazy.computed()
            );
        }
    }
}
