//! The Panda hand's geometry in the grasp frame, shared by the sim's physics and the grasper's
//! collision check.
//!
//! Grasp frame: origin at the TCP between the finger pads, z the approach direction, y the
//! closing direction. Dimensions are measured from Franka's published hand and finger meshes
//! (franka_description, Apache-2.0):
//! the hand body spans x ±0.032, y −0.104…0.100, z −0.026…0.066 m in the flange frame, the TCP
//! lies 0.1034 m from the flange, and each finger is 0.021 (x) × 0.026 (y) × 0.054 (z) m,
//! mounted at flange z = 0.0584 m and sliding 0…0.04 m along ±y.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Pre-grasp distance back along the approach, m: where the hand goes before its linear
/// approach. The paper uses 6 cm; ours is 10 cm, because the grasper checks this whole straight
/// approach while the transfer into the pre-grasp pose (from wherever the camera is) is not
/// checked, and at 6 cm that transfer still ended among the neighbours (it arrives sideways).
pub const PRE_GRASP_M: f64 = 0.10;
/// Lift height after closing, m (the paper: success = lifted 10 cm and held).
pub const LIFT_M: f64 = 0.10;

/// The eye-in-hand mount: the grasp frame's origin in the camera frame, m (same orientation:
/// the hand's approach z is the optical axis), so that the camera looks past the fingers.
pub const HAND_IN_CAMERA: [f64; 3] = [0.0, 0.05, 0.1];

/// The grasp frame of the hand whose camera is at `camera`.
pub fn hand_of_camera(camera: &Isometry3<f64>) -> Isometry3<f64> {
    camera * Translation3::from(Vector3::from(HAND_IN_CAMERA))
}

/// The transfer into the pre-grasp pose as the controller executes it: the position moves on
/// the straight segment from `start` to `goal`, the orientation turns (slerp) in proportion;
/// `s` ∈ [0, 1] is the fraction of the way.
pub fn transfer_pose(start: &Isometry3<f64>, goal: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    let p = start.translation.vector.lerp(&goal.translation.vector, s);
    let r = start
        .rotation
        .try_slerp(&goal.rotation, s, 1e-9)
        .unwrap_or(goal.rotation);
    Isometry3::from_parts(Translation3::from(p), r)
}

/// How far a point within `reach` (m) of the grasp frame's origin moves at most on the whole
/// transfer from `start` to `goal`, m: the shift plus `reach` times the turn.
pub fn transfer_path_length(start: &Isometry3<f64>, goal: &Isometry3<f64>, reach: f64) -> f64 {
    let shift = (goal.translation.vector - start.translation.vector).norm();
    shift + reach * start.rotation.angle_to(&goal.rotation)
}

/// Intermediate poses for checking a transfer: enough that no point within `reach` (m) of the
/// grasp frame's origin moves more than `step` (m) between neighbours.
pub fn transfer_samples(
    start: &Isometry3<f64>,
    goal: &Isometry3<f64>,
    reach: f64,
    step: f64,
) -> usize {
    (transfer_path_length(start, goal, reach) / step)
        .ceil()
        .max(1.0) as usize
}

/// Distance of the TCP from the flange along z, m.
pub const TCP_FROM_FLANGE: f64 = 0.1034;
/// Largest opening between the finger pads, m.
pub const MAX_OPENING: f64 = 0.08;

/// The grasp frame at `at` with approach direction `approach` (z) and closing direction
/// `closing` (y, made orthogonal to the approach), in the world.
pub fn grasp_frame(
    at: &Vector3<f64>,
    approach: &Vector3<f64>,
    closing: &Vector3<f64>,
) -> Isometry3<f64> {
    let z = approach.normalize();
    let y = (closing - z * closing.dot(&z)).normalize();
    let x = y.cross(&z);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(*at),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// An axis-aligned box in the grasp frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandBox {
    /// Centre, m.
    pub centre: [f64; 3],
    /// Half extents, m.
    pub half: [f64; 3],
}

/// The hand body (palm) in the grasp frame.
pub const PALM: HandBox = HandBox {
    centre: [0.0, -0.002, 0.020 - TCP_FROM_FLANGE],
    half: [0.032, 0.102, 0.046],
};

/// Finger size, m: x, y (thickness across the closing direction), z (length).
pub const FINGER_SIZE: [f64; 3] = [0.021, 0.026, 0.054];
/// Flange z of the finger base, m.
pub const FINGER_BASE_FROM_FLANGE: f64 = 0.0584;

/// One finger at a given opening: `side` +1 is the finger on +y, −1 on −y. Its inner face (the
/// pad) lies at y = side · opening / 2.
pub fn finger(opening: f64, side: f64) -> HandBox {
    let half = [
        0.5 * FINGER_SIZE[0],
        0.5 * FINGER_SIZE[1],
        0.5 * FINGER_SIZE[2],
    ];
    HandBox {
        centre: [
            0.0,
            side * (0.5 * opening + half[1]),
            FINGER_BASE_FROM_FLANGE + half[2] - TCP_FROM_FLANGE,
        ],
        half,
    }
}

impl HandBox {
    /// The volume this box sweeps when it moves `back` (m) along −z and returns: the box
    /// stretched by `back` towards −z (the hand's straight approach from the pre-grasp pose).
    pub fn swept_back(&self, back: f64) -> HandBox {
        let [x, y, z] = self.centre;
        let [hx, hy, hz] = self.half;
        HandBox {
            centre: [x, y, z - 0.5 * back],
            half: [hx, hy, hz + 0.5 * back],
        }
    }
}

/// Points on the surfaces of the palm and both fingers at `opening`, spaced at most `spacing`
/// apart, in the grasp frame (for the TSDF collision check). The boxes' interiors are left out:
/// an obstacle thicker than the spacing cannot lie inside a box without crossing its surface.
pub fn hand_points(opening: f64, spacing: f64) -> Vec<[f64; 3]> {
    swept_hand_points(opening, spacing, 0.0)
}

/// Points on the surfaces of the volume the palm and both fingers at `opening` sweep on a
/// straight approach of `back` m along +z into the grasp pose (each box stretched back by
/// `back`), spaced at most `spacing` apart, in the grasp frame.
pub fn swept_hand_points(opening: f64, spacing: f64, back: f64) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for b in [PALM, finger(opening, 1.0), finger(opening, -1.0)] {
        box_points(&b.swept_back(back), spacing, &mut out);
    }
    out
}

fn box_points(b: &HandBox, spacing: f64, out: &mut Vec<[f64; 3]>) {
    let n: Vec<usize> = (0..3)
        .map(|i| ((2.0 * b.half[i] / spacing).ceil() as usize).max(1))
        .collect();
    for i in 0..=n[0] {
        for j in 0..=n[1] {
            for k in 0..=n[2] {
                let t = [i, j, k];
                if (0..3).all(|a| t[a] != 0 && t[a] != n[a]) {
                    continue;
                }
                let p: Vec<f64> = (0..3)
                    .map(|a| b.centre[a] - b.half[a] + 2.0 * b.half[a] * t[a] as f64 / n[a] as f64)
                    .collect();
                out.push([p[0], p[1], p[2]]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fingertips_pass_the_tcp_by_nine_millimetres_and_the_pads_face_each_other() {
        let f = finger(0.06, 1.0);
        let tip = f.centre[2] + f.half[2];
        assert!((tip - 0.009).abs() < 1e-9, "tip at {tip}");
        assert!((f.centre[1] - f.half[1] - 0.03).abs() < 1e-12);
        let g = finger(0.06, -1.0);
        assert!((g.centre[1] + g.half[1] + 0.03).abs() < 1e-12);
        // The palm ends behind the TCP.
        const { assert!(PALM.centre[2] + PALM.half[2] < -0.03) };
    }

    #[test]
    fn the_transfer_moves_straight_and_turns_in_proportion() {
        let start = Isometry3::from_parts(
            Translation3::new(0.3, 0.0, 0.4),
            UnitQuaternion::from_euler_angles(0.2, 0.5, -0.3),
        );
        let goal = Isometry3::from_parts(
            Translation3::new(0.0, 0.1, 0.2),
            UnitQuaternion::from_euler_angles(-0.4, 0.1, 0.9),
        );
        assert!(
            (transfer_pose(&start, &goal, 0.0).translation.vector - start.translation.vector)
                .norm()
                < 1e-12
        );
        let end = transfer_pose(&start, &goal, 1.0);
        assert!(end.rotation.angle_to(&goal.rotation) < 1e-9);
        let half = transfer_pose(&start, &goal, 0.5);
        let turned = start.rotation.angle_to(&half.rotation);
        assert!((turned - 0.5 * start.rotation.angle_to(&goal.rotation)).abs() < 1e-9);
        let n = transfer_samples(&start, &goal, 0.2, 0.005);
        let length = transfer_path_length(&start, &goal, 0.2);
        assert_eq!(n, (length / 0.005).ceil() as usize);
        // Neighbouring samples move a point 0.2 m out by at most the step.
        let corner = nalgebra::Point3::new(0.0, 0.2, 0.0);
        for k in 0..n {
            let a = transfer_pose(&start, &goal, k as f64 / n as f64) * corner;
            let b = transfer_pose(&start, &goal, (k + 1) as f64 / n as f64) * corner;
            assert!((a - b).norm() <= 0.005 + 1e-9);
        }
    }

    #[test]
    fn a_swept_box_holds_the_box_at_every_point_of_the_approach() {
        let f = finger(0.08, 1.0);
        let s = f.swept_back(PRE_GRASP_M);
        let contains = |b: &HandBox, p: [f64; 3]| {
            (0..3).all(|a| (p[a] - b.centre[a]).abs() <= b.half[a] + 1e-12)
        };
        for k in 0..=10 {
            let back = PRE_GRASP_M * k as f64 / 10.0;
            for corner in 0..8 {
                let p: [f64; 3] = core::array::from_fn(|a| {
                    let sign = if corner >> a & 1 == 1 { 1.0 } else { -1.0 };
                    f.centre[a] + sign * f.half[a] - if a == 2 { back } else { 0.0 }
                });
                assert!(contains(&s, p), "corner {p:?} at {back} m back");
            }
        }
        // Nothing in front of the final pose or beside the box.
        assert!((s.centre[2] + s.half[2] - (f.centre[2] + f.half[2])).abs() < 1e-12);
        assert_eq!(&s.half[..2], &f.half[..2]);
        assert_eq!(
            hand_points(0.08, 0.005),
            swept_hand_points(0.08, 0.005, 0.0)
        );
    }

    #[test]
    fn hand_points_cover_every_box_at_the_spacing() {
        let pts = hand_points(0.08, 0.0075);
        for b in [PALM, finger(0.08, 1.0), finger(0.08, -1.0)] {
            let inside = pts
                .iter()
                .filter(|p| (0..3).all(|a| (p[a] - b.centre[a]).abs() <= b.half[a] + 1e-9))
                .count();
            assert!(inside >= 8, "corners at least");
        }
        // Neighbouring points are no farther apart than the spacing along any axis.
        let f = finger(0.08, 1.0);
        let zs: Vec<f64> = pts
            .iter()
            .filter(|p| (p[0] - f.centre[0] + f.half[0]).abs() < 1e-9 && p[1] > 0.04)
            .map(|p| p[2])
            .collect();
        let mut zs = zs;
        zs.sort_by(f64::total_cmp);
        zs.dedup();
        assert!(zs.windows(2).all(|w| w[1] - w[0] <= 0.0075 + 1e-9));
    }
}
