//! Analytic scenes for the integrator tests: a plane and a sphere rendered exactly.

#![allow(dead_code)]

use nalgebra::{Isometry3, Vector3};
use wire::Intrinsics;

/// A surface that can be raycast: returns the ray parameter of the first hit.
pub type Surface = dyn Fn(&Vector3<f64>, &Vector3<f64>) -> Option<f64>;

/// The plane z = `height`.
pub fn plane(height: f64) -> impl Fn(&Vector3<f64>, &Vector3<f64>) -> Option<f64> {
    move |o, d| {
        let t = (height - o.z) / d.z;
        (d.z.abs() > 1e-12 && t > 0.0).then_some(t)
    }
}

/// A sphere.
pub fn sphere(
    centre: Vector3<f64>,
    radius: f64,
) -> impl Fn(&Vector3<f64>, &Vector3<f64>) -> Option<f64> {
    move |o, d| {
        let oc = o - centre;
        let a = d.dot(d);
        let b = 2.0 * oc.dot(d);
        let c = oc.dot(&oc) - radius * radius;
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return None;
        }
        let t = (-b - disc.sqrt()) / (2.0 * a);
        (t > 0.0).then_some(t)
    }
}

/// Renders depth (along the optical axis; NaN where nothing is hit) of the nearest surface.
pub fn render(
    pose: &Isometry3<f64>,
    k: &Intrinsics,
    w: usize,
    h: usize,
    surfaces: &[&Surface],
) -> Vec<f32> {
    let o = pose.translation.vector;
    let mut depth = vec![f32::NAN; w * h];
    for v in 0..h {
        for u in 0..w {
            let ray = Vector3::new(
                (u as f64 + 0.5 - k.cx) / k.fx,
                (v as f64 + 0.5 - k.cy) / k.fy,
                1.0,
            );
            let d = pose.rotation * ray;
            let t = surfaces
                .iter()
                .filter_map(|s| s(&o, &d))
                .fold(f64::INFINITY, f64::min);
            if t.is_finite() {
                depth[v * w + u] = t as f32;
            }
        }
    }
    depth
}
