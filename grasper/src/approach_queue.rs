//! The pairs of a grasp step and their approaches in the ranking's order, for the step's thread
//! and a helper thread that checks the pairs after it ahead of time.
//!
//! The step reads pair k's approaches only once no earlier pair has yielded a grasp, and it
//! usually stops at the first or second pair, so one thread checks pair by pair and never one
//! in vain. A helper ([`ApproachQueue::help`], started from the second pair on) takes the next
//! pair nobody has claimed, in turn. The helper runs below the stages
//! ([`runtime::realtime::demote_to_helper`]): it gains where a core is idle (in the pipeline the
//! planner is done long before a step that checks many pairs) and never takes a core from a
//! stage, so it can wait long for a core. The step's thread therefore never waits for it:
//! - Only the step's thread takes candidates from the ranking, whose quadratures take a while
//!   under its lock: a helper holding that lock while a stage preempts it would stall the
//!   step (priority inversion). From the second pair on, the step ranks one candidate beyond
//!   the pair it checks, and the helper checks only candidates already ranked, sleeping until
//!   there is one.
//! - When the pair the step needs is the helper's and not done, the step checks the next
//!   unclaimed pair once (the helper is usually busy on the core beside it), and then the
//!   needed pair itself, stopping as soon as the helper finishes it.
//!
//! What either checks beyond the pair that yields the grasp is wasted, and the helper stops
//! within one pose once the step ends ([`ApproachQueue::stop`]). A pair's approaches are the
//! same whoever checks them, and the step reads them in pair order, so the step is the same
//! bit for bit with a helper or without.

use crate::antipodal::Pair;
use crate::approach_check::Approaches;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard, OnceLock};

/// How a pair's approaches are checked: `(pair, stop)`, `None` when `stop` was found set
/// (see [`crate::approach_check::ApproachCheck::of_pair_until`]).
pub trait CheckPair: Fn(&Pair, &AtomicBool) -> Option<Approaches> + Sync {}

impl<F: Fn(&Pair, &AtomicBool) -> Option<Approaches> + Sync> CheckPair for F {}

/// The candidates of one step (from the ranking `R`) and their approaches, shared by the step's
/// thread and a helper.
pub struct ApproachQueue<R> {
    ranked: Mutex<Ranked<R>>,
    /// Signalled when the step's thread has ranked more candidates, or stopped.
    more: Condvar,
    /// Candidates the step's thread ranks beyond the one it checks.
    ahead: usize,
    /// Per candidate: its approaches, or `None` where the ranking had no such candidate.
    results: Vec<OnceLock<Option<Approaches>>>,
    /// Per candidate: set once its result is (or the step is done), which stops whoever else
    /// checks it.
    done: Vec<AtomicBool>,
    /// The next candidate nobody has claimed.
    next: AtomicUsize,
    /// Set when the step is done: the helper stops.
    stop: AtomicBool,
    /// Pairs the step's thread checked while the helper had them.
    taken_over: AtomicUsize,
}

/// The ranking and the candidates taken from it so far.
struct Ranked<R> {
    ranking: R,
    candidates: Vec<(Pair, f64)>,
    exhausted: bool,
}

impl<R: Iterator<Item = (Pair, f64)>> ApproachQueue<R> {
    /// The queue of up to `checks` candidates of `ranking`, most probable first, for the step's
    /// thread alone (`helped` false) or with a helper ([`Self::help`]).
    pub fn new(ranking: R, checks: usize, helped: bool) -> Self {
        Self {
            ranked: Mutex::new(Ranked {
                ranking,
                candidates: Vec::new(),
                exhausted: false,
            }),
            more: Condvar::new(),
            ahead: usize::from(helped),
            results: (0..checks).map(|_| OnceLock::new()).collect(),
            done: (0..checks).map(|_| AtomicBool::new(false)).collect(),
            next: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            taken_over: AtomicUsize::new(0),
        }
    }

    /// The ranked candidates (a helper holds the lock only to look).
    fn ranked(&self) -> MutexGuard<'_, Ranked<R>> {
        self.ranked.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Candidate `k`, taking candidates from the ranking up to it if needed (the step's thread
    /// only), `None` past the ranking's end.
    fn candidate(&self, k: usize) -> Option<(Pair, f64)> {
        let mut ranked = self.ranked();
        let before = ranked.candidates.len();
        while ranked.candidates.len() <= k && !ranked.exhausted {
            match ranked.ranking.next() {
                Some(c) => ranked.candidates.push(c),
                None => ranked.exhausted = true,
            }
        }
        let candidate = ranked.candidates.get(k).copied();
        if ranked.candidates.len() > before || ranked.exhausted {
            drop(ranked);
            self.more.notify_all();
        }
        candidate
    }

    /// Candidate `k` and its approaches, `None` past the ranking's end or beyond `checks`. The
    /// step's thread calls it for k = 0, 1, 2, … in turn, and never waits for the helper: when
    /// the helper has k and is not done, this thread checks the next unclaimed pair once, then
    /// k itself until either finishes it.
    pub fn get(&self, k: usize, check: &impl CheckPair) -> Option<((Pair, f64), &Approaches)> {
        let slot = self.results.get(k)?;
        // Claimed before the helper is given the next candidate to take instead.
        let mine = slot.get().is_none()
            && self
                .next
                .compare_exchange(k, k + 1, Ordering::AcqRel, Ordering::Acquire)
                .is_ok();
        if k >= 1 {
            // From the second pair on, where a helper starts: ranked ahead for it (never
            // beyond `checks`).
            let _ = self.candidate((k + self.ahead).min(self.results.len() - 1));
        }
        if mine {
            let never = AtomicBool::new(false);
            self.finish(k, self.check(k, check, &never).expect("never stopped"));
        }
        let mut ahead = false;
        while slot.get().is_none() {
            // Every pair before k is done, so k is either the next unclaimed one or the helper's.
            if self
                .next
                .compare_exchange(k, k + 1, Ordering::AcqRel, Ordering::Acquire)
                .is_ok()
            {
                let never = AtomicBool::new(false);
                self.finish(k, self.check(k, check, &never).expect("never stopped"));
            } else if !ahead {
                ahead = true;
                let j = self.next.fetch_add(1, Ordering::AcqRel);
                if j < self.results.len() {
                    let never = AtomicBool::new(false);
                    self.finish(j, self.check(j, check, &never).expect("never stopped"));
                }
            } else {
                self.taken_over.fetch_add(1, Ordering::Relaxed);
                if let Some(result) = self.check(k, check, &self.done[k]) {
                    self.finish(k, result);
                }
            }
        }
        let approaches = slot.get()?.as_ref()?;
        Some((self.candidate(k)?, approaches))
    }

    /// Candidate `k`'s approaches (`Some(None)` past the ranking's end), checked here; `None`
    /// when `stop` was found set first.
    fn check(
        &self,
        k: usize,
        check: &impl CheckPair,
        stop: &AtomicBool,
    ) -> Option<Option<Approaches>> {
        match self.candidate(k) {
            Some((pair, _)) => check(&pair, stop).map(Some),
            None => Some(None),
        }
    }

    /// Stores candidate `k`'s result (the same whoever stores it first) and stops any other
    /// check of it.
    fn finish(&self, k: usize, result: Option<Approaches>) {
        let _ = self.results[k].set(result);
        self.done[k].store(true, Ordering::Release);
    }

    /// Pairs the step's thread checked while the helper had them (the helper's wait for a core
    /// did not hold the step up).
    pub fn taken_over(&self) -> usize {
        self.taken_over.load(Ordering::Relaxed)
    }

    /// The helper's work: checks the next unclaimed candidate that the step's thread has
    /// ranked, in turn, sleeping until there is one, until the step stops or the candidates
    /// end. Call it from a thread below the stages ([`runtime::realtime::demote_to_helper`]).
    pub fn help(&self, check: &impl CheckPair) {
        loop {
            let k = {
                let mut ranked = self.ranked();
                loop {
                    let k = self.next.load(Ordering::Acquire);
                    if self.stop.load(Ordering::Acquire) || k >= self.results.len() {
                        return;
                    }
                    if k < ranked.candidates.len() {
                        break k;
                    }
                    if ranked.exhausted {
                        return;
                    }
                    ranked = self.more.wait(ranked).unwrap_or_else(|e| e.into_inner());
                }
            };
            if self
                .next
                .compare_exchange(k, k + 1, Ordering::AcqRel, Ordering::Acquire)
                .is_err()
            {
                continue;
            }
            // Ranked already: `check` takes nothing from the ranking.
            if let Some(result) = self.check(k, check, &self.done[k]) {
                self.finish(k, result);
            }
        }
    }

    /// A guard that stops the helper ([`Self::stop`]) when dropped: also when the step's thread
    /// unwinds, so that a helper asleep for a candidate never holds the join up.
    pub fn stop_when_dropped(&self) -> StopWhenDropped<'_, R> {
        StopWhenDropped(self)
    }

    /// Ends the helper's work: it returns within one pose, or at once if it sleeps.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Release);
        for done in &self.done {
            done.store(true, Ordering::Release);
        }
        // Under the lock, so that a helper between its look and its sleep cannot miss it.
        drop(self.ranked());
        self.more.notify_all();
    }
}

/// Stops the queue's helper when dropped ([`ApproachQueue::stop_when_dropped`]).
pub struct StopWhenDropped<'a, R: Iterator<Item = (Pair, f64)>>(&'a ApproachQueue<R>);

impl<R: Iterator<Item = (Pair, f64)>> Drop for StopWhenDropped<'_, R> {
    fn drop(&mut self) {
        self.0.stop();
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
        let step = std::thread::current().id();
        for round in 0..50 {
            // Only the step's thread takes candidates from the ranking (a helper that panics
            // here fails the join below).
            let ranked_by_the_step =
                ranking(20).inspect(move |_| assert_eq!(std::thread::current().id(), step));
            let queue = ApproachQueue::new(ranked_by_the_step, 25, true);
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
            // Once each, and once more each pair the step took over from the helper.
            assert_eq!(
                calls.load(Ordering::Relaxed) as usize,
                20 + queue.taken_over(),
                "round {round}"
            );
        }
    }

    #[test]
    fn a_pair_the_helper_claimed_and_dropped_is_checked_by_the_step() {
        let queue = ApproachQueue::new(ranking(6), 6, true);
        let check = |pair: &Pair, _stop: &AtomicBool| Some(named(pair));
        let failing = |_: &Pair, _: &AtomicBool| -> Option<Approaches> {
            panic!("the helper fails on its first pair")
        };
        std::thread::scope(|scope| {
            // Pairs 0 and 1 checked, pair 2 ranked ahead: the helper claims it and panics.
            for k in 0..2 {
                assert!(queue.get(k, &check).is_some());
            }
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
        let queue = ApproachQueue::new(ranking(4), 4, true);
        let check = |pair: &Pair, _stop: &AtomicBool| Some(named(pair));
        assert!(queue.get(0, &check).is_some());
        queue.stop();
        queue.help(&check);
        assert_eq!(queue.next.load(Ordering::Relaxed), 1);
        // A check that finds the flag set returns nothing: the pair stays unset, and the
        // helper, asleep for a candidate the step never ranks, wakes at the stop.
        let queue = ApproachQueue::new(ranking(4), 4, true);
        let _ = queue.candidate(0);
        let stopping = |_: &Pair, stop: &AtomicBool| {
            stop.store(true, Ordering::Release);
            None
        };
        std::thread::scope(|scope| {
            let helper = scope.spawn(|| queue.help(&stopping));
            while queue.next.load(Ordering::Acquire) < 1 {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            queue.stop();
            helper.join().unwrap();
        });
        assert!(queue.results[0].get().is_none());
    }

    #[test]
    fn a_step_that_panics_still_wakes_its_sleeping_helper() {
        let queue = ApproachQueue::new(ranking(4), 4, true);
        let check = |pair: &Pair, _stop: &AtomicBool| Some(named(pair));
        // Without the guard the scope would wait for the helper for ever.
        let step = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            std::thread::scope(|scope| {
                let _stop = queue.stop_when_dropped();
                scope.spawn(|| queue.help(&check));
                std::thread::sleep(std::time::Duration::from_millis(20));
                panic!("the step fails before it ranks a candidate");
            })
        }));
        assert!(step.is_err());
        assert!(queue.stop.load(Ordering::Acquire));
    }

    #[test]
    fn a_helper_sleeps_until_the_step_ranks_a_candidate() {
        let queue = ApproachQueue::new(ranking(4), 4, true);
        let check = |pair: &Pair, _stop: &AtomicBool| Some(named(pair));
        std::thread::scope(|scope| {
            let helper = scope.spawn(|| queue.help(&check));
            std::thread::sleep(std::time::Duration::from_millis(20));
            // Nothing ranked yet: the helper has claimed nothing.
            assert_eq!(queue.next.load(Ordering::Acquire), 0);
            for k in 0..4 {
                let ((pair, _), approaches) = queue.get(k, &check).expect("4 pairs");
                assert_eq!((pair.first, approaches.contact_rejected), (k, k as u32));
            }
            assert!(queue.get(4, &check).is_none());
            queue.stop();
            helper.join().unwrap();
        });
    }

    #[test]
    fn a_helper_that_waits_for_a_core_does_not_hold_the_step_up() {
        let queue = ApproachQueue::new(ranking(6), 8, true);
        let (release, wait) = std::sync::mpsc::channel::<()>();
        let wait = Mutex::new(wait);
        let step = std::thread::current().id();
        // The helper's first pair never ends until the step is done (as if a stage took its
        // core all along); it then finds the pair done and gives it up.
        let check = |pair: &Pair, stop: &AtomicBool| {
            if std::thread::current().id() != step {
                let _ = wait.lock().unwrap().recv();
                if stop.load(Ordering::Acquire) {
                    return None;
                }
            }
            Some(named(pair))
        };
        std::thread::scope(|scope| {
            assert!(queue.get(0, &check).is_some());
            // Pair 1 ranked (as the step ranks ahead), for the helper to claim.
            let _ = queue.candidate(1);
            let helper = scope.spawn(|| queue.help(&check));
            // Until the helper has claimed pair 1.
            while queue.next.load(Ordering::Acquire) < 2 {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            for k in 1..6 {
                let ((pair, _), approaches) = queue.get(k, &check).expect("6 pairs");
                assert_eq!((pair.first, approaches.contact_rejected), (k, k as u32));
            }
            assert!(queue.get(6, &check).is_none());
            assert_eq!(queue.taken_over(), 1);
            queue.stop();
            drop(release);
            helper.join().unwrap();
        });
    }
}
