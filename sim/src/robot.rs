//! The robot side of the cycle contract, as the sim plays it for the Panda (the README's
//! "Robot contract"; libfranka's rules).
//!
//! Every cycle the robot takes the joint-velocity command for that cycle, or notes that none
//! came in time. A usable command is applied. A command is rejected (and counted by why) when it
//! is not finite or would jump past a limit: speed, acceleration from the last applied command,
//! or jerk from the last acceleration. A cycle without a usable command — late, missing or
//! rejected — repeats the last command braked toward zero and counts a miss; `miss_limit`
//! such cycles in a row trigger a protective stop, which brakes to rest within the limits and
//! ignores the commands. Once at rest, a robot with recovery (`[robot] recovery_cycles`)
//! resumes after that many usable commands in a row, as a driver does when it calls libfranka's
//! automatic error recovery once its controller answers again; after `max_protective_stops`
//! recoveries, or without recovery, the next stop is final. The joints integrate the applied
//! speeds and never leave their position limits.

use nalgebra::Isometry3;
use pcag_core::arm::{JointLimits, Joints, Kinematics, DOF};

/// Why the robot refused a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// A NaN or infinite speed.
    NonFinite,
    /// A speed beyond a joint's limit.
    Speed,
    /// A change from the last applied command beyond a joint's acceleration limit.
    Acceleration,
    /// A change of acceleration beyond a joint's jerk limit.
    Jerk,
}

/// What one cycle did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CycleOutcome {
    /// The command was applied.
    Applied,
    /// No command came in time; the last one was repeated, braked.
    Missed,
    /// The command was refused; the last one was repeated, braked.
    Refused(Refusal),
    /// The robot is in a protective stop (this cycle's command, if any, ignored).
    Stopped,
}

/// Counters of the contract, for the episode's result.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ContractCounters {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles without a command in time.
    pub missed: u64,
    /// Longest run of consecutive cycles without a usable command.
    pub longest_miss_run: u32,
    /// Refused commands: not finite.
    pub refused_non_finite: u64,
    /// Refused commands: a speed, acceleration or jerk jump past the limits.
    pub refused_limits: u64,
    /// Cycles at which a joint met its position limit and was held there.
    pub position_limit_holds: u64,
    /// Protective stops.
    pub protective_stops: u32,
    /// Protective stops recovered from.
    pub recoveries: u32,
    /// Cycles spent in a protective stop.
    pub stopped_cycles: u64,
}

/// When a protective stop is recovered from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Recovery {
    /// Usable commands in a row, at rest, that end a stop (0: a stop is final).
    pub after_cycles: u32,
    /// Stops that may be recovered from; the one after is final.
    pub max_stops: u32,
}

/// Relative slack on the limit checks, for rounding in the command's own computation.
const LIMIT_TOLERANCE: f64 = 1e-6;

/// A 7-DoF arm under joint-velocity control, with the contract's rules.
#[derive(Debug, Clone)]
pub struct JointRobot {
    kinematics: Kinematics,
    limits: JointLimits,
    miss_limit: u32,
    brake_fraction: f64,
    q: Joints,
    dq: Joints,
    ddq: Joints,
    run: u32,
    stopped: bool,
    recovery: Recovery,
    /// In a stop: usable commands in a row since the arm came to rest.
    good_run: u32,
    counters: ContractCounters,
}

impl JointRobot {
    /// An arm at rest at `q` (clamped into its limits). `kinematics`' tool is the camera.
    pub fn new(
        kinematics: Kinematics,
        limits: JointLimits,
        q: Joints,
        miss_limit: u32,
        brake_fraction: f64,
    ) -> Self {
        let mut q = q;
        for (i, qi) in q.iter_mut().enumerate() {
            *qi = qi.clamp(limits.q_min[i], limits.q_max[i]);
        }
        Self {
            kinematics,
            limits,
            miss_limit: miss_limit.max(1),
            brake_fraction,
            q,
            dq: [0.0; DOF],
            ddq: [0.0; DOF],
            run: 0,
            stopped: false,
            recovery: Recovery::default(),
            good_run: 0,
            counters: ContractCounters::default(),
        }
    }

    /// The same robot, recovering from protective stops by `recovery`.
    pub fn with_recovery(mut self, recovery: Recovery) -> Self {
        self.recovery = recovery;
        self
    }

    /// Joint positions, rad.
    pub fn q(&self) -> &Joints {
        &self.q
    }

    /// The last applied joint speeds, rad/s.
    pub fn dq(&self) -> &Joints {
        &self.dq
    }

    /// The last joint accelerations, rad/s².
    pub fn ddq(&self) -> &Joints {
        &self.ddq
    }

    /// The arm's kinematics (tool: the camera).
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// The camera pose by forward kinematics.
    pub fn camera_pose(&self) -> Isometry3<f64> {
        self.kinematics.tool_pose(&self.q)
    }

    /// True while in a protective stop.
    pub fn protective_stop(&self) -> bool {
        self.stopped
    }

    /// True once a stop has braked the arm to rest and will not be recovered from: the
    /// episode is over.
    pub fn stopped_for_good(&self) -> bool {
        self.stopped && self.at_rest() && !self.may_recover()
    }

    fn may_recover(&self) -> bool {
        self.recovery.after_cycles > 0 && self.counters.protective_stops <= self.recovery.max_stops
    }

    /// True when no joint moves.
    pub fn at_rest(&self) -> bool {
        self.dq.iter().all(|v| *v == 0.0)
    }

    /// The contract's counters so far.
    pub fn counters(&self) -> ContractCounters {
        self.counters
    }

    /// Why `cmd` cannot be applied after the last command over `dt`, if it cannot.
    pub fn check(&self, cmd: &Joints, dt: f64) -> Option<Refusal> {
        if cmd.iter().any(|v| !v.is_finite()) {
            return Some(Refusal::NonFinite);
        }
        let over = |value: f64, limit: f64| value.abs() > limit * (1.0 + LIMIT_TOLERANCE);
        let l = &self.limits;
        if (0..DOF).any(|i| over(cmd[i], l.dq_max[i])) {
            return Some(Refusal::Speed);
        }
        let accel = |i: usize| (cmd[i] - self.dq[i]) / dt;
        if (0..DOF).any(|i| over(accel(i), l.ddq_max[i])) {
            return Some(Refusal::Acceleration);
        }
        if (0..DOF).any(|i| over((accel(i) - self.ddq[i]) / dt, l.dddq_max[i])) {
            return Some(Refusal::Jerk);
        }
        None
    }

    /// One cycle of `dt` seconds with this cycle's command, or `None` when none came in time.
    pub fn cycle(&mut self, cmd: Option<&Joints>, dt: f64) -> CycleOutcome {
        self.counters.cycles += 1;
        let outcome = if self.stopped {
            self.counters.stopped_cycles += 1;
            let usable = cmd.is_some_and(|c| self.check(c, dt).is_none());
            if self.may_recover() && usable && self.at_rest() {
                self.good_run += 1;
            } else {
                self.good_run = 0;
            }
            self.brake(dt);
            if self.good_run >= self.recovery.after_cycles && self.may_recover() {
                self.stopped = false;
                self.run = 0;
                self.good_run = 0;
                self.counters.recoveries += 1;
            }
            CycleOutcome::Stopped
        } else {
            match cmd.map(|c| (c, self.check(c, dt))) {
                Some((c, None)) => {
                    self.run = 0;
                    self.apply(c, dt);
                    CycleOutcome::Applied
                }
                Some((_, Some(why))) => {
                    match why {
                        Refusal::NonFinite => self.counters.refused_non_finite += 1,
                        _ => self.counters.refused_limits += 1,
                    }
                    self.unusable(dt);
                    CycleOutcome::Refused(why)
                }
                None => {
                    self.counters.missed += 1;
                    self.unusable(dt);
                    CycleOutcome::Missed
                }
            }
        };
        self.integrate(dt);
        outcome
    }

    fn unusable(&mut self, dt: f64) {
        self.run += 1;
        self.counters.longest_miss_run = self.counters.longest_miss_run.max(self.run);
        if self.run >= self.miss_limit {
            self.stopped = true;
            self.counters.protective_stops += 1;
        }
        self.brake(dt);
    }

    fn apply(&mut self, cmd: &Joints, dt: f64) {
        for ((ddq, dq), c) in self.ddq.iter_mut().zip(self.dq.iter_mut()).zip(cmd) {
            *ddq = (c - *dq) / dt;
            *dq = *c;
        }
    }

    /// The last command braked toward zero at `brake_fraction` of each joint's acceleration
    /// limit.
    fn brake(&mut self, dt: f64) {
        for i in 0..DOF {
            let step = self.brake_fraction * self.limits.ddq_max[i] * dt;
            let next = if self.dq[i] > 0.0 {
                (self.dq[i] - step).max(0.0)
            } else {
                (self.dq[i] + step).min(0.0)
            };
            self.ddq[i] = (next - self.dq[i]) / dt;
            self.dq[i] = next;
        }
    }

    fn integrate(&mut self, dt: f64) {
        let mut held = false;
        for i in 0..DOF {
            let next = self.q[i] + self.dq[i] * dt;
            let clamped = next.clamp(self.limits.q_min[i], self.limits.q_max[i]);
            if clamped != next {
                held = true;
                self.dq[i] = 0.0;
                self.ddq[i] = 0.0;
            }
            self.q[i] = clamped;
        }
        if held {
            self.counters.position_limit_holds += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pcag_core::arm::panda::camera_in_flange;
    use pcag_core::arm::{PANDA_LIMITS, PANDA_READY};

    const DT: f64 = 0.001;

    fn robot() -> JointRobot {
        let kin = Kinematics::new(Isometry3::identity(), camera_in_flange());
        JointRobot::new(kin, PANDA_LIMITS, PANDA_READY, 20, 0.5)
    }

    /// A smooth ramp of joint 1 up to `speed`, within every limit.
    fn ramp(robot: &mut JointRobot, speed: f64) {
        let mut v = 0.0;
        while v < speed {
            v = (v + 0.001).min(speed);
            let mut cmd = [0.0; DOF];
            cmd[0] = v;
            assert_eq!(robot.cycle(Some(&cmd), DT), CycleOutcome::Applied);
        }
    }

    #[test]
    fn nineteen_missed_cycles_are_survived_and_twenty_stop_the_arm() {
        let mut r = robot();
        ramp(&mut r, 0.2);
        for _ in 0..19 {
            assert_eq!(r.cycle(None, DT), CycleOutcome::Missed);
        }
        assert!(!r.protective_stop());
        // The repeated command was braked, never sped up.
        assert!(r.dq()[0] < 0.2 && r.dq()[0] > 0.0);
        let mut cmd = [0.0; DOF];
        cmd[0] = r.dq()[0];
        assert_eq!(r.cycle(Some(&cmd), DT), CycleOutcome::Applied);
        assert_eq!(r.counters().longest_miss_run, 19);
        for _ in 0..19 {
            r.cycle(None, DT);
        }
        assert!(!r.protective_stop());
        assert_eq!(r.cycle(None, DT), CycleOutcome::Missed);
        assert!(r.protective_stop());
        assert_eq!(r.counters().protective_stops, 1);
        assert_eq!(r.counters().missed, 39);
        // Stopped: later commands are ignored and the arm brakes to rest within its limits.
        let mut prev = *r.dq();
        let mut cycles = 0;
        while !r.at_rest() {
            assert_eq!(r.cycle(Some(&cmd), DT), CycleOutcome::Stopped);
            for (i, (now, before)) in r.dq().iter().zip(prev).enumerate() {
                assert!((now - before).abs() / DT <= PANDA_LIMITS.ddq_max[i] + 1e-9);
            }
            prev = *r.dq();
            cycles += 1;
            assert!(cycles < 1000, "never came to rest");
        }
    }

    /// Brings `r` into a protective stop and to rest.
    fn stop_and_rest(r: &mut JointRobot) {
        for _ in 0..20 {
            r.cycle(None, DT);
        }
        assert!(r.protective_stop());
        while !r.at_rest() {
            r.cycle(None, DT);
        }
    }

    #[test]
    fn a_stopped_arm_at_rest_recovers_after_enough_usable_commands_and_a_later_stop_is_final() {
        let mut r = robot().with_recovery(Recovery {
            after_cycles: 50,
            max_stops: 1,
        });
        ramp(&mut r, 0.2);
        stop_and_rest(&mut r);
        assert!(!r.stopped_for_good(), "it may recover");
        let hold = [0.0; DOF];
        // 49 usable commands, then a missed one: the count starts over.
        for _ in 0..49 {
            assert_eq!(r.cycle(Some(&hold), DT), CycleOutcome::Stopped);
        }
        r.cycle(None, DT);
        for _ in 0..49 {
            r.cycle(Some(&hold), DT);
        }
        assert!(r.protective_stop());
        r.cycle(Some(&hold), DT);
        assert!(!r.protective_stop(), "50 in a row recover");
        assert_eq!(r.counters().recoveries, 1);
        assert!(r.counters().stopped_cycles >= 100);
        // Commands apply again; the second stop is beyond max_stops and final.
        ramp(&mut r, 0.1);
        stop_and_rest(&mut r);
        assert!(r.stopped_for_good());
        for _ in 0..200 {
            assert_eq!(r.cycle(Some(&hold), DT), CycleOutcome::Stopped);
        }
        assert_eq!(r.counters().protective_stops, 2);
        assert_eq!(r.counters().recoveries, 1);
    }

    #[test]
    fn without_recovery_a_stop_is_final() {
        let mut r = robot();
        ramp(&mut r, 0.2);
        stop_and_rest(&mut r);
        assert!(r.stopped_for_good());
    }

    #[test]
    fn a_jump_past_the_limits_and_a_non_finite_command_are_refused_and_counted() {
        let mut r = robot();
        ramp(&mut r, 0.1);
        let q = *r.q();
        let mut jump = *r.dq();
        jump[0] += 0.5; // 500 rad/s² in one cycle
        assert_eq!(
            r.cycle(Some(&jump), DT),
            CycleOutcome::Refused(Refusal::Acceleration)
        );
        let mut fast = [0.0; DOF];
        fast[6] = 3.0;
        assert_eq!(
            r.cycle(Some(&fast), DT),
            CycleOutcome::Refused(Refusal::Speed)
        );
        let mut nan = *r.dq();
        nan[3] = f64::NAN;
        assert_eq!(
            r.cycle(Some(&nan), DT),
            CycleOutcome::Refused(Refusal::NonFinite)
        );
        // From rest, full acceleration at once is a jerk past the limit.
        let mut r2 = robot();
        let mut step = [0.0; DOF];
        step[1] = 7.0 * DT;
        assert_eq!(
            r2.cycle(Some(&step), DT),
            CycleOutcome::Refused(Refusal::Jerk)
        );
        let c = r.counters();
        assert_eq!((c.refused_limits, c.refused_non_finite), (2, 1));
        assert_eq!(c.longest_miss_run, 3);
        assert!(r.q()[0] > q[0], "the braked repeat still moves the joint");
        assert!(r.dq().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn a_joint_never_leaves_its_position_limits() {
        let mut r = robot();
        // Joint 4 runs at 0.5 rad/s into its upper limit (−0.0698 rad) from −2.36 rad.
        let mut v = 0.0;
        for _ in 0..8000 {
            v = f64::min(v + 0.001, 0.5);
            let mut cmd = [0.0; DOF];
            cmd[3] = v;
            r.cycle(Some(&cmd), DT);
            assert!(r.q()[3] <= PANDA_LIMITS.q_max[3]);
            if r.counters().position_limit_holds > 0 {
                v = 0.0;
            }
        }
        assert!(r.counters().position_limit_holds > 0);
    }
}
