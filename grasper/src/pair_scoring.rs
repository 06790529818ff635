//! The force-closure test of eq. 20 for the pairs of many start points, split over threads.
//!
//! Each start point's pair and probability depend on the map and the surface points only, so
//! the start points are cut into contiguous runs, one per thread, and the runs' results are
//! joined in order: the same pairs in the same order, the same counts, bit for bit, whatever the
//! number of threads.

use crate::antipodal::{march, Pair, PointIndex};
use crate::parallel::in_runs;
use crate::probability::{ball_lower_bound, mean_in_cone, ConeProbability};
use crate::surface::SurfacePoint;
use nalgebra::Vector3;
use pcag_core::map_view::MapView;

/// Start points below which one thread scores them all: a thread's start costs more than it
/// would save.
const MIN_STARTS_PER_THREAD: usize = 32;

/// P of one contact side and of a pair (eq. 20), with the bounds that rule most out cheaply.
#[derive(Debug, Clone)]
pub struct SideProbability {
    /// Friction-cone half-angle, rad.
    alpha: f64,
    /// cos of it.
    pub cos_alpha: f64,
    /// P_thr.
    threshold: f64,
    cone: ConeProbability,
}

impl SideProbability {
    /// For half-angle `alpha` (rad), threshold P_thr, and the quadrature's `nodes` (outer,
    /// inner).
    pub fn new(alpha: f64, threshold: f64, nodes: (usize, usize)) -> Self {
        Self {
            alpha,
            cos_alpha: alpha.cos(),
            threshold,
            cone: ConeProbability::new(alpha, nodes.0, nodes.1),
        }
    }

    /// P_thr.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// P of one side: the cheap ball bound when it is within 1e-4 of 1; the strip upper bound
    /// when that is below P_thr (it rules the side out as the quadrature would, at a thirtieth
    /// of the cost); else the quadrature.
    pub fn side(&self, s: &SurfacePoint, axis: &Vector3<f64>) -> f64 {
        let lower = ball_lower_bound(&s.mean, &s.var, axis, self.alpha);
        if lower > 1.0 - 1e-4 {
            return lower;
        }
        let upper = self.cone.upper_bound(&s.mean, &s.var, axis);
        if upper < self.threshold {
            return upper;
        }
        self.cone.probability(&s.mean, &s.var, axis)
    }

    /// P₁·P₂ of a pair of `points`, or 0 as soon as a factor rules it out.
    pub fn pair(&self, points: &[SurfacePoint], pair: &Pair) -> f64 {
        let (s1, s2) = (&points[pair.first], &points[pair.second]);
        let (a1, a2) = (-pair.axis, pair.axis);
        if !(mean_in_cone(&s1.mean, &a1, self.cos_alpha)
            && mean_in_cone(&s2.mean, &a2, self.cos_alpha))
        {
            return 0.0;
        }
        let p1 = self.side(s1, &a1);
        if p1 < self.threshold {
            // P₂ ≤ 1 cannot lift it over the threshold; P₂ ≤ ½ is not known, so report P₁·½.
            return p1 * 0.5;
        }
        p1 * self.side(s2, &a2)
    }
}

/// What the start points gave.
#[derive(Debug, Default)]
pub struct Scored {
    /// Pairs formed.
    pub pairs: u32,
    /// Highest P of any pair.
    pub highest: f64,
    /// The pairs with P ≥ P_thr and their P, in the order of their start points.
    pub passing: Vec<(Pair, f64)>,
}

/// What the pair scoring reads, shared by its threads.
pub struct PairScoring<'a> {
    /// The map.
    pub map: &'a MapView<'a>,
    /// Its surface points.
    pub points: &'a [SurfacePoint],
    /// Their index.
    pub index: &'a PointIndex,
    /// The probabilities.
    pub sides: &'a SideProbability,
    /// Largest finger opening, m.
    pub max_opening: f64,
}

impl PairScoring<'_> {
    /// The pair of every start point (indices into `points`) and its P, on up to `threads`
    /// threads (this one among them).
    pub fn score(&self, starts: &[usize], threads: usize) -> Scored {
        let mut all = Scored::default();
        for part in in_runs(starts, threads, MIN_STARTS_PER_THREAD, |r| {
            self.score_run(r)
        }) {
            all.pairs += part.pairs;
            all.highest = all.highest.max(part.highest);
            all.passing.extend(part.passing);
        }
        all
    }

    fn score_run(&self, starts: &[usize]) -> Scored {
        let mut out = Scored::default();
        for &i in starts {
            let Some(pair) = march(self.map, self.points, self.index, i, self.max_opening) else {
                continue;
            };
            out.pairs += 1;
            let p = self.sides.pair(self.points, &pair);
            out.highest = out.highest.max(p);
            if p >= self.sides.threshold() {
                out.passing.push((pair, p));
            }
        }
        out
    }
}
