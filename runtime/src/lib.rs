//! The process plumbing of pcag on iceoryx2, shared by every stage process and the launcher.
//!
//! - [`ipc`]: one node per process with the run's prefix; streams as publish-subscribe plus a
//!   wake-up event; in-place sending ([`ipc::Outbox`]), receiving ([`ipc::Inbox`]), bounded
//!   event waits.
//! - [`stage`]: heartbeats, the stage context, and the loop of a map consumer (planner, grasper).
//! - [`latency`]: HdrHistogram recorders with the same bounds in every process.
//! - [`frame_spans`]: when each process worked on each policy frame, for the run's report.
//! - [`signals`]: SIGINT/SIGTERM as a flag, death with the parent.
//! - [`clock`]: `CLOCK_MONOTONIC`, absolute sleeps, timer slack.
//! - [`realtime`]: locked memory, SCHED_FIFO and CPU pinning, each degrading with a warning.
//! - [`helper`]: a computation's items shared with a helper thread below the stages.
//! - [`prefault`]: a shared-memory segment faulted in at start.
//! - [`idle_latency`]: the CPUs kept out of deep idle states while a run lasts.

pub mod clock;
pub mod frame_spans;
pub mod helper;
pub mod idle_latency;
pub mod ipc;
pub mod latency;
pub mod prefault;
pub mod realtime;
pub mod signals;
pub mod stage;
