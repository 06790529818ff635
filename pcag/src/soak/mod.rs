//! `pcag soak`: episodes under a schedule of faults, with a verdict.
//!
//! It runs `pcag episodes` over the seeds as a child process and, while that runs, every
//! `--fault-every-s` sends a fault (SIGKILL, or SIGSTOP and SIGCONT after `--stop-s`) to a stage
//! drawn from `--stages`, or loads every core for `--hog-s` (a CPU hog: busy threads of the soak
//! itself at normal priority); the schedule is a function of `--fault-seed`. Every second it samples
//! each stage process (RSS, open fds, threads). At the end it compares every `result.json` with
//! a fault-free run of the same seeds and configuration (`--reference`, or one run first into
//! `<out>/reference`; lockstep only) and writes `soak.json`, `soak.md` and `rss.png`. With
//! `--duration-s` the seeds are run again and again, each pass into `soak/pass-K` and compared
//! with the same reference, until that much wall time has passed. It exits
//! with 1 on a lost episode, a divergence from the reference, or a leak (private memory growing
//! after warm-up, fds or threads above their earlier high-water mark all through the last
//! quarter, shared memory of the run left, a zombie left unreaped; a process watched for less
//! than 30 s is not judged for growth). `soak.json` keeps every process's samples.

mod probe;
mod verdict;
mod watch;

use crate::cli::SetupArg;
use probe::ProcessSample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Options of `pcag soak`.
#[derive(Debug, clap::Args)]
pub struct SoakArgs {
    /// Seeds, comma separated or a range (0..10); each is one episode.
    #[arg(long, default_value = "0..10")]
    pub seeds: String,
    /// Setups of the episodes (as `pcag episodes --setup`), comma separated; with
    /// `--duration-s` the passes cycle through them.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "clutter")]
    pub setup: Vec<SetupArg>,
    /// Configuration file (TOML).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Single setup: a folder of mesh folders (as `pcag episodes --objects`).
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// Stages that get faults, comma separated.
    #[arg(long, default_value = "integrator,planner,grasper,controller")]
    pub stages: String,
    /// Fault kinds, comma separated: `kill` (SIGKILL), `stop` (SIGSTOP, then SIGCONT), `hog`
    /// (every core busy for `--hog-s`).
    #[arg(long, default_value = "kill,stop")]
    pub faults: String,
    /// Wall time between faults, s.
    #[arg(long, default_value_t = 5.0)]
    pub fault_every_s: f64,
    /// How long a stopped stage stays stopped, s.
    #[arg(long, default_value_t = 1.0)]
    pub stop_s: f64,
    /// How long a CPU hog keeps every core busy, s.
    #[arg(long, default_value_t = 2.0)]
    pub hog_s: f64,
    /// Seed of the fault schedule.
    #[arg(long, default_value_t = 1)]
    pub fault_seed: u64,
    /// Run the seeds again and again (passes) until this much wall time has passed, s; a pass
    /// under way is finished (0: one pass).
    #[arg(long, default_value_t = 0.0)]
    pub duration_s: f64,
    /// A fault-free `pcag episodes` folder of the same seeds and configuration to compare with
    /// (default: one is run first into `<out>/reference`).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// A fault sent to a stage.
#[derive(Debug, Clone)]
struct Fault {
    at_s: f64,
    stage: String,
    kind: &'static str,
    pid: u32,
    /// When it was sent, monotonic ns.
    at_mono_ns: u64,
    /// Wall time until the stage had a new process (kills), s.
    respawn_s: Option<f64>,
    /// Wall time until the stage's output stream carried a message sent after the fault (its
    /// plans, map or commands flowing again), s.
    recovery_s: Option<f64>,
}

/// Everything sampled of one process.
#[derive(Debug, Default)]
struct Track {
    stage: String,
    /// The pass (launcher) it belongs to.
    pass: usize,
    samples: Vec<(f64, ProcessSample)>,
}

/// Runs a soak; returns the exit code (0: no lost episode, divergence or leak).
pub fn run(args: &SoakArgs, seeds: &[u64]) -> Result<i32, String> {
    let stages: Vec<String> = args.stages.split(',').map(str::to_string).collect();
    if let Some(bad) = stages.iter().find(|s| {
        !wire::services::Stage::ALL
            .iter()
            .any(|t| t.name() == s.as_str())
    }) {
        return Err(format!(
            "unknown stage {bad:?} in --stages (sim, integrator, planner, grasper, controller)"
        ));
    }
    let kinds: Vec<&'static str> = args
        .faults
        .split(',')
        .map(|k| match k {
            "kill" => Ok("kill"),
            "stop" => Ok("stop"),
            "hog" => Ok("hog"),
            other => Err(format!("unknown fault {other:?} (kill, stop, hog)")),
        })
        .collect::<Result<_, _>>()?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let lockstep = match &args.config {
        Some(p) => config::Config::from_file(p).map_err(|e| e.to_string())?,
        None => config::Config::default(),
    }
    .clock
    .mode
        == config::Mode::Lockstep;
    let setups = &args.setup;
    if setups.is_empty() {
        return Err("--setup names no setup".into());
    }
    if args.reference.is_some() && setups.len() > 1 {
        return Err("--reference holds one setup's results; give one --setup with it".into());
    }
    // One fault-free reference per setup (lockstep only).
    let mut references = Vec::new();
    for &setup in setups {
        let dir = match &args.reference {
            Some(r) => r.clone(),
            None if !lockstep => PathBuf::new(),
            None if setups.len() == 1 => args.out.join("reference"),
            None => args.out.join(format!("reference-{}", setup_name(setup))),
        };
        let missing = !seeds
            .iter()
            .all(|s| dir.join(format!("result-{s}.json")).exists());
        if lockstep && args.reference.is_none() && missing {
            eprintln!(
                "pcag soak: the fault-free reference run first ({} episodes, {})",
                seeds.len(),
                setup_name(setup)
            );
            let status = episodes(
                args,
                setup,
                seeds,
                &dir,
                None,
                Stdio::null(),
                Stdio::inherit(),
            )?
            .wait()
            .map_err(|e| e.to_string())?;
            if !status.success() {
                return Err(format!("the reference run failed ({status})"));
            }
        }
        references.push(dir);
    }
    let log = std::fs::File::create(args.out.join("soak.log")).map_err(|e| e.to_string())?;
    let prefix = format!("pcagsoak{}_", std::process::id());
    let pass_dir = |k: usize| {
        if args.duration_s > 0.0 {
            args.out.join("soak").join(format!("pass-{k}"))
        } else {
            args.out.join("soak")
        }
    };
    // The launcher's output and its restart messages go to the log; the soak prints progress.
    let start_pass = |k: usize| -> Result<Child, String> {
        let out = log.try_clone().map_err(|e| e.to_string())?;
        let errors = log.try_clone().map_err(|e| e.to_string())?;
        episodes(
            args,
            setups[k % setups.len()],
            seeds,
            &pass_dir(k),
            Some(&prefix),
            Stdio::from(out),
            Stdio::from(errors),
        )
    };
    let mut passes = vec![pass_dir(0)];
    let mut child = start_pass(0)?;
    let mut watch: Option<watch::Watch> = None;
    let mut rng = ChaCha8Rng::seed_from_u64(args.fault_seed);
    let start = Instant::now();
    // By pid and start time: a pid is reused once its process is gone.
    let mut tracks: BTreeMap<(u32, u64), Track> = BTreeMap::new();
    let mut faults: Vec<Fault> = Vec::new();
    let mut stopped: Vec<(u32, Instant)> = Vec::new();
    let mut next_fault = args.fault_every_s;
    let mut next_progress = 5.0;
    let mut launcher = child.id();
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            if !status.success() || start.elapsed().as_secs_f64() >= args.duration_s {
                break status;
            }
            // The next pass, in a domain of the same name: the launcher removed its own.
            drop(watch.take());
            child = start_pass(passes.len())?;
            passes.push(pass_dir(passes.len()));
            launcher = child.id();
        }
        std::thread::sleep(Duration::from_millis(200));
        let now = start.elapsed().as_secs_f64();
        for (pid, since) in &stopped {
            if since.elapsed().as_secs_f64() >= args.stop_s {
                signal(*pid, libc::SIGCONT);
            }
        }
        stopped.retain(|(_, since)| since.elapsed().as_secs_f64() < args.stop_s);
        // The launcher creates the run's domain; subscribe once it is there.
        if watch.is_none() && now > 1.0 {
            watch = watch::Watch::open(&prefix).ok();
        }
        if let Some(w) = &watch {
            for (stage, sent) in w.drain().map_err(|e| e.to_string())? {
                for f in faults
                    .iter_mut()
                    .filter(|f| f.recovery_s.is_none() && f.stage == stage)
                {
                    if sent > f.at_mono_ns {
                        f.recovery_s = Some((sent - f.at_mono_ns) as f64 * 1e-9);
                    }
                }
            }
        }
        let running = probe::children(launcher);
        for (pid, name) in &running {
            let Some(s) = probe::sample(*pid) else {
                continue;
            };
            let Some(started) = probe::start_ticks(*pid) else {
                continue;
            };
            let track = tracks.entry((*pid, started)).or_default();
            track.pass = passes.len() - 1;
            // A zombie has no command line left: keep the name it had.
            if !name.is_empty() {
                track.stage.clone_from(name);
            }
            if track.samples.last().is_none_or(|(t, _)| now - t >= 1.0) {
                track.samples.push((now, s));
            }
        }
        for f in faults
            .iter_mut()
            .filter(|f| f.respawn_s.is_none() && f.kind == "kill")
        {
            if running.iter().any(|(p, n)| *n == f.stage && *p != f.pid) {
                f.respawn_s = Some(now - f.at_s);
            }
        }
        if now >= next_fault && !stages.is_empty() && !kinds.is_empty() {
            next_fault += args.fault_every_s;
            let stage = stages[rng.random_range(0..stages.len())].clone();
            let kind = kinds[rng.random_range(0..kinds.len())];
            if kind == "hog" {
                hog(args.hog_s);
                faults.push(Fault {
                    at_s: now,
                    stage: "every core".into(),
                    kind,
                    pid: 0,
                    at_mono_ns: runtime::clock::monotonic_ns(),
                    respawn_s: None,
                    recovery_s: None,
                });
            } else if let Some((pid, _)) = running.iter().find(|(_, n)| *n == stage) {
                if kind == "kill" {
                    signal(*pid, libc::SIGKILL);
                } else {
                    signal(*pid, libc::SIGSTOP);
                    stopped.push((*pid, Instant::now()));
                }
                faults.push(Fault {
                    at_s: now,
                    stage,
                    kind,
                    pid: *pid,
                    at_mono_ns: runtime::clock::monotonic_ns(),
                    respawn_s: None,
                    recovery_s: None,
                });
            }
        }
        if now >= next_progress {
            next_progress += 5.0;
            let done: usize = passes
                .iter()
                .map(|d| {
                    seeds
                        .iter()
                        .filter(|s| d.join(format!("result-{s}.json")).exists())
                        .count()
                })
                .sum();
            eprintln!(
                "pcag soak: {now:.0} s, pass {}, episodes {done}, faults {}, restarts {}",
                passes.len(),
                faults.len(),
                restarts(&tracks)
            );
        }
    };
    for (pid, _) in &stopped {
        signal(*pid, libc::SIGCONT);
    }
    // The launcher has ended; the soak's own node was the last of the domain.
    drop(watch);
    let _ = runtime::ipc::finish_domain(&prefix);
    let elapsed = start.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_millis(300));
    let left: Vec<String> = runtime::ipc::leftover_files(&prefix)
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let summary = judge(
        args,
        seeds,
        &passes,
        lockstep.then_some(references.as_slice()),
        &tracks,
        &faults,
        &left,
    );
    let report = json!({
        "seeds": seeds,
        "passes": passes.len(),
        "wall_s": elapsed,
        "launcher_exit": crate::supervisor::describe_exit(&status),
        "launcher_error": last_error(&args.out.join("soak.log")),
        "faults": faults.iter().map(|f| json!({
            "at_s": f.at_s, "stage": f.stage, "kind": f.kind, "pid": f.pid, "respawn_s": f.respawn_s,
            "recovery_s": f.recovery_s,
        })).collect::<Vec<_>>(),
        "restarts": restarts(&tracks),
        "processes": processes_json(&tracks),
        "verdict": summary,
    });
    write(
        &args.out.join("soak.json"),
        &serde_json::to_string_pretty(&report).unwrap_or_default(),
    )?;
    write(&args.out.join("soak.md"), &markdown(&report))?;
    let rss: Vec<crate::plots::RssLine> = tracks
        .iter()
        .map(|((pid, _), t)| crate::plots::RssLine {
            label: format!("{} {pid}", t.stage),
            colour: wire::services::Stage::ALL
                .iter()
                .position(|s| s.name() == t.stage)
                .unwrap_or(5),
            points: t
                .samples
                .iter()
                .map(|(at, s)| (*at, s.anon_kib as f64 / 1024.0))
                .collect(),
        })
        .collect();
    crate::plots::rss_over_time(&rss, &args.out.join("rss.png"))?;
    let failed = report["verdict"]["failed"].as_bool().unwrap_or(true) || !status.success();
    eprintln!(
        "pcag soak: {} in {elapsed:.0} s; see {}",
        if failed { "FAILED" } else { "passed" },
        args.out.join("soak.md").display()
    );
    Ok(i32::from(failed))
}

/// The command-line name of a setup.
fn setup_name(setup: SetupArg) -> &'static str {
    wire::Setup::from(setup).name()
}

/// Starts `pcag episodes` of `setup` over `seeds` into `out`.
fn episodes(
    args: &SoakArgs,
    setup: SetupArg,
    seeds: &[u64],
    out: &Path,
    prefix: Option<&str>,
    log: Stdio,
    errors: Stdio,
) -> Result<Child, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let list: Vec<String> = seeds.iter().map(u64::to_string).collect();
    let mut cmd = Command::new(exe);
    cmd.arg("episodes")
        .arg("--seeds")
        .arg(list.join(","))
        .arg("--setup")
        .arg(setup_name(setup))
        .arg("--progress")
        .arg("plain")
        .arg("--out")
        .arg(out);
    if let Some(c) = &args.config {
        cmd.arg("--config").arg(c);
    }
    if let Some(o) = &args.objects {
        cmd.arg("--objects").arg(o);
    }
    if let Some(p) = prefix {
        cmd.arg("--ipc-prefix").arg(p);
    }
    // SAFETY: prctl is async-signal-safe; the launcher (and through it every stage) ends with
    // the soak.
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        });
    }
    cmd.stdin(Stdio::null())
        .stdout(log)
        .stderr(errors)
        .spawn()
        .map_err(|e| format!("starting pcag episodes: {e}"))
}

/// Keeps every core busy for `for_s` with threads of normal priority (they end by themselves).
fn hog(for_s: f64) {
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let until = Instant::now() + Duration::from_secs_f64(for_s);
    for _ in 0..cores {
        std::thread::spawn(move || {
            let mut x = 1u64;
            while Instant::now() < until {
                for _ in 0..10_000 {
                    x = std::hint::black_box(x.wrapping_mul(6_364_136_223_846_793_005) ^ 1);
                }
            }
        });
    }
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: a signal to a stage process of the launcher this soak started.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// Processes beyond the first of each stage in each pass.
fn restarts(tracks: &BTreeMap<(u32, u64), Track>) -> usize {
    let mut per_stage: BTreeMap<(usize, &str), usize> = BTreeMap::new();
    for t in tracks.values() {
        *per_stage.entry((t.pass, t.stage.as_str())).or_default() += 1;
    }
    per_stage.values().map(|n| n.saturating_sub(1)).sum()
}

/// Per process watched: its stage and pass, how long it was watched, its private memory
/// (first and last sample, and the growth after warm-up the leak verdict judges), fds and
/// threads at the end.
fn processes_json(tracks: &BTreeMap<(u32, u64), Track>) -> Value {
    let rows: Vec<Value> = tracks
        .iter()
        .map(|((pid, _), t)| {
            let anon: Vec<(f64, f64)> = t
                .samples
                .iter()
                .map(|(at, s)| (*at, s.anon_kib as f64))
                .collect();
            let first = t.samples.first();
            let last = t.samples.last();
            json!({
                "stage": t.stage,
                "pass": t.pass,
                "pid": pid,
                "watched_s": match (first, last) {
                    (Some(a), Some(b)) => b.0 - a.0,
                    _ => 0.0,
                },
                "anon_kib_first": first.map(|s| s.1.anon_kib),
                "anon_kib_last": last.map(|s| s.1.anon_kib),
                "anon_kib_growth_after_warm_up": verdict::growth(&anon),
                "fds_last": last.map(|s| s.1.fds),
                "threads_last": last.map(|s| s.1.threads),
                "series": series_json(&t.samples),
            })
        })
        .collect();
    Value::Array(rows)
}

/// A process's samples, once a second, as columns: seconds since the soak began, resident and
/// private memory (KiB), open fds, threads.
fn series_json(samples: &[(f64, ProcessSample)]) -> Value {
    let column = |f: &dyn Fn(&(f64, ProcessSample)) -> Value| -> Vec<Value> {
        samples.iter().map(f).collect()
    };
    json!({
        "at_s": column(&|(at, _)| json!((at * 10.0).round() / 10.0)),
        "rss_kib": column(&|(_, s)| json!(s.rss_kib)),
        "anon_kib": column(&|(_, s)| json!(s.anon_kib)),
        "fds": column(&|(_, s)| json!(s.fds)),
        "threads": column(&|(_, s)| json!(s.threads)),
    })
}

/// The verdict: lost episodes, divergences, leaks.
fn judge(
    args: &SoakArgs,
    seeds: &[u64],
    passes: &[PathBuf],
    references: Option<&[PathBuf]>,
    tracks: &BTreeMap<(u32, u64), Track>,
    faults: &[Fault],
    left: &[String],
) -> Value {
    let result = |dir: &Path, s: u64| std::fs::read(dir.join(format!("result-{s}.json"))).ok();
    // Episodes are named by seed, with the pass when there are several.
    let name = |k: usize, s: u64| {
        if passes.len() > 1 {
            json!({ "pass": k, "seed": s })
        } else {
            json!(s)
        }
    };
    let mut lost = Vec::new();
    let mut diverged = Vec::new();
    for (k, dir) in passes.iter().enumerate() {
        for &s in seeds {
            let reference = references.map(|r| r[k % r.len()].as_path());
            match (result(dir, s), reference) {
                (None, _) => lost.push(name(k, s)),
                (Some(soak), Some(r)) if result(r, s).as_ref() != Some(&soak) => {
                    diverged.push(name(k, s))
                }
                _ => {}
            }
        }
    }
    let mut leaks = Vec::new();
    let mut too_short = 0;
    for ((pid, _), t) in tracks {
        let series = |f: &dyn Fn(&ProcessSample) -> f64| -> Vec<(f64, f64)> {
            t.samples.iter().map(|(at, s)| (*at, f(s))).collect()
        };
        if t.samples.len() < verdict::MIN_SAMPLES {
            too_short += 1;
            continue;
        }
        // Private memory: touching more of the shared map pool raises VmRSS, not RssAnon.
        if verdict::rss_leak(&series(&|s| s.anon_kib as f64), 8192.0, 0.1) {
            leaks.push(format!(
                "{} {pid}: private memory grew after warm-up",
                t.stage
            ));
        }
        if verdict::count_leak(&series(&|s| s.fds as f64)) {
            leaks.push(format!("{} {pid}: open fds grew", t.stage));
        }
        if verdict::count_leak(&series(&|s| s.threads as f64)) {
            leaks.push(format!("{} {pid}: threads grew", t.stage));
        }
    }
    for ((pid, _), t) in tracks {
        let zombie: Vec<(f64, f64)> = t
            .samples
            .iter()
            .map(|(at, s)| (*at, f64::from(u8::from(s.zombie))))
            .collect();
        if verdict::unreaped_zombie(&zombie) {
            leaks.push(format!("{} {pid}: a zombie left unreaped", t.stage));
        }
    }
    if !left.is_empty() {
        leaks.push(format!(
            "{} shared-memory files of the run left",
            left.len()
        ));
    }
    let respawn: Vec<f64> = faults.iter().filter_map(|f| f.respawn_s).collect();
    let mut recovery: Vec<f64> = faults.iter().filter_map(|f| f.recovery_s).collect();
    recovery.sort_by(f64::total_cmp);
    let quantile = |q: f64| {
        recovery
            .get(((recovery.len() as f64 * q).ceil() as usize).saturating_sub(1))
            .copied()
    };
    let failed = !lost.is_empty() || !diverged.is_empty() || !leaks.is_empty();
    // A hog has no stage whose output could come back.
    let stage_faults = faults.iter().filter(|f| f.kind != "hog").count();
    json!({
        "failed": failed,
        "episodes": seeds.len() * passes.len(),
        "lost": lost,
        "compared_with_reference": references.map(|r| r.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")),
        "diverged": diverged,
        "leaks": leaks,
        "processes_watched": tracks.len(),
        "processes_too_short_to_judge": too_short,
        "kills": faults.iter().filter(|f| f.kind == "kill").count(),
        "stops": faults.iter().filter(|f| f.kind == "stop").count(),
        "hogs": faults.iter().filter(|f| f.kind == "hog").count(),
        "stop_s": args.stop_s,
        "hog_s": args.hog_s,
        "respawn_s_max": respawn.iter().copied().fold(0.0, f64::max),
        "respawn_s_mean": if respawn.is_empty() { 0.0 } else { respawn.iter().sum::<f64>() / respawn.len() as f64 },
        "recovery_s": recovery,
        "recovery_s_p50": quantile(0.5),
        "recovery_s_p90": quantile(0.9),
        "recovery_s_max": recovery.last(),
        "faults_without_recovery": stage_faults - recovery.len(),
        "shm_files_left": left,
    })
}

fn markdown(report: &Value) -> String {
    let v = &report["verdict"];
    format!(
        "# pcag soak\n\n**{}** — {} episodes in {:.0} s; {} kills, {} stops, {} CPU hogs; \
         {} restarts; launcher: {}{}.\n\n\
         | check | result |\n|---|---|\n\
         | lost episodes | {} |\n| diverged from the fault-free run | {} |\n| leaks | {} \
         ({} processes watched, {} too short to judge: < 30 s) |\n\
         | respawn after a kill, mean / max | {:.2} / {:.2} s |\n\
         | recovery (fault → the stage's output flows again), p50 / p90 / max | {} / {} / {} s ({} faults without) |\n\
         | shared-memory files of the run left | {} |\n\
         | largest private-memory growth after warm-up, per stage | {} |\n\n\
         ![RSS](rss.png)\n",
        if v["failed"].as_bool().unwrap_or(true) { "FAILED" } else { "passed" },
        v["episodes"],
        report["wall_s"].as_f64().unwrap_or(0.0),
        v["kills"],
        v["stops"],
        v["hogs"],
        report["restarts"],
        report["launcher_exit"].as_str().unwrap_or("?"),
        report["launcher_error"]
            .as_str()
            .map(|e| format!(" ({e})"))
            .unwrap_or_default(),
        v["lost"],
        match v["compared_with_reference"].as_str() {
            Some(_) => v["diverged"].to_string(),
            None => "not compared (real time)".into(),
        },
        v["leaks"],
        v["processes_watched"],
        v["processes_too_short_to_judge"],
        v["respawn_s_mean"].as_f64().unwrap_or(0.0),
        v["respawn_s_max"].as_f64().unwrap_or(0.0),
        seconds(&v["recovery_s_p50"]),
        seconds(&v["recovery_s_p90"]),
        seconds(&v["recovery_s_max"]),
        v["faults_without_recovery"],
        v["shm_files_left"].as_array().map_or(0, Vec::len),
        growth_by_stage(&report["processes"]),
    )
}

/// The largest private-memory growth after warm-up of each stage's processes, MiB.
fn growth_by_stage(processes: &Value) -> String {
    let mut largest: BTreeMap<&str, f64> = BTreeMap::new();
    for p in processes.as_array().into_iter().flatten() {
        if let (Some(stage), Some(g)) = (
            p["stage"].as_str(),
            p["anon_kib_growth_after_warm_up"].as_f64(),
        ) {
            let e = largest.entry(stage).or_insert(f64::MIN);
            *e = e.max(g / 1024.0);
        }
    }
    if largest.is_empty() {
        return "– (no process watched for 30 s)".into();
    }
    largest
        .iter()
        .map(|(stage, g)| format!("{stage} {g:+.1}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn seconds(v: &Value) -> String {
    v.as_f64().map_or("–".into(), |s| format!("{s:.2}"))
}

/// The launcher's last message naming why it gave up, if it did.
fn last_error(log: &Path) -> Option<String> {
    let text = std::fs::read_to_string(log).ok()?;
    text.lines()
        .rev()
        .find(|l| l.contains("giving up") || l.starts_with("error") || l.contains("failed"))
        .map(str::to_string)
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}
