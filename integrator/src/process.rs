//! The integrator process: fuses every accepted DepthFrame and publishes the map in place after
//! the first frame of each policy period (the rule of [`shm_types::time::PolicyClock`], which
//! the sim's lockstep uses too).
//!
//! A frame that is malformed (size, intrinsics, pose) is counted and never touches the map, but
//! it still closes its policy period: the map is published unchanged with that frame's sequence,
//! so a garbage frame cannot stall a lockstep episode. Frames of another episode or with a stale
//! sequence are counted and dropped.

use crate::frame::FrameCheck;
use crate::volume::TsdfVolume;
use shm_types::ipc::{wait_any, waitset, Ipc, Wake, MAX_WAIT};
use shm_types::latency::LatencyRecorder;
use shm_types::sensor::Nguyen;
use shm_types::services::{Stage, DEPTH_FRAME, EPISODE_START, MAP_SNAPSHOT};
use shm_types::stage::{Heartbeat, StageContext};
use shm_types::time::{monotonic_ns, policy_period_index, PolicyClock};
use shm_types::{DepthFrame, EpisodeStart, MapSnapshot, Pose, RejectKind};

const FRAME_LATENCY: usize = 0;
const INTEGRATE: usize = 1;
const PUBLISH: usize = 2;

/// Per-episode bookkeeping of the integrator.
struct EpisodeProgress {
    frames_integrated: u64,
    published: u64,
    last_frame_seq: u64,
    last_time_ns: u64,
    camera_pose: Pose,
}

impl EpisodeProgress {
    fn new() -> Self {
        Self {
            frames_integrated: 0,
            published: 0,
            last_frame_seq: 0,
            last_time_ns: 0,
            camera_pose: Pose::IDENTITY,
        }
    }
}

/// Runs the integrator until SIGINT/SIGTERM.
pub fn run(ctx: &StageContext) -> Result<(), Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let ipc = Ipc::open(&ctx.prefix, "integrator")?;
    let episodes = ipc.inbox::<EpisodeStart>(&EPISODE_START)?;
    let frames = ipc.inbox::<DepthFrame>(&DEPTH_FRAME)?;
    let maps = ipc.outbox::<MapSnapshot>(&MAP_SNAPSHOT)?;
    let mut heartbeat = Heartbeat::new(&ipc, Stage::Integrator)?;
    let ws = waitset()?;
    let _episode_guard = ws.attach_notification(episodes.listener())?;
    let _frame_guard = ws.attach_notification(frames.listener())?;

    let mut volume = TsdfVolume::new(&cfg.integrator, [0.0; 3], [0.0; 3]);
    let mut check = FrameCheck::new(cfg.camera.width, cfg.camera.height);
    let mut clock = PolicyClock::new(cfg.policy_period_ns());
    let mut progress = EpisodeProgress::new();
    let mut latency =
        LatencyRecorder::new("integrator", &["frame_latency", "integrate", "publish"]);
    let sensor = Nguyen;
    heartbeat.send(&ipc)?;

    let take_episode = |episodes: &shm_types::ipc::Inbox<EpisodeStart>,
                        volume: &mut TsdfVolume,
                        check: &mut FrameCheck,
                        clock: &mut PolicyClock,
                        progress: &mut EpisodeProgress|
     -> Result<(), Box<dyn std::error::Error>> {
        if let Some(start) = episodes.receive_newest()? {
            if start.header.episode != check.episode() {
                volume.reset(&cfg.integrator, start.target_min, start.target_max);
                check.start_episode(start.header.episode);
                clock.reset();
                *progress = EpisodeProgress::new();
                progress.camera_pose = start.camera_pose;
            }
        }
        Ok(())
    };

    loop {
        if wait_any(&ws, &[episodes.listener(), frames.listener()], MAX_WAIT) == Wake::Terminate {
            break;
        }
        take_episode(
            &episodes,
            &mut volume,
            &mut check,
            &mut clock,
            &mut progress,
        )?;
        while let Some(frame) = frames.receive()? {
            latency.record_since(FRAME_LATENCY, frame.header.sent_mono_ns);
            if frame.header.episode > check.episode() {
                // The EpisodeStart was sent before this frame; take it first.
                take_episode(
                    &episodes,
                    &mut volume,
                    &mut check,
                    &mut clock,
                    &mut progress,
                )?;
            }
            let stale_time = progress.frames_integrated > 0
                && frame.header.world_time_ns < progress.last_time_ns;
            let start = monotonic_ns();
            let verdict = if stale_time {
                check.rejections.reject(RejectKind::StaleSequence);
                Err(RejectKind::StaleSequence)
            } else {
                volume.ingest(&mut check, &frame, &sensor)
            };
            match verdict {
                Ok(_) => {
                    latency.record_since(INTEGRATE, start);
                    progress.frames_integrated += 1;
                    progress.camera_pose = frame.camera_pose;
                    progress.last_time_ns = frame.header.world_time_ns;
                }
                Err(RejectKind::StaleSequence | RejectKind::WrongEpisode) => continue,
                Err(_) => {}
            }
            progress.last_frame_seq = frame.header.seq;
            if clock.is_policy_frame(frame.header.world_time_ns) {
                let start = monotonic_ns();
                progress.published += 1;
                // Views are policy periods of world time, so a restarted integrator keeps the
                // count without remembering anything.
                let update_index =
                    policy_period_index(frame.header.world_time_ns, cfg.policy_period_ns()) as u32
                        + 1;
                let (episode, world_time) = (check.episode(), frame.header.world_time_ns);
                let rejections = check.rejections;
                let geometry = *volume.geometry();
                let blocks = volume.blocks();
                maps.send_with(|m| {
                    m.header.episode = episode;
                    m.header.seq = progress.published;
                    m.header.world_time_ns = world_time;
                    m.frame_seq = progress.last_frame_seq;
                    m.frames_integrated = progress.frames_integrated;
                    m.update_index = update_index;
                    m.camera_pose = progress.camera_pose;
                    m.geometry = geometry;
                    m.rejections = rejections;
                    m.blocks[..blocks.len()].copy_from_slice(blocks);
                    m.header.sent_mono_ns = monotonic_ns();
                })?;
                latency.record_since(PUBLISH, start);
            }
        }
        heartbeat.tick(&ipc)?;
    }
    ctx.write_histograms(&latency);
    Ok(())
}
