//! A pinhole depth camera rendered by analytic raycasting of the scene.
//!
//! Each pixel's ray goes through the pixel centre; depth is the hit's z in the optical frame
//! (what a depth camera reports), so the ray direction is scaled to unit z and the ray
//! parameter is the depth itself. The table top is the plane z = 0 within
//! [`crate::scene::TABLE_HALF_SIDE`] of the origin.

use crate::scene::{Shape, TABLE_HALF_SIDE};
use nalgebra::{Isometry3, Point3, Vector3};
use wire::Intrinsics;

/// What a pixel's ray hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Depth along the optical axis, m.
    pub depth: f64,
    /// Surface normal (world, unit).
    pub normal: Vector3<f64>,
    /// Object index, or `None` for the table.
    pub object: Option<usize>,
}

/// The camera's image geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// Nearest measurable depth, m.
    pub min_range: f64,
    /// Farthest measurable depth, m.
    pub max_range: f64,
}

impl Camera {
    /// From the configuration.
    pub fn from_config(c: &config::CameraConfig) -> Self {
        Self {
            width: c.width as usize,
            height: c.height as usize,
            intrinsics: Intrinsics::from_vertical_fov(
                c.width,
                c.height,
                c.vertical_fov_deg.to_radians(),
            ),
            min_range: c.min_range_m,
            max_range: c.max_range_m,
        }
    }

    /// The ray direction of pixel (u, v) in the optical frame, scaled to unit z.
    pub fn pixel_ray(&self, u: usize, v: usize) -> Vector3<f64> {
        let k = &self.intrinsics;
        Vector3::new(
            (u as f64 + 0.5 - k.cx) / k.fx,
            (v as f64 + 0.5 - k.cy) / k.fy,
            1.0,
        )
    }
}

/// Intersects a ray with a box of half extents `half` centred at the origin (slab test);
/// returns the entry parameter and the outward normal there.
fn ray_box(o: &Vector3<f64>, d: &Vector3<f64>, half: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
    let mut t_near = f64::NEG_INFINITY;
    let mut t_far = f64::INFINITY;
    let mut axis = 0;
    for i in 0..3 {
        if d[i].abs() < 1e-12 {
            if o[i].abs() > half[i] {
                return None;
            }
            continue;
        }
        let t1 = (-half[i] - o[i]) / d[i];
        let t2 = (half[i] - o[i]) / d[i];
        let (a, b) = if t1 < t2 { (t1, t2) } else { (t2, t1) };
        if a > t_near {
            t_near = a;
            axis = i;
        }
        t_far = t_far.min(b);
        if t_near > t_far {
            return None;
        }
    }
    if t_near <= 0.0 {
        return None;
    }
    let mut n = Vector3::zeros();
    n[axis] = -d[axis].signum();
    Some((t_near, n))
}

/// Intersects a ray with an upright cylinder centred at the origin.
fn ray_cylinder(
    o: &Vector3<f64>,
    d: &Vector3<f64>,
    radius: f64,
    half_height: f64,
) -> Option<(f64, Vector3<f64>)> {
    let mut best: Option<(f64, Vector3<f64>)> = None;
    let a = d.x * d.x + d.y * d.y;
    if a > 1e-14 {
        let b = 2.0 * (o.x * d.x + o.y * d.y);
        let c = o.x * o.x + o.y * o.y - radius * radius;
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / (2.0 * a);
            let z = o.z + t * d.z;
            if t > 0.0 && z.abs() <= half_height {
                let p = o + d * t;
                best = Some((t, Vector3::new(p.x, p.y, 0.0) / radius));
            }
        }
    }
    if d.z.abs() > 1e-12 {
        for (cap, nz) in [(half_height, 1.0), (-half_height, -1.0)] {
            let t = (cap - o.z) / d.z;
            let p = o + d * t;
            if t > 0.0
                && p.x * p.x + p.y * p.y <= radius * radius
                && best.is_none_or(|(bt, _)| t < bt)
            {
                best = Some((t, Vector3::new(0.0, 0.0, nz)));
            }
        }
    }
    best
}

/// A scene object made ready for the rays of one frame: what each ray needs of it but does
/// not depend on the ray (its bounding sphere and the inverse of its pose) is computed once.
struct RayTarget<'a> {
    object: &'a crate::scene::SceneObject,
    /// Radius of the bounding sphere about the object's origin, m.
    radius: f64,
    /// World to object.
    inverse: Isometry3<f64>,
}

impl<'a> RayTarget<'a> {
    fn new(object: &'a crate::scene::SceneObject) -> Self {
        Self {
            object,
            radius: object
                .shape
                .footprint_radius()
                .hypot(object.shape.half_height()),
            inverse: object.pose.inverse(),
        }
    }
}

/// Casts one world-space ray `origin + t·dir` against the scene; returns the nearest hit.
fn cast(
    targets: &[RayTarget],
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
) -> Option<(f64, Vector3<f64>, Option<usize>)> {
    let mut best: Option<(f64, Vector3<f64>, Option<usize>)> = None;
    if dir.z < -1e-12 {
        let t = -origin.z / dir.z;
        let p = origin + dir * t;
        if t > 0.0 && p.x.abs() <= TABLE_HALF_SIDE && p.y.abs() <= TABLE_HALF_SIDE {
            best = Some((t, Vector3::z(), None));
        }
    }
    let dir_len2 = dir.norm_squared();
    for (i, target) in targets.iter().enumerate() {
        let obj = target.object;
        // Bounding-sphere rejection first.
        let c = obj.pose.translation.vector;
        let r = target.radius;
        let oc = c - origin.coords;
        let t_closest = oc.dot(dir) / dir_len2;
        let closest2 = (oc - dir * t_closest).norm_squared();
        if closest2 > r * r {
            continue;
        }
        if let Some((bt, _, _)) = best {
            if t_closest - r / dir_len2.sqrt() > bt {
                continue;
            }
        }
        let o_local = (target.inverse * origin).coords;
        let d_local = target.inverse.rotation * dir;
        let hit = match &obj.shape {
            Shape::Box { half } => ray_box(&o_local, &d_local, half),
            Shape::Cylinder {
                radius,
                half_height,
            } => ray_cylinder(&o_local, &d_local, *radius, *half_height),
            Shape::Parts(p) => p
                .parts
                .iter()
                .filter_map(|part| part.ray(&o_local, &d_local))
                .min_by(|a, b| a.0.total_cmp(&b.0)),
        };
        if let Some((t, n_local)) = hit {
            if best.is_none_or(|(bt, _, _)| t < bt) {
                best = Some((t, obj.pose.rotation * n_local, Some(i)));
            }
        }
    }
    best
}

/// Renders noise-free depth (m; NaN where nothing is hit or out of range) into `depth`, and,
/// if given, the hit of every pixel into `hits`.
pub fn render(
    camera: &Camera,
    scene_objects: &[crate::scene::SceneObject],
    camera_to_world: &Isometry3<f64>,
    depth: &mut [f32],
    mut hits: Option<&mut [Option<Hit>]>,
) {
    let origin = Point3::from(camera_to_world.translation.vector);
    let targets: Vec<RayTarget> = scene_objects.iter().map(RayTarget::new).collect();
    for v in 0..camera.height {
        for u in 0..camera.width {
            let i = v * camera.width + u;
            let dir = camera_to_world.rotation * camera.pixel_ray(u, v);
            let hit = cast(&targets, &origin, &dir)
                .filter(|(t, _, _)| *t >= camera.min_range && *t <= camera.max_range)
                .map(|(t, normal, object)| Hit {
                    depth: t,
                    normal,
                    object,
                });
            depth[i] = hit.map_or(f32::NAN, |h| h.depth as f32);
            if let Some(h) = hits.as_deref_mut() {
                h[i] = hit;
            }
        }
    }
}

/// Visible pixels of each object from a pose (for choosing the target).
pub fn visible_pixels(
    camera: &Camera,
    scene_objects: &[crate::scene::SceneObject],
    camera_to_world: &Isometry3<f64>,
) -> Vec<usize> {
    let mut depth = vec![0.0f32; camera.width * camera.height];
    let mut hits = vec![None; camera.width * camera.height];
    render(
        camera,
        scene_objects,
        camera_to_world,
        &mut depth,
        Some(&mut hits),
    );
    let mut counts = vec![0; scene_objects.len()];
    for h in hits.iter().flatten() {
        if let Some(i) = h.object {
            counts[i] += 1;
        }
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::SceneObject;
    use nalgebra::{Translation3, UnitQuaternion};

    fn camera() -> Camera {
        Camera {
            width: 64,
            height: 48,
            intrinsics: Intrinsics::from_vertical_fov(64, 48, 55f64.to_radians()),
            min_range: 0.05,
            max_range: 3.0,
        }
    }

    fn looking_down(height: f64) -> Isometry3<f64> {
        // Optical z points down (−world z): rotate 180° about world x.
        Isometry3::from_parts(
            Translation3::new(0.0, 0.0, height),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        )
    }

    #[test]
    fn table_plane_depth_is_the_camera_height() {
        let cam = camera();
        let mut depth = vec![0.0; 64 * 48];
        render(&cam, &[], &looking_down(0.7), &mut depth, None);
        for d in &depth {
            assert!((*d as f64 - 0.7).abs() < 1e-6, "depth {d}");
        }
    }

    #[test]
    fn box_top_is_seen_at_camera_height_minus_box_height() {
        let cam = camera();
        let obj = SceneObject {
            shape: Shape::Box {
                half: Vector3::new(0.05, 0.05, 0.1),
            },
            pose: Isometry3::translation(0.0, 0.0, 0.1),
            mass: 0.1,
            friction: 0.5,
            surface_noise: 0.0,
            shiny: None,
        };
        let mut depth = vec![0.0; 64 * 48];
        let mut hits = vec![None; 64 * 48];
        render(
            &cam,
            &[obj],
            &looking_down(0.7),
            &mut depth,
            Some(&mut hits),
        );
        let centre = 24 * 64 + 32;
        assert!((depth[centre] as f64 - 0.5).abs() < 1e-6);
        assert_eq!(hits[centre].unwrap().object, Some(0));
        assert!((hits[centre].unwrap().normal - Vector3::z()).norm() < 1e-9);
        assert!(
            (depth[0] as f64 - 0.7).abs() < 1e-6,
            "corner sees the table"
        );
    }

    #[test]
    fn cylinder_side_is_hit_at_its_radius() {
        let o = Vector3::new(-1.0, 0.0, 0.0);
        let (t, n) = ray_cylinder(&o, &Vector3::x(), 0.03, 0.1).unwrap();
        assert!((t - 0.97).abs() < 1e-12);
        assert!((n + Vector3::x()).norm() < 1e-12);
    }
}
