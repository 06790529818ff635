//! The items of one computation shared with a helper thread below the stages, so that a stage
//! uses a core the other stages leave idle without ever waiting for it.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// `work` of each of `count` items, in item order, computed on this thread and on one helper
/// thread below the stages ([`crate::realtime::demote_to_helper`]). Both take the next item
/// that neither has taken. Once none is left, this thread computes itself every item that the
/// helper took and has not finished, so it never waits for the helper, which may be waiting for
/// a core that a stage holds.
///
/// `work(state, item, stop)` runs on `mine` on this thread and on `helpers` on the helper; it
/// may give up (`None`) once `stop` is set, which happens only to the helper's calls, when this
/// thread has every result. So results must not depend on which state or thread computed them.
/// The helper is joined before this returns (at once: it stops at its next look at `stop`), so
/// `work` may borrow what the caller holds, such as a map in shared memory.
pub fn with_helper<S: Send, R: Send>(
    count: usize,
    mine: &mut S,
    helpers: &mut S,
    work: impl Fn(&mut S, usize, &AtomicBool) -> Option<R> + Sync,
) -> Vec<R> {
    let demote = || {
        crate::realtime::demote_to_helper();
    };
    with_helper_after(count, mine, helpers, demote, work)
}

/// [`with_helper`] with the helper running `helper_start` before it takes an item.
fn with_helper_after<S: Send, R: Send>(
    count: usize,
    mine: &mut S,
    helpers: &mut S,
    helper_start: impl FnOnce() + Send,
    work: impl Fn(&mut S, usize, &AtomicBool) -> Option<R> + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let never = AtomicBool::new(false);
    let finished: Vec<Mutex<Option<R>>> = (0..count).map(|_| Mutex::new(None)).collect();
    let (work, next, stop, finished) = (&work, &next, &stop, &finished);
    std::thread::scope(|scope| {
        let helper = scope.spawn(move || {
            helper_start();
            while !stop.load(Ordering::Relaxed) {
                let item = next.fetch_add(1, Ordering::Relaxed);
                if item >= count {
                    break;
                }
                if let Some(result) = work(helpers, item, stop) {
                    if let Ok(mut slot) = finished[item].lock() {
                        *slot = Some(result);
                    }
                }
            }
        });
        let mut results: Vec<Option<R>> = (0..count).map(|_| None).collect();
        loop {
            let item = next.fetch_add(1, Ordering::Relaxed);
            if item >= count {
                break;
            }
            results[item] = work(mine, item, &never);
        }
        for (item, result) in results.iter_mut().enumerate() {
            if result.is_none() {
                // Taken by the helper: its result if it is there (and not being stored right
                // now), else this thread's own.
                let theirs = finished[item]
                    .try_lock()
                    .ok()
                    .and_then(|mut slot| slot.take());
                *result = theirs.or_else(|| work(mine, item, &never));
            }
        }
        stop.store(true, Ordering::Relaxed);
        helper.join().expect("the helper thread panicked");
        results
            .into_iter()
            .map(|r| r.expect("work with `stop` unset gives a result"))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn every_item_has_its_result_in_order_whoever_computed_it() {
        for count in [0, 1, 2, 16, 100] {
            let (mut mine, mut helpers) = (0usize, 0usize);
            let results = with_helper(count, &mut mine, &mut helpers, |calls, item, _| {
                *calls += 1;
                Some(item * item)
            });
            assert_eq!(results, (0..count).map(|i| i * i).collect::<Vec<_>>());
            // An item is computed by the helper, by this thread, or by both (one the helper had
            // taken and not finished when this thread ran out), never by neither.
            assert!(mine + helpers >= count, "{mine} + {helpers} < {count}");
            assert!(mine <= count && helpers <= count);
        }
    }

    #[test]
    fn a_helper_that_gets_no_core_leaves_every_item_to_the_caller() {
        let caller = std::thread::current().id();
        let (done, wait) = std::sync::mpsc::channel::<()>();
        let (mut mine, mut helpers) = (0usize, 0usize);
        // The helper gets going only once the caller has every result.
        let results = with_helper_after(
            40,
            &mut mine,
            &mut helpers,
            move || {
                let _ = wait.recv();
            },
            |calls, item, _| {
                assert_eq!(std::thread::current().id(), caller, "the helper ran {item}");
                *calls += 1;
                if item == 39 {
                    let _ = done.send(());
                }
                Some(item)
            },
        );
        assert_eq!(results, (0..40).collect::<Vec<_>>());
        assert_eq!((mine, helpers), (40, 0));
    }

    #[test]
    fn an_item_the_helper_is_still_computing_is_computed_by_the_caller_too() {
        // The helper holds the first item it takes until it is stopped, and the caller lets it
        // take one before it goes on: the caller computes that item too instead of waiting,
        // and the helper, once stopped, gives up on it.
        let caller = std::thread::current().id();
        let (took, taken) = std::sync::mpsc::channel::<()>();
        let taken = Mutex::new(taken);
        let (mut mine, mut helpers) = (Vec::new(), Vec::new());
        let results = with_helper_after(
            8,
            &mut mine,
            &mut helpers,
            || {},
            |seen: &mut Vec<usize>, item, stop| {
                seen.push(item);
                if std::thread::current().id() != caller {
                    let _ = took.send(());
                    while !stop.load(Ordering::Relaxed) {
                        std::thread::yield_now();
                    }
                    return None;
                }
                if seen.len() == 1 {
                    let waited = taken.lock().unwrap().recv_timeout(Duration::from_secs(60));
                    assert!(waited.is_ok(), "the helper took no item");
                }
                Some(item + 100)
            },
        );
        assert_eq!(results, (100..108).collect::<Vec<_>>());
        assert_eq!(helpers.len(), 1, "the helper held one item: {helpers:?}");
        let mut all = mine.clone();
        all.sort_unstable();
        assert_eq!(
            all,
            (0..8).collect::<Vec<_>>(),
            "the caller computed every item"
        );
    }
}
