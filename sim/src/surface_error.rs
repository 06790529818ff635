//! How far a fused map's surface lies from the true one: what a camera latency or a mount error
//! costs the map.
//!
//! The map's surface points are the zero crossings of μ̂ between neighbouring voxels (along x,
//! y and z) whose centres lie in the target's box, both observed and neither clipped to the
//! truncation (free space). Each is measured to the nearest true surface: the objects as they
//! stand and the table top. For an object of several convex parts the nearest part's surface
//! counts, faces inside the union included (which can only make the error smaller).

#[cfg(test)]
use crate::scene::{PartsShape, PartsSource};
use crate::scene::{SceneObject, Shape, TABLE_HALF_SIDE};
use nalgebra::{Point3, Vector3};
use parry3d::math::Vector as PVector;
use parry3d::query::PointQuery;
use parry3d::shape::ConvexPolyhedron;
use pcag_core::map_view::MapView;
use wire::{MapSnapshot, SurfaceError};

/// The surface error of `map` against `objects` (zero points if the map holds none).
pub fn surface_error(map: &MapSnapshot, objects: &[SceneObject]) -> SurfaceError {
    let Some(view) = MapView::of_snapshot(map) else {
        return SurfaceError::default();
    };
    let truth = Truth::new(objects);
    let mut distances: Vec<f64> = surface_points(&view).map(|p| truth.distance(&p)).collect();
    if distances.is_empty() {
        return SurfaceError::default();
    }
    distances.sort_by(f64::total_cmp);
    let n = distances.len();
    let at = |q: f64| distances[((q * (n - 1) as f64).round() as usize).min(n - 1)];
    SurfaceError {
        points: n as u64,
        mean_m: distances.iter().sum::<f64>() / n as f64,
        median_m: at(0.5),
        p90_m: at(0.9),
    }
}

/// The zero crossings of μ̂ in the target's box (world points).
fn surface_points<'a>(view: &'a MapView<'a>) -> impl Iterator<Item = Point3<f64>> + 'a {
    let range = view.target_range();
    let side = view.side();
    let clipped = 0.99 * view.geometry().truncation as f32;
    let usable = |mu: f32, w: f32| w > 0.0 && mu.abs() < clipped;
    let mut points = Vec::new();
    for z in range.lo[2]..range.hi[2] {
        for y in range.lo[1]..range.hi[1] {
            for x in range.lo[0]..range.hi[0] {
                let a = view.voxel(x, y, z);
                if !usable(a.mu, a.weight) {
                    continue;
                }
                for axis in 0..3 {
                    let mut n = [x, y, z];
                    n[axis] += 1;
                    if n[axis] >= side || n[axis] >= range.hi[axis] {
                        continue;
                    }
                    let b = view.voxel(n[0], n[1], n[2]);
                    if !usable(b.mu, b.weight) || (a.mu > 0.0) == (b.mu > 0.0) {
                        continue;
                    }
                    let s = f64::from(a.mu / (a.mu - b.mu));
                    let mut g = [x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5];
                    g[axis] += s;
                    points.push(Point3::from(view.to_world(g)));
                }
            }
        }
    }
    points.into_iter()
}

/// The true surfaces.
struct Truth<'a> {
    objects: &'a [SceneObject],
    /// Per object, its convex parts as parry hulls (empty for boxes and cylinders).
    hulls: Vec<Vec<ConvexPolyhedron>>,
}

impl<'a> Truth<'a> {
    fn new(objects: &'a [SceneObject]) -> Self {
        let hulls = objects
            .iter()
            .map(|o| match &o.shape {
                Shape::Parts(parts) => parts
                    .parts
                    .iter()
                    .filter_map(|p| {
                        let pts: Vec<PVector> = p
                            .vertices
                            .iter()
                            .map(|v| PVector::new(v.x as f32, v.y as f32, v.z as f32))
                            .collect();
                        ConvexPolyhedron::from_convex_hull(&pts)
                    })
                    .collect(),
                _ => Vec::new(),
            })
            .collect();
        Self { objects, hulls }
    }

    /// Distance from `p` to the nearest true surface, m.
    fn distance(&self, p: &Point3<f64>) -> f64 {
        let on_table = p.x.abs() <= TABLE_HALF_SIDE && p.y.abs() <= TABLE_HALF_SIDE;
        let mut best = if on_table { p.z.abs() } else { f64::INFINITY };
        for (o, hulls) in self.objects.iter().zip(&self.hulls) {
            let local = o.pose.inverse_transform_point(p).coords;
            let d = match &o.shape {
                Shape::Box { half } => box_boundary_distance(&local, half),
                Shape::Cylinder {
                    radius,
                    half_height,
                } => cylinder_boundary_distance(&local, *radius, *half_height),
                Shape::Parts(_) => {
                    let q = PVector::new(local.x as f32, local.y as f32, local.z as f32);
                    hulls
                        .iter()
                        .map(|h| f64::from(h.distance_to_local_point(q, false)).abs())
                        .fold(f64::INFINITY, f64::min)
                }
            };
            best = best.min(d);
        }
        best
    }
}

/// Distance from a point (box frame) to the surface of a box with half extents `half`.
fn box_boundary_distance(p: &Vector3<f64>, half: &Vector3<f64>) -> f64 {
    let q = p.abs() - half;
    let outside = q.map(|v| v.max(0.0)).norm();
    if outside > 0.0 {
        outside
    } else {
        -q.max()
    }
}

/// Distance from a point (cylinder frame, axis z) to the surface of an upright cylinder.
fn cylinder_boundary_distance(p: &Vector3<f64>, radius: f64, half_height: f64) -> f64 {
    let dr = p.xy().norm() - radius;
    let dz = p.z.abs() - half_height;
    match (dr > 0.0, dz > 0.0) {
        (true, true) => dr.hypot(dz),
        (true, false) => dr,
        (false, true) => dz,
        (false, false) => (-dr).min(-dz),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_and_cylinder_distances_are_to_the_boundary_from_both_sides() {
        let half = Vector3::new(0.02, 0.03, 0.04);
        assert!((box_boundary_distance(&Vector3::new(0.03, 0.0, 0.0), &half) - 0.01).abs() < 1e-12);
        assert!(
            (box_boundary_distance(&Vector3::new(0.015, 0.0, 0.0), &half) - 0.005).abs() < 1e-12
        );
        let corner = box_boundary_distance(&Vector3::new(0.05, 0.07, 0.0), &half);
        assert!((corner - 0.05).abs() < 1e-12);
        assert!(
            (cylinder_boundary_distance(&Vector3::new(0.05, 0.0, 0.0), 0.03, 0.1) - 0.02).abs()
                < 1e-12
        );
        assert!(
            (cylinder_boundary_distance(&Vector3::new(0.0, 0.0, 0.09), 0.03, 0.1) - 0.01).abs()
                < 1e-12
        );
        assert!(
            (cylinder_boundary_distance(&Vector3::new(0.0, 0.01, 0.0), 0.03, 0.1) - 0.02).abs()
                < 1e-12
        );
    }

    #[test]
    fn a_hull_is_measured_like_the_box_it_is() {
        let half = Vector3::new(0.02, 0.03, 0.04);
        let corners: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                let sign = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
                Point3::new(sign(1) * half.x, sign(2) * half.y, sign(4) * half.z)
            })
            .collect();
        let part = crate::convex::ConvexPart::hull(&corners).expect("a cube's hull");
        let source = PartsSource::Mesh {
            path: "cube".into(),
            scale: Vector3::repeat(1.0),
        };
        let shape = PartsShape::new(vec![part], source);
        let boxed = SceneObject::procedural(Shape::Box { half }, 0.6, 0.0, 0.3, 0.0);
        let parts =
            SceneObject::procedural(Shape::Parts(std::sync::Arc::new(shape)), 0.6, 0.0, 0.3, 0.0);
        for p in [
            Point3::new(0.65, 0.0, 0.04),
            Point3::new(0.61, 0.01, 0.05),
            Point3::new(0.6, 0.05, 0.1),
        ] {
            let a = Truth::new(core::slice::from_ref(&boxed)).distance(&p);
            let b = Truth::new(core::slice::from_ref(&parts)).distance(&p);
            assert!((a - b).abs() < 1e-6, "{p}: box {a}, hull {b}");
        }
    }
}
