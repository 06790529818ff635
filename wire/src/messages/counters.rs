use iceoryx2::prelude::ZeroCopySend;

wire_enum! {
    /// Why an input was rejected; each kind has its own counter in [`Rejections`].
    pub enum RejectKind {
        /// A frame whose width/height differ from the configured camera or exceed the capacity.
        FrameSize = 0 => "frame_size",
        /// A frame with non-finite or non-positive intrinsics.
        FrameIntrinsics = 1 => "frame_intrinsics",
        /// A non-finite or non-rigid pose.
        NonFinitePose = 2 => "non_finite_pose",
        /// A sequence number out of order: not greater than the last one accepted (stale or
        /// repeated), or beyond any that exists yet (a plan of a frame not sent, a reply to a
        /// state not published).
        StaleSequence = 3 => "stale_sequence",
        /// A message from another episode than the current one.
        WrongEpisode = 4 => "wrong_episode",
        /// A command with a non-finite or out-of-range value (or an unknown action).
        NonFiniteCommand = 5 => "non_finite_command",
        /// A message whose declared counts exceed the capacity.
        BadCount = 6 => "bad_count",
        /// A depth frame whose capture time the robot's state history does not cover (older
        /// than its window, or newer than any state that came in time).
        PoseUnavailable = 7 => "pose_unavailable",
    }
}

/// Number of reject kinds (the length of [`Rejections::counts`]).
pub const REJECT_KINDS: usize = 8;

/// Counters of rejected inputs of one process within the current episode. Every message a
/// stage publishes carries its counters, so that the launcher can report them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct Rejections {
    /// Rejected messages by [`RejectKind`] index.
    pub counts: [u64; REJECT_KINDS],
    /// Depth pixels skipped as "no measurement" (NaN, ±inf, zero, negative) in accepted frames.
    pub invalid_pixels: u64,
    /// Commands clamped to a velocity, acceleration or workspace limit.
    pub clamps: u64,
    /// Safety stops (stale inputs) entered.
    pub stops: u64,
    /// Lockstep stalls: waits that outlasted `clock.lockstep_reply_timeout_s`, once per such
    /// period (the wait went on; nothing was skipped).
    pub timeouts: u64,
}

impl Rejections {
    /// Counts one rejection.
    pub fn reject(&mut self, kind: RejectKind) {
        self.counts[kind as usize] += 1;
    }

    /// The count of one kind.
    pub fn count(&self, kind: RejectKind) -> u64 {
        self.counts[kind as usize]
    }

    /// Total rejected messages.
    pub fn total_rejected(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Adds another process's counters.
    pub fn add(&mut self, other: &Rejections) {
        for (a, b) in self.counts.iter_mut().zip(other.counts) {
            *a += b;
        }
        self.invalid_pixels += other.invalid_pixels;
        self.clamps += other.clamps;
        self.stops += other.stops;
        self.timeouts += other.timeouts;
    }
}

// SAFETY: plain integers.
unsafe impl super::ZeroValid for Rejections {}
