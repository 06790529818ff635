//! The recursive per-voxel update against a direct implementation of eqs. 2–6 (with the
//! choices documented in `integrator::fusion`): μ̂ and W as the batch inverse-variance weighted
//! mean of all measurements (eq. 2), τ̂² and v by the estimator of eqs. 3–6 with the variance
//! update in its general form v ← (1 − β)²v + β²R (which equals (1 − β)v only at the optimal β).

use integrator::fusion::{fuse, FusionParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn the_recursive_state_matches_the_direct_equations() {
    let p = FusionParams {
        truncation: 0.015,
        tau2_prior: (0.9e-3f32).powi(2),
        v_prior: 1e-10,
        min_sigma2: 1e-10,
        dropoff_start: 0.00375,
        free_space_variance_factor: 1.0,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    // In-band measurements in front of the surface (no drop-off, no clipping).
    let seq: Vec<(f64, f64)> = (0..25)
        .map(|_| {
            (
                rng.random_range(-0.003..0.008),
                rng.random_range(1.0e-6..4.0e-6),
            )
        })
        .collect();

    let mut voxel = p.unobserved();
    for &(x, s2) in &seq {
        fuse(&mut voxel, x as f32, s2 as f32, &p);
    }

    // Direct: weights with the τ̂² of their time, μ̂ as the weighted mean of the batch.
    let (mut tau2, mut v) = (p.tau2_prior as f64, p.v_prior as f64);
    let (mut sum_w, mut sum_wx) = (0.0f64, 0.0f64);
    for (i, &(x, s2)) in seq.iter().enumerate() {
        let rho = 1.0 / (s2 + tau2);
        if i > 0 {
            let mu_prev = sum_wx / sum_w;
            let known = s2 + 1.0 / sum_w;
            let r = 2.0 * (tau2 + known).powi(2);
            let beta = v / (r + v);
            let innovation = x - mu_prev;
            tau2 = (beta * (innovation * innovation - known) + (1.0 - beta) * tau2).max(0.0);
            v = (1.0 - beta).powi(2) * v + beta * beta * r;
        }
        sum_w += rho;
        sum_wx += rho * x;
    }
    let mu = sum_wx / sum_w;
    assert!(
        (tau2 - p.tau2_prior as f64).abs() > 0.1 * p.tau2_prior as f64,
        "τ̂² must have moved"
    );
    assert!(v < 0.5 * p.v_prior as f64, "v must have shrunk");
    let rel = |a: f32, b: f64| ((a as f64 - b) / b).abs();
    assert!(
        rel(voxel.weight, sum_w) < 1e-6,
        "W {} vs {}",
        voxel.weight,
        sum_w
    );
    assert!(
        (voxel.mu as f64 - mu).abs() < 1e-6 * p.truncation as f64,
        "μ {} vs {}",
        voxel.mu,
        mu
    );
    assert!(
        rel(voxel.tau2, tau2) < 1e-6,
        "τ² {} vs {}",
        voxel.tau2,
        tau2
    );
    assert!(rel(voxel.v, v) < 1e-6, "v {} vs {}", voxel.v, v);
    eprintln!(
        "relative errors: W {:.1e}, μ {:.1e}, τ² {:.1e}, v {:.1e}",
        rel(voxel.weight, sum_w),
        rel(voxel.mu, mu),
        rel(voxel.tau2, tau2),
        rel(voxel.v, v)
    );
}
