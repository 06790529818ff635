//! Two threads fuse a frame into the same map as one, bit for bit: every voxel, every block's
//! version and the pass's counts, frame after frame, for views of a plane and a sphere from
//! afar, from around, and from so close that part of the grid lies behind the camera.

mod common;

use common::{plane, render, sphere};
use config::IntegratorConfig;
use integrator::{FrameView, TsdfVolume};
use nalgebra::Vector3;
use pcag_core::geometry::look_at;
use pcag_core::sensor::Nguyen;
use rand::{Rng, SeedableRng};
use wire::Intrinsics;

const W: usize = 640;
const H: usize = 480;

fn volume(threads: u32, box_min: [f64; 3], box_max: [f64; 3]) -> TsdfVolume {
    let config = IntegratorConfig {
        threads,
        ..IntegratorConfig::default()
    };
    TsdfVolume::new(&config, box_min, box_max)
}

#[test]
fn two_threads_fuse_the_map_of_one_bit_for_bit() {
    let k = Intrinsics::from_vertical_fov(W as u32, H as u32, 55f64.to_radians());
    let centre = Vector3::new(0.0, 0.0, 0.06);
    let (p, s) = (plane(0.0), sphere(centre, 0.05));
    let (box_min, box_max) = ([-0.05, -0.05, 0.01], [0.05, 0.05, 0.11]);
    let (mut one, mut two) = (volume(1, box_min, box_max), volume(2, box_min, box_max));
    let sigma = integrator::SigmaTable::for_sensor(&Nguyen);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut eyes = vec![Vector3::new(0.01, 0.0, 0.5), Vector3::new(0.02, 0.01, 0.17)];
    for k in 0..6 {
        let phi = k as f64 * std::f64::consts::TAU / 6.0;
        eyes.push(centre + Vector3::new(0.3 * phi.cos(), 0.3 * phi.sin(), 0.3));
    }
    let mut changed = 0;
    for eye in eyes {
        let pose = look_at(&eye, &centre);
        let mut depth = render(&pose, &k, W, H, &[&p, &s]);
        // Noise, so that the noise estimates move too, and a few holes.
        for d in &mut depth {
            *d += rng.random_range(-0.002..0.002);
            if rng.random_bool(0.01) {
                *d = f32::NAN;
            }
        }
        let frame = FrameView {
            width: W,
            height: H,
            intrinsics: k,
            camera_to_world: pose,
            depth: &depth,
        };
        let (a, b) = (one.integrate(&frame, &sigma), two.integrate(&frame, &sigma));
        assert_eq!(a, b, "the pass's counts, eye {eye:?}");
        assert!(a.voxels_updated > 0, "eye {eye:?} updated nothing");
        changed += a.blocks_changed;
        assert_eq!(one.block_versions(), two.block_versions(), "eye {eye:?}");
        let bits = |v: &TsdfVolume| {
            v.voxels()
                .iter()
                .map(|x| [x.mu, x.weight, x.tau2, x.v].map(f32::to_bits))
                .collect::<Vec<_>>()
        };
        assert!(bits(&one) == bits(&two), "voxels differ after eye {eye:?}");
    }
    assert!(changed > 1000, "only {changed} block changes in all");
}
