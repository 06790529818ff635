//! Scenes generated from a seed.
//!
//! The clutter setup follows the paper and its peer: a table (z = 0 is its top) and upright
//! boxes or cylinders of household sizes at random positions and yaw in a square on the table,
//! each resampled on collision up to 10 times (an object that still collides is left out).
//! Objects are kept apart by their bounding circles plus a 5 mm margin, so they never intersect.

use crate::convex::{bounds, ConvexPart};
use crate::procedural::BuiltinObject;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use wire::{ObjectRecord, Pose, ShapeKind, MESH_PATH_BYTES};

/// Tries per object before it is left out.
pub const PLACEMENT_TRIES: usize = 10;
/// Gap kept between bounding circles, m.
pub const PLACEMENT_MARGIN: f64 = 0.005;
/// Half the side of the square table top, m.
pub const TABLE_HALF_SIDE: f64 = 0.5;

/// Where a shape made of convex parts comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum PartsSource {
    /// A built-in procedural object.
    Builtin(BuiltinObject),
    /// An OBJ mesh, scaled per axis.
    Mesh {
        /// The OBJ file.
        path: String,
        /// Scale per axis.
        scale: Vector3<f64>,
    },
}

/// A shape made of convex parts, re-centred so that its frame's origin is the centre of its
/// bounds (mesh origins are inconsistent; objects are placed from their vertex bounds).
#[derive(Debug, Clone, PartialEq)]
pub struct PartsShape {
    /// The parts, in the centred frame.
    pub parts: Vec<ConvexPart>,
    /// Half extents of the bounds, m.
    pub half: Vector3<f64>,
    /// Largest horizontal distance of a vertex from the z axis, m.
    pub footprint: f64,
    /// Where it comes from.
    pub source: PartsSource,
}

impl PartsShape {
    /// Centres `parts` on their bounds.
    pub fn new(parts: Vec<ConvexPart>, source: PartsSource) -> Self {
        let (lo, hi) = bounds(&parts);
        let centre = (lo + hi) * 0.5;
        let parts: Vec<ConvexPart> = parts.iter().map(|p| p.translated(&-centre)).collect();
        let footprint = parts
            .iter()
            .flat_map(|p| p.vertices.iter())
            .map(|v| v.x.hypot(v.y))
            .fold(0.0, f64::max);
        Self {
            parts,
            half: (hi - lo) * 0.5,
            footprint,
            source,
        }
    }
}

/// An object's shape in its own frame (origin at the centre, z up).
#[derive(Debug, Clone, PartialEq)]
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
    /// Convex parts (a mesh or a built-in object).
    Parts(Arc<PartsShape>),
}

impl Shape {
    /// Half the height, m.
    pub fn half_height(&self) -> f64 {
        match self {
            Shape::Box { half } => half.z,
            Shape::Cylinder { half_height, .. } => *half_height,
            Shape::Parts(p) => p.half.z,
        }
    }

    /// Radius of the footprint's bounding circle, m.
    pub fn footprint_radius(&self) -> f64 {
        match self {
            Shape::Box { half } => half.x.hypot(half.y),
            Shape::Cylinder { radius, .. } => *radius,
            Shape::Parts(p) => p.footprint,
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
            Shape::Parts(p) => p.parts.iter().map(|q| q.volume).sum(),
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
    /// A shiny part of the surface, noisier and with dropouts (`None`: the whole surface has
    /// `surface_noise`).
    pub shiny: Option<ShinyFaces>,
}

/// The faces of an object that are shiny, as a transparent or glossy finish looks to a depth
/// camera: the faces whose outward normal lies within 45° of ±`axis` (object frame), and the
/// top if `top`, with their own σ_m and an extra dropout probability per pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShinyFaces {
    /// Unit axis in the object frame; both directions are shiny.
    pub axis: Vector3<f64>,
    /// The top too (outward normal within 45° of the object's +z).
    pub top: bool,
    /// σ_m of the shiny faces, m.
    pub sigma_m: f64,
    /// Probability that a pixel on a shiny face is missing, on top of the grazing dropout.
    pub dropout: f64,
}

impl SceneObject {
    /// σ_m and extra dropout of the surface with outward normal `world_normal` (world).
    pub fn finish_at(&self, world_normal: &Vector3<f64>) -> (f64, f64) {
        let Some(f) = &self.shiny else {
            return (self.surface_noise, 0.0);
        };
        let n = self.pose.rotation.inverse() * world_normal;
        let near = |v: f64| v >= std::f64::consts::FRAC_1_SQRT_2;
        if near(n.dot(&f.axis).abs()) || (f.top && near(n.z)) {
            (f.sigma_m, f.dropout)
        } else {
            (self.surface_noise, 0.0)
        }
    }
}

impl SceneObject {
    /// The world axis-aligned bounding box (min, max).
    pub fn aabb(&self) -> ([f64; 3], [f64; 3]) {
        let c = self.pose.translation.vector;
        let (hx, hy) = match &self.shape {
            Shape::Box { half } => {
                let r = self.pose.rotation.to_rotation_matrix();
                let m = r.matrix();
                (
                    m[(0, 0)].abs() * half.x + m[(0, 1)].abs() * half.y,
                    m[(1, 0)].abs() * half.x + m[(1, 1)].abs() * half.y,
                )
            }
            Shape::Cylinder { radius, .. } => (*radius, *radius),
            Shape::Parts(p) => {
                let mut lo = Vector3::repeat(f64::INFINITY);
                let mut hi = Vector3::repeat(f64::NEG_INFINITY);
                for v in p.parts.iter().flat_map(|q| q.vertices.iter()) {
                    let w = self.pose.rotation * v.coords;
                    lo = lo.inf(&w);
                    hi = hi.sup(&w);
                }
                return ((c + lo).into(), (c + hi).into());
            }
        };
        let hz = self.shape.half_height();
        (
            [c.x - hx, c.y - hy, c.z - hz],
            [c.x + hx, c.y + hy, c.z + hz],
        )
    }

    /// The wire record of the object.
    pub fn record(&self, is_target: bool) -> ObjectRecord {
        let mut mesh_path = [0u8; MESH_PATH_BYTES];
        let (kind, size, scale) = match &self.shape {
            Shape::Box { half } => (
                ShapeKind::Box,
                [2.0 * half.x, 2.0 * half.y, 2.0 * half.z],
                1.0,
            ),
            Shape::Cylinder {
                radius,
                half_height,
            } => (
                ShapeKind::Cylinder,
                [2.0 * radius, 2.0 * radius, 2.0 * half_height],
                1.0,
            ),
            Shape::Parts(p) => {
                let (kind, name, scale) = match &p.source {
                    PartsSource::Builtin(b) => {
                        (ShapeKind::Builtin, format!("builtin:{}", b.name()), 1.0)
                    }
                    PartsSource::Mesh { path, scale } => (ShapeKind::Mesh, path.clone(), scale.x),
                };
                let bytes = name.as_bytes();
                let n = bytes.len().min(MESH_PATH_BYTES - 1);
                mesh_path[..n].copy_from_slice(&bytes[..n]);
                (kind, (p.half * 2.0).into(), scale)
            }
        };
        ObjectRecord {
            kind: kind as u32,
            is_target: is_target as u32,
            size,
            scale,
            pose: Pose::from_isometry(&self.pose),
            mass: self.mass,
            friction: self.friction,
            surface_noise: self.surface_noise,
            mesh_path,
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

impl SceneObject {
    /// A procedural box or cylinder standing on the table at (x, y) with yaw about z, its mass
    /// from [`PROCEDURAL_DENSITY`], its friction [`PROCEDURAL_FRICTION`].
    pub fn procedural(shape: Shape, x: f64, y: f64, yaw: f64, surface_noise: f64) -> Self {
        let pose = Isometry3::from_parts(
            Translation3::new(x, y, shape.half_height()),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        );
        let mass = PROCEDURAL_DENSITY * shape.volume();
        Self {
            shape,
            pose,
            mass,
            friction: PROCEDURAL_FRICTION,
            surface_noise,
            shiny: None,
        }
    }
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

/// Surface-noise levels σ_m of the clutter objects, m, drawn uniformly: most surfaces are
/// matte, some glossy, some hard for the camera (the noise the method exists to handle).
pub const CLUTTER_SURFACE_NOISE: [f64; 4] = [0.0, 0.0, 0.001, 0.003];

/// One of [`CLUTTER_SURFACE_NOISE`], drawn uniformly.
pub fn random_surface_noise(rng: &mut ChaCha8Rng) -> f64 {
    CLUTTER_SURFACE_NOISE[rng.random_range(0..CLUTTER_SURFACE_NOISE.len())]
}

/// Where the single setup's objects come from.
#[derive(Debug, Clone, PartialEq)]
pub enum SingleObjects {
    /// The built-in procedural set.
    Builtin,
    /// Mesh folders under this directory (see [`crate::mesh`]).
    Meshes(std::path::PathBuf),
}

/// The shape, mass, friction and surface noise of the mesh object in `dir`.
fn mesh_parts(dir: &std::path::Path) -> Result<(PartsShape, f64, f64, f64), String> {
    let m = crate::mesh::load_mesh_folder(dir).map_err(|e| e.0)?;
    let volume: f64 = m.parts.iter().map(|p| p.volume).sum();
    let source = PartsSource::Mesh {
        path: m.path.display().to_string(),
        scale: m.scale,
    };
    Ok((
        PartsShape::new(m.parts, source),
        m.mass.unwrap_or(PROCEDURAL_DENSITY * volume),
        m.friction.unwrap_or(PROCEDURAL_FRICTION),
        0.0,
    ))
}

/// The mesh object in `dir` at the table's centre, in its mesh orientation, its bounds on the
/// table.
pub fn mesh_object(dir: &std::path::Path) -> Result<SceneObject, String> {
    let (shape, mass, friction, surface_noise) = mesh_parts(dir)?;
    Ok(SceneObject {
        pose: Isometry3::translation(0.0, 0.0, shape.half.z),
        shape: Shape::Parts(Arc::new(shape)),
        mass,
        friction,
        surface_noise,
        shiny: None,
    })
}

/// The single setup's object: one drawn from `source`, at a random position and yaw in the
/// square, resting on the table.
pub fn single_object(
    rng: &mut ChaCha8Rng,
    source: &SingleObjects,
    workspace_side: f64,
) -> Result<SceneObject, String> {
    let (shape, mass, friction, surface_noise) = match source {
        SingleObjects::Builtin => {
            let set = crate::procedural::BUILTIN_OBJECTS;
            let object = set[rng.random_range(0..set.len())];
            let parts = object.parts().map_err(|e| e.0)?;
            let shape = PartsShape::new(parts, PartsSource::Builtin(object));
            let volume: f64 = shape.parts.iter().map(|p| p.volume).sum();
            (
                shape,
                object.density() * volume,
                PROCEDURAL_FRICTION,
                object.surface_noise(),
            )
        }
        SingleObjects::Meshes(root) => {
            let dirs = crate::mesh::mesh_folders(root).map_err(|e| e.0)?;
            let dir = &dirs[rng.random_range(0..dirs.len())];
            mesh_parts(dir)?
        }
    };
    let half = 0.5 * workspace_side;
    let pose = Isometry3::from_parts(
        Translation3::new(
            rng.random_range(-half..half),
            rng.random_range(-half..half),
            shape.half.z,
        ),
        UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            rng.random_range(0.0..std::f64::consts::TAU),
        ),
    );
    Ok(SceneObject {
        shape: Shape::Parts(Arc::new(shape)),
        pose,
        mass,
        friction,
        surface_noise,
        shiny: None,
    })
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
            let shape = shape.clone();
            let collides = objects.iter().any(|o| {
                let d = (o.pose.translation.vector.xy() - Vector3::new(x, y, 0.0).xy()).norm();
                d < r + o.shape.footprint_radius() + PLACEMENT_MARGIN
            });
            if collides {
                continue;
            }
            let noise = random_surface_noise(rng);
            objects.push(SceneObject::procedural(shape, x, y, yaw, noise));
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
