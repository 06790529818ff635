//! One simulated grasp (pre-grasp, approach, close, squeeze, lift 10 cm, hold): a top-down
//! grasp on the target of a clutter scene and on a light box alone, with the default physics.

use config::Config;
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use sim::physics::{run_grasp, GraspAttempt, TrialMotion};
use sim::world::World;
use wire::Setup;

fn bench(c: &mut Criterion) {
    let config = Config::default();
    let world = World::new(&config, Setup::Clutter, 1, 1).expect("scene");
    let target = &world.scene.objects[world.scene.target];
    let attempt = GraspAttempt::top_down(target, Vector3::zeros(), 0.03);
    let motion = TrialMotion::default();
    let r = run_grasp(&world.scene, &attempt, &config.physics, &motion);
    println!(
        "clutter seed 1 target: {} ({}), {} physics steps",
        r.verdict.outcome.name(),
        r.verdict.reason.name(),
        r.steps
    );
    c.bench_function("grasp clutter target, top-down", |b| {
        b.iter(|| run_grasp(&world.scene, &attempt, &config.physics, &motion))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
