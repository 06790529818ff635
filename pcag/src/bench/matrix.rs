//! The bench matrix: cells (setup × policy × physics preset), each run over the same seeds,
//! cut into jobs of a few seeds; a shard takes every n-th job.

use config::{PhysicsPreset, PlannerPolicy};
use serde::{Deserialize, Serialize};
use wire::Setup;

/// One cell of the matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cell {
    /// Scene setup.
    pub setup: Setup,
    /// Planner policy.
    pub policy: PlannerPolicy,
    /// Physics preset.
    pub preset: PhysicsPreset,
}

/// The TOML/command-line name of a policy.
pub fn policy_name(p: PlannerPolicy) -> &'static str {
    match p {
        PlannerPolicy::AverageEntropy => "average-entropy",
        PlannerPolicy::SummedEntropy => "summed-entropy",
        PlannerPolicy::RearSide => "rear-side",
        PlannerPolicy::InitialView => "initial-view",
        PlannerPolicy::TopView => "top-view",
        PlannerPolicy::Circular => "circular",
    }
}

/// Every policy, the paper's first (the one the others are compared with).
pub const ALL_POLICIES: [PlannerPolicy; 6] = [
    PlannerPolicy::AverageEntropy,
    PlannerPolicy::SummedEntropy,
    PlannerPolicy::RearSide,
    PlannerPolicy::TopView,
    PlannerPolicy::Circular,
    PlannerPolicy::InitialView,
];

/// Parses a policy name.
pub fn parse_policy(name: &str) -> Result<PlannerPolicy, String> {
    ALL_POLICIES
        .into_iter()
        .find(|p| policy_name(*p) == name)
        .ok_or_else(|| {
            let names: Vec<&str> = ALL_POLICIES.iter().map(|p| policy_name(*p)).collect();
            format!("unknown policy {name:?}; one of {}", names.join(", "))
        })
}

/// The TOML name of a preset.
pub fn preset_name(p: PhysicsPreset) -> &'static str {
    match p {
        PhysicsPreset::Pcag => "pcag",
        PhysicsPreset::Paper => "paper",
    }
}

/// Parses a preset name.
pub fn parse_preset(name: &str) -> Result<PhysicsPreset, String> {
    [PhysicsPreset::Pcag, PhysicsPreset::Paper]
        .into_iter()
        .find(|p| preset_name(*p) == name)
        .ok_or_else(|| format!("unknown physics preset {name:?}; one of pcag, paper"))
}

impl Cell {
    /// The cell's folder name: `<setup>-<policy>-<preset>`.
    pub fn name(&self) -> String {
        format!(
            "{}-{}-{}",
            self.setup.name(),
            policy_name(self.policy),
            preset_name(self.preset)
        )
    }

    /// Parses a folder name made by [`Cell::name`].
    pub fn parse(name: &str) -> Option<Cell> {
        let (setup, rest) = name.split_once('-')?;
        let setup = Setup::ALL.into_iter().find(|s| s.name() == setup)?;
        let (policy, preset) = rest.rsplit_once('-')?;
        Some(Cell {
            setup,
            policy: parse_policy(policy).ok()?,
            preset: parse_preset(preset).ok()?,
        })
    }
}

/// What a bench runs: the matrix and the seeds of every cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Matrix {
    /// Setups, by name.
    pub setups: Vec<String>,
    /// Policies, by name (the first is the one the others are compared with).
    pub policies: Vec<String>,
    /// Physics presets, by name.
    pub presets: Vec<String>,
    /// Seeds of every cell.
    pub seeds: Vec<u64>,
    /// Seeds per job (one `pcag episodes` run).
    pub chunk: usize,
}

/// One job: a cell's episodes for a few seeds, run by one pipeline.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// Index in the full job list (shards take every n-th).
    pub index: usize,
    /// The cell.
    pub cell: Cell,
    /// Its seeds.
    pub seeds: Vec<u64>,
}

impl Job {
    /// The job's folder inside its cell's: `seeds-<first>-<last>`.
    pub fn folder(&self) -> String {
        format!(
            "seeds-{}-{}",
            self.seeds.first().copied().unwrap_or(0),
            self.seeds.last().copied().unwrap_or(0)
        )
    }
}

impl Matrix {
    /// The cells, setup-major, then policy, then preset.
    pub fn cells(&self) -> Result<Vec<Cell>, String> {
        let mut cells = Vec::new();
        for s in &self.setups {
            let setup = Setup::ALL
                .into_iter()
                .find(|x| x.name() == s)
                .ok_or_else(|| format!("unknown setup {s:?}"))?;
            for p in &self.policies {
                for r in &self.presets {
                    cells.push(Cell {
                        setup,
                        policy: parse_policy(p)?,
                        preset: parse_preset(r)?,
                    });
                }
            }
        }
        Ok(cells)
    }

    /// Every job, in a fixed order: cell by cell, seeds in chunks.
    pub fn jobs(&self) -> Result<Vec<Job>, String> {
        let chunk = self.chunk.max(1);
        let mut jobs = Vec::new();
        for cell in self.cells()? {
            for seeds in self.seeds.chunks(chunk) {
                jobs.push(Job {
                    index: jobs.len(),
                    cell,
                    seeds: seeds.to_vec(),
                });
            }
        }
        Ok(jobs)
    }
}

/// A share of the jobs: `i/n` takes jobs `i, i + n, i + 2n, …`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0-based.
    pub index: usize,
    /// Shards in all.
    pub count: usize,
}

impl Shard {
    /// The whole matrix.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/n` (0 ≤ i < n).
    pub fn parse(text: &str) -> Result<Shard, String> {
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| format!("--shard {text:?}: expected i/n, for example 0/4"))?;
        let (index, count): (usize, usize) = (
            i.trim()
                .parse()
                .map_err(|_| format!("--shard {text:?}: bad index"))?,
            n.trim()
                .parse()
                .map_err(|_| format!("--shard {text:?}: bad count"))?,
        );
        if count == 0 || index >= count {
            return Err(format!("--shard {text:?}: needs 0 ≤ i < n"));
        }
        Ok(Shard { index, count })
    }

    /// True when this shard runs `job`.
    pub fn takes(&self, job: &Job) -> bool {
        job.index % self.count == self.index
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matrix() -> Matrix {
        Matrix {
            setups: vec!["clutter".into(), "single".into()],
            policies: vec!["average-entropy".into(), "top-view".into()],
            presets: vec!["pcag".into()],
            seeds: (0..25).collect(),
            chunk: 10,
        }
    }

    #[test]
    fn jobs_cover_every_cell_and_seed_once_and_shards_partition_them() {
        let m = matrix();
        let jobs = m.jobs().unwrap();
        assert_eq!(jobs.len(), 4 * 3, "4 cells × 3 chunks of ≤ 10 seeds");
        let seeds: usize = jobs.iter().map(|j| j.seeds.len()).sum();
        assert_eq!(seeds, 4 * 25);
        for n in 1..5 {
            let mut taken = vec![0; jobs.len()];
            for i in 0..n {
                let shard = Shard { index: i, count: n };
                for j in jobs.iter().filter(|j| shard.takes(j)) {
                    taken[j.index] += 1;
                }
            }
            assert!(taken.iter().all(|t| *t == 1), "{n} shards: {taken:?}");
        }
    }

    #[test]
    fn cell_names_round_trip_and_shards_parse() {
        for cell in matrix().cells().unwrap() {
            assert_eq!(Cell::parse(&cell.name()), Some(cell));
        }
        assert_eq!(Shard::parse("1/4").unwrap(), Shard { index: 1, count: 4 });
        assert!(Shard::parse("4/4").is_err());
        assert!(Shard::parse("x").is_err());
        assert!(parse_policy("best").is_err());
    }
}
