//! What the sim has seen of the stages in an episode: plans (released or not), commands,
//! gripper requests, counters, the decision; and the admission of every command and plan.

use crate::ports::{BoxError, Ports};
use wire::*;

/// What the sim records of a view plan.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ViewRecord {
    pub(crate) frame: u64,
    pub(crate) box_entropy: f64,
    pub(crate) chosen: u32,
    pub(crate) unreachable: u32,
    pub(crate) planner: Rejections,
    pub(crate) integrator: Rejections,
}

/// What the sim tracks of the other stages during an episode.
#[derive(Default)]
pub(crate) struct Observed {
    pub(crate) newest_view_seq: u64,
    pub(crate) newest_grasp_seq: u64,
    /// When the newest view plan and grasp plan were published (monotonic ns): the policy
    /// update ends with the later of them, not when this loop got to them.
    pub(crate) newest_view_sent_ns: u64,
    pub(crate) newest_grasp_sent_ns: u64,
    pub(crate) last_cmd: Option<TwistCmd>,
    pub(crate) sim_rejections: Rejections,
    pub(crate) gripper_opening: f64,
    /// A gripper close command not yet applied: its force per finger, N.
    pub(crate) close_request: Option<f64>,
    /// World time of the state the newest close command answered.
    pub(crate) closed_at: Option<u64>,
    /// World time and camera path when the controller stopped exploring.
    pub(crate) decision: Option<(u64, f64)>,
    /// Real time: plans are recorded as they arrive (lockstep: once waited for).
    pub(crate) release_on_arrival: bool,
    /// Lockstep: the policy frames sent in this episode; only their plans are recorded (a map
    /// published on a restarted consumer's request can hold any frame).
    pub(crate) policy_frames: Vec<u64>,
    /// View plans received but not yet released.
    pub(crate) unreleased_views: Vec<ViewRecord>,
    /// Grasp plans received but not yet released: (frame, grasper's counters, unreachable
    /// grasps).
    pub(crate) unreleased_grasps: Vec<(u64, Rejections, u32)>,
    /// Unreachable view candidates and grasps in the released plans.
    pub(crate) unreachable: (u64, u64),
    pub(crate) integrator_rejections: Rejections,
    pub(crate) planner_rejections: Rejections,
    pub(crate) grasper_rejections: Rejections,
    pub(crate) exploration: Exploration,
    pub(crate) newest_recorded_plan: Option<u64>,
    pub(crate) newest_recorded_grasp: Option<u64>,
    /// An arm's first usable command was applied (its motion, and the miss count, started).
    pub(crate) robot_started: bool,
    /// Commands of the controller's IK that were rate-limited joint by joint.
    pub(crate) rate_limited: u64,
    /// Real time: cycles the sim itself began late by more than a period.
    pub(crate) overruns: u64,
    /// Lockstep: the surface error of the map held at the grasp decision (or the end).
    pub(crate) map_surface: Option<SurfaceError>,
    /// Real time: when the newest state was published (monotonic ns).
    pub(crate) state_sent_ns: u64,
    /// Sequence of the newest frame sent (plans of later frames cannot be real).
    pub(crate) newest_frame_seq: u64,
}

impl Observed {
    /// Records the plans of frames up to `seq` (in lockstep, the frames whose plans the sim has
    /// waited for), so that what the result reports of them never depends on which later plans
    /// happened to arrive before the episode ended.
    pub(crate) fn release(&mut self, seq: u64) {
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
    /// answering a state already published (`state_seq` the newest; which of those it answers
    /// is the caller's to judge). Malformed commands, those of a future episode and replies to
    /// future states are counted; those of an earlier episode are stale and dropped uncounted
    /// (they may still arrive after a reset).
    pub(crate) fn admit_command(&mut self, c: &TwistCmd, episode: u32, state_seq: u64) -> bool {
        if c.header.episode < episode {
            return false;
        }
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
            Ok(()) => true,
        }
    }

    /// Whether a plan of frame `frame` of `plan_episode` may be recorded: its content checked
    /// (`check`), its episode this one (a future one counted, an earlier one dropped
    /// uncounted), its frame one that was sent.
    pub(crate) fn admit_plan(
        &mut self,
        check: Result<(), RejectKind>,
        plan_episode: u32,
        frame: u64,
        episode: u32,
    ) -> bool {
        if plan_episode < episode {
            return false;
        }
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
            Ok(()) => true,
        }
    }

    /// Takes the plans that arrived, admitting or rejecting each (counted); `admitted` gets
    /// the publication stamp of each plan admitted.
    pub(crate) fn drain_plans(
        &mut self,
        ports: &Ports,
        episode: u32,
        mut admitted: impl FnMut(u64),
    ) -> Result<(), BoxError> {
        while let Some(v) = ports.views.receive()? {
            if self.admit_plan(v.check(), v.header.episode, v.map_frame_seq, episode) {
                admitted(v.header.sent_mono_ns);
                if v.map_frame_seq >= self.newest_view_seq {
                    self.newest_view_sent_ns = v.header.sent_mono_ns;
                }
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
                admitted(g.header.sent_mono_ns);
                if g.map_frame_seq >= self.newest_grasp_seq {
                    self.newest_grasp_sent_ns = g.header.sent_mono_ns;
                }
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
