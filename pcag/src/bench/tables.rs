//! The paper's tables from a bench folder: Table II (outcomes per policy and setup, with 95 %
//! Wilson intervals and an exact McNemar test against the first policy on the same seeds) and
//! Table III (latency per stage from the merged histograms).

use super::matrix::{policy_name, preset_name, Cell};
use super::runner::result_files;
use crate::report::{add_histograms, seed_of, Histograms};
use crate::run_report::OutcomeSummary;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// One cell's episodes, one per seed, and its merged histograms.
pub struct CellData {
    /// The cell.
    pub cell: Cell,
    /// Results by seed.
    pub results: BTreeMap<u64, Value>,
    /// Latency histograms of every job of the cell, merged.
    pub histograms: Histograms,
}

/// Reads every cell folder below `bench_dir/cells`, in name order.
pub fn read_cells(bench_dir: &Path) -> Result<Vec<CellData>, String> {
    let cells_dir = bench_dir.join("cells");
    let entries =
        std::fs::read_dir(&cells_dir).map_err(|e| format!("{}: {e}", cells_dir.display()))?;
    let mut dirs: Vec<_> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    let mut cells = Vec::new();
    for dir in dirs {
        let Some(cell) = dir
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(Cell::parse)
        else {
            continue;
        };
        let mut results = BTreeMap::new();
        let mut hist_dirs = Vec::new();
        for path in result_files(&dir) {
            let seed = seed_of(&path).expect("result files carry a seed");
            if let Some(parent) = path.parent() {
                if !hist_dirs.contains(&parent.join("hist")) {
                    hist_dirs.push(parent.join("hist"));
                }
            }
            if results.contains_key(&seed) {
                continue; // the same episode from an overlapping shard: identical in lockstep
            }
            let text =
                std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let value: Value =
                serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
            results.insert(seed, value);
        }
        let mut histograms = Histograms::new();
        for h in &hist_dirs {
            add_histograms(h, &mut histograms)?;
        }
        cells.push(CellData {
            cell,
            results,
            histograms,
        });
    }
    Ok(cells)
}

/// The exact two-sided McNemar test: the probability, with `b` and `c` the discordant pairs
/// (one policy held where the other did not, and the reverse), of a split at least as uneven
/// as the one seen if both policies were equally good: 2·P(X ≤ min(b, c)), X ~ Bin(b + c, ½).
pub fn mcnemar_exact(b: u64, c: u64) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    let ln2 = std::f64::consts::LN_2;
    let mut ln_choose = 0.0f64;
    let mut tail = 0.0f64;
    for k in 0..=b.min(c) {
        if k > 0 {
            ln_choose += ((n - k + 1) as f64).ln() - (k as f64).ln();
        }
        tail += (ln_choose - n as f64 * ln2).exp();
    }
    (2.0 * tail).min(1.0)
}

/// A policy compared with the reference policy on the seeds both ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Paired {
    /// The reference policy.
    pub reference: String,
    /// Seeds both ran.
    pub common: usize,
    /// Seeds the reference held and this policy did not.
    pub reference_only: u64,
    /// Seeds this policy held and the reference did not.
    pub this_only: u64,
    /// Exact McNemar p-value.
    pub p_value: f64,
}

/// One row of Table II.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutcomeRow {
    /// Planner policy.
    pub policy: String,
    /// Episodes.
    pub n: u64,
    /// Success, failure, abort counts.
    pub counts: [u64; 3],
    /// SR, FR, AR.
    pub rates: [f64; 3],
    /// Their 95 % Wilson intervals.
    pub intervals: [[f64; 2]; 3],
    /// Search time of the successes, mean and std, s.
    pub search_time_s: Option<[f64; 2]>,
    /// Camera distance of the successes, mean and std, m.
    pub distance_m: Option<[f64; 2]>,
    /// Views before the decision, mean and std, over all episodes.
    pub views: Option<[f64; 2]>,
    /// Against the reference policy (none for the reference itself).
    pub paired: Option<Paired>,
}

/// Table II of one setup and physics preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutcomeTable {
    /// Setup.
    pub setup: String,
    /// Physics preset.
    pub preset: String,
    /// One row per policy, in matrix order.
    pub rows: Vec<OutcomeRow>,
}

/// One row of Table III.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatencyStat {
    /// `stage.metric`.
    pub name: String,
    /// Samples.
    pub count: u64,
    /// Mean and standard deviation, µs.
    pub mean_std_us: [f64; 2],
    /// Median and 99th percentile, µs.
    pub p50_p99_us: [u64; 2],
}

/// Table III of one cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatencyTable {
    /// The cell's name.
    pub cell: String,
    /// One row per `stage.metric`.
    pub rows: Vec<LatencyStat>,
}

fn pair(v: Option<(f64, f64)>) -> Option<[f64; 2]> {
    v.map(|(a, b)| [a, b])
}

fn held(r: &Value) -> bool {
    r["outcome"] == "success"
}

/// Table II for every setup and preset, the policies in the order of `policies` (the first is
/// the reference of the paired tests).
pub fn outcome_tables(cells: &[CellData], policies: &[String]) -> Vec<OutcomeTable> {
    let mut groups: Vec<(String, String)> = Vec::new();
    for c in cells {
        let g = (
            c.cell.setup.name().to_string(),
            preset_name(c.cell.preset).to_string(),
        );
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let mut tables = Vec::new();
    for (setup, preset) in groups {
        let in_group =
            |c: &&CellData| c.cell.setup.name() == setup && preset_name(c.cell.preset) == preset;
        let mut group: Vec<&CellData> = cells.iter().filter(in_group).collect();
        let order = |c: &&CellData| {
            policies
                .iter()
                .position(|p| p == policy_name(c.cell.policy))
                .unwrap_or(usize::MAX)
        };
        group.sort_by_key(order);
        let reference = group.first().copied();
        let rows = group
            .iter()
            .map(|c| {
                let results: Vec<&Value> = c.results.values().collect();
                let s = OutcomeSummary::of(&results);
                let rates = s.rates();
                let paired = reference.filter(|r| r.cell != c.cell).map(|r| {
                    let common: Vec<u64> = c
                        .results
                        .keys()
                        .filter(|k| r.results.contains_key(k))
                        .copied()
                        .collect();
                    let (mut b, mut d) = (0, 0);
                    for seed in &common {
                        match (held(&r.results[seed]), held(&c.results[seed])) {
                            (true, false) => b += 1,
                            (false, true) => d += 1,
                            _ => {}
                        }
                    }
                    Paired {
                        reference: policy_name(r.cell.policy).to_string(),
                        common: common.len(),
                        reference_only: b,
                        this_only: d,
                        p_value: mcnemar_exact(b, d),
                    }
                });
                OutcomeRow {
                    policy: policy_name(c.cell.policy).to_string(),
                    n: s.n,
                    counts: [s.successes, s.failures, s.aborts],
                    rates: [rates[0].value, rates[1].value, rates[2].value],
                    intervals: [
                        [rates[0].interval.0, rates[0].interval.1],
                        [rates[1].interval.0, rates[1].interval.1],
                        [rates[2].interval.0, rates[2].interval.1],
                    ],
                    search_time_s: pair(s.search_time_s),
                    distance_m: pair(s.distance_m),
                    views: pair(s.views),
                    paired,
                }
            })
            .collect();
        tables.push(OutcomeTable {
            setup,
            preset,
            rows,
        });
    }
    tables
}

/// Table III of every cell.
pub fn latency_tables(cells: &[CellData]) -> Vec<LatencyTable> {
    cells
        .iter()
        .map(|c| LatencyTable {
            cell: c.cell.name(),
            rows: c
                .histograms
                .iter()
                .map(|(name, h)| LatencyStat {
                    name: name.clone(),
                    count: h.len(),
                    mean_std_us: [h.mean(), h.stdev()],
                    p50_p99_us: [h.value_at_quantile(0.5), h.value_at_quantile(0.99)],
                })
                .collect(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mcnemar_matches_the_binomial_tail() {
        // 1 vs 9 discordant pairs: 2·(1 + 10)/1024.
        assert!((mcnemar_exact(1, 9) - 22.0 / 1024.0).abs() < 1e-12);
        assert!((mcnemar_exact(9, 1) - 22.0 / 1024.0).abs() < 1e-12);
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        assert_eq!(mcnemar_exact(5, 5), 1.0);
        // Large counts stay finite (no 2^-n underflow): 0 vs 2000 is astronomically unlikely.
        let p = mcnemar_exact(0, 2000);
        assert!((0.0..1e-300).contains(&p));
        assert!((mcnemar_exact(40, 60) - 0.0569).abs() < 1e-3);
    }
}
