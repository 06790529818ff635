//! The soak's verdicts: leaks from per-process series, divergences from a reference.

/// A series of one process's samples over time: (seconds since the soak began, value).
pub type Series = [(f64, f64)];

/// Samples (seconds) a process must have been watched for before its series is judged: a
/// shorter one is still warming up (buffers growing to their working size).
pub const MIN_SAMPLES: usize = 30;

/// The growth of a series after warm-up: the mean of its last quarter minus the mean of its
/// second quarter (the first quarter is warm-up), `None` for fewer than [`MIN_SAMPLES`].
pub fn growth(series: &Series) -> Option<f64> {
    let n = series.len();
    if n < MIN_SAMPLES {
        return None;
    }
    let mean = |s: &[(f64, f64)]| s.iter().map(|p| p.1).sum::<f64>() / s.len() as f64;
    Some(mean(&series[n - n / 4..]) - mean(&series[n / 4..n / 2]))
}

/// Whether a process's resident memory grew after warm-up by more than `tolerance_kib` and
/// `tolerance_fraction` of its second-quarter level (both must be exceeded: a 2 MB rise of a
/// 20 MB process is noise from the allocator, 20 MB of 40 is not).
pub fn rss_leak(series: &Series, tolerance_kib: f64, tolerance_fraction: f64) -> bool {
    let Some(g) = growth(series) else {
        return false;
    };
    let n = series.len();
    let base = series[n / 4..n / 2].iter().map(|p| p.1).sum::<f64>() / (n / 2 - n / 4) as f64;
    g > tolerance_kib && g > tolerance_fraction * base
}

/// Whether a count (open fds, threads) stayed, all through the last quarter, above the highest
/// it had been before: a resource opened per episode or per restart and never closed.
///
/// The mark is the maximum over the first three quarters, not over a settled second quarter
/// only: a process's fds follow its peers' connections (each stage it is connected to holds a
/// few of its fds: data segments, connection and event segments, a socket), and a process that
/// started while a peer was down may hold fewer for many seconds, until that connection is
/// made. Such a step up is bounded by what one connection holds and happens once; a leak keeps
/// rising.
pub fn count_leak(series: &Series) -> bool {
    let n = series.len();
    if n < MIN_SAMPLES {
        return false;
    }
    let mark = series[..n - n / 4].iter().map(|p| p.1).fold(0.0, f64::max);
    let end = series[n - n / 4..]
        .iter()
        .map(|p| p.1)
        .fold(f64::MAX, f64::min);
    end > mark
}

/// Seconds a process may stay a zombie: a killed stage is one until the launcher's next poll
/// reaps it (a tenth of a second).
pub const ZOMBIE_GRACE_S: f64 = 2.0;

/// Whether a process (its series: 1 while a zombie, 0 before) was still a zombie at its last
/// sample, [`ZOMBIE_GRACE_S`] or more after it was first seen as one: left unreaped.
pub fn unreaped_zombie(series: &Series) -> bool {
    let Some(&(last, _)) = series.last() else {
        return false;
    };
    let since = series
        .iter()
        .rev()
        .take_while(|(_, z)| *z > 0.0)
        .last()
        .map(|(at, _)| *at);
    since.is_some_and(|since| last - since >= ZOMBIE_GRACE_S)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(values: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
        (0..40).map(|i| (i as f64, values(i))).collect()
    }

    #[test]
    fn steady_memory_with_a_warm_up_is_no_leak() {
        let s = series(|i| {
            if i < 5 {
                10_000.0 * i as f64
            } else {
                50_000.0 + (i % 3) as f64 * 500.0
            }
        });
        assert!(!rss_leak(&s, 5_000.0, 0.1));
    }

    #[test]
    fn memory_that_keeps_growing_is_a_leak() {
        let s = series(|i| 50_000.0 + 1_000.0 * i as f64);
        assert!(rss_leak(&s, 5_000.0, 0.1));
        // Too few samples to judge.
        assert!(!rss_leak(&s[..MIN_SAMPLES - 1], 5_000.0, 0.1));
    }

    #[test]
    fn a_count_above_its_settled_maximum_at_the_end_is_a_leak() {
        assert!(!count_leak(&series(|i| 20.0 + (i % 2) as f64)));
        assert!(count_leak(&series(|i| 20.0 + (i / 10) as f64)));
    }

    #[test]
    fn a_connection_made_late_is_no_leak() {
        // Three fds short for the first half (started while a peer was down), then complete.
        assert!(!count_leak(&series(|i| if i < 20 { 177.0 } else { 180.0 })));
        // A peer's restart drops its fds for a second now and then.
        assert!(!count_leak(&series(|i| if i % 7 == 3 {
            176.0
        } else {
            180.0
        })));
    }

    #[test]
    fn a_zombie_is_a_leak_only_once_it_outlives_the_grace() {
        let zombie_from = |k: usize| -> Vec<(f64, f64)> {
            (0..10)
                .map(|i| (i as f64, f64::from(u8::from(i >= k))))
                .collect()
        };
        assert!(!unreaped_zombie(&zombie_from(10)), "never a zombie");
        assert!(
            !unreaped_zombie(&zombie_from(9)),
            "killed just before the last sample"
        );
        assert!(unreaped_zombie(&zombie_from(7)), "a zombie for 2 s");
    }
}
