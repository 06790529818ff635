//! View candidates and the motion cost.

use config::PlannerConfig;
use nalgebra::{Isometry3, Vector3};
use pcag_core::geometry::look_at;

/// The view sphere: centre (target box centre) and radius (half the box height plus a margin,
/// which keeps the box beyond the camera's minimum range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSphere {
    /// Centre, world, m.
    pub centre: Vector3<f64>,
    /// Radius, m.
    pub radius: f64,
}

impl ViewSphere {
    /// The sphere of a target box.
    pub fn around_box(min: [f64; 3], max: [f64; 3], radius_margin: f64) -> Self {
        let centre = Vector3::from(core::array::from_fn::<f64, 3, _>(|i| {
            0.5 * (min[i] + max[i])
        }));
        Self {
            centre,
            radius: 0.5 * (max[2] - min[2]) + radius_margin,
        }
    }

    /// Candidate poses: for each polar angle (0 = above the centre) `azimuth_count` azimuths
    /// evenly spaced from 0, each on the sphere and looking at the centre.
    pub fn candidates(&self, config: &PlannerConfig) -> Vec<Isometry3<f64>> {
        config
            .polar_angles_deg
            .iter()
            .flat_map(|polar| self.ring(*polar, config.azimuth_count))
            .collect()
    }

    /// One ring of `count` poses at polar angle `polar_deg`, azimuths evenly spaced from 0.
    pub fn ring(&self, polar_deg: f64, count: u32) -> Vec<Isometry3<f64>> {
        let theta = polar_deg.to_radians();
        (0..count)
            .map(|k| {
                let phi = std::f64::consts::TAU * k as f64 / count as f64;
                self.pose_at(theta, phi)
            })
            .collect()
    }

    /// The pose on the sphere at polar angle `theta` and azimuth `phi` (rad), looking at the
    /// centre.
    pub fn pose_at(&self, theta: f64, phi: f64) -> Isometry3<f64> {
        let dir = Vector3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        );
        look_at(&(self.centre + dir * self.radius), &self.centre)
    }

    /// Central angle (rad) between two positions as seen from the centre (eq. 9): the motion
    /// cost along the sphere. The arccos argument is clamped, so rounding cannot give NaN.
    pub fn central_angle(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        let (da, db) = (a - self.centre, b - self.centre);
        let denom = da.norm() * db.norm();
        if denom <= 0.0 {
            return 0.0;
        }
        (da.dot(&db) / denom).clamp(-1.0, 1.0).acos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere() -> ViewSphere {
        ViewSphere::around_box([0.0, 0.0, 0.0], [0.06, 0.08, 0.12], 0.3)
    }

    #[test]
    fn candidates_lie_on_the_sphere_and_look_at_the_centre() {
        let s = sphere();
        let c = s.candidates(&PlannerConfig::default());
        assert_eq!(c.len(), 16);
        for pose in &c {
            let p = pose.translation.vector;
            assert!(((p - s.centre).norm() - s.radius).abs() < 1e-12);
            let axis = pose.rotation * Vector3::z();
            assert!((axis - (s.centre - p).normalize()).norm() < 1e-9);
            assert!(p.z > s.centre.z, "upper hemisphere");
        }
        assert!((s.radius - 0.36).abs() < 1e-12);
    }

    #[test]
    fn cost_is_zero_for_the_current_view_and_symmetric() {
        let s = sphere();
        let c = s.candidates(&PlannerConfig::default());
        let (a, b) = (c[0].translation.vector, c[5].translation.vector);
        assert_eq!(s.central_angle(&a, &a), 0.0);
        assert!((s.central_angle(&a, &b) - s.central_angle(&b, &a)).abs() < 1e-15);
        assert!(s.central_angle(&a, &b) > 0.0);
    }
}
