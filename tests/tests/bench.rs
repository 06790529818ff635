//! `pcag bench`: a sharded bench merged gives the same Table II as the bench run in one go,
//! and an interrupted or extended bench runs only the episodes it lacks.

use pcag_tests::{pcag_binary, read_json, small_config};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn bench(args: &[&str], out: &Path, config: &Path) -> Value {
    let status = Command::new(pcag_binary())
        .arg("bench")
        .args(args)
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(["--progress", "quiet"])
        .status()
        .expect("running pcag bench");
    assert!(status.success(), "pcag bench {args:?}: {status}");
    read_json(&out.join("bench-run.json"))
}

#[test]
fn a_sharded_bench_merged_gives_the_tables_of_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("config.toml");
    // Grasping on, so that the tables hold real outcomes, search times and distances.
    std::fs::write(&config, "[controller]\nmax_views = 40\n").unwrap();
    let matrix = [
        "--setups",
        "clutter",
        "--policies",
        "average-entropy,top-view",
        "--seeds",
        "0..2",
        "--chunk",
        "1",
        "--parallel",
        "2",
    ];
    let whole = dir.path().join("whole");
    let run = bench(&matrix, &whole, &config);
    assert_eq!(run["episodes_run"], 4, "{run}");
    let mut shards = Vec::new();
    for i in 0..2 {
        let out = dir.path().join(format!("shard{i}"));
        let mut args = matrix.to_vec();
        let shard = format!("{i}/2");
        args.extend(["--shard", &shard]);
        let run = bench(&args, &out, &config);
        assert_eq!(run["episodes_run"], 2, "each shard runs its half: {run}");
        shards.push(out);
    }
    let merged = dir.path().join("merged");
    let status = Command::new(pcag_binary())
        .args(["bench", "merge"])
        .args(&shards)
        .arg("--out")
        .arg(&merged)
        .status()
        .unwrap();
    assert!(status.success());
    let (a, b) = (
        read_json(&whole.join("bench.json")),
        read_json(&merged.join("bench.json")),
    );
    let table = &a["table2"][0];
    assert_eq!(table["rows"].as_array().unwrap().len(), 2, "{table}");
    assert_eq!(table["rows"][0]["n"], 2);
    assert_eq!(table["rows"][1]["paired"]["common"], 2);
    assert_eq!(a["table2"], b["table2"], "Table II of the merged shards");
    assert_eq!(a["matrix"], b["matrix"]);
    let report = std::fs::read_to_string(merged.join("bench.md")).unwrap();
    assert!(report.contains("McNemar p"), "{report}");
    // The reference policy extended by a seed in a folder of its own joins the merge: its row
    // counts three episodes, the paired test still the two seeds both policies ran.
    let extension = dir.path().join("extension");
    let mut args = matrix.to_vec();
    args[3] = "average-entropy";
    args[5] = "2..3";
    let run = bench(&args, &extension, &config);
    assert_eq!(run["episodes_run"], 1, "{run}");
    let extended = dir.path().join("extended");
    let status = Command::new(pcag_binary())
        .args(["bench", "merge"])
        .arg(&whole)
        .arg(&extension)
        .arg("--out")
        .arg(&extended)
        .status()
        .unwrap();
    assert!(status.success());
    let c = read_json(&extended.join("bench.json"));
    let rows = &c["table2"][0]["rows"];
    assert_eq!(
        (rows[0]["n"].as_u64(), rows[1]["n"].as_u64()),
        (Some(3), Some(2)),
        "{rows}"
    );
    assert_eq!(rows[1]["paired"]["common"], 2, "{rows}");
    assert_eq!(
        c["matrix"], a["matrix"],
        "the matrix keeps the first folder's seeds"
    );
    for png in [
        "success-clutter-pcag.png",
        "search-time-clutter-pcag.png",
        "distance-clutter-pcag.png",
    ] {
        let bytes = std::fs::read(merged.join(png)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{png}");
    }
}

#[test]
fn a_bench_run_again_runs_only_the_episodes_it_lacks() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("config.toml");
    std::fs::write(&config, small_config(3, "")).unwrap();
    let out = dir.path().join("bench");
    let first = [
        "--seeds",
        "0..2",
        "--policies",
        "average-entropy,initial-view",
    ];
    let run = bench(&first, &out, &config);
    assert_eq!(
        (
            run["episodes_run"].as_u64(),
            run["episodes_skipped"].as_u64()
        ),
        (Some(4), Some(0))
    );
    let result = out.join("cells/clutter-average-entropy-pcag/seeds-0-1/result-0.json");
    let before = std::fs::metadata(&result).unwrap().modified().unwrap();
    let extended = [
        "--seeds",
        "0..3",
        "--policies",
        "average-entropy,initial-view",
    ];
    let run = bench(&extended, &out, &config);
    assert_eq!(
        (
            run["episodes_run"].as_u64(),
            run["episodes_skipped"].as_u64()
        ),
        (Some(2), Some(4)),
        "only seed 2 of both cells runs: {run}"
    );
    // The run log keeps both runs and their totals, and the report says so.
    assert_eq!(run["runs"].as_array().map(Vec::len), Some(2), "{run}");
    assert_eq!(run["total_episodes_run"], 6, "{run}");
    let report = std::fs::read_to_string(out.join("bench.md")).unwrap();
    assert!(
        report.contains("All 2 runs into this folder: 6 episodes"),
        "{report}"
    );
    assert_eq!(
        std::fs::metadata(&result).unwrap().modified().unwrap(),
        before,
        "a finished episode is not run again"
    );
    let tables = read_json(&out.join("bench.json"));
    assert_eq!(tables["table2"][0]["rows"][0]["n"], 3);
    // The matrix of a folder cannot change under it.
    let status = Command::new(pcag_binary())
        .args([
            "bench",
            "--policies",
            "top-view",
            "--progress",
            "quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!status.status.success());
    assert!(String::from_utf8_lossy(&status.stderr).contains("another bench"));
}
