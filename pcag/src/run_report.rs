//! `report.md` of a run folder, with its PNG plots (see [`crate::plots`]): the outcome table
//! (SR/FR/AR with 95 % Wilson intervals, search time, distance, views), every episode's line,
//! the latency percentiles per stage, the policy update taken apart (by the histograms, and
//! update by update from the stages' spans), and for the first episodes their policy timeline
//! and a top view of the camera path.

use crate::plots::{self, Rate};
use crate::report::{latency_row, read_histograms, seed_of};
use crate::stats::{mean_std, wilson_interval, Z95};
use crate::trace::EpisodeTrace;
use serde_json::Value;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// How many of the slowest policy updates the report lists.
const SLOWEST_UPDATES: usize = 10;

/// The seed of each episode number, as `run.json` lists them (none without it).
fn episode_seeds(dir: &Path) -> HashMap<u32, u64> {
    let Ok(run) = read_json(&dir.join("run.json")) else {
        return HashMap::new();
    };
    run["episodes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|e| {
            let episode = u32::try_from(e["episode"].as_u64()?).ok()?;
            Some((episode, e["seed"].as_u64()?))
        })
        .collect()
}

/// The reason of an episode, with what touched what for a collision on the approach
/// (`collision_on_approach: palm on object 2, pre_grasp`).
fn reason_text(r: &Value) -> String {
    let reason = r["reason"].as_str().unwrap_or("?");
    let c = &r["collision"];
    match (c["part"].as_str(), c["body"].as_str(), c["phase"].as_str()) {
        (Some(part), Some(body), Some(phase)) => format!("{reason}: {part} on {body}, {phase}"),
        _ => reason.to_string(),
    }
}

/// Episodes that get their own timeline and camera-path plots.
pub const EPISODE_PLOTS: usize = 10;

/// One episode of the run: its result and, where recorded, its trace.
struct Episode {
    result: Value,
    trace: Option<EpisodeTrace>,
}

fn read_json(path: &Path) -> Result<Value, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

fn read_trace(path: &Path) -> Option<EpisodeTrace> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// The episodes of a run folder: `result.json` (with `trace.json`), or every
/// `result-<seed>.json` (with `trace-<seed>.json`) in seed order.
fn read_episodes(dir: &Path) -> Result<Vec<Episode>, String> {
    let single = dir.join("result.json");
    if single.exists() {
        return Ok(vec![Episode {
            result: read_json(&single)?,
            trace: read_trace(&dir.join("trace.json")),
        }]);
    }
    let entries = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut seeds: Vec<u64> = entries
        .flatten()
        .filter_map(|e| seed_of(&e.path()))
        .collect();
    seeds.sort_unstable();
    seeds
        .into_iter()
        .map(|s| {
            Ok(Episode {
                result: read_json(&dir.join(format!("result-{s}.json")))?,
                trace: read_trace(&dir.join(format!("trace-{s}.json"))),
            })
        })
        .collect()
}

/// Outcome counts and means of a set of episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct OutcomeSummary {
    /// Episodes.
    pub n: u64,
    /// Held grasps.
    pub successes: u64,
    /// Executed grasps that did not hold.
    pub failures: u64,
    /// Episodes without an executed grasp.
    pub aborts: u64,
    /// Search time of the successes (mean, sample std), s.
    pub search_time_s: Option<(f64, f64)>,
    /// Camera distance of the successes (mean, sample std), m.
    pub distance_m: Option<(f64, f64)>,
    /// Views before the decision over all episodes (mean, sample std).
    pub views: Option<(f64, f64)>,
}

impl OutcomeSummary {
    /// Summarises `result.json` documents.
    pub fn of(results: &[&Value]) -> Self {
        let count = |o: &str| results.iter().filter(|r| r["outcome"] == o).count() as u64;
        let of_successes = |key: &str| -> Vec<f64> {
            results
                .iter()
                .filter(|r| r["outcome"] == "success")
                .filter_map(|r| r[key].as_f64())
                .collect()
        };
        let views: Vec<f64> = results.iter().filter_map(|r| r["views"].as_f64()).collect();
        Self {
            n: results.len() as u64,
            successes: count("success"),
            failures: count("failure"),
            aborts: count("aborted"),
            search_time_s: mean_std(&of_successes("search_time_s")),
            distance_m: mean_std(&of_successes("distance_m")),
            views: mean_std(&views),
        }
    }

    /// SR, FR, AR with their 95 % Wilson intervals.
    pub fn rates(&self) -> [Rate; 3] {
        let rate = |label: &str, k: u64| Rate {
            label: label.into(),
            value: if self.n == 0 {
                0.0
            } else {
                k as f64 / self.n as f64
            },
            interval: wilson_interval(k, self.n, Z95),
        };
        [
            rate("success (SR)", self.successes),
            rate("failure (FR)", self.failures),
            rate("aborted (AR)", self.aborts),
        ]
    }
}

fn pm(v: Option<(f64, f64)>, digits: usize) -> String {
    v.map_or("–".into(), |(m, s)| {
        format!("{m:.digits$} ± {s:.digits$}")
    })
}

fn rate_cell(r: &Rate) -> String {
    format!(
        "{:.0} % [{:.0}, {:.0}]",
        r.value * 100.0,
        r.interval.0 * 100.0,
        r.interval.1 * 100.0
    )
}

/// Writes `report.md` and its plots into `dir`; returns the report's path.
pub fn write_report(dir: &Path) -> Result<PathBuf, String> {
    let episodes = read_episodes(dir)?;
    if episodes.is_empty() {
        return Err(format!(
            "{}: no result.json or result-<seed>.json",
            dir.display()
        ));
    }
    let results: Vec<&Value> = episodes.iter().map(|e| &e.result).collect();
    let first = results[0];
    let summary = OutcomeSummary::of(&results);
    let rates = summary.rates();
    let mut md = String::new();
    let setup = first["setup"].as_str().unwrap_or("?");
    let policy = first["settings"]["planner"]["policy"]
        .as_str()
        .unwrap_or("?");
    let mode = first["settings"]["clock"]["mode"].as_str().unwrap_or("?");
    let _ = writeln!(md, "# pcag run: {setup}, {} episode(s)\n", summary.n);
    let _ = writeln!(
        md,
        "Policy `{policy}`, mode `{mode}`; physics: {}.\n",
        first["physics"].as_str().unwrap_or("?")
    );
    let _ = writeln!(md, "## Outcomes\n");
    let _ = writeln!(
        md,
        "| episodes | SR | FR | AR | search time ST, s | distance D, m | views before the decision |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    let _ = writeln!(
        md,
        "| {} | {} | {} | {} | {} | {} | {} |\n",
        summary.n,
        rate_cell(&rates[0]),
        rate_cell(&rates[1]),
        rate_cell(&rates[2]),
        pm(summary.search_time_s, 2),
        pm(summary.distance_m, 3),
        pm(summary.views, 1),
    );
    let _ = writeln!(
        md,
        "Rates with 95 % Wilson intervals in brackets. ST and D are mean ± sample standard \
         deviation over the successful episodes (world time and camera path from the first frame \
         to the grasp decision); views over all episodes.\n"
    );
    if summary.n > 1 {
        let title = format!("{setup}: outcomes of {} episodes", summary.n);
        plots::outcome_rates(&title, &rates, &dir.join("outcomes.png"))?;
        let _ = writeln!(md, "![outcome rates](outcomes.png)\n");
    }

    let _ = writeln!(md, "## Episodes\n");
    let _ = writeln!(
        md,
        "| seed | outcome | reason | ST, s | D, m | views | planned P | planned width, cm |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    for r in &results {
        let planned = &r["grasp"]["planned"];
        let decided = r["grasp"]["decided"].as_bool().unwrap_or(false);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.2} | {:.3} | {} | {} | {} |",
            r["seed"],
            r["outcome"].as_str().unwrap_or("?"),
            reason_text(r),
            r["search_time_s"].as_f64().unwrap_or(0.0),
            r["distance_m"].as_f64().unwrap_or(0.0),
            r["views"],
            if decided {
                format!("{:.3}", planned["probability"].as_f64().unwrap_or(0.0))
            } else {
                "–".into()
            },
            if decided {
                format!("{:.1}", planned["width_m"].as_f64().unwrap_or(0.0) * 100.0)
            } else {
                "–".into()
            },
        );
    }
    md.push('\n');

    let histograms = read_histograms(&dir.join("hist"))?;
    let _ = writeln!(md, "## Latency\n");
    if histograms.is_empty() {
        let _ = writeln!(md, "No histograms in `hist/`.\n");
    } else {
        plots::latency_percentiles(&histograms, &dir.join("latency.png"))?;
        let _ = writeln!(
            md,
            "Every stage's histograms merged over the run (µs; restarted processes add to their \
             predecessor). The plot shows the full percentile curve: x is the percentile on the \
             HdrHistogram \"nines\" axis, y the latency in ms on a log scale.\n"
        );
        let _ = writeln!(md, "![latency percentiles](latency.png)\n");
        let _ = writeln!(
            md,
            "| stage.metric | count | p50 | p90 | p99 | p99.9 | max |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|");
        for (name, h) in &histograms {
            let r = latency_row(name, h);
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} |",
                r.name, r.count, r.p50, r.p90, r.p99, r.p999, r.max
            );
        }
        md.push('\n');
        if let Some(table) = crate::policy_breakdown::table(&histograms) {
            let _ = writeln!(
                md,
                "### The policy update, step by step\n\n\
                 In the order the data flows, in ms. Each step's percentiles are its own (they do \
                 not add up); the means roughly do, with each camera frame integrated (two per \
                 update at the default 10 Hz) and the planner and the grasper in parallel. \
                 \"Off the CPU\" is the part of a stage's computation its thread did not run: \
                 preempted by other work on the cores, or blocked.\n"
            );
            let _ = writeln!(md, "{table}");
            let period = config::Config::from_file(&dir.join("config.toml"))
                .map(|c| c.policy_period_ns() / 1000);
            if let Some(line) = period
                .ok()
                .and_then(|p| crate::policy_breakdown::overruns(&histograms, p))
            {
                let _ = writeln!(md, "{line}\n");
            }
        }
        let joined = crate::update_spans::read_dir(&dir.join("hist"))?;
        if let Some(table) = crate::update_spans::table(&joined.updates) {
            let _ = writeln!(
                md,
                "### The policy updates by length, taken apart\n\n\
                 Each update joined from the processes' spans of its frame (`hist/*.spans.csv`) \
                 and cut along the plan that came last, so that its parts add up to it: the \
                 frame's way to the integration (with the wait for the robot state of its \
                 exposure), the integration, the publication, the map's way to the later stage, \
                 and that stage's computation until it published its plan. Means per band in \
                 ms; planning and the grasp step are given whichever came last.\n"
            );
            let _ = writeln!(md, "{table}");
            let _ = writeln!(
                md,
                "{} updates joined; {} without every span of their frame; {} spans dropped for \
                 want of room.\n",
                joined.updates.len(),
                joined.unmatched,
                joined.dropped
            );
            let seeds = episode_seeds(dir);
            let seed_of = |episode: u32| seeds.get(&episode).copied();
            if let Some(table) =
                crate::update_spans::slowest_table(&joined.updates, SLOWEST_UPDATES, seed_of)
            {
                let _ = writeln!(
                    md,
                    "The {SLOWEST_UPDATES} slowest updates, in ms (the frame is the policy \
                     frame's number in its episode; `[grasper] record_steps_over_ms` records \
                     the maps of slow grasp steps for `--bench grasp_replay`):\n\n{table}"
                );
            }
        }
    }

    let _ = writeln!(md, "## Episode plots\n");
    let _ = writeln!(
        md,
        "For each episode (the first {EPISODE_PLOTS}): the policy timeline (top: how uncertain \
         the target box still is after each view; bottom: the best grasp's probability per map, \
         the threshold, and the decision), and a top view of the camera path (objects, the \
         target in orange, view candidates, chosen views, the planned grasp's closing line).\n"
    );
    let mut drawn = 0;
    for e in episodes.iter().take(EPISODE_PLOTS) {
        let Some(trace) = &e.trace else { continue };
        let seed = trace.seed;
        let (timeline, path) = (format!("timeline-{seed}.png"), format!("path-{seed}.png"));
        plots::policy_timeline(trace, &e.result, &dir.join(&timeline))?;
        plots::camera_path(trace, &e.result, &dir.join(&path))?;
        let _ = writeln!(
            md,
            "### Seed {seed}\n\n![policy timeline]({timeline})\n\n![camera path]({path})\n"
        );
        drawn += 1;
    }
    if drawn == 0 {
        let _ = writeln!(md, "No episode traces (`trace*.json`) in the run folder.\n");
    }

    if let Ok(run) = read_json(&dir.join("run.json")) {
        let _ = writeln!(md, "## Processes\n");
        let _ = writeln!(
            md,
            "Wall time {:.1} s, {} restart(s), {} shared-memory file(s) left after the run. \
             Timing-dependent counters (messages of a previous episode, lockstep re-sends) are \
             in `run.json`, not in the results.",
            run["wall_time_s"].as_f64().unwrap_or(0.0),
            run["restarts"].as_array().map_or(0, Vec::len),
            run["leftover_shm_files"].as_array().map_or(0, Vec::len),
        );
        if let Some(steal) = crate::host_cpu::steal_sentence(&run["host_cpu"]) {
            let _ = writeln!(md, "\n{steal}\n");
        }
    }
    let path = dir.join("report.md");
    std::fs::write(&path, md).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn a_collision_line_names_the_part_the_body_and_the_phase() {
        let hit = json!({
            "reason": "collision_on_approach",
            "collision": { "part": "palm", "body": "object 2", "phase": "pre_grasp" },
        });
        assert_eq!(
            reason_text(&hit),
            "collision_on_approach: palm on object 2, pre_grasp"
        );
        let held = json!({ "reason": "held", "collision": null });
        assert_eq!(reason_text(&held), "held");
    }

    #[test]
    fn the_summary_counts_outcomes_and_averages_successes_only() {
        let rs = [
            json!({"outcome": "success", "search_time_s": 2.0, "distance_m": 0.2, "views": 3}),
            json!({"outcome": "success", "search_time_s": 4.0, "distance_m": 0.4, "views": 5}),
            json!({"outcome": "failure", "search_time_s": 9.0, "distance_m": 0.9, "views": 7}),
            json!({"outcome": "aborted", "search_time_s": 20.0, "distance_m": 1.0, "views": 100}),
        ];
        let refs: Vec<&Value> = rs.iter().collect();
        let s = OutcomeSummary::of(&refs);
        assert_eq!((s.n, s.successes, s.failures, s.aborts), (4, 2, 1, 1));
        assert_eq!(s.search_time_s.unwrap().0, 3.0);
        assert!((s.distance_m.unwrap().0 - 0.3).abs() < 1e-12);
        assert_eq!(s.views.unwrap().0, 28.75);
        let rates = s.rates();
        assert_eq!(rates[0].value, 0.5);
        assert_eq!(rates[0].interval, wilson_interval(2, 4, Z95));
    }
}
