//! The sim process: plays the robot and the camera.
//!
//! Per control step it publishes a RobotState and applies the controller's TwistCmd; every
//! `control_rate / camera_rate` steps it renders and publishes a DepthFrame. In **lockstep** it
//! follows [`crate::lockstep`]: it waits for the controller's reply to every state, and at
//! `clock.lockstep_policy_budget_s` of world time after each policy frame it waits until the
//! view plan and the grasp plan of that frame have arrived, then tells the controller (via
//! `RobotState::policy_seq`) that plans up to that frame may be used. It never steps without
//! them: a wait longer than `clock.lockstep_reply_timeout_s` is counted as a stall (and a state
//! re-sent), and only `clock.stall_limit_s` without progress ends the episode. It also keeps
//! what a restarted integrator needs to resume ([`crate::restore`]). An episode is then a pure
//! function of configuration and seed. In **real time** it follows the wall clock with absolute
//! sleeps, waits for nobody, and uses the newest command.

use crate::execution::GripperInput;
use crate::lockstep::{Gate, Lockstep, PlansSeen, ReplyGate, Timing};
use crate::observed::Observed;
use crate::ports::{BoxError, Ports, ResumePorts};
use crate::publish::{describe_frame, publish_result, publish_state, End, Frames};
use crate::render_thread::{FrameRequest, RenderThread};
use crate::restore::RestoreSource;
use crate::world::World;
use config::{Config, Mode};
use nalgebra::Vector3;
use runtime::clock::{monotonic_ns, set_minimal_timer_slack, sleep_until_mono_ns};
use runtime::ipc::{wait_any, waitset, Ipc, Wake, MAX_WAIT};
use runtime::latency::LatencyRecorder;
use runtime::signals;
use runtime::stage::{Heartbeat, StageContext};
use wire::services::*;
use wire::time::{period_ns, PolicyClock};
use wire::*;

const RENDER: usize = 0;
const ROUND_TRIP: usize = 1;
const POLICY_WAIT: usize = 2;
const STEP: usize = 3;
/// Wall time from sending a policy frame until both plans computed from a map holding it were
/// published: its transport, the integration, then planning and grasp evaluation side by side.
/// It ends with the later plan's publication, not when the sim's loop got to it: in real time
/// the loop looks once a control period.
const POLICY_UPDATE: usize = 4;
/// The span of each policy update ([`runtime::frame_spans`]).
const SPAN_POLICY_UPDATE: usize = 0;
/// Real time: how late each cycle began after its deadline.
const CYCLE_LATE: usize = 5;
/// Real time with an arm: from a state's publication to the command answering it, for the
/// commands that made their cycle's deadline (the others are missed cycles).
const COMMAND_REPLY: usize = 6;
/// From a plan's publication to the sim's loop taking it: in real time up to a control period
/// (the loop looks once a cycle); in lockstep at once while the sim waits on the plans, at its
/// next step while it still steps the policy budget.
const PLAN_LATENCY: usize = 7;

/// How an episode loop ended.
enum EpisodeEnd {
    /// The result was published.
    Finished,
    /// A new reset arrived mid-episode (the old one was published as stopped).
    Reset(EpisodeCmd),
    /// SIGINT/SIGTERM.
    Terminate,
}

/// Runs the sim until SIGINT/SIGTERM.
pub fn run(ctx: &StageContext) -> Result<(), BoxError> {
    let cfg = &ctx.config;
    let ipc = Ipc::open(&ctx.prefix, "sim")?;
    let ports = Ports {
        commands: ipc.inbox(&EPISODE_CMD)?,
        twists: ipc.inbox(&TWIST_CMD)?,
        grippers: ipc.inbox(&GRIPPER_CMD)?,
        views: ipc.inbox(&VIEW_PLAN)?,
        grasps: ipc.inbox(&GRASP_PLAN)?,
        starts: ipc.outbox(&EPISODE_START)?,
        frames: ipc.outbox(&DEPTH_FRAME)?,
        states: ipc.outbox(&ROBOT_STATE)?,
        results: ipc.outbox(&EPISODE_RESULT)?,
        resume: if cfg.clock.mode == Mode::Lockstep {
            Some(ResumePorts {
                maps: ipc.inbox(&MAP_SNAPSHOT)?,
                restores: ipc.outbox(&MAP_RESTORE)?,
                requests: ipc.inbox(&RESUME_REQUEST)?,
            })
        } else {
            None
        },
    };
    // Now rather than at the first write of each frame's sample.
    ports.frames.prefault_at_start("sim");
    let mut heartbeat = Heartbeat::new(&ipc, Stage::Sim)?
        .with_bad_status_every(cfg.supervisor.inject_bad_status_every);
    // The lockstep plan wait blocks on these two streams.
    let ws = waitset()?;
    let _view_guard = ws.attach_notification(ports.views.listener())?;
    let _grasp_guard = ws.attach_notification(ports.grasps.listener())?;
    let _resume_guard = match &ports.resume {
        Some(r) => Some(ws.attach_notification(r.requests.listener())?),
        None => None,
    };
    let mut latency = LatencyRecorder::new(
        "sim",
        &[
            "render",
            "control_round_trip",
            "policy_wait",
            "step",
            "policy_update",
            "cycle_late",
            "command_reply",
            "plan_latency",
        ],
    )
    .with_spans(&["policy_update"]);
    // Real time renders on a thread of its own, off the robot loop.
    let mut render_thread = match cfg.clock.mode {
        Mode::Realtime => {
            set_minimal_timer_slack();
            // The render thread is spawned first, so that it keeps normal scheduling and the
            // options apply to the robot loop alone.
            let render = RenderThread::spawn()?;
            let options = runtime::realtime::RealtimeOptions::from(&cfg.sim);
            runtime::realtime::apply("sim", &options);
            Some(render)
        }
        Mode::Lockstep => None,
    };
    heartbeat.send(&ipc)?;

    let mut next: Option<EpisodeCmd> = None;
    'idle: loop {
        let cmd = match next.take() {
            Some(c) => c,
            None => {
                ports.commands.wait(MAX_WAIT);
                if signals::termination_requested() {
                    break 'idle;
                }
                if heartbeat.tick(&ipc)? {
                    ports.starts.refresh();
                    ports.results.refresh();
                }
                match ports.commands.receive_newest()? {
                    Some(c) if c.action == EpisodeAction::Reset as u32 => *c.payload(),
                    _ => continue,
                }
            }
        };
        let Some(setup) = Setup::from_u32(cmd.setup) else {
            eprintln!(
                "sim: episode command with unknown setup {} ignored",
                cmd.setup
            );
            continue;
        };
        let world = match World::new(cfg, setup, cmd.seed, cmd.header.episode) {
            Ok(w) => w,
            Err(e) => {
                eprintln!("sim: {}", e.0);
                continue;
            }
        };
        match run_episode(
            cfg,
            world,
            &ipc,
            &ports,
            &ws,
            &mut heartbeat,
            &mut latency,
            &mut render_thread,
        )? {
            EpisodeEnd::Finished => {}
            EpisodeEnd::Reset(c) => next = Some(c),
            EpisodeEnd::Terminate => break 'idle,
        }
    }
    ctx.write_histograms(&latency);
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn run_episode(
    cfg: &Config,
    mut world: World,
    ipc: &Ipc,
    ports: &Ports,
    ws: &runtime::ipc::WaitSet,
    heartbeat: &mut Heartbeat,
    latency: &mut LatencyRecorder,
    render_thread: &mut Option<RenderThread>,
) -> Result<EpisodeEnd, BoxError> {
    let lockstep = cfg.clock.mode == Mode::Lockstep;
    let episode = world.episode;
    if let Some(r) = render_thread.as_mut() {
        let renderer = world.take_renderer().expect("a new world has its renderer");
        r.start_episode(renderer, world.scene.objects.clone());
    }
    let dt = cfg.control_period_ns();
    let steps_per_frame = cfg.control_steps_per_frame();
    let mut protocol = Lockstep::new(Timing {
        budget_ns: (cfg.clock.lockstep_policy_budget_s * 1e9).round() as u64,
        liveness_ns: (cfg.clock.lockstep_reply_timeout_s * 1e9).round() as u64,
        stall_limit_ns: (cfg.clock.stall_limit_s * 1e9).round() as u64,
    });
    let mut restore = RestoreSource::new();
    let max_time_ns = (cfg.clock.max_episode_time_s * 1e9) as u64;

    let (tmin, tmax) = world.scene.target_box();
    let start_pose = Pose::from_isometry(&world.arm.camera_pose);
    ports.starts.send_with(|s| {
        s.header.episode = episode;
        s.header.sent_mono_ns = monotonic_ns();
        s.setup = world.setup as u32;
        s.seed = world.seed;
        s.target_min = tmin;
        s.target_max = tmax;
        s.camera_pose = start_pose;
    })?;

    let mut obs = Observed {
        release_on_arrival: !lockstep,
        gripper_opening: pcag_core::hand::MAX_OPENING,
        ..Observed::default()
    };
    let mut frames = Frames::new(
        episode,
        PolicyClock::new(period_ns(cfg.clock.policy_rate_hz)),
    );
    let mut state_seq = 0u64;
    let mut step = 0u64;
    // The policy frame whose update time is being measured, and when it was sent (mono, ns).
    let mut timing_policy: Option<(u64, u64)> = None;
    let mut policy_seq = if lockstep { 0 } else { POLICY_SEQ_ANY };
    let mut next_wall = monotonic_ns();
    if !lockstep {
        // Real time: the first state, which the first command answers.
        state_seq += 1;
        obs.state_sent_ns = publish_state(ports, &world, &obs, state_seq, policy_seq)?;
    }

    // What the lockstep plan wait blocks on (and drains): the plans, and a restarted
    // integrator's requests.
    let mut plan_listeners = vec![ports.views.listener(), ports.grasps.listener()];
    if let Some(r) = &ports.resume {
        plan_listeners.push(r.requests.listener());
    }
    let end = 'episode: loop {
        if signals::termination_requested() {
            return Ok(EpisodeEnd::Terminate);
        }
        if let Some(c) = ports.commands.receive_newest()? {
            let c = *c.payload();
            if c.action == EpisodeAction::Stop as u32 || c.action == EpisodeAction::Reset as u32 {
                let end = aborted(&world, OutcomeReason::Stopped);
                publish_result(ports, &world, &obs, end, frames.next_seq, step)?;
                return Ok(if c.action == EpisodeAction::Reset as u32 {
                    EpisodeEnd::Reset(c)
                } else {
                    EpisodeEnd::Finished
                });
            }
        }
        obs.drain_plans(ports, episode, |sent| {
            latency.record_since(PLAN_LATENCY, sent)
        })?;
        record_policy_update(&obs, episode, &mut timing_policy, latency);

        // Camera: in lockstep rendered here; in real time on the render thread, and published
        // when done, stamped with its capture time.
        if step.is_multiple_of(steps_per_frame) {
            let t = world.time_ns;
            match render_thread.as_mut() {
                None => {
                    let start = monotonic_ns();
                    frames.next_seq += 1;
                    let (seq, cam) = (frames.next_seq, world.camera);
                    let log = lockstep.then(|| restore.log());
                    ports.frames.send_with(|f| {
                        describe_frame(f, episode, seq, t, &cam);
                        let depth = &mut f.depth[..cam.width * cam.height];
                        world.render_depth(depth);
                        if let Some(log) = log {
                            log.rendered(seq, t, depth);
                        }
                        f.header.sent_mono_ns = monotonic_ns();
                    })?;
                    latency.record_since(RENDER, start);
                    frames.sent(cfg, ports, &world.camera, t, lockstep, &mut restore)?;
                }
                Some(r) => {
                    // A frame due while the last one still renders is not asked for (a
                    // camera's frame rate bounded by its exposure); not yet counted.
                    let moved = world.execution.object_poses();
                    r.request(FrameRequest {
                        episode,
                        t_ns: t,
                        camera: world.exposure_pose(),
                        moved,
                    });
                }
            }
        }
        if let Some(r) = render_thread.as_mut() {
            if let Some(done) = r.try_finished() {
                let q = &done.request;
                if q.episode == episode {
                    frames.next_seq += 1;
                    let (seq, cam) = (frames.next_seq, world.camera);
                    ports.frames.send_with(|f| {
                        describe_frame(f, episode, seq, q.t_ns, &cam);
                        f.depth[..done.depth.len()].copy_from_slice(&done.depth);
                        f.header.sent_mono_ns = monotonic_ns();
                    })?;
                    latency.record_us(RENDER, done.render_ns / 1000);
                    frames.sent(cfg, ports, &world.camera, q.t_ns, lockstep, &mut restore)?;
                }
                r.recycle(done.depth);
            }
        }
        obs.newest_frame_seq = frames.next_seq;
        for (seq, t) in frames.new_policy_frames.drain(..) {
            protocol.frame_sent(seq, t, lockstep);
            timing_policy = Some((seq, monotonic_ns()));
            obs.policy_frames.push(seq);
        }
        for (seq, t) in frames.new_other_frames.drain(..) {
            protocol.frame_sent(seq, t, false);
        }

        // Lockstep: wait for the plans of the pending policy frame once its budget is spent;
        // never step without them (see `lockstep`).
        if lockstep {
            let start = monotonic_ns();
            let released = loop {
                serve_restore(ports, &mut restore, episode, &world.camera)?;
                let seen = PlansSeen {
                    view: obs.newest_view_seq,
                    grasp: obs.newest_grasp_seq,
                };
                match protocol.before_step(world.time_ns, seen, monotonic_ns()) {
                    Gate::Step { release } => break release,
                    Gate::Wait { .. } => {}
                    Gate::Stall { frame, missing } => {
                        obs.sim_rejections.timeouts = protocol.stalls();
                        eprintln!(
                            "sim: still waiting for the plans of frame {frame} (view plan {}, \
                             grasp plan {}); waiting on",
                            if missing.view { "missing" } else { "here" },
                            if missing.grasp { "missing" } else { "here" },
                        );
                    }
                    Gate::GiveUp { .. } => {
                        break 'episode aborted(&world, OutcomeReason::StageTimeout);
                    }
                }
                if wait_any(ws, &plan_listeners, MAX_WAIT) == Wake::Terminate {
                    return Ok(EpisodeEnd::Terminate);
                }
                beat(heartbeat, ipc, ports)?;
                obs.drain_plans(ports, episode, |sent| {
                    latency.record_since(PLAN_LATENCY, sent)
                })?;
                record_policy_update(&obs, episode, &mut timing_policy, latency);
            };
            if let Some(seq) = released {
                latency.record_since(POLICY_WAIT, start);
                policy_seq = seq;
                obs.release(seq);
                if let Some(r) = &ports.resume {
                    restore.on_release(&r.maps, episode)?;
                }
            }
        }

        // Robot state and the controller's command: in lockstep the state now and its reply;
        // in real time the newest command, which answers the state published after the
        // previous cycle (so it is computed from the speeds it follows).
        let round_trip_start = monotonic_ns();
        let cmd = if lockstep {
            state_seq += 1;
            publish_state(ports, &world, &obs, state_seq, policy_seq)?;
            protocol.state_sent(state_seq, round_trip_start);
            let mut got = None;
            loop {
                while let Some(c) = ports.twists.receive()? {
                    if obs.admit_command(&c, episode, state_seq) && c.reply_to_seq == state_seq {
                        got = got.or(Some(*c.payload()));
                    }
                }
                let replied = if got.is_some() { state_seq } else { 0 };
                match protocol.await_reply(replied, monotonic_ns()) {
                    ReplyGate::Got => break got,
                    ReplyGate::Wait => {}
                    ReplyGate::Resend => {
                        obs.sim_rejections.timeouts = protocol.stalls();
                        publish_state(ports, &world, &obs, state_seq, policy_seq)?;
                    }
                    ReplyGate::GiveUp => break None,
                }
                if signals::termination_requested() {
                    return Ok(EpisodeEnd::Terminate);
                }
                beat(heartbeat, ipc, ports)?;
                ports.twists.wait(MAX_WAIT);
            }
        } else {
            // Real time: the newest good command of this episode; before the first one the arm
            // holds.
            let mut newest = None;
            while let Some(c) = ports.twists.receive()? {
                if obs.admit_command(&c, episode, state_seq) {
                    newest = Some(*c.payload());
                }
            }
            let cmd = newest.or(obs.last_cmd);
            Some(cmd.unwrap_or_else(|| TwistCmd {
                header: Header {
                    episode,
                    ..Header::default()
                },
                ..TwistCmd::default()
            }))
        };
        latency.record_since(ROUND_TRIP, round_trip_start);
        let Some(cmd) = cmd else {
            break aborted(&world, OutcomeReason::StageTimeout);
        };
        let step_start = monotonic_ns();
        if world.robot.is_some() {
            if let Some(reply_ns) = drive_robot(&mut world, &mut obs, &cmd, dt) {
                if !lockstep {
                    latency.record_us(COMMAND_REPLY, reply_ns / 1000);
                }
            }
        } else {
            let (linear, angular) = if cmd.is_finite() {
                (Vector3::from(cmd.linear), Vector3::from(cmd.angular))
            } else {
                obs.sim_rejections.reject(RejectKind::NonFiniteCommand);
                (Vector3::zeros(), Vector3::zeros())
            };
            world.step(linear, angular, dt);
        }
        obs.last_cmd = Some(cmd);
        step += 1;
        latency.record_since(STEP, step_start);
        if world.robot.as_ref().is_some_and(|r| r.stopped_for_good()) {
            break aborted(&world, OutcomeReason::ProtectiveStop);
        }

        let phase = ControllerPhase::from_u32(cmd.phase);
        if phase == Some(ControllerPhase::Aborted) {
            break aborted(&world, OutcomeReason::MaxViews);
        }
        if let Some(phase) = phase {
            if phase.is_execution() && obs.decision.is_none() {
                obs.decision = Some((world.time_ns, world.distance));
                obs.map_surface = restore.held_surface_error(&world.scene.objects);
            }
            let input = GripperInput {
                opening: obs.gripper_opening,
                close: obs.close_request.take(),
            };
            if let Some(v) = world.execute(phase, input) {
                let (t, d) = obs.decision.unwrap_or((world.time_ns, world.distance));
                break (v.outcome, v.reason, t, d);
            }
        }
        if world.time_ns >= max_time_ns {
            break aborted(&world, OutcomeReason::TimeLimit);
        }
        beat(heartbeat, ipc, ports)?;
        if !lockstep {
            state_seq += 1;
            obs.state_sent_ns = publish_state(ports, &world, &obs, state_seq, policy_seq)?;
            next_wall += dt;
            let now = monotonic_ns();
            let late_ns = if now > next_wall {
                // The sim itself is late (the robot's side would not be): it does not catch up
                // with cycles back to back, which would leave the controller no time to answer
                // and count the sim's lateness as the controller's misses.
                obs.overruns += 1;
                let late = now - next_wall;
                next_wall = now;
                late
            } else {
                sleep_until_mono_ns(next_wall);
                monotonic_ns().saturating_sub(next_wall)
            };
            latency.record_periodic_us(CYCLE_LATE, late_ns / 1000, dt / 1000);
        }
    };
    if obs.map_surface.is_none() {
        obs.map_surface = restore.held_surface_error(&world.scene.objects);
    }
    publish_result(ports, &world, &obs, end, frames.next_seq, step)?;
    Ok(EpisodeEnd::Finished)
}

/// One robot cycle of the arm with the command, if it is this cycle's: it answers the state
/// published for this cycle (in lockstep the reply; in real time the newest command, which had
/// one cycle to arrive). Until the first usable command of the
/// episode the arm holds still and nothing is counted (the motion has not started). Returns,
/// for a usable command, how long after the state it answers it was sent (ns).
fn drive_robot(world: &mut World, obs: &mut Observed, cmd: &TwistCmd, dt: u64) -> Option<u64> {
    let robot = world.robot.as_ref()?;
    let cycle = robot.counters().cycles;
    let j = &cmd.joints;
    let answers = j.cycle == cycle;
    let usable = j.valid == 1 && cmd.header.episode == world.episode && answers;
    if !obs.robot_started && !usable {
        world.hold(dt);
        return None;
    }
    obs.robot_started = true;
    if usable && j.rate_limited != 0 {
        obs.rate_limited += 1;
    }
    world.step_robot(usable.then_some(&j.dq), dt);
    usable.then(|| cmd.header.sent_mono_ns.saturating_sub(obs.state_sent_ns))
}

/// The end of an episode aborted now for `reason`.
fn aborted(world: &World, reason: OutcomeReason) -> End {
    (Outcome::Aborted, reason, world.time_ns, world.distance)
}

/// Sends a heartbeat when one is due, and then hands the episode start, the newest state and
/// the last result to processes that connected since (restarted ones wait for them, also while
/// the sim waits).
fn beat(heartbeat: &mut Heartbeat, ipc: &Ipc, ports: &Ports) -> Result<(), BoxError> {
    if heartbeat.tick(ipc)? {
        ports.starts.refresh();
        ports.results.refresh();
        ports.states.refresh();
    }
    Ok(())
}

/// Lockstep: answers a restarted integrator's request with the held map and the frames after
/// it.
fn serve_restore(
    ports: &Ports,
    restore: &mut RestoreSource,
    episode: u32,
    camera: &crate::render::Camera,
) -> Result<(), BoxError> {
    let Some(r) = &ports.resume else {
        return Ok(());
    };
    // Its wake-ups are drained by the plan wait (every step reads the queue, no syscall).
    while let Some(request) = r.requests.receive()? {
        // The episode start and the integrator's window of states come first: the frames
        // sent again need them. Before the episode's first release the held map is empty and
        // the restarted integrator builds the map from the EpisodeStart, which it gets as
        // history only on a refresh.
        ports.starts.refresh();
        ports.states.refresh();
        let from = restore.held_frame();
        if restore.answer(request.nonce, &r.restores, &ports.frames, episode, camera)? {
            eprintln!("sim: a restarted integrator resumes from frame {from} of episode {episode}");
        }
    }
    Ok(())
}

/// Records the policy update time (and its span) once both plans of the timed policy frame
/// have arrived: until the later one was published.
fn record_policy_update(
    obs: &Observed,
    episode: u32,
    timing: &mut Option<(u64, u64)>,
    latency: &mut LatencyRecorder,
) {
    if let Some((seq, sent)) = *timing {
        if obs.newest_view_seq >= seq && obs.newest_grasp_seq >= seq {
            let published = obs.newest_view_sent_ns.max(obs.newest_grasp_sent_ns);
            // A plan's stamp is the planner's or the grasper's clock reading, the same clock;
            // kept within the wait's bounds all the same.
            let end = published.clamp(sent, monotonic_ns());
            latency.record_us(POLICY_UPDATE, (end - sent) / 1000);
            latency.record_span(SPAN_POLICY_UPDATE, episode, seq, sent, end);
            *timing = None;
        }
    }
}
