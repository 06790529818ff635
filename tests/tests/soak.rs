//! `pcag soak`: faults on a schedule, results compared with a fault-free run, leaks checked.

use pcag_tests::{pcag_binary, read_json, small_config};
use std::process::{Command, ExitStatus};
use std::time::{Duration, Instant};

/// Runs `pcag <args>` to its end (at most 5 minutes).
fn run(args: &[&str]) -> ExitStatus {
    let mut child = Command::new(pcag_binary()).args(args).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("pcag {args:?} did not end within 5 minutes");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn a_soak_under_kills_and_stops_passes_with_every_result_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("soak.toml");
    let extra = "[supervisor]\nrestart_burst = 50\nliveness_timeout_s = 2.0\n";
    std::fs::write(&config, small_config(20, extra)).unwrap();
    let out = dir.path().join("soak");
    let status = run(&[
        "soak",
        "--seeds",
        "3..9",
        "--config",
        config.to_str().unwrap(),
        "--fault-every-s",
        "0.5",
        "--stop-s",
        "0.3",
        "--out",
        out.to_str().unwrap(),
    ]);
    let report = read_json(&out.join("soak.json"));
    assert!(status.success(), "{status}: {report}");
    let v = &report["verdict"];
    assert_eq!(v["failed"], false, "{report}");
    assert_eq!(v["lost"].as_array().unwrap().len(), 0);
    assert_eq!(v["diverged"].as_array().unwrap().len(), 0);
    let faults = v["kills"].as_u64().unwrap() + v["stops"].as_u64().unwrap();
    assert!(faults >= 5, "too few faults to prove anything: {report}");
    // The soak watched the stages' outputs flow again after the faults.
    assert!(!v["recovery_s"].as_array().unwrap().is_empty(), "{report}");
    assert_eq!(v["shm_files_left"].as_array().unwrap().len(), 0);
    // Each sampled process has a line in the plot.
    let png = std::fs::read(out.join("rss.png")).unwrap();
    assert!(png.len() > 10_000 && png.starts_with(b"\x89PNG"));
}

#[test]
fn a_soak_reports_a_result_that_differs_from_its_reference_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("soak.toml");
    std::fs::write(&config, small_config(6, "")).unwrap();
    let reference = dir.path().join("reference");
    let status = run(&[
        "episodes",
        "--seeds",
        "3",
        "--quiet",
        "--config",
        config.to_str().unwrap(),
        "--out",
        reference.to_str().unwrap(),
    ]);
    assert!(status.success());
    // A reference that no correct run can match.
    let result = reference.join("result-3.json");
    let mut text = std::fs::read_to_string(&result).unwrap();
    text.push(' ');
    std::fs::write(&result, text).unwrap();
    let out = dir.path().join("soak");
    let status = run(&[
        "soak",
        "--seeds",
        "3",
        "--config",
        config.to_str().unwrap(),
        "--fault-every-s",
        "1000",
        "--reference",
        reference.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(status.code(), Some(1));
    let report = read_json(&out.join("soak.json"));
    assert_eq!(
        report["verdict"]["diverged"],
        serde_json::json!([3]),
        "{report}"
    );
    assert_eq!(report["verdict"]["kills"], 0);
}
