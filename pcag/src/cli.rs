//! Command-line arguments and dispatch.

use crate::episodes::{run_episodes, EpisodePlan};
use crate::progress::ProgressMode;
use clap::{Args, Parser, Subcommand, ValueEnum};
use config::{Config, Mode};
use runtime::stage::StageContext;
use std::path::PathBuf;
use wire::services::Stage;
use wire::Setup;

/// Probabilistic closed-loop active grasping.
#[derive(Debug, Parser)]
#[command(name = "pcag", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The setups of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SetupArg {
    /// Four upright boxes or cylinders; the target is the most occluded visible one.
    Clutter,
    /// One object.
    Single,
    /// A short target among taller neighbours, seen only through two openings.
    Occluded,
    /// The clutter layout with a shiny (noisy, dropping out) pair of faces on every object.
    Noisy,
}

impl From<SetupArg> for Setup {
    fn from(s: SetupArg) -> Setup {
        match s {
            SetupArg::Clutter => Setup::Clutter,
            SetupArg::Single => Setup::Single,
            SetupArg::Occluded => Setup::Occluded,
            SetupArg::Noisy => Setup::Noisy,
        }
    }
}

/// Time modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Deterministic: the sim waits for every reply.
    Lockstep,
    /// Follows the wall clock.
    Realtime,
}

/// Options shared by the commands that run episodes.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Setup of the episode(s).
    #[arg(long, value_enum, default_value_t = SetupArg::Clutter)]
    pub setup: SetupArg,
    /// Time mode (overrides `clock.mode` of the configuration).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Configuration file (TOML; see `pcag config`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Folder for result.json and the histograms (default: a new folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Single setup: a folder of mesh folders (OBJ + model.urdf), e.g. assets/ycb;
    /// sets `[sim] single_mesh_dir`. Default: the built-in objects.
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// Print nothing but errors (same as `--progress quiet`).
    #[arg(long)]
    pub quiet: bool,
    /// Progress display: `auto` is `live` on a terminal, else `plain`; `live` = a live line per
    /// episode and a bar with ETA; `plain` = one line per episode; `views` = also a line per view.
    #[arg(long, value_enum, default_value_t = ProgressArg::Auto)]
    pub progress: ProgressArg,
    /// iceoryx2 prefix of the run (default: unique per run).
    #[arg(long)]
    pub ipc_prefix: Option<String>,
}

/// Progress displays (see [`crate::progress`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProgressArg {
    /// Live on a terminal, plain otherwise.
    Auto,
    /// A live line per episode and a bar with ETA.
    Live,
    /// One line per finished episode.
    Plain,
    /// A line per view and per finished episode.
    Views,
    /// Nothing but errors.
    Quiet,
}

impl ProgressArg {
    fn mode(self) -> ProgressMode {
        match self {
            ProgressArg::Auto => ProgressMode::detect(),
            ProgressArg::Live => ProgressMode::Live,
            ProgressArg::Plain => ProgressMode::Plain,
            ProgressArg::Views => ProgressMode::Views,
            ProgressArg::Quiet => ProgressMode::Quiet,
        }
    }
}

/// Options of a stage process.
#[derive(Debug, Args)]
pub struct StageArgs {
    /// Configuration file (TOML).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// iceoryx2 prefix of the run (the launcher sets a unique one).
    #[arg(long, default_value = "pcag_")]
    pub ipc_prefix: String,
    /// Folder for the latency histograms written on exit.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Restarts of this stage before this process (set by the launcher).
    #[arg(long, default_value_t = 0)]
    pub restart: u32,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one simulated episode with all five processes; print progress and the outcome.
    Demo {
        /// Scene and noise seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Run one episode per seed with the same five processes; write one result per seed.
    Episodes {
        /// Seeds, comma separated (for example 1,2,3) or a range (0..10).
        #[arg(long, default_value = "0..3")]
        seeds: String,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Write `report.md` and its PNG plots for a run folder (`demo` and `episodes` do this
    /// at the end of every run).
    Report {
        /// The run folder (holds result.json or result-<seed>.json, hist/, latency.json).
        run_dir: PathBuf,
    },
    /// Run a matrix of setups × policies × physics presets over seeds, several pipelines at
    /// once, resumable (run the same command again to continue); writes bench.md, bench.json and
    /// plots. `pcag bench merge` combines the folders of `--shard i/n` runs.
    #[command(args_conflicts_with_subcommands = true)]
    Bench {
        /// `merge` or `report`; without one, run the bench.
        #[command(subcommand)]
        action: Option<BenchCommand>,
        #[command(flatten)]
        args: BenchArgs,
    },
    /// Run episodes under a schedule of faults (SIGKILL / SIGSTOP of chosen stages), sample
    /// every stage's memory, fds and threads, compare each result with a fault-free run; writes
    /// soak.json, soak.md, rss.png and exits 1 on a lost episode, a divergence or a leak.
    Soak(crate::soak::SoakArgs),
    /// Print the default configuration (TOML, every key documented).
    Config,
    /// Remove the shared memory of a run whose processes all died (for example after SIGKILL of
    /// the launcher); refuses while a process of the prefix is alive.
    Cleanup {
        /// The run's iceoryx2 prefix (in its run.json, or the `pcag<pid>x…_` file names in /dev/shm).
        #[arg(long)]
        ipc_prefix: String,
    },
    /// Work with fused maps.
    Map {
        /// What to do.
        #[command(subcommand)]
        action: MapCommand,
    },
    /// Run the simulated robot and camera.
    Sim(StageArgs),
    /// Run the depth integrator.
    Integrator(StageArgs),
    /// Run the view planner.
    Planner(StageArgs),
    /// Run the grasp evaluator.
    Grasper(StageArgs),
    /// Run the velocity controller.
    Controller(StageArgs),
}

/// Options of `pcag bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Setups, comma separated.
    #[arg(long, default_value = "clutter")]
    pub setups: String,
    /// Planner policies, comma separated; the first is the reference of the paired tests.
    #[arg(
        long,
        default_value = "average-entropy,summed-entropy,rear-side,top-view,circular,initial-view"
    )]
    pub policies: String,
    /// Physics presets, comma separated (pcag, paper).
    #[arg(long, default_value = "pcag")]
    pub presets: String,
    /// Seeds of every cell: a list or range as for `episodes`.
    #[arg(long, default_value = "0..100")]
    pub seeds: String,
    /// Pipelines at once (default: the number of cores).
    #[arg(long)]
    pub parallel: Option<usize>,
    /// Seeds per job (one `pcag episodes` process): the unit of parallelism and sharding.
    #[arg(long, default_value_t = 10)]
    pub chunk: usize,
    /// Run only share i of n of the jobs (0-based), for example on one node of a job array.
    #[arg(long)]
    pub shard: Option<String>,
    /// Single setup: a folder of mesh folders (sets `[sim] single_mesh_dir`).
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// Configuration file the cells start from (their policy and preset replace its own).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Bench folder (run the same command again to continue an interrupted bench).
    #[arg(long, default_value = "runs/bench")]
    pub out: PathBuf,
    /// Progress display (as for `episodes`).
    #[arg(long, value_enum, default_value_t = ProgressArg::Auto)]
    pub progress: ProgressArg,
}

/// `pcag bench` subcommands.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Combine the folders of sharded runs into one bench folder and write its report; a folder
    /// after the first may run some of the policies over more seeds (an extension).
    Merge {
        /// The shard folders, then any extensions.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// The merged folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Write the report of a bench folder again.
    Report {
        /// The bench folder.
        dir: PathBuf,
    },
}

/// `pcag map` subcommands.
#[derive(Debug, Subcommand)]
pub enum MapCommand {
    /// Fuse frames of a simulated scene from its start view and write the surface as PLY,
    /// coloured by the estimation variance 1/W (the paper's figure 2).
    Export {
        /// Setup of the scene.
        #[arg(long, value_enum, default_value_t = SetupArg::Clutter)]
        setup: SetupArg,
        /// Scene and noise seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Frames to fuse.
        #[arg(long, default_value_t = 30)]
        frames: u32,
        /// Extra surface noise σ_m of the target object, m (a "reflective" surface).
        #[arg(long, default_value_t = 0.003)]
        target_noise: f64,
        /// Configuration file (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output PLY file.
        #[arg(long, default_value = "map.ply")]
        out: PathBuf,
    },
}

/// Parses a seed list: `1,2,3`, `0..10` (exclusive end) or a mix (`0..3,7`).
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, String> {
    let mut seeds = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        if let Some((a, b)) = part.split_once("..") {
            let a: u64 = a
                .trim()
                .parse()
                .map_err(|_| format!("bad seed range start in {part:?}"))?;
            let b: u64 = b
                .trim()
                .parse()
                .map_err(|_| format!("bad seed range end in {part:?}"))?;
            if b <= a {
                return Err(format!("empty seed range {part:?}"));
            }
            seeds.extend(a..b);
        } else {
            seeds.push(part.parse().map_err(|_| format!("bad seed {part:?}"))?);
        }
    }
    if seeds.is_empty() {
        return Err("no seeds given".into());
    }
    Ok(seeds)
}

fn load_config(path: &Option<PathBuf>) -> Result<Config, String> {
    match path {
        Some(p) => Config::from_file(p).map_err(|e| e.to_string()),
        None => Ok(Config::default()),
    }
}

fn run_stage(stage: Stage, args: StageArgs) -> Result<i32, String> {
    let config = load_config(&args.config)?;
    runtime::signals::install();
    runtime::signals::die_with_parent();
    let ctx = StageContext {
        prefix: args.ipc_prefix,
        out_dir: args.out,
        restart: args.restart,
        config,
    };
    let result = match stage {
        Stage::Sim => sim::process::run(&ctx),
        Stage::Integrator => integrator::process::run(&ctx),
        Stage::Planner => planner::process::run(&ctx),
        Stage::Grasper => grasper::process::run(&ctx),
        Stage::Controller => controller::process::run(&ctx),
    };
    result
        .map(|_| 0)
        .map_err(|e| format!("{}: {e}", stage.name()))
}

/// `--objects DIR`: the single setup's mesh folders, checked and made absolute (the stage
/// processes may run from another folder).
fn use_objects(config: &mut Config, objects: &Option<PathBuf>) -> Result<(), String> {
    if let Some(dir) = objects {
        let dir = dir
            .canonicalize()
            .map_err(|e| format!("--objects {}: {e}", dir.display()))?;
        sim::mesh::mesh_folders(&dir).map_err(|e| format!("--objects: {}", e.0))?;
        config.sim.single_mesh_dir = dir.display().to_string();
    }
    Ok(())
}

fn plan_run(run: RunArgs, seeds: Vec<u64>, single_result: bool) -> Result<EpisodePlan, String> {
    let mut config = load_config(&run.config)?;
    use_objects(&mut config, &run.objects)?;
    if let Some(m) = run.mode {
        config.clock.mode = match m {
            ModeArg::Lockstep => Mode::Lockstep,
            ModeArg::Realtime => Mode::Realtime,
        };
    }
    config.validate().map_err(|e| e.to_string())?;
    Ok(EpisodePlan {
        config,
        setup: run.setup.into(),
        seeds,
        out: run.out,
        progress: if run.quiet {
            ProgressMode::Quiet
        } else {
            run.progress.mode()
        },
        single_result,
        ipc_prefix: run.ipc_prefix,
    })
}

fn split_list(text: &str) -> Vec<String> {
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect()
}

fn run_bench(args: BenchArgs) -> Result<i32, String> {
    use crate::bench::matrix::{Matrix, Shard};
    let mut config = load_config(&args.config)?;
    use_objects(&mut config, &args.objects)?;
    config.validate().map_err(|e| e.to_string())?;
    let matrix = Matrix {
        setups: split_list(&args.setups),
        policies: split_list(&args.policies),
        presets: split_list(&args.presets),
        seeds: parse_seeds(&args.seeds)?,
        chunk: args.chunk.max(1),
    };
    matrix.jobs()?; // every name is known before anything starts
    let parallel = args
        .parallel
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let plan = crate::bench::runner::BenchPlan {
        matrix,
        config,
        out: args.out.clone(),
        parallel,
        shard: args.shard.as_deref().map_or(Ok(Shard::ALL), Shard::parse)?,
        progress: args.progress.mode(),
    };
    let run = crate::bench::runner::run_bench(&plan)?;
    let per_hour = crate::bench::run_log::per_hour(run.episodes_run as u64, run.wall_time_s);
    crate::bench::run_log::record_run(
        &args.out,
        serde_json::json!({
            "episodes_run": run.episodes_run,
            "episodes_skipped": run.episodes_skipped,
            "wall_time_s": run.wall_time_s,
            "parallel": parallel,
            "episodes_per_hour": per_hour,
            "shard": args.shard,
            "failures": run.failures,
            "interrupted": run.interrupted,
        }),
    )?;
    let quiet = plan.progress == ProgressMode::Quiet;
    if !quiet {
        println!(
            "{} episodes run ({} done before) in {:.0} s: {per_hour:.0} episodes per hour",
            run.episodes_run, run.episodes_skipped, run.wall_time_s
        );
    }
    if run.interrupted {
        eprintln!("pcag: bench interrupted; run the same command to continue");
        return Ok(130);
    }
    match crate::bench::write_bench_report(&args.out) {
        Ok(path) if !quiet => println!("wrote {}", path.display()),
        Ok(_) => {}
        Err(e) => eprintln!("pcag: bench report: {e}"),
    }
    if !run.failures.is_empty() {
        for f in &run.failures {
            eprintln!("pcag: {f}");
        }
        return Ok(1);
    }
    Ok(0)
}

/// Runs a parsed command line; returns the exit code.
pub fn run(cli: Cli) -> Result<i32, String> {
    match cli.command {
        Command::Report { run_dir } => {
            let path = crate::run_report::write_report(&run_dir)?;
            println!("wrote {}", path.display());
            Ok(0)
        }
        Command::Bench { action, args } => match action {
            Some(BenchCommand::Merge { shards, out }) => {
                let path = crate::bench::merge(&shards, &out)?;
                println!("wrote {}", path.display());
                Ok(0)
            }
            Some(BenchCommand::Report { dir }) => {
                let path = crate::bench::write_bench_report(&dir)?;
                println!("wrote {}", path.display());
                Ok(0)
            }
            None => run_bench(args),
        },
        Command::Config => {
            print!("{}", Config::default().documented_toml());
            Ok(0)
        }
        Command::Map {
            action:
                MapCommand::Export {
                    setup,
                    seed,
                    frames,
                    target_noise,
                    config,
                    out,
                },
        } => {
            let config = load_config(&config)?;
            if !(target_noise.is_finite() && target_noise >= 0.0) {
                return Err(format!(
                    "--target-noise must be a non-negative length in metres, got {target_noise}"
                ));
            }
            let s =
                crate::map_export::export(&config, setup.into(), seed, frames, target_noise, &out)?;
            println!("wrote {} ({} surface points)", out.display(), s.points);
            println!(
                "target (σ_m = {:.1} mm): mean 1/W {:.3e} m², mean τ̂ {:.2} mm; other surfaces: mean 1/W {:.3e} m², mean τ̂ {:.2} mm",
                target_noise * 1e3, s.target.0, s.target.1 * 1e3, s.others.0, s.others.1 * 1e3
            );
            Ok(0)
        }
        Command::Cleanup { ipc_prefix } => {
            let (removed, failed, alive) =
                runtime::ipc::finish_domain(&ipc_prefix).map_err(|e| e.to_string())?;
            let left = runtime::ipc::leftover_files(&ipc_prefix);
            println!("{ipc_prefix}: {removed} dead nodes removed, {failed} failed, {alive} alive, {} files left", left.len());
            if alive > 0 {
                return Err(format!(
                    "{alive} processes of {ipc_prefix} are still alive; stop them first"
                ));
            }
            Ok(if left.is_empty() && failed == 0 { 0 } else { 1 })
        }
        Command::Demo { seed, run } => run_episodes(plan_run(run, vec![seed], true)?),
        Command::Episodes { seeds, run } => {
            run_episodes(plan_run(run, parse_seeds(&seeds)?, false)?)
        }
        Command::Soak(a) => crate::soak::run(&a, &parse_seeds(&a.seeds)?),
        Command::Sim(a) => run_stage(Stage::Sim, a),
        Command::Integrator(a) => run_stage(Stage::Integrator, a),
        Command::Planner(a) => run_stage(Stage::Planner, a),
        Command::Grasper(a) => run_stage(Stage::Grasper, a),
        Command::Controller(a) => run_stage(Stage::Controller, a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_lists_and_ranges_parse() {
        assert_eq!(parse_seeds("1,2,3").unwrap(), vec![1, 2, 3]);
        assert_eq!(parse_seeds("0..3,7").unwrap(), vec![0, 1, 2, 7]);
        assert!(parse_seeds("3..3").is_err());
        assert!(parse_seeds("x").is_err());
    }
}
