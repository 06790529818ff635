//! The per-voxel update of the probabilistic TSDF (paper eqs. 2–6).
//!
//! Choices the paper leaves open (see `../shared/paper/NOTES.md` §1):
//! - **Measurement**: the projective signed distance x = (depth at the voxel's pixel, nearest
//!   pixel) − (the voxel's depth along the optical axis). Voxels with x < −truncation are not
//!   updated (they lie behind the surface); x is clipped to +truncation (free space, stored as
//!   μ̂ = +truncation with W > 0). Pixels at grazing incidence (θ > 78°) or on depth edges are
//!   no measurement for the band and behind it (see `frame::MIN_COS_INCIDENCE`); free-space
//!   measurements use σ_s at normal incidence, since the angle term matters only near grazing
//!   and computing normals for every pixel cost more than all the fusion. Scaling x by cos θ towards a Euclidean
//!   distance was tried and measured worse on a sphere: it pulls far-side voxels into the band.
//! - **Unobserved voxels** have W = 0; their τ̂², v hold the priors τ₀², v₀ so that the first
//!   update needs no branch on initialisation.
//! - **First observation**: μ̂ = x, W = ρ; τ̂², v keep their priors (one sample says nothing
//!   about scatter).
//! - **Innovation before the update**: x′ = x − μ̂ uses μ̂ before this measurement moves it
//!   (afterwards the first residual would be zero and τ̂ biased low).
//! - **τ̂² update** (eqs. 3–6) β = v / (2(τ̂² + σ_s² + 1/W)² + v) with the previous τ̂² and W;
//!   τ̂² ← β(x′² − σ_s² − 1/W) + (1 − β)τ̂², clamped at ≥ 0; v ← (1 − β)v. The paper writes
//!   x′² − σ_s²; the innovation x′ also carries the variance 1/W of μ̂ itself, which makes the
//!   paper's form biased high by 1/W (a factor 2 at the second observation) — measured: τ̂
//!   35 % too high after 30 frames. It runs only where x is not clipped (|x| < truncation): a
//!   clipped free-space value carries no scatter information.
//! - **Priors** τ₀ = 0.9, v₀ = 0.0375 (Table I) in `integrator.noise_unit_m` (default mm, so
//!   τ₀ is comparable with σ_s ≈ 1–2 mm). With these the first β is about 0.003–0.03: the prior
//!   is worth tens to hundreds of observations and τ̂ moves slowly within an episode, while 1/W
//!   still grows faster on noisy surfaces (measured by `pcag map export`). A larger v₀ makes τ̂
//!   adapt within tens of frames (the noise-learning test uses 100 mm⁴).
//! - **Weight** ρ = 1/(σ_s² + τ̂²) (eq. 2) with the τ̂² before this measurement. Behind the
//!   surface (x < −1 voxel) the weight falls linearly to 0 at −truncation (as Voxblox does):
//!   there a projective distance is the distance to the *front* surface along the ray, which
//!   near silhouettes of curved objects is far from the true distance; measured on a sphere it
//!   moved zero crossings by up to 2 mm without the drop-off. The τ̂² update uses σ_s² itself.
//! - **Free space** (x clipped to +truncation) says only that the ray passed the voxel by more
//!   than the truncation; beside a silhouette the voxel can still be close to the surface. Its
//!   variance is multiplied by `free_space_variance_factor` (default 10) so that views that
//!   see a surface outweigh views that pass beside it.

use wire::grid::Voxel;

/// Parameters of the update, in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionParams {
    /// Truncation distance, m.
    pub truncation: f32,
    /// Prior τ₀², m².
    pub tau2_prior: f32,
    /// Prior v₀, m⁴.
    pub v_prior: f32,
    /// Smallest σ_s² used, m², so that a noiseless model cannot make a weight infinite.
    pub min_sigma2: f32,
    /// Variance factor (≥ 1) of clipped free-space measurements (x ≥ truncation).
    pub free_space_variance_factor: f32,
    /// Distance behind the surface (m, ≥ 0) from which a measurement's weight falls linearly to
    /// zero at −truncation.
    pub dropoff_start: f32,
}

impl FusionParams {
    /// From the configuration: truncation in voxels, τ₀ and v₀ in `noise_unit_m`.
    pub fn from_config(c: &config::IntegratorConfig) -> Self {
        let voxel = c.volume_side_m / c.resolution as f64;
        let unit = c.noise_unit_m;
        Self {
            truncation: (c.truncation_voxels * voxel) as f32,
            tau2_prior: ((c.tau0 * unit).powi(2)) as f32,
            v_prior: (c.v0 * unit.powi(4)) as f32,
            min_sigma2: 1e-10,
            dropoff_start: voxel as f32,
            free_space_variance_factor: c.free_space_variance_factor as f32,
        }
    }

    /// The state of a voxel that was never observed.
    pub fn unobserved(&self) -> Voxel {
        Voxel {
            mu: self.truncation,
            weight: 0.0,
            tau2: self.tau2_prior,
            v: self.v_prior,
        }
    }
}

/// Fuses one measurement `x` (m, already ≥ −truncation) with sensor variance `sigma2` (m²).
#[inline(always)]
pub fn fuse(voxel: &mut Voxel, x: f32, sigma2: f32, p: &FusionParams) {
    let x = x.min(p.truncation);
    let sigma2 = sigma2.max(p.min_sigma2);
    // With s = σ_s² + τ̂²: ρ = 1/s and the gain ρ/(W + ρ) = 1/(1 + W·s). One division gives both:
    // q = 1/(s·(1 + W·s)), ρ = q·(1 + W·s), gain = q·s.
    let mut s = sigma2 + voxel.tau2;
    if x >= p.truncation {
        s *= p.free_space_variance_factor;
    } else if x < -p.dropoff_start {
        // Behind the surface the variance grows linearly to infinity at −truncation.
        s *= (p.truncation - p.dropoff_start) / (p.truncation + x).max(1e-9);
    }
    let ws1 = 1.0 + voxel.weight * s;
    let q = 1.0 / (s * ws1);
    let rho = q * ws1;
    if voxel.weight <= 0.0 {
        voxel.mu = x;
        voxel.weight = rho;
        return;
    }
    let innovation = x - voxel.mu;
    let prior_weight = voxel.weight;
    voxel.mu += q * s * innovation;
    voxel.weight += rho;
    if x < p.truncation && x > -p.truncation {
        // The innovation's variance is σ_s² + τ² + 1/W (the estimate's own variance).
        let known = sigma2 + 1.0 / prior_weight;
        let total = voxel.tau2 + known;
        let beta = voxel.v / (2.0 * total * total + voxel.v);
        voxel.tau2 =
            (beta * (innovation * innovation - known) + (1.0 - beta) * voxel.tau2).max(0.0);
        voxel.v *= 1.0 - beta;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Parameters of these tests: 80³ voxels of 3.75 mm, plain free-space update.
    pub(crate) fn params() -> FusionParams {
        FusionParams {
            truncation: 0.015,
            tau2_prior: 0.9e-3f32.powi(2),
            v_prior: 0.0375e-12,
            min_sigma2: 1e-10,
            dropoff_start: 0.00375,
            free_space_variance_factor: 1.0,
        }
    }

    #[test]
    fn first_observation_takes_the_measurement_and_keeps_the_priors() {
        let p = params();
        let mut v = p.unobserved();
        fuse(&mut v, 0.004, 1e-6, &p);
        assert_eq!(v.mu, 0.004);
        assert!((v.weight - 1.0 / (1e-6 + p.tau2_prior)).abs() < 1.0);
        assert_eq!((v.tau2, v.v), (p.tau2_prior, p.v_prior));
    }

    #[test]
    fn equal_measurements_keep_the_mean_and_grow_the_weight() {
        let p = params();
        let mut v = p.unobserved();
        for _ in 0..10 {
            fuse(&mut v, 0.002, 1e-6, &p);
        }
        assert!((v.mu - 0.002).abs() < 1e-7);
        assert!(v.weight > 9.0 / (1e-6 + p.tau2_prior));
        assert!(v.tau2 < p.tau2_prior, "no scatter observed, τ̂² must fall");
    }

    #[test]
    fn free_space_is_clipped_and_does_not_touch_the_noise_estimate() {
        let p = params();
        let mut v = p.unobserved();
        fuse(&mut v, 0.1, 1e-6, &p);
        fuse(&mut v, 0.1, 1e-6, &p);
        assert_eq!(v.mu, p.truncation);
        assert_eq!(v.tau2, p.tau2_prior);
    }
}
