//! Driving episodes: start the processes, send each reset, show progress, collect the results,
//! restart processes that die, stop everything and write the run folder.

use crate::report::{latency_json, latency_table, merge_latencies, result_json, write_json};
use crate::supervisor::Supervisor;
use serde_json::{json, Value};
use shm_types::config::{Config, Mode};
use shm_types::ipc::{finish_domain, leftover_files, wait_any, waitset, Ipc, Wake, MAX_WAIT};
use shm_types::services::*;
use shm_types::time::monotonic_ns;
use shm_types::*;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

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
    /// No progress lines.
    pub quiet: bool,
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

/// The newest counters of every stage process (by pid, so restarted processes add up).
#[derive(Debug, Default)]
struct StageCounts(BTreeMap<(u32, u64), ([u64; STATUS_STREAMS], [u64; STATUS_STREAMS])>);

impl StageCounts {
    fn record(&mut self, s: &StageStatus) {
        self.0.insert((s.stage, s.pid), (s.sent, s.received));
    }

    /// Per stream: messages sent and received by all stages and the launcher.
    fn streams_json(&self, launcher: &shm_types::ipc::StreamCounters) -> Value {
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

/// Runs the plan; returns the exit code (0 when every episode ended with a result).
pub fn run_episodes(plan: EpisodePlan) -> Result<i32, String> {
    shm_types::signals::install();
    let out = plan
        .out
        .clone()
        .unwrap_or_else(|| default_out(plan.setup, &plan.seeds));
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let config_path = out.join("config.toml");
    std::fs::write(&config_path, plan.config.documented_toml()).map_err(|e| e.to_string())?;
    if !plan.quiet {
        println!("run folder: {}", out.display());
    }
    let prefix = plan.ipc_prefix.clone().unwrap_or_else(unique_prefix);
    let result = run_with_prefix(&plan, &out, &config_path, &prefix);
    // On every path, also an early error: by now the stages are stopped (the supervisor kills
    // what is left when dropped) and the launcher's node is gone, so the domain can be cleaned.
    if let Err(e) = finish_domain(&prefix) {
        eprintln!("pcag: cleaning shared memory of {prefix}: {e}");
    }
    result
}

fn run_with_prefix(
    plan: &EpisodePlan,
    out: &std::path::Path,
    config_path: &std::path::Path,
    prefix: &str,
) -> Result<i32, String> {
    let run_start = Instant::now();

    let ipc = Ipc::open(prefix, "launcher").map_err(|e| e.to_string())?;
    let commands = ipc
        .outbox::<EpisodeCmd>(&EPISODE_CMD)
        .map_err(|e| e.to_string())?;
    let results = ipc
        .inbox::<EpisodeResult>(&EPISODE_RESULT)
        .map_err(|e| e.to_string())?;
    let status = ipc
        .inbox::<StageStatus>(&STAGE_STATUS)
        .map_err(|e| e.to_string())?;
    let views = ipc
        .inbox::<ViewPlan>(&VIEW_PLAN)
        .map_err(|e| e.to_string())?;
    let grasps = ipc
        .inbox::<GraspPlan>(&GRASP_PLAN)
        .map_err(|e| e.to_string())?;
    let ws = waitset().map_err(|e| e.to_string())?;
    let attach = |l| ws.attach_notification(l).map_err(|e| format!("{e:?}"));
    let _guards = [
        attach(results.listener())?,
        attach(status.listener())?,
        attach(views.listener())?,
        attach(grasps.listener())?,
    ];
    let listeners = [
        results.listener(),
        status.listener(),
        views.listener(),
        grasps.listener(),
    ];

    let mut supervisor = Supervisor::start(config_path, prefix, out)?;
    let mut stage_counts = StageCounts::default();
    let mut restarts: Vec<Value> = Vec::new();

    // Readiness: one status from each stage.
    let ready_start = Instant::now();
    let mut ready = [false; 5];
    while !ready.iter().all(|r| *r) {
        if ready_start.elapsed() > READY_TIMEOUT {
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
        if wait_any(&ws, &listeners, MAX_WAIT) == Wake::Terminate {
            return Err("interrupted".into());
        }
        while let Some(s) = status.receive().map_err(|e| e.to_string())? {
            if let Some(stage) = Stage::from_u32(s.stage) {
                ready[stage as usize] = true;
            }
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
    if !plan.quiet {
        let pids: Vec<String> = supervisor
            .pids()
            .iter()
            .map(|(s, p)| format!("{}={p}", s.name()))
            .collect();
        println!(
            "stages ready ({}), mode {:?}",
            pids.join(" "),
            plan.config.clock.mode
        );
        println!("{}", plan.config.physics.summary());
    }
    write_json(
        &out.join("processes.json"),
        &json!(supervisor
            .pids()
            .iter()
            .map(|(s, p)| (s.name().to_string(), json!(p)))
            .collect::<serde_json::Map<_, _>>()),
    )?;

    let mut episode_id = 0u32;
    let mut documents = Vec::new();
    let mut interrupted = false;
    let wall_limit = Duration::from_secs_f64(
        plan.config.clock.max_episode_time_s
            * if plan.config.clock.mode == Mode::Lockstep {
                20.0
            } else {
                2.0
            }
            + plan.config.clock.stall_limit_s
            + 30.0,
    );
    'seeds: for &seed in &plan.seeds {
        episode_id += 1;
        let send_reset = |episode: u32| {
            commands.send_with(|c| {
                c.header.episode = episode;
                c.header.seq = episode as u64;
                c.header.sent_mono_ns = monotonic_ns();
                c.action = EpisodeAction::Reset as u32;
                c.setup = plan.setup as u32;
                c.seed = seed;
            })
        };
        send_reset(episode_id).map_err(|e| e.to_string())?;
        let episode_start = Instant::now();
        let mut last_views = 0;
        let mut best_p = 0.0f64;
        let result = loop {
            if wait_any(&ws, &listeners, MAX_WAIT) == Wake::Terminate {
                interrupted = true;
                break 'seeds;
            }
            while let Some(s) = status.receive().map_err(|e| e.to_string())? {
                stage_counts.record(&s);
            }
            while let Some(g) = grasps.receive().map_err(|e| e.to_string())? {
                if g.header.episode == episode_id && g.found != 0 {
                    best_p = best_p.max(g.probability);
                }
            }
            while let Some(v) = views.receive().map_err(|e| e.to_string())? {
                if v.header.episode == episode_id && v.view_index != last_views && !plan.quiet {
                    last_views = v.view_index;
                    println!(
                        "  seed {seed}  t={:6.2} s  views={:3}  best grasp p={best_p:.3}",
                        v.header.world_time_ns as f64 * 1e-9,
                        v.view_index,
                    );
                }
            }
            let mut got = None;
            while let Some(r) = results.receive().map_err(|e| e.to_string())? {
                if r.header.episode == episode_id {
                    got = Some(result_json(&r, &plan.config));
                }
            }
            if let Some(doc) = got {
                break doc;
            }
            for r in supervisor.poll()? {
                eprintln!(
                    "pcag: {} died ({}); restarted as pid {}",
                    r.stage.name(),
                    r.exit,
                    r.new_pid
                );
                restarts.push(json!({"stage": r.stage.name(), "exit": r.exit, "new_pid": r.new_pid, "seed": seed,
                                     "after_s": episode_start.elapsed().as_secs_f64()}));
                if r.stage == Stage::Sim {
                    // The world died with the sim: run the episode again from its reset.
                    episode_id += 1;
                    send_reset(episode_id).map_err(|e| e.to_string())?;
                }
            }
            if episode_start.elapsed() > wall_limit {
                return Err(format!(
                    "seed {seed}: no result after {wall_limit:?} of wall time"
                ));
            }
        };
        if !plan.quiet {
            println!(
                "seed {seed}: {} ({}), search time {:.2} s, distance {:.3} m, views {}",
                result["outcome"].as_str().unwrap_or("?"),
                result["reason"].as_str().unwrap_or("?"),
                result["search_time_s"].as_f64().unwrap_or(0.0),
                result["distance_m"].as_f64().unwrap_or(0.0),
                result["views"]
            );
        }
        let name = if plan.single_result {
            "result.json".to_string()
        } else {
            format!("result-{seed}.json")
        };
        write_json(&out.join(name), &result)?;
        documents.push(result);
    }

    // Let every stage report its final counters before stopping it.
    let settle = Instant::now();
    while settle.elapsed() < Duration::from_nanos(3 * shm_types::stage::HEARTBEAT_PERIOD_NS) {
        let _ = wait_any(&ws, &listeners, MAX_WAIT);
        while let Some(s) = status.receive().map_err(|e| e.to_string())? {
            stage_counts.record(&s);
        }
    }
    let streams = stage_counts.streams_json(ipc.counters());
    let stopped = supervisor.stop(STOP_GRACE);
    drop(_guards);
    drop((commands, results, status, views, grasps, ws));
    drop(ipc);
    let (cleaned, failed, alive) = finish_domain(prefix).map_err(|e| e.to_string())?;
    let leftovers: Vec<String> = leftover_files(prefix)
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let rows = merge_latencies(&out.join("hist"))?;
    std::fs::write(out.join("latency.txt"), latency_table(&rows)).map_err(|e| e.to_string())?;
    write_json(&out.join("latency.json"), &latency_json(&rows))?;
    if !plan.single_result {
        write_json(&out.join("results.json"), &Value::Array(documents.clone()))?;
    }
    let run = json!({
        "ipc_prefix": prefix,
        "wall_time_s": run_start.elapsed().as_secs_f64(),
        "interrupted": interrupted,
        "restarts": restarts,
        "stopped": stopped.iter().map(|s| json!({"stage": s.stage.name(), "exit_ms": s.exit_ms, "killed": s.killed, "exit": s.exit})).collect::<Vec<_>>(),
        "streams": streams,
        "dead_nodes_cleaned": cleaned,
        "dead_node_cleanup_failures": failed,
        "nodes_alive_after_stop": alive,
        "leftover_shm_files": leftovers,
    });
    write_json(&out.join("run.json"), &run)?;
    if !plan.quiet {
        print!("{}", latency_table(&rows));
        for s in &stopped {
            if s.killed {
                eprintln!(
                    "pcag: {} did not stop within {STOP_GRACE:?} and was killed",
                    s.stage.name()
                );
            }
        }
        if !restarts.is_empty() {
            println!("restarts: {}", restarts.len());
        }
        println!("wrote {}", out.display());
    }
    Ok(if interrupted { 130 } else { 0 })
}
