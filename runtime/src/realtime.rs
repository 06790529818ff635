//! A process's real-time options: locked memory, SCHED_FIFO priority and CPU pinning (the
//! controller's and the sim's robot loop's; priority and pinning of the map stages). Each is
//! applied only when configured, and each degrades to a warning on stderr (and a line in the
//! returned report) when the process is not permitted to use it.

/// The options of one process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RealtimeOptions {
    /// mlockall the process.
    pub lock_memory: bool,
    /// SCHED_FIFO priority; 0 = normal scheduling.
    pub sched_fifo_priority: u32,
    /// CPU to pin the calling thread to; -1 = none.
    pub cpu: i32,
}

impl RealtimeOptions {
    /// No option: normal scheduling, unpinned, pageable.
    pub const NONE: RealtimeOptions = RealtimeOptions {
        lock_memory: false,
        sched_fifo_priority: 0,
        cpu: -1,
    };
}

impl From<&config::ControllerConfig> for RealtimeOptions {
    fn from(c: &config::ControllerConfig) -> Self {
        Self {
            lock_memory: c.lock_memory,
            sched_fifo_priority: c.sched_fifo_priority,
            cpu: c.cpu,
        }
    }
}

impl From<&config::SimConfig> for RealtimeOptions {
    fn from(c: &config::SimConfig) -> Self {
        Self {
            lock_memory: c.lock_memory,
            sched_fifo_priority: c.sched_fifo_priority,
            cpu: c.cpu,
        }
    }
}

impl RealtimeOptions {
    /// A map stage's options: a pin to `cpu` (-1: none) and a SCHED_FIFO priority (0: none);
    /// its memory is not locked.
    pub fn stage(cpu: i32, sched_fifo_priority: u32) -> Self {
        Self {
            cpu,
            sched_fifo_priority,
            ..Self::NONE
        }
    }
}

/// Puts the calling thread below its stage, to help it with time the other stages leave idle
/// on the cores: a SCHED_FIFO thread one priority lower (still above every normal task), a
/// thread at the lowest FIFO priority or with normal scheduling `SCHED_IDLE` (it runs only when
/// nothing else wants the core). Lowering a thread's scheduling needs no permission; false when
/// the kernel refused anyway.
pub fn demote_to_helper() -> bool {
    // SAFETY: sched_getscheduler / sched_getparam / sched_setscheduler on the calling thread
    // (pid 0) with a parameter we own.
    unsafe {
        let mut param = libc::sched_param { sched_priority: 0 };
        let fifo = libc::sched_getscheduler(0) == libc::SCHED_FIFO
            && libc::sched_getparam(0, &mut param) == 0
            && param.sched_priority > 1;
        if fifo {
            param.sched_priority -= 1;
            return libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0;
        }
        param.sched_priority = 0;
        libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) == 0
    }
}

/// Applies `config` to the calling thread (and, for the memory lock, the process); what was
/// applied and what was refused, one line each, printed with `who` in front.
pub fn apply(who: &str, config: &RealtimeOptions) -> Vec<String> {
    let mut report = Vec::new();
    if config.lock_memory {
        // SAFETY: mlockall takes flags only.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        report.push(if rc == 0 {
            "memory locked (mlockall)".to_string()
        } else {
            format!(
                "warning: mlockall refused ({}); memory can be paged",
                std::io::Error::last_os_error()
            )
        });
    }
    if config.sched_fifo_priority > 0 {
        let param = libc::sched_param {
            sched_priority: config.sched_fifo_priority as libc::c_int,
        };
        // SAFETY: sched_setscheduler on this process with a parameter we own.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        report.push(if rc == 0 {
            format!("SCHED_FIFO priority {}", config.sched_fifo_priority)
        } else {
            format!(
                "warning: SCHED_FIFO {} refused ({}); normal scheduling",
                config.sched_fifo_priority,
                std::io::Error::last_os_error()
            )
        });
    }
    if config.cpu >= 0 {
        let id = config.cpu as usize;
        let available = core_affinity::get_core_ids().unwrap_or_default();
        let pinned = available.iter().any(|c| c.id == id)
            && core_affinity::set_for_current(core_affinity::CoreId { id });
        report.push(if pinned {
            format!("pinned to CPU {id}")
        } else {
            format!(
                "warning: cannot pin to CPU {id} ({} CPUs usable); not pinned",
                available.len()
            )
        });
    }
    for line in &report {
        eprintln!("{who}: {line}");
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_is_applied_by_default_and_a_missing_cpu_degrades_to_a_warning() {
        assert!(apply("test", &RealtimeOptions::NONE).is_empty());
        let config = RealtimeOptions {
            cpu: 1000,
            ..RealtimeOptions::NONE
        };
        let report = apply("test", &config);
        assert_eq!(report.len(), 1);
        assert!(
            report[0].starts_with("warning: cannot pin to CPU 1000"),
            "{report:?}"
        );
    }

    #[test]
    fn a_helper_runs_below_its_stage() {
        // SAFETY (all three): the scheduling calls on the calling thread, parameters we own.
        let policy = || unsafe { libc::sched_getscheduler(0) };
        let priority = || {
            let mut param = libc::sched_param { sched_priority: 0 };
            unsafe { libc::sched_getparam(0, &mut param) };
            param.sched_priority
        };
        // Each in a thread of its own, so that the harness's threads keep their scheduling.
        std::thread::spawn(move || {
            assert_eq!(policy(), libc::SCHED_OTHER);
            assert!(demote_to_helper());
            assert_eq!(policy(), libc::SCHED_IDLE);
        })
        .join()
        .unwrap();
        std::thread::spawn(move || {
            let param = libc::sched_param { sched_priority: 10 };
            if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
                eprintln!("SCHED_FIFO not permitted here: a FIFO helper's demotion is not tested");
                return;
            }
            assert!(demote_to_helper());
            assert_eq!((policy(), priority()), (libc::SCHED_FIFO, 9));
        })
        .join()
        .unwrap();
    }
}
