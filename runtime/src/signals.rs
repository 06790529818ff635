//! SIGINT/SIGTERM handling owned by pcag.
//!
//! iceoryx2 nodes and wait sets are created with `SignalHandlingMode::Disabled`; this module
//! installs one handler that sets a flag, and every loop waits with a bounded timeout and checks
//! [`termination_requested`], so a signal ends any process within its wait timeout (≤ 50 ms).

use std::sync::atomic::{AtomicBool, Ordering};

static TERMINATE: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    TERMINATE.store(true, Ordering::SeqCst);
}

/// Installs the SIGINT and SIGTERM handler (without `SA_RESTART`, so blocking waits return).
pub fn install() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a plain sigaction with an async-signal-safe handler (one atomic store).
        unsafe {
            let mut action: libc::sigaction = core::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as usize;
            libc::sigemptyset(&mut action.sa_mask);
            action.sa_flags = 0;
            libc::sigaction(sig, &action, core::ptr::null_mut());
        }
    }
}

/// Asks the process to end this process when its parent (the launcher) dies.
pub fn die_with_parent() {
    // SAFETY: prctl with an integer argument.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
    }
}

/// True once SIGINT or SIGTERM arrived (or [`request_termination`] was called).
pub fn termination_requested() -> bool {
    TERMINATE.load(Ordering::SeqCst)
}

/// Sets the termination flag from inside the process.
pub fn request_termination() {
    TERMINATE.store(true, Ordering::SeqCst);
}
