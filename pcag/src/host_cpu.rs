//! The machine's CPU time over a run, from the kernel's counters (`/proc/stat`). On a virtual
//! machine the part the hypervisor gave to others (steal) tells a run slowed by its host from
//! one slowed by its own code: latency percentiles of two runs compare only when it is small.

use serde_json::{json, Value};

/// The kernel's CPU time counters, all CPUs together, in its clock ticks (`USER_HZ`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CpuTimes {
    /// Running anything: user, nice, system, irq and softirq time.
    pub busy: u64,
    /// Idle or waiting on I/O.
    pub idle: u64,
    /// Runnable but not run by the hypervisor.
    pub steal: u64,
}

impl CpuTimes {
    /// The counters of the `cpu` line (the sum of all CPUs) of `/proc/stat`'s text.
    pub fn parse(stat: &str) -> Result<Self, String> {
        let line = stat
            .lines()
            .find(|l| l.split_whitespace().next() == Some("cpu"))
            .ok_or("no `cpu` line in /proc/stat")?;
        let fields = line
            .split_whitespace()
            .skip(1)
            .map(str::parse::<u64>)
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| format!("/proc/stat's `cpu` line: {e}"))?;
        // user nice system idle iowait irq softirq steal [guest guest_nice, inside user/nice]
        let [user, nice, system, idle, iowait, irq, softirq, steal, ..] = fields[..] else {
            return Err(format!(
                "/proc/stat's `cpu` line has {} counters, not at least 8",
                fields.len()
            ));
        };
        Ok(Self {
            busy: user + nice + system + irq + softirq,
            idle: idle + iowait,
            steal,
        })
    }

    /// The counters now (an error where there is no `/proc/stat`).
    pub fn now() -> Result<Self, String> {
        let stat = std::fs::read_to_string("/proc/stat").map_err(|e| format!("/proc/stat: {e}"))?;
        Self::parse(&stat)
    }
}

/// The kernel's clock ticks per second (`USER_HZ`, the unit of `/proc/stat`).
fn ticks_per_second() -> f64 {
    // SAFETY: sysconf only reads a constant of the system.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if hz > 0 {
        hz as f64
    } else {
        100.0
    }
}

/// The CPU time between `start` and `end` for `run.json`: seconds busy, idle and stolen, and
/// the stolen share of all three; or why it is not known.
pub fn over_run(start: &Result<CpuTimes, String>, end: &Result<CpuTimes, String>) -> Value {
    over_run_at(start, end, ticks_per_second())
}

fn over_run_at(start: &Result<CpuTimes, String>, end: &Result<CpuTimes, String>, hz: f64) -> Value {
    let (start, end) = match (start, end) {
        (Ok(s), Ok(e)) => (s, e),
        (Err(e), _) | (_, Err(e)) => return json!({ "error": e }),
    };
    let (Some(busy), Some(idle), Some(steal)) = (
        end.busy.checked_sub(start.busy),
        end.idle.checked_sub(start.idle),
        end.steal.checked_sub(start.steal),
    ) else {
        return json!({ "error": "the CPU time counters went backwards" });
    };
    let total = busy + idle + steal;
    json!({
        "busy_s": busy as f64 / hz,
        "idle_s": idle as f64 / hz,
        "steal_s": steal as f64 / hz,
        "steal_share": if total > 0 { steal as f64 / total as f64 } else { 0.0 },
    })
}

/// A sentence on the stolen time of a `run.json` entry written by [`over_run`], if it has one.
pub fn steal_sentence(host_cpu: &Value) -> Option<String> {
    let steal = host_cpu["steal_s"].as_f64()?;
    let share = host_cpu["steal_share"].as_f64()?;
    Some(format!(
        "The host took {steal:.2} s of the CPUs' time (steal, {:.2} % of it): percentiles \
         compare between runs only where this is small.",
        100.0 * share
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    const STAT: &str =
        "cpu  1000 20 300 5000 40 6 7 80 9 1\ncpu0 500 10 150 2500 20 3 3 40 4 0\nintr 1 2 3\n";

    #[test]
    fn the_sum_of_all_cpus_is_read_with_guest_time_left_inside_user() {
        let t = CpuTimes::parse(STAT).unwrap();
        assert_eq!(
            t,
            CpuTimes {
                busy: 1000 + 20 + 300 + 6 + 7,
                idle: 5000 + 40,
                steal: 80
            }
        );
    }

    #[test]
    fn a_stat_without_the_counters_is_an_error_that_says_why() {
        assert!(CpuTimes::parse("intr 1 2\n")
            .unwrap_err()
            .contains("no `cpu` line"));
        assert!(CpuTimes::parse("cpu 1 2 3\n")
            .unwrap_err()
            .contains("3 counters"));
        assert!(CpuTimes::parse("cpu 1 2 x 4 5 6 7 8\n")
            .unwrap_err()
            .contains("`cpu` line"));
    }

    #[test]
    fn the_run_gets_the_differences_in_seconds_and_the_stolen_share() {
        let start = Ok(CpuTimes {
            busy: 100,
            idle: 200,
            steal: 10,
        });
        let end = Ok(CpuTimes {
            busy: 400,
            idle: 250,
            steal: 60,
        });
        let v = over_run_at(&start, &end, 100.0);
        assert_eq!(v["busy_s"], 3.0);
        assert_eq!(v["idle_s"], 0.5);
        assert_eq!(v["steal_s"], 0.5);
        assert_eq!(v["steal_share"], 50.0 / 400.0);
        let sentence = steal_sentence(&v).unwrap();
        assert!(
            sentence.contains("0.50 s") && sentence.contains("12.50 %"),
            "{sentence}"
        );
        assert_eq!(
            over_run_at(&end, &start, 100.0)["error"],
            "the CPU time counters went backwards"
        );
        let missing = over_run_at(&Err("/proc/stat: gone".into()), &end, 100.0);
        assert_eq!(missing["error"], "/proc/stat: gone");
        assert_eq!(steal_sentence(&missing), None);
    }

    #[test]
    fn this_machine_counts_forward() {
        let (a, b) = (CpuTimes::now(), CpuTimes::now());
        let v = over_run(&a, &b);
        assert!(v["steal_s"].as_f64().is_some_and(|s| s >= 0.0), "{v}");
    }
}
