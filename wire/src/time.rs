//! World time and the policy clock shared by every process.
//!
//! World time is the sim's (or the robot's) clock in integer nanoseconds since the episode's
//! reset, so that all processes agree exactly on which frame starts a policy period. Wall clock
//! (`CLOCK_MONOTONIC`, `runtime::clock`) is used only to measure latency.

/// Nanoseconds per second.
pub const NS_PER_S: u64 = 1_000_000_000;

/// Converts a rate in hertz to a period in whole nanoseconds.
pub fn period_ns(rate_hz: f64) -> u64 {
    (NS_PER_S as f64 / rate_hz).round() as u64
}

/// Converts world nanoseconds to seconds.
pub fn ns_to_s(ns: u64) -> f64 {
    ns as f64 / NS_PER_S as f64
}

/// The index of the policy period that world time `t_ns` falls in.
pub fn policy_period_index(t_ns: u64, policy_period_ns: u64) -> u64 {
    t_ns / policy_period_ns.max(1)
}

/// Decides, from world time alone, when a stream of frames starts a new policy period.
///
/// The integrator publishes a map after the first frame of each policy period and the sim waits
/// for the policy's answer to exactly that frame in lockstep, so both use this one rule.
#[derive(Debug, Clone, Copy)]
pub struct PolicyClock {
    period_ns: u64,
    last_index: Option<u64>,
}

impl PolicyClock {
    /// A clock with the given policy period that has seen no frame yet.
    pub fn new(period_ns: u64) -> Self {
        Self {
            period_ns: period_ns.max(1),
            last_index: None,
        }
    }

    /// Forgets the frames seen so far (episode reset).
    pub fn reset(&mut self) {
        self.last_index = None;
    }

    /// Returns true when a frame at `t_ns` is the first of a policy period not yet seen.
    pub fn is_policy_frame(&mut self, t_ns: u64) -> bool {
        let index = policy_period_index(t_ns, self.period_ns);
        let new = self.last_index.is_none_or(|last| index > last);
        if new {
            self.last_index = Some(index);
        }
        new
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_policy_frame_per_period_even_with_several_frames_in_it() {
        let period = period_ns(5.0);
        let camera = period_ns(15.0); // 3 frames a period
        let mut clock = PolicyClock::new(period);
        let flags: Vec<bool> = (0..9).map(|i| clock.is_policy_frame(i * camera)).collect();
        assert_eq!(
            flags,
            [true, false, false, true, false, false, true, false, false]
        );
    }

    #[test]
    fn a_skipped_period_still_starts_a_new_one() {
        let mut clock = PolicyClock::new(100);
        assert!(clock.is_policy_frame(10));
        assert!(clock.is_policy_frame(350));
        assert!(!clock.is_policy_frame(399));
    }
}
