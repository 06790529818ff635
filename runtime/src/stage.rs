//! What every stage process shares: its context (prefix, output folder, configuration), a
//! heartbeat on the status stream, and writing its latency histograms on exit.

use crate::clock::{monotonic_ns, OffCpuStopwatch};
use crate::ipc::{Ipc, IpcError, Outbox};
use crate::latency::LatencyRecorder;
use config::Config;
use std::path::PathBuf;
use wire::services::{Stage, STAGE_STATUS};
use wire::StageStatus;

/// Everything a stage process is started with.
#[derive(Debug, Clone)]
pub struct StageContext {
    /// The iceoryx2 prefix of the run.
    pub prefix: String,
    /// Where histograms go on exit (none: not written).
    pub out_dir: Option<PathBuf>,
    /// How many times the launcher restarted this stage before starting this process (0: the
    /// first start). A restarted stage may have to resume where its predecessor stopped.
    pub restart: u32,
    /// The validated configuration.
    pub config: Config,
}

/// Wall time between heartbeats.
pub const HEARTBEAT_PERIOD_NS: u64 = 100_000_000;

/// The status stream of one stage: readiness at start-up and periodic heartbeats.
pub struct Heartbeat {
    stage: Stage,
    outbox: Outbox<StageStatus>,
    last_ns: u64,
    seq: u64,
    bad_every: u64,
}

impl Heartbeat {
    /// Opens the status stream for `stage`.
    pub fn new(ipc: &Ipc, stage: Stage) -> Result<Self, IpcError> {
        Ok(Self {
            stage,
            outbox: ipc.outbox(&STAGE_STATUS)?,
            last_ns: 0,
            seq: 0,
            bad_every: 0,
        })
    }

    /// Fault injection: a malformed status after every `n`-th one (an unknown stage, a
    /// process that is not the stage's, a heartbeat from the future, in turn; 0 = none).
    pub fn with_bad_status_every(mut self, n: u32) -> Self {
        self.bad_every = u64::from(n);
        self
    }

    /// Publishes a status now (readiness once every port exists) with the node's counters.
    pub fn send(&mut self, ipc: &Ipc) -> Result<(), IpcError> {
        self.seq += 1;
        self.last_ns = monotonic_ns();
        let (stage, seq, now) = (self.stage as u32, self.seq, self.last_ns);
        // Count this status before reading the counters, so it reports itself.
        let (mut sent, received) = (ipc.counters().sent(), ipc.counters().received());
        sent[STAGE_STATUS.spec.index] += 1;
        let identify = |s: &mut StageStatus| {
            s.header.seq = seq;
            s.header.sent_mono_ns = now;
            s.stage = stage;
            s.ready = 1;
            s.pid = std::process::id() as u64;
        };
        self.outbox.send_with(|s| {
            identify(s);
            s.sent[..sent.len()].copy_from_slice(&sent);
            s.received[..received.len()].copy_from_slice(&received);
        })?;
        if self.bad_every > 0 && seq.is_multiple_of(self.bad_every) {
            let kind = (seq / self.bad_every) % 3;
            self.outbox.send_with(|s| {
                identify(s);
                s.sent.fill(u64::MAX);
                match kind {
                    0 => s.stage = 99,
                    1 => s.pid = 0,
                    _ => s.header.sent_mono_ns = now + 3_600_000_000_000,
                }
            })?;
        }
        Ok(())
    }

    /// Publishes a status if the last one is older than [`HEARTBEAT_PERIOD_NS`]; returns true
    /// when it did (the cadence for other periodic housekeeping).
    pub fn tick(&mut self, ipc: &Ipc) -> Result<bool, IpcError> {
        if monotonic_ns().saturating_sub(self.last_ns) >= HEARTBEAT_PERIOD_NS {
            self.send(ipc)?;
            return Ok(true);
        }
        Ok(false)
    }
}

impl StageContext {
    /// Appended to histogram file names: empty for the first start, `-restart1`, … after.
    pub fn file_suffix(&self) -> String {
        if self.restart == 0 {
            String::new()
        } else {
            format!("-restart{}", self.restart)
        }
    }

    /// Writes the recorder's histograms into the output folder, if there is one, and reports
    /// failures on stderr (exit paths have no one else to tell).
    pub fn write_histograms(&self, recorder: &LatencyRecorder) {
        if let Some(dir) = &self.out_dir {
            if let Err(e) = recorder.write_all(dir, &self.file_suffix()) {
                eprintln!("writing latency histograms to {}: {e}", dir.display());
            }
        }
    }
}

/// A stage that turns each MapSnapshot into one plan (the planner and the grasper).
pub trait MapConsumer {
    /// What it publishes.
    type Plan: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + wire::ZeroValid + 'static;

    /// A new episode started.
    fn start_episode(&mut self, start: &wire::EpisodeStart);

    /// Computes and publishes the plan for a map of the current episode whose geometry and
    /// camera pose are valid; `rejections` are this stage's counters for the episode.
    fn consume(
        &mut self,
        map: &wire::MapSnapshot,
        rejections: &wire::Rejections,
        out: &Outbox<Self::Plan>,
    ) -> Result<(), IpcError>;

    /// Fault injection: fills `plan` (zeroed) as a malformed plan for `map`, of kind `index`
    /// in turn (each kind one its consumers must reject).
    fn malformed(&self, map: &wire::MapSnapshot, index: u64, plan: &mut Self::Plan);
}

/// Runs a [`MapConsumer`] as the process `stage` until SIGINT/SIGTERM: waits on maps and
/// episode starts, rejects maps of another episode or with a bad geometry or pose (counted),
/// takes the newest map as history at start-up (a restarted process answers the map it missed),
/// and records `<stage>.map_latency`, `<stage>.<compute_metric>` and `<stage>.off_cpu` (the part
/// of each computation the stage's thread spent off the CPU: preempted by other work on the
/// cores, or blocked, so that a slow plan tells a slow computation from a crowded machine).
/// With `inject_bad_every` N > 0, the plan of every map whose frame is a multiple of N is
/// followed by a malformed one ([`MapConsumer::malformed`]).
pub fn run_map_consumer<C: MapConsumer>(
    ctx: &StageContext,
    stage: Stage,
    output: &wire::services::Stream<C::Plan>,
    compute_metric: &'static str,
    inject_bad_every: u32,
    consumer: &mut C,
) -> Result<(), Box<dyn std::error::Error>> {
    use crate::ipc::{wait_any, waitset, Wake, MAX_WAIT};
    use wire::services::{EPISODE_START, MAP_SNAPSHOT};
    use wire::{EpisodeStart, MapSnapshot, RejectKind, Rejections};

    let ipc = Ipc::open(&ctx.prefix, stage.name())?;
    let episodes = ipc.inbox::<EpisodeStart>(&EPISODE_START)?;
    let maps = ipc.inbox::<MapSnapshot>(&MAP_SNAPSHOT)?;
    let plans = ipc.outbox::<C::Plan>(output)?;
    let mut heartbeat = Heartbeat::new(&ipc, stage)?
        .with_bad_status_every(ctx.config.supervisor.inject_bad_status_every);
    let ws = waitset()?;
    let _episode_guard = ws.attach_notification(episodes.listener())?;
    let _map_guard = ws.attach_notification(maps.listener())?;
    // The computation of each map is also kept as a span, to join with the other processes'.
    let mut latency =
        LatencyRecorder::new(stage.name(), &["map_latency", compute_metric, "off_cpu"])
            .with_spans(&[compute_metric]);
    let mut episode = 0u32;
    let mut rejections = Rejections::default();
    // Maps answered by this process (fault injection counts them).
    let mut consumed = 0u64;
    heartbeat.send(&ipc)?;
    // A map of an episode whose start has not arrived yet: a restarted process can get the
    // newest map (history) before the episode start (history of another publisher).
    let mut early: Option<crate::ipc::Received<MapSnapshot>> = None;

    loop {
        if wait_any(&ws, &[episodes.listener(), maps.listener()], MAX_WAIT) == Wake::Terminate {
            break;
        }
        if let Some(start) = episodes.receive_newest()? {
            if start.header.episode != episode {
                episode = start.header.episode;
                rejections = Rejections::default();
                consumer.start_episode(&start);
            }
        }
        // The held early map first (one borrowed sample at a time).
        let next = match early.take() {
            Some(map) => Some(map),
            None => {
                let map = maps.receive_newest()?;
                if let Some(m) = &map {
                    latency.record_since(0, m.header.sent_mono_ns);
                }
                map
            }
        };
        if let Some(map) = next {
            if map.header.episode > episode {
                early = Some(map);
            } else if map.header.episode != episode {
                rejections.reject(RejectKind::WrongEpisode);
            } else if map.geometry.layout().is_none() {
                rejections.reject(RejectKind::BadCount);
            } else if !map.camera_pose.is_rigid() {
                rejections.reject(RejectKind::NonFinitePose);
            } else {
                let watch = OffCpuStopwatch::start();
                consumer.consume(&map, &rejections, &plans)?;
                let lap = watch.lap();
                latency.record_us(1, lap.wall_ns / 1000);
                let (episode, frame) = (map.header.episode, map.frame_seq);
                latency.record_span(0, episode, frame, watch.start_ns, lap.end_ns);
                latency.record_us(2, lap.off_cpu_ns / 1000);
                consumed += 1;
                let every = u64::from(inject_bad_every);
                if every > 0 && consumed.is_multiple_of(every) {
                    let index = consumed / every - 1;
                    plans.send_with(|p| consumer.malformed(&map, index, p))?;
                }
            }
        }
        if heartbeat.tick(&ipc)? {
            // Hands the newest plan to a consumer that connected since (a restarted
            // controller takes up its episode with it).
            plans.refresh();
        }
    }
    ctx.write_histograms(&latency);
    Ok(())
}
