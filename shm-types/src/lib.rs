//! The vocabulary of pcag.
//!
//! Every message that crosses a process boundary lives here as a `#[repr(C)]`, fixed-capacity,
//! [`iceoryx2::prelude::ZeroCopySend`] type whose iceoryx2 type name carries a version, so that
//! binaries built from different revisions refuse to connect instead of misreading each other.
//! Besides the messages this crate holds what every process shares: the service names and their
//! QoS ([`services`]), the voxel-grid block layout ([`grid`]), the configuration ([`config`]), and
//! the thin process plumbing built on iceoryx2 ([`ipc`], [`latency`], [`signals`]).

pub mod config;
pub mod grid;
pub mod hand;
pub mod ipc;
pub mod latency;
pub mod map_view;
pub mod messages;
pub mod pose;
pub mod sensor;
pub mod services;
pub mod signals;
pub mod stage;
pub mod time;

pub use messages::*;
pub use pose::Pose;
