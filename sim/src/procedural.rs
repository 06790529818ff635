//! The built-in object set of the single setup: household shapes made by revolving or sweeping
//! profiles, as convex parts, so that the simulator runs without data files.
//!
//! Solids of revolution (bottle, can) are stacks of frustums; hollow ones (mug, bowl) are a
//! bottom disc and a wall of annular sectors; the mug's handle and the banana are swept
//! sections, one hull between consecutive cross-sections. Every part is in the object frame
//! with the base at z = 0 (the scene re-centres it).

use crate::convex::{ConvexPart, HullError};
use nalgebra::{Point3, Vector3};
use std::f64::consts::{PI, TAU};

/// Segments around a circle.
const AROUND: usize = 20;

/// One of the built-in objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BuiltinObject {
    /// A 0.23 m drinks bottle with a neck.
    Bottle,
    /// A 0.12 m food can.
    Can,
    /// A mug with a handle.
    Mug,
    /// A cereal bowl.
    Bowl,
    /// A banana lying on the table.
    Banana,
}

/// Every built-in object, in a fixed order (the single setup draws from it).
pub const BUILTIN_OBJECTS: [BuiltinObject; 5] = [
    BuiltinObject::Bottle,
    BuiltinObject::Can,
    BuiltinObject::Mug,
    BuiltinObject::Bowl,
    BuiltinObject::Banana,
];

impl BuiltinObject {
    /// Its name in reports (`builtin:<name>` in an ObjectRecord's mesh path).
    pub fn name(self) -> &'static str {
        match self {
            BuiltinObject::Bottle => "bottle",
            BuiltinObject::Can => "can",
            BuiltinObject::Mug => "mug",
            BuiltinObject::Bowl => "bowl",
            BuiltinObject::Banana => "banana",
        }
    }

    /// The object of a name.
    pub fn from_name(name: &str) -> Option<Self> {
        BUILTIN_OBJECTS.into_iter().find(|o| o.name() == name)
    }

    /// Density of its material, kg/m³ (of the part volumes: the bottle and can count as
    /// partly filled, the mug and bowl as ceramic shells, the banana as fruit).
    pub fn density(self) -> f64 {
        match self {
            BuiltinObject::Bottle => 350.0,
            BuiltinObject::Can => 500.0,
            BuiltinObject::Mug => 1500.0,
            BuiltinObject::Bowl => 1500.0,
            BuiltinObject::Banana => 900.0,
        }
    }

    /// Its extra surface noise σ_m, m: the clear bottle and the glazed mug and bowl are hard
    /// for a depth camera.
    pub fn surface_noise(self) -> f64 {
        match self {
            BuiltinObject::Bottle => 0.004,
            BuiltinObject::Mug | BuiltinObject::Bowl => 0.002,
            BuiltinObject::Can | BuiltinObject::Banana => 0.0,
        }
    }

    /// Its convex parts, base at z = 0.
    pub fn parts(self) -> Result<Vec<ConvexPart>, HullError> {
        match self {
            BuiltinObject::Bottle => revolved_solid(&[
                (0.0, 0.032),
                (0.14, 0.032),
                (0.18, 0.016),
                (0.19, 0.013),
                (0.23, 0.013),
            ]),
            BuiltinObject::Can => revolved_solid(&[(0.0, 0.033), (0.12, 0.033)]),
            BuiltinObject::Mug => {
                let mut parts = revolved_shell(&[(0.0, 0.04), (0.095, 0.04)], 0.005, 0.006)?;
                parts.extend(swept(&handle_path(), 0.006, 6)?);
                Ok(parts)
            }
            BuiltinObject::Bowl => {
                revolved_shell(&[(0.0, 0.035), (0.025, 0.062), (0.06, 0.08)], 0.005, 0.005)
            }
            BuiltinObject::Banana => swept(&banana_path(), 0.0, 10),
        }
    }
}

fn circle(z: f64, r: f64) -> impl Iterator<Item = Point3<f64>> {
    (0..AROUND).map(move |k| {
        let a = TAU * k as f64 / AROUND as f64;
        Point3::new(r * a.cos(), r * a.sin(), z)
    })
}

/// Frustums between consecutive profile points (z, radius).
fn revolved_solid(profile: &[(f64, f64)]) -> Result<Vec<ConvexPart>, HullError> {
    profile
        .windows(2)
        .map(|w| {
            let pts: Vec<Point3<f64>> = circle(w[0].0, w[0].1)
                .chain(circle(w[1].0, w[1].1))
                .collect();
            ConvexPart::hull(&pts)
        })
        .collect()
}

/// A hollow solid of revolution: a bottom disc of `bottom` thickness and a wall of `wall`
/// thickness inside the outer profile (z, radius), as annular sectors.
fn revolved_shell(
    profile: &[(f64, f64)],
    wall: f64,
    bottom: f64,
) -> Result<Vec<ConvexPart>, HullError> {
    let outer = |z: f64| {
        for w in profile.windows(2) {
            if z <= w[1].0 {
                let f = (z - w[0].0) / (w[1].0 - w[0].0);
                return w[0].1 + f * (w[1].1 - w[0].1);
            }
        }
        profile[profile.len() - 1].1
    };
    let mut parts = vec![ConvexPart::hull(
        &circle(0.0, profile[0].1)
            .chain(circle(bottom, outer(bottom)))
            .collect::<Vec<_>>(),
    )?];
    let mut zs: Vec<f64> = vec![bottom];
    zs.extend(profile.iter().map(|p| p.0).filter(|z| *z > bottom));
    for w in zs.windows(2) {
        let (z0, z1) = (w[0], w[1]);
        let (r0, r1) = (outer(z0), outer(z1));
        for k in 0..AROUND {
            let (a0, a1) = (
                TAU * k as f64 / AROUND as f64,
                TAU * (k + 1) as f64 / AROUND as f64,
            );
            let mut pts = Vec::with_capacity(8);
            for (z, r) in [(z0, r0), (z1, r1)] {
                for a in [a0, a1] {
                    for rr in [r, r - wall] {
                        pts.push(Point3::new(rr * a.cos(), rr * a.sin(), z));
                    }
                }
            }
            parts.push(ConvexPart::hull(&pts)?);
        }
    }
    Ok(parts)
}

/// A centre line with a section radius at each point.
type Path = Vec<(Point3<f64>, f64)>;

/// The mug's handle: a half ring in the xz plane outside the wall.
fn handle_path() -> Path {
    let (cx, cz, r) = (0.04, 0.05, 0.028);
    (0..=6)
        .map(|k| {
            let a = -PI / 2.0 + PI * k as f64 / 6.0;
            (
                Point3::new(cx - 0.004 + r * a.cos(), 0.0, cz + r * a.sin()),
                0.006,
            )
        })
        .collect()
}

/// The banana: an arc in the xy plane, its section tapering to both ends, lying on the table.
fn banana_path() -> Path {
    let (radius, span) = (0.11, 110f64.to_radians());
    (0..=10)
        .map(|k| {
            let f = k as f64 / 10.0;
            let a = -span / 2.0 + span * f;
            let section = 0.008 + 0.011 * (PI * f).sin();
            (
                Point3::new(radius * a.cos(), radius * a.sin(), 0.019),
                section,
            )
        })
        .collect()
}

/// Hulls between consecutive circular cross-sections of a path; `min_radius` floors the
/// section radius. `sides` is the polygon's side count.
fn swept(path: &Path, min_radius: f64, sides: usize) -> Result<Vec<ConvexPart>, HullError> {
    let section = |i: usize| -> Vec<Point3<f64>> {
        let (p, r) = path[i];
        let r = r.max(min_radius);
        let prev = path[i.saturating_sub(1)].0;
        let next = path[(i + 1).min(path.len() - 1)].0;
        let t = (next - prev).normalize();
        let a = if t.z.abs() < 0.9 {
            Vector3::z()
        } else {
            Vector3::x()
        };
        let u = t.cross(&a).normalize();
        let v = t.cross(&u);
        (0..sides)
            .map(|k| {
                let ang = TAU * k as f64 / sides as f64;
                p + (u * ang.cos() + v * ang.sin()) * r
            })
            .collect()
    };
    (0..path.len() - 1)
        .map(|i| {
            let mut pts = section(i);
            pts.extend(section(i + 1));
            ConvexPart::hull(&pts)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convex::bounds;

    #[test]
    fn every_builtin_object_builds_with_household_size_and_mass() {
        for o in BUILTIN_OBJECTS {
            let parts = o.parts().unwrap();
            let (lo, hi) = bounds(&parts);
            let size = hi - lo;
            let volume: f64 = parts.iter().map(|p| p.volume).sum();
            let mass = volume * o.density();
            // Within 2 mm: the banana's section is a polygon, not a circle.
            assert!(
                lo.z.abs() < 0.002,
                "{}: base at z = 0, got {}",
                o.name(),
                lo.z
            );
            assert!(
                size.max() > 0.05 && size.max() < 0.3,
                "{}: size {size:?}",
                o.name()
            );
            assert!(mass > 0.02 && mass < 0.6, "{}: mass {mass}", o.name());
            assert_eq!(BuiltinObject::from_name(o.name()), Some(o));
        }
    }

    #[test]
    fn the_mug_is_hollow_and_the_can_is_not() {
        let mug = BuiltinObject::Mug.parts().unwrap();
        let inside = Vector3::new(0.0, 0.0, 0.05);
        assert!(!mug.iter().any(|p| p.contains(&inside, 0.0)));
        let can = BuiltinObject::Can.parts().unwrap();
        assert!(can.iter().any(|p| p.contains(&inside, 0.0)));
    }
}
