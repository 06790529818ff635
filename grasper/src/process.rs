//! The grasper process: for every MapSnapshot (read in place) it publishes a GraspPlan. Until
//! grasp evaluation is built the plan says "no grasp" and carries the surface-point count.

use crate::surface::count_surface_crossings;
use shm_types::ipc::{wait_any, waitset, Ipc, Wake, MAX_WAIT};
use shm_types::latency::LatencyRecorder;
use shm_types::services::{Stage, EPISODE_START, GRASP_PLAN, MAP_REQUEST, MAP_SNAPSHOT};
use shm_types::stage::{Heartbeat, StageContext};
use shm_types::time::monotonic_ns;
use shm_types::{EpisodeStart, GraspPlan, MapSnapshot, Pose, RejectKind, Rejections};

/// Runs the grasper until SIGINT/SIGTERM.
pub fn run(ctx: &StageContext) -> Result<(), Box<dyn std::error::Error>> {
    let ipc = Ipc::open(&ctx.prefix, "grasper")?;
    let episodes = ipc.inbox::<EpisodeStart>(&EPISODE_START)?;
    let maps = ipc.inbox::<MapSnapshot>(&MAP_SNAPSHOT)?;
    let plans = ipc.outbox::<GraspPlan>(&GRASP_PLAN)?;
    let mut heartbeat = Heartbeat::new(&ipc, Stage::Grasper)?;
    let ws = waitset()?;
    let _g1 = ws.attach_notification(episodes.listener())?;
    let _g2 = ws.attach_notification(maps.listener())?;
    let mut latency = LatencyRecorder::new("grasper", &["map_latency", "evaluate"]);
    let mut episode = 0u32;
    let mut rejections = Rejections::default();
    heartbeat.send(&ipc)?;
    // Ask for the current map at once (matters when this process was restarted mid-episode).
    let _ = ipc.request_notifier(MAP_REQUEST)?.notify();

    loop {
        if wait_any(&ws, &[episodes.listener(), maps.listener()], MAX_WAIT) == Wake::Terminate {
            break;
        }
        if let Some(start) = episodes.receive_newest()? {
            if start.header.episode != episode {
                episode = start.header.episode;
                rejections = Rejections::default();
            }
        }
        if let Some(map) = maps.receive_newest()? {
            latency.record_since(0, map.header.sent_mono_ns);
            if map.header.episode != episode {
                rejections.reject(RejectKind::WrongEpisode);
                continue;
            }
            let Some(voxels) = map.voxels() else {
                rejections.reject(RejectKind::BadCount);
                continue;
            };
            let start = monotonic_ns();
            let surface_points = count_surface_crossings(&map.geometry, voxels);
            let (ep, t, frame_seq) = (episode, map.header.world_time_ns, map.frame_seq);
            plans.send_with(|p| {
                p.header.episode = ep;
                p.header.seq = frame_seq;
                p.header.world_time_ns = t;
                p.map_frame_seq = frame_seq;
                p.found = 0;
                p.pose = Pose::IDENTITY;
                p.surface_points = surface_points;
                p.rejections = rejections;
                p.header.sent_mono_ns = monotonic_ns();
            })?;
            latency.record_since(1, start);
        }
        heartbeat.tick(&ipc)?;
    }
    ctx.write_histograms(&latency);
    Ok(())
}
