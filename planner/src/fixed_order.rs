//! The provisional fixed-order policy: no information gain. It starts at the candidate closest
//! (by central angle) to the camera, keeps it until the camera is within the reached tolerance,
//! then moves on to the next in index order, wrapping around.

use crate::candidates::ViewSphere;
use nalgebra::{Isometry3, Vector3};

/// The policy's state within one episode.
#[derive(Debug, Clone, Default)]
pub struct FixedOrder {
    current: Option<usize>,
}

impl FixedOrder {
    /// Forgets the episode.
    pub fn reset(&mut self) {
        self.current = None;
    }

    /// The candidate to go to, given the camera position.
    pub fn choose(
        &mut self,
        sphere: &ViewSphere,
        candidates: &[Isometry3<f64>],
        camera: &Vector3<f64>,
        tolerance: f64,
    ) -> usize {
        let n = candidates.len();
        let current = *self.current.get_or_insert_with(|| {
            (0..n)
                .min_by(|&a, &b| {
                    let ca = sphere.central_angle(camera, &candidates[a].translation.vector);
                    let cb = sphere.central_angle(camera, &candidates[b].translation.vector);
                    ca.total_cmp(&cb)
                })
                .unwrap_or(0)
        });
        if (candidates[current].translation.vector - camera).norm() <= tolerance {
            self.current = Some((current + 1) % n);
        }
        self.current.unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::config::PlannerConfig;

    #[test]
    fn starts_nearest_and_advances_once_reached() {
        let s = ViewSphere::around_box([0.0; 3], [0.1, 0.1, 0.1], 0.3);
        let c = s.candidates(&PlannerConfig::default());
        let mut p = FixedOrder::default();
        let near_3 = c[3].translation.vector * 1.01;
        assert_eq!(p.choose(&s, &c, &near_3, 0.001), 3);
        assert_eq!(p.choose(&s, &c, &c[3].translation.vector, 0.001), 4);
        assert_eq!(
            p.choose(&s, &c, &near_3, 0.001),
            4,
            "stays until the next one is reached"
        );
    }
}
