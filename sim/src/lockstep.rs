//! The lockstep protocol of one episode, as a state machine without processes.
//!
//! The sim drives it; everything here is plain data and times passed in, so every rule is
//! unit-tested below.
//!
//! - **Policy frames.** At every policy frame the sim records it ([`Lockstep::frame_sent`]);
//!   from `budget` of world time after it, the sim may not step until the view plan and the
//!   grasp plan of exactly that frame (or a later one) have arrived
//!   ([`Lockstep::before_step`]). Then the frame is *released*: the controller may use plans up
//!   to it.
//! - **Replies.** Every robot state waits for the controller's reply to it
//!   ([`Lockstep::await_reply`]); a state is re-sent once per liveness period without reply.
//! - **Never a skip.** A wait that lasts longer than the liveness period is a *stall*: it is
//!   counted and reported (the supervisor restarts a stage that stopped beating), and the wait
//!   goes on. Only after the stall limit without progress does the episode end, with reason
//!   `stage_timeout` — a hang is never the outcome, and neither is a step taken without the
//!   plans.
//! - **Frames for a restarted integrator.** The frames sent after the last released policy
//!   frame are kept ([`FrameLog`]); the map of that frame is what the integrator had, so a
//!   restarted integrator resumes from that map and these frames, bit for bit.

/// Times of the protocol, wall clock (ns) but for `budget_ns`, which is world time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// World time after a policy frame at which its plans are due.
    pub budget_ns: u64,
    /// Wall time after which a wait counts as a stall and a state is re-sent.
    pub liveness_ns: u64,
    /// Wall time without progress after which the episode ends.
    pub stall_limit_ns: u64,
}

/// The newest frames whose plans have arrived.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlansSeen {
    /// Newest map frame of a view plan.
    pub view: u64,
    /// Newest map frame of a grasp plan.
    pub grasp: u64,
}

/// Which plans a wait lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Missing {
    /// The view plan (planner, or the integrator before it).
    pub view: bool,
    /// The grasp plan (grasper, or the integrator before it).
    pub grasp: bool,
}

/// What the sim does before a control step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gate {
    /// Step; `release` is the policy frame released now, if any.
    Step {
        /// Policy frame released by this call.
        release: Option<u64>,
    },
    /// Keep waiting for the plans of `frame`.
    Wait {
        /// The policy frame waited for.
        frame: u64,
        /// What is missing.
        missing: Missing,
    },
    /// As [`Gate::Wait`], and the wait just entered a new liveness period: count a stall.
    Stall {
        /// The policy frame waited for.
        frame: u64,
        /// What is missing.
        missing: Missing,
    },
    /// No progress within the stall limit: end the episode.
    GiveUp {
        /// The policy frame waited for.
        frame: u64,
        /// What is missing.
        missing: Missing,
    },
}

/// What the sim does while waiting for the controller's reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplyGate {
    /// The reply is here: step.
    Got,
    /// Keep waiting.
    Wait,
    /// A liveness period passed: count a stall and re-send the state.
    Resend,
    /// No reply within the stall limit: end the episode.
    GiveUp,
}

/// A wait that never skips: one stall per liveness period, give up at the stall limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Patience {
    since_ns: u64,
    stalls: u64,
}

enum Verdict {
    Wait,
    Stall,
    GiveUp,
}

impl Patience {
    fn start(now_ns: u64) -> Self {
        Self {
            since_ns: now_ns,
            stalls: 0,
        }
    }

    fn check(&mut self, now_ns: u64, timing: &Timing) -> Verdict {
        let waited = now_ns.saturating_sub(self.since_ns);
        if waited > timing.stall_limit_ns {
            return Verdict::GiveUp;
        }
        let periods = waited / timing.liveness_ns.max(1);
        if periods > self.stalls {
            self.stalls = periods;
            return Verdict::Stall;
        }
        Verdict::Wait
    }
}

/// The lockstep protocol state of one episode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lockstep {
    timing: Timing,
    /// The policy frame whose plans are awaited, and the world time they are due.
    pending: Option<(u64, u64)>,
    released: u64,
    plan_wait: Option<Patience>,
    reply_wait: Option<(u64, Patience)>,
    stalls: u64,
}

impl Lockstep {
    /// A new episode's protocol.
    pub fn new(timing: Timing) -> Self {
        Self {
            timing,
            pending: None,
            released: 0,
            plan_wait: None,
            reply_wait: None,
            stalls: 0,
        }
    }

    /// The newest released policy frame (0 before the first).
    pub fn released(&self) -> u64 {
        self.released
    }

    /// Stalls counted so far (waits that outlasted a liveness period, once per period).
    pub fn stalls(&self) -> u64 {
        self.stalls
    }

    /// Records a sent frame at world time `t_ns`; a policy frame's plans become due at
    /// `t + budget`. A policy frame cannot be sent while an earlier one is unreleased (the
    /// budget is shorter than a policy period, and the sim steps no further without them).
    pub fn frame_sent(&mut self, seq: u64, t_ns: u64, policy: bool) {
        if policy {
            debug_assert!(self.pending.is_none(), "a policy frame was never released");
            self.pending = Some((seq, t_ns + self.timing.budget_ns));
        }
    }

    /// Whether the sim may step at world time `t_ns`, given the plans seen, at wall time
    /// `now_ns`.
    pub fn before_step(&mut self, t_ns: u64, seen: PlansSeen, now_ns: u64) -> Gate {
        let Some((frame, due)) = self.pending else {
            return Gate::Step { release: None };
        };
        if t_ns < due {
            return Gate::Step { release: None };
        }
        let missing = Missing {
            view: seen.view < frame,
            grasp: seen.grasp < frame,
        };
        if !missing.view && !missing.grasp {
            self.pending = None;
            self.plan_wait = None;
            self.released = frame;
            return Gate::Step {
                release: Some(frame),
            };
        }
        let patience = self.plan_wait.get_or_insert(Patience::start(now_ns));
        match patience.check(now_ns, &self.timing) {
            Verdict::Wait => Gate::Wait { frame, missing },
            Verdict::Stall => {
                self.stalls += 1;
                Gate::Stall { frame, missing }
            }
            Verdict::GiveUp => Gate::GiveUp { frame, missing },
        }
    }

    /// Records that robot state `state_seq` was sent at wall time `now_ns`.
    pub fn state_sent(&mut self, state_seq: u64, now_ns: u64) {
        self.reply_wait = Some((state_seq, Patience::start(now_ns)));
    }

    /// Whether the reply to the last state sent is here (`replied` is the newest state the
    /// controller answered), at wall time `now_ns`.
    pub fn await_reply(&mut self, replied: u64, now_ns: u64) -> ReplyGate {
        let Some((state, patience)) = self.reply_wait.as_mut() else {
            return ReplyGate::Got;
        };
        if replied >= *state {
            self.reply_wait = None;
            return ReplyGate::Got;
        }
        match patience.check(now_ns, &self.timing) {
            Verdict::Wait => ReplyGate::Wait,
            Verdict::Stall => {
                self.stalls += 1;
                ReplyGate::Resend
            }
            Verdict::GiveUp => ReplyGate::GiveUp,
        }
    }
}

/// A frame as the sim sent it, to send again to a restarted integrator.
#[derive(Debug, Clone, PartialEq)]
pub enum LoggedFrame {
    /// A rendered frame.
    Rendered {
        /// Frame sequence.
        seq: u64,
        /// World time, ns.
        t_ns: u64,
        /// Depth, row-major, metres.
        depth: Vec<f32>,
    },
    /// An injected malformed frame of kind `index` (see the sim's fault injection).
    Malformed {
        /// Frame sequence.
        seq: u64,
        /// World time, ns.
        t_ns: u64,
        /// Which fault.
        index: u64,
    },
}

impl LoggedFrame {
    /// The frame's sequence.
    pub fn seq(&self) -> u64 {
        match self {
            Self::Rendered { seq, .. } | Self::Malformed { seq, .. } => *seq,
        }
    }
}

/// The frames sent after the newest released policy frame (all of the episode before the
/// first release). Depth buffers are reused, so the log allocates only while it grows.
#[derive(Debug, Default)]
pub struct FrameLog {
    frames: Vec<LoggedFrame>,
    spare: Vec<Vec<f32>>,
}

impl FrameLog {
    /// An empty log.
    pub fn new() -> Self {
        Self::default()
    }

    /// Empties the log (a new episode).
    pub fn clear(&mut self) {
        self.forget_through(u64::MAX);
    }

    /// Logs a rendered frame.
    pub fn rendered(&mut self, seq: u64, t_ns: u64, depth: &[f32]) {
        let mut buf = self.spare.pop().unwrap_or_default();
        buf.clear();
        buf.extend_from_slice(depth);
        self.frames.push(LoggedFrame::Rendered {
            seq,
            t_ns,
            depth: buf,
        });
    }

    /// Logs an injected malformed frame.
    pub fn malformed(&mut self, seq: u64, t_ns: u64, index: u64) {
        self.frames
            .push(LoggedFrame::Malformed { seq, t_ns, index });
    }

    /// Drops the frames up to and including `seq` (they are in the released map).
    pub fn forget_through(&mut self, seq: u64) {
        let spare = &mut self.spare;
        self.frames.retain_mut(|f| {
            if f.seq() > seq {
                return true;
            }
            if let LoggedFrame::Rendered { depth, .. } = f {
                spare.push(core::mem::take(depth));
            }
            false
        });
    }

    /// The logged frames after `seq`, oldest first.
    pub fn after(&self, seq: u64) -> impl Iterator<Item = &LoggedFrame> {
        self.frames.iter().filter(move |f| f.seq() > seq)
    }

    /// True if nothing is logged.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn timing() -> Timing {
        Timing {
            budget_ns: 40 * MS,
            liveness_ns: 2_000 * MS,
            stall_limit_ns: 20_000 * MS,
        }
    }

    fn seen(view: u64, grasp: u64) -> PlansSeen {
        PlansSeen { view, grasp }
    }

    #[test]
    fn steps_freely_until_the_budget_of_a_policy_frame_is_spent() {
        let mut l = Lockstep::new(timing());
        assert_eq!(
            l.before_step(0, seen(0, 0), 0),
            Gate::Step { release: None }
        );
        l.frame_sent(1, 0, true);
        assert_eq!(
            l.before_step(39 * MS, seen(0, 0), 0),
            Gate::Step { release: None }
        );
        assert!(matches!(
            l.before_step(40 * MS, seen(0, 0), 0),
            Gate::Wait { frame: 1, .. }
        ));
    }

    #[test]
    fn releases_only_when_both_plans_of_the_frame_are_here() {
        let mut l = Lockstep::new(timing());
        l.frame_sent(7, 0, true);
        let t = 50 * MS;
        assert_eq!(
            l.before_step(t, seen(7, 6), 1),
            Gate::Wait {
                frame: 7,
                missing: Missing {
                    view: false,
                    grasp: true
                }
            }
        );
        assert_eq!(
            l.before_step(t, seen(7, 7), 2),
            Gate::Step { release: Some(7) }
        );
        assert_eq!(l.released(), 7);
        // Released once: the next steps go on freely.
        assert_eq!(
            l.before_step(t, seen(7, 7), 3),
            Gate::Step { release: None }
        );
    }

    #[test]
    fn a_slow_stage_is_waited_for_and_counted_never_skipped() {
        let mut l = Lockstep::new(timing());
        l.frame_sent(3, 0, true);
        let t = 100 * MS;
        let mut stalls = 0;
        // 19.9 s of wall time without the grasp plan: a stall per 2 s, never a step.
        for ms in (0..19_900).step_by(50) {
            match l.before_step(t, seen(3, 0), ms * MS) {
                Gate::Wait { .. } => {}
                Gate::Stall { missing, .. } => {
                    assert!(missing.grasp && !missing.view);
                    stalls += 1;
                }
                other => panic!("at {ms} ms: {other:?}"),
            }
        }
        assert_eq!(stalls, 9);
        assert_eq!(l.stalls(), 9);
        // Then the plan arrives: released, and the count stays.
        assert_eq!(
            l.before_step(t, seen(3, 3), 19_950 * MS),
            Gate::Step { release: Some(3) }
        );
        assert_eq!(l.stalls(), 9);
    }

    #[test]
    fn gives_up_only_after_the_stall_limit() {
        let mut l = Lockstep::new(timing());
        l.frame_sent(1, 0, true);
        let t = 40 * MS;
        assert!(matches!(l.before_step(t, seen(0, 0), 0), Gate::Wait { .. }));
        assert!(!matches!(
            l.before_step(t, seen(0, 0), 20_000 * MS),
            Gate::GiveUp { .. }
        ));
        assert!(matches!(
            l.before_step(t, seen(0, 0), 20_001 * MS),
            Gate::GiveUp { frame: 1, .. }
        ));
    }

    #[test]
    fn a_later_plan_satisfies_an_earlier_frame() {
        let mut l = Lockstep::new(timing());
        l.frame_sent(4, 0, true);
        assert_eq!(
            l.before_step(40 * MS, seen(5, 4), 0),
            Gate::Step { release: Some(4) }
        );
    }

    #[test]
    fn a_new_wait_starts_its_own_liveness_period() {
        let mut l = Lockstep::new(timing());
        l.frame_sent(1, 0, true);
        assert!(matches!(
            l.before_step(40 * MS, seen(0, 0), 0),
            Gate::Wait { .. }
        ));
        assert!(matches!(
            l.before_step(40 * MS, seen(0, 0), 2_500 * MS),
            Gate::Stall { .. }
        ));
        assert_eq!(
            l.before_step(40 * MS, seen(1, 1), 2_600 * MS),
            Gate::Step { release: Some(1) }
        );
        l.frame_sent(2, 200 * MS, true);
        // 1.9 s into the second wait is no stall, although the first began 4.5 s ago.
        assert!(matches!(
            l.before_step(240 * MS, seen(1, 1), 2_600 * MS),
            Gate::Wait { .. }
        ));
        assert!(matches!(
            l.before_step(240 * MS, seen(1, 1), 4_500 * MS),
            Gate::Wait { .. }
        ));
    }

    #[test]
    fn a_reply_is_waited_for_and_the_state_resent_once_per_liveness_period() {
        let mut l = Lockstep::new(timing());
        l.state_sent(10, 0);
        assert_eq!(l.await_reply(9, 1_000 * MS), ReplyGate::Wait);
        assert_eq!(l.await_reply(9, 2_001 * MS), ReplyGate::Resend);
        assert_eq!(l.await_reply(9, 2_500 * MS), ReplyGate::Wait);
        assert_eq!(l.await_reply(9, 4_001 * MS), ReplyGate::Resend);
        assert_eq!(l.await_reply(10, 4_100 * MS), ReplyGate::Got);
        assert_eq!(l.stalls(), 2);
        l.state_sent(11, 5_000 * MS);
        assert_eq!(l.await_reply(10, 25_001 * MS), ReplyGate::GiveUp);
    }

    #[test]
    fn the_frame_log_keeps_what_follows_the_released_frame() {
        let mut log = FrameLog::new();
        log.rendered(1, 0, &[1.0, 2.0]);
        log.rendered(2, 33, &[3.0, 4.0]);
        log.malformed(3, 33, 1);
        log.rendered(4, 66, &[5.0, 6.0]);
        log.forget_through(2);
        let seqs: Vec<u64> = log.after(0).map(LoggedFrame::seq).collect();
        assert_eq!(seqs, [3, 4]);
        assert_eq!(log.after(3).count(), 1);
        // A freed buffer is reused for the next frame.
        log.rendered(5, 99, &[7.0, 8.0]);
        assert_eq!(log.spare.len(), 1);
        let LoggedFrame::Rendered { depth, .. } = log.after(4).next().unwrap() else {
            panic!("frame 5 is a rendered frame");
        };
        assert_eq!(depth, &[7.0, 8.0]);
        log.clear();
        assert!(log.is_empty());
    }
}
