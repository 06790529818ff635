//! Objects from OBJ meshes: one convex hull per `o` part (as PyBullet treats a V-HACD collision
//! mesh), with scale, mass and friction from a `model.urdf` beside the mesh when there is one.
//!
//! A mesh folder holds `collision_vhacd.obj` (or the mesh the URDF's `<collision>` names) and
//! optionally `model.urdf`. The URDF is read for three values only (collision mesh scale,
//! `<mass value>`, `<lateral_friction value>`); a missing or unreadable value falls back to
//! scale 1 and the caller's density and friction.

use crate::convex::{ConvexPart, HullError};
use nalgebra::{Point3, Vector3};
use std::path::{Path, PathBuf};

/// A mesh object as loaded, in the mesh's own frame.
#[derive(Debug, Clone)]
pub struct MeshObject {
    /// The OBJ file.
    pub path: PathBuf,
    /// Convex parts, scaled.
    pub parts: Vec<ConvexPart>,
    /// Scale applied per axis.
    pub scale: Vector3<f64>,
    /// Mass from the URDF, kg.
    pub mass: Option<f64>,
    /// Friction from the URDF.
    pub friction: Option<f64>,
}

/// Why a mesh folder could not be loaded.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshError(pub String);

impl From<HullError> for MeshError {
    fn from(e: HullError) -> Self {
        MeshError(e.0)
    }
}

/// The value of attribute `name` in the first element `tag` of `text` (crude but enough for
/// the few URDF values read here).
fn attribute<'a>(text: &'a str, tag: &str, name: &str) -> Option<&'a str> {
    let start = text.find(&format!("<{tag}"))?;
    let element = &text[start..start + text[start..].find('>')?];
    let key = format!("{name}=\"");
    let at = element.find(&key)? + key.len();
    Some(&element[at..at + element[at..].find('"')?])
}

/// What a URDF says: the collision mesh (file name, scale), mass, lateral friction.
#[derive(Debug, Default)]
struct UrdfValues {
    mesh: Option<(String, Vector3<f64>)>,
    mass: Option<f64>,
    friction: Option<f64>,
}

fn read_urdf(text: &str) -> UrdfValues {
    let collision = text.find("<collision").map(|i| &text[i..]);
    let mesh = collision.and_then(|c| {
        let file = attribute(c, "mesh", "filename")?.to_string();
        let scale = attribute(c, "mesh", "scale")
            .map(|s| {
                let v: Vec<f64> = s
                    .split_whitespace()
                    .filter_map(|x| x.parse().ok())
                    .collect();
                if v.len() == 3 {
                    Vector3::new(v[0], v[1], v[2])
                } else {
                    Vector3::repeat(1.0)
                }
            })
            .unwrap_or_else(|| Vector3::repeat(1.0));
        Some((file, scale))
    });
    let number = |tag: &str| attribute(text, tag, "value").and_then(|v| v.trim().parse().ok());
    UrdfValues {
        mesh,
        mass: number("mass"),
        friction: number("lateral_friction"),
    }
}

/// Loads the mesh object in `dir`.
pub fn load_mesh_folder(dir: &Path) -> Result<MeshObject, MeshError> {
    let urdf = std::fs::read_to_string(dir.join("model.urdf")).ok();
    let UrdfValues {
        mesh,
        mass,
        friction,
    } = urdf.as_deref().map(read_urdf).unwrap_or_default();
    let (file, scale) =
        mesh.unwrap_or_else(|| ("collision_vhacd.obj".into(), Vector3::repeat(1.0)));
    let path = dir.join(file);
    let (models, _) = tobj::load_obj(&path, &tobj::LoadOptions::default())
        .map_err(|e| MeshError(format!("{}: {e}", path.display())))?;
    let mut parts = Vec::with_capacity(models.len());
    for m in &models {
        let pts: Vec<Point3<f64>> = m
            .mesh
            .positions
            .chunks_exact(3)
            .map(|p| {
                Point3::new(
                    p[0] as f64 * scale.x,
                    p[1] as f64 * scale.y,
                    p[2] as f64 * scale.z,
                )
            })
            .collect();
        parts.push(
            ConvexPart::hull(&pts)
                .map_err(|e| MeshError(format!("{} part {}: {}", path.display(), m.name, e.0)))?,
        );
    }
    if parts.is_empty() {
        return Err(MeshError(format!("{}: no parts", path.display())));
    }
    Ok(MeshObject {
        path,
        parts,
        scale,
        mass: mass.filter(|m: &f64| m.is_finite() && *m > 0.0),
        friction: friction.filter(|f: &f64| f.is_finite() && *f >= 0.0),
    })
}

/// The mesh folders under `root` (each subdirectory with an `.obj` in it), sorted by name so
/// that a seed picks the same object everywhere.
pub fn mesh_folders(root: &Path) -> Result<Vec<PathBuf>, MeshError> {
    let entries =
        std::fs::read_dir(root).map_err(|e| MeshError(format!("{}: {e}", root.display())))?;
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_dir()
                && std::fs::read_dir(p).is_ok_and(|mut d| {
                    d.any(|f| f.is_ok_and(|f| f.path().extension().is_some_and(|x| x == "obj")))
                })
        })
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        return Err(MeshError(format!("{}: no mesh folders", root.display())));
    }
    Ok(dirs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urdf_values_are_read() {
        let text = r#"<robot><link><contact><lateral_friction value="0.5"/></contact>
            <inertial><mass value=".404"/></inertial>
            <visual><geometry><mesh filename="v.obj" scale="2 2 2"/></geometry></visual>
            <collision><geometry><mesh filename="c.obj" scale="0.7 0.7 0.8"/></geometry></collision>
            </link></robot>"#;
        let values = read_urdf(text);
        let (file, scale) = values.mesh.unwrap();
        assert_eq!(file, "c.obj");
        assert_eq!(scale, Vector3::new(0.7, 0.7, 0.8));
        assert_eq!(values.mass, Some(0.404));
        assert_eq!(values.friction, Some(0.5));
    }

    #[test]
    fn every_ycb_object_in_assets_loads() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/ycb");
        let dirs = mesh_folders(&root).expect("assets/ycb is in the repository");
        assert!(dirs.len() >= 10);
        for d in dirs {
            let m = load_mesh_folder(&d).unwrap();
            let (lo, hi) = crate::convex::bounds(&m.parts);
            let size = hi - lo;
            assert!(
                size.max() > 0.02 && size.max() < 0.5,
                "{}: {size:?}",
                d.display()
            );
            assert!(m.mass.is_some(), "{}: mass from the URDF", d.display());
        }
    }
}
