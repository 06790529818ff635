//! Fuses one clutter frame into 80³ again and again and prints the best, p10 and median time
//! per frame: on a shared machine interference only adds time, so the best frame is the
//! figure that holds between runs when criterion's means move by ±20 %.
//!
//! `cargo run --release -p integrator --example integrate_frames -- [threads 1|2] [frames]
//! [width height]` (defaults: 2 threads, 400 frames, 640×480, the bench's frame).

use config::{Config, NoiseModel};
use integrator::{FrameView, SigmaTable, TsdfVolume};
use pcag_core::sensor::Nguyen;
use wire::Setup;

fn main() {
    let arg = |i: usize, default: u32| -> u32 {
        std::env::args().nth(i).map_or(default, |s| {
            s.parse()
                .unwrap_or_else(|_| panic!("argument {i} is not a number: {s}"))
        })
    };
    let (threads, frames) = (arg(1, 2), arg(2, 400).max(1) as usize);
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    config.camera.width = arg(3, 640);
    config.camera.height = arg(4, 480);
    config.integrator.threads = threads;
    config.validate().expect("a valid configuration");
    let mut world = sim::world::World::new(&config, Setup::Clutter, 1, 1).expect("scene");
    let (w, h) = (config.camera.width as usize, config.camera.height as usize);
    let mut depth = vec![0.0f32; w * h];
    world.render_depth(&mut depth);
    let (target_min, target_max) = world.scene.target_box();
    let view = FrameView {
        width: w,
        height: h,
        intrinsics: world.camera.intrinsics,
        camera_to_world: world.arm.camera_pose,
        depth: &depth,
    };
    let sigma = SigmaTable::for_sensor(&Nguyen);
    let mut volume = TsdfVolume::new(&config.integrator, target_min, target_max);
    let mut ms: Vec<f64> = (0..frames)
        .map(|_| {
            let start = std::time::Instant::now();
            std::hint::black_box(volume.integrate(&view, &sigma));
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    println!(
        "{w}x{h} into 80^3, {threads} thread(s), {frames} frames: best {:.3} ms, p10 {:.3} ms, median {:.3} ms",
        ms[0],
        ms[frames / 10],
        ms[frames / 2]
    );
}
