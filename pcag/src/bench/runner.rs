//! Running a bench: the jobs of this shard that still lack results, several pipelines at once
//! (each a `pcag episodes` child with its own iceoryx2 prefix), resumable.
//!
//! The run folder holds `matrix.json` (what is being run) and `cells/<cell>/config.toml` (the
//! configuration every job of the cell runs with); each job writes its episodes into
//! `cells/<cell>/seeds-<first>-<last>[-resume<k>]/` as `pcag episodes` does (results, traces,
//! histograms, logs). A seed counts as done once its `result-<seed>.json` exists anywhere in its
//! cell, so an interrupted bench continues where it stopped, and a folder of another shard can
//! be merged in.

use super::matrix::{Cell, Job, Matrix, Shard};
use crate::progress::ProgressMode;
use crate::report::seed_of;
use config::{Config, PhysicsConfig};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchPlan {
    /// The matrix and seeds.
    pub matrix: Matrix,
    /// The configuration the cells start from (policy and physics preset are the cell's).
    pub config: Config,
    /// The run folder.
    pub out: PathBuf,
    /// Pipelines at once.
    pub parallel: usize,
    /// The share of the jobs this process runs.
    pub shard: Shard,
    /// Progress display.
    pub progress: ProgressMode,
}

/// How a bench run went.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BenchRun {
    /// Episodes this run executed.
    pub episodes_run: usize,
    /// Episodes found done from earlier runs (skipped).
    pub episodes_skipped: usize,
    /// Jobs whose process failed (their missing seeds are listed).
    pub failures: Vec<String>,
    /// Wall time of this run, s.
    pub wall_time_s: f64,
    /// True when SIGINT/SIGTERM stopped it.
    pub interrupted: bool,
}

/// The configuration of one cell: the base with the cell's policy and physics preset.
pub fn cell_config(base: &Config, cell: &Cell) -> Config {
    let mut c = base.clone();
    c.planner.policy = cell.policy;
    c.physics = PhysicsConfig::preset(cell.preset);
    c
}

/// The seeds of a cell that have a result (in any of its job folders).
pub fn done_seeds(cell_dir: &Path) -> BTreeSet<u64> {
    let mut done = BTreeSet::new();
    for path in result_files(cell_dir) {
        if let Some(seed) = seed_of(&path) {
            done.insert(seed);
        }
    }
    done
}

/// Every `result-<seed>.json` below `dir`, in path order.
pub fn result_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if seed_of(&p).is_some() {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn write_matrix(out: &Path, matrix: &Matrix) -> Result<(), String> {
    let path = out.join("matrix.json");
    if let Ok(text) = std::fs::read_to_string(&path) {
        let existing: Matrix =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let same_cells = existing.setups == matrix.setups
            && existing.policies == matrix.policies
            && existing.presets == matrix.presets
            && existing.chunk == matrix.chunk;
        if !same_cells {
            return Err(format!(
                "{} holds another bench ({existing:?}); use a new --out, or the same \
                 setups, policies, presets and chunk",
                path.display()
            ));
        }
        // More seeds extend the bench; the union is what it now covers.
        let mut seeds: BTreeSet<u64> = existing.seeds.into_iter().collect();
        seeds.extend(matrix.seeds.iter().copied());
        let merged = Matrix {
            seeds: seeds.into_iter().collect(),
            ..matrix.clone()
        };
        return crate::report::write_json(
            &path,
            &serde_json::to_value(&merged).map_err(|e| e.to_string())?,
        );
    }
    crate::report::write_json(
        &path,
        &serde_json::to_value(matrix).map_err(|e| e.to_string())?,
    )
}

/// A job's folder for the seeds still missing: its own folder, or the first free
/// `-resume<k>` beside it when an interrupted run left it incomplete.
fn job_dir(cell_dir: &Path, job: &Job) -> PathBuf {
    let base = cell_dir.join(job.folder());
    if !base.exists() {
        return base;
    }
    (1..)
        .map(|k| cell_dir.join(format!("{}-resume{k}", job.folder())))
        .find(|p| !p.exists())
        .expect("a free folder name")
}

/// Creates a cell's folder and writes its configuration, or checks it against the one an
/// earlier run wrote; returns the configuration's path and the seeds already done.
fn prepare_cell(cell_dir: &Path, config: &Config) -> Result<(PathBuf, BTreeSet<u64>), String> {
    std::fs::create_dir_all(cell_dir).map_err(|e| format!("{}: {e}", cell_dir.display()))?;
    let config_path = cell_dir.join("config.toml");
    let text = config.documented_toml();
    match std::fs::read_to_string(&config_path) {
        Ok(existing) if existing != text => {
            return Err(format!(
                "{} was run with another configuration; use a new --out or the same --config",
                config_path.display()
            ))
        }
        Ok(_) => {}
        Err(_) => std::fs::write(&config_path, text)
            .map_err(|e| format!("{}: {e}", config_path.display()))?,
    }
    Ok((config_path, done_seeds(cell_dir)))
}

/// A running job.
struct Running {
    job: Job,
    missing: Vec<u64>,
    dir: PathBuf,
    child: Child,
}

fn spawn(
    exe: &Path,
    job: &Job,
    missing: &[u64],
    config_path: &Path,
    dir: &Path,
) -> Result<Child, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let log = std::fs::File::create(dir.join("bench.log"))
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    let seeds: Vec<String> = missing.iter().map(u64::to_string).collect();
    Command::new(exe)
        .arg("episodes")
        .arg("--seeds")
        .arg(seeds.join(","))
        .arg("--setup")
        .arg(job.cell.setup.name())
        .arg("--config")
        .arg(config_path)
        .arg("--out")
        .arg(dir)
        .arg("--progress")
        .arg("quiet")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::from(log))
        .spawn()
        .map_err(|e| format!("starting a pipeline for {}: {e}", job.cell.name()))
}

fn count_results(dir: &Path) -> usize {
    result_files(dir).len()
}

/// Runs the plan's share of the matrix; returns what it did.
pub fn run_bench(plan: &BenchPlan) -> Result<BenchRun, String> {
    runtime::signals::install();
    let start = Instant::now();
    let cells_dir = plan.out.join("cells");
    std::fs::create_dir_all(&cells_dir).map_err(|e| format!("{}: {e}", cells_dir.display()))?;
    write_matrix(&plan.out, &plan.matrix)?;
    let exe = std::env::current_exe().map_err(|e| format!("finding the pcag executable: {e}"))?;

    let mut run = BenchRun::default();
    let mut queue = Vec::new();
    // Each cell is prepared once: its folder, its configuration (checked against an earlier
    // run's), and the seeds it already has.
    let mut cells: std::collections::HashMap<String, (PathBuf, BTreeSet<u64>)> = Default::default();
    for job in plan
        .matrix
        .jobs()?
        .into_iter()
        .filter(|j| plan.shard.takes(j))
    {
        let cell_dir = cells_dir.join(job.cell.name());
        let (config_path, done) = match cells.entry(job.cell.name()) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => e.insert(prepare_cell(
                &cell_dir,
                &cell_config(&plan.config, &job.cell),
            )?),
        };
        let config_path = config_path.clone();
        let missing: Vec<u64> = job
            .seeds
            .iter()
            .copied()
            .filter(|s| !done.contains(s))
            .collect();
        run.episodes_skipped += job.seeds.len() - missing.len();
        if !missing.is_empty() {
            queue.push((job, missing, config_path, cell_dir));
        }
    }
    let total: usize = queue.iter().map(|q| q.1.len()).sum();
    let bar = match plan.progress {
        ProgressMode::Quiet => None,
        mode => {
            let target = if mode == ProgressMode::Live {
                ProgressDrawTarget::stdout()
            } else {
                ProgressDrawTarget::hidden()
            };
            let bar = ProgressBar::with_draw_target(Some(total as u64), target);
            bar.set_style(
                ProgressStyle::with_template(
                    "{bar:30.cyan/blue} {pos}/{len} episodes  {msg}  {elapsed_precise} elapsed, ETA {eta}",
                )
                .expect("a valid template"),
            );
            Some(bar)
        }
    };
    let say = |text: String| match (&bar, plan.progress) {
        (_, ProgressMode::Quiet) => {}
        (Some(b), ProgressMode::Live) => b.println(text),
        _ => println!("{text}"),
    };
    say(format!(
        "bench {}: {} jobs, {total} episodes to run, {} done before; {} pipelines",
        plan.out.display(),
        queue.len(),
        run.episodes_skipped,
        plan.parallel
    ));

    queue.reverse(); // pop() takes jobs in matrix order
    let mut running: Vec<Running> = Vec::new();
    let mut finished = 0usize;
    loop {
        if runtime::signals::termination_requested() {
            for r in &mut running {
                // SAFETY: kill with the pid of a child this process started.
                unsafe { libc::kill(r.child.id() as i32, libc::SIGTERM) };
            }
            for r in &mut running {
                let _ = r.child.wait();
                finished += count_results(&r.dir);
            }
            run.interrupted = true;
            break;
        }
        while running.len() < plan.parallel.max(1) {
            let Some((job, missing, config_path, cell_dir)) = queue.pop() else {
                break;
            };
            let dir = job_dir(&cell_dir, &job);
            let child = spawn(&exe, &job, &missing, &config_path, &dir)?;
            running.push(Running {
                job,
                missing,
                dir,
                child,
            });
        }
        if running.is_empty() {
            break;
        }
        let mut i = 0;
        while i < running.len() {
            let status = running[i].child.try_wait().map_err(|e| e.to_string())?;
            let Some(status) = status else {
                i += 1;
                continue;
            };
            let r = running.swap_remove(i);
            let got = count_results(&r.dir);
            finished += got;
            let line = format!(
                "{} seeds {:?}: {got}/{} episodes ({})",
                r.job.cell.name(),
                r.missing,
                r.missing.len(),
                crate::supervisor::describe_exit(&status)
            );
            if !status.success() || got < r.missing.len() {
                run.failures
                    .push(format!("{line}; see {}/bench.log", r.dir.display()));
                say(format!("failed: {line}"));
            } else if plan.progress == ProgressMode::Plain {
                say(format!(
                    "{line}; {}/{total} episodes, {:.0} s",
                    finished,
                    start.elapsed().as_secs_f64()
                ));
            }
        }
        if let Some(b) = &bar {
            let in_flight: usize = running.iter().map(|r| count_results(&r.dir)).sum();
            b.set_position((finished + in_flight) as u64);
            b.set_message(format!("{} running", running.len()));
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    run.episodes_run = finished;
    run.wall_time_s = start.elapsed().as_secs_f64();
    Ok(run)
}
