//! The camera pose comes from the robot's states, at each frame's exposure: with a camera
//! latency the sim does not report, the map's surface drifts from the true one; telling the
//! integrator the latency (`[integrator] camera_latency_s`) brings it back to where a camera
//! without latency puts it. Panda, lockstep, clutter seeds 0–1.

use pcag_tests::{Launch, ARM};
use std::time::Duration;

/// The mean surface error (mm) of each seed's map at the decision, with `extra` configuration.
fn surface_errors(extra: &str) -> Vec<f64> {
    let config = format!("{ARM}{extra}");
    let mut run = Launch::start(&["episodes", "--seeds", "0..2", "--quiet"], &config);
    assert!(run.finish(Duration::from_secs(1800)).success());
    (0..2)
        .map(|seed| {
            let r = run.json(&format!("result-{seed}.json"));
            let rejected = &r["rejected"]["integrator"]["pose_unavailable"];
            assert_eq!(rejected, 0, "lockstep covers every exposure: {r}");
            let e = &r["map_surface_error"];
            assert!(e["points"].as_u64().unwrap() > 50, "{e}");
            e["mean_mm"].as_f64().unwrap()
        })
        .collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn an_unreported_camera_latency_blurs_the_map_and_compensating_it_restores_it() {
    let exact = surface_errors("");
    let late = surface_errors("[sim]\ncamera_latency_s = 0.04\n");
    let compensated =
        surface_errors("[sim]\ncamera_latency_s = 0.04\n[integrator]\ncamera_latency_s = 0.04\n");
    let (exact, late, compensated) = (mean(&exact), mean(&late), mean(&compensated));
    assert!(
        late > compensated + 0.3,
        "uncompensated {late:.2} mm, compensated {compensated:.2} mm"
    );
    assert!(
        (compensated - exact).abs() < 0.3,
        "compensated {compensated:.2} mm, no latency {exact:.2} mm"
    );
}
