//! The cone probability's loops over quadrature nodes, in SIMD lanes: each node's term is
//! computed apart (with [`crate::lane_math`], which the compiler vectorizes, four nodes at a
//! time where the CPU has AVX2, detected at run time), then the terms are summed one by one in
//! node order. The portable build runs the same loops, two nodes at a time, to the same bits.

use crate::lane_math::{density, phi_between, sin_cos};

/// Terms computed at a time before they are summed in order.
const CHUNK: usize = 32;

/// One outer node's inner rule over θ, t₁ = r·sin θ (see [`crate::probability`]): the disk of
/// `radius` about the origin, t₁ ~ N(`m1`, `s1`²), t₂ | t₁ ~ N(`m2` + `c21`·(t₁ − `m1`), `s2`²),
/// θ over `mid` ± `half`, nodes with |t₁ − m1| ≥ `negligible_z`·s1 left out.
#[derive(Debug, Clone, Copy)]
pub struct DiskRule {
    /// The disk's radius u·tan α.
    pub radius: f64,
    /// E[t₁ | u].
    pub m1: f64,
    /// E[t₂ | u].
    pub m2: f64,
    /// σ of t₁ | u.
    pub s1: f64,
    /// σ of t₂ | t₁, u.
    pub s2: f64,
    /// E[t₂ | t₁, u] = m2 + c21 (t₁ − m1).
    pub c21: f64,
    /// The middle of θ's range.
    pub mid: f64,
    /// Half of θ's range.
    pub half: f64,
    /// Nodes this many σ or more from t₁'s mean are left out.
    pub negligible_z: f64,
}

/// A rule's term at one node.
trait NodeTerm {
    /// The term of node `x` (on [−1, 1]) with weight `w`.
    fn term(&self, x: f64, w: f64) -> f64;
}

impl NodeTerm for DiskRule {
    /// w·p(t₁)·P(t₂ in the chord)·(half chord)·half, 0 where t₁ is negligible.
    #[inline(always)]
    fn term(&self, x: f64, w: f64) -> f64 {
        let (sin, cos) = sin_cos(self.mid + self.half * x);
        let t1 = self.radius * sin;
        let z1 = (t1 - self.m1) / self.s1;
        let half_chord = self.radius * cos;
        let p1 = density(z1) / self.s1;
        let centre = self.m2 + self.c21 * (t1 - self.m1);
        let p2 = phi_between(
            (-half_chord - centre) / self.s2,
            (half_chord - centre) / self.s2,
        );
        let term = w * p1 * p2 * half_chord * self.half;
        if z1.abs() < self.negligible_z {
            term
        } else {
            0.0
        }
    }
}

impl DiskRule {
    /// Σ over the nodes (`x`, `w`) of their terms, in node order: the mass of t ∈ disk given u,
    /// as a sum over θ (times dt₁ = r·cos θ dθ).
    pub fn sum(&self, x: &[f64], w: &[f64]) -> f64 {
        sum_in_lanes(self, x, w)
    }
}

/// One strip |t| ≤ u·tan α of the strip bounds: t | u ~ N(`m0` + `k`·(u − μ_u), `s`²).
#[derive(Debug, Clone, Copy)]
pub struct Strip {
    /// E[t | u] at u = μ_u.
    pub m0: f64,
    /// Its slope in u.
    pub k: f64,
    /// σ of t | u.
    pub s: f64,
}

/// The outer rule over u ~ N(`mu`, `su`²) on `mid` ± `half`, the disk's radius `tan_alpha`·u,
/// nodes with |u − mu| ≥ `negligible_z`·su left out.
#[derive(Debug, Clone, Copy)]
pub struct StripRule<const N: usize> {
    /// The middle of u's range.
    pub mid: f64,
    /// Half of u's range.
    pub half: f64,
    /// u's mean.
    pub mu: f64,
    /// u's σ.
    pub su: f64,
    /// tan α.
    pub tan_alpha: f64,
    /// Nodes this many σ or more from u's mean are left out.
    pub negligible_z: f64,
    /// The strips.
    pub strips: [Strip; N],
}

/// Strip `j` of a [`StripRule`].
struct OneStrip<'a, const N: usize> {
    rule: &'a StripRule<N>,
    j: usize,
}

impl<const N: usize> NodeTerm for OneStrip<'_, N> {
    /// w·p(u)·P(|t| ≤ u·tan α | u), 0 where u is negligible.
    #[inline(always)]
    fn term(&self, x: f64, w: f64) -> f64 {
        let rule = self.rule;
        let u = rule.mid + rule.half * x;
        let zu = (u - rule.mu) / rule.su;
        let pu = w * density(zu) / rule.su;
        let radius = u * rule.tan_alpha;
        let strip = &rule.strips[self.j];
        let m = strip.m0 + strip.k * (u - rule.mu);
        let term = pu * phi_between((-radius - m) / strip.s, (radius - m) / strip.s);
        if zu.abs() < rule.negligible_z {
            term
        } else {
            0.0
        }
    }
}

impl<const N: usize> StripRule<N> {
    /// Per strip, Σ over the nodes (`x`, `w`) of their terms, in node order.
    pub fn sums(&self, x: &[f64], w: &[f64]) -> [f64; N] {
        std::array::from_fn(|j| sum_in_lanes(&OneStrip { rule: self, j }, x, w))
    }
}

/// [`sum_terms`] compiled for AVX2 where the CPU has it (detected at run time), else for the
/// baseline: the same bits either way.
fn sum_in_lanes(rule: &impl NodeTerm, x: &[f64], w: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if crate::point_lanes::avx2() {
        // SAFETY: the CPU has AVX2 (detected above).
        return unsafe { sum_terms_avx2(rule, x, w) };
    }
    sum_terms(rule, x, w)
}

/// [`sum_terms`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sum_terms_avx2(rule: &impl NodeTerm, x: &[f64], w: &[f64]) -> f64 {
    sum_terms(rule, x, w)
}

/// Σ of `rule`'s terms at the nodes (xᵢ, wᵢ) in node order; the terms computed CHUNK at a time
/// in a loop of their own, which the compiler vectorizes (each is independent), and only their
/// sum in sequence.
#[inline(always)]
fn sum_terms(rule: &impl NodeTerm, x: &[f64], w: &[f64]) -> f64 {
    assert_eq!(x.len(), w.len(), "a node without its weight");
    let mut total = 0.0;
    let mut terms = [0.0; CHUNK];
    for (x, w) in x.chunks(CHUNK).zip(w.chunks(CHUNK)) {
        let terms = &mut terms[..x.len()];
        for ((t, &x), &w) in terms.iter_mut().zip(x).zip(w) {
            *t = rule.term(x, w);
        }
        for &t in terms.iter() {
            total += t;
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Random rules: nodes on [−1, 1] with positive weights, laws from narrow to wide.
    fn nodes(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> (Vec<f64>, Vec<f64>) {
        (0..n)
            .map(|_| (rng.random_range(-1.0..1.0), rng.random_range(0.0..0.2)))
            .unzip()
    }

    fn disk(rng: &mut rand_chacha::ChaCha8Rng) -> DiskRule {
        let radius: f64 = rng.random_range(0.05..0.6);
        let s1 = 10f64.powf(rng.random_range(-3.0..0.0));
        let m1 = rng.random_range(-0.7..0.7);
        let lo = ((m1 - 8.0 * s1) / radius).clamp(-1.0, 1.0).asin();
        let hi = ((m1 + 8.0 * s1) / radius).clamp(-1.0, 1.0).asin();
        DiskRule {
            radius,
            m1,
            m2: rng.random_range(-0.7..0.7),
            s1,
            s2: 10f64.powf(rng.random_range(-3.0..0.0)),
            c21: rng.random_range(-1.0..1.0),
            mid: 0.5 * (hi + lo),
            half: 0.5 * (hi - lo),
            negligible_z: 6.0,
        }
    }

    /// The plain definition with the C library's functions, term by term.
    fn disk_plain(d: &DiskRule, x: &[f64], w: &[f64]) -> f64 {
        let phi = |v: f64| 0.5 * crate::probability::erfc(-v / std::f64::consts::SQRT_2);
        let mut total = 0.0;
        for (&x, &w) in x.iter().zip(w) {
            let (sin, cos) = (d.mid + d.half * x).sin_cos();
            let t1 = d.radius * sin;
            let z1 = (t1 - d.m1) / d.s1;
            if z1.abs() >= d.negligible_z {
                continue;
            }
            let half_chord = d.radius * cos;
            let p1 = (-0.5 * z1 * z1).exp() / (2.0 * std::f64::consts::PI).sqrt() / d.s1;
            let centre = d.m2 + d.c21 * (t1 - d.m1);
            let p2 = phi((half_chord - centre) / d.s2) - phi((-half_chord - centre) / d.s2);
            total += w * p1 * p2 * half_chord * d.half;
        }
        total
    }

    #[test]
    fn the_lanes_sum_the_disk_as_the_c_library_does_and_the_same_in_every_build() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut kept = 0;
        for case in 0..2000 {
            let d = disk(&mut rng);
            // Rules shorter and longer than a chunk.
            let (x, w) = nodes(&mut rng, [24, 7, 33, 70][case % 4]);
            let (got, plain) = (d.sum(&x, &w), disk_plain(&d, &x, &w));
            // Each term within ~1e-15 of its mass: the terms scale with 1/s1.
            let scale = w.iter().sum::<f64>() * d.half * d.radius / d.s1;
            assert!(
                (got - plain).abs() <= 1e-14 * scale,
                "case {case}: {got} against {plain} ({d:?})"
            );
            assert_eq!(
                got.to_bits(),
                sum_terms(&d, &x, &w).to_bits(),
                "case {case}"
            );
            kept += usize::from(plain > 0.0);
        }
        assert!(kept > 1000, "only {kept} rules with mass");
    }

    #[test]
    fn the_lanes_sum_the_strips_as_the_c_library_does_and_the_same_in_every_build() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let phi = |v: f64| 0.5 * crate::probability::erfc(-v / std::f64::consts::SQRT_2);
        for case in 0..2000 {
            let su = 10f64.powf(rng.random_range(-3.0..0.0));
            let mu = rng.random_range(-0.2..1.2);
            let (lo, hi) = ((mu - 8.0 * su).max(0.0), mu + 8.0 * su);
            let strip = |rng: &mut rand_chacha::ChaCha8Rng| Strip {
                m0: rng.random_range(-0.5..0.5),
                k: rng.random_range(-1.0..1.0),
                s: 10f64.powf(rng.random_range(-3.0..0.0)),
            };
            let rule = StripRule {
                mid: 0.5 * (hi + lo),
                half: 0.5 * (hi - lo),
                mu,
                su,
                tan_alpha: 20f64.to_radians().tan(),
                negligible_z: 6.0,
                strips: [strip(&mut rng), strip(&mut rng)],
            };
            let (x, w) = nodes(&mut rng, [32, 5, 40][case % 3]);
            let got = rule.sums(&x, &w);
            for (j, s) in rule.strips.iter().enumerate() {
                let mut plain = 0.0;
                for (&x, &w) in x.iter().zip(&w) {
                    let u = rule.mid + rule.half * x;
                    let zu = (u - mu) / su;
                    if zu.abs() >= 6.0 {
                        continue;
                    }
                    let pu = w * (-0.5 * zu * zu).exp() / (2.0 * std::f64::consts::PI).sqrt() / su;
                    let (r, m) = (u * rule.tan_alpha, s.m0 + s.k * (u - mu));
                    plain += pu * (phi((r - m) / s.s) - phi((-r - m) / s.s));
                }
                let scale = w.iter().sum::<f64>() / su;
                assert!(
                    (got[j] - plain).abs() <= 1e-14 * scale,
                    "case {case} strip {j}: {} against {plain}",
                    got[j]
                );
            }
            let portable: [f64; 2] =
                std::array::from_fn(|j| sum_terms(&OneStrip { rule: &rule, j }, &x, &w));
            assert_eq!(
                got.map(f64::to_bits),
                portable.map(f64::to_bits),
                "case {case}"
            );
        }
    }
}
