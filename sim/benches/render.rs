//! Rendering one depth frame of a clutter scene (noise-free raycast, and with noise), at the
//! peer's 320×240 and at 640×480, and of the single setup's mug (convex parts).

use config::Config;
use criterion::{criterion_group, criterion_main, Criterion};
use sim::render::render;
use sim::world::World;
use wire::Setup;

fn bench(c: &mut Criterion) {
    for (setup, name) in [(Setup::Clutter, "clutter"), (Setup::Single, "single")] {
        for (w, h) in [(320u32, 240u32), (640, 480)] {
            let mut config = Config::default();
            config.camera.width = w;
            config.camera.height = h;
            let mut world = World::new(&config, setup, 1, 1).expect("scene");
            let mut depth = vec![0.0f32; (w * h) as usize];
            let pose = world.arm.camera_pose;
            c.bench_function(&format!("render {name} {w}x{h}, noise-free"), |b| {
                b.iter(|| render(&world.camera, &world.scene.objects, &pose, &mut depth, None))
            });
            c.bench_function(&format!("render {name} {w}x{h}, with noise"), |b| {
                b.iter(|| world.render_depth(&mut depth))
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
