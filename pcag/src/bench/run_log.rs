//! `bench-run.json`: what each run of `pcag bench` into a folder did on its machine, kept
//! across the runs that resume or extend it, with their totals.

use serde_json::{json, Value};
use std::path::Path;

/// The file in a bench folder.
pub const FILE: &str = "bench-run.json";

/// Episodes per hour of `episodes` in `wall_time_s`, 0 for no time.
pub fn per_hour(episodes: u64, wall_time_s: f64) -> f64 {
    if wall_time_s > 0.0 {
        episodes as f64 * 3600.0 / wall_time_s
    } else {
        0.0
    }
}

/// Adds the run `run` (an object with at least `episodes_run` and `wall_time_s`) to the log in
/// `dir` and writes it: this run's fields at the top level, every run so far under `runs`, and
/// their totals. A log that cannot be read is kept beside as `bench-run.json.bad` and a new one
/// begun, with a warning: the results of the bench never depend on it.
pub fn record_run(dir: &Path, run: Value) -> Result<Value, String> {
    let path = dir.join(FILE);
    let mut runs = match std::fs::read_to_string(&path) {
        Err(_) => Vec::new(),
        Ok(text) => match earlier_runs(&text) {
            Some(runs) => runs,
            None => {
                let bad = dir.join(format!("{FILE}.bad"));
                eprintln!(
                    "pcag: {} is not a bench run log; kept as {}, a new one begun",
                    path.display(),
                    bad.display()
                );
                std::fs::rename(&path, &bad).map_err(|e| format!("{}: {e}", bad.display()))?;
                Vec::new()
            }
        },
    };
    runs.push(run.clone());
    let episodes: u64 = runs.iter().filter_map(|r| r["episodes_run"].as_u64()).sum();
    let wall: f64 = runs.iter().filter_map(|r| r["wall_time_s"].as_f64()).sum();
    let mut log = run;
    let top = log
        .as_object_mut()
        .ok_or_else(|| "a bench run is a JSON object".to_string())?;
    top.insert("runs".into(), Value::Array(runs));
    top.insert("total_episodes_run".into(), json!(episodes));
    top.insert("total_wall_time_s".into(), json!(wall));
    top.insert(
        "total_episodes_per_hour".into(),
        json!(per_hour(episodes, wall)),
    );
    crate::report::write_json(&path, &log)?;
    Ok(log)
}

/// The runs of a log: its `runs`, or the one run of a log written before runs were kept.
fn earlier_runs(text: &str) -> Option<Vec<Value>> {
    let log: Value = serde_json::from_str(text).ok()?;
    match &log["runs"] {
        Value::Array(runs) => Some(runs.clone()),
        // A log without `runs` has no totals either: it is that one run as it was.
        Value::Null if log["episodes_run"].is_u64() => Some(vec![log]),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(episodes: u64, wall: f64) -> Value {
        json!({"episodes_run": episodes, "wall_time_s": wall, "parallel": 2})
    }

    #[test]
    fn the_runs_into_a_folder_add_up() {
        let dir = tempfile::tempdir().unwrap();
        let first = record_run(dir.path(), run(10, 100.0)).unwrap();
        assert_eq!(first["total_episodes_run"], 10);
        let second = record_run(dir.path(), run(30, 200.0)).unwrap();
        assert_eq!(second["episodes_run"], 30, "the last run at the top level");
        assert_eq!(second["runs"].as_array().unwrap().len(), 2);
        assert_eq!(second["total_episodes_run"], 40);
        assert_eq!(second["total_wall_time_s"], 300.0);
        assert_eq!(second["total_episodes_per_hour"], 480.0);
        let read: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(FILE)).unwrap()).unwrap();
        assert_eq!(read, second);
    }

    #[test]
    fn a_log_of_one_run_from_before_counts_as_the_first_run() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(FILE), run(54, 225.0).to_string()).unwrap();
        let log = record_run(dir.path(), run(6, 25.0)).unwrap();
        assert_eq!(log["total_episodes_run"], 60);
        assert_eq!(log["total_wall_time_s"], 250.0);
    }

    #[test]
    fn an_unreadable_log_is_kept_aside_and_a_new_one_begun() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(FILE), "{ not json").unwrap();
        let log = record_run(dir.path(), run(4, 10.0)).unwrap();
        assert_eq!(log["total_episodes_run"], 4);
        let kept = std::fs::read_to_string(dir.path().join(format!("{FILE}.bad"))).unwrap();
        assert_eq!(kept, "{ not json");
    }
}
