//! Maps for benchmarks: a scene fused from the start view and views on the view sphere,
//! taken in a fixed order from [`SPHERE_VIEWS`] (the first three as after a second of exploring).

use config::Config;
use integrator::{FrameView, SigmaTable, TsdfVolume};
use nalgebra::{Isometry3, Vector3};
use pcag_core::geometry::look_at;
use wire::Setup;

/// Views on the sphere, (polar, azimuth) in degrees, in the order they are fused; the last
/// four see the sides from low down (a well-observed map, as at a grasp decision).
pub const SPHERE_VIEWS: [(f64, f64); 12] = [
    (15.0, 0.0),
    (15.0, 225.0),
    (30.0, 90.0),
    (30.0, 180.0),
    (30.0, 270.0),
    (15.0, 45.0),
    (30.0, 0.0),
    (15.0, 135.0),
    (60.0, 0.0),
    (60.0, 90.0),
    (60.0, 180.0),
    (60.0, 270.0),
];

/// The fused map of clutter seed `seed` under `config` (its noise model renders the frames),
/// from the start view and the first `views` of [`SPHERE_VIEWS`].
pub fn fused_clutter_map(config: &Config, seed: u64, views: usize) -> TsdfVolume {
    fused_map(config, Setup::Clutter, seed, views)
}

/// The fused map of `setup`'s seed `seed` under `config`, from the start view and the first
/// `views` of [`SPHERE_VIEWS`].
pub fn fused_map(config: &Config, setup: Setup, seed: u64, views: usize) -> TsdfVolume {
    fused_map_and_camera(config, setup, seed, views).0
}

/// [`fused_map`] and the camera pose of its last view.
pub fn fused_map_and_camera(
    config: &Config,
    setup: Setup,
    seed: u64,
    views: usize,
) -> (TsdfVolume, Isometry3<f64>) {
    let mut world = sim::world::World::new(config, setup, seed, 1).expect("scene");
    let (tmin, tmax) = world.scene.target_box();
    let mut volume = TsdfVolume::new(&config.integrator, tmin, tmax);
    let sigma = SigmaTable::for_sensor(config.camera.noise.sensor());
    let centre = Vector3::from(core::array::from_fn::<f64, 3, _>(|i| {
        0.5 * (tmin[i] + tmax[i])
    }));
    let radius = 0.5 * (tmax[2] - tmin[2]) + config.planner.radius_margin_m;
    let mut poses = vec![world.arm.camera_pose];
    for &(polar, azimuth) in SPHERE_VIEWS.iter().take(views) {
        let (p, a): (f64, f64) = (polar.to_radians(), azimuth.to_radians());
        let eye = centre + radius * Vector3::new(p.sin() * a.cos(), p.sin() * a.sin(), p.cos());
        poses.push(look_at(&eye, &centre));
    }
    let (w, h) = (config.camera.width as usize, config.camera.height as usize);
    let mut depth = vec![0.0f32; w * h];
    let last = *poses.last().expect("the start view at least");
    for pose in poses {
        world.place_camera(pose);
        world.render_depth(&mut depth);
        let frame = FrameView {
            width: w,
            height: h,
            intrinsics: world.camera.intrinsics,
            camera_to_world: pose,
            depth: &depth,
        };
        volume.integrate(&frame, &sigma);
    }
    (volume, last)
}
