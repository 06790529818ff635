//! Depth-sensor noise models, shared by the simulated camera (which applies the noise) and the
//! integrator (which weights each measurement by it, σ_s of eq. 1).
//!
//! θ is the incidence angle between the viewing ray and the surface normal, radians.

use std::f64::consts::FRAC_PI_2;

/// A depth sensor's noise as a function of depth and incidence angle.
pub trait SensorModel: Send + Sync {
    /// Axial (along the ray) standard deviation at depth `z` (m) and incidence `theta`, metres.
    fn axial_sigma(&self, z: f64, theta: f64) -> f64;
    /// Lateral standard deviation in pixels at depth `z` and incidence `theta`.
    fn lateral_sigma_px(&self, z: f64, theta: f64) -> f64;
}

/// Largest incidence angle used in the models: the θ/(π/2 − θ) terms diverge at grazing angles.
pub const MAX_MODEL_THETA: f64 = 85.0 * std::f64::consts::PI / 180.0;

/// Nguyen, Izadi, Lovell 2012 (Kinect): σ_z = 0.0012 + 0.0019 (z − 0.4)² +
/// (0.0001/√z)·θ²/(π/2 − θ)² m, σ_L = 0.8 + 0.035·θ/(π/2 − θ) px.
#[derive(Debug, Clone, Copy, Default)]
pub struct Nguyen;

impl SensorModel for Nguyen {
    fn axial_sigma(&self, z: f64, theta: f64) -> f64 {
        let t = theta.clamp(0.0, MAX_MODEL_THETA);
        let g = t / (FRAC_PI_2 - t);
        0.0012 + 0.0019 * (z - 0.4).powi(2) + 0.0001 / z.max(1e-3).sqrt() * g * g
    }

    fn lateral_sigma_px(&self, _z: f64, theta: f64) -> f64 {
        let t = theta.clamp(0.0, MAX_MODEL_THETA);
        0.8 + 0.035 * t / (FRAC_PI_2 - t)
    }
}

/// A commonly used RealSense D435 fit: σ_z = 0.001063 + 0.0007278 z + 0.003949 z² m (unverified;
/// no angle term), lateral as Nguyen.
#[derive(Debug, Clone, Copy, Default)]
pub struct D435;

impl SensorModel for D435 {
    fn axial_sigma(&self, z: f64, _theta: f64) -> f64 {
        0.001063 + 0.0007278 * z + 0.003949 * z * z
    }

    fn lateral_sigma_px(&self, z: f64, theta: f64) -> f64 {
        Nguyen.lateral_sigma_px(z, theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nguyen_matches_its_formula_at_known_points() {
        // At z = 0.4 m, θ = 0 only the constant term remains.
        assert!((Nguyen.axial_sigma(0.4, 0.0) - 0.0012).abs() < 1e-12);
        // At z = 1 m, θ = 45°: 0.0012 + 0.0019·0.36 + 0.0001·(0.5)²/(0.5)²... θ/(π/2−θ) = 1.
        let expected = 0.0012 + 0.0019 * 0.36 + 0.0001;
        assert!((Nguyen.axial_sigma(1.0, std::f64::consts::FRAC_PI_4) - expected).abs() < 1e-12);
        assert!((Nguyen.lateral_sigma_px(1.0, std::f64::consts::FRAC_PI_4) - 0.835).abs() < 1e-12);
    }

    #[test]
    fn noise_grows_towards_grazing_angles_and_stays_finite() {
        let a = Nguyen.axial_sigma(0.5, 0.2);
        let b = Nguyen.axial_sigma(0.5, 1.2);
        let c = Nguyen.axial_sigma(0.5, FRAC_PI_2);
        assert!(a < b && b < c && c.is_finite());
    }
}
