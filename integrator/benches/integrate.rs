//! Integration of one fixed depth frame of a clutter scene into an 80³ volume, at 640×480 and
//! 320×240, and the cost of copying the map into a MapSnapshot-sized buffer (what publishing
//! adds to iceoryx2's send): a plain copy, and the writer's, which classifies each block as it
//! copies it (`wire::truncated`).

use config::{Config, NoiseModel};
use criterion::{criterion_group, criterion_main, Criterion};
use integrator::{FrameView, TsdfVolume};
use pcag_core::sensor::Nguyen;
use wire::Setup;

fn frame(width: u32, height: u32) -> (Vec<f32>, FrameView<'static>, [f64; 3], [f64; 3]) {
    let mut config = Config::default();
    config.camera.width = width;
    config.camera.height = height;
    config.camera.noise = NoiseModel::Nguyen;
    let mut world = sim::world::World::new(&config, Setup::Clutter, 1, 1).expect("scene");
    let mut depth = vec![0.0f32; (width * height) as usize];
    world.render_depth(&mut depth);
    let (tmin, tmax) = world.scene.target_box();
    let depth: &'static [f32] = Box::leak(depth.clone().into_boxed_slice());
    let view = FrameView {
        width: width as usize,
        height: height as usize,
        intrinsics: world.camera.intrinsics,
        camera_to_world: world.arm.camera_pose,
        depth,
    };
    (depth.to_vec(), view, tmin, tmax)
}

fn bench(c: &mut Criterion) {
    let sigma = integrator::SigmaTable::for_sensor(&Nguyen);
    let mut config = Config::default();
    for threads in [1, 2] {
        config.integrator.threads = threads;
        for (w, h) in [(640, 480), (320, 240)] {
            let (_, view, tmin, tmax) = frame(w, h);
            let mut volume = TsdfVolume::new(&config.integrator, tmin, tmax);
            let stats = volume.integrate(&view, &sigma);
            eprintln!("{w}x{h}: {stats:?}");
            c.bench_function(
                &format!("integrate {w}x{h} into 80^3, {threads} thread(s)"),
                |b| {
                    b.iter(|| volume.integrate(&view, &sigma));
                },
            );
        }
    }
    for (w, h) in [(640, 480), (320, 240)] {
        let (_, view, _, _) = frame(w, h);
        let mut rows = vec![0.0f32; (w * h) as usize];
        let rect = integrator::frame::PixelRect::full(w as usize, h as usize);
        c.bench_function(&format!("prepare pixels {w}x{h} (edges), 1 thread"), |b| {
            // As inside `integrate`: subnormals flushed (see integrator::subnormal).
            b.iter(|| {
                let _flush = integrator::flush_subnormals();
                integrator::frame::prepare_rows(&view, rect, 0, &mut rows)
            });
        });
    }
    // A clutter map fused from four views: free space at the truncation, surfaces and unseen
    // blocks, as the writer's classification meets them in an episode.
    let volume = pcag_tests::fixtures::fused_clutter_map(&config, 1, 3);
    let g = volume.geometry();
    let classes = wire::truncated::TruncatedBlocks::of_voxels(volume.voxels(), g.truncation);
    let truncated: u32 = classes.bits.iter().map(|w| w.count_ones()).sum();
    eprintln!(
        "the map written: {} blocks, {truncated} at the truncation throughout",
        volume.blocks().len()
    );
    let mut target = vec![wire::grid::VoxelBlock::default(); volume.blocks().len()];
    c.bench_function("copy 80^3 map into a snapshot buffer", |b| {
        b.iter(|| target.copy_from_slice(volume.blocks()));
    });
    // What a publication costs when every block changed since the sample was last written:
    // the writer forgets the sample each time, so it writes the whole map.
    let mut sample = Box::<wire::MapSnapshot>::new_uninit();
    let header = integrator::MapHeader {
        episode: 1,
        seq: 1,
        world_time_ns: 0,
        frame_seq: 1,
        frames_integrated: 1,
        update_index: 1,
        camera_pose: wire::Pose::default(),
        camera_joints: wire::ArmJoints::default(),
        rejections: wire::Rejections::default(),
    };
    for threads in [1, 2] {
        let mut writer = integrator::MapWriter::with_threads(threads);
        c.bench_function(
            &format!("write the whole 80^3 map into a snapshot, {threads} thread(s)"),
            |b| {
                b.iter(|| {
                    writer.forget();
                    // SAFETY: the sample is this writer's alone and stays in place.
                    unsafe { writer.write(sample.as_mut_ptr(), &header, &volume) }
                })
            },
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
