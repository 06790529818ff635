//! The pcag command line as a library: argument parsing ([`cli`]), starting and supervising
//! the stage processes ([`supervisor`]) with the CPUs kept out of deep idle states on request
//! ([`idle_latency`]), driving episodes and watching their progress
//! ([`episodes`], [`progress`]), the run folder's documents ([`report`], [`trace`]), and the
//! run's report with its plots and tables ([`run_report`], [`plots`], [`stats`],
//! [`update_spans`]), the benchmark of policies over many episodes ([`bench`]), and soak runs
//! under faults ([`soak`]).

pub mod bench;
pub mod cli;
pub mod episodes;
pub mod host_cpu;
pub mod idle_latency;
pub mod map_export;
pub mod plots;
pub mod policy_breakdown;
pub mod progress;
pub mod report;
pub mod restart_budget;
pub mod run_report;
pub mod soak;
pub mod stats;
pub mod supervisor;
pub mod trace;
pub mod update_spans;
