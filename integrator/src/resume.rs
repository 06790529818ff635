//! How a restarted integrator comes back to exactly the state it would have had (lockstep).
//!
//! At start-up it asks the sim (event `INTEGRATOR_RESUME`) for the map of the newest released
//! policy frame, and ignores every frame until that map arrives on `MAP_RESTORE`. It loads the
//! map (μ, W, τ², v of every voxel, its counters and camera pose: the integrator's whole
//! state), then takes the frames after it, which the sim sends again. Copies of frames that
//! were queued before the re-sent ones are dropped without counting: they were sent before the
//! restore (an earlier `sent_mono_ns`; the monotonic clock is the machine's), so the counters
//! stay those of an integrator that never died. A restore with `frame_seq` 0 says that
//! no policy frame was released yet: start from the reset, every frame follows.

/// Where a resuming integrator stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resume {
    /// Not resuming: frames are admitted as they come.
    Off,
    /// Waiting for the restore of the current episode; frames are dropped.
    AwaitingMap,
    /// Restored: waiting for frame `next` sent after the restore (`sent_mono_ns` above
    /// `after_mono_ns`), dropping others.
    AwaitingFrame {
        /// The frame after the restored map.
        next: u64,
        /// When the restore was sent.
        after_mono_ns: u64,
    },
}

/// What to do with a received frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameAction {
    /// Admit it as usual.
    Admit,
    /// Drop it uncounted (it is in the restored map, or a copy of one that follows again).
    Drop,
}

/// What to do with a received restore.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestoreAction {
    /// Load the map (if `frame_seq` > 0) and wait for the frame after it.
    Load,
    /// A restore of an earlier episode: ignore it and ask again.
    AskAgain,
    /// Not waiting for one: ignore it.
    Ignore,
}

impl Resume {
    /// The frame with sequence `seq`, sent at `sent_mono_ns`, arrived.
    pub fn on_frame(&mut self, seq: u64, sent_mono_ns: u64) -> FrameAction {
        match *self {
            Self::Off => FrameAction::Admit,
            Self::AwaitingMap => FrameAction::Drop,
            Self::AwaitingFrame {
                next,
                after_mono_ns,
            } if seq == next && sent_mono_ns > after_mono_ns => {
                *self = Self::Off;
                FrameAction::Admit
            }
            Self::AwaitingFrame { .. } => FrameAction::Drop,
        }
    }

    /// A restore of `episode` holding frames up to `frame_seq`, sent at `sent_mono_ns`, arrived
    /// while the current episode is `current`.
    pub fn on_restore(
        &mut self,
        episode: u32,
        frame_seq: u64,
        sent_mono_ns: u64,
        current: u32,
    ) -> RestoreAction {
        if *self != Self::AwaitingMap {
            return RestoreAction::Ignore;
        }
        if episode < current {
            return RestoreAction::AskAgain;
        }
        *self = Self::AwaitingFrame {
            next: frame_seq + 1,
            after_mono_ns: sent_mono_ns,
        };
        RestoreAction::Load
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_wait_for_the_map_then_follow_it_in_order() {
        let mut r = Resume::AwaitingMap;
        // The history frame and frames queued before the restore.
        assert_eq!(r.on_frame(9, 100), FrameAction::Drop);
        assert_eq!(r.on_frame(10, 110), FrameAction::Drop);
        assert_eq!(r.on_restore(3, 6, 200, 3), RestoreAction::Load);
        // Copies queued before the restore, even the one that would be next, then the re-sent
        // 7, 8, ...
        assert_eq!(r.on_frame(7, 150), FrameAction::Drop);
        assert_eq!(r.on_frame(8, 160), FrameAction::Drop);
        assert_eq!(r.on_frame(8, 210), FrameAction::Drop);
        assert_eq!(r.on_frame(7, 220), FrameAction::Admit);
        assert_eq!(r, Resume::Off);
        assert_eq!(r.on_frame(8, 230), FrameAction::Admit);
    }

    #[test]
    fn a_restore_of_the_reset_takes_every_frame_from_the_first() {
        let mut r = Resume::AwaitingMap;
        assert_eq!(r.on_restore(2, 0, 50, 2), RestoreAction::Load);
        assert_eq!(r.on_frame(2, 60), FrameAction::Drop);
        assert_eq!(r.on_frame(1, 70), FrameAction::Admit);
    }

    #[test]
    fn an_old_restore_is_asked_again_and_a_late_one_ignored() {
        let mut r = Resume::AwaitingMap;
        assert_eq!(r.on_restore(1, 4, 10, 2), RestoreAction::AskAgain);
        assert_eq!(r, Resume::AwaitingMap);
        assert_eq!(r.on_restore(2, 4, 20, 2), RestoreAction::Load);
        assert_eq!(r.on_restore(2, 4, 30, 2), RestoreAction::Ignore);
        let mut off = Resume::Off;
        assert_eq!(off.on_restore(2, 4, 40, 2), RestoreAction::Ignore);
        assert_eq!(off.on_frame(1, 0), FrameAction::Admit);
    }
}
