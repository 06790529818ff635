//! The probability that a Gaussian gradient lies in a friction cone (NOTES.md §5).
//!
//! P = mass of N(μ, Σ) inside the cone of half-angle α about the unit axis a, with g·a > 0 (the
//! quadratic form alone would also accept the mirror cone). In a frame whose third axis is a,
//! g = (t₁, t₂, u) and the condition is u > 0 and |t| ≤ u·tan α. The evaluator integrates
//! exactly that: Gauss–Legendre over u (on μ_u ± 8σ_u, cut at 0), Gauss–Legendre over t₁ after
//! t₁ = r·sin θ (which removes the square-root end points of the chord), on the part of the disk
//! within 8σ of t₁'s conditional mean, and the normal CDF for t₂ given t₁ and u in closed form.

use crate::lane_math::density;
use crate::quadrature_lanes::{DiskRule, Strip, StripRule};
use nalgebra::{Matrix3, Vector3};

/// The complementary error function of the C library (C99 `erfc`, in the libm that the
/// standard library links on every Unix), accurate to about an ulp: for the ball bound and the
/// closed form; the quadratures take Φ from [`crate::lane_math`], whose loops vectorize.
pub fn erfc(x: f64) -> f64 {
    unsafe extern "C" {
        #[link_name = "erfc"]
        fn c_erfc(x: f64) -> f64;
    }
    // SAFETY: a pure function of one double, defined for every input (NaN and ±∞ included).
    unsafe { c_erfc(x) }
}

/// Standard normal CDF, by [`erfc`].
pub fn phi(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// Quadrature nodes (of u, and of t₁ given u) this many standard deviations or more from their
/// law's mean are left out of [`ConeProbability::probability`]: the rules span ±8σ, and the
/// mass beyond ±6σ is 2e-9, so P loses at most that for each rule. Where u's range is not cut
/// at 0, that is 14 of the outer rule's 32 nodes. The strip bounds
/// ([`ConeProbability::upper_bound`], [`ConeProbability::radial_upper_bound`]) leave out the
/// same nodes of u, so each stays a bound of P node by node; over every map of a lockstep run
/// that made the steps' sum 0.945 of keeping them in the bounds (the slowest tenth 0.905).
const NEGLIGIBLE_Z: f64 = 6.0;

/// Closed form for isotropic Σ = σ²I with the axis along the mean, κ = |μ|/σ:
/// P = Φ(κ) − cos α · exp(−½κ² sin²α) · Φ(κ cos α).
pub fn isotropic_on_axis(kappa: f64, alpha: f64) -> f64 {
    phi(kappa)
        - alpha.cos()
            * (-0.5 * kappa * kappa * alpha.sin().powi(2)).exp()
            * phi(kappa * alpha.cos())
}

/// Gauss–Legendre nodes and weights on [−1, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct GaussLegendre {
    /// Nodes.
    pub x: Vec<f64>,
    /// Weights.
    pub w: Vec<f64>,
}

impl GaussLegendre {
    /// The `n`-point rule (Newton iteration on the Legendre polynomial from Chebyshev guesses).
    pub fn new(n: usize) -> Self {
        let mut x = vec![0.0; n];
        let mut w = vec![0.0; n];
        for i in 0..n {
            let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, z);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                let pn = if n == 1 { z } else { p1 };
                let pm = if n == 1 { 1.0 } else { p0 };
                dp = n as f64 * (z * pn - pm) / (z * z - 1.0);
                let dz = pn / dp;
                z -= dz;
                if dz.abs() < 1e-15 {
                    break;
                }
            }
            x[i] = z;
            w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
        }
        Self { x, w }
    }
}

/// The accurate evaluator for general diagonal Σ (nested quadrature).
#[derive(Debug, Clone)]
pub struct ConeProbability {
    outer: GaussLegendre,
    inner: GaussLegendre,
    tan_alpha: f64,
    /// Nodes this many σ or more from the mean are skipped ([`NEGLIGIBLE_Z`]).
    negligible_z: f64,
}

/// Variances below this are raised to it (a voxel observed with an enormous weight).
const MIN_VARIANCE: f64 = 1e-18;

impl ConeProbability {
    /// Cone half-angle `alpha` (rad), `outer` × `inner` nodes (32 × 24 keeps the error below
    /// 1e-4 on the reference cases; a test checks 1e-3).
    pub fn new(alpha: f64, outer: usize, inner: usize) -> Self {
        Self {
            outer: GaussLegendre::new(outer),
            inner: GaussLegendre::new(inner),
            tan_alpha: alpha.tan(),
            negligible_z: NEGLIGIBLE_Z,
        }
    }

    /// The same rules with every node kept: the quadrature the skipped nodes are measured
    /// against.
    #[cfg(test)]
    fn every_node(mut self) -> Self {
        self.negligible_z = f64::INFINITY;
        self
    }

    /// P(g in the cone about the unit `axis`), g ~ N(`mean`, diag(`var`)).
    pub fn probability(&self, mean: &Vector3<f64>, var: &Vector3<f64>, axis: &Vector3<f64>) -> f64 {
        let Some(q) = Conditionals::new(mean, var, axis) else {
            return 0.0;
        };
        let (half_u, mid_u) = (0.5 * (q.hi - q.lo), 0.5 * (q.hi + q.lo));
        let mut total = 0.0;
        for (xu, wu) in self.outer.x.iter().zip(&self.outer.w) {
            let u = mid_u + half_u * xu;
            let zu = (u - q.mu) / q.su;
            if zu.abs() >= self.negligible_z {
                continue;
            }
            let pu = density(zu) / q.su;
            let radius = u * self.tan_alpha;
            let m1 = q.m.x + q.k1 * (u - q.mu);
            // t₁ = r·sin θ over the part of the chord range where t₁'s density is not negligible.
            let t_lo = ((m1 - 8.0 * q.s1) / radius).clamp(-1.0, 1.0);
            let t_hi = ((m1 + 8.0 * q.s1) / radius).clamp(-1.0, 1.0);
            if t_hi <= t_lo {
                continue;
            }
            let (th_lo, th_hi) = (t_lo.asin(), t_hi.asin());
            let disk = DiskRule {
                radius,
                m1,
                m2: q.m.y + q.k2 * (u - q.mu),
                s1: q.s1,
                s2: q.s2,
                c21: q.c21,
                mid: 0.5 * (th_hi + th_lo),
                half: 0.5 * (th_hi - th_lo),
                negligible_z: self.negligible_z,
            };
            total += wu * pu * disk.sum(&self.inner.x, &self.inner.w);
        }
        (total * half_u).clamp(0.0, 1.0)
    }

    /// An upper bound on [`Self::probability`] at a thirtieth of its cost: the disk |t| ≤ u·tan α
    /// lies inside each strip |tᵢ| ≤ u·tan α, whose mass given u is a difference of Φ, so the
    /// smaller strip's mass bounds P (one quadrature over u).
    pub fn upper_bound(&self, mean: &Vector3<f64>, var: &Vector3<f64>, axis: &Vector3<f64>) -> f64 {
        let Some(q) = Conditionals::new(mean, var, axis) else {
            return 0.0;
        };
        let [first, second] = self.strips(&q, [(q.m.x, q.k1, q.s1), (q.m.y, q.k2, q.s2u)]);
        (first.min(second) * 0.5 * (q.hi - q.lo)).clamp(0.0, 1.0)
    }

    /// An upper bound on [`Self::probability`] from one strip across the disk, the one
    /// perpendicular to the mean's direction in it: where the mean lies off the axis, the rim
    /// it nears is close to that strip's edge, so the bound is near P when the spread is small
    /// against the disk, also where the mean's direction is diagonal to t₁ and t₂ and
    /// [`Self::upper_bound`] is near 1. One quadrature over u, as that one's.
    pub fn radial_upper_bound(
        &self,
        mean: &Vector3<f64>,
        var: &Vector3<f64>,
        axis: &Vector3<f64>,
    ) -> f64 {
        let Some(q) = Conditionals::new(mean, var, axis) else {
            return 0.0;
        };
        let off_axis = q.m.x.hypot(q.m.y);
        let (w1, w2) = if off_axis > 0.0 {
            (q.m.x / off_axis, q.m.y / off_axis)
        } else {
            (1.0, 0.0)
        };
        // w·t | u: mean w·E[t | u]; variance w₁²σ₁² + 2 w₁w₂ Cov(t₁, t₂ | u) + w₂² Var(t₂ | u),
        // with Cov(t₁, t₂ | u) = c21 σ₁².
        let s11 = q.s1 * q.s1;
        let sw = (w1 * w1 * s11 + 2.0 * w1 * w2 * q.c21 * s11 + w2 * w2 * q.s2u * q.s2u)
            .max(MIN_VARIANCE)
            .sqrt();
        let (mw, kw) = (w1 * q.m.x + w2 * q.m.y, w1 * q.k1 + w2 * q.k2);
        let [strip] = self.strips(&q, [(mw, kw, sw)]);
        (strip * 0.5 * (q.hi - q.lo)).clamp(0.0, 1.0)
    }

    /// Per strip (E[t | u] at u = μ_u, its slope in u, σ of t | u), ∫ p(u)·P(|t| ≤ u·tan α | u)
    /// du over u's rule, before the factor of half u's range.
    fn strips<const N: usize>(&self, q: &Conditionals, strips: [(f64, f64, f64); N]) -> [f64; N] {
        StripRule {
            mid: 0.5 * (q.hi + q.lo),
            half: 0.5 * (q.hi - q.lo),
            mu: q.mu,
            su: q.su,
            tan_alpha: self.tan_alpha,
            negligible_z: self.negligible_z,
            strips: strips.map(|(m0, k, s)| Strip { m0, k, s }),
        }
        .sums(&self.outer.x, &self.outer.w)
    }
}

/// The gradient in the axis frame (t₁, t₂, u) and the conditional laws the evaluators need.
struct Conditionals {
    /// The mean in the axis frame.
    m: Vector3<f64>,
    /// u's mean and standard deviation, and the integration range of u.
    mu: f64,
    su: f64,
    lo: f64,
    hi: f64,
    /// E[tᵢ | u] = mᵢ + kᵢ (u − μ_u).
    k1: f64,
    k2: f64,
    /// σ of t₁ | u; of t₂ | t₁, u (with E[t₂ | t₁, u] = … + c21 (t₁ − E[t₁ | u])); of t₂ | u.
    s1: f64,
    s2: f64,
    c21: f64,
    s2u: f64,
}

impl Conditionals {
    /// `None` when u > 0 has no mass within 8 σ.
    fn new(mean: &Vector3<f64>, var: &Vector3<f64>, axis: &Vector3<f64>) -> Option<Self> {
        let a = axis.normalize();
        let helper = if a.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let e1 = a.cross(&helper).normalize();
        let e2 = a.cross(&e1);
        let r = Matrix3::from_rows(&[e1.transpose(), e2.transpose(), a.transpose()]);
        let m = r * mean;
        let c = r * Matrix3::from_diagonal(&var.map(|v| v.max(MIN_VARIANCE))) * r.transpose();
        // u = g·a; (t₁, t₂) | u; t₂ | t₁, u.
        let (mu, suu) = (m.z, c[(2, 2)]);
        let su = suu.sqrt();
        let hi = mu + 8.0 * su;
        if hi <= 0.0 {
            return None;
        }
        let lo = (mu - 8.0 * su).max(0.0);
        let k1 = c[(0, 2)] / suu;
        let k2 = c[(1, 2)] / suu;
        let s11 = (c[(0, 0)] - c[(0, 2)] * k1).max(MIN_VARIANCE);
        let s12 = c[(0, 1)] - c[(0, 2)] * k2;
        let s22 = (c[(1, 1)] - c[(1, 2)] * k2).max(MIN_VARIANCE);
        let c21 = s12 / s11;
        Some(Self {
            m,
            mu,
            su,
            lo,
            hi,
            k1,
            k2,
            s1: s11.sqrt(),
            s2: (s22 - s12 * c21).max(MIN_VARIANCE).sqrt(),
            c21,
            s2u: s22.sqrt(),
        })
    }
}

/// A lower bound on the cone probability: the mass of the ball around the mean that stays
/// inside the cone, under the largest variance (3-D χ tail). Cheap; exact enough to stand in
/// for P once it exceeds 1 − 1e-4.
pub fn ball_lower_bound(
    mean: &Vector3<f64>,
    var: &Vector3<f64>,
    axis: &Vector3<f64>,
    alpha: f64,
) -> f64 {
    let n = mean.norm();
    if n <= 0.0 {
        return 0.0;
    }
    let beta = (mean.dot(axis) / (n * axis.norm())).clamp(-1.0, 1.0).acos();
    if beta >= alpha {
        return 0.0;
    }
    let rho = n * (alpha - beta).sin();
    let k = rho / var.max().max(MIN_VARIANCE).sqrt();
    // P(|z| > k) for z ~ N(0, I₃).
    let tail = erfc(k / std::f64::consts::SQRT_2)
        + (2.0 / std::f64::consts::PI).sqrt() * k * (-0.5 * k * k).exp();
    (1.0 - tail).max(0.0)
}

/// True when the mean lies inside the cone: if it does not, a half-space through the cone's
/// apex separates the mean from the cone, so P ≤ ½ (an exact, cheap pre-filter for P ≥ P_thr > ½).
pub fn mean_in_cone(mean: &Vector3<f64>, axis: &Vector3<f64>, cos_alpha: f64) -> bool {
    let n = mean.norm();
    n > 0.0 && mean.dot(axis) >= cos_alpha * n * axis.norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn alpha() -> f64 {
        20f64.to_radians()
    }

    #[test]
    fn the_closed_form_gives_the_reference_values() {
        for (k, p) in [
            (1.0, 0.108978),
            (2.0, 0.255961),
            (3.0, 0.444884),
            (5.0, 0.782254),
            (10.0, 0.997291),
        ] {
            assert!((isotropic_on_axis(k, alpha()) - p).abs() < 1e-6, "κ {k}");
        }
    }

    #[test]
    fn quadrature_matches_the_closed_form_and_the_reference_values() {
        let eval = ConeProbability::new(alpha(), 32, 24);
        for k in [1.0, 2.0, 3.0, 5.0, 10.0] {
            let p = eval.probability(
                &Vector3::new(0.0, 0.0, k),
                &Vector3::repeat(1.0),
                &Vector3::z(),
            );
            assert!(
                (p - isotropic_on_axis(k, alpha())).abs() < 1e-3,
                "κ {k}: {p}"
            );
            // Any axis direction: rotate the case.
            let a = Vector3::new(1.0, -2.0, 0.5).normalize();
            let q = eval.probability(&(a * k), &Vector3::repeat(1.0), &a);
            assert!(
                (q - isotropic_on_axis(k, alpha())).abs() < 1e-3,
                "κ {k} rotated: {q}"
            );
        }
        let cases = [
            ([0.2, 0.1, 1.0], [0.01, 0.01, 0.01], 0.87452),
            ([0.35, 0.0, 1.0], [1e-3, 1e-3, 1e-3], 0.64556),
            ([0.3, 0.0, 1.0], [0.02, 0.005, 0.03], 0.64211),
            ([0.1, 0.25, 1.0], [0.04, 0.01, 0.002], 0.63844),
            ([0.5, 0.5, 0.3], [0.3, 0.1, 0.2], 0.02162),
        ];
        for (m, v, p) in cases {
            let got = eval.probability(&Vector3::from(m), &Vector3::from(v), &Vector3::z());
            assert!((got - p).abs() < 1e-3, "μ {m:?} Σ {v:?}: {got} vs {p}");
        }
    }

    #[test]
    fn quadrature_agrees_with_monte_carlo_on_random_cases() {
        let eval = ConeProbability::new(alpha(), 32, 24);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n01: Normal<f64> = Normal::new(0.0, 1.0).unwrap();
        for case in 0..12 {
            let axis = Vector3::new(
                n01.sample(&mut rng),
                n01.sample(&mut rng),
                n01.sample(&mut rng),
            )
            .normalize();
            let mean = axis * 1.0
                + Vector3::new(
                    n01.sample(&mut rng),
                    n01.sample(&mut rng),
                    n01.sample(&mut rng),
                ) * 0.2;
            let var: Vector3<f64> = Vector3::new(
                rand::Rng::random_range(&mut rng, 0.001..0.1),
                rand::Rng::random_range(&mut rng, 0.001..0.1),
                rand::Rng::random_range(&mut rng, 0.001..0.1),
            );
            let samples = 200_000;
            let cos_a = alpha().cos();
            let hits = (0..samples)
                .filter(|_| {
                    let g = Vector3::new(
                        mean.x + var.x.sqrt() * n01.sample(&mut rng),
                        mean.y + var.y.sqrt() * n01.sample(&mut rng),
                        mean.z + var.z.sqrt() * n01.sample(&mut rng),
                    );
                    g.dot(&axis) >= cos_a * g.norm()
                })
                .count();
            let mc = hits as f64 / samples as f64;
            let p = eval.probability(&mean, &var, &axis);
            // 4 standard errors of the Monte Carlo estimate, at least 2e-3.
            let tol = (4.0 * (mc * (1.0 - mc) / samples as f64).sqrt()).max(2e-3);
            assert!(
                (p - mc).abs() < tol,
                "case {case}: quadrature {p}, Monte Carlo {mc}"
            );
        }
    }

    #[test]
    fn the_ball_bound_never_exceeds_the_quadrature() {
        let eval = ConeProbability::new(alpha(), 32, 24);
        for (m, v) in [
            ([0.05, 0.0, 1.0], 1e-3),
            ([0.1, 0.1, 1.0], 1e-4),
            ([0.0, 0.0, 1.0], 1e-2),
            ([0.0, 0.0, 1.0], 1e-5),
        ] {
            let (m, v) = (Vector3::from(m), Vector3::repeat(v));
            let lb = ball_lower_bound(&m, &v, &Vector3::z(), alpha());
            let p = eval.probability(&m, &v, &Vector3::z());
            // The quadrature itself is good to ~1e-5 here.
            assert!(lb <= p + 1e-5, "bound {lb} above {p}");
        }
        let lb = ball_lower_bound(
            &Vector3::z(),
            &Vector3::repeat(1e-4),
            &Vector3::z(),
            alpha(),
        );
        assert!(lb > 0.9999, "a tight gradient on the axis: {lb}");
    }

    #[test]
    fn probability_falls_as_the_covariance_grows_and_the_mirror_cone_is_excluded() {
        let eval = ConeProbability::new(alpha(), 32, 24);
        let mean = Vector3::new(0.1, 0.0, 1.0);
        let mut last = 1.0;
        for s in [0.001, 0.01, 0.05, 0.1, 0.3, 1.0] {
            let p = eval.probability(&mean, &Vector3::repeat(s), &Vector3::z());
            assert!(p < last, "σ² {s}: {p} not below {last}");
            last = p;
        }
        // The mean pointing the other way: almost nothing in the cone (its mirror would hold it all).
        let p = eval.probability(&-mean, &Vector3::repeat(0.001), &Vector3::z());
        assert!(p < 1e-9, "{p}");
        assert!(mean_in_cone(&mean, &Vector3::z(), alpha().cos()));
        assert!(!mean_in_cone(
            &Vector3::new(0.5, 0.0, 1.0),
            &Vector3::z(),
            alpha().cos()
        ));
    }

    /// A random side for the bounds' tests: a mean of length up to about 1 tilted up to about
    /// 35° (some behind the cone), variances from 1e-4 to 0.3, an axis up to 17° off z: (mean,
    /// variances, axis).
    fn random_case(
        rng: &mut rand_chacha::ChaCha8Rng,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        use rand::Rng;
        let m = Vector3::new(
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.2..1.0),
        );
        let v = Vector3::from_fn(|_, _| 10f64.powf(rng.random_range(-4.0..-0.5)));
        let axis = Vector3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            1.0,
        );
        (m, v, axis)
    }

    #[test]
    fn the_radial_strip_bound_never_falls_below_the_quadrature_and_is_tight_off_axis() {
        use rand::SeedableRng;
        let eval = ConeProbability::new(alpha(), 32, 24);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut tighter = 0;
        for _ in 0..300 {
            let (m, v, axis) = random_case(&mut rng);
            let p = eval.probability(&m, &v, &axis);
            let radial = eval.radial_upper_bound(&m, &v, &axis);
            assert!(
                radial >= p - 1e-6 && radial <= 1.0,
                "bound {radial} against {p} for {m:?} {v:?} {axis:?}"
            );
            tighter += usize::from(radial < eval.upper_bound(&m, &v, &axis) - 1e-3);
        }
        assert!(
            tighter > 30,
            "tighter than the axis strips in {tighter} of 300"
        );
        // A small spread whose mean lies diagonally in the disk, 3σ inside the rim: the axis
        // strips leave about 1, the radial one is within 1e-3 of P.
        let axis = Vector3::z();
        let (tan, sigma) = (alpha().tan(), 0.03);
        let off = tan - 3.0 * sigma;
        let m = Vector3::new(off * 0.5f64.sqrt(), off * 0.5f64.sqrt(), 1.0);
        let v = Vector3::repeat(sigma * sigma);
        let (p, strips, radial) = (
            eval.probability(&m, &v, &axis),
            eval.upper_bound(&m, &v, &axis),
            eval.radial_upper_bound(&m, &v, &axis),
        );
        assert!(strips > 0.9999, "{strips}");
        assert!(p < 0.999 && radial - p < 1e-3, "P {p}, radial {radial}");
    }

    #[test]
    fn skipping_the_nodes_beyond_six_sigma_loses_less_than_1e_8_in_p_and_its_bounds() {
        use rand::SeedableRng;
        let eval = ConeProbability::new(alpha(), 32, 24);
        let every = ConeProbability::new(alpha(), 32, 24).every_node();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let (mut changed, mut bounds_changed) = (0, 0);
        for _ in 0..500 {
            let (m, v, axis) = random_case(&mut rng);
            let (p, full) = (
                eval.probability(&m, &v, &axis),
                every.probability(&m, &v, &axis),
            );
            // Every term is ≥ 0, so leaving some out can only lower P.
            assert!(
                p <= full && full - p < 1e-8,
                "{p} against {full} for {m:?} {v:?} {axis:?}"
            );
            changed += usize::from(p != full);
            // The strip bounds leave out the same nodes of u, as little.
            for (bound, all) in [
                (
                    eval.upper_bound(&m, &v, &axis),
                    every.upper_bound(&m, &v, &axis),
                ),
                (
                    eval.radial_upper_bound(&m, &v, &axis),
                    every.radial_upper_bound(&m, &v, &axis),
                ),
            ] {
                assert!(
                    bound <= all && all - bound < 1e-8,
                    "bound {bound} against {all} for {m:?} {v:?} {axis:?}"
                );
                bounds_changed += usize::from(bound != all);
            }
        }
        // The nodes are skipped in practice, not only in principle.
        assert!(changed > 100, "P changed in {changed} of 500");
        assert!(
            bounds_changed > 200,
            "bounds changed in {bounds_changed} of 1000"
        );
    }

    #[test]
    fn the_strip_bound_never_falls_below_the_quadrature() {
        use rand::SeedableRng;
        let eval = ConeProbability::new(alpha(), 32, 24);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut tight = 0;
        for _ in 0..200 {
            let (m, v, axis) = random_case(&mut rng);
            let p = eval.probability(&m, &v, &axis);
            let ub = eval.upper_bound(&m, &v, &axis);
            assert!(
                ub >= p - 1e-6,
                "bound {ub} below {p} for {m:?} {v:?} {axis:?}"
            );
            assert!(ub <= 1.0);
            if ub - p < 0.2 {
                tight += 1;
            }
        }
        // It only pays if it is close enough to rule most pairs out.
        assert!(tight > 100, "{tight} of 200 within 0.2");
    }
}
