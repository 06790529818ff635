use iceoryx2::prelude::ZeroCopySend;

/// The header every message starts with: which episode, which sample, when in world time, and
/// when on the wall clock it was sent (for latency only).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct Header {
    /// Episode identifier, set by the sim at reset; 0 before the first episode.
    pub episode: u32,
    /// Explicit padding; always 0.
    pub reserved: u32,
    /// Sequence number of this stream, strictly increasing within an episode.
    pub seq: u64,
    /// World time in nanoseconds since the episode's reset.
    pub world_time_ns: u64,
    /// `CLOCK_MONOTONIC` at send time, nanoseconds; for latency measurement only.
    pub sent_mono_ns: u64,
}
