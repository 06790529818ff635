//! Whether the arm can put its tool at a pose: position-level IK by iterated damped least
//! squares from a given configuration, within the joint limits.

use nalgebra::{Isometry3, Matrix6, SVector, Vector6};

use super::kinematics::{Joints, Kinematics};
use super::panda::{JointLimits, DOF};

/// Tolerances and effort of [`solve_pose`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachConfig {
    /// Largest position error accepted, m.
    pub position_tolerance: f64,
    /// Largest orientation error accepted, rad.
    pub angle_tolerance: f64,
    /// Iterations at most.
    pub iterations: usize,
    /// Damping of each iteration.
    pub damping: f64,
    /// Largest joint change per iteration, rad.
    pub max_step: f64,
}

impl Default for ReachConfig {
    fn default() -> Self {
        Self {
            position_tolerance: 1e-4,
            angle_tolerance: 1e-3,
            iterations: 200,
            damping: 0.02,
            max_step: 0.2,
        }
    }
}

/// A pose the arm did not reach: the closest configuration found and its errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unreachable {
    /// The configuration closest to the pose.
    pub q: Joints,
    /// Its position error, m.
    pub position_error: f64,
    /// Its orientation error, rad.
    pub angle_error: f64,
}

/// The pose error of `current` to `target`: translation then rotation vector, world.
fn pose_error(current: &Isometry3<f64>, target: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// A configuration within `limits` that puts the tool of `kin` at `target`, found from `start`
/// (so the answer is the solution near it, as a differential controller would reach), or why
/// not.
pub fn solve_pose(
    kin: &Kinematics,
    limits: &JointLimits,
    start: &Joints,
    target: &Isometry3<f64>,
    config: &ReachConfig,
) -> Result<Joints, Unreachable> {
    let mut q = *start;
    let mut best: Option<Unreachable> = None;
    for _ in 0..=config.iterations {
        let (pose, j) = kin.tool_pose_and_jacobian(&q);
        let e = pose_error(&pose, target);
        let (pe, ae) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        if pe <= config.position_tolerance && ae <= config.angle_tolerance {
            return Ok(q);
        }
        // Compare errors as metres, a radian weighing as 0.1 m.
        let score = |u: &Unreachable| u.position_error + 0.1 * u.angle_error;
        let here = Unreachable {
            q,
            position_error: pe,
            angle_error: ae,
        };
        if best.is_none_or(|b| score(&here) < score(&b)) {
            best = Some(here);
        }
        let a = j * j.transpose() + Matrix6::identity() * config.damping.powi(2);
        let Some(chol) = a.cholesky() else { break };
        let mut dq: SVector<f64, DOF> = j.transpose() * chol.solve(&e);
        let largest = dq.amax();
        if largest > config.max_step {
            dq *= config.max_step / largest;
        }
        for i in 0..DOF {
            q[i] = (q[i] + dq[i]).clamp(limits.q_min[i], limits.q_max[i]);
        }
    }
    Err(best.unwrap_or(Unreachable {
        q,
        position_error: f64::INFINITY,
        angle_error: f64::INFINITY,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::panda::{grasp_in_flange, PANDA_LIMITS, PANDA_READY};
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn kin() -> Kinematics {
        Kinematics::new(Isometry3::identity(), grasp_in_flange())
    }

    #[test]
    fn a_pose_of_a_known_configuration_is_reached() {
        let kin = kin();
        let mut goal = PANDA_READY;
        goal[0] += 0.4;
        goal[1] += 0.2;
        goal[3] += 0.3;
        goal[5] -= 0.2;
        let target = kin.tool_pose(&goal);
        let q = solve_pose(
            &kin,
            &PANDA_LIMITS,
            &PANDA_READY,
            &target,
            &Default::default(),
        )
        .expect("reachable");
        let reached = kin.tool_pose(&q);
        assert!((reached.translation.vector - target.translation.vector).norm() < 1e-4);
        assert!(reached.rotation.angle_to(&target.rotation) < 1e-3);
        for (i, qi) in q.iter().enumerate() {
            assert!(*qi >= PANDA_LIMITS.q_min[i] && *qi <= PANDA_LIMITS.q_max[i]);
        }
    }

    #[test]
    fn a_pose_beyond_the_reach_is_refused() {
        let kin = kin();
        let far = Isometry3::from_parts(
            Translation3::new(1.2, 0.0, 0.3),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        let err = solve_pose(&kin, &PANDA_LIMITS, &PANDA_READY, &far, &Default::default())
            .expect_err("1.2 m away is beyond the Panda's 0.855 m reach");
        assert!(err.position_error > 0.2, "{err:?}");
    }
}
