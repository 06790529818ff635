//! The wall clock of the machine (`CLOCK_MONOTONIC`): for latency measurements and the
//! absolute-deadline sleeps of real-time loops, never for control decisions (those use world
//! time, [`wire::time`]).

use wire::time::NS_PER_S;

/// `CLOCK_MONOTONIC` in nanoseconds: the same clock in every process on the machine, used only
/// for latency measurements.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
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
