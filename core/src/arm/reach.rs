//! Whether the arm can put its tool at a pose: position-level IK by iterated damped least
//! squares from a given configuration, within the joint limits.

use nalgebra::{Isometry3, Matrix6, SVector, Translation3, UnitQuaternion, Vector3, Vector6};

use super::kinematics::{Joints, Kinematics};
use super::panda::{camera_in_flange, grasp_in_flange, JointLimits, DOF};
use crate::hand::{LIFT_M, PRE_GRASP_M};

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

/// Lowest height above the table (z = 0) of the joints after the shoulder and of the flange:
/// a coarse check of the arm against the table, m.
pub const TABLE_CLEARANCE_M: f64 = 0.03;

/// What the planner and the grasper ask of the arm: can it take the camera to a view, or the
/// hand through a grasp, from its current configuration?
#[derive(Debug, Clone)]
pub struct ArmReach {
    camera: Kinematics,
    hand: Kinematics,
    limits: JointLimits,
    config: ReachConfig,
}

impl ArmReach {
    /// The arm at `base` within `limits`, with the camera mount and the hand of
    /// [`super::panda`].
    pub fn new(base: Isometry3<f64>, limits: JointLimits) -> Self {
        Self {
            camera: Kinematics::new(base, camera_in_flange()),
            hand: Kinematics::new(base, grasp_in_flange()),
            limits,
            config: ReachConfig {
                iterations: 100,
                ..ReachConfig::default()
            },
        }
    }

    /// True when no joint after the shoulder, nor the flange, is below the table clearance.
    fn clear_of_table(&self, q: &Joints) -> bool {
        self.camera.frames(q)[2..]
            .iter()
            .all(|f| f.translation.z >= TABLE_CLEARANCE_M)
    }

    fn solve(&self, kin: &Kinematics, start: &Joints, pose: &Isometry3<f64>) -> Option<Joints> {
        solve_pose(kin, &self.limits, start, pose, &self.config)
            .ok()
            .filter(|q| self.clear_of_table(q))
    }

    /// The configuration that puts the camera at `pose`, reached from `start`.
    pub fn camera_at(&self, start: &Joints, pose: &Isometry3<f64>) -> Option<Joints> {
        self.solve(&self.camera, start, pose)
    }

    /// The configuration that puts the hand's grasp frame at `pose`, reached from `start`.
    pub fn hand_at(&self, start: &Joints, pose: &Isometry3<f64>) -> Option<Joints> {
        self.solve(&self.hand, start, pose)
    }

    /// The configuration at the grasp when the hand can take it: its pre-grasp pose from
    /// `start`, then the grasp pose, then the lift, each from the configuration before.
    pub fn grasp_path(&self, start: &Joints, grasp: &Isometry3<f64>) -> Option<Joints> {
        let pre = grasp * Translation3::new(0.0, 0.0, -PRE_GRASP_M);
        let lift = Translation3::from(Vector3::new(0.0, 0.0, LIFT_M)) * grasp;
        let at_grasp = self
            .hand_at(start, &pre)
            .and_then(|q| self.hand_at(&q, grasp))?;
        self.hand_at(&at_grasp, &lift).map(|_| at_grasp)
    }

    /// True when the hand can take the grasp at `grasp` (see [`Self::grasp_path`]).
    pub fn grasp_reachable(&self, start: &Joints, grasp: &Isometry3<f64>) -> bool {
        self.grasp_path(start, grasp).is_some()
    }

    /// The grasp as the arm takes it best: `grasp` or the same grasp turned by π about its
    /// approach (the two fingers swapped), whichever is reachable with the smaller joint motion
    /// from `start`; `None` when neither is.
    pub fn best_grasp(&self, start: &Joints, grasp: &Isometry3<f64>) -> Option<Isometry3<f64>> {
        let flipped =
            grasp * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        let motion = |q: &Joints| -> f64 { q.iter().zip(start).map(|(a, b)| (a - b).abs()).sum() };
        [*grasp, flipped]
            .into_iter()
            .filter_map(|g| self.grasp_path(start, &g).map(|q| (g, motion(&q))))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(g, _)| g)
    }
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
    fn a_grasp_below_the_table_or_out_of_reach_is_refused_and_one_in_front_accepted() {
        let reach = ArmReach::new(Isometry3::identity(), PANDA_LIMITS);
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let at = |x: f64, z: f64| Isometry3::from_parts(Translation3::new(x, 0.0, z), down);
        assert!(reach.grasp_reachable(&PANDA_READY, &at(0.45, 0.05)));
        assert!(
            !reach.grasp_reachable(&PANDA_READY, &at(1.0, 0.05)),
            "beyond reach"
        );
        // The hand's TCP at the table top puts the flange 0.1 m up, but a grasp from below
        // would need the arm under the table.
        let up = UnitQuaternion::identity();
        let from_below = Isometry3::from_parts(Translation3::new(0.45, 0.0, 0.05), up);
        assert!(
            !reach.grasp_reachable(&PANDA_READY, &from_below),
            "from below"
        );
    }

    /// A top grasp whose fingers close along the base's x needs the wrist at its limit one way
    /// round; turned by π it is the same grasp with the wrist near mid-range.
    #[test]
    fn of_a_grasp_and_its_turn_by_pi_the_one_with_less_wrist_motion_is_taken() {
        let reach = ArmReach::new(Isometry3::identity(), PANDA_LIMITS);
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let turn = |a: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a);
        let grasp =
            |a: f64| Isometry3::from_parts(Translation3::new(0.45, 0.0, 0.1), down * turn(a));
        for a in [0.0, 1.0, 2.0, 3.0, -2.5] {
            let best = reach
                .best_grasp(&PANDA_READY, &grasp(a))
                .expect("reachable");
            let q = reach.grasp_path(&PANDA_READY, &best).unwrap();
            let other = best * turn(std::f64::consts::PI);
            if let Some(q_other) = reach.grasp_path(&PANDA_READY, &other) {
                let motion = |q: &[f64; DOF]| -> f64 {
                    q.iter().zip(&PANDA_READY).map(|(x, y)| (x - y).abs()).sum()
                };
                assert!(motion(&q) <= motion(&q_other), "turn {a}");
            }
            // The same grasp: same position and approach.
            let z = |g: &Isometry3<f64>| g.rotation * Vector3::z();
            assert!((z(&best) - z(&grasp(a))).norm() < 1e-9);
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
