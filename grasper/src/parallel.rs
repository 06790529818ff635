//! Work over a slice cut into contiguous runs, one per thread, results in the slice's order.

use std::sync::atomic::{AtomicBool, Ordering};

/// `f` of each contiguous run of `items`, in order, on up to `threads` threads (this one among
/// them), each run at least `min_per_run` long (fewer threads if `items` is short). The runs,
/// and so the results, depend on `threads`; callers whose results must not depend on it join
/// them in order.
///
/// The other threads are helpers below the stages ([`runtime::realtime::demote_to_helper`]),
/// each taking one run from the last; this thread takes every run from the first that no
/// helper has started. So a helper adds only core time the stages leave idle, and one still
/// waiting for a core (the planner starts on the same map at the same time) leaves its run to
/// this thread instead of holding it up.
pub fn in_runs<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    min_per_run: usize,
    f: impl Fn(&[T]) -> R + Sync,
) -> Vec<R> {
    let demote = || {
        runtime::realtime::demote_to_helper();
    };
    in_runs_after(items, threads, min_per_run, demote, f)
}

/// [`in_runs`] with each helper thread running `helper_start` before it takes its run.
fn in_runs_after<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    min_per_run: usize,
    helper_start: impl Fn() + Sync,
    f: impl Fn(&[T]) -> R + Sync,
) -> Vec<R> {
    let threads = threads.min(items.len() / min_per_run.max(1)).max(1);
    if threads == 1 {
        return vec![f(items)];
    }
    let runs: Vec<&[T]> = items.chunks(items.len().div_ceil(threads)).collect();
    let started: Vec<AtomicBool> = runs.iter().map(|_| AtomicBool::new(false)).collect();
    let start = |r: usize| !started[r].swap(true, Ordering::AcqRel);
    let (f, runs, start, helper_start) = (&f, &runs, &start, &helper_start);
    std::thread::scope(|scope| {
        let helpers: Vec<_> = (1..runs.len())
            .rev()
            .map(|r| {
                let helper = scope.spawn(move || {
                    helper_start();
                    start(r).then(|| f(runs[r]))
                });
                (r, helper)
            })
            .collect();
        let mut results: Vec<Option<R>> = (0..runs.len())
            .map(|r| start(r).then(|| f(runs[r])))
            .collect();
        for (r, helper) in helpers {
            if let Some(result) = helper.join().expect("a worker thread panicked") {
                results[r] = Some(result);
            }
        }
        results
            .into_iter()
            .map(|r| r.expect("every run is started once"))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_cover_the_items_in_order_and_respect_the_minimum() {
        let items: Vec<u32> = (0..10).collect();
        let runs = in_runs(&items, 3, 2, |r| r.to_vec());
        assert_eq!(runs.len(), 3);
        assert_eq!(runs.concat(), items);
        // Too short for two runs of 6.
        assert_eq!(in_runs(&items, 3, 6, |r| r.len()), [10]);
        assert_eq!(in_runs(&items[..0], 4, 1, |r| r.len()), [0]);
    }

    #[test]
    fn every_run_is_computed_once_whoever_computes_it() {
        let items: Vec<u32> = (0..40).collect();
        for threads in 2..5 {
            for _ in 0..20 {
                let calls = std::sync::atomic::AtomicUsize::new(0);
                let runs = in_runs(&items, threads, 1, |r| {
                    calls.fetch_add(1, Ordering::Relaxed);
                    r.to_vec()
                });
                assert_eq!(runs.len(), threads);
                assert_eq!(runs.concat(), items);
                assert_eq!(calls.load(Ordering::Relaxed), threads);
            }
        }
    }

    #[test]
    fn helpers_that_wait_for_a_core_leave_their_runs_to_the_caller() {
        let items: Vec<u32> = (0..30).collect();
        let caller = std::thread::current().id();
        let (done, wait) = std::sync::mpsc::channel::<()>();
        let wait = std::sync::Mutex::new(wait);
        // The helpers get going only once the caller has computed the last run.
        let runs = in_runs_after(
            &items,
            3,
            1,
            || {
                let _ = wait.lock().unwrap().recv();
            },
            |r| {
                assert_eq!(std::thread::current().id(), caller, "a helper ran {r:?}");
                if r.last() == items.last() {
                    let _ = done.send(());
                    let _ = done.send(());
                }
                r.to_vec()
            },
        );
        assert_eq!(runs.concat(), items);
    }
}
