//! A restart budget per time window, like systemd's `StartLimitBurst` within
//! `StartLimitIntervalSec`: a stage may be restarted at most `burst` times within any window of
//! `interval`, so that hours of runs with occasional faults keep going while a stage that dies
//! at once, again and again, ends the run with a report instead of a restart loop.

use std::collections::VecDeque;
use std::time::Duration;

/// The restarts of one stage within the window.
#[derive(Debug, Clone)]
pub struct RestartBudget {
    burst: usize,
    interval: Duration,
    recent: VecDeque<Duration>,
}

impl RestartBudget {
    /// At most `burst` restarts within any `interval`.
    pub fn new(burst: u32, interval: Duration) -> Self {
        Self {
            burst: burst as usize,
            interval,
            recent: VecDeque::with_capacity(burst as usize + 1),
        }
    }

    /// Asks for a restart at `now` (time since the run started); true, and counted, when the
    /// window still has room.
    pub fn allow(&mut self, now: Duration) -> bool {
        while self
            .recent
            .front()
            .is_some_and(|t| now.saturating_sub(*t) >= self.interval)
        {
            self.recent.pop_front();
        }
        if self.recent.len() >= self.burst {
            return false;
        }
        self.recent.push_back(now);
        true
    }

    /// Restarts counted in the current window.
    pub fn in_window(&self) -> usize {
        self.recent.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(x: f64) -> Duration {
        Duration::from_secs_f64(x)
    }

    #[test]
    fn a_burst_within_the_window_is_refused_the_same_spread_out_is_not() {
        let mut quick = RestartBudget::new(5, s(60.0));
        let allowed: Vec<bool> = (0..6).map(|i| quick.allow(s(i as f64))).collect();
        assert_eq!(allowed, [true, true, true, true, true, false]);
        let mut spread = RestartBudget::new(5, s(60.0));
        // Six restarts, 15 s apart: never more than five in a minute.
        assert!((0..6).all(|i| spread.allow(s(i as f64 * 15.0))));
        // Hours of restarts every 13 s keep going.
        let mut soak = RestartBudget::new(5, s(60.0));
        assert!((0..1000).all(|i| soak.allow(s(i as f64 * 13.0))));
        assert!(soak.in_window() <= 5);
    }
}
