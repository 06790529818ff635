//! With noise-free depth, a plane and a sphere seen from several views are reconstructed to
//! within a quarter voxel: every zero crossing of the map lies that close to the true surface.

mod common;

use common::{plane, render, sphere};
use config::IntegratorConfig;
use integrator::export::surface_points;
use integrator::{FrameView, TsdfVolume};
use nalgebra::Vector3;
use pcag_core::geometry::look_at;
use pcag_core::sensor::Nguyen;
use wire::Intrinsics;

const W: usize = 640;
const H: usize = 480;

fn views(centre: Vector3<f64>) -> Vec<nalgebra::Isometry3<f64>> {
    // Seven views on a 0.45 m sphere: above, and six around it at 35° polar angle.
    let mut out = vec![look_at(&(centre + Vector3::new(0.01, 0.0, 0.45)), &centre)];
    for k in 0..6 {
        let phi = k as f64 * std::f64::consts::TAU / 6.0 + 0.3;
        let (s, c) = (35f64.to_radians().sin(), 35f64.to_radians().cos());
        out.push(look_at(
            &(centre + Vector3::new(s * phi.cos(), s * phi.sin(), c) * 0.45),
            &centre,
        ));
    }
    out
}

fn check(
    name: &str,
    volume: &TsdfVolume,
    distance: impl Fn(&Vector3<f64>) -> f64,
    inside: impl Fn(&Vector3<f64>) -> bool,
) {
    let voxel = volume.geometry().voxel_size;
    let crossings: Vec<Vector3<f64>> = surface_points(volume)
        .into_iter()
        .map(|p| Vector3::from(p.position))
        .filter(|p| inside(p))
        .collect();
    assert!(
        crossings.len() > 500,
        "{name}: only {} crossings",
        crossings.len()
    );
    let errors: Vec<f64> = crossings.iter().map(|p| distance(p).abs()).collect();
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    let mut sorted = errors.clone();
    sorted.sort_by(f64::total_cmp);
    eprintln!(
        "{name}: n={} p50={:.3} p90={:.3} p99={:.3} max={:.3} mm",
        sorted.len(),
        sorted[sorted.len() / 2] * 1e3,
        sorted[sorted.len() * 9 / 10] * 1e3,
        sorted[sorted.len() * 99 / 100] * 1e3,
        worst * 1e3
    );
    for (p, e) in crossings.iter().zip(&errors) {
        if *e > 0.5 * voxel {
            eprintln!("  {:.4} {:.4} {:.4}  err {:.2} mm", p.x, p.y, p.z, e * 1e3);
        }
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(
        worst < 0.25 * voxel,
        "{name}: worst crossing {:.3} mm off (quarter voxel {:.3} mm), mean {:.3} mm",
        worst * 1e3,
        0.25 * voxel * 1e3,
        mean * 1e3
    );
}

#[test]
fn a_plane_and_a_sphere_are_reconstructed_within_a_quarter_voxel() {
    let config = IntegratorConfig::default();
    let k = Intrinsics::from_vertical_fov(W as u32, H as u32, 55f64.to_radians());
    let table = 0.0;
    let centre = Vector3::new(0.0, 0.0, 0.06);
    let radius = 0.05;
    let box_min = [-0.05, -0.05, 0.01];
    let box_max = [0.05, 0.05, 0.11];
    let mut volume = TsdfVolume::new(&config, box_min, box_max);
    let sigma = integrator::SigmaTable::for_sensor(&Nguyen);
    let p = plane(table);
    let s = sphere(centre, radius);
    for pose in views(centre) {
        let depth = render(&pose, &k, W, H, &[&p, &s]);
        let frame = FrameView {
            width: W,
            height: H,
            intrinsics: k,
            camera_to_world: pose,
            depth: &depth,
        };
        volume.integrate(&frame, &sigma);
    }
    let voxel = volume.geometry().voxel_size;
    // Sphere crossings on the part the views see: above the equator (no camera looks from
    // below, so the lower half is only ever carved, never measured).
    check(
        "sphere",
        &volume,
        |p| (p - centre).norm() - radius,
        |p| p.z > centre.z + 0.01,
    );
    // Plane crossings: away from the sphere's shadow and contact.
    check(
        "plane",
        &volume,
        |p| p.z - table,
        |p| p.z < table + 2.0 * voxel && (p.xy() - centre.xy()).norm() > radius + 0.03,
    );
}
