//! The wall clock of the machine (`CLOCK_MONOTONIC`): for latency measurements and the
//! absolute-deadline sleeps of real-time loops, never for control decisions (those use world
//! time, [`wire::time`]).

use wire::time::NS_PER_S;

/// `CLOCK_MONOTONIC` in nanoseconds: the same clock in every process on the machine, used only
/// for latency measurements.
pub fn monotonic_ns() -> u64 {
    clock_ns(libc::CLOCK_MONOTONIC)
}

/// The CPU time this thread has run (`CLOCK_THREAD_CPUTIME_ID`) in nanoseconds: set against
/// the wall clock over a computation, the rest is the time the thread spent off the CPU
/// (preempted by other work on the cores, or blocked).
pub fn thread_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// A computation timed on the wall clock and on its thread's CPU clock together, so that its
/// wall time can be told from the part its thread spent off the CPU.
#[derive(Debug, Clone, Copy)]
pub struct OffCpuStopwatch {
    /// When it started, `CLOCK_MONOTONIC` ns.
    pub start_ns: u64,
    start_cpu_ns: u64,
}

/// What an [`OffCpuStopwatch`] measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OffCpuLap {
    /// When it stopped, `CLOCK_MONOTONIC` ns.
    pub end_ns: u64,
    /// Wall time, ns.
    pub wall_ns: u64,
    /// The part of it the thread did not run, ns.
    pub off_cpu_ns: u64,
}

impl OffCpuStopwatch {
    /// Starts on both clocks.
    pub fn start() -> Self {
        Self {
            start_ns: monotonic_ns(),
            start_cpu_ns: thread_cpu_ns(),
        }
    }

    /// Reads both clocks again (call it on the thread that started it).
    pub fn lap(&self) -> OffCpuLap {
        let (end_ns, cpu) = (monotonic_ns(), thread_cpu_ns());
        let wall_ns = end_ns.saturating_sub(self.start_ns);
        OffCpuLap {
            end_ns,
            wall_ns,
            off_cpu_ns: wall_ns.saturating_sub(cpu.saturating_sub(self.start_cpu_ns)),
        }
    }
}

/// Clock `clock` in nanoseconds.
fn clock_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(clock, &mut ts) };
    ts.tv_sec as u64 * NS_PER_S + ts.tv_nsec as u64
}

/// Sleeps until `CLOCK_MONOTONIC` reaches `deadline_ns` (absolute, so periodic loops do not
/// drift); returns early on a signal.
pub fn sleep_until_mono_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / NS_PER_S) as libc::time_t,
        tv_nsec: (deadline_ns % NS_PER_S) as libc::c_long,
    };
    // SAFETY: clock_nanosleep reads the timespec we own; the remainder pointer may be null.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            core::ptr::null_mut(),
        );
    }
}

/// Sets this thread's timer slack to 1 ns so that absolute sleeps wake on time (the default
/// 50 µs slack makes a 1 kHz loop late by tens of µs).
pub fn set_minimal_timer_slack() {
    // SAFETY: prctl with integer arguments.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_gains_cpu_time_while_it_computes_and_none_while_it_sleeps() {
        let (wall, cpu) = (monotonic_ns(), thread_cpu_ns());
        // Work until this thread has run 20 ms, however often it is preempted.
        let mut x = 0u64;
        while thread_cpu_ns() - cpu < 20_000_000 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let (ran, took) = (thread_cpu_ns() - cpu, monotonic_ns() - wall);
        // (The two clocks come from different sources: a millisecond of slack.)
        assert!(
            ran >= 20_000_000 && ran <= took + 1_000_000,
            "ran {ran} ns in {took} ns"
        );
        // Asleep for 100 ms, it runs (waking aside) for none of them.
        let cpu = thread_cpu_ns();
        std::thread::sleep(std::time::Duration::from_millis(100));
        let slept = thread_cpu_ns() - cpu;
        assert!(slept < 20_000_000, "{slept} ns of CPU while asleep");
    }

    #[test]
    fn a_stopwatch_counts_a_sleep_as_off_the_cpu() {
        let watch = OffCpuStopwatch::start();
        std::thread::sleep(std::time::Duration::from_millis(50));
        let lap = watch.lap();
        assert_eq!(lap.wall_ns, lap.end_ns - watch.start_ns);
        assert!(lap.wall_ns >= 50_000_000, "{lap:?}");
        assert!(
            lap.off_cpu_ns >= 30_000_000 && lap.off_cpu_ns <= lap.wall_ns,
            "{lap:?}"
        );
    }
}
