//! Scenes generated from a seed.
//!
//! The clutter setup follows the paper and its peer: a table (z = 0 is its top) and upright
//! boxes or cylinders of household sizes at random positions and yaw in a square on the table,
//! each resampled on collision up to 10 times (an object that still collides is left out).
//! Objects are kept apart by their bounding circles plus a 5 mm margin, so they never intersect.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use shm_types::{ObjectRecord, Pose, ShapeKind};

/// Tries per object before it is left out.
pub const PLACEMENT_TRIES: usize = 10;
/// Gap kept between bounding circles, m.
pub const PLACEMENT_MARGIN: f64 = 0.005;
/// Half the side of the square table top, m.
pub const TABLE_HALF_SIDE: f64 = 0.5;

/// An object's shape in its own frame (origin at the centre, z up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A box with these half extents.
    Box {
        /// Half extents, m.
        half: Vector3<f64>,
    },
    /// An upright cylinder.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Half height, m.
        half_height: f64,
    },
}

impl Shape {
    /// Half the height, m.
    pub fn half_height(&self) -> f64 {
        match self {
            Shape::Box { half } => half.z,
            Shape::Cylinder { half_height, .. } => *half_height,
        }
    }

    /// Radius of the footprint's bounding circle, m.
    pub fn footprint_radius(&self) -> f64 {
        match self {
            Shape::Box { half } => half.x.hypot(half.y),
            Shape::Cylinder { radius, .. } => *radius,
        }
    }

    /// Volume, m³.
    pub fn volume(&self) -> f64 {
        match self {
            Shape::Box { half } => 8.0 * half.x * half.y * half.z,
            Shape::Cylinder {
                radius,
                half_height,
            } => std::f64::consts::PI * radius * radius * 2.0 * half_height,
        }
    }
}

/// One object on the table.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneObject {
    /// Shape in the object frame.
    pub shape: Shape,
    /// Object frame (centre) to world.
    pub pose: Isometry3<f64>,
    /// Mass, kg.
    pub mass: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// Extra surface noise σ_m (the τ of eq. 1), m.
    pub surface_noise: f64,
}

impl SceneObject {
    /// The world axis-aligned bounding box (min, max).
    pub fn aabb(&self) -> ([f64; 3], [f64; 3]) {
        let c = self.pose.translation.vector;
        let (hx, hy) = match self.shape {
            Shape::Box { half } => {
                let r = self.pose.rotation.to_rotation_matrix();
                let m = r.matrix();
                (
                    m[(0, 0)].abs() * half.x + m[(0, 1)].abs() * half.y,
                    m[(1, 0)].abs() * half.x + m[(1, 1)].abs() * half.y,
                )
            }
            Shape::Cylinder { radius, .. } => (radius, radius),
        };
        let hz = self.shape.half_height();
        (
            [c.x - hx, c.y - hy, c.z - hz],
            [c.x + hx, c.y + hy, c.z + hz],
        )
    }

    /// The wire record of the object.
    pub fn record(&self, is_target: bool) -> ObjectRecord {
        let (kind, size) = match self.shape {
            Shape::Box { half } => (ShapeKind::Box, [2.0 * half.x, 2.0 * half.y, 2.0 * half.z]),
            Shape::Cylinder {
                radius,
                half_height,
            } => (
                ShapeKind::Cylinder,
                [2.0 * radius, 2.0 * radius, 2.0 * half_height],
            ),
        };
        ObjectRecord {
            kind: kind as u32,
            is_target: is_target as u32,
            size,
            scale: 1.0,
            pose: Pose::from_isometry(&self.pose),
            mass: self.mass,
            friction: self.friction,
            surface_noise: self.surface_noise,
            ..ObjectRecord::default()
        }
    }
}

/// The objects on the table, and which one is the target.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The objects.
    pub objects: Vec<SceneObject>,
    /// Index of the target in `objects`.
    pub target: usize,
}

/// Density of the procedural objects, kg/m³ (light household packaging and containers).
pub const PROCEDURAL_DENSITY: f64 = 300.0;
/// Friction coefficient of the procedural objects.
pub const PROCEDURAL_FRICTION: f64 = 0.5;

/// Draws a household-sized upright box or cylinder, graspable across at least one side.
pub fn random_object_shape(rng: &mut ChaCha8Rng) -> Shape {
    if rng.random_bool(0.5) {
        Shape::Box {
            half: Vector3::new(
                0.5 * rng.random_range(0.035..0.07),
                0.5 * rng.random_range(0.04..0.10),
                0.5 * rng.random_range(0.06..0.16),
            ),
        }
    } else {
        Shape::Cylinder {
            radius: 0.5 * rng.random_range(0.04..0.075),
            half_height: 0.5 * rng.random_range(0.06..0.16),
        }
    }
}

/// Places `count` objects in a square of side `workspace_side` centred at the origin. The
/// target is not chosen here (see [`Scene::choose_target`]); it is 0 until then.
pub fn clutter_objects(
    rng: &mut ChaCha8Rng,
    count: usize,
    workspace_side: f64,
) -> Vec<SceneObject> {
    let mut objects: Vec<SceneObject> = Vec::with_capacity(count);
    for _ in 0..count {
        let shape = random_object_shape(rng);
        for _ in 0..PLACEMENT_TRIES {
            let half = 0.5 * workspace_side;
            let (x, y) = (rng.random_range(-half..half), rng.random_range(-half..half));
            let yaw = rng.random_range(0.0..std::f64::consts::TAU);
            let r = shape.footprint_radius();
            let collides = objects.iter().any(|o| {
                let d = (o.pose.translation.vector.xy() - Vector3::new(x, y, 0.0).xy()).norm();
                d < r + o.shape.footprint_radius() + PLACEMENT_MARGIN
            });
            if collides {
                continue;
            }
            let pose = Isometry3::from_parts(
                Translation3::new(x, y, shape.half_height()),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
            );
            objects.push(SceneObject {
                shape,
                pose,
                mass: PROCEDURAL_DENSITY * shape.volume(),
                friction: PROCEDURAL_FRICTION,
                surface_noise: 0.0,
            });
            break;
        }
    }
    objects
}

impl Scene {
    /// Chooses the target: the visible object with the fewest visible pixels, given the pixel
    /// count of each object in the start view. Returns `None` if no object is visible.
    pub fn choose_target(objects: Vec<SceneObject>, pixels: &[usize]) -> Option<Scene> {
        let target = pixels
            .iter()
            .enumerate()
            .filter(|(_, &n)| n > 0)
            .min_by_key(|(i, &n)| (n, *i))
            .map(|(i, _)| i)?;
        Some(Scene { objects, target })
    }

    /// The target's world bounding box.
    pub fn target_box(&self) -> ([f64; 3], [f64; 3]) {
        self.objects[self.target].aabb()
    }
}
