//! A fixed-capacity queue of plans that releases a plan only once the robot state says plans of
//! its frame may be used (`RobotState::policy_seq`). In lockstep this makes the moment a plan
//! takes effect a function of world time alone; in real time `policy_seq` is
//! [`wire::POLICY_SEQ_ANY`] and every plan is used at once.

/// Capacity: plans arrive once per policy period and are released within one, so a few suffice.
pub const GATE_CAPACITY: usize = 8;

/// Plans of type `T` keyed by the frame sequence they were computed from.
#[derive(Debug, Clone)]
pub struct PlanGate<T: Copy> {
    slots: [Option<(u64, T)>; GATE_CAPACITY],
}

impl<T: Copy> Default for PlanGate<T> {
    fn default() -> Self {
        Self {
            slots: [None; GATE_CAPACITY],
        }
    }
}

impl<T: Copy> PlanGate<T> {
    /// Drops everything (episode reset).
    pub fn clear(&mut self) {
        self.slots = [None; GATE_CAPACITY];
    }

    /// Holds a plan; when full, the oldest plan is replaced.
    pub fn push(&mut self, seq: u64, plan: T) {
        let slot = self
            .slots
            .iter()
            .position(|s| s.is_none())
            .unwrap_or_else(|| {
                self.slots
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, s)| s.map_or(0, |(q, _)| q))
                    .map_or(0, |(i, _)| i)
            });
        self.slots[slot] = Some((seq, plan));
    }

    /// The newest sequence held, if any.
    pub fn newest_seq(&self) -> Option<u64> {
        self.slots.iter().flatten().map(|(q, _)| *q).max()
    }

    /// Drops the plans of frames after `newest_frame` (which cannot exist yet); returns how
    /// many.
    pub fn drop_beyond(&mut self, newest_frame: u64) -> usize {
        let mut dropped = 0;
        for s in &mut self.slots {
            if s.is_some_and(|(q, _)| q > newest_frame) {
                *s = None;
                dropped += 1;
            }
        }
        dropped
    }

    /// Takes the newest plan with sequence ≤ `allowed` and drops every older one; plans newer
    /// than `allowed` stay.
    pub fn release(&mut self, allowed: u64) -> Option<(u64, T)> {
        let newest = self
            .slots
            .iter()
            .flatten()
            .filter(|(q, _)| *q <= allowed)
            .max_by_key(|(q, _)| *q)
            .copied()?;
        for s in &mut self.slots {
            if s.is_some_and(|(q, _)| q <= newest.0) {
                *s = None;
            }
        }
        Some(newest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_are_held_until_allowed_and_the_newest_allowed_wins() {
        let mut g = PlanGate::default();
        g.push(3, 'a');
        g.push(6, 'b');
        g.push(9, 'c');
        assert_eq!(g.release(2), None);
        assert_eq!(g.release(7), Some((6, 'b')));
        assert_eq!(
            g.release(7),
            None,
            "older plans were dropped with the release"
        );
        assert_eq!(g.release(u64::MAX), Some((9, 'c')));
    }

    #[test]
    fn a_full_gate_replaces_the_oldest() {
        let mut g = PlanGate::default();
        for i in 0..GATE_CAPACITY as u64 + 2 {
            g.push(i, i);
        }
        assert_eq!(g.release(0), None);
        assert_eq!(g.release(1), None);
        assert_eq!(
            g.release(u64::MAX),
            Some((GATE_CAPACITY as u64 + 1, GATE_CAPACITY as u64 + 1))
        );
    }
}
