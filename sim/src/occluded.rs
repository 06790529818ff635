//! The *occluded* setup: a short target packed between two walls of taller neighbours, so that
//! its graspable sides can be seen only along the corridor between the walls — not from the
//! start view, not from straight above. It exists to show what active perception is for: a
//! fixed view cannot find the grasp, a policy that looks along the corridor can.
//!
//! Generated from the seed, with these parameters (fixed before any policy ran on it):
//! - the target at the centre: a box or cylinder [`TARGET_WIDTH`] across (graspable by the
//!   8 cm Panda hand) and [`TARGET_HEIGHT`] tall, a box's faces within [`TARGET_YAW_SPREAD`]
//!   of the corridor;
//! - a corridor through the target whose axis lies within [`CORRIDOR_AXIS_SPREAD`] of world x
//!   (so that it opens away from the start view, which looks from −y), [`CORRIDOR_HALF_WIDTH`]
//!   wide on either side of the axis: room for the hand's palm (±3.2 cm) to come down with its
//!   fingers closing along the axis; closing across it, the 20 cm palm meets the walls;
//! - [`NEIGHBOURS`] taller boxes or cylinders ([`NEIGHBOUR_WIDTH`] across,
//!   [`NEIGHBOUR_HEIGHT`] tall), split between the two walls that line the corridor, spread
//!   along [`WALL_SPAN`] of it, moved along it until they do not overlap.

use crate::scene::{random_surface_noise, SceneObject, Shape, PLACEMENT_MARGIN};
use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::ops::Range;

/// Footprint of the target (box side or cylinder diameter), m.
pub const TARGET_WIDTH: Range<f64> = 0.04..0.06;
/// Height of the target, m.
pub const TARGET_HEIGHT: Range<f64> = 0.05..0.08;
/// Number of neighbours (inclusive range).
pub const NEIGHBOURS: std::ops::RangeInclusive<usize> = 6..=8;
/// Footprint of a neighbour, m.
pub const NEIGHBOUR_WIDTH: Range<f64> = 0.04..0.07;
/// Height of a neighbour, m.
pub const NEIGHBOUR_HEIGHT: Range<f64> = 0.14..0.20;
/// Half-width of the corridor, m: no neighbour's footprint comes closer to its axis.
pub const CORRIDOR_HALF_WIDTH: f64 = 0.055;
/// How far the corridor's axis may turn from world x, rad.
pub const CORRIDOR_AXIS_SPREAD: f64 = 30.0 * PI / 180.0;
/// How far a box target's faces may turn from the corridor, rad (one face pair faces along
/// it, so that the grasp that closes along the corridor exists).
pub const TARGET_YAW_SPREAD: f64 = 10.0 * PI / 180.0;
/// Extent of each wall along the corridor, centred on the target, m.
pub const WALL_SPAN: f64 = 0.22;

fn upright(rng: &mut ChaCha8Rng, width: Range<f64>, height: Range<f64>) -> Shape {
    if rng.random_bool(0.5) {
        Shape::Box {
            half: Vector3::new(
                0.5 * rng.random_range(width.clone()),
                0.5 * rng.random_range(width),
                0.5 * rng.random_range(height),
            ),
        }
    } else {
        Shape::Cylinder {
            radius: 0.5 * rng.random_range(width),
            half_height: 0.5 * rng.random_range(height),
        }
    }
}

fn object(rng: &mut ChaCha8Rng, shape: Shape, x: f64, y: f64, yaw: f64) -> SceneObject {
    let noise = random_surface_noise(rng);
    SceneObject::procedural(shape, x, y, yaw, noise)
}

/// The objects of the occluded setup; the target is the first.
pub fn occluded_objects(rng: &mut ChaCha8Rng) -> Vec<SceneObject> {
    let target_shape = upright(rng, TARGET_WIDTH, TARGET_HEIGHT);
    let axis = rng.random_range(-CORRIDOR_AXIS_SPREAD..CORRIDOR_AXIS_SPREAD);
    let yaw = axis + rng.random_range(-TARGET_YAW_SPREAD..TARGET_YAW_SPREAD);
    let mut objects = vec![object(rng, target_shape, 0.0, 0.0, yaw)];
    let (along, across) = (
        Vector3::new(axis.cos(), axis.sin(), 0.0),
        Vector3::new(-axis.sin(), axis.cos(), 0.0),
    );
    let count = rng.random_range(NEIGHBOURS);
    for (side, n) in [(1.0, count.div_ceil(2)), (-1.0, count / 2)] {
        for k in 0..n {
            let shape = upright(rng, NEIGHBOUR_WIDTH, NEIGHBOUR_HEIGHT);
            let r = shape.footprint_radius();
            let slot = WALL_SPAN / n as f64;
            let mut x =
                -0.5 * WALL_SPAN + slot * (k as f64 + 0.5) + rng.random_range(-0.1..0.1) * slot;
            let y = side * (CORRIDOR_HALF_WIDTH + r + rng.random_range(0.0..0.01));
            // Along the wall, away from the middle, until clear of the neighbours so far.
            let step = if x < 0.0 { -0.005 } else { 0.005 };
            for _ in 0..60 {
                let at = along * x + across * y;
                let clear = objects[1..].iter().all(|o| {
                    let d = (o.pose.translation.vector.xy() - at.xy()).norm();
                    d >= r + o.shape.footprint_radius() + PLACEMENT_MARGIN
                });
                if clear {
                    break;
                }
                x += step;
            }
            let at = along * x + across * y;
            let yaw = rng.random_range(0.0..2.0 * PI);
            objects.push(object(rng, shape, at.x, at.y, yaw));
        }
    }
    objects
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn a_short_target_lies_in_a_corridor_between_walls_of_taller_neighbours() {
        for seed in 0..50 {
            let objects = occluded_objects(&mut ChaCha8Rng::seed_from_u64(seed));
            assert!(NEIGHBOURS.contains(&(objects.len() - 1)), "seed {seed}");
            let top = 2.0 * objects[0].shape.half_height();
            for (i, o) in objects.iter().enumerate().skip(1) {
                assert!(
                    2.0 * o.shape.half_height() > top + 0.05,
                    "seed {seed}: taller"
                );
                let p = o.pose.translation.vector;
                for other in &objects[..i] {
                    let d = (other.pose.translation.vector.xy() - p.xy()).norm();
                    let touch = o.shape.footprint_radius() + other.shape.footprint_radius();
                    assert!(d > touch, "seed {seed}: objects {i} overlap");
                }
            }
            // Some axis within 30° of x keeps every neighbour's footprint out of the corridor.
            let clear = |axis: f64| {
                let across = Vector3::new(-axis.sin(), axis.cos(), 0.0);
                objects[1..].iter().all(|o| {
                    let y = o.pose.translation.vector.dot(&across).abs();
                    y - o.shape.footprint_radius() >= CORRIDOR_HALF_WIDTH - 1e-9
                })
            };
            let found = (-300..=300).any(|d| clear(d as f64 * PI / 1800.0));
            assert!(found, "seed {seed}: no corridor near x");
        }
    }
}
