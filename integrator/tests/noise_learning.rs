//! The paper's figure 2 as a test: a static camera sees two surfaces for 30 frames, one with an
//! extra surface noise σ_m and one without. τ̂ near the noisy surface converges towards σ_m,
//! near the clean one towards 0, and 1/W stays larger on the noisy surface.
//!
//! The priors are made weak (v₀ large) so that 30 frames can move τ̂: with Table I's v₀ the
//! prior is worth about 1/β₀ ≈ 100–500 observations (see the note on τ₀, v₀ units).

mod common;

use config::IntegratorConfig;
use integrator::{FrameView, TsdfVolume};
use nalgebra::Vector3;
use pcag_core::geometry::look_at;
use pcag_core::sensor::{Nguyen, SensorModel};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use wire::Intrinsics;

const W: usize = 320;
const H: usize = 240;
const SIGMA_M: f64 = 0.003;

#[test]
fn surface_noise_is_learned_per_voxel() {
    // v0 in mm⁴: a weak prior (Table I: 0.0375).
    let config = IntegratorConfig {
        v0: 100.0,
        ..IntegratorConfig::default()
    };
    let k = Intrinsics::from_vertical_fov(W as u32, H as u32, 55f64.to_radians());
    // The plane z = 0.05 seen from straight above; x < 0 is the noisy half.
    let height = 0.05;
    let target = Vector3::new(0.0, 0.0, height);
    let pose = look_at(&(target + Vector3::new(0.0, 0.0, 0.4)), &target);
    let mut volume = TsdfVolume::new(
        &config,
        [-0.05, -0.05, height - 0.01],
        [0.05, 0.05, height + 0.05],
    );
    let plane = common::plane(height);
    let clean = common::render(&pose, &k, W, H, &[&plane]);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let sigma = integrator::SigmaTable::for_sensor(&Nguyen);
    let unit = Normal::new(0.0, 1.0).unwrap();
    let mut depth = clean.clone();
    for _ in 0..30 {
        for v in 0..H {
            for u in 0..W {
                let i = v * W + u;
                let d = clean[i] as f64;
                let world_x =
                    (pose * nalgebra::Point3::new((u as f64 + 0.5 - k.cx) / k.fx * d, 0.0, d)).x;
                let sigma_s = Nguyen.axial_sigma(d, 0.0);
                let sigma = if world_x < 0.0 {
                    sigma_s.hypot(SIGMA_M)
                } else {
                    sigma_s
                };
                depth[i] = (d + sigma * unit.sample(&mut rng)) as f32;
            }
        }
        volume.integrate(
            &FrameView {
                width: W,
                height: H,
                intrinsics: k,
                camera_to_world: pose,
                depth: &depth,
            },
            &sigma,
        );
    }

    // Voxels within one voxel of the plane, well inside each half.
    let g = *volume.geometry();
    let n = g.side as usize;
    let (mut tau_noisy, mut tau_clean, mut var_noisy, mut var_clean) =
        (vec![], vec![], vec![], vec![]);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let c = g.voxel_centre(x, y, z);
                let vox = volume.voxel(x, y, z);
                if (c[2] - height).abs() > g.voxel_size || c[1].abs() > 0.04 || !vox.is_observed() {
                    continue;
                }
                let (tau, var) = ((vox.tau2 as f64).sqrt(), 1.0 / vox.weight as f64);
                if c[0] < -0.01 && c[0] > -0.05 {
                    tau_noisy.push(tau);
                    var_noisy.push(var);
                } else if c[0] > 0.01 && c[0] < 0.05 {
                    tau_clean.push(tau);
                    var_clean.push(var);
                }
            }
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(tau_noisy.len() > 100 && tau_clean.len() > 100);
    let (tn, tc) = (mean(&tau_noisy), mean(&tau_clean));
    eprintln!(
        "mean τ̂ noisy {:.3} mm, clean {:.3} mm, σ_m {:.3} mm",
        tn * 1e3,
        tc * 1e3,
        SIGMA_M * 1e3
    );
    assert!(
        (tn - SIGMA_M).abs() < 0.25 * SIGMA_M,
        "τ̂ on the noisy surface {tn} vs σ_m {SIGMA_M}"
    );
    assert!(
        tc < 0.25 * SIGMA_M,
        "τ̂ on the clean surface {tc} should approach 0"
    );
    assert!(
        mean(&var_noisy) > 2.0 * mean(&var_clean),
        "1/W must be larger where the surface is noisy"
    );
}
