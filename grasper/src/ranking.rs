//! The pairs that may pass eq. 20 in order of P, each P computed only when the order needs it.
//!
//! A grasp step takes the most probable pairs first and usually stops at the first or second,
//! while some tens of pairs pass. Their P costs a quadrature per side unless the cheap ball
//! bound gives it. So the ranking keeps every open pair under its upper bound, takes the
//! highest, computes its P if it is only a bound, and puts it back under its P: a pair whose P
//! is known and heads the queue is the most probable left. The order is the one that sorting
//! all the pairs by P would give, ties in the order of their start points, bit for bit.
//!
//! Before its quadrature, a pair's bounds are refined once by the strip across each side's
//! mean direction ([`SideProbability::refine`], a twelfth of the cost), and it goes back under
//! the lower bound: where a gradient is tilted diagonally in its disk, the axis strips leave P
//! open up to about 1 and the refined bound lies near P, often below a P already known.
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
    refined: u32,
}

/// A pair's bound as its key: raised by [`BOUND_SLACK`] and capped at 1. No P exceeds 1 (each
/// side's is clamped there), so that a pair whose P is 1 leaves before the bounds after it.
fn raised(bounds: &PairBounds) -> f64 {
    (bounds.most() + BOUND_SLACK).min(1.0)
}

/// A pair under its upper bound or its P.
struct Entry {
    /// The bound raised by [`BOUND_SLACK`] (at most 1), or P once `exact`.
    key: f64,
    exact: bool,
    /// True once its bounds were refined ([`SideProbability::refine`]).
    refined: bool,
    /// Its place among the open pairs (start point order).
    order: usize,
    pair: Pair,
    bounds: PairBounds,
}

impl Ord for Entry {
    /// The larger key first; at equal keys the earlier start point, bound or P. A bound's P is
    /// at most its key, so a bound after a P of the same key can only come after it in the
    /// sorted order (a lower P, or an equal one later in start order): the P may leave first,
    /// and the bound need not be computed for it. A bound before it is computed first.
    fn cmp(&self, other: &Self) -> Ordering {
        self.key
            .total_cmp(&other.key)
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
                        raised(&bounds)
                    },
                    exact,
                    refined: false,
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
            refined: 0,
        }
    }

    /// Pairs whose bounds were refined so far.
    pub fn refined(&self) -> u32 {
        self.refined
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
            if !top.refined {
                // The cheaper bound first: it often puts the pair behind one whose P is known.
                self.refined += 1;
                top.refined = true;
                top.bounds = self.sides.refine(self.points, &top.pair, &top.bounds);
                top.key = top.key.min(raised(&top.bounds));
                // P lies below the raised bound, as below the first one.
                if top.key >= self.sides.threshold() {
                    self.queue.push(top);
                }
                continue;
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

    /// A side of gradient variance `var` per axis (the second axis twice it) about `axis`.
    fn side(axis: &Vector3<f64>, var: f64) -> SurfacePoint {
        SurfacePoint {
            position: Vector3::zeros(),
            mean: *axis,
            var: Vector3::new(var, 2.0 * var, var),
        }
    }

    /// `n` open pairs along x in start order, told apart by their widths: pair `odd_one` of
    /// points 0 and 1, the others of points 2 and 3.
    fn open_pairs(
        sides: &SideProbability,
        points: &[SurfacePoint],
        n: usize,
        odd_one: usize,
    ) -> Vec<(Pair, PairBounds)> {
        (0..n)
            .map(|k| {
                let first = if k == odd_one { 0 } else { 2 };
                let pair = Pair {
                    first,
                    second: first + 1,
                    axis: Vector3::x(),
                    width: 0.05 + k as f64 * 1e-3,
                };
                (pair, sides.bounds(points, &pair).unwrap())
            })
            .collect()
    }

    #[test]
    fn a_pair_whose_p_is_one_leaves_before_the_bounds_after_it_are_computed() {
        let sides = SideProbability::new(20f64.to_radians(), 0.6, (32, 24));
        let axis = Vector3::x();
        // A well-observed pair, whose ball bounds give P = 1, and a noisier one, whose bounds
        // (raised by the slack) lie above 1 and whose P lies below.
        let points = vec![
            side(&-axis, 1e-5),
            side(&axis, 1e-5),
            side(&-axis, 4e-3),
            side(&axis, 4e-3),
        ];
        // Four noisy pairs, the well-observed one, five noisy ones, in start order.
        let open = open_pairs(&sides, &points, 10, 4);
        assert!(open[4].1.is_exact() && open[4].1.most() == 1.0);
        let noisy = sides.finish(&points, &open[0].0, &open[0].1);
        assert!(!open[0].1.is_exact() && open[0].1.most() + BOUND_SLACK > 1.0 && noisy < 1.0);
        let mut ranking = Ranking::new(&sides, &points, open.clone());
        let (first, p) = ranking.next().unwrap();
        assert_eq!((first.width, p), (open[4].0.width, 1.0));
        assert_eq!(
            ranking.computed(),
            4,
            "only the noisy pairs before it were computed"
        );
        // The noisy ones follow in start order (their P is the same).
        let rest: Vec<(f64, f64)> = ranking.map(|(pair, p)| (pair.width, p)).collect();
        let expected: Vec<(f64, f64)> = (0..10)
            .filter(|&k| k != 4)
            .map(|k| (open[k].0.width, noisy))
            .collect();
        assert_eq!(rest, expected);
    }

    #[test]
    fn a_pair_whose_radial_bounds_lie_below_a_known_p_takes_no_quadrature() {
        let sides = SideProbability::new(20f64.to_radians(), 0.6, (32, 24));
        let axis = Vector3::x();
        // Gradients tilted diagonally in the disk plane (y and z), 3σ inside the rim: the axis
        // strips leave their P open up to 1, the strip across the tilt puts it near its P.
        let sigma = 0.03;
        let tilt = (20f64.to_radians().tan() - 3.0 * sigma) * 0.5f64.sqrt();
        let tilted = |towards: f64| SurfacePoint {
            position: Vector3::zeros(),
            mean: Vector3::new(towards, tilt, tilt),
            var: Vector3::repeat(sigma * sigma),
        };
        let points = vec![
            side(&-axis, 1e-3),
            side(&axis, 1e-3),
            tilted(-1.0),
            tilted(1.0),
        ];
        // Three tilted pairs, the well-observed one (P known from its ball bounds), two tilted.
        let open = open_pairs(&sides, &points, 6, 3);
        let known = open[3].1.most();
        assert!(open[3].1.is_exact() && known < 1.0);
        assert!(
            raised(&open[0].1) > known,
            "the axis strips alone leave it open"
        );
        let tilted_p = sides.finish(&points, &open[0].0, &open[0].1);
        let mut ranking = Ranking::new(&sides, &points, open.clone());
        let (first, p) = ranking.next().unwrap();
        assert_eq!((first.width, p), (open[3].0.width, known));
        assert_eq!((ranking.computed(), ranking.refined()), (0, 5));
        // Then the tilted ones, in start order, each with one quadrature.
        let rest: Vec<(f64, u64)> = ranking
            .by_ref()
            .map(|(pair, p)| (pair.width, p.to_bits()))
            .collect();
        let expected: Vec<(f64, u64)> = [0, 1, 2, 4, 5]
            .iter()
            .map(|&k| (open[k].0.width, tilted_p.to_bits()))
            .collect();
        assert_eq!(rest, expected);
        assert_eq!(ranking.computed(), 5);
    }
}
