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

/// Pre-grasp distance back along the approach, m (the paper: 6 cm): where the hand goes before
/// its linear approach.
pub const PRE_GRASP_M: f64 = 0.06;
/// Lift height after closing, m (the paper: success = lifted 10 cm and held).
pub const LIFT_M: f64 = 0.10;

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

/// Points on the surfaces of the palm and both fingers at `opening`, spaced at most `spacing`
/// apart, in the grasp frame (for the TSDF collision check). The boxes' interiors are left out:
/// an obstacle thicker than the spacing cannot lie inside a box without crossing its surface.
pub fn hand_points(opening: f64, spacing: f64) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for b in [PALM, finger(opening, 1.0), finger(opening, -1.0)] {
        box_points(&b, spacing, &mut out);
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
