//! Pose maths shared by the stages: the camera's look-at orientation and norm clamping for
//! speed and acceleration limits.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// `v` scaled down to norm `max` if it is longer, and whether it was (the speed and
/// acceleration limits of the controller and the simulated arm).
pub fn clamp_norm(v: Vector3<f64>, max: f64) -> (Vector3<f64>, bool) {
    let n = v.norm();
    if n > max {
        (v * (max / n), true)
    } else {
        (v, false)
    }
}

/// The camera pose (optical frame: z forward, x right, y down) at `eye` looking at `target`,
/// with the image's up direction as close to world +z as possible. Looking straight down, the
/// image's x is world +x.
pub fn look_at(eye: &Vector3<f64>, target: &Vector3<f64>) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let up = Vector3::z();
    let mut x = z.cross(&up);
    if x.norm() < 1e-6 {
        x = Vector3::x() - z * z.x;
    }
    let x = x.normalize();
    let y = z.cross(&x);
    let m = nalgebra::Matrix3::from_columns(&[x, y, z]);
    let rot = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m));
    Isometry3::from_parts(Translation3::from(*eye), rot)
}

#[cfg(test)]
mod look_at_tests {
    use super::*;

    #[test]
    fn optical_axis_points_at_the_target_and_image_y_points_down() {
        let eye = Vector3::new(0.3, -0.4, 0.5);
        let target = Vector3::new(0.0, 0.1, 0.05);
        let pose = look_at(&eye, &target);
        let z = pose.rotation * Vector3::z();
        assert!((z - (target - eye).normalize()).norm() < 1e-12);
        let y = pose.rotation * Vector3::y();
        assert!(y.z < 0.0, "image y points downwards in the world");
        let straight_down = look_at(&Vector3::new(0.0, 0.0, 1.0), &Vector3::zeros());
        assert!((straight_down.rotation * Vector3::z() + Vector3::z()).norm() < 1e-12);
    }
}
