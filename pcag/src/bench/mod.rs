//! `pcag bench`: the paper's Tables II and III over a matrix of setups × policies × physics
//! presets × seeds, several pipelines at once, resumable, shardable across machines
//! (`--shard i/n` on each, then `pcag bench merge`).
//!
//! - [`matrix`]: cells, jobs, shards.
//! - [`runner`]: runs the jobs of a shard that still lack results.
//! - [`tables`]: Table II (Wilson intervals, exact McNemar against the first policy) and III.
//! - [`run_log`]: `bench-run.json`, every run into the folder and their totals.
//!
//! The report is `bench.md` and `bench.json` (the tables; a function of the results alone, so
//! a merged sharded bench gives the same as one run), `bench-run.json` (wall time, episodes per
//! hour of each run into the folder and of all: what this machine did), and PNG plots.

pub mod matrix;
pub mod run_log;
pub mod runner;
pub mod tables;

use crate::plots::{self, Rate};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tables::{latency_tables, outcome_tables, read_cells, OutcomeTable};

fn interval_cell(rate: f64, ci: [f64; 2]) -> String {
    format!(
        "{:.0} % [{:.0}, {:.0}]",
        rate * 100.0,
        ci[0] * 100.0,
        ci[1] * 100.0
    )
}

fn pm(v: Option<[f64; 2]>, digits: usize) -> String {
    v.map_or("–".into(), |[m, s]| {
        format!("{m:.digits$} ± {s:.digits$}")
    })
}

fn table2_markdown(md: &mut String, t: &OutcomeTable) {
    let _ = writeln!(
        md,
        "### Table II: {} setup, physics preset `{}`\n",
        t.setup, t.preset
    );
    let _ = writeln!(
        md,
        "| policy | n | SR | FR | AR | ST, s | D, m | views | vs {} (only ref held / only this held) | McNemar p |",
        t.rows.first().map_or("–", |r| r.policy.as_str())
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    for r in &t.rows {
        if r.n == 0 {
            let _ = writeln!(md, "| {} | 0 | not run yet | | | | | | | |", r.policy);
            continue;
        }
        let (versus, p) = match &r.paired {
            Some(p) => (
                format!("{} / {} of {}", p.reference_only, p.this_only, p.common),
                format!("{:.3}", p.p_value),
            ),
            None => ("(reference)".into(), "–".into()),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.policy,
            r.n,
            interval_cell(r.rates[0], r.intervals[0]),
            interval_cell(r.rates[1], r.intervals[1]),
            interval_cell(r.rates[2], r.intervals[2]),
            pm(r.search_time_s, 2),
            pm(r.distance_m, 3),
            pm(r.views, 1),
            versus,
            p
        );
    }
    md.push('\n');
}

/// Writes `bench.md`, `bench.json` and the plots of the bench in `dir` (its `cells/`);
/// returns the path of `bench.md`.
pub fn write_bench_report(dir: &Path) -> Result<PathBuf, String> {
    let matrix_path = dir.join("matrix.json");
    let matrix: Value = std::fs::read_to_string(&matrix_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    let policies: Vec<String> = matrix["policies"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|p| p.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_else(|| {
            matrix::ALL_POLICIES
                .iter()
                .map(|p| matrix::policy_name(*p).to_string())
                .collect()
        });
    let cells = read_cells(dir)?;
    if cells.iter().all(|c| c.results.is_empty()) {
        return Err(format!("{}: no episode results in cells/", dir.display()));
    }
    let table2 = outcome_tables(&cells, &policies);
    let table3 = latency_tables(&cells);
    crate::report::write_json(
        &dir.join("bench.json"),
        &json!({
            "matrix": matrix,
            "table2": table2,
            "table3": table3,
        }),
    )?;

    let mut md = String::new();
    let episodes: usize = cells.iter().map(|c| c.results.len()).sum();
    let _ = writeln!(
        md,
        "# pcag bench: {episodes} episodes in {} cells\n",
        cells.len()
    );
    let _ = writeln!(
        md,
        "Rates with 95 % Wilson intervals in brackets. ST and D are mean ± sample std over the \
         held grasps (world time and camera path to the grasp decision); views (before the \
         decision) over all episodes. Every policy runs the same seeds; the last columns compare \
         it with the first policy on the seeds both ran: how many only the reference held, how \
         many only this policy held, and the exact two-sided McNemar p-value of that split.\n"
    );
    for t in &table2 {
        table2_markdown(&mut md, t);
        let stem = format!("{}-{}", t.setup, t.preset);
        let rates: Vec<Rate> = t
            .rows
            .iter()
            .map(|r| Rate {
                label: r.policy.clone(),
                value: r.rates[0],
                interval: (r.intervals[0][0], r.intervals[0][1]),
            })
            .collect();
        let success = format!("success-{stem}.png");
        plots::outcome_rates(
            &format!("{} ({}): success rate per policy", t.setup, t.preset),
            &rates,
            &dir.join(&success),
        )?;
        let _ = writeln!(md, "![success rates]({success})\n");
        for (key, what, unit, file) in [
            ("search_time_s", "search time", "s", "search-time"),
            ("distance_m", "camera distance", "m", "distance"),
        ] {
            let groups: Vec<(String, Vec<f64>)> = t
                .rows
                .iter()
                .map(|r| {
                    let cell = cells.iter().find(|c| {
                        matrix::policy_name(c.cell.policy) == r.policy
                            && c.cell.setup.name() == t.setup
                            && matrix::preset_name(c.cell.preset) == t.preset
                    });
                    let values = cell.map_or(Vec::new(), |c| {
                        c.results
                            .values()
                            .filter(|v| v["outcome"] == "success")
                            .filter_map(|v| v[key].as_f64())
                            .collect()
                    });
                    (r.policy.clone(), values)
                })
                .collect();
            let name = format!("{file}-{stem}.png");
            plots::distributions(
                &format!(
                    "{} ({}): {what} of the held grasps (bar: mean)",
                    t.setup, t.preset
                ),
                &format!("{what}, {unit}"),
                &groups,
                &dir.join(&name),
            )?;
            let _ = writeln!(md, "![{what}]({name})\n");
        }
    }
    let _ = writeln!(md, "## Table III: latency per stage (µs)\n");
    let _ = writeln!(
        md,
        "From the histograms of every job of the cell, merged. Shown for the first policy of \
         each setup; `bench.json` has every cell.\n"
    );
    for t in &table3 {
        let first_policy = policies.first().map(String::as_str).unwrap_or("");
        let Some(cell) = matrix::Cell::parse(&t.cell) else {
            continue;
        };
        if matrix::policy_name(cell.policy) != first_policy {
            continue;
        }
        let _ = writeln!(md, "### {}\n", t.cell);
        let _ = writeln!(md, "| stage.metric | count | mean ± std | p50 | p99 |");
        let _ = writeln!(md, "|---|---|---|---|---|");
        for r in &t.rows {
            let _ = writeln!(
                md,
                "| {} | {} | {:.0} ± {:.0} | {} | {} |",
                r.name,
                r.count,
                r.mean_std_us[0],
                r.mean_std_us[1],
                r.p50_p99_us[0],
                r.p50_p99_us[1]
            );
        }
        md.push('\n');
    }
    if let Ok(run) = std::fs::read_to_string(dir.join(run_log::FILE)) {
        if let Ok(run) = serde_json::from_str::<Value>(&run) {
            let _ = writeln!(
                md,
                "## This machine\n\nLast run: {} episodes in {:.0} s of wall time with {} \
                 pipelines: {:.0} episodes per hour.\n",
                run["episodes_run"],
                run["wall_time_s"].as_f64().unwrap_or(0.0),
                run["parallel"],
                run["episodes_per_hour"].as_f64().unwrap_or(0.0)
            );
            let runs = run["runs"].as_array().map_or(0, Vec::len);
            if runs > 1 {
                let _ = writeln!(
                    md,
                    "All {runs} runs into this folder: {} episodes in {:.0} s: {:.0} episodes \
                     per hour.\n",
                    run["total_episodes_run"],
                    run["total_wall_time_s"].as_f64().unwrap_or(0.0),
                    run["total_episodes_per_hour"].as_f64().unwrap_or(0.0)
                );
            }
        }
    }
    let path = dir.join("bench.md");
    std::fs::write(&path, md).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

fn copy_tree(from: &Path, to: &Path) -> Result<usize, String> {
    std::fs::create_dir_all(to).map_err(|e| format!("{}: {e}", to.display()))?;
    let mut copied = 0;
    for e in std::fs::read_dir(from).map_err(|e| format!("{}: {e}", from.display()))? {
        let e = e.map_err(|e| e.to_string())?;
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if src.is_dir() {
            copied += copy_tree(&src, &dst)?;
        } else if !dst.exists() {
            std::fs::copy(&src, &dst).map_err(|e| format!("{}: {e}", src.display()))?;
            copied += 1;
        }
    }
    Ok(copied)
}

/// Combines shard folders into `out` (their `cells/` and `matrix.json`; a file already there is
/// kept) and writes the report; returns the path of `bench.md`. A folder after the first may
/// also be an extension: the same setups and presets with some of the policies, over more
/// seeds (the reference policy run longer than the rest, say); its cells join the others, and
/// the matrix keeps the first folder's seeds.
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<PathBuf, String> {
    let mut matrix: Option<matrix::Matrix> = None;
    for s in shards {
        let cells = s.join("cells");
        if !cells.is_dir() {
            return Err(format!("{}: not a bench folder (no cells/)", s.display()));
        }
        copy_tree(&cells, &out.join("cells"))?;
        let text = std::fs::read_to_string(s.join("matrix.json"))
            .map_err(|e| format!("{}: {e}", s.join("matrix.json").display()))?;
        let m: matrix::Matrix =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", s.display()))?;
        match &mut matrix {
            None => matrix = Some(m),
            Some(existing) => {
                let same_cells = (&existing.setups, &existing.presets) == (&m.setups, &m.presets);
                if !same_cells || !m.policies.iter().all(|p| existing.policies.contains(p)) {
                    return Err(format!(
                        "{} is a different bench (its setups, presets or policies are not the \
                         first shard's)",
                        s.display()
                    ));
                }
                if m.policies != existing.policies {
                    // An extension of some cells: their results carry its seeds.
                    continue;
                }
                for seed in m.seeds {
                    if !existing.seeds.contains(&seed) {
                        existing.seeds.push(seed);
                    }
                }
                existing.seeds.sort_unstable();
            }
        }
    }
    let matrix = matrix.ok_or("no shard folders given")?;
    crate::report::write_json(
        &out.join("matrix.json"),
        &serde_json::to_value(&matrix).map_err(|e| e.to_string())?,
    )?;
    write_bench_report(out)
}
