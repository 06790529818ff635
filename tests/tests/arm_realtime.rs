//! The robot contract across processes in real time at 1 kHz with the arm: a short pause of
//! the controller costs misses, a longer one a protective stop. In a file of its own, so that
//! no other test's pipeline shares the machine while it measures.

use pcag_tests::{Launch, ARM};
use std::time::Duration;

/// A real-time episode at 1 kHz with the arm, with the controller paused (SIGSTOP … SIGCONT)
/// for `pause` once the exploration is under way; returns its `result.json`.
fn realtime_with_controller_paused(pause: Duration) -> serde_json::Value {
    let config = format!("{ARM}[clock]\ncontrol_rate_hz = 1000.0\n");
    let mut run = Launch::start(
        &[
            "demo",
            "--seed",
            "2",
            "--mode",
            "realtime",
            "--progress",
            "views",
        ],
        &config,
    );
    assert!(run
        .wait_for_line(Duration::from_secs(120), |l| l.contains("views=  3"))
        .is_some());
    let controller = run.stage_pid("controller");
    // SAFETY: signals to a process this test's launcher started.
    assert_eq!(unsafe { libc::kill(controller, libc::SIGSTOP) }, 0);
    std::thread::sleep(pause);
    assert_eq!(unsafe { libc::kill(controller, libc::SIGCONT) }, 0);
    assert!(run.finish(Duration::from_secs(300)).success());
    run.json("result.json")
}

#[test]
fn in_real_time_a_10_ms_controller_pause_costs_misses_and_a_40_ms_pause_a_protective_stop() {
    let short = realtime_with_controller_paused(Duration::from_millis(10));
    let robot = &short["robot"];
    assert!(robot["missed_cycles"].as_u64().unwrap() >= 5, "{robot}");
    assert_eq!(robot["protective_stops"], 0, "{robot}");
    assert_ne!(short["reason"], "protective_stop", "{short}");

    let long = realtime_with_controller_paused(Duration::from_millis(40));
    let robot = &long["robot"];
    assert_eq!(long["reason"], "protective_stop", "{long}");
    assert_eq!(robot["protective_stops"], 1, "{robot}");
    assert!(robot["longest_miss_run"].as_u64().unwrap() >= 20, "{robot}");
    assert_eq!(long["outcome"], "aborted", "{long}");
}
