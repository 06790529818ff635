//! The floor under any periodic loop here: a bare 1 kHz loop of absolute sleeps (the same
//! `sleep_until_mono_ns` and timer slack as the sim and the controller), doing nothing, for
//! `PCAG_FLOOR_S` seconds (default 10). Prints how late each wake-up was (p50, p99, p99.9, max)
//! and how many wake-ups were a whole period late, so that a run's cycle lateness and deadline
//! misses can be read against what the machine gives an idle loop.

use runtime::clock::{monotonic_ns, set_minimal_timer_slack, sleep_until_mono_ns};
use runtime::latency::new_histogram;

fn main() {
    let seconds: f64 = std::env::var("PCAG_FLOOR_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10.0);
    let period_ns = 1_000_000u64;
    let cycles = (seconds * 1e3) as u64;
    set_minimal_timer_slack();
    let mut late = new_histogram();
    let mut whole_periods = 0u64;
    let mut next = monotonic_ns() + period_ns;
    for _ in 0..cycles {
        sleep_until_mono_ns(next);
        let lateness = monotonic_ns().saturating_sub(next);
        if lateness >= period_ns {
            whole_periods += 1;
        }
        late.saturating_record((lateness / 1000).max(1));
        next += period_ns;
    }
    println!(
        "bare 1 kHz loop, {cycles} wake-ups: lateness p50 {} µs, p99 {} µs, p99.9 {} µs, max {} µs; \
         {whole_periods} a period or more late",
        late.value_at_quantile(0.5),
        late.value_at_quantile(0.99),
        late.value_at_quantile(0.999),
        late.max()
    );
}
