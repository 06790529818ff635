//! Driving episodes: start the processes, send each reset, show progress, collect the results,
//! restart processes that die, stop everything and write the run folder.

use crate::progress::{Progress, ProgressMode};
use crate::report::{
    episode_timing_json, latency_json, latency_table, merge_latencies, result_json, write_json,
};
use crate::supervisor::Supervisor;
use crate::trace::EpisodeTrace;
use config::{Config, Mode};
use runtime::clock::monotonic_ns;
use runtime::ipc::{
    finish_domain, leftover_files, wait_any, waitset, Inbox, Ipc, Outbox, WaitSet, Wake, MAX_WAIT,
};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use wire::services::*;
use wire::*;

/// What to run.
#[derive(Debug, Clone)]
pub struct EpisodePlan {
    /// Validated configuration.
    pub config: Config,
    /// Setup of every episode.
    pub setup: Setup,
    /// One episode per seed.
    pub seeds: Vec<u64>,
    /// Run folder (default: new under runs/).
    pub out: Option<PathBuf>,
    /// How progress is shown.
    pub progress: ProgressMode,
    /// Write `result.json` (one episode) instead of `result-<seed>.json` per seed.
    pub single_result: bool,
    /// iceoryx2 prefix (default: unique per run).
    pub ipc_prefix: Option<String>,
}

/// Wall time to wait for all stages to report ready.
pub const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// Grace period between SIGTERM and SIGKILL when stopping.
pub const STOP_GRACE: Duration = Duration::from_secs(2);

fn unique_prefix() -> String {
    format!("pcag{}x{}_", std::process::id(), monotonic_ns() % 1_000_000)
}

fn default_out(setup: Setup, seeds: &[u64]) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{secs}-{}-seed{}", setup.name(), seeds[0]))
}

fn ipc_err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The newest counters of every stage process (by pid, so restarted processes add up).
#[derive(Debug, Default)]
struct StageCounts(BTreeMap<(u32, u64), ([u64; STATUS_STREAMS], [u64; STATUS_STREAMS])>);

impl StageCounts {
    fn record(&mut self, s: &StageStatus) {
        self.0.insert((s.stage, s.pid), (s.sent, s.received));
    }

    /// Per stream: messages sent and received by all stages and the launcher.
    fn streams_json(&self, launcher: &runtime::ipc::StreamCounters) -> Value {
        let mut m = serde_json::Map::new();
        let (ls, lr) = (launcher.sent(), launcher.received());
        for (i, spec) in ALL_STREAMS.iter().enumerate() {
            let mut sent = ls[i];
            let mut received = lr[i];
            let mut by = serde_json::Map::new();
            for ((stage, _), (s, r)) in &self.0 {
                sent += s[i];
                received += r[i];
                let name = Stage::from_u32(*stage).map_or("unknown", |st| st.name());
                if s[i] + r[i] > 0 {
                    let e = by.entry(name).or_insert(json!({"sent": 0, "received": 0}));
                    e["sent"] = json!(e["sent"].as_u64().unwrap_or(0) + s[i]);
                    e["received"] = json!(e["received"].as_u64().unwrap_or(0) + r[i]);
                }
            }
            if ls[i] + lr[i] > 0 {
                by.insert("launcher".into(), json!({"sent": ls[i], "received": lr[i]}));
            }
            m.insert(
                spec.name.into(),
                json!({"sent": sent, "received": received, "by": by}),
            );
        }
        Value::Object(m)
    }
}

/// The launcher's ports.
struct Ports {
    commands: Outbox<EpisodeCmd>,
    results: Inbox<EpisodeResult>,
    status: Inbox<StageStatus>,
    views: Inbox<ViewPlan>,
    grasps: Inbox<GraspPlan>,
}

impl Ports {
    fn open(ipc: &Ipc) -> Result<Self, String> {
        Ok(Self {
            commands: ipc.outbox(&EPISODE_CMD).map_err(ipc_err)?,
            results: ipc.inbox(&EPISODE_RESULT).map_err(ipc_err)?,
            status: ipc.inbox(&STAGE_STATUS).map_err(ipc_err)?,
            views: ipc.inbox(&VIEW_PLAN).map_err(ipc_err)?,
            grasps: ipc.inbox(&GRASP_PLAN).map_err(ipc_err)?,
        })
    }

    fn send_reset(&self, episode: u32, setup: Setup, seed: u64) -> Result<(), String> {
        self.commands
            .send_with(|c| {
                c.header.episode = episode;
                c.header.seq = episode as u64;
                c.header.sent_mono_ns = monotonic_ns();
                c.action = EpisodeAction::Reset as u32;
                c.setup = setup as u32;
                c.seed = seed;
            })
            .map_err(ipc_err)
    }
}

/// What the launcher tracks over the whole run.
struct RunState {
    supervisor: Supervisor,
    stage_counts: StageCounts,
    restarts: Vec<Value>,
    timings: Vec<Value>,
    progress: Progress,
}

/// How one seed's episode ended from the launcher's point of view.
enum SeedEnd {
    /// The sim published the result.
    Result(Box<EpisodeResult>),
    /// SIGINT/SIGTERM.
    Interrupted,
}

/// Runs the plan; returns the exit code (0 when every episode ended with a result).
pub fn run_episodes(plan: EpisodePlan) -> Result<i32, String> {
    runtime::signals::install();
    let out = plan
        .out
        .clone()
        .unwrap_or_else(|| default_out(plan.setup, &plan.seeds));
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let config_path = out.join("config.toml");
    std::fs::write(&config_path, plan.config.documented_toml()).map_err(ipc_err)?;
    if plan.progress != ProgressMode::Quiet {
        println!("run folder: {}", out.display());
    }
    let prefix = plan.ipc_prefix.clone().unwrap_or_else(unique_prefix);
    let result = run_with_prefix(&plan, &out, &config_path, &prefix);
    // On every path, also an early error: by now the stages are stopped (the supervisor kills
    // what is left when dropped) and the launcher's node is gone, so the domain can be cleaned.
    if let Err(e) = finish_domain(&prefix) {
        eprintln!("pcag: cleaning shared memory of {prefix}: {e}");
    }
    let code = result?;
    match crate::run_report::write_report(&out) {
        Ok(path) if plan.progress != ProgressMode::Quiet => {
            println!("report: {}", path.display())
        }
        Ok(_) => {}
        Err(e) => eprintln!("pcag: writing the report of {}: {e}", out.display()),
    }
    Ok(code)
}

/// Waits until every stage has reported ready.
fn wait_ready(
    ports: &Ports,
    ws: &WaitSet,
    listeners: &[&runtime::ipc::StreamListener],
    supervisor: &mut Supervisor,
    out: &Path,
) -> Result<(), String> {
    let start = Instant::now();
    let mut ready = [false; 5];
    while !ready.iter().all(|r| *r) {
        if start.elapsed() > READY_TIMEOUT {
            let missing: Vec<&str> = Stage::ALL
                .iter()
                .filter(|s| !ready[**s as usize])
                .map(|s| s.name())
                .collect();
            return Err(format!(
                "stages not ready after {READY_TIMEOUT:?}: {} (see {}/logs)",
                missing.join(", "),
                out.display()
            ));
        }
        if wait_any(ws, listeners, MAX_WAIT) == Wake::Terminate {
            return Err("interrupted".into());
        }
        while let Some(s) = ports.status.receive().map_err(ipc_err)? {
            if !supervisor.admit(&s) {
                continue;
            }
            if let Some(stage) = Stage::from_u32(s.stage) {
                ready[stage as usize] = true;
            }
            supervisor.beat(&s);
        }
        if let Some(r) = supervisor.poll()?.first() {
            return Err(format!(
                "{} exited during start-up ({}); see {}/logs",
                r.stage.name(),
                r.exit,
                out.display()
            ));
        }
    }
    Ok(())
}

/// Wall time allowed for one episode before the launcher gives up on it.
fn wall_limit(config: &Config) -> Duration {
    let slowdown = if config.clock.mode == Mode::Lockstep {
        20.0
    } else {
        2.0
    };
    Duration::from_secs_f64(
        config.clock.max_episode_time_s * slowdown + config.clock.stall_limit_s + 30.0,
    )
}

/// Runs one seed's episode (again from its reset if the sim dies) until its result arrives.
#[allow(clippy::too_many_arguments)]
fn run_seed(
    plan: &EpisodePlan,
    seed: u64,
    episode_id: &mut u32,
    ports: &Ports,
    ws: &WaitSet,
    listeners: &[&runtime::ipc::StreamListener],
    state: &mut RunState,
    trace: &mut EpisodeTrace,
) -> Result<SeedEnd, String> {
    *episode_id += 1;
    ports.send_reset(*episode_id, plan.setup, seed)?;
    state.progress.episode_started(seed);
    let start = Instant::now();
    let limit = wall_limit(&plan.config);
    let mut best_p = 0.0f64;
    loop {
        if wait_any(ws, listeners, MAX_WAIT) == Wake::Terminate {
            return Ok(SeedEnd::Interrupted);
        }
        while let Some(s) = ports.status.receive().map_err(ipc_err)? {
            if state.supervisor.admit(&s) {
                state.stage_counts.record(&s);
                state.supervisor.beat(&s);
            }
        }
        while let Some(g) = ports.grasps.receive().map_err(ipc_err)? {
            if g.header.episode == *episode_id {
                trace.record_grasp(&g);
                if g.found != 0 {
                    best_p = best_p.max(g.probability);
                }
            }
        }
        while let Some(v) = ports.views.receive().map_err(ipc_err)? {
            if v.header.episode == *episode_id {
                trace.record_view(&v);
                let t = v.header.world_time_ns as f64 * 1e-9;
                state.progress.view(seed, t, v.view_index, best_p);
            }
        }
        let mut got = None;
        while let Some(r) = ports.results.receive().map_err(ipc_err)? {
            if r.header.episode == *episode_id {
                got = Some(Box::new(*r.payload()));
            }
        }
        if let Some(r) = got {
            state
                .timings
                .push(episode_timing_json(&r, start.elapsed().as_secs_f64()));
            return Ok(SeedEnd::Result(r));
        }
        for r in state.supervisor.poll()? {
            state.progress.warn(&format!(
                "pcag: {} died ({}); restarted as pid {}",
                r.stage.name(),
                r.exit,
                r.new_pid
            ));
            state.restarts.push(
                json!({"stage": r.stage.name(), "exit": r.exit, "new_pid": r.new_pid,
                                       "seed": seed, "after_s": start.elapsed().as_secs_f64()}),
            );
            if r.stage == Stage::Sim {
                // The world died with the sim: run the episode again from its reset.
                *episode_id += 1;
                *trace = EpisodeTrace::new(seed);
                ports.send_reset(*episode_id, plan.setup, seed)?;
            }
        }
        if start.elapsed() > limit {
            return Err(format!(
                "seed {seed}: no result after {limit:?} of wall time"
            ));
        }
    }
}

/// One line per finished episode.
fn outcome_line(seed: u64, r: &Value) -> String {
    format!(
        "seed {seed}: {} ({}), search time {:.2} s, distance {:.3} m, views {}",
        r["outcome"].as_str().unwrap_or("?"),
        r["reason"].as_str().unwrap_or("?"),
        r["search_time_s"].as_f64().unwrap_or(0.0),
        r["distance_m"].as_f64().unwrap_or(0.0),
        r["views"]
    )
}

fn run_with_prefix(
    plan: &EpisodePlan,
    out: &Path,
    config_path: &Path,
    prefix: &str,
) -> Result<i32, String> {
    let run_start = Instant::now();
    let cpu_at_start = crate::host_cpu::CpuTimes::now();
    // Held until the function returns: the stages are stopped by then.
    let (_idle_latency, idle_latency_json) =
        crate::idle_latency::hold_for_run(plan.config.host.cpu_dma_latency_us);
    let ipc = Ipc::open(prefix, "launcher").map_err(ipc_err)?;
    runtime::ipc::restrict_to_owner(prefix)
        .map_err(|e| format!("restricting the run's shared memory to its owner: {e}"))?;
    let ports = Ports::open(&ipc)?;
    let ws = waitset().map_err(ipc_err)?;
    let listeners = [
        ports.results.listener(),
        ports.status.listener(),
        ports.views.listener(),
        ports.grasps.listener(),
    ];
    let guards = listeners
        .iter()
        .map(|l| ws.attach_notification(*l).map_err(|e| format!("{e:?}")))
        .collect::<Result<Vec<_>, _>>()?;

    let mut supervisor = Supervisor::start(config_path, prefix, out, &plan.config.supervisor)?;
    wait_ready(&ports, &ws, &listeners, &mut supervisor, out)?;
    let progress = Progress::new(plan.progress, plan.seeds.len());
    let pids: Vec<String> = supervisor
        .pids()
        .iter()
        .map(|(s, p)| format!("{}={p}", s.name()))
        .collect();
    progress.say(&format!(
        "stages ready ({}), mode {:?}",
        pids.join(" "),
        plan.config.clock.mode
    ));
    progress.say(&plan.config.physics.summary());
    write_json(
        &out.join("processes.json"),
        &json!(supervisor
            .pids()
            .iter()
            .map(|(s, p)| (s.name().to_string(), json!(p)))
            .collect::<serde_json::Map<_, _>>()),
    )?;
    let mut state = RunState {
        supervisor,
        stage_counts: StageCounts::default(),
        restarts: Vec::new(),
        timings: Vec::new(),
        progress,
    };

    let mut episode_id = 0u32;
    let mut documents = Vec::new();
    let mut interrupted = false;
    for &seed in &plan.seeds {
        let mut trace = EpisodeTrace::new(seed);
        let end = run_seed(
            plan,
            seed,
            &mut episode_id,
            &ports,
            &ws,
            &listeners,
            &mut state,
            &mut trace,
        )?;
        let SeedEnd::Result(r) = end else {
            interrupted = true;
            break;
        };
        let result = result_json(&r, &plan.config);
        state
            .progress
            .episode_finished(&outcome_line(seed, &result));
        let (name, trace_name) = if plan.single_result {
            ("result.json".to_string(), "trace.json".to_string())
        } else {
            (format!("result-{seed}.json"), format!("trace-{seed}.json"))
        };
        write_json(&out.join(name), &result)?;
        write_json(
            &out.join(trace_name),
            &serde_json::to_value(&trace).map_err(ipc_err)?,
        )?;
        documents.push(result);
    }
    state.progress.finish();

    // Let every stage report its final counters before stopping it.
    let settle = Instant::now();
    while settle.elapsed() < Duration::from_nanos(3 * runtime::stage::HEARTBEAT_PERIOD_NS) {
        let _ = wait_any(&ws, &listeners, MAX_WAIT);
        while let Some(s) = ports.status.receive().map_err(ipc_err)? {
            if state.supervisor.admit(&s) {
                state.stage_counts.record(&s);
                state.supervisor.beat(&s);
            }
        }
    }
    let streams = state.stage_counts.streams_json(ipc.counters());
    let r = state.supervisor.rejections();
    let status_rejected = json!({
        "unknown_stage": r.count(RejectKind::BadCount),
        "not_a_stage_process": r.count(RejectKind::WrongEpisode),
        "from_the_future": r.count(RejectKind::StaleSequence),
    });
    let stopped = state.supervisor.stop(STOP_GRACE);
    drop(guards);
    drop((ports, ws));
    drop(ipc);
    let (cleaned, failed, alive) = finish_domain(prefix).map_err(ipc_err)?;
    let leftovers: Vec<String> = leftover_files(prefix)
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let rows = merge_latencies(&out.join("hist"))?;
    std::fs::write(out.join("latency.txt"), latency_table(&rows)).map_err(ipc_err)?;
    write_json(&out.join("latency.json"), &latency_json(&rows))?;
    if !plan.single_result {
        write_json(&out.join("results.json"), &Value::Array(documents))?;
    }
    let host_cpu = crate::host_cpu::over_run(&cpu_at_start, &crate::host_cpu::CpuTimes::now());
    let run = json!({
        "ipc_prefix": prefix,
        "wall_time_s": run_start.elapsed().as_secs_f64(),
        "interrupted": interrupted,
        "restarts": state.restarts,
        "episodes": state.timings,
        "stopped": stopped.iter().map(|s| json!({"stage": s.stage.name(), "exit_ms": s.exit_ms, "killed": s.killed, "exit": s.exit})).collect::<Vec<_>>(),
        "streams": streams,
        "status_rejected": status_rejected,
        "dead_nodes_cleaned": cleaned,
        "dead_node_cleanup_failures": failed,
        "nodes_alive_after_stop": alive,
        "leftover_shm_files": leftovers,
        "cpu_dma_latency": idle_latency_json,
        "host_cpu": host_cpu,
    });
    write_json(&out.join("run.json"), &run)?;
    for s in &stopped {
        if s.killed {
            eprintln!(
                "pcag: {} did not stop within {STOP_GRACE:?} and was killed",
                s.stage.name()
            );
        }
    }
    if plan.progress != ProgressMode::Quiet {
        print!("{}", latency_table(&rows));
        if !state.restarts.is_empty() {
            println!("restarts: {}", state.restarts.len());
        }
        if let Some(steal) = crate::host_cpu::steal_sentence(&host_cpu) {
            println!("{steal}");
        }
        println!("wrote {}", out.display());
    }
    Ok(if interrupted { 130 } else { 0 })
}
