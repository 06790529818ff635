//! The exploration velocity law and the limits every command passes through.

use config::ControllerConfig;
use nalgebra::{UnitQuaternion, Vector3};
use pcag_core::geometry::clamp_norm;

/// Gain of the outward push when the camera is inside the view sphere (peer: 6).
pub const SPHERE_PUSH_GAIN: f64 = 6.0;

/// The exploration law: the camera moves towards the target view along the view sphere, and
/// turns to keep looking at the centre. Limits are applied separately ([`limit`], then
/// [`keep_outside_sphere`]).
///
/// With u the camera's direction from the centre, r its distance and u_d the target's
/// direction: v = k·(r·θ·t + (max(r_d, R) − r)·u), θ the angle between u and u_d and t the unit
/// tangent of the great circle from u to u_d. The first term moves along the sphere at the
/// camera's distance; the second approaches the sphere from outside (never aiming inside it).
/// Inside the sphere the peer's outward push 6·e_n is added. For a target directly opposite,
/// the great circle goes over the top (or, from the top, along +x).
pub fn explore_twist(
    camera_position: &Vector3<f64>,
    camera_rotation: &UnitQuaternion<f64>,
    target_position: &Vector3<f64>,
    centre: &Vector3<f64>,
    radius: f64,
    config: &ControllerConfig,
) -> (Vector3<f64>, Vector3<f64>) {
    let k = config.position_gain_per_s;
    let offset = camera_position - centre;
    let goal = target_position - centre;
    let (r, r_goal) = (offset.norm(), goal.norm());
    let mut v = if r < 1e-9 || r_goal < 1e-9 {
        (target_position - camera_position) * k
    } else {
        let (u, u_goal) = (offset / r, goal / r_goal);
        let cos = u.dot(&u_goal).clamp(-1.0, 1.0);
        let theta = cos.acos();
        let along = u_goal - u * cos;
        let tangent = if along.norm() > 1e-9 {
            along.normalize()
        } else if cos < 0.0 {
            great_circle_over_the_top(&u)
        } else {
            Vector3::zeros()
        };
        (tangent * (r * theta) + u * (r_goal.max(radius) - r)) * k
    };
    if r < radius && r > 1e-9 {
        v += offset / r * SPHERE_PUSH_GAIN;
    }
    // Feed-forward: the turn rate that keeps the centre in view while moving at the speed the
    // limits will allow, v × d / |d|² with d the direction to the centre.
    let to_centre = centre - camera_position;
    let (v_allowed, _) = clamp_norm(v, config.max_linear_speed_m_s);
    let feed_forward = if to_centre.norm() > 1e-9 {
        v_allowed.cross(&to_centre) / to_centre.norm_squared()
    } else {
        Vector3::zeros()
    };
    let w = pointing_error(camera_position, camera_rotation, centre)
        * config.orientation_gain_per_s
        + feed_forward;
    (v, w)
}

/// The rotation (scaled axis, world) that turns the optical axis onto the centre by the
/// shortest way. The roll about the axis is left as it is: a "keep the image upright" frame
/// flips by 180° when the camera passes over the top, and chasing it would swing the axis.
fn pointing_error(
    camera_position: &Vector3<f64>,
    camera_rotation: &UnitQuaternion<f64>,
    centre: &Vector3<f64>,
) -> Vector3<f64> {
    let to_centre = centre - camera_position;
    if to_centre.norm() < 1e-9 {
        return Vector3::zeros();
    }
    let axis = camera_rotation * Vector3::z();
    UnitQuaternion::rotation_between(&axis, &to_centre)
        .map(|q| q.scaled_axis())
        .unwrap_or_else(|| {
            // Looking exactly away: turn about the camera's x axis.
            camera_rotation * Vector3::x() * std::f64::consts::PI
        })
}

/// A unit tangent at direction `u` that heads over the top of the sphere (towards +z), or along
/// +x when `u` is vertical.
fn great_circle_over_the_top(u: &Vector3<f64>) -> Vector3<f64> {
    let up = Vector3::z() - u * u.z;
    if up.norm() > 1e-9 {
        up.normalize()
    } else {
        (Vector3::x() - u * u.x).normalize()
    }
}

/// Removes the part of an inward radial velocity that would take the camera inside the sphere
/// within `dt`. Returns the velocity and whether it changed.
pub fn keep_outside_sphere(
    linear: Vector3<f64>,
    position: &Vector3<f64>,
    centre: &Vector3<f64>,
    radius: f64,
    dt: f64,
) -> (Vector3<f64>, bool) {
    let offset = position - centre;
    let r = offset.norm();
    if r < 1e-9 || r < radius {
        return (linear, false);
    }
    let u = offset / r;
    let radial = linear.dot(&u);
    let allowed = -(r - radius) / dt;
    if radial < allowed {
        (linear + u * (allowed - radial), true)
    } else {
        (linear, false)
    }
}

/// Result of limiting a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limited {
    /// Linear velocity, world, m/s.
    pub linear: Vector3<f64>,
    /// Angular velocity, world, rad/s.
    pub angular: Vector3<f64>,
    /// True when any limit changed the command.
    pub clamped: bool,
}

/// Speed limits of one motion, m/s and rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLimits {
    /// Linear speed limit, m/s.
    pub linear: f64,
    /// Angular speed limit, rad/s.
    pub angular: f64,
}

impl SpeedLimits {
    /// The controller's configured limits (exploration and careful motion).
    pub fn of(config: &ControllerConfig) -> Self {
        Self {
            linear: config.max_linear_speed_m_s,
            angular: config.max_angular_speed_rad_s,
        }
    }
}

/// Limits a command: speed (to `speeds`), then acceleration relative to the measured twist over
/// `dt`, then the workspace (velocity components leading out of the box are removed at its
/// boundary). Non-finite input becomes a deceleration towards zero.
#[allow(clippy::too_many_arguments)]
pub fn limit(
    linear: Vector3<f64>,
    angular: Vector3<f64>,
    measured_linear: &Vector3<f64>,
    measured_angular: &Vector3<f64>,
    position: &Vector3<f64>,
    dt: f64,
    config: &ControllerConfig,
    speeds: SpeedLimits,
) -> Limited {
    let finite = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
    let (mut linear, mut angular, mut clamped) = if finite(&linear) && finite(&angular) {
        (linear, angular, false)
    } else {
        (Vector3::zeros(), Vector3::zeros(), true)
    };
    let (ml, ma) = (
        if finite(measured_linear) {
            *measured_linear
        } else {
            Vector3::zeros()
        },
        if finite(measured_angular) {
            *measured_angular
        } else {
            Vector3::zeros()
        },
    );
    let (l, c1) = clamp_norm(linear, speeds.linear);
    let (a, c2) = clamp_norm(angular, speeds.angular);
    let (dl, c3) = clamp_norm(l - ml, config.max_linear_accel_m_s2 * dt);
    let (da, c4) = clamp_norm(a - ma, config.max_angular_accel_rad_s2 * dt);
    linear = ml + dl;
    angular = ma + da;
    clamped |= c1 || c2 || c3 || c4;
    for axis in 0..3 {
        let leaving_low = position[axis] <= config.workspace_min_m[axis] && linear[axis] < 0.0;
        let leaving_high = position[axis] >= config.workspace_max_m[axis] && linear[axis] > 0.0;
        if leaving_low || leaving_high {
            linear[axis] = 0.0;
            clamped = true;
        }
    }
    Limited {
        linear,
        angular,
        clamped,
    }
}

/// Decelerates from the measured twist towards zero within the acceleration limits.
pub fn decelerate(
    measured_linear: &Vector3<f64>,
    measured_angular: &Vector3<f64>,
    position: &Vector3<f64>,
    dt: f64,
    config: &ControllerConfig,
) -> Limited {
    limit(
        Vector3::zeros(),
        Vector3::zeros(),
        measured_linear,
        measured_angular,
        position,
        dt,
        config,
        SpeedLimits::of(config),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use pcag_core::geometry::look_at;

    #[test]
    fn speed_acceleration_and_workspace_are_respected() {
        let c = ControllerConfig::default();
        let dt = 0.002;
        let big = Vector3::new(10.0, 0.0, 0.0);
        let out = limit(
            big,
            Vector3::zeros(),
            &Vector3::zeros(),
            &Vector3::zeros(),
            &Vector3::new(0.0, 0.0, 0.5),
            dt,
            &c,
            SpeedLimits::of(&c),
        );
        assert!(out.clamped);
        assert!((out.linear.norm() - c.max_linear_accel_m_s2 * dt).abs() < 1e-12);
        let moving = Vector3::new(0.05, 0.0, 0.0);
        let out = limit(
            big,
            Vector3::zeros(),
            &moving,
            &Vector3::zeros(),
            &Vector3::new(0.0, 0.0, 0.5),
            dt,
            &c,
            SpeedLimits::of(&c),
        );
        assert!(out.linear.norm() <= c.max_linear_speed_m_s + 1e-12);
        let at_floor = Vector3::new(0.0, 0.0, c.workspace_min_m[2]);
        let out = limit(
            Vector3::new(0.0, 0.0, -0.01),
            Vector3::zeros(),
            &Vector3::new(0.0, 0.0, -0.01),
            &Vector3::zeros(),
            &at_floor,
            dt,
            &c,
            SpeedLimits::of(&c),
        );
        assert_eq!(out.linear.z, 0.0);
    }

    #[test]
    fn non_finite_commands_become_a_finite_deceleration() {
        let c = ControllerConfig::default();
        let out = limit(
            Vector3::new(f64::NAN, 0.0, 0.0),
            Vector3::new(0.0, f64::INFINITY, 0.0),
            &Vector3::new(f64::NAN, 0.0, 0.0),
            &Vector3::zeros(),
            &Vector3::new(0.0, 0.0, 0.5),
            0.002,
            &c,
            SpeedLimits::of(&c),
        );
        assert!(out.clamped);
        assert!(out
            .linear
            .iter()
            .chain(out.angular.iter())
            .all(|v| v.is_finite()));
        assert_eq!(out.linear, Vector3::zeros());
    }

    #[test]
    fn inside_the_sphere_the_camera_is_pushed_outwards() {
        let c = ControllerConfig::default();
        let centre = Vector3::zeros();
        let cam = Vector3::new(0.0, 0.0, 0.2);
        let rot = look_at(&cam, &centre).rotation;
        let (v, w) = explore_twist(&cam, &rot, &Vector3::new(0.0, 0.0, 0.2), &centre, 0.35, &c);
        assert!(v.z > 5.0, "outward push along +z, got {v}");
        assert!(w.norm() < 1e-9, "already looking at the centre");
    }
}
