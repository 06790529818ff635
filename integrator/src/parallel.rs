//! Two-way fork–join for the integration pass and the map's publication, on a second thread
//! started once and parked between forks, so that a frame starts no thread: creating one costs
//! tens of microseconds here (60–80 µs p50, up to 0.3 ms at p99, for a spawn and join of a
//! thread that does nothing, on this project's two-core machine) and takes the process's
//! memory-map lock, three times a policy frame; waking a parked thread costs a futex wake.
//!
//! The second thread is started by [`Worker::start`] on the thread that will fork, after its
//! scheduling is set, so it inherits the stage's SCHED_FIFO priority and CPU set; it flushes
//! subnormals once for its life, as the integration wants on both threads.

use std::any::Any;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;

/// A job for the second thread: a closure borrowed for the length of one [`Worker::join`],
/// its lifetime erased (see the safety argument there).
type Job = *mut (dyn FnMut() + Send + 'static);

/// What the second thread is told or has to tell.
enum Slot {
    /// Nothing to do.
    Idle,
    /// A job to run.
    Posted(Job),
    /// The job ran; the panic it raised, if any.
    Done(Option<Box<dyn Any + Send>>),
    /// Leave.
    Exit,
}

// SAFETY: a posted job is `Send` (its closure is), and it is run only while its `join` waits.
unsafe impl Send for Slot {}

struct Shared {
    slot: Mutex<Slot>,
    /// Signalled when the slot changes.
    changed: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Slot> {
        // Nothing panics while the lock is held: a poisoned lock still holds a valid slot.
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The second thread of a two-way fork–join (see the module docs).
pub(crate) struct Worker {
    shared: Arc<Shared>,
    /// Held through a join, so that two threads sharing the worker fork one at a time.
    forking: Mutex<()>,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    /// Starts the second thread (it inherits the calling thread's scheduling).
    pub(crate) fn start() -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            slot: Mutex::new(Slot::Idle),
            changed: Condvar::new(),
        });
        let theirs = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("integrator-2".into())
            .spawn(move || {
                let _flush = crate::subnormal::FlushSubnormals::new();
                serve(&theirs);
            })?;
        Ok(Self {
            shared,
            forking: Mutex::new(()),
            thread: Some(thread),
        })
    }

    /// Runs `there` on the second thread and `here` on the calling thread; returns both
    /// results once both are done. A panic in either is raised here once both are done, so
    /// nothing either borrows is freed while the other runs. Must not be called from within
    /// either side: the fork's lock is not re-entrant, so that would deadlock.
    pub(crate) fn join<A: Send, B>(
        &self,
        there: impl FnOnce() -> A + Send,
        here: impl FnOnce() -> B,
    ) -> (A, B) {
        let _forking = self.forking.lock().unwrap_or_else(|e| e.into_inner());
        let mut there = Some(there);
        let mut result = None;
        let mut job = || {
            if let Some(there) = there.take() {
                result = Some(there());
            }
        };
        let job: &mut (dyn FnMut() + Send + '_) = &mut job;
        // SAFETY: only the lifetime is erased. The second thread runs the job only between
        // this post and its `Done`, and this function does not return or unwind before it
        // has seen `Done` (`here` runs under `catch_unwind`), so everything the job borrows
        // outlives its use.
        let job: Job = unsafe { std::mem::transmute(job) };
        *self.shared.lock() = Slot::Posted(job);
        self.shared.changed.notify_all();
        let mine = catch_unwind(AssertUnwindSafe(here));
        let theirs = {
            let mut slot = self.shared.lock();
            while !matches!(*slot, Slot::Done(_)) {
                slot = self
                    .shared
                    .changed
                    .wait(slot)
                    .unwrap_or_else(|e| e.into_inner());
            }
            let Slot::Done(panic) = std::mem::replace(&mut *slot, Slot::Idle) else {
                unreachable!("the loop above ends on Done")
            };
            panic
        };
        let b = mine.unwrap_or_else(|panic| resume_unwind(panic));
        if let Some(panic) = theirs {
            resume_unwind(panic);
        }
        (result.expect("the second thread ran the job"), b)
    }
}

impl std::fmt::Debug for Worker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Worker").finish_non_exhaustive()
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        *self.shared.lock() = Slot::Exit;
        self.shared.changed.notify_all();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The second thread's loop: runs each posted job, then reports it done, until told to leave.
fn serve(shared: &Shared) {
    let mut slot = shared.lock();
    loop {
        match *slot {
            Slot::Posted(job) => {
                *slot = Slot::Idle;
                drop(slot);
                // SAFETY: the poster waits for `Done` before the job's borrows end.
                let panic = catch_unwind(AssertUnwindSafe(|| unsafe { (*job)() })).err();
                slot = shared.lock();
                *slot = Slot::Done(panic);
                shared.changed.notify_all();
            }
            Slot::Exit => return,
            Slot::Idle | Slot::Done(_) => {
                slot = shared.changed.wait(slot).unwrap_or_else(|e| e.into_inner());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_sides_run_on_two_threads_and_borrow_the_callers_data() {
        let worker = Worker::start().expect("a thread");
        let caller = std::thread::current().id();
        let mut data = vec![1u64; 1000];
        for round in 0..200u64 {
            let (left, right) = data.split_at_mut(500);
            let (a, b) = worker.join(
                || {
                    left.iter_mut().for_each(|v| *v += round);
                    (left.iter().sum::<u64>(), std::thread::current().id())
                },
                || {
                    right.iter_mut().for_each(|v| *v += 2 * round);
                    right.iter().sum::<u64>()
                },
            );
            assert_ne!(a.1, caller, "the second side ran on the worker");
            assert_eq!(a.0, left.iter().sum::<u64>());
            assert_eq!(b, right.iter().sum::<u64>());
        }
        let triangle = 199 * 200 / 2;
        assert!(data[..500].iter().all(|&v| v == 1 + triangle));
        assert!(data[500..].iter().all(|&v| v == 1 + 2 * triangle));
    }

    #[test]
    fn a_panic_on_either_side_reaches_the_caller_after_both_are_done_and_the_worker_goes_on() {
        let worker = Worker::start().expect("a thread");
        for panicking_side in [0, 1] {
            let finished = std::sync::atomic::AtomicBool::new(false);
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                worker.join(
                    || {
                        if panicking_side == 0 {
                            panic!("there");
                        }
                        std::thread::sleep(std::time::Duration::from_millis(20));
                        finished.store(true, std::sync::atomic::Ordering::SeqCst);
                    },
                    || {
                        if panicking_side == 1 {
                            panic!("here");
                        }
                    },
                )
            }));
            let message = *outcome
                .expect_err("the panic is raised")
                .downcast::<&str>()
                .expect("a message");
            assert_eq!(message, ["there", "here"][panicking_side]);
            if panicking_side == 1 {
                assert!(
                    finished.load(std::sync::atomic::Ordering::SeqCst),
                    "the join waited for the other side before unwinding"
                );
            }
            assert_eq!(worker.join(|| 2, || 3), (2, 3), "the worker still serves");
        }
    }
}
