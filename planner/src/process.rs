//! The planner process: for every MapSnapshot (read in place) it publishes a ViewPlan with
//! every candidate's pose, cost and (for now zero) gain and utility.

use crate::candidates::ViewSphere;
use crate::fixed_order::FixedOrder;
use shm_types::config::PlannerPolicy;
use shm_types::ipc::{wait_any, waitset, Ipc, Wake, MAX_WAIT};
use shm_types::latency::LatencyRecorder;
use shm_types::services::{Stage, EPISODE_START, MAP_REQUEST, MAP_SNAPSHOT, VIEW_PLAN};
use shm_types::stage::{Heartbeat, StageContext};
use shm_types::time::monotonic_ns;
use shm_types::{EpisodeStart, MapSnapshot, Pose, RejectKind, Rejections, ViewCandidate, ViewPlan};

/// Runs the planner until SIGINT/SIGTERM.
pub fn run(ctx: &StageContext) -> Result<(), Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let ipc = Ipc::open(&ctx.prefix, "planner")?;
    let episodes = ipc.inbox::<EpisodeStart>(&EPISODE_START)?;
    let maps = ipc.inbox::<MapSnapshot>(&MAP_SNAPSHOT)?;
    let plans = ipc.outbox::<ViewPlan>(&VIEW_PLAN)?;
    let mut heartbeat = Heartbeat::new(&ipc, Stage::Planner)?;
    let ws = waitset()?;
    let _g1 = ws.attach_notification(episodes.listener())?;
    let _g2 = ws.attach_notification(maps.listener())?;
    let mut latency = LatencyRecorder::new("planner", &["map_latency", "plan"]);
    let mut policy = FixedOrder::default();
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
                policy.reset();
                rejections = Rejections::default();
            }
        }
        if let Some(map) = maps.receive_newest()? {
            latency.record_since(0, map.header.sent_mono_ns);
            if map.header.episode != episode {
                rejections.reject(RejectKind::WrongEpisode);
                continue;
            }
            if !map.camera_pose.is_rigid() || map.geometry.layout().is_none() {
                rejections.reject(RejectKind::BadCount);
                continue;
            }
            let start = monotonic_ns();
            let g = &map.geometry;
            let sphere =
                ViewSphere::around_box(g.target_min, g.target_max, cfg.planner.radius_margin_m);
            let poses = sphere.candidates(&cfg.planner);
            let camera = map.camera_pose.translation();
            let chosen = match cfg.planner.policy {
                PlannerPolicy::FixedOrder => {
                    policy.choose(&sphere, &poses, &camera, cfg.planner.reached_tolerance_m)
                }
            };
            let (ep, seq, t, frame_seq, views) = (
                episode,
                map.frame_seq,
                map.header.world_time_ns,
                map.frame_seq,
                map.update_index,
            );
            let map_rejections = map.rejections;
            plans.send_with(|p| {
                p.header.episode = ep;
                p.header.seq = seq;
                p.header.world_time_ns = t;
                p.map_frame_seq = frame_seq;
                p.view_index = views;
                p.candidate_count = poses.len() as u32;
                p.chosen = chosen as u32;
                p.policy = cfg.planner.policy as u32;
                p.look_at = sphere.centre.into();
                p.radius = sphere.radius;
                p.rejections = rejections;
                p.map_rejections = map_rejections;
                for (slot, pose) in p.candidates.iter_mut().zip(&poses) {
                    *slot = ViewCandidate {
                        pose: Pose::from_isometry(pose),
                        gain: 0.0,
                        cost: sphere.central_angle(&camera, &pose.translation.vector),
                        utility: 0.0,
                    };
                }
                p.header.sent_mono_ns = monotonic_ns();
            })?;
            latency.record_since(1, start);
        }
        heartbeat.tick(&ipc)?;
    }
    ctx.write_histograms(&latency);
    Ok(())
}
