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
use crate::render_thread::{FrameRequest, RenderThread};
use crate::restore::RestoreSource;
use crate::world::World;
use config::{Config, Mode};
use nalgebra::Vector3;
use runtime::clock::{monotonic_ns, set_minimal_timer_slack, sleep_until_mono_ns};
use runtime::ipc::{wait_any, waitset, Inbox, Ipc, Outbox, Wake, MAX_WAIT};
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
/// Wall time from sending a policy frame until both plans computed from a map holding it have
/// arrived: integration, then planning and grasp evaluation side by side, and the transport.
const POLICY_UPDATE: usize = 4;
/// Real time: how late each cycle began after its deadline.
const CYCLE_LATE: usize = 5;
/// Real time with an arm: from a state's publication to the command answering it, for the
/// commands that made their cycle's deadline (the others are missed cycles).
const COMMAND_REPLY: usize = 6;

type BoxError = Box<dyn std::error::Error>;

/// An episode's frames as the sim sends them: sequence numbers, which are policy frames, the
/// injected malformed ones.
struct Frames {
    episode: u32,
    /// Sequence of the newest frame sent.
    next_seq: u64,
    /// Good frames sent.
    good: u64,
    policy_clock: PolicyClock,
    /// Frames sent since the loop last looked: (sequence, world time), policy frames apart.
    new_policy_frames: Vec<(u64, u64)>,
    new_other_frames: Vec<(u64, u64)>,
}

impl Frames {
    fn new(episode: u32, policy_clock: PolicyClock) -> Self {
        Self {
            episode,
            next_seq: 0,
            good: 0,
            policy_clock,
            new_policy_frames: Vec::new(),
            new_other_frames: Vec::new(),
        }
    }

    /// Records the good frame `next_seq` taken at `t`, and sends a malformed one after it when
    /// the fault injection asks for one.
    #[allow(clippy::too_many_arguments)]
    fn sent(
        &mut self,
        cfg: &Config,
        ports: &Ports,
        cam: &crate::render::Camera,
        t: u64,
        lockstep: bool,
        restore: &mut RestoreSource,
    ) -> Result<(), BoxError> {
        self.good += 1;
        let seq = self.next_seq;
        if self.policy_clock.is_policy_frame(t) {
            self.new_policy_frames.push((seq, t));
        } else {
            self.new_other_frames.push((seq, t));
        }
        let every = cfg.sim.inject_bad_frame_every as u64;
        if every > 0 && self.good.is_multiple_of(every) {
            self.next_seq += 1;
            let index = self.good / every;
            send_bad_frame(&ports.frames, self.episode, self.next_seq, t, cam, index)?;
            if lockstep {
                restore.log().malformed(self.next_seq, t, index);
            }
        }
        Ok(())
    }
}

/// How an episode loop ended.
enum EpisodeEnd {
    /// The result was published.
    Finished,
    /// A new reset arrived mid-episode (the old one was published as stopped).
    Reset(EpisodeCmd),
    /// SIGINT/SIGTERM.
    Terminate,
}

struct Ports {
    commands: Inbox<EpisodeCmd>,
    twists: Inbox<TwistCmd>,
    grippers: Inbox<GripperCmd>,
    views: Inbox<ViewPlan>,
    grasps: Inbox<GraspPlan>,
    starts: Outbox<EpisodeStart>,
    frames: Outbox<DepthFrame>,
    states: Outbox<RobotState>,
    results: Outbox<EpisodeResult>,
    /// Lockstep: the integrator's maps (the released one is held), the restore stream and the
    /// restarted integrator's request for it.
    resume: Option<ResumePorts>,
}

struct ResumePorts {
    maps: Inbox<MapSnapshot>,
    restores: Outbox<MapSnapshot>,
    requests: Inbox<ResumeRequest>,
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
        ],
    );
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

/// What the sim records of a view plan.
#[derive(Debug, Clone, Copy)]
struct ViewRecord {
    frame: u64,
    box_entropy: f64,
    chosen: u32,
    unreachable: u32,
    planner: Rejections,
    integrator: Rejections,
}

/// What the sim tracks of the other stages during an episode.
#[derive(Default)]
struct Observed {
    newest_view_seq: u64,
    newest_grasp_seq: u64,
    last_cmd: Option<TwistCmd>,
    sim_rejections: Rejections,
    gripper_opening: f64,
    /// A gripper close command not yet applied: its force per finger, N.
    close_request: Option<f64>,
    /// World time of the state the newest close command answered.
    closed_at: Option<u64>,
    /// World time and camera path when the controller stopped exploring.
    decision: Option<(u64, f64)>,
    /// Real time: plans are recorded as they arrive (lockstep: once waited for).
    release_on_arrival: bool,
    /// Lockstep: the policy frames sent in this episode; only their plans are recorded (a map
    /// published on a restarted consumer's request can hold any frame).
    policy_frames: Vec<u64>,
    /// View plans received but not yet released.
    unreleased_views: Vec<ViewRecord>,
    /// Grasp plans received but not yet released: (frame, grasper's counters, unreachable
    /// grasps).
    unreleased_grasps: Vec<(u64, Rejections, u32)>,
    /// Unreachable view candidates and grasps in the released plans.
    unreachable: (u64, u64),
    integrator_rejections: Rejections,
    planner_rejections: Rejections,
    grasper_rejections: Rejections,
    exploration: Exploration,
    newest_recorded_plan: Option<u64>,
    newest_recorded_grasp: Option<u64>,
    /// An arm's first usable command was applied (its motion, and the miss count, started).
    robot_started: bool,
    /// Commands of the controller's IK that were rate-limited joint by joint.
    rate_limited: u64,
    /// Real time: cycles the sim itself began late by more than a period.
    overruns: u64,
    /// Lockstep: the surface error of the map held at the grasp decision (or the end).
    map_surface: Option<SurfaceError>,
    /// Real time: when the newest state was published (monotonic ns).
    state_sent_ns: u64,
    /// Sequence of the newest frame sent (plans of later frames cannot be real).
    newest_frame_seq: u64,
}

impl Observed {
    /// Records the plans of frames up to `seq` (in lockstep, the frames whose plans the sim has
    /// waited for), so that what the result reports of them never depends on which later plans
    /// happened to arrive before the episode ended.
    fn release(&mut self, seq: u64) {
        let recorded = |s: u64| self.release_on_arrival || self.policy_frames.contains(&s);
        for v in &self.unreleased_views {
            if v.frame > seq || !recorded(v.frame) {
                continue;
            }
            if self.newest_recorded_plan.is_none_or(|r| v.frame > r) {
                self.newest_recorded_plan = Some(v.frame);
                self.exploration.record(v.box_entropy, v.chosen);
                self.planner_rejections = v.planner;
                self.integrator_rejections = v.integrator;
                self.unreachable.0 += v.unreachable as u64;
            }
        }
        self.unreleased_views.retain(|v| v.frame > seq);
        let released = || {
            self.unreleased_grasps
                .iter()
                .filter(|g| g.0 <= seq && recorded(g.0))
        };
        // A restarted grasper may send a frame's plan again; the counters are the last copy's,
        // as they were before arms were counted.
        if let Some(g) = released().max_by_key(|g| g.0) {
            self.grasper_rejections = g.1;
        }
        let mut newest = self.newest_recorded_grasp;
        for g in released() {
            if newest.is_none_or(|r| g.0 > r) {
                newest = Some(g.0);
                self.unreachable.1 += g.2 as u64;
            }
        }
        self.newest_recorded_grasp = newest;
        self.unreleased_grasps.retain(|g| g.0 > seq);
    }

    /// Whether a command of the controller may be used: well formed, of this episode, and
    /// answering a state already published (`state_seq` the newest). Malformed commands, those
    /// of a future episode and replies to future states are counted; those of an earlier
    /// episode or answering an earlier state are stale and dropped.
    fn admit_command(&mut self, c: &TwistCmd, episode: u32, state_seq: u64) -> bool {
        let verdict = if c.header.episode > episode {
            Err(RejectKind::WrongEpisode)
        } else if c.reply_to_seq > state_seq {
            Err(RejectKind::StaleSequence)
        } else {
            c.check()
        };
        match verdict {
            Err(kind) => {
                self.sim_rejections.reject(kind);
                false
            }
            Ok(()) => c.header.episode == episode,
        }
    }

    /// Whether a plan of frame `frame` of `plan_episode` may be recorded: its content checked
    /// (`check`), its episode this one (a future one counted), its frame one that was sent.
    fn admit_plan(
        &mut self,
        check: Result<(), RejectKind>,
        plan_episode: u32,
        frame: u64,
        episode: u32,
    ) -> bool {
        let verdict = if plan_episode > episode {
            Err(RejectKind::WrongEpisode)
        } else if frame > self.newest_frame_seq {
            Err(RejectKind::StaleSequence)
        } else {
            check
        };
        match verdict {
            Err(kind) => {
                self.sim_rejections.reject(kind);
                false
            }
            Ok(()) => plan_episode == episode,
        }
    }

    fn drain_plans(&mut self, ports: &Ports, episode: u32) -> Result<(), BoxError> {
        while let Some(v) = ports.views.receive()? {
            if self.admit_plan(v.check(), v.header.episode, v.map_frame_seq, episode) {
                self.newest_view_seq = self.newest_view_seq.max(v.map_frame_seq);
                self.unreleased_views.push(ViewRecord {
                    frame: v.map_frame_seq,
                    box_entropy: v.box_entropy,
                    chosen: v.chosen,
                    unreachable: v.unreachable,
                    planner: v.rejections,
                    integrator: v.map_rejections,
                });
            }
        }
        while let Some(g) = ports.grasps.receive()? {
            if self.admit_plan(g.check(), g.header.episode, g.map_frame_seq, episode) {
                self.newest_grasp_seq = self.newest_grasp_seq.max(g.map_frame_seq);
                self.unreleased_grasps
                    .push((g.map_frame_seq, g.rejections, g.unreachable));
            }
        }
        if self.release_on_arrival {
            self.release(POLICY_SEQ_ANY);
        }
        while let Some(g) = ports.grippers.receive()? {
            if g.header.episode > episode {
                self.sim_rejections.reject(RejectKind::WrongEpisode);
                continue;
            }
            if g.header.episode != episode {
                continue;
            }
            let open = g.action == GripperAction::Open as u32;
            if let Err(kind) = g.check() {
                self.sim_rejections.reject(kind);
            } else if open {
                self.gripper_opening = g.width.min(pcag_core::hand::MAX_OPENING);
            } else if self.closed_at != Some(g.header.world_time_ns) {
                // A close for the state of an earlier close is its copy: a restarted
                // controller repeating the reply its predecessor began.
                self.closed_at = Some(g.header.world_time_ns);
                self.close_request = Some(g.force);
            }
        }
        Ok(())
    }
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
        obs.drain_plans(ports, episode)?;
        record_policy_update(&obs, &mut timing_policy, latency);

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
                obs.drain_plans(ports, episode)?;
                record_policy_update(&obs, &mut timing_policy, latency);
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
            if now > next_wall {
                // The sim itself is late (the robot's side would not be): it does not catch up
                // with cycles back to back, which would leave the controller no time to answer
                // and count the sim's lateness as the controller's misses.
                obs.overruns += 1;
                next_wall = now;
            }
            sleep_until_mono_ns(next_wall);
            latency.record_since(CYCLE_LATE, next_wall);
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

/// How an episode ends: outcome, reason, and the world time and camera path at its end (or at
/// the grasp decision).
type End = (Outcome, OutcomeReason, u64, f64);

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
        // The integrator's window of states comes first: the frames sent again need it.
        ports.states.refresh();
        let from = restore.held_frame();
        if restore.answer(request.nonce, &r.restores, &ports.frames, episode, camera)? {
            eprintln!("sim: a restarted integrator resumes from frame {from} of episode {episode}");
        }
    }
    Ok(())
}

/// Records the policy update time once both plans of the timed policy frame have arrived.
fn record_policy_update(
    obs: &Observed,
    timing: &mut Option<(u64, u64)>,
    latency: &mut LatencyRecorder,
) {
    if let Some((seq, sent)) = *timing {
        if obs.newest_view_seq >= seq && obs.newest_grasp_seq >= seq {
            latency.record_since(POLICY_UPDATE, sent);
            *timing = None;
        }
    }
}

/// Publishes the robot's state now as state `seq`: the poses, the twist, the fingers' opening,
/// the released plans, the echoed controller memory and, on an arm, the joints. Returns when it
/// was sent (monotonic ns).
fn publish_state(
    ports: &Ports,
    world: &World,
    obs: &Observed,
    seq: u64,
    policy_seq: u64,
) -> Result<u64, BoxError> {
    let episode = world.episode;
    let opening = world.execution.opening().unwrap_or(obs.gripper_opening);
    let memory = obs.last_cmd.map(|c| c.memory).unwrap_or_default();
    let arm = &world.arm;
    let (cam, hand) = (
        Pose::from_isometry(&arm.camera_pose),
        Pose::from_isometry(&arm.hand_pose()),
    );
    let twist = [
        arm.linear.x,
        arm.linear.y,
        arm.linear.z,
        arm.angular.x,
        arm.angular.y,
        arm.angular.z,
    ];
    let t = world.time_ns;
    let joints = world
        .robot
        .as_ref()
        .map_or_else(JointState::default, |r| JointState {
            valid: 1,
            protective_stop: r.protective_stop() as u32,
            cycle: r.counters().cycles,
            q: *r.q(),
            dq: *r.dq(),
            ddq: *r.ddq(),
        });
    let sent = monotonic_ns();
    ports.states.send_with(|s| {
        s.header.episode = episode;
        s.header.seq = seq;
        s.joints = joints;
        s.header.world_time_ns = t;
        s.camera_pose = cam;
        s.hand_pose = hand;
        s.twist = twist;
        s.gripper_opening = opening;
        s.policy_seq = policy_seq;
        s.newest_frame_seq = obs.newest_frame_seq;
        s.controller_memory = memory;
        s.header.sent_mono_ns = sent;
    })?;
    Ok(sent)
}

fn publish_result(
    ports: &Ports,
    world: &World,
    obs: &Observed,
    end: End,
    frames: u64,
    steps: u64,
) -> Result<(), BoxError> {
    let last = obs.last_cmd.unwrap_or_default();
    let (views, prob, ctrl) = (last.views, last.best_grasp_probability, last.rejections);
    let mut sim_rejections = obs.sim_rejections;
    sim_rejections.clamps += world.arm.clamps;
    ports.results.send_with(|r| {
        world.write_result(
            r,
            end.0,
            end.1,
            views,
            prob,
            (end.2, end.3),
            (frames, steps),
            &sim_rejections,
            &ctrl,
        );
        r.integrator_rejections = obs.integrator_rejections;
        r.planner_rejections = obs.planner_rejections;
        r.grasper_rejections = obs.grasper_rejections;
        r.exploration = obs.exploration;
        r.grasp = world.execution.grasp;
        r.grasp.probability = last.planned_grasp.probability;
        r.planned_grasp = last.planned_grasp;
        r.approach_contact = world.execution.contact;
        r.execution_views = last.execution_views;
        r.robot = robot_counters(world, obs);
        r.map_surface = obs.map_surface.unwrap_or_default();
        r.header.sent_mono_ns = monotonic_ns();
    })?;
    Ok(())
}

/// The robot side's counters of the episode (zero for the free-flying camera).
fn robot_counters(world: &World, obs: &Observed) -> RobotCounters {
    let Some(robot) = &world.robot else {
        return RobotCounters::default();
    };
    let c = robot.counters();
    RobotCounters {
        arm: 1,
        protective_stops: c.protective_stops,
        recoveries: c.recoveries as u64,
        stopped_cycles: c.stopped_cycles,
        cycles: c.cycles,
        missed: c.missed,
        longest_miss_run: c.longest_miss_run as u64,
        refused_non_finite: c.refused_non_finite,
        refused_limits: c.refused_limits,
        position_limit_holds: c.position_limit_holds,
        rate_limited: obs.rate_limited,
        unreachable_views: obs.unreachable.0,
        unreachable_grasps: obs.unreachable.1,
        sim_overruns: obs.overruns,
    }
}

/// Writes a frame's header, size and intrinsics (everything but the depth). A frame carries
/// its capture time, no pose: the integrator takes that from the robot's states.
pub(crate) fn describe_frame(
    f: &mut DepthFrame,
    episode: u32,
    seq: u64,
    t: u64,
    cam: &crate::render::Camera,
) {
    f.header.episode = episode;
    f.header.seq = seq;
    f.header.world_time_ns = t;
    f.width = cam.width as u32;
    f.height = cam.height as u32;
    f.intrinsics = cam.intrinsics;
}

/// Publishes a malformed frame (fault injection), cycling through the kinds the integrator must
/// handle: all-NaN depth (accepted, every pixel skipped), a wrong size, non-finite intrinsics.
pub(crate) fn send_bad_frame(
    frames: &Outbox<DepthFrame>,
    episode: u32,
    seq: u64,
    t: u64,
    cam: &crate::render::Camera,
    index: u64,
) -> Result<(), BoxError> {
    frames.send_with(|f| {
        describe_frame(f, episode, seq, t, cam);
        match index % 3 {
            1 => f.depth[..cam.width * cam.height].fill(f32::NAN),
            2 => f.width = cam.width as u32 / 2,
            _ => f.intrinsics.fx = f64::NAN,
        }
        f.header.sent_mono_ns = monotonic_ns();
    })?;
    Ok(())
}
