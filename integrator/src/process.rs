//! The integrator process: fuses every accepted DepthFrame and publishes the map in place after
//! the first frame of each policy period (the rule of [`wire::time::PolicyClock`], which
//! the sim's lockstep uses too).
//!
//! A frame that is malformed (size, intrinsics, pose) is counted and never touches the map, but
//! it still closes its policy period: the map is published unchanged with that frame's sequence,
//! so a garbage frame cannot stall a lockstep episode. Frames of another episode or with a stale
//! sequence are counted and dropped.
//!
//! A frame carries its capture time, not a pose: the camera pose at its exposure comes from
//! the robot's states ([`crate::pose_history`]). A frame waits for the state that follows its
//! exposure; in lockstep as long as it takes (the sim sends it before it waits for the frame's
//! plans), in real time at most `integrator.pose_wait_s`, after which it is rejected
//! (`pose_unavailable`).
//!
//! In lockstep a started integrator first resumes (see [`crate::resume`]): from the map of the
//! newest released policy frame and the frames after it, which the sim sends on request; the
//! states those frames need come with the state stream's window on connecting.

use crate::frame::{FrameCheck, SigmaTable};
use crate::pose_history::{CameraAt, Lookup, PoseHistory};
use crate::publish::{MapHeader, MapWriter};
use crate::resume::{FrameAction, RestoreAction, Resume};
use crate::volume::TsdfVolume;
use config::Mode;
use runtime::clock::{monotonic_ns, OffCpuStopwatch};
use runtime::ipc::{wait_any, waitset, Ipc, Wake, MAX_WAIT};
use runtime::latency::LatencyRecorder;
use runtime::stage::{Heartbeat, StageContext};
use std::time::Duration;
use wire::services::{
    Stage, DEPTH_FRAME, EPISODE_START, MAP_RESTORE, MAP_SNAPSHOT, RESUME_REQUEST, ROBOT_STATE,
    ROBOT_STATE_WINDOW,
};
use wire::time::{policy_period_index, PolicyClock};
use wire::{DepthFrame, EpisodeStart, MapSnapshot, Pose, RejectKind, ResumeRequest, RobotState};

const FRAME_LATENCY: usize = 0;
const INTEGRATE: usize = 1;
const PUBLISH: usize = 2;
/// The part of each integration the integrator's thread spent off the CPU: preempted, or
/// blocked (waiting for its second thread's half at the join).
const OFF_CPU: usize = 3;
/// Spans of each frame ([`runtime::frame_spans`]): its integration, and its map's publication.
const SPAN_INTEGRATE: usize = 0;
const SPAN_PUBLISH: usize = 1;

/// The integrator's whole state: the map, the frame admission, the policy clock and the
/// episode's bookkeeping (all of it is in a published MapSnapshot, see [`State::restore`]).
struct State {
    volume: TsdfVolume,
    check: FrameCheck,
    clock: PolicyClock,
    progress: EpisodeProgress,
}

impl State {
    /// Starts the episode of the newest EpisodeStart, if it is a new one.
    fn take_episode(
        &mut self,
        episodes: &runtime::ipc::Inbox<EpisodeStart>,
        config: &config::IntegratorConfig,
    ) -> Result<(), Box<dyn std::error::Error>> {
        if let Some(start) = episodes.receive_newest()? {
            if start.header.episode != self.check.episode() {
                self.volume
                    .reset(config, start.target_min, start.target_max);
                self.check.start_episode(start.header.episode);
                self.clock.reset();
                self.progress = EpisodeProgress::new();
                self.progress.camera_pose = start.camera_pose;
            }
        }
        Ok(())
    }

    /// Takes up the state of a published map: its voxels, counters and camera pose.
    fn restore(&mut self, map: &MapSnapshot) -> Result<(), Box<dyn std::error::Error>> {
        self.volume.load(&map.geometry, &map.blocks)?;
        let t = map.header.world_time_ns;
        self.check
            .resume(map.header.episode, map.frame_seq, t, map.rejections);
        self.clock.reset();
        self.clock.is_policy_frame(t);
        self.progress = EpisodeProgress {
            frames_integrated: map.frames_integrated,
            published: map.header.seq,
            last_frame_seq: map.frame_seq,
            last_time_ns: t,
            camera_pose: map.camera_pose,
            camera_joints: map.camera_joints,
        };
        Ok(())
    }

    /// Publishes the map as of world time `t` (the newest frame's), copying only the blocks
    /// the reused sample lacks (see [`crate::publish`]).
    fn publish(
        &mut self,
        maps: &runtime::ipc::Outbox<MapSnapshot>,
        writer: &mut MapWriter,
        t: u64,
        policy_period_ns: u64,
    ) -> Result<(), Box<dyn std::error::Error>> {
        let progress = &mut self.progress;
        progress.published += 1;
        let header = MapHeader {
            episode: self.check.episode(),
            seq: progress.published,
            world_time_ns: t,
            frame_seq: progress.last_frame_seq,
            frames_integrated: progress.frames_integrated,
            // Views are policy periods of world time, so a restarted integrator keeps the
            // count without remembering anything.
            update_index: policy_period_index(t, policy_period_ns) as u32 + 1,
            camera_pose: progress.camera_pose,
            camera_joints: progress.camera_joints,
            rejections: self.check.rejections,
        };
        let volume = &self.volume;
        // SAFETY: the samples come from this process's one publisher of the map, which
        // `writer` serves alone; `write` writes every byte a sample lacks.
        unsafe { maps.send_with_raw(|m| writer.write(m, &header, volume)) }?;
        Ok(())
    }
}

/// Per-episode bookkeeping of the integrator.
struct EpisodeProgress {
    frames_integrated: u64,
    published: u64,
    last_frame_seq: u64,
    last_time_ns: u64,
    camera_pose: Pose,
    camera_joints: wire::ArmJoints,
}

impl EpisodeProgress {
    fn new() -> Self {
        Self {
            frames_integrated: 0,
            published: 0,
            last_frame_seq: 0,
            last_time_ns: 0,
            camera_pose: Pose::IDENTITY,
            camera_joints: wire::ArmJoints::default(),
        }
    }
}

/// How a frame's camera pose is found in the robot's states.
struct PoseWait {
    /// The camera's latency from exposure to stamp, taken off each capture time.
    latency_ns: u64,
    /// Real time: how long a frame waits for the state after its exposure (lockstep: no limit).
    limit: Option<Duration>,
}

impl PoseWait {
    /// The camera at `frame`'s exposure, waiting for the robot's states to cover it; `None` if
    /// they never will (older than the window, or the wait ran out in real time, or SIGTERM).
    fn camera_for(
        &self,
        frame: &DepthFrame,
        states: &runtime::ipc::Inbox<RobotState>,
        poses: &mut PoseHistory,
        heartbeat: &mut Heartbeat,
        ipc: &Ipc,
    ) -> Result<Option<CameraAt>, Box<dyn std::error::Error>> {
        let exposure = frame.header.world_time_ns.saturating_sub(self.latency_ns);
        let started = std::time::Instant::now();
        loop {
            // Wake-ups of states taken now are stale: drop them before taking the states.
            states.drain_events();
            while let Some(s) = states.receive()? {
                poses.push(&s);
            }
            match poses.camera_at(frame.header.episode, exposure) {
                Lookup::At(camera) => return Ok(Some(camera)),
                Lookup::Gone => return Ok(None),
                Lookup::NotYet => {}
            }
            let left = match self.limit {
                Some(limit) => match limit.checked_sub(started.elapsed()) {
                    Some(left) if !left.is_zero() => left,
                    _ => return Ok(None),
                },
                None => MAX_WAIT,
            };
            if runtime::signals::termination_requested() {
                return Ok(None);
            }
            states.wait(left);
            heartbeat.tick(ipc)?;
        }
    }
}

/// Runs the integrator until SIGINT/SIGTERM.
pub fn run(ctx: &StageContext) -> Result<(), Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    // Before any thread is started, so that the integration's helper threads follow.
    runtime::realtime::apply(
        "integrator",
        &runtime::realtime::RealtimeOptions::stage(
            cfg.integrator.cpu,
            cfg.integrator.sched_fifo_priority,
        ),
    );
    let ipc = Ipc::open(&ctx.prefix, "integrator")?;
    let episodes = ipc.inbox::<EpisodeStart>(&EPISODE_START)?;
    let frames = ipc.inbox::<DepthFrame>(&DEPTH_FRAME)?;
    let maps = ipc.outbox::<MapSnapshot>(&MAP_SNAPSHOT)?;
    // Now rather than at the first write of each sample (6-7 ms of page faults a map). Not
    // after a restart: the whole pool takes about 90 ms, the samples a resumed run writes first
    // fault in within 7 ms each, and the recovery waits for whichever is done.
    if ctx.restart == 0 {
        maps.prefault_at_start("integrator");
    }
    let mut heartbeat = Heartbeat::new(&ipc, Stage::Integrator)?
        .with_bad_status_every(cfg.supervisor.inject_bad_status_every);
    let ws = waitset()?;
    let _episode_guard = ws.attach_notification(episodes.listener())?;
    let _frame_guard = ws.attach_notification(frames.listener())?;
    let restores = ipc.inbox::<MapSnapshot>(&MAP_RESTORE)?;
    let _restore_guard = ws.attach_notification(restores.listener())?;
    let resume_requests = ipc.outbox::<ResumeRequest>(&RESUME_REQUEST)?;
    let states = ipc.window_inbox::<RobotState>(&ROBOT_STATE)?;
    let kinematics =
        (cfg.robot.model == config::RobotModel::Panda).then(|| cfg.robot.camera_kinematics());
    let mut poses = PoseHistory::new(ROBOT_STATE_WINDOW, kinematics);
    let pose_wait = PoseWait {
        latency_ns: (cfg.integrator.camera_latency_s * 1e9).round() as u64,
        limit: (cfg.clock.mode == Mode::Realtime)
            .then(|| Duration::from_secs_f64(cfg.integrator.pose_wait_s)),
    };

    let mut state = State {
        volume: TsdfVolume::new(&cfg.integrator, [0.0; 3], [0.0; 3]),
        check: FrameCheck::new(cfg.camera.width, cfg.camera.height),
        clock: PolicyClock::new(cfg.policy_period_ns()),
        progress: EpisodeProgress::new(),
    };
    let mut writer = MapWriter::with_threads(cfg.integrator.threads);
    let mut latency = LatencyRecorder::new(
        "integrator",
        &["frame_latency", "integrate", "publish", "off_cpu"],
    )
    .with_spans(&["integrate", "publish"]);
    let sigma = SigmaTable::for_sensor(ctx.config.camera.noise.sensor());
    heartbeat.send(&ipc)?;
    // A restarted integrator in lockstep resumes; it asks until the sim answers.
    let mut resume = if ctx.restart > 0 && cfg.clock.mode == Mode::Lockstep {
        Resume::AwaitingMap
    } else {
        Resume::Off
    };
    let nonce = (u64::from(std::process::id()) << 32) | u64::from(ctx.restart);
    let ask = |episode: u32| {
        resume_requests.send_with(|r| {
            r.header.episode = episode;
            r.nonce = nonce;
            r.header.sent_mono_ns = monotonic_ns();
        })
    };
    if resume == Resume::AwaitingMap {
        ask(0)?;
    }

    let listeners = [episodes.listener(), frames.listener(), restores.listener()];
    loop {
        if wait_any(&ws, &listeners, MAX_WAIT) == Wake::Terminate {
            break;
        }
        state.take_episode(&episodes, &cfg.integrator)?;
        if let Some(map) = restores.receive_newest()? {
            if map.header.episode > state.check.episode() {
                state.take_episode(&episodes, &cfg.integrator)?;
            }
            match resume.on_restore(
                map.header.episode,
                map.frame_seq,
                map.header.sent_mono_ns,
                state.check.episode(),
            ) {
                RestoreAction::Load if map.frame_seq > 0 => state.restore(&map)?,
                RestoreAction::Load | RestoreAction::Ignore => {}
                RestoreAction::AskAgain => ask(state.check.episode())?,
            }
        }
        while let Some(frame) = frames.receive()? {
            latency.record_since(FRAME_LATENCY, frame.header.sent_mono_ns);
            if frame.header.episode > state.check.episode() {
                // The EpisodeStart was sent before this frame; take it first.
                state.take_episode(&episodes, &cfg.integrator)?;
            }
            if resume.on_frame(frame.header.seq, frame.header.sent_mono_ns) == FrameAction::Drop {
                continue;
            }
            let camera = if frame.header.episode == state.check.episode() {
                pose_wait.camera_for(&frame, &states, &mut poses, &mut heartbeat, &ipc)?
            } else {
                None
            };
            let watch = OffCpuStopwatch::start();
            let pose = camera.as_ref().map(|c| &c.pose);
            match state.volume.ingest(&mut state.check, &frame, pose, &sigma) {
                Ok(_) => {
                    let lap = watch.lap();
                    latency.record_us(INTEGRATE, lap.wall_ns / 1000);
                    latency.record_us(OFF_CPU, lap.off_cpu_ns / 1000);
                    let (episode, seq) = (frame.header.episode, frame.header.seq);
                    latency.record_span(SPAN_INTEGRATE, episode, seq, watch.start_ns, lap.end_ns);
                    let camera = camera.expect("an admitted frame has its pose");
                    let progress = &mut state.progress;
                    progress.frames_integrated += 1;
                    progress.camera_pose = camera.pose;
                    progress.camera_joints = camera.joints;
                    progress.last_time_ns = frame.header.world_time_ns;
                }
                Err(RejectKind::StaleSequence | RejectKind::WrongEpisode) => continue,
                Err(_) => {}
            }
            state.progress.last_frame_seq = frame.header.seq;
            let t = frame.header.world_time_ns;
            if state.clock.is_policy_frame(t) {
                let start = monotonic_ns();
                state.progress.last_time_ns = state.progress.last_time_ns.max(t);
                state.publish(&maps, &mut writer, t, cfg.policy_period_ns())?;
                let end = monotonic_ns();
                latency.record_us(PUBLISH, end.saturating_sub(start) / 1000);
                let (episode, seq) = (frame.header.episode, frame.header.seq);
                latency.record_span(SPAN_PUBLISH, episode, seq, start, end);
            }
        }
        if heartbeat.tick(&ipc)? {
            // Hands the newest map to a consumer that connected since (a restarted one).
            maps.refresh();
            if resume == Resume::AwaitingMap {
                ask(state.check.episode())?;
            }
        }
    }
    ctx.write_histograms(&latency);
    Ok(())
}
