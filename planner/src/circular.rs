//! The circular-trajectory baseline: no information gain. The camera goes round one ring of
//! waypoints on the view sphere: it starts at the waypoint closest (by central angle) to the
//! camera, keeps it until the camera is within the reached tolerance, then moves on to the next
//! in azimuth order, wrapping around.

use crate::candidates::ViewSphere;
use nalgebra::{Isometry3, Vector3};

/// The baseline's state within one episode.
#[derive(Debug, Clone, Default)]
pub struct Circular {
    current: Option<usize>,
}

impl Circular {
    /// Forgets the episode.
    pub fn reset(&mut self) {
        self.current = None;
    }

    /// The waypoint to go to, given the camera position.
    pub fn choose(
        &mut self,
        sphere: &ViewSphere,
        waypoints: &[Isometry3<f64>],
        camera: &Vector3<f64>,
        tolerance: f64,
    ) -> usize {
        let n = waypoints.len();
        let current = *self.current.get_or_insert_with(|| {
            (0..n)
                .min_by(|&a, &b| {
                    let ca = sphere.central_angle(camera, &waypoints[a].translation.vector);
                    let cb = sphere.central_angle(camera, &waypoints[b].translation.vector);
                    ca.total_cmp(&cb)
                })
                .unwrap_or(0)
        });
        if (waypoints[current].translation.vector - camera).norm() <= tolerance {
            self.current = Some((current + 1) % n);
        }
        self.current.unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_nearest_and_advances_once_reached() {
        let s = ViewSphere::around_box([0.0; 3], [0.1, 0.1, 0.1], 0.3);
        let c = s.ring(30.0, 8);
        let mut p = Circular::default();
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
