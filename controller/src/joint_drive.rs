//! The controller's Cartesian twist as joint speeds for an arm: differential IK on the robot
//! state's joints, within the joint limits (see [`pcag_core::arm::ik`]).

use config::{Config, RobotModel};
use nalgebra::Vector6;
use pcag_core::arm::ik::{DifferentialIk, JointMotion};
use pcag_core::arm::PANDA_LIMITS;
use wire::{JointCommand, RobotState};

/// Differential IK for the configured arm.
pub struct JointDrive {
    ik: DifferentialIk,
    dt: f64,
}

impl JointDrive {
    /// The drive of the configured robot; `None` for the free-flying camera.
    pub fn from_config(config: &Config) -> Option<Self> {
        (config.robot.model == RobotModel::Panda).then(|| Self {
            ik: DifferentialIk::new(
                config.robot.camera_kinematics(),
                PANDA_LIMITS,
                config.robot.ik(),
            ),
            dt: 1.0 / config.clock.control_rate_hz,
        })
    }

    /// Joint speeds for the camera twist (`linear`, `angular`, world) from `state`'s joints;
    /// not valid (no command) when the state carries no joints or non-finite ones.
    pub fn command(
        &mut self,
        state: &RobotState,
        linear: [f64; 3],
        angular: [f64; 3],
    ) -> JointCommand {
        let j = &state.joints;
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if j.valid == 0 || !finite(&j.q) || !finite(&j.dq) || !finite(&j.ddq) {
            return JointCommand::default();
        }
        let twist = Vector6::new(
            linear[0], linear[1], linear[2], angular[0], angular[1], angular[2],
        );
        let prev = JointMotion {
            dq: j.dq,
            ddq: j.ddq,
        };
        let step = self.ik.step(&j.q, &prev, &twist, self.dt);
        JointCommand {
            valid: 1,
            rate_limited: step.rate_limited as u32,
            cycle: j.cycle,
            dq: step.dq,
            task_scale: step.task_scale,
        }
    }
}
