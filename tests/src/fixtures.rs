//! Maps for benchmarks: a clutter scene fused from the start view and three views on the view
//! sphere (polar 15° at azimuths 0° and 225°, polar 30° at 90°), as after a second of exploring.

use integrator::{FrameView, SigmaTable, TsdfVolume};
use nalgebra::Vector3;
use shm_types::config::Config;
use shm_types::pose::look_at;
use shm_types::Setup;

/// The fused map of clutter seed `seed` under `config` (its noise model renders the frames).
pub fn fused_clutter_map(config: &Config, seed: u64) -> TsdfVolume {
    let mut world = sim::world::World::new(config, Setup::Clutter, seed, 1).expect("scene");
    let (tmin, tmax) = world.scene.target_box();
    let mut volume = TsdfVolume::new(&config.integrator, tmin, tmax);
    let sigma = SigmaTable::for_sensor(config.camera.noise.sensor());
    let centre = Vector3::from(core::array::from_fn::<f64, 3, _>(|i| {
        0.5 * (tmin[i] + tmax[i])
    }));
    let radius = 0.5 * (tmax[2] - tmin[2]) + config.planner.radius_margin_m;
    let mut poses = vec![world.arm.camera_pose];
    for (polar, azimuth) in [(15f64, 0f64), (15.0, 225.0), (30.0, 90.0)] {
        let (p, a) = (polar.to_radians(), azimuth.to_radians());
        let eye = centre + radius * Vector3::new(p.sin() * a.cos(), p.sin() * a.sin(), p.cos());
        poses.push(look_at(&eye, &centre));
    }
    let (w, h) = (config.camera.width as usize, config.camera.height as usize);
    let mut depth = vec![0.0f32; w * h];
    for pose in poses {
        world.arm.camera_pose = pose;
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
    volume
}
