//! The wire vocabulary of pcag: every message that crosses a process boundary.
//!
//! Each message is a `#[repr(C)]`, fixed-capacity, [`iceoryx2::prelude::ZeroCopySend`] type
//! whose iceoryx2 type name carries a version, so that binaries built from different revisions
//! refuse to connect instead of misreading each other. Beside the messages: rigid poses as
//! plain arrays ([`pose`]), the voxel-grid block layout of the map ([`grid`]) and which of its
//! blocks are free space at the truncation ([`truncated`]), the service
//! names and their QoS ([`services`]), and world time with the policy clock ([`time`]).
//!
//! Where the rest lives: configuration in `config`, pose maths, the Panda hand, the sensor
//! models and map queries in `pcag_core`, process plumbing (ports, heartbeats, latency
//! histograms, signals, the stage runner) in `runtime`.

#[macro_use]
mod wire_enum;

pub mod grid;
pub mod messages;
pub mod pose;
pub mod services;
pub mod time;
pub mod truncated;

pub use messages::*;
pub use pose::Pose;
