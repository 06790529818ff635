//! The `[robot]` section's values as the arm's model: its placement, kinematics and IK tuning.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use pcag_core::arm::ik::IkConfig;
use pcag_core::arm::panda::camera_in_flange;
use pcag_core::arm::reach::ArmReach;
use pcag_core::arm::{Kinematics, PANDA_LIMITS};

use crate::{RobotConfig, RobotModel};

impl RobotConfig {
    /// The arm's base in the world.
    pub fn base(&self) -> Isometry3<f64> {
        let [x, y, z] = self.base_position_m;
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.base_yaw_deg.to_radians()),
        )
    }

    /// The Panda at its base, with the camera as its tool.
    pub fn camera_kinematics(&self) -> Kinematics {
        Kinematics::new(self.base(), camera_in_flange())
    }

    /// What the planner and the grasper ask of the arm; `None` for the free-flying camera.
    pub fn reach(&self) -> Option<ArmReach> {
        (self.model == RobotModel::Panda).then(|| ArmReach::new(self.base(), PANDA_LIMITS))
    }

    /// The differential IK's tuning.
    pub fn ik(&self) -> IkConfig {
        IkConfig {
            damping_max: self.ik_damping_max,
            manipulability_threshold: self.ik_manipulability_threshold,
            null_gain: self.ik_null_gain_per_s,
            ..IkConfig::default()
        }
    }
}
