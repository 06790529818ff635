//! The robot contract across processes in real time at 1 kHz with the arm: a short pause of
//! the controller costs misses, a longer one a protective stop, from which the robot recovers
//! once the controller answers again (or which ends the episode without recovery); a killed
//! controller is restarted and the robot recovers too. In a file of its own, so that no other
//! test's pipeline shares the machine while it measures.

use pcag_tests::{Launch, ARM};
use std::time::Duration;

/// What happens to the controller once the exploration is under way.
enum Fault {
    /// SIGSTOP, then SIGCONT after this long.
    Pause(Duration),
    /// SIGKILL (the launcher restarts it).
    Kill,
}

/// A real-time episode at 1 kHz with the arm and `robot_keys` added to its `[robot]` table,
/// with `fault` done to the controller after the third view; returns its `result.json`.
fn realtime_with_controller_fault(fault: Fault, robot_keys: &str) -> serde_json::Value {
    let config = format!("{ARM}{robot_keys}[clock]\ncontrol_rate_hz = 1000.0\n");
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
    match fault {
        Fault::Pause(pause) => {
            assert_eq!(unsafe { libc::kill(controller, libc::SIGSTOP) }, 0);
            std::thread::sleep(pause);
            assert_eq!(unsafe { libc::kill(controller, libc::SIGCONT) }, 0);
        }
        Fault::Kill => assert_eq!(unsafe { libc::kill(controller, libc::SIGKILL) }, 0),
    }
    assert!(run.finish(Duration::from_secs(300)).success());
    run.json("result.json")
}

#[test]
fn in_real_time_controller_pauses_and_kills_cost_misses_or_a_protective_stop_that_is_recovered() {
    let short = realtime_with_controller_fault(Fault::Pause(Duration::from_millis(10)), "");
    let robot = &short["robot"];
    assert!(robot["missed_cycles"].as_u64().unwrap() >= 5, "{robot}");
    assert_eq!(robot["protective_stops"], 0, "{robot}");
    assert_ne!(short["reason"], "protective_stop", "{short}");

    // Without recovery, the stop ends the episode with its reason.
    let final_stop = realtime_with_controller_fault(
        Fault::Pause(Duration::from_millis(40)),
        "recovery_cycles = 0\n",
    );
    let robot = &final_stop["robot"];
    assert_eq!(final_stop["reason"], "protective_stop", "{final_stop}");
    assert_eq!(robot["protective_stops"], 1, "{robot}");
    assert_eq!(robot["recoveries"], 0, "{robot}");
    assert!(robot["longest_miss_run"].as_u64().unwrap() >= 20, "{robot}");
    assert_eq!(final_stop["outcome"], "aborted", "{final_stop}");

    // With recovery (the default), the episode goes on once the controller answers again.
    for (what, fault) in [
        ("a 40 ms pause", Fault::Pause(Duration::from_millis(40))),
        ("a kill", Fault::Kill),
    ] {
        let r = realtime_with_controller_fault(fault, "");
        let robot = &r["robot"];
        assert!(
            robot["protective_stops"].as_u64().unwrap() >= 1,
            "{what}: {robot}"
        );
        assert_eq!(
            robot["recoveries"], robot["protective_stops"],
            "{what}: {robot}"
        );
        assert_ne!(r["reason"], "protective_stop", "{what}: {r}");
        assert!(
            robot["stopped_cycles"].as_u64().unwrap() >= 100,
            "{what}: {robot}"
        );
    }
}
