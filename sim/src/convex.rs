//! Convex parts: the geometry of meshes and of the built-in procedural objects.
//!
//! An object made of convex parts (as PyBullet treats a V-HACD mesh: one convex hull per part)
//! is raycast part by part. A part is its hull's vertices and face planes `n·x ≤ h`; a ray enters
//! the part where it has crossed every plane it faces, so one pass over the planes gives the hit
//! and its normal. parry3d computes the hulls.

use nalgebra::{Point3, Vector3};
use parry3d::math::Vector as PVector;
use parry3d::transformation::try_convex_hull;

/// Planes closer than this (normal dot product) and with offsets within [`PLANE_OFFSET_EPS`] are
/// one plane: hull triangulations split a flat face into many triangles.
const PLANE_NORMAL_EPS: f64 = 1e-9;
const PLANE_OFFSET_EPS: f64 = 1e-9;

/// One convex part in its object's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPart {
    /// Hull vertices, m.
    pub vertices: Vec<Point3<f64>>,
    /// Face planes (outward unit normal n, offset h): inside is n·x ≤ h.
    pub planes: Vec<(Vector3<f64>, f64)>,
    /// Hull triangles (indices into `vertices`), outward-facing.
    pub triangles: Vec<[u32; 3]>,
    /// Volume, m³.
    pub volume: f64,
}

/// Why a part could not be built.
#[derive(Debug, Clone, PartialEq)]
pub struct HullError(pub String);

impl ConvexPart {
    /// The convex hull of `points`; fails for degenerate (flat or too few) point sets.
    pub fn hull(points: &[Point3<f64>]) -> Result<Self, HullError> {
        let input: Vec<PVector> = points
            .iter()
            .map(|p| PVector::new(p.x as f32, p.y as f32, p.z as f32))
            .collect();
        let (vertices, triangles) =
            try_convex_hull(&input).map_err(|e| HullError(format!("convex hull: {e:?}")))?;
        if triangles.len() < 4 {
            return Err(HullError(format!(
                "convex hull of {} points is flat",
                points.len()
            )));
        }
        let vertices: Vec<Point3<f64>> = vertices
            .iter()
            .map(|v| Point3::new(v.x as f64, v.y as f64, v.z as f64))
            .collect();
        let centroid =
            vertices.iter().fold(Vector3::zeros(), |a, v| a + v.coords) / vertices.len() as f64;
        let mut planes: Vec<(Vector3<f64>, f64)> = Vec::new();
        let mut volume = 0.0;
        for t in &triangles {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            let cross = (b - a).cross(&(c - a));
            // Signed volume of the tetrahedron (centroid, a, b, c).
            volume += (a.coords - centroid).dot(&cross) / 6.0;
            let norm = cross.norm();
            if norm < 1e-18 {
                continue;
            }
            let mut n = cross / norm;
            let mut h = n.dot(&a.coords);
            if n.dot(&centroid) > h {
                n = -n;
                h = -h;
            }
            let duplicate = planes.iter().any(|(m, g)| {
                (1.0 - m.dot(&n)) < PLANE_NORMAL_EPS && (g - h).abs() < PLANE_OFFSET_EPS
            });
            if !duplicate {
                planes.push((n, h));
            }
        }
        if volume.abs() < 1e-12 || planes.len() < 4 {
            return Err(HullError(format!(
                "convex hull of {} points is flat",
                points.len()
            )));
        }
        Ok(Self {
            vertices,
            planes,
            triangles,
            volume: volume.abs(),
        })
    }

    /// The nearest entry `t > 0` of the ray `origin + t·dir` into the part, with the outward
    /// normal there; `None` if the ray misses or starts inside.
    #[inline]
    pub fn ray(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut normal = Vector3::zeros();
        for (n, h) in &self.planes {
            let denom = n.dot(dir);
            let gap = h - n.dot(origin);
            if denom.abs() < 1e-15 {
                if gap < 0.0 {
                    return None;
                }
                continue;
            }
            let t = gap / denom;
            if denom < 0.0 {
                if t > t_in {
                    t_in = t;
                    normal = *n;
                }
            } else if t < t_out {
                t_out = t;
            }
            if t_in > t_out {
                return None;
            }
        }
        (t_in > 0.0 && t_in <= t_out).then_some((t_in, normal))
    }

    /// The part moved by `offset`.
    pub fn translated(&self, offset: &Vector3<f64>) -> Self {
        Self {
            vertices: self.vertices.iter().map(|v| v + offset).collect(),
            planes: self
                .planes
                .iter()
                .map(|(n, h)| (*n, h + n.dot(offset)))
                .collect(),
            triangles: self.triangles.clone(),
            volume: self.volume,
        }
    }

    /// The part scaled by `scale` per axis (a mesh's scale from its URDF): the hull of the
    /// scaled vertices.
    pub fn scaled(&self, scale: &Vector3<f64>) -> Result<Self, HullError> {
        let pts: Vec<Point3<f64>> = self
            .vertices
            .iter()
            .map(|v| Point3::from(v.coords.component_mul(scale)))
            .collect();
        Self::hull(&pts)
    }

    /// True if `p` lies inside or on the part (within `tolerance`).
    pub fn contains(&self, p: &Vector3<f64>, tolerance: f64) -> bool {
        self.planes.iter().all(|(n, h)| n.dot(p) <= h + tolerance)
    }
}

/// Axis-aligned bounds (min, max) of the vertices of some parts.
pub fn bounds(parts: &[ConvexPart]) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for v in parts.iter().flat_map(|p| p.vertices.iter()) {
        lo = lo.inf(&v.coords);
        hi = hi.sup(&v.coords);
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_cube() -> ConvexPart {
        let pts: Vec<Point3<f64>> = (0..8)
            .map(|k| {
                Point3::new(
                    if k & 1 == 0 { -0.5 } else { 0.5 },
                    if k & 2 == 0 { -0.5 } else { 0.5 },
                    if k & 4 == 0 { -0.5 } else { 0.5 },
                )
            })
            .collect();
        ConvexPart::hull(&pts).unwrap()
    }

    #[test]
    fn a_cube_hull_has_six_planes_unit_volume_and_exact_ray_hits() {
        let c = unit_cube();
        assert_eq!(c.planes.len(), 6);
        assert!((c.volume - 1.0).abs() < 1e-6);
        let (t, n) = c.ray(&Vector3::new(-2.0, 0.1, 0.2), &Vector3::x()).unwrap();
        assert!((t - 1.5).abs() < 1e-6);
        assert!((n + Vector3::x()).norm() < 1e-6);
        assert!(c
            .ray(&Vector3::new(-2.0, 0.6, 0.0), &Vector3::x())
            .is_none());
        assert!(c.ray(&Vector3::zeros(), &Vector3::x()).is_none(), "inside");
        assert!(c.contains(&Vector3::new(0.49, 0.0, 0.0), 0.0));
        assert!(!c.contains(&Vector3::new(0.51, 0.0, 0.0), 0.0));
    }

    #[test]
    fn flat_point_sets_are_refused() {
        let flat = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(1.0, 1.0, 0.0),
        ];
        assert!(ConvexPart::hull(&flat).is_err());
    }
}
