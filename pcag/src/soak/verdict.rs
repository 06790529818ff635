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

/// Whether a count (open fds, threads) is higher at the end than it ever was in the second
/// quarter: a resource opened per episode and never closed.
pub fn count_leak(series: &Series) -> bool {
    let n = series.len();
    if n < MIN_SAMPLES {
        return false;
    }
    let settled = series[n / 4..n / 2].iter().map(|p| p.1).fold(0.0, f64::max);
    let end = series[n - n / 4..]
        .iter()
        .map(|p| p.1)
        .fold(f64::MAX, f64::min);
    end > settled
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
}
