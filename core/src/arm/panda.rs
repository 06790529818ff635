//! The Franka Emika Panda: its published kinematic parameters and limits.
//!
//! Sources (facts, transcribed): Franka's "Robot and interface specifications" and "Control
//! parameters" pages (modified Denavit–Hartenberg table, joint and Cartesian limits for the
//! Panda, FE-3), and franka_description's URDF (Apache-2.0) for the hand's mounting angle and the
//! TCP. `assets/franka/panda_arm.urdf` holds the URDF joint origins so that the DH chain can be
//! checked against an independent description.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::hand::{HAND_IN_CAMERA, TCP_FROM_FLANGE};

/// Joints of the arm.
pub const DOF: usize = 7;

/// One row of a modified (Craig) Denavit–Hartenberg table: frame i from frame i−1 is
/// `RotX(alpha) · TransX(a) · RotZ(theta) · TransZ(d)`, where `a` and `alpha` belong to the
/// previous link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModifiedDh {
    /// Link length a_{i−1}, m.
    pub a: f64,
    /// Link offset d_i, m.
    pub d: f64,
    /// Link twist α_{i−1}, rad.
    pub alpha: f64,
}

const HALF_PI: f64 = std::f64::consts::FRAC_PI_2;

/// The Panda's joints 1…7 (Franka's published table).
pub const PANDA_DH: [ModifiedDh; DOF] = [
    ModifiedDh {
        a: 0.0,
        d: 0.333,
        alpha: 0.0,
    },
    ModifiedDh {
        a: 0.0,
        d: 0.0,
        alpha: -HALF_PI,
    },
    ModifiedDh {
        a: 0.0,
        d: 0.316,
        alpha: HALF_PI,
    },
    ModifiedDh {
        a: 0.0825,
        d: 0.0,
        alpha: HALF_PI,
    },
    ModifiedDh {
        a: -0.0825,
        d: 0.384,
        alpha: -HALF_PI,
    },
    ModifiedDh {
        a: 0.0,
        d: 0.0,
        alpha: HALF_PI,
    },
    ModifiedDh {
        a: 0.088,
        d: 0.0,
        alpha: HALF_PI,
    },
];

/// The flange from frame 7 (the table's last row, θ = 0).
pub const PANDA_FLANGE_D: f64 = 0.107;

/// The hand's rotation about the flange's z (franka_description's `panda_hand_joint`), rad.
pub const HAND_YAW_ON_FLANGE: f64 = -std::f64::consts::FRAC_PI_4;

/// Per-joint limits, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit, rad.
    pub q_min: [f64; DOF],
    /// Upper position limit, rad.
    pub q_max: [f64; DOF],
    /// Speed limit, rad/s.
    pub dq_max: [f64; DOF],
    /// Acceleration limit, rad/s².
    pub ddq_max: [f64; DOF],
    /// Jerk limit, rad/s³.
    pub dddq_max: [f64; DOF],
}

/// The Panda's published joint limits.
pub const PANDA_LIMITS: JointLimits = JointLimits {
    q_min: [
        -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
    ],
    q_max: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
    dq_max: [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100],
    ddq_max: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
    dddq_max: [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],
};

/// The Panda's published Cartesian limits of the end effector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianLimits {
    /// Translational speed, m/s.
    pub linear_speed: f64,
    /// Rotational speed, rad/s.
    pub angular_speed: f64,
    /// Translational acceleration, m/s².
    pub linear_accel: f64,
    /// Rotational acceleration, rad/s².
    pub angular_accel: f64,
}

/// Franka's values for the Panda.
pub const PANDA_CARTESIAN_LIMITS: CartesianLimits = CartesianLimits {
    linear_speed: 1.7,
    angular_speed: 2.5,
    linear_accel: 13.0,
    angular_accel: 25.0,
};

/// Franka's "ready" configuration: the hand points down in front of the base.
pub const PANDA_READY: [f64; DOF] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// The grasp frame (TCP between the finger pads) in the flange frame.
pub fn grasp_in_flange() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, TCP_FROM_FLANGE),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), HAND_YAW_ON_FLANGE),
    )
}

/// The camera's optical frame in the flange frame: the eye-in-hand mount of [`HAND_IN_CAMERA`]
/// (the hand-eye transform a calibration would give).
pub fn camera_in_flange() -> Isometry3<f64> {
    grasp_in_flange() * Translation3::from(-Vector3::from(HAND_IN_CAMERA))
}
