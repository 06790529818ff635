//! A persistent helper thread: [`Helper::join`] runs one closure on it while the caller runs
//! another, and returns when both are done. The thread is spawned once with the volume; a frame
//! hands it a pointer to a closure over a bounded channel (no allocation per frame), and `join`
//! waits for it before returning, so everything the closure borrows outlives its use.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

struct Task(*mut (dyn FnMut() + Send + 'static));

// SAFETY: the closure is Send, and `join` keeps it alive until the helper reports completion.
unsafe impl Send for Task {}

/// The helper thread and its channels.
pub(crate) struct Helper {
    tasks: Option<SyncSender<Task>>,
    done: Receiver<()>,
    thread: Option<JoinHandle<()>>,
}

impl Helper {
    /// Starts the thread.
    pub(crate) fn spawn() -> Self {
        let (tasks, task_rx) = sync_channel::<Task>(1);
        let (done_tx, done) = sync_channel(1);
        let thread = std::thread::Builder::new()
            .name("integrate-helper".into())
            .spawn(move || {
                // This thread only integrates; see `subnormal`.
                let _flush = crate::subnormal::FlushSubnormals::new();
                while let Ok(task) = task_rx.recv() {
                    // SAFETY: `join` blocks until `done` arrives, so the closure is alive.
                    unsafe { (*task.0)() };
                    if done_tx.send(()).is_err() {
                        break;
                    }
                }
            })
            .expect("spawning the integration helper thread");
        Self {
            tasks: Some(tasks),
            done,
            thread: Some(thread),
        }
    }

    /// Runs `there` on the helper and `here` on the calling thread; returns when both finished.
    pub(crate) fn join(&self, there: &mut (dyn FnMut() + Send), here: impl FnOnce()) {
        let ptr: *mut (dyn FnMut() + Send + '_) = there;
        // SAFETY: only the lifetime is erased; we wait for completion below before `there`
        // goes out of scope.
        let ptr: *mut (dyn FnMut() + Send + 'static) = unsafe { core::mem::transmute(ptr) };
        let sent = self
            .tasks
            .as_ref()
            .is_some_and(|t| t.send(Task(ptr)).is_ok());
        here();
        if sent {
            self.done
                .recv()
                .expect("the integration helper thread died");
        } else {
            there();
        }
    }
}

impl Drop for Helper {
    fn drop(&mut self) {
        self.tasks = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
