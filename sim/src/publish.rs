//! What the sim publishes: depth frames (with the injected malformed ones), robot states and
//! the episode's result.

use crate::observed::Observed;
use crate::ports::{BoxError, Ports};
use crate::restore::RestoreSource;
use crate::world::World;
use config::Config;
use runtime::clock::monotonic_ns;
use runtime::ipc::Outbox;
use wire::time::PolicyClock;
use wire::*;

/// How an episode ends: outcome, reason, and the world time and camera path at its end (or at
/// the grasp decision).
pub(crate) type End = (Outcome, OutcomeReason, u64, f64);

/// An episode's frames as the sim sends them: sequence numbers, which are policy frames, the
/// injected malformed ones.
pub(crate) struct Frames {
    pub(crate) episode: u32,
    /// Sequence of the newest frame sent.
    pub(crate) next_seq: u64,
    /// Good frames sent.
    pub(crate) good: u64,
    pub(crate) policy_clock: PolicyClock,
    /// Frames sent since the loop last looked: (sequence, world time), policy frames apart.
    pub(crate) new_policy_frames: Vec<(u64, u64)>,
    pub(crate) new_other_frames: Vec<(u64, u64)>,
}

impl Frames {
    pub(crate) fn new(episode: u32, policy_clock: PolicyClock) -> Self {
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
    pub(crate) fn sent(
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

/// Publishes the robot's state now as state `seq`: the poses, the twist, the fingers' opening,
/// the released plans, the echoed controller memory and, on an arm, the joints. Returns when it
/// was sent (monotonic ns).
pub(crate) fn publish_state(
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

pub(crate) fn publish_result(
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
pub(crate) fn robot_counters(world: &World, obs: &Observed) -> RobotCounters {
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
