//! The controller process.
//!
//! - **Lockstep**: woken by each RobotState, it answers every state with one TwistCmd whose
//!   `reply_to_seq` is the state's sequence.
//! - **Real time**: it runs on its own periodic timer at the control rate (absolute sleeps,
//!   1 ns timer slack) and commands from the newest RobotState; when no state has arrived for
//!   [`STATE_TIMEOUT_PERIODS`] periods it commands zero twist.
//!
//! At each episode start it opens the gripper fully; a grasp execution's close command goes out
//! just before the twist of the same step.
//!
//! Every command carries the controller's memory of the episode (`wire::ControllerMemory`),
//! which the sim echoes in the next RobotState. A restarted controller takes up the episode
//! from the first state it gets: it restores the memory, and in lockstep it answers a state
//! that releases new plans only once those plans (from their streams' history) are here. So a
//! killed controller leaves a lockstep episode's result unchanged.

use crate::episode::{Command, Controller};
use crate::joint_drive::JointDrive;
use crate::logger::{TickLogger, TickRecord};
use config::Mode;
use runtime::clock::{monotonic_ns, set_minimal_timer_slack, sleep_until_mono_ns};
use runtime::ipc::{wait_any, waitset, Inbox, Ipc, Outbox, Wake, MAX_WAIT};
use runtime::signals;
use runtime::stage::{Heartbeat, StageContext};
use std::time::Duration;
use wire::services::*;
use wire::*;

/// Real time: control periods without a new RobotState after which the command is zero.
pub const STATE_TIMEOUT_PERIODS: u64 = 10;

struct Ports {
    episodes: Inbox<EpisodeStart>,
    states: Inbox<RobotState>,
    views: Inbox<ViewPlan>,
    grasps: Inbox<GraspPlan>,
    twists: Outbox<TwistCmd>,
    grippers: Outbox<GripperCmd>,
}

type BoxError = Box<dyn std::error::Error>;

/// How a restarted controller takes up the episode its predecessor was in: from the memory
/// the sim echoes in each RobotState (see `wire::ControllerMemory`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TakeUp {
    /// Not restarted, or taken up: every state is answered.
    Done,
    /// Restarted: the first state of the episode decides (its memory, or none at the start).
    Pending,
}

/// Opens the gripper fully for `episode` (each episode starts open).
fn open_gripper(ports: &Ports, episode: u32, max_opening: f64) -> Result<(), BoxError> {
    ports.grippers.send_with(|g| {
        g.header.episode = episode;
        g.action = GripperAction::Open as u32;
        g.width = max_opening;
        g.header.sent_mono_ns = monotonic_ns();
    })?;
    Ok(())
}

/// Whether `state` can be answered now, resuming from its memory first if the controller was
/// restarted.
fn take_up(
    take_up: &mut TakeUp,
    controller: &mut Controller,
    state: &RobotState,
    ports: &Ports,
    max_opening: f64,
) -> Result<bool, BoxError> {
    if *take_up == TakeUp::Done {
        return Ok(true);
    }
    if state.header.episode != controller.episode() {
        // Its episode start has not arrived yet.
        return Ok(false);
    }
    let memory = &state.controller_memory;
    if memory.valid == 0 {
        // The episode has just started: nothing to take up, but the gripper opens as usual.
        open_gripper(ports, controller.episode(), max_opening)?;
    } else {
        controller.resume(memory);
    }
    *take_up = TakeUp::Done;
    Ok(true)
}

/// Lockstep: the state to answer, of one put aside (waiting for its plans) and the newest
/// queued. Only the newest state the sim sent is unanswered. An older one in the queue was
/// answered by a predecessor: a restarted controller's subscription can get it as history, when
/// the sim's next state connects it. Answering that one would count its older
/// `newest_frame_seq` against plans that are already here.
fn state_to_answer(deferred: Option<RobotState>, newest: Option<RobotState>) -> Option<RobotState> {
    let key = |s: &RobotState| (s.header.episode, s.header.seq);
    match (deferred, newest) {
        (Some(d), Some(n)) if key(&n) < key(&d) => Some(d),
        (d, n) => n.or(d),
    }
}

/// Takes a new episode, if one started, and every plan that arrived. Plans wait in their queues
/// until an episode is known (a restarted controller can get them before its episode start).
fn take_inputs(
    ports: &Ports,
    controller: &mut Controller,
    max_opening: f64,
    take_up: TakeUp,
) -> Result<(), BoxError> {
    if let Some(start) = ports.episodes.receive_newest()? {
        if start.header.episode != controller.episode() {
            controller.start_episode(&start);
            // A restarted controller opens only if the episode turns out to have just begun.
            if take_up == TakeUp::Done {
                open_gripper(ports, start.header.episode, max_opening)?;
            }
        }
    }
    if controller.episode() == 0 {
        return Ok(());
    }
    while let Some(v) = ports.views.receive()? {
        controller.offer_view(&v);
    }
    while let Some(g) = ports.grasps.receive()? {
        controller.offer_grasp(&g);
    }
    Ok(())
}

/// World time from the capture of the followed plan's frame to `state`, ns.
fn plan_age(controller: &Controller, state: &RobotState) -> Option<u64> {
    controller
        .plan_frame_time_ns()
        .map(|t| state.header.world_time_ns.saturating_sub(t))
}

fn send_command(
    ports: &Ports,
    controller: &Controller,
    drive: &mut Option<JointDrive>,
    state: &RobotState,
    cmd: &Command,
    seq: u64,
    inject_every: u32,
) -> Result<Option<u64>, BoxError> {
    let rejections = controller.rejections;
    let ik_start = monotonic_ns();
    let joints = drive
        .as_mut()
        .map(|d| d.command(state, cmd.linear, cmd.angular));
    let ik_ns = joints.map(|_| monotonic_ns().saturating_sub(ik_start));
    let joints = joints.unwrap_or_default();
    if let Some(force) = cmd.close_force {
        ports.grippers.send_with(|g| {
            g.header.episode = state.header.episode;
            g.header.world_time_ns = state.header.world_time_ns;
            g.action = GripperAction::Close as u32;
            g.force = force;
            g.header.sent_mono_ns = monotonic_ns();
        })?;
    }
    ports.twists.send_with(|t| {
        t.header.episode = state.header.episode;
        t.header.seq = seq;
        t.header.world_time_ns = state.header.world_time_ns;
        t.reply_to_seq = state.header.seq;
        t.linear = cmd.linear;
        t.angular = cmd.angular;
        t.phase = cmd.phase as u32;
        t.views = cmd.views;
        t.execution_views = cmd.execution_views;
        t.planned_grasp = cmd.planned_grasp;
        t.best_grasp_probability = cmd.best_grasp_probability;
        t.rejections = rejections;
        t.memory = controller.memory();
        t.joints = joints;
        t.header.sent_mono_ns = monotonic_ns();
    })?;
    let every = u64::from(inject_every);
    if every > 0 && seq.is_multiple_of(every) {
        send_malformed(ports, state, seq, seq / every)?;
    }
    Ok(ik_ns)
}

/// Fault injection: a malformed command after the good one, of kind `index` in turn: NaN
/// velocities (with a gripper close of NaN force), a reply to a state not published yet, a
/// command of a future episode.
fn send_malformed(ports: &Ports, state: &RobotState, seq: u64, index: u64) -> Result<(), BoxError> {
    let kind = index % 3;
    ports.twists.send_with(|t| {
        t.header.episode = state.header.episode;
        t.header.seq = seq;
        t.header.world_time_ns = state.header.world_time_ns;
        t.reply_to_seq = state.header.seq;
        match kind {
            0 => t.linear = [f64::NAN; 3],
            1 => t.reply_to_seq = state.header.seq + 1_000_000,
            _ => t.header.episode = state.header.episode + 1_000,
        }
        t.header.sent_mono_ns = monotonic_ns();
    })?;
    if kind == 0 {
        ports.grippers.send_with(|g| {
            g.header.episode = state.header.episode;
            g.header.world_time_ns = state.header.world_time_ns;
            g.action = GripperAction::Close as u32;
            g.force = f64::NAN;
            g.header.sent_mono_ns = monotonic_ns();
        })?;
    }
    Ok(())
}

/// Runs the controller until SIGINT/SIGTERM.
pub fn run(ctx: &StageContext) -> Result<(), BoxError> {
    let cfg = &ctx.config;
    let ipc = Ipc::open(&ctx.prefix, "controller")?;
    let ports = Ports {
        episodes: ipc.inbox(&EPISODE_START)?,
        states: ipc.inbox(&ROBOT_STATE)?,
        views: ipc.inbox(&VIEW_PLAN)?,
        grasps: ipc.inbox(&GRASP_PLAN)?,
        twists: ipc.outbox(&TWIST_CMD)?,
        grippers: ipc.outbox(&GRIPPER_CMD)?,
    };
    let mut heartbeat = Heartbeat::new(&ipc, Stage::Controller)?
        .with_bad_status_every(cfg.supervisor.inject_bad_status_every);
    let mut log = TickLogger::start(cfg.control_period_ns())?;
    let mut controller = Controller::new(cfg);
    let mut drive = JointDrive::from_config(cfg);
    runtime::realtime::apply("controller", &(&cfg.controller).into());
    let max_opening = cfg.grasper.max_opening_m;
    let mut seq = 0u64;
    let inject_every = cfg.controller.inject_bad_command_every;
    let mut last_reply: Option<((u32, u64), Command)> = None;
    let mut resume = if ctx.restart > 0 {
        TakeUp::Pending
    } else {
        TakeUp::Done
    };
    heartbeat.send(&ipc)?;

    match cfg.clock.mode {
        Mode::Lockstep => {
            let ws = waitset()?;
            let _g = [
                ws.attach_notification(ports.episodes.listener())?,
                ws.attach_notification(ports.states.listener())?,
                ws.attach_notification(ports.views.listener())?,
                ws.attach_notification(ports.grasps.listener())?,
            ];
            let listeners = [
                ports.episodes.listener(),
                ports.states.listener(),
                ports.views.listener(),
                ports.grasps.listener(),
            ];
            let mut deferred: Option<RobotState> = None;
            loop {
                if wait_any(&ws, &listeners, MAX_WAIT) == Wake::Terminate {
                    break;
                }
                take_inputs(&ports, &mut controller, max_opening, resume)?;
                loop {
                    let newest = ports.states.receive_newest()?.map(|s| *s);
                    let Some(state) = state_to_answer(deferred.take(), newest) else {
                        break;
                    };
                    let key = (state.header.episode, state.header.seq);
                    if last_reply.is_some_and(|(answered, _)| key < answered) {
                        // Older than one answered already: the sim has moved on.
                        continue;
                    }
                    let start = monotonic_ns();
                    let state_latency_ns = Some(start.saturating_sub(state.header.sent_mono_ns));
                    if state.header.episode > controller.episode() {
                        take_inputs(&ports, &mut controller, max_opening, resume)?;
                    }
                    // Plans published before this state are in the queues now.
                    take_inputs(&ports, &mut controller, max_opening, resume)?;
                    // A state that releases plans waits until they are here, as they were for
                    // a predecessor (a restarted controller's history may still be on its way).
                    if !take_up(&mut resume, &mut controller, &state, &ports, max_opening)?
                        || controller.awaits_released_plans(&state)
                    {
                        deferred = Some(state);
                        break;
                    }
                    // A state the sim re-sent (our reply was late) gets the same reply again:
                    // updating twice would change the controller's state and counters.
                    let cmd = match last_reply {
                        Some((answered, cmd))
                            if answered == (state.header.episode, state.header.seq) =>
                        {
                            cmd
                        }
                        _ => controller.update(&state),
                    };
                    last_reply = Some(((state.header.episode, state.header.seq), cmd));
                    seq += 1;
                    let ik_ns = send_command(
                        &ports,
                        &controller,
                        &mut drive,
                        &state,
                        &cmd,
                        seq,
                        inject_every,
                    )?;
                    log.log(TickRecord {
                        wake_late_ns: None,
                        tick_ns: monotonic_ns().saturating_sub(start),
                        state_latency_ns,
                        ik_ns,
                        plan_age_ns: plan_age(&controller, &state),
                    });
                }
                if heartbeat.tick(&ipc)? {
                    ports.grippers.refresh();
                }
            }
        }
        Mode::Realtime => {
            set_minimal_timer_slack();
            let period = cfg.control_period_ns();
            let mut deadline = monotonic_ns() + period;
            let mut newest: Option<RobotState> = None;
            let mut last_state_tick = 0u64;
            let mut tick = 0u64;
            // An arm's robot side expects the answer to each state within its cycle, as
            // libfranka's: the controller wakes on the state; the period is only the timeout
            // after which it runs anyway (the deadman). The free-flying camera follows the timer.
            let state_driven = drive.is_some();
            let mut answered: Option<(u32, u64)> = None;
            while !signals::termination_requested() {
                let wake_late_ns = if state_driven {
                    let now = monotonic_ns();
                    ports
                        .states
                        .wait(Duration::from_nanos(deadline.saturating_sub(now)));
                    None
                } else {
                    sleep_until_mono_ns(deadline);
                    Some(monotonic_ns().saturating_sub(deadline))
                };
                let woke = monotonic_ns();
                if state_driven {
                    deadline = woke + period;
                } else {
                    deadline += period;
                }
                tick += 1;
                take_inputs(&ports, &mut controller, max_opening, resume)?;
                let mut state_latency_ns = None;
                if let Some(s) = ports.states.receive_newest()? {
                    state_latency_ns = Some(monotonic_ns().saturating_sub(s.header.sent_mono_ns));
                    newest = Some(*s);
                    last_state_tick = tick;
                }
                let stale = tick - last_state_tick > STATE_TIMEOUT_PERIODS;
                // Driven by the robot, a state is answered once (again only when stale).
                let to_answer = newest.filter(|s| {
                    !state_driven || stale || answered != Some((s.header.episode, s.header.seq))
                });
                let ready = match &to_answer {
                    Some(state) => {
                        answered = Some((state.header.episode, state.header.seq));
                        take_up(&mut resume, &mut controller, state, &ports, max_opening)?
                    }
                    None => false,
                };
                let mut ik_ns = None;
                let mut plan_age_ns = None;
                if let (Some(state), true) = (to_answer, ready) {
                    let mut cmd = controller.update(&state);
                    if stale {
                        cmd.linear = [0.0; 3];
                        cmd.angular = [0.0; 3];
                    }
                    seq += 1;
                    ik_ns = send_command(
                        &ports,
                        &controller,
                        &mut drive,
                        &state,
                        &cmd,
                        seq,
                        inject_every,
                    )?;
                    plan_age_ns = plan_age(&controller, &state);
                }
                log.log(TickRecord {
                    wake_late_ns,
                    tick_ns: monotonic_ns().saturating_sub(woke),
                    state_latency_ns,
                    ik_ns,
                    plan_age_ns,
                });
                if heartbeat.tick(&ipc)? {
                    ports.grippers.refresh();
                }
            }
        }
    }
    let dropped = log.dropped();
    if dropped > 0 {
        eprintln!("controller: the logger channel was full; {dropped} tick records dropped");
    }
    if let Some(latency) = log.finish() {
        ctx.write_histograms(&latency);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(episode: u32, seq: u64) -> RobotState {
        let mut s = RobotState::default();
        s.header.episode = episode;
        s.header.seq = seq;
        s
    }

    #[test]
    fn the_newest_state_is_answered_and_an_older_one_is_skipped() {
        let key = |s: Option<RobotState>| s.map(|s| (s.header.episode, s.header.seq));
        // A restarted controller's history state and the sim's next one: the next.
        assert_eq!(
            key(state_to_answer(None, Some(state(3, 41)))),
            Some((3, 41))
        );
        // A state put aside comes back when nothing newer is queued, or its copy re-sent.
        assert_eq!(
            key(state_to_answer(Some(state(3, 41)), None)),
            Some((3, 41))
        );
        assert_eq!(
            key(state_to_answer(Some(state(3, 41)), Some(state(3, 41)))),
            Some((3, 41))
        );
        // A newer state (or a new episode's) supersedes the one put aside; an older never does.
        assert_eq!(
            key(state_to_answer(Some(state(3, 41)), Some(state(3, 42)))),
            Some((3, 42))
        );
        assert_eq!(
            key(state_to_answer(Some(state(3, 41)), Some(state(4, 1)))),
            Some((4, 1))
        );
        assert_eq!(
            key(state_to_answer(Some(state(3, 41)), Some(state(3, 40)))),
            Some((3, 41))
        );
        assert_eq!(key(state_to_answer(None, None)), None);
    }
}
