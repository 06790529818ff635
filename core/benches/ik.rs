//! One differential-IK step of the Panda (Jacobian, damping, the 6×6 solve, limit scaling),
//! with faer (the design's choice) and with nalgebra's fixed-size Cholesky: criterion's mean,
//! then p50/p99/p99.9/max of single steps over 200 000 random configurations and twists, timed
//! one by one into an HdrHistogram.

use std::hint::black_box;
use std::time::Instant;

use criterion::Criterion;
use hdrhistogram::Histogram;
use nalgebra::{Isometry3, Vector6};
use pcag_core::arm::ik::{Backend, DifferentialIk, IkConfig, JointMotion};
use pcag_core::arm::panda::{camera_in_flange, DOF, PANDA_LIMITS};
use pcag_core::arm::{Joints, Kinematics};

fn cases(n: usize) -> Vec<(Joints, Vector6<f64>)> {
    let mut s = 0x243f_6a88_85a3_08d3u64;
    let mut unit = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let mut q = [0.0; DOF];
            for (i, qi) in q.iter_mut().enumerate() {
                let (lo, hi) = (PANDA_LIMITS.q_min[i], PANDA_LIMITS.q_max[i]);
                *qi = lo + unit() * (hi - lo);
            }
            let t = Vector6::from_fn(|i, _| (unit() - 0.5) * if i < 3 { 0.5 } else { 2.0 });
            (q, t)
        })
        .collect()
}

fn ik(backend: Backend) -> DifferentialIk {
    DifferentialIk::new(
        Kinematics::new(Isometry3::identity(), camera_in_flange()),
        PANDA_LIMITS,
        IkConfig::default(),
    )
    .with_backend(backend)
}

fn criterion_benches(c: &mut Criterion) {
    let cases = cases(1024);
    for (name, backend) in [("faer", Backend::Faer), ("nalgebra", Backend::Nalgebra)] {
        let mut ik = ik(backend);
        let mut k = 0;
        c.bench_function(&format!("ik_step/{name}"), |b| {
            b.iter(|| {
                let (q, t) = &cases[k % cases.len()];
                k += 1;
                black_box(ik.step(q, &JointMotion::REST, t, 0.001))
            })
        });
    }
}

fn percentiles() {
    let cases = cases(200_000);
    for (name, backend) in [("faer", Backend::Faer), ("nalgebra", Backend::Nalgebra)] {
        let mut ik = ik(backend);
        let mut h = Histogram::<u64>::new_with_bounds(1, 10_000_000, 3).expect("bounds");
        for (q, t) in &cases {
            let start = Instant::now();
            black_box(ik.step(black_box(q), &JointMotion::REST, black_box(t), 0.001));
            h.record(start.elapsed().as_nanos().max(1) as u64)
                .expect("in range");
        }
        println!(
            "ik_step/{name} single steps ({} timed): p50 {:.2} µs, p99 {:.2} µs, p99.9 {:.2} µs, max {:.2} µs",
            h.len(),
            h.value_at_quantile(0.5) as f64 / 1e3,
            h.value_at_quantile(0.99) as f64 / 1e3,
            h.value_at_quantile(0.999) as f64 / 1e3,
            h.max() as f64 / 1e3
        );
    }
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    criterion_benches(&mut c);
    c.final_summary();
    percentiles();
}
