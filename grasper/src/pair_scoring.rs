//! The force-closure test of eq. 20 for the pairs of many start points, shared with a helper.
//!
//! Each start point's pair and probability depend on the map and the surface points only, so
//! the start points are cut into runs of 32 that the step's thread and a helper
//! take in turn, and the runs' results are joined in order: the same pairs in the same order,
//! the same counts, bit for bit, with one thread or two.

use crate::antipodal::{march, Pair, PointIndex};
use crate::probability::{ball_lower_bound, mean_in_cone, ConeProbability};
use crate::quadrature_memo::QuadratureMemo;
use crate::surface::SurfacePoint;
use nalgebra::Vector3;
use pcag_core::map_view::MapView;
use runtime::helper::with_helper;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// Start points a thread takes at a time when two score them, and below twice which one thread
/// scores them all (a thread's start costs more than it would save).
const STARTS_PER_ITEM: usize = 32;

/// P of one contact side and of a pair (eq. 20), with the bounds that rule most out cheaply.
#[derive(Debug)]
pub struct SideProbability {
    /// Friction-cone half-angle, rad.
    alpha: f64,
    /// cos of it.
    pub cos_alpha: f64,
    /// P_thr.
    threshold: f64,
    cone: ConeProbability,
    /// The quadratures of this map and the last ([`QuadratureMemo`]).
    memo: Mutex<QuadratureMemo>,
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
            memo: Mutex::default(),
        }
    }

    /// A new map of `episode`: the quadratures of the last map are kept for it, none when the
    /// episode is another ([`QuadratureMemo::start_map`]).
    pub fn start_map(&self, episode: u32) {
        self.memo().start_map(episode);
    }

    /// Drops every quadrature kept: the next are computed as on an episode's first map.
    pub fn forget_quadratures(&self) {
        self.memo().forget();
    }

    /// Quadratures answered from the memo and computed so far.
    pub fn quadratures(&self) -> (u64, u64) {
        let memo = self.memo();
        (memo.answered, memo.computed)
    }

    /// The memo, also after a thread panicked holding it (what it holds is whole at every
    /// point a panic can leave it).
    fn memo(&self) -> std::sync::MutexGuard<'_, QuadratureMemo> {
        self.memo.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// P_thr.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// P of one side: the cheap ball bound when it is within 1e-4 of 1; the strip upper bound
    /// when that is below P_thr (it rules the side out as the quadrature would, at a thirtieth
    /// of the cost); else the quadrature.
    pub fn side(&self, s: &SurfacePoint, axis: &Vector3<f64>) -> f64 {
        let bound = self.bound(s, axis);
        self.value(bound, s, axis)
    }

    /// P of one side where its bounds give it as [`Self::side`] does, `None` where that takes
    /// the quadrature ([`Self::quadrature`]).
    pub fn known_side(&self, s: &SurfacePoint, axis: &Vector3<f64>) -> Option<f64> {
        self.known(self.bound(s, axis))
    }

    /// P of one side by the quadrature: [`Self::side`] where [`Self::known_side`] is `None`.
    pub fn quadrature(&self, s: &SurfacePoint, axis: &Vector3<f64>) -> f64 {
        self.memo().get_or(&s.mean, &s.var, axis, || {
            self.cone.probability(&s.mean, &s.var, axis)
        })
    }

    /// What the cheap bounds say about one side.
    fn bound(&self, s: &SurfacePoint, axis: &Vector3<f64>) -> SideBound {
        let lower = ball_lower_bound(&s.mean, &s.var, axis, self.alpha);
        if lower > 1.0 - 1e-4 {
            return SideBound::Known(lower);
        }
        SideBound::AtMost(self.cone.upper_bound(&s.mean, &s.var, axis))
    }

    /// The side's P where its `bound` gives it: the ball bound, or a strip bound below P_thr.
    fn known(&self, bound: SideBound) -> Option<f64> {
        match bound {
            SideBound::Known(p) => Some(p),
            SideBound::AtMost(upper) if upper < self.threshold => Some(upper),
            SideBound::AtMost(_) => None,
        }
    }

    /// The side's P as [`Self::side`] gives it, from its bound.
    fn value(&self, bound: SideBound, s: &SurfacePoint, axis: &Vector3<f64>) -> f64 {
        self.known(bound)
            .unwrap_or_else(|| self.quadrature(s, axis))
    }

    /// The bounds of a pair of `points`, or `Err` when they rule out P ≥ P_thr (with the bound
    /// that did, or 0 when a mean lies outside its cone).
    pub fn bounds(&self, points: &[SurfacePoint], pair: &Pair) -> Result<PairBounds, f64> {
        let (s1, s2) = (&points[pair.first], &points[pair.second]);
        let (a1, a2) = (-pair.axis, pair.axis);
        if !(mean_in_cone(&s1.mean, &a1, self.cos_alpha)
            && mean_in_cone(&s2.mean, &a2, self.cos_alpha))
        {
            return Err(0.0);
        }
        let bounds = PairBounds {
            first: self.bound(s1, &a1),
            second: self.bound(s2, &a2),
        };
        let most = bounds.most();
        if most < self.threshold {
            return Err(most);
        }
        Ok(bounds)
    }

    /// `bounds` of `pair` with each strip bound lowered to the radial strip's where that is
    /// lower ([`crate::probability::ConeProbability::radial_upper_bound`]): at a twelfth of a
    /// quadrature, for a pair whose P the ranking would need otherwise.
    pub fn refine(&self, points: &[SurfacePoint], pair: &Pair, bounds: &PairBounds) -> PairBounds {
        let refine = |bound: SideBound, s: &SurfacePoint, axis: Vector3<f64>| match bound {
            SideBound::Known(_) => bound,
            SideBound::AtMost(upper) => {
                SideBound::AtMost(upper.min(self.cone.radial_upper_bound(&s.mean, &s.var, &axis)))
            }
        };
        PairBounds {
            first: refine(bounds.first, &points[pair.first], -pair.axis),
            second: refine(bounds.second, &points[pair.second], pair.axis),
        }
    }

    /// P₁·P₂ of a pair whose `bounds` left it open, or a bound below P_thr as soon as one
    /// side's P and the other's bound rule it out: the first side's quadrature runs before the
    /// second's, which runs only when the first has not ruled the pair out.
    pub fn finish(&self, points: &[SurfacePoint], pair: &Pair, bounds: &PairBounds) -> f64 {
        let (s1, s2) = (&points[pair.first], &points[pair.second]);
        let p1 = self.value(bounds.first, s1, &-pair.axis);
        let most = p1 * bounds.second.most();
        if most < self.threshold {
            return most;
        }
        p1 * self.value(bounds.second, s2, &pair.axis)
    }

    /// P₁·P₂ of a pair of `points`, or a bound below P_thr as soon as the bounds rule it out
    /// ([`Self::bounds`], then [`Self::finish`]).
    pub fn pair(&self, points: &[SurfacePoint], pair: &Pair) -> f64 {
        match self.bounds(points, pair) {
            Ok(bounds) => self.finish(points, pair, &bounds),
            Err(most) => most,
        }
    }
}

/// What the cheap bounds say about the two sides of a pair.
#[derive(Debug, Clone, Copy)]
pub struct PairBounds {
    first: SideBound,
    second: SideBound,
}

impl PairBounds {
    /// The most P₁·P₂ can be.
    pub fn most(&self) -> f64 {
        self.first.most() * self.second.most()
    }

    /// True when the bounds are P itself (both sides' ball bounds within 1e-4 of 1).
    pub fn is_exact(&self) -> bool {
        matches!(
            (self.first, self.second),
            (SideBound::Known(_), SideBound::Known(_))
        )
    }
}

/// One side's P as the cheap bounds give it.
#[derive(Debug, Clone, Copy)]
enum SideBound {
    /// The ball lower bound, within 1e-4 of 1: it stands for P.
    Known(f64),
    /// The strip upper bound: P lies at or below it.
    AtMost(f64),
}

impl SideBound {
    /// The most P can be.
    fn most(self) -> f64 {
        match self {
            SideBound::Known(p) | SideBound::AtMost(p) => p,
        }
    }
}

/// What the start points gave.
#[derive(Debug, Default)]
pub struct Scored {
    /// Pairs formed.
    pub pairs: u32,
    /// The highest bound of a pair the bounds ruled out (0 when none was).
    pub highest_ruled_out: f64,
    /// The pairs whose bounds leave P ≥ P_thr open, with their bounds, in the order of their
    /// start points.
    pub open: Vec<(Pair, PairBounds)>,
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
    /// The pair of every start point (indices into `points`) and its bounds; with `threads`
    /// above 1, a helper thread below the stages scores runs of start points that this thread
    /// has not taken ([`runtime::helper::with_helper`]: this thread never waits for it). The
    /// runs' results are joined in order, so the result is the same with one thread or two.
    pub fn score(&self, starts: &[usize], threads: usize) -> Scored {
        if threads < 2 || starts.len() < 2 * STARTS_PER_ITEM {
            return self
                .score_run(starts, &AtomicBool::new(false))
                .expect("never stopped");
        }
        let runs: Vec<&[usize]> = starts.chunks(STARTS_PER_ITEM).collect();
        let parts = with_helper(runs.len(), &mut (), &mut (), |_, k, stop| {
            self.score_run(runs[k], stop)
        });
        let mut all = Scored::default();
        for part in parts {
            all.pairs += part.pairs;
            all.highest_ruled_out = all.highest_ruled_out.max(part.highest_ruled_out);
            all.open.extend(part.open);
        }
        all
    }

    /// The pairs of `starts`, or `None` once `stop` is found set before a start point.
    fn score_run(&self, starts: &[usize], stop: &AtomicBool) -> Option<Scored> {
        let mut out = Scored::default();
        for &i in starts {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            let Some(pair) = march(self.map, self.points, self.index, i, self.max_opening) else {
                continue;
            };
            out.pairs += 1;
            match self.sides.bounds(self.points, &pair) {
                Ok(bounds) => out.open.push((pair, bounds)),
                Err(most) => out.highest_ruled_out = out.highest_ruled_out.max(most),
            }
        }
        Some(out)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A surface point whose gradient points along `normal` with random length, tilt and
    /// variances of a few tenths of its length down to well-observed.
    pub(crate) fn random_point(rng: &mut ChaCha8Rng, normal: Vector3<f64>) -> SurfacePoint {
        let tilt = Vector3::from_fn(|_, _| rng.random_range(-0.45..0.45));
        let length = rng.random_range(0.5..1.5);
        SurfacePoint {
            position: Vector3::zeros(),
            mean: (normal + tilt) * length,
            var: Vector3::from_fn(|_, _| 10f64.powf(rng.random_range(-4.5..-1.0))),
        }
    }

    #[test]
    fn the_bounds_first_keep_every_pair_that_passes_and_its_p_bit_for_bit() {
        let sides = SideProbability::new(20f64.to_radians(), 0.6, (32, 24));
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut passing, mut ruled_out) = (0, 0);
        for _ in 0..3000 {
            let axis = Vector3::new(1.0, rng.random_range(-0.2..0.2), 0.0).normalize();
            let points = [random_point(&mut rng, -axis), random_point(&mut rng, axis)];
            let pair = Pair {
                first: 0,
                second: 1,
                axis,
                width: 0.05,
            };
            // Each side in full, then the product, as eq. 20 reads.
            let both = mean_in_cone(&points[0].mean, &-axis, sides.cos_alpha)
                && mean_in_cone(&points[1].mean, &axis, sides.cos_alpha);
            let full = if both {
                sides.side(&points[0], &-axis) * sides.side(&points[1], &axis)
            } else {
                0.0
            };
            let p = sides.pair(&points, &pair);
            if full >= sides.threshold() {
                assert_eq!(p.to_bits(), full.to_bits(), "{points:?}");
                passing += 1;
            } else {
                assert!(p < sides.threshold(), "{p} for {full}: {points:?}");
                ruled_out += 1;
            }
        }
        // Both outcomes are common among these cases.
        assert!(
            passing > 300 && ruled_out > 300,
            "{passing} pass, {ruled_out} do not"
        );
    }
}
