//! Objects from OBJ meshes: one convex hull per `o` part (as PyBullet treats a V-HACD collision
//! mesh), with scale, mass and friction from a `model.urdf` beside the mesh when there is one.
//!
//! A mesh folder holds `collision_vhacd.obj` (or the mesh the URDF's `<collision>` names) and
//! optionally `model.urdf`. The URDF (parsed as XML) is read for three values only (collision
//! mesh scale, `<mass value>`, `<lateral_friction value>`); a missing value falls back to
//! scale 1 and the caller's density and friction, a file that is not XML is an error.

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

/// What a URDF says: the collision mesh (file name, scale), mass, lateral friction.
#[derive(Debug, Default)]
struct UrdfValues {
    mesh: Option<(String, Vector3<f64>)>,
    mass: Option<f64>,
    friction: Option<f64>,
}

/// Reads the three values pcag uses from a URDF: `<collision>`'s `<mesh filename scale>`,
/// `<inertial>`'s `<mass value>` and `<contact>`'s `<lateral_friction value>` (the first of
/// each). A value left out is `None`; text that is not XML is an error.
fn read_urdf(text: &str) -> Result<UrdfValues, String> {
    let doc = roxmltree::Document::parse(text).map_err(|e| e.to_string())?;
    let first = |parent: &str, tag: &str| {
        doc.descendants()
            .filter(|n| n.has_tag_name(parent))
            .find_map(|p| p.descendants().find(|n| n.has_tag_name(tag)))
    };
    let number = |parent: &str, tag: &str| {
        first(parent, tag)
            .and_then(|n| n.attribute("value"))
            .and_then(|v| v.trim().parse().ok())
    };
    let mesh = first("collision", "mesh").and_then(|m| {
        let file = m.attribute("filename")?.to_string();
        let scale = m
            .attribute("scale")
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
    Ok(UrdfValues {
        mesh,
        mass: number("inertial", "mass"),
        friction: number("contact", "lateral_friction"),
    })
}

/// Loads the mesh object in `dir`.
pub fn load_mesh_folder(dir: &Path) -> Result<MeshObject, MeshError> {
    let urdf_path = dir.join("model.urdf");
    let values = match std::fs::read_to_string(&urdf_path) {
        Ok(text) => read_urdf(&text)
            .map_err(|e| MeshError(format!("{}: not a readable URDF: {e}", urdf_path.display())))?,
        Err(_) => UrdfValues::default(),
    };
    let UrdfValues {
        mesh,
        mass,
        friction,
    } = values;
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
        let values = read_urdf(text).unwrap();
        let (file, scale) = values.mesh.unwrap();
        assert_eq!(file, "c.obj");
        assert_eq!(scale, Vector3::new(0.7, 0.7, 0.8));
        assert_eq!(values.mass, Some(0.404));
        assert_eq!(values.friction, Some(0.5));
        // The YCB files' declaration says version 0.0; they are read all the same.
        let declared = format!("<?xml version=\"0.0\" ?>\n{text}");
        assert_eq!(read_urdf(&declared).unwrap().mass, Some(0.404));
        // A file that is not XML is an error, not silently the defaults.
        assert!(read_urdf("<robot><link></robot>").is_err());
        let left_out = read_urdf("<robot/>").unwrap();
        assert!(left_out.mesh.is_none() && left_out.mass.is_none());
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
