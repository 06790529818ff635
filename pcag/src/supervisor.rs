//! Starts the five stage processes, restarts one that dies or stops beating, and stops them all.

use crate::restart_budget::RestartBudget;
use runtime::clock::monotonic_ns;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};
use wire::services::Stage;

/// A restart the supervisor performed.
#[derive(Debug, Clone, PartialEq)]
pub struct Restart {
    /// Which stage.
    pub stage: Stage,
    /// How the dead process ended (for example "signal 9").
    pub exit: String,
    /// Process id of the replacement.
    pub new_pid: u32,
}

/// How a stage process ended when the run stopped it.
#[derive(Debug, Clone, PartialEq)]
pub struct Stopped {
    /// Which stage.
    pub stage: Stage,
    /// Milliseconds from SIGTERM to exit.
    pub exit_ms: f64,
    /// True when it had to be killed after the grace period.
    pub killed: bool,
    /// Exit description.
    pub exit: String,
}

struct Slot {
    stage: Stage,
    child: Child,
    restarts: u32,
    budget: RestartBudget,
    /// Send time (monotonic ns) of the newest heartbeat of this process, or its start.
    last_beat_ns: u64,
    /// Set when the supervisor killed the process for missing heartbeats: how long, s.
    stuck_s: Option<f64>,
}

/// The running stage processes of one run.
pub struct Supervisor {
    exe: PathBuf,
    config_path: PathBuf,
    prefix: String,
    out_dir: PathBuf,
    slots: Vec<Slot>,
    started: Instant,
    interval: Duration,
    liveness_ns: u64,
    /// Every stage process started in this run (a status from any other is not ours).
    spawned: Vec<(Stage, u32)>,
    /// Statuses rejected by [`Supervisor::admit`].
    rejections: wire::Rejections,
}

/// Whether `status` is one of ours, at `now_ns`: a known stage (`BadCount`), sent no later than
/// now (`StaleSequence`), from a process in `spawned` for that stage (`WrongEpisode`).
fn status_verdict(
    status: &wire::StageStatus,
    spawned: &[(Stage, u32)],
    now_ns: u64,
) -> Result<(), wire::RejectKind> {
    let Some(stage) = Stage::from_u32(status.stage) else {
        return Err(wire::RejectKind::BadCount);
    };
    if status.header.sent_mono_ns > now_ns {
        return Err(wire::RejectKind::StaleSequence);
    }
    let ours = spawned
        .iter()
        .any(|(st, pid)| *st == stage && u64::from(*pid) == status.pid);
    if ours {
        Ok(())
    } else {
        Err(wire::RejectKind::WrongEpisode)
    }
}

/// Describes an exit status.
pub fn describe_exit(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => "unknown".into(),
    }
}

impl Supervisor {
    /// Starts every stage with the configuration file, the run's iceoryx2 prefix and the output
    /// folder (histograms go to `out/hist`, stderr to `out/logs/<stage>.log`); each stage may be
    /// restarted `restarts.restart_burst` times within any `restarts.restart_interval_s`.
    pub fn start(
        config_path: &Path,
        prefix: &str,
        out_dir: &Path,
        restarts: &config::SupervisorConfig,
    ) -> Result<Self, String> {
        let interval = Duration::from_secs_f64(restarts.restart_interval_s);
        let exe =
            std::env::current_exe().map_err(|e| format!("finding the pcag executable: {e}"))?;
        std::fs::create_dir_all(out_dir.join("logs"))
            .map_err(|e| format!("{}: {e}", out_dir.display()))?;
        let mut s = Self {
            exe,
            config_path: config_path.to_path_buf(),
            prefix: prefix.to_string(),
            out_dir: out_dir.to_path_buf(),
            slots: Vec::new(),
            started: Instant::now(),
            interval,
            liveness_ns: (restarts.liveness_timeout_s * 1e9) as u64,
            spawned: Vec::new(),
            rejections: wire::Rejections::default(),
        };
        for stage in Stage::ALL {
            let child = s.spawn(stage, 0)?;
            s.spawned.push((stage, child.id()));
            s.slots.push(Slot {
                stage,
                child,
                restarts: 0,
                budget: RestartBudget::new(restarts.restart_burst, interval),
                last_beat_ns: monotonic_ns(),
                stuck_s: None,
            });
        }
        Ok(s)
    }

    fn spawn(&self, stage: Stage, restart: u32) -> Result<Child, String> {
        let log_path = self
            .out_dir
            .join("logs")
            .join(format!("{}.log", stage.name()));
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| format!("{}: {e}", log_path.display()))?;
        Command::new(&self.exe)
            .arg(stage.name())
            .arg("--config")
            .arg(&self.config_path)
            .arg("--ipc-prefix")
            .arg(&self.prefix)
            .arg("--out")
            .arg(self.out_dir.join("hist"))
            .arg("--restart")
            .arg(restart.to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::from(log))
            .spawn()
            .map_err(|e| format!("starting {}: {e}", stage.name()))
    }

    /// Process ids by stage.
    pub fn pids(&self) -> Vec<(Stage, u32)> {
        self.slots.iter().map(|s| (s.stage, s.child.id())).collect()
    }

    /// Checks a status before anything uses it: a known stage (`BadCount`), sent no later
    /// than now (`StaleSequence`: a heartbeat from the future would keep a hung stage alive),
    /// from a process this run started for that stage (`WrongEpisode`). Rejections are
    /// counted ([`Supervisor::rejections`]).
    pub fn admit(&mut self, status: &wire::StageStatus) -> bool {
        let verdict = status_verdict(status, &self.spawned, monotonic_ns());
        if let Err(kind) = verdict {
            self.rejections.reject(kind);
        }
        verdict.is_ok()
    }

    /// The statuses rejected so far.
    pub fn rejections(&self) -> &wire::Rejections {
        &self.rejections
    }

    /// Records a heartbeat (drain the status stream before each [`Supervisor::poll`]).
    pub fn beat(&mut self, status: &wire::StageStatus) {
        for slot in &mut self.slots {
            if slot.stage as u32 == status.stage && u64::from(slot.child.id()) == status.pid {
                slot.last_beat_ns = slot.last_beat_ns.max(status.header.sent_mono_ns);
            }
        }
    }

    /// Kills every stage that sent no heartbeat within `[supervisor] liveness_timeout_s` (a
    /// stopped or hung process), restarts every stage whose process has exited, and returns
    /// what it did. Errors when a stage has used up its restart budget (`[supervisor]`:
    /// restarts per window).
    pub fn poll(&mut self) -> Result<Vec<Restart>, String> {
        let now_ns = monotonic_ns();
        for slot in &mut self.slots {
            let silent_ns = now_ns.saturating_sub(slot.last_beat_ns);
            if slot.stuck_s.is_none() && silent_ns > self.liveness_ns {
                // SAFETY: kill with a pid we spawned and still own (not yet reaped).
                unsafe {
                    libc::kill(slot.child.id() as libc::pid_t, libc::SIGKILL);
                }
                slot.stuck_s = Some(silent_ns as f64 * 1e-9);
            }
        }
        let mut done = Vec::new();
        for i in 0..self.slots.len() {
            let status = self.slots[i].child.try_wait().map_err(|e| e.to_string())?;
            let Some(status) = status else { continue };
            let exit = match self.slots[i].stuck_s.take() {
                Some(s) => format!(
                    "{}, killed: no heartbeat for {s:.1} s",
                    describe_exit(&status)
                ),
                None => describe_exit(&status),
            };
            let stage = self.slots[i].stage;
            let now = self.started.elapsed();
            if !self.slots[i].budget.allow(now) {
                return Err(format!(
                    "{} died again ({}) after {} restarts within {:?} ({} in the run); \
                     giving up ([supervisor] restart_burst, restart_interval_s)",
                    stage.name(),
                    exit,
                    self.slots[i].budget.in_window(),
                    self.interval,
                    self.slots[i].restarts
                ));
            }
            let restarts = self.slots[i].restarts + 1;
            let child = self.spawn(stage, restarts)?;
            let new_pid = child.id();
            self.spawned.push((stage, new_pid));
            self.slots[i].child = child;
            self.slots[i].restarts = restarts;
            self.slots[i].last_beat_ns = monotonic_ns();
            done.push(Restart {
                stage,
                exit,
                new_pid,
            });
        }
        Ok(done)
    }

    /// Sends SIGTERM to every stage, waits up to `grace` for each, kills what is left.
    pub fn stop(mut self, grace: Duration) -> Vec<Stopped> {
        let start = Instant::now();
        for s in &self.slots {
            // SAFETY: kill with a pid we spawned and still own (not yet reaped).
            unsafe {
                libc::kill(s.child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
        let mut out = Vec::new();
        for s in &mut self.slots {
            let mut killed = false;
            let status = loop {
                match s.child.try_wait() {
                    Ok(Some(st)) => break Some(st),
                    Ok(None) if start.elapsed() < grace => {
                        std::thread::sleep(Duration::from_millis(2))
                    }
                    Ok(None) => {
                        killed = true;
                        let _ = s.child.kill();
                        break s.child.wait().ok();
                    }
                    Err(_) => break None,
                }
            };
            out.push(Stopped {
                stage: s.stage,
                exit_ms: start.elapsed().as_secs_f64() * 1e3,
                killed,
                exit: status.map_or("unknown".into(), |st| describe_exit(&st)),
            });
        }
        out
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        for s in &mut self.slots {
            if let Ok(None) = s.child.try_wait() {
                let _ = s.child.kill();
                let _ = s.child.wait();
            }
        }
    }
}

#[cfg(test)]
mod status_tests {
    use super::*;
    use wire::{RejectKind, StageStatus};

    fn status(stage: u32, pid: u64, sent_mono_ns: u64) -> StageStatus {
        let mut s = StageStatus {
            stage,
            pid,
            ..StageStatus::default()
        };
        s.header.sent_mono_ns = sent_mono_ns;
        s
    }

    #[test]
    fn only_statuses_of_our_stage_processes_sent_by_now_are_admitted() {
        let spawned = [
            (Stage::Sim, 100),
            (Stage::Planner, 101),
            (Stage::Planner, 105),
        ];
        let now = 1_000_000;
        assert_eq!(
            status_verdict(&status(Stage::Sim as u32, 100, now), &spawned, now),
            Ok(())
        );
        // A restarted planner's predecessor is still ours.
        assert_eq!(
            status_verdict(&status(Stage::Planner as u32, 101, 5), &spawned, now),
            Ok(())
        );
        let rejected = [
            (status(99, 100, now), RejectKind::BadCount),
            (
                status(Stage::Sim as u32, 100, now + 1),
                RejectKind::StaleSequence,
            ),
            (
                status(Stage::Sim as u32, 101, now),
                RejectKind::WrongEpisode,
            ),
            (
                status(Stage::Grasper as u32, 0, now),
                RejectKind::WrongEpisode,
            ),
        ];
        for (s, kind) in rejected {
            assert_eq!(status_verdict(&s, &spawned, now), Err(kind), "{s:?}");
        }
    }
}
