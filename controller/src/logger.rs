//! The control loop's logger: the loop hands one small record per tick over a bounded channel
//! and never blocks or allocates for it; a separate thread turns records into latency
//! histograms. A record that finds the channel full is dropped and counted.
//!
//! The logger thread sleeps [`DRAIN_PERIOD`] between drains instead of waiting on the channel:
//! a receiver blocked in `recv` makes every send wake it (a futex call in the loop's cycle and a
//! context switch a tick, 500–1000 a second), while a sleeping one is never woken by a send.

use crossbeam_channel::{bounded, Receiver, Sender, TryRecvError, TrySendError};
use runtime::latency::LatencyRecorder;
use std::thread::JoinHandle;
use std::time::Duration;

/// Records the channel holds: about 2 s at 1 kHz, so a logger descheduled for a while loses
/// nothing.
pub const CHANNEL_CAPACITY: usize = 2048;

/// How long the logger thread sleeps between drains: 25 records at 1 kHz, a small part of
/// [`CHANNEL_CAPACITY`].
pub const DRAIN_PERIOD: Duration = Duration::from_millis(25);

/// What one control tick reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickRecord {
    /// Real time: how late the timer woke, ns (`None` in lockstep).
    pub wake_late_ns: Option<u64>,
    /// Time from wake-up (or the state's arrival) to the command sent, ns.
    pub tick_ns: u64,
    /// Age of the newest RobotState when it was received, ns (`None` if none arrived).
    pub state_latency_ns: Option<u64>,
    /// On an arm, the differential IK's step for the command sent, ns.
    pub ik_ns: Option<u64>,
    /// World time from the capture of the frame the followed plan came from to the state the
    /// command answers, ns: the age of the plan the command acts on.
    pub plan_age_ns: Option<u64>,
}

/// Indices of the controller's histograms.
const STATE_LATENCY: usize = 0;
const TICK: usize = 1;
const PERIOD_JITTER: usize = 2;
const IK_STEP: usize = 3;
const PLAN_AGE: usize = 4;

/// Every record of `receiver` until its sender is gone, taken in drains `period` apart: the
/// thread never waits on the channel itself, so a send never has to wake it.
fn drained_every<T>(receiver: &Receiver<T>, period: Duration) -> impl Iterator<Item = T> + '_ {
    // `Disconnected` comes only once the channel is empty too: nothing sent is lost.
    std::iter::from_fn(move || loop {
        match receiver.try_recv() {
            Ok(record) => return Some(record),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) => std::thread::sleep(period),
        }
    })
}

/// The loop's end of the logger.
pub struct TickLogger {
    sender: Option<Sender<TickRecord>>,
    thread: Option<JoinHandle<LatencyRecorder>>,
    dropped: u64,
}

impl TickLogger {
    /// Starts the logger thread for a loop of period `period_ns` (the period jitter counts
    /// the cycles a late wake-up swallowed, see `LatencyRecorder::record_periodic_us`).
    pub fn start(period_ns: u64) -> std::io::Result<Self> {
        let (sender, receiver) = bounded::<TickRecord>(CHANNEL_CAPACITY);
        let thread = std::thread::Builder::new()
            .name("controller-log".into())
            .spawn(move || {
                let mut latency = LatencyRecorder::new(
                    "controller",
                    &[
                        "state_latency",
                        "tick",
                        "period_jitter",
                        "ik_step",
                        "plan_age",
                    ],
                );
                for r in drained_every(&receiver, DRAIN_PERIOD) {
                    if let Some(ns) = r.state_latency_ns {
                        latency.record_us(STATE_LATENCY, ns / 1000);
                    }
                    latency.record_us(TICK, r.tick_ns / 1000);
                    if let Some(ns) = r.wake_late_ns {
                        latency.record_periodic_us(PERIOD_JITTER, ns / 1000, period_ns / 1000);
                    }
                    if let Some(ns) = r.ik_ns {
                        latency.record_us(IK_STEP, ns / 1000);
                    }
                    if let Some(ns) = r.plan_age_ns {
                        latency.record_us(PLAN_AGE, ns / 1000);
                    }
                }
                latency
            })?;
        Ok(Self {
            sender: Some(sender),
            thread: Some(thread),
            dropped: 0,
        })
    }

    /// Hands a record to the logger without blocking; a full channel drops it (counted).
    #[inline]
    pub fn log(&mut self, record: TickRecord) {
        if let Some(sender) = &self.sender {
            if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) =
                sender.try_send(record)
            {
                self.dropped += 1;
            }
        }
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Stops the logger thread once it has drained the channel and returns its histograms.
    pub fn finish(mut self) -> Option<LatencyRecorder> {
        self.sender = None;
        self.thread.take()?.join().ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_record_sent_reaches_the_histograms() {
        let mut log = TickLogger::start(1_000_000).unwrap();
        for k in 0..1000u64 {
            log.log(TickRecord {
                wake_late_ns: (k % 2 == 0).then_some(5_000),
                tick_ns: 20_000,
                state_latency_ns: Some(3_000),
                ik_ns: (k % 4 == 0).then_some(2_000),
                plan_age_ns: Some(150_000_000),
            });
            if k % 200 == 0 {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
        let dropped = log.dropped();
        let latency = log.finish().unwrap();
        let tick = latency.histogram(TICK).unwrap();
        assert_eq!(tick.len() + dropped, 1000);
        let jitter = latency.histogram(PERIOD_JITTER).unwrap();
        assert_eq!(jitter.value_at_quantile(0.5), 5);
        let ik = latency.histogram(IK_STEP).unwrap();
        assert_eq!(ik.value_at_quantile(0.5), 2);
        assert!(ik.len() <= 250);
        let age = latency.histogram(PLAN_AGE).unwrap();
        assert_eq!(age.len() + dropped, 1000);
    }

    #[test]
    fn the_drains_take_every_record_in_order_and_end_only_once_the_sender_is_gone_and_all_taken() {
        let (sender, receiver) = bounded::<u32>(64);
        let producer = std::thread::spawn(move || {
            for k in 0..500u32 {
                // A full channel waits for the next drain: nothing is dropped here.
                sender.send(k).unwrap();
                if k % 50 == 0 {
                    std::thread::sleep(Duration::from_millis(3));
                }
            }
            // Gone with records still queued: they are taken before the end.
        });
        let got: Vec<u32> = drained_every(&receiver, Duration::from_millis(2)).collect();
        producer.join().unwrap();
        assert_eq!(got, (0..500).collect::<Vec<_>>());
    }
}
