//! The TSDF collision check and the pose choice (paper §VIII, eq. 21).
//!
//! For a pair with centre c and axis p, the candidate poses put the grasp frame's origin at c
//! with y = p and the approach z on the upper semicircle perpendicular to p, 10° apart (19
//! poses, both ends included); "upper" means the approach has no upward component. The hand
//! (palm and fingers open at the largest opening) is a set of points at about the voxel spacing.
//! A pose is discarded when any point falls in an unobserved voxel or at negative SDF (ours:
//! closer than a clearance, with μ̂ interpolated near surfaces); of the rest the one with the
//! largest sum of SDF values wins. Points outside the grid count as free
//! at the truncation distance (the map covers the workspace around the target).

use crate::sample::{read, Reading};
use nalgebra::{Isometry3, Point3, Vector3};
use pcag_core::map_view::MapView;

/// Angle between neighbouring approach directions, degrees (paper: 10).
pub const APPROACH_STEP_DEG: f64 = 10.0;

/// The hand as points in the grasp frame.
#[derive(Debug, Clone)]
pub struct HandPoints {
    points: Vec<Vector3<f64>>,
}

impl HandPoints {
    /// The palm and both fingers at `opening`, points at most `spacing` apart; finger points
    /// first (they meet obstacles first, and a colliding pose stops at its first bad point).
    pub fn new(opening: f64, spacing: f64) -> Self {
        let mut points: Vec<Vector3<f64>> = pcag_core::hand::hand_points(opening, spacing)
            .into_iter()
            .map(Vector3::from)
            .collect();
        let palm = pcag_core::hand::PALM;
        let in_palm =
            |p: &Vector3<f64>| (0..3).all(|a| (p[a] - palm.centre[a]).abs() <= palm.half[a] + 1e-9);
        points.sort_by_key(|p| in_palm(p));
        Self { points }
    }

    /// The points.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }
}

/// The grasp frame at `centre` with closing axis `axis` and approach `approach`. The closing
/// axis's sign is free for a parallel gripper; y is chosen not to point up, which keeps the
/// eye-in-hand camera (mounted on the hand's −y side) above the grasp rather than under it.
pub fn grasp_pose(
    centre: &Vector3<f64>,
    axis: &Vector3<f64>,
    approach: &Vector3<f64>,
) -> Isometry3<f64> {
    let z = approach.normalize();
    let across = axis - z * axis.dot(&z);
    let closing = if across.z > 0.0 { -across } else { across };
    pcag_core::hand::grasp_frame(centre, &z, &closing)
}

/// The approach directions on the upper semicircle perpendicular to `axis`.
pub fn approach_directions(axis: &Vector3<f64>) -> Vec<Vector3<f64>> {
    let p = axis.normalize();
    let down = -Vector3::z();
    let mut d = down - p * down.dot(&p);
    if d.norm() < 1e-6 {
        // A vertical axis: every perpendicular approach is horizontal; start from x.
        d = Vector3::x() - p * p.x;
    }
    let d = d.normalize();
    let e = p.cross(&d);
    let n = (180.0 / APPROACH_STEP_DEG).round() as usize;
    (0..=n)
        .map(|i| {
            let theta = (-90.0 + APPROACH_STEP_DEG * i as f64).to_radians();
            d * theta.cos() + e * theta.sin()
        })
        .collect()
}

/// The score of eq. 21 for the hand at `pose`, `None` when it collides or touches unknown space.
/// A point collides where μ̂ < `clearance`; within a voxel of that, μ̂ is interpolated at the
/// point itself (see [`read`]).
pub fn pose_score(
    map: &MapView,
    hand: &HandPoints,
    pose: &Isometry3<f64>,
    clearance: f64,
) -> Option<f64> {
    let g = map.geometry();
    let near = clearance + g.voxel_size;
    let mut sum = 0.0;
    for p in hand.points() {
        let w = pose * Point3::from(*p);
        let mu = match read(map, &w.coords, near) {
            Reading::Outside => g.truncation,
            Reading::Unobserved => return None,
            Reading::Mu(mu) => mu,
        };
        if mu < clearance {
            return None;
        }
        sum += mu;
    }
    Some(sum)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn approaches_are_perpendicular_to_the_axis_and_never_point_up() {
        for axis in [
            Vector3::x(),
            Vector3::new(1.0, 1.0, 0.3).normalize(),
            Vector3::z(),
        ] {
            let dirs = approach_directions(&axis);
            assert_eq!(dirs.len(), 19);
            for d in &dirs {
                assert!(d.dot(&axis).abs() < 1e-9);
                assert!(d.z <= 1e-9, "{d:?} points up");
                assert!((d.norm() - 1.0).abs() < 1e-9);
            }
            for w in dirs.windows(2) {
                assert!((w[0].angle(&w[1]).to_degrees() - 10.0).abs() < 1e-6);
            }
        }
        // A horizontal axis: the middle approach is straight down.
        assert!((approach_directions(&Vector3::x())[9] + Vector3::z()).norm() < 1e-9);
    }
}
