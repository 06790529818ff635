//! One planning step (16 candidates, default ray image) on a realistic map: a clutter scene
//! fused from the start view and three views on the sphere, as after a second of exploring.

use criterion::{criterion_group, criterion_main, Criterion};
use integrator::{FrameView, SigmaTable, TsdfVolume};
use planner::candidates::ViewSphere;
use planner::nbv::NextBestView;
use rand::SeedableRng;
use shm_types::config::{Config, NoiseModel, PlannerPolicy};
use shm_types::map_view::MapView;
use shm_types::sensor::Nguyen;
use shm_types::Setup;

fn fused_map(config: &Config) -> TsdfVolume {
    let mut world = sim::world::World::new(config, Setup::Clutter, 1, 1).expect("scene");
    let (tmin, tmax) = world.scene.target_box();
    let mut volume = TsdfVolume::new(&config.integrator, tmin, tmax);
    let sigma = SigmaTable::for_sensor(&Nguyen);
    let sphere = ViewSphere::around_box(tmin, tmax, config.planner.radius_margin_m);
    let mut poses = vec![world.arm.camera_pose];
    poses.extend(
        sphere
            .candidates(&config.planner)
            .into_iter()
            .step_by(5)
            .take(3),
    );
    let (w, h) = (config.camera.width, config.camera.height);
    let mut depth = vec![0.0f32; (w * h) as usize];
    for pose in poses {
        world.arm.camera_pose = pose;
        world.render_depth(&mut depth);
        let frame = FrameView {
            width: w as usize,
            height: h as usize,
            intrinsics: world.camera.intrinsics,
            camera_to_world: pose,
            depth: &depth,
        };
        volume.integrate(&frame, &sigma);
    }
    volume
}

fn bench(c: &mut Criterion) {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    let volume = fused_map(&config);
    let map = MapView::new(volume.geometry(), volume.voxels()).expect("valid map");
    let camera = sim::world::start_pose(&mut rand_chacha::ChaCha8Rng::seed_from_u64(0), 0.0);
    for policy in [
        PlannerPolicy::AverageEntropy,
        PlannerPolicy::SummedEntropy,
        PlannerPolicy::RearSide,
    ] {
        config.planner.policy = policy;
        let mut nbv = NextBestView::new(&config);
        let plan = nbv.plan(&map, &camera);
        eprintln!(
            "{policy:?}: chosen {}, {} rays, {} voxels, {} steps",
            plan.chosen, plan.totals.rays, plan.totals.voxels, plan.totals.steps
        );
        c.bench_function(&format!("plan 16 views, {policy:?}"), |b| {
            b.iter(|| nbv.plan(&map, &camera).chosen)
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
