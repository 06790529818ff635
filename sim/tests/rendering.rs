//! The depth camera against analytic geometry: exact depth with noise off, and noise whose
//! measured spread matches the sensor model.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use pcag_core::sensor::{Nguyen, SensorModel};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::noise::{incidences, NoiseSettings};
use sim::render::{render, Camera, Hit};
use sim::scene::{SceneObject, Shape};
use wire::Intrinsics;

fn camera(width: usize, height: usize) -> Camera {
    Camera {
        width,
        height,
        intrinsics: Intrinsics::from_vertical_fov(width as u32, height as u32, 55f64.to_radians()),
        min_range: 0.05,
        max_range: 5.0,
    }
}

/// A camera at height `h` above the table's centre, tilted by `tilt` from looking straight
/// down (about world x), so the table is seen at incidence `tilt` along the optical axis.
/// The noise applied to `hits` as the sim's renderer applies it.
fn noisy_depth(
    cam: &Camera,
    pose: &Isometry3<f64>,
    hits: &[Option<Hit>],
    finish: &dyn Fn(&Hit) -> (f64, f64),
    settings: &NoiseSettings,
    rng: &mut ChaCha8Rng,
    depth: &mut [f32],
) {
    let mut angles = Vec::new();
    incidences(cam, pose, hits, &mut angles);
    sim::noise::apply(cam, hits, &angles, finish, settings, rng, depth);
}

fn tilted(h: f64, tilt: f64) -> Isometry3<f64> {
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt);
    Isometry3::from_parts(Translation3::new(0.0, 0.0, h), tilt * down)
}

fn rays<'a>(
    cam: &'a Camera,
    pose: &'a Isometry3<f64>,
) -> impl Iterator<Item = (usize, Vector3<f64>)> + 'a {
    (0..cam.height).flat_map(move |v| {
        (0..cam.width).map(move |u| (v * cam.width + u, pose.rotation * cam.pixel_ray(u, v)))
    })
}

#[test]
fn a_tilted_plane_renders_within_half_a_millimetre_of_the_analytic_depth() {
    let cam = camera(320, 240);
    let pose = tilted(0.6, 30f64.to_radians());
    let mut depth = vec![0.0f32; cam.width * cam.height];
    render(&cam, &[], &pose, &mut depth, None);
    let o = pose.translation.vector;
    let mut checked = 0;
    for (i, d) in rays(&cam, &pose) {
        // The ray is scaled to unit optical z, so its parameter at the table is the depth.
        let t = -o.z / d.z;
        let p = o + d * t;
        if d.z < 0.0 && p.x.abs() < 0.5 && p.y.abs() < 0.5 {
            assert!(
                (depth[i] as f64 - t).abs() < 5e-4,
                "pixel {i}: {} vs {t}",
                depth[i]
            );
            checked += 1;
        }
    }
    assert!(checked > cam.width * cam.height / 2);
}

#[test]
fn a_yawed_box_renders_within_half_a_millimetre_of_the_analytic_depth() {
    let cam = camera(640, 480);
    let half = Vector3::new(0.04, 0.06, 0.08);
    let box_pose = Isometry3::from_parts(
        Translation3::new(0.02, -0.01, 0.08),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.6),
    );
    let object = SceneObject {
        shape: Shape::Box { half },
        pose: box_pose,
        mass: 0.1,
        friction: 0.5,
        surface_noise: 0.0,
        shiny: None,
    };
    let pose = tilted(0.55, 20f64.to_radians());
    let n = cam.width * cam.height;
    let mut depth = vec![0.0f32; n];
    let mut hits: Vec<Option<Hit>> = vec![None; n];
    render(&cam, &[object], &pose, &mut depth, Some(&mut hits));
    // Analytic: slab intersection in the box frame.
    let inv = box_pose.inverse();
    let mut on_box = 0;
    for (i, d) in rays(&cam, &pose) {
        let o = inv * Point3::from(pose.translation.vector);
        let dl = inv.rotation * d;
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        for a in 0..3 {
            let (ta, tb) = ((-half[a] - o[a]) / dl[a], (half[a] - o[a]) / dl[a]);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
        if t0 <= t1 && t0 > 0.0 {
            on_box += 1;
            assert_eq!(hits[i].unwrap().object, Some(0));
            assert!((depth[i] as f64 - t0).abs() < 5e-4, "pixel {i}");
        }
    }
    assert!(on_box > 1000, "{on_box} pixels on the box");
}

/// Nguyen's axial model without the lateral term, so that the measured spread is the axial
/// one alone.
struct AxialOnly;
impl SensorModel for AxialOnly {
    fn axial_sigma(&self, z: f64, theta: f64) -> f64 {
        Nguyen.axial_sigma(z, theta)
    }
    fn lateral_sigma_px(&self, _z: f64, _theta: f64) -> f64 {
        0.0
    }
}

/// Renders the table from `pose` clean and noisy; returns the ratio of the measured spread of
/// the normalised residuals (noisy − clean)/σ_model to 1, over the central 40×40 pixels.
fn measured_over_model(pose: &Isometry3<f64>, sigma_m: f64) -> f64 {
    let cam = camera(320, 240);
    let n = cam.width * cam.height;
    let mut clean = vec![0.0f32; n];
    let mut hits: Vec<Option<Hit>> = vec![None; n];
    // A large flat box as the table top, so that σ_m applies to it.
    let slab = SceneObject {
        shape: Shape::Box {
            half: Vector3::new(2.0, 2.0, 0.01),
        },
        // Its top 1 mm above the table plane, so that the rays hit it and not the table.
        pose: Isometry3::translation(0.0, 0.0, -0.009),
        mass: 1.0,
        friction: 0.5,
        surface_noise: sigma_m,
        shiny: None,
    };
    let objects = [slab];
    render(&cam, &objects, pose, &mut clean, Some(&mut hits));
    let settings = NoiseSettings {
        sensor: &AxialOnly,
        grazing_dropout: 0.0,
    };
    let (mut sum2, mut count) = (0.0, 0usize);
    for seed in 0..10 {
        let mut noisy = vec![0.0f32; n];
        let sigma = |_: &Hit| (sigma_m, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        noisy_depth(&cam, pose, &hits, &sigma, &settings, &mut rng, &mut noisy);
        for v in 100..140 {
            for u in 140..180 {
                let i = v * cam.width + u;
                let h = hits[i].unwrap();
                let ray = (pose.rotation * cam.pixel_ray(u, v)).normalize();
                let theta = (-ray.dot(&h.normal)).acos();
                let s = (Nguyen.axial_sigma(h.depth, theta).powi(2) + sigma_m * sigma_m).sqrt();
                let r = (noisy[i] - clean[i]) as f64 / s;
                sum2 += r * r;
                count += 1;
            }
        }
    }
    (sum2 / count as f64).sqrt()
}

#[test]
fn noise_spread_matches_the_model_at_three_depths_and_two_incidence_angles() {
    for z in [0.4, 0.7, 1.0] {
        for theta in [0.0f64, 45.0] {
            let pose = tilted(z * theta.to_radians().cos(), theta.to_radians());
            let ratio = measured_over_model(&pose, 0.0);
            assert!(
                (ratio - 1.0).abs() < 0.1,
                "depth {z} m, incidence {theta}°: measured/model {ratio}"
            );
        }
    }
    let with_surface_noise = measured_over_model(&tilted(0.6, 0.0), 0.003);
    assert!(
        (with_surface_noise - 1.0).abs() < 0.1,
        "{with_surface_noise}"
    );
}

#[test]
fn lateral_jitter_frays_edges_as_the_model_says_and_dropouts_follow_the_incidence() {
    // A frontal step: a box top 0.1 m above the table, seen straight down.
    let cam = camera(640, 480);
    let object = SceneObject {
        shape: Shape::Box {
            half: Vector3::new(0.1, 0.3, 0.05),
        },
        pose: Isometry3::translation(-0.1, 0.0, 0.05),
        mass: 0.1,
        friction: 0.5,
        surface_noise: 0.0,
        shiny: None,
    };
    let pose = tilted(0.6, 0.0);
    let n = cam.width * cam.height;
    let mut clean = vec![0.0f32; n];
    let mut hits: Vec<Option<Hit>> = vec![None; n];
    render(&cam, &[object], &pose, &mut clean, Some(&mut hits));
    let settings = NoiseSettings {
        sensor: &Nguyen,
        grazing_dropout: 0.5,
    };
    // The column just on the table side of the edge: a pixel shows the box top when the jitter
    // moves it at least half a pixel towards the box along u, P = Φ(−0.5/σ_L).
    let row = |v: usize| (0..cam.width).map(move |u| v * cam.width + u);
    let on_box = |u: usize| hits[240 * cam.width + u].and_then(|h| h.object).is_some();
    let first_box = (0..cam.width).find(|&u| on_box(u)).unwrap();
    let edge_u = (first_box..cam.width).find(|&u| !on_box(u)).unwrap();
    let (mut swapped, mut total, mut dropped, mut valid) = (0, 0, 0, 0);
    for seed in 0..5 {
        let mut noisy = vec![0.0f32; n];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        noisy_depth(
            &cam,
            &pose,
            &hits,
            &|_| (0.0, 0.0),
            &settings,
            &mut rng,
            &mut noisy,
        );
        for v in 20..460 {
            let i = v * cam.width + edge_u;
            total += 1;
            if noisy[i].is_finite() && (noisy[i] as f64) < 0.55 {
                swapped += 1;
            }
        }
        for i in row(240) {
            valid += 1;
            dropped += noisy[i].is_nan() as usize;
        }
    }
    let sigma_l = Nguyen.lateral_sigma_px(0.6, 0.0);
    let expected = 0.5 * libm::erfc(0.5 / sigma_l / std::f64::consts::SQRT_2);
    let measured = swapped as f64 / total as f64;
    assert!(
        (measured - expected).abs() < 0.03,
        "edge swap fraction {measured}, model {expected}"
    );
    // Seen head-on nothing drops out (θ ≈ 0 up to the field of view).
    assert!(
        (dropped as f64) < 0.06 * valid as f64,
        "{dropped} of {valid} dropped"
    );
}

#[test]
fn dropouts_at_a_grazing_angle_follow_one_minus_cos_theta() {
    let cam = camera(320, 240);
    let pose = tilted(0.3, 60f64.to_radians());
    let n = cam.width * cam.height;
    let mut clean = vec![0.0f32; n];
    let mut hits: Vec<Option<Hit>> = vec![None; n];
    render(&cam, &[], &pose, &mut clean, Some(&mut hits));
    let settings = NoiseSettings {
        sensor: &AxialOnly,
        grazing_dropout: 0.5,
    };
    let mut noisy = vec![0.0f32; n];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    noisy_depth(
        &cam,
        &pose,
        &hits,
        &|_| (0.0, 0.0),
        &settings,
        &mut rng,
        &mut noisy,
    );
    let (mut expected, mut dropped, mut count) = (0.0, 0, 0);
    for (i, d) in rays(&cam, &pose) {
        if let Some(h) = hits[i] {
            let theta = (-d.normalize().dot(&h.normal)).acos();
            expected += 0.5 * (1.0 - theta.cos());
            dropped += noisy[i].is_nan() as usize;
            count += 1;
        }
    }
    let (measured, expected) = (dropped as f64 / count as f64, expected / count as f64);
    assert!(expected > 0.15, "the view is grazing: {expected}");
    assert!(
        (measured - expected).abs() < 0.01,
        "{measured} vs {expected}"
    );
}
