//! The pairs of a grasp step and their approaches in the ranking's order, for the step's thread
//! and a helper thread that checks the pairs after it ahead of time.
//!
//! The step reads pair k's approaches only once no earlier pair has yielded a grasp, and it
//! usually stops at the first or second pair, so one thread checks pair by pair and never one
//! in vain. A helper ([`ApproachQueue::help`], started from the second pair on) and the step's
//! thread each check the next pair nobody has claimed; the step's thread reads the pairs in
//! order, and while the helper checks the one it needs, it checks a later one rather than wait
//! (the pairs in flight at the end are the waste). The helper gains where a core is
//! free: in the pipeline, the planner is done long before a step that checks many pairs. What
//! it checks beyond the pair that yields the grasp is wasted, and it stops within one pose once
//! the step ends ([`ApproachQueue::stop`]). A pair's approaches are the same whoever checks
//! them, and the step reads them in pair order, so the step is the same bit for bit with a
//! helper or without.

use crate::antipodal::Pair;
use crate::approach_check::Approaches;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, OnceLock};

/// How a pair's approaches are checked: `(pair, stop)`, `None` when `stop` was found set
/// (see [`crate::approach_check::ApproachCheck::of_pair_until`]).
pub trait CheckPair: Fn(&Pair, &AtomicBool) -> Option<Approaches> + Sync {}

impl<F: Fn(&Pair, &AtomicBool) -> Option<Approaches> + Sync> CheckPair for F {}

/// The candidates of one step (from the ranking `R`) and their approaches, shared by the step's
/// thread and a helper.
pub struct ApproachQueue<R> {
    ranked: Mutex<Ranked<R>>,
    /// Per candidate: its approaches, or `None` where the ranking had no such candidate.
    results: Vec<OnceLock<Option<Approaches>>>,
    /// The next candidate nobody has claimed.
    next: AtomicUsize,
    /// Set when the step is done: the helper stops.
    stop: AtomicBool,
    /// Set when the helper has returned (or panicked): nobody waits for it any more.
    helper_gone: AtomicBool,
    /// Guards the wait for a result of the helper.
    signal_lock: Mutex<()>,
    signal: Condvar,
}

/// The ranking and the candidates taken from it so far.
struct Ranked<R> {
    ranking: R,
    candidates: Vec<(Pair, f64)>,
    exhausted: bool,
}

impl<R: Iterator<Item = (Pair, f64)>> ApproachQueue<R> {
    /// The queue of up to `checks` candidates of `ranking`, most probable first.
    pub fn new(ranking: R, checks: usize) -> Self {
        Self {
            ranked: Mutex::new(Ranked {
                ranking,
                candidates: Vec::new(),
                exhausted: false,
            }),
            results: (0..checks).map(|_| OnceLock::new()).collect(),
            next: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            helper_gone: AtomicBool::new(false),
            signal_lock: Mutex::new(()),
            signal: Condvar::new(),
        }
    }

    /// Candidate `k` (taking it from the ranking if needed), `None` past the ranking's end.
    fn candidate(&self, k: usize) -> Option<(Pair, f64)> {
        let mut ranked = self.ranked.lock().unwrap_or_else(|e| e.into_inner());
        while ranked.candidates.len() <= k && !ranked.exhausted {
            match ranked.ranking.next() {
                Some(c) => ranked.candidates.push(c),
                None => ranked.exhausted = true,
            }
        }
        ranked.candidates.get(k).copied()
    }

    /// Candidate `k` and its approaches, `None` past the ranking's end or beyond `checks`. The
    /// step's thread calls it for k = 0, 1, 2, … in turn. While the helper checks k, this
    /// thread checks the next pair nobody has claimed rather than wait; it waits only when none
    /// is left.
    pub fn get(&self, k: usize, check: &impl CheckPair) -> Option<((Pair, f64), &Approaches)> {
        let slot = self.results.get(k)?;
        while slot.get().is_none() {
            let j = self.next.fetch_add(1, Ordering::AcqRel);
            match self.results.get(j) {
                Some(claimed) => {
                    let _ = claimed.set(self.check(j, check));
                }
                None => self.wait_for(k, check),
            }
        }
        let approaches = slot.get()?.as_ref()?;
        Some((self.candidate(k)?, approaches))
    }

    /// Candidate `k`'s approaches, checked here.
    fn check(&self, k: usize, check: &impl CheckPair) -> Option<Approaches> {
        let never = AtomicBool::new(false);
        self.candidate(k)
            .map(|(pair, _)| check(&pair, &never).expect("never stopped"))
    }

    /// Waits until the helper has checked candidate `k`, which it claimed; checks it here if
    /// the helper is gone without it.
    fn wait_for(&self, k: usize, check: &impl CheckPair) {
        let mut guard = self.signal_lock.lock().unwrap_or_else(|e| e.into_inner());
        while self.results[k].get().is_none() {
            if self.helper_gone.load(Ordering::Acquire) {
                drop(guard);
                let _ = self.results[k].set(self.check(k, check));
                return;
            }
            guard = self.signal.wait(guard).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn notify(&self) {
        let _guard = self.signal_lock.lock().unwrap_or_else(|e| e.into_inner());
        self.signal.notify_all();
    }

    /// The helper's work: checks the next unclaimed candidate, in turn, until the step stops or
    /// the candidates end.
    pub fn help(&self, check: &impl CheckPair) {
        /// Tells the step's thread that the helper is gone, however it returns.
        struct Gone<'q, R: Iterator<Item = (Pair, f64)>>(&'q ApproachQueue<R>);
        impl<R: Iterator<Item = (Pair, f64)>> Drop for Gone<'_, R> {
            fn drop(&mut self) {
                self.0.helper_gone.store(true, Ordering::Release);
                self.0.notify();
            }
        }
        let _gone = Gone(self);
        while !self.stop.load(Ordering::Acquire) {
            let k = self.next.fetch_add(1, Ordering::AcqRel);
            let Some(slot) = self.results.get(k) else {
                return;
            };
            let Some((pair, _)) = self.candidate(k) else {
                let _ = slot.set(None);
                return;
            };
            let Some(approaches) = check(&pair, &self.stop) else {
                // Stopped: the step no longer needs it.
                return;
            };
            let _ = slot.set(Some(approaches));
            self.notify();
        }
    }

    /// Ends the helper's work: it returns within one pose.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use std::sync::atomic::AtomicU32;

    /// `n` pairs, pair i with `first` = i.
    fn ranking(n: usize) -> impl Iterator<Item = (Pair, f64)> + Send {
        (0..n).map(|i| {
            let pair = Pair {
                first: i,
                second: i + 1,
                axis: Vector3::x(),
                width: 0.04,
            };
            (pair, 1.0 - i as f64 * 0.01)
        })
    }

    /// Approaches that name their pair (in `contact_rejected`).
    fn named(pair: &Pair) -> Approaches {
        let mut approaches = Approaches::default();
        approaches.contact_rejected = pair.first as u32;
        approaches
    }

    #[test]
    fn the_pairs_come_in_order_each_checked_once_whoever_checks_it() {
        for round in 0..50 {
            let queue = ApproachQueue::new(ranking(20), 25);
            let calls = AtomicU32::new(0);
            let check = |pair: &Pair, _stop: &AtomicBool| {
                calls.fetch_add(1, Ordering::Relaxed);
                Some(named(pair))
            };
            std::thread::scope(|scope| {
                let helper = scope.spawn(|| queue.help(&check));
                for k in 0..20 {
                    let ((pair, p), approaches) = queue.get(k, &check).expect("20 pairs");
                    assert_eq!(pair.first, k, "round {round}");
                    assert_eq!(p, 1.0 - k as f64 * 0.01);
                    assert_eq!(approaches.contact_rejected, k as u32);
                }
                // The ranking has ended.
                assert!(queue.get(20, &check).is_none());
                queue.stop();
                helper.join().unwrap();
            });
            assert_eq!(calls.load(Ordering::Relaxed), 20, "round {round}");
        }
    }

    #[test]
    fn a_pair_the_helper_claimed_and_dropped_is_checked_by_the_step() {
        let queue = ApproachQueue::new(ranking(6), 6);
        let check = |pair: &Pair, _stop: &AtomicBool| Some(named(pair));
        let failing = |_: &Pair, _: &AtomicBool| -> Option<Approaches> {
            panic!("the helper fails on its first pair")
        };
        std::thread::scope(|scope| {
            // The helper claims pair 0 and panics on it.
            let helper = scope.spawn(|| queue.help(&failing));
            assert!(helper.join().is_err());
            for k in 0..6 {
                let ((pair, _), approaches) = queue.get(k, &check).expect("6 pairs");
                assert_eq!((pair.first, approaches.contact_rejected), (k, k as u32));
            }
        });
    }

    #[test]
    fn a_stopped_helper_claims_nothing_and_a_stop_within_a_pair_leaves_it_unset() {
        let queue = ApproachQueue::new(ranking(4), 4);
        let check = |pair: &Pair, _stop: &AtomicBool| Some(named(pair));
        assert!(queue.get(0, &check).is_some());
        queue.stop();
        queue.help(&check);
        assert_eq!(queue.next.load(Ordering::Relaxed), 1);
        // A check that finds the flag set returns nothing: the pair stays unset.
        let queue = ApproachQueue::new(ranking(4), 4);
        let stopping = |_: &Pair, stop: &AtomicBool| {
            stop.store(true, Ordering::Release);
            None
        };
        queue.help(&stopping);
        assert!(queue.results[0].get().is_none());
        assert!(queue.helper_gone.load(Ordering::Acquire));
    }
}
