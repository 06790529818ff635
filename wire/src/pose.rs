//! Rigid poses as plain arrays, so that they can cross process boundaries.
//!
//! nalgebra types cannot implement `ZeroCopySend`; [`Pose`] is the wire form and converts to and
//! from [`nalgebra::Isometry3`] at the edges.

use iceoryx2::prelude::ZeroCopySend;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// How far a quaternion's norm may stray from 1 before a pose counts as non-rigid.
pub const RIGID_NORM_TOLERANCE: f64 = 1e-3;

/// A rigid transform: translation in metres and a unit quaternion in (x, y, z, w) order.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct Pose {
    /// Translation in metres.
    pub position: [f64; 3],
    /// Rotation as a unit quaternion, (x, y, z, w).
    pub orientation_xyzw: [f64; 4],
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        position: [0.0; 3],
        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
    };

    /// Converts from nalgebra.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let q = iso.rotation.quaternion();
        Self {
            position: [iso.translation.x, iso.translation.y, iso.translation.z],
            orientation_xyzw: [q.i, q.j, q.k, q.w],
        }
    }

    /// Converts to nalgebra. The quaternion is renormalised; check [`Pose::is_rigid`] first on
    /// untrusted input.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let [x, y, z, w] = self.orientation_xyzw;
        Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        )
    }

    /// Converts to nalgebra without renormalising: the exact inverse of
    /// [`Pose::from_isometry`], for poses a process wrote itself (a restarted process resumes
    /// bit for bit). Untrusted input goes through [`Pose::to_isometry`].
    pub fn to_isometry_exact(&self) -> Isometry3<f64> {
        let [x, y, z, w] = self.orientation_xyzw;
        Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)),
        )
    }

    /// The translation as a vector.
    pub fn translation(&self) -> Vector3<f64> {
        Vector3::from(self.position)
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position
            .iter()
            .chain(&self.orientation_xyzw)
            .all(|v| v.is_finite())
    }

    /// True when the pose is finite and its quaternion has unit norm within
    /// [`RIGID_NORM_TOLERANCE`].
    pub fn is_rigid(&self) -> bool {
        let n2: f64 = self.orientation_xyzw.iter().map(|v| v * v).sum();
        self.is_finite() && (n2.sqrt() - 1.0).abs() <= RIGID_NORM_TOLERANCE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_through_nalgebra_preserves_the_transform() {
        let iso = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.3, 0.2, -0.1));
        let back = Pose::from_isometry(&iso).to_isometry();
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-12);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-12);
    }

    #[test]
    fn non_unit_or_non_finite_quaternions_are_not_rigid() {
        let mut p = Pose::IDENTITY;
        assert!(p.is_rigid());
        p.orientation_xyzw = [0.0, 0.0, 0.0, 1.1];
        assert!(!p.is_rigid());
        p.orientation_xyzw = [0.0, 0.0, 0.0, 1.0];
        p.position[1] = f64::NAN;
        assert!(!p.is_rigid());
    }
}
