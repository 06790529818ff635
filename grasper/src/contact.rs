//! Where the fingers will touch (ours; the paper takes the pair's two points as the contacts).
//!
//! A flat pad closing on a curved object first touches where the object reaches furthest
//! towards it within the pad's area. On a pear grasped above or beside its widest part that is
//! the pad's tip or edge, not the pair's point, and there the surface may lean so far that the
//! object is squeezed out. Each finger is therefore closed through the map: its pad, as points
//! at about the voxel spacing, moves inward from the open hand until a pad point meets μ̂ < 0. The surface point nearest to that first touch is the finger's contact,
//! unless the pad reaches the pair's own point within [`SAME_CONTACT_VOXELS`] further: then
//! it rests on both, as a flat pad does on a flat face (the first touch of a flat face is
//! anywhere on it, often where interpolation rounds the corner with the table).

/// A pad that reaches the pair's point within this many voxels after its first touch rests on
/// the pair's point.
pub const SAME_CONTACT_VOXELS: f64 = 0.25;

use crate::sample::{read_at_grid, GridPose, Reading};
use nalgebra::{Isometry3, Point3, Vector3};
use pcag_core::hand::{FINGER_BASE_FROM_FLANGE, FINGER_SIZE, TCP_FROM_FLANGE};
use pcag_core::map_view::MapView;

/// A finger's pad face as points (x across the finger, z along the approach), grasp frame, m.
#[derive(Debug, Clone)]
pub struct Pad {
    points: Vec<(f64, f64)>,
}

impl Pad {
    /// The pad (the finger's inner face) with points at most `spacing` apart, edges included.
    pub fn new(spacing: f64) -> Self {
        let z0 = FINGER_BASE_FROM_FLANGE - TCP_FROM_FLANGE;
        let (width, length) = (FINGER_SIZE[0], FINGER_SIZE[2]);
        let nx = ((width / spacing).ceil() as usize).max(1);
        let nz = ((length / spacing).ceil() as usize).max(1);
        let mut points = Vec::with_capacity((nx + 1) * (nz + 1));
        for i in 0..=nx {
            for k in 0..=nz {
                let x = -0.5 * width + width * i as f64 / nx as f64;
                points.push((x, z0 + length * k as f64 / nz as f64));
            }
        }
        Self { points }
    }

    /// The pad's points, (x, z).
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }
}

/// What a closing finger meets first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Touch {
    /// A surface, first touched at `point` (world) with the pad `offset` from the centre plane.
    At {
        /// Where, world.
        point: Vector3<f64>,
        /// The pad's distance from the grasp frame's centre plane then, m.
        offset: f64,
    },
    /// An unobserved voxel: what the finger would meet is unknown.
    Unknown,
    /// Nothing: the finger closes fully.
    Nothing,
}

/// Closes the finger on `side` (+1 on the grasp frame's +y, −1 on −y) of the hand at `pose`
/// from half of `opening` towards the centre plane, and reports the first touch. Each pad point
/// moves inward by at least `step`, and by half its μ̂ where that is more (μ̂ bounds the
/// distance to the surface, roughly: the TSDF is projective); a point stops once it is behind
/// the best touch so far. Points outside the grid are free space (as in the collision check).
pub fn first_touch(
    map: &MapView,
    pose: &Isometry3<f64>,
    pad: &Pad,
    side: f64,
    opening: f64,
    step: f64,
) -> Touch {
    let size = map.geometry().voxel_size;
    let world = |x: f64, y: f64, z: f64| (pose * Point3::new(x, side * y, z)).coords;
    let to_grid = GridPose::new(map, pose);
    let mut best: Option<(f64, Vector3<f64>)> = None;
    for &(x, z) in &pad.points {
        let mut y = 0.5 * opening;
        // The last sample of this pad point: offset and μ̂.
        let mut previous: Option<(f64, f64)> = None;
        while y >= 0.0 && best.is_none_or(|(b, _)| y > b) {
            let at = to_grid.apply(&Vector3::new(x, side * y, z));
            let mu = match read_at_grid(map, at, size) {
                Reading::Outside => {
                    previous = None;
                    y -= step;
                    continue;
                }
                Reading::Unobserved => return Touch::Unknown,
                Reading::Mu(mu) => mu,
            };
            if mu < 0.0 {
                // The zero between the last (free) sample and this one.
                let touch = previous.map_or(y, |(py, pm)| py - (py - y) * pm / (pm - mu));
                if best.is_none_or(|(b, _)| touch > b) {
                    best = Some((touch, world(x, touch, z)));
                }
                break;
            }
            previous = Some((y, mu));
            y -= step.max(0.5 * mu);
        }
    }
    match best {
        Some((offset, point)) => Touch::At { point, offset },
        None => Touch::Nothing,
    }
}
