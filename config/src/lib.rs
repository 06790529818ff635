//! The run's configuration: one TOML file, one section a process.
//!
//! Every key has a default equal to the paper's Table I or its notes (`../shared/paper/NOTES.md`),
//! units are in the key name or its documentation, and [`Config::documented_toml`] prints every
//! key with its documentation (`pcag config`). Unknown keys and out-of-range values stop start-up
//! with a message naming the key ([`ConfigError`]).

use serde::{Deserialize, Serialize};

mod physics;
pub use physics::{FrictionCombine, PhysicsConfig, PhysicsPreset};

/// How time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The sim advances only when the replies it waits for have arrived: an episode is a pure
    /// function of configuration and seed.
    Lockstep,
    /// The sim follows the wall clock; processes run as fast as they can.
    Realtime,
}

/// Sensor noise applied by the simulated camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseModel {
    /// Noise-free depth.
    None,
    /// Nguyen et al. 2012 (Kinect fit): axial with the incidence term, lateral pixel jitter.
    Nguyen,
    /// A RealSense D435 fit (axial, quadratic in depth; unverified) with Nguyen's lateral term.
    D435,
}

impl NoiseModel {
    /// The sensor model behind it; `None` (noise-free rendering) still needs a σ_s for fusion,
    /// and gets Nguyen's.
    pub fn sensor(self) -> &'static dyn pcag_core::sensor::SensorModel {
        match self {
            NoiseModel::None | NoiseModel::Nguyen => &pcag_core::sensor::Nguyen,
            NoiseModel::D435 => &pcag_core::sensor::D435,
        }
    }
}

/// The view planner's policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerPolicy {
    /// Next-best view by the average entropy of the visible voxels (the paper, eq. 7).
    AverageEntropy,
    /// Ablation: summed instead of average entropy.
    SummedEntropy,
    /// Ablation: unobserved voxels behind the first surface (Breyer et al.'s rear side).
    RearSide,
    /// Baseline: stay at the initial view.
    InitialView,
    /// Baseline: go to the view straight above the target and stay.
    TopView,
    /// Baseline: go round one ring of the view sphere (`circular_polar_deg`).
    Circular,
}

/// `[clock]`: time, rates and lockstep waits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClockConfig {
    /// Lockstep or real time.
    pub mode: Mode,
    /// Control rate, Hz.
    pub control_rate_hz: f64,
    /// Camera rate, Hz.
    pub camera_rate_hz: f64,
    /// Policy rate, Hz.
    pub policy_rate_hz: f64,
    /// Lockstep: world time after a policy frame at which the sim waits for the plans, s.
    pub lockstep_policy_budget_s: f64,
    /// Lockstep: wall time to wait for a reply before re-sending, s.
    pub lockstep_reply_timeout_s: f64,
    /// Lockstep: wall time without progress after which the episode is aborted, s.
    pub stall_limit_s: f64,
    /// World-time limit of an episode, s.
    pub max_episode_time_s: f64,
}

impl Default for ClockConfig {
    fn default() -> Self {
        Self {
            mode: Mode::Lockstep,
            control_rate_hz: 500.0,
            camera_rate_hz: 10.0,
            policy_rate_hz: 5.0,
            lockstep_policy_budget_s: 0.04,
            lockstep_reply_timeout_s: 2.0,
            stall_limit_s: 20.0,
            max_episode_time_s: 60.0,
        }
    }
}

/// `[camera]`: the depth camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Vertical field of view, degrees.
    pub vertical_fov_deg: f64,
    /// Nearest measurable depth, m.
    pub min_range_m: f64,
    /// Farthest measurable depth, m.
    pub max_range_m: f64,
    /// Sensor noise model.
    pub noise: NoiseModel,
    /// Dropout probability per pixel = this × (1 − cos θ); 0 = none.
    pub grazing_dropout: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            vertical_fov_deg: 55.0,
            min_range_m: 0.1,
            max_range_m: 2.0,
            noise: NoiseModel::Nguyen,
            grazing_dropout: 0.5,
        }
    }
}

/// `[sim]`: the simulated world and arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Objects in the clutter setup.
    pub clutter_objects: u32,
    /// Side of the square the objects are placed in, m.
    pub workspace_side_m: f64,
    /// Speed limit of the arm's camera motion, m/s.
    pub arm_max_linear_speed_m_s: f64,
    /// Angular speed limit of the arm, rad/s.
    pub arm_max_angular_speed_rad_s: f64,
    /// Linear acceleration limit of the arm, m/s².
    pub arm_max_linear_accel_m_s2: f64,
    /// Angular acceleration limit of the arm, rad/s².
    pub arm_max_angular_accel_rad_s2: f64,
    /// Seeded perturbation of the start position (uniform in each axis), m.
    pub start_perturbation_m: f64,
    /// Fault injection: publish a malformed frame after every N good ones (0 = never).
    pub inject_bad_frame_every: u32,
    /// Single setup: a folder of mesh folders (OBJ + model.urdf), or empty for the built-in
    /// procedural objects.
    pub single_mesh_dir: String,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            clutter_objects: 4,
            workspace_side_m: 0.3,
            arm_max_linear_speed_m_s: 0.5,
            arm_max_angular_speed_rad_s: 2.0,
            arm_max_linear_accel_m_s2: 5.0,
            arm_max_angular_accel_rad_s2: 20.0,
            start_perturbation_m: 0.02,
            inject_bad_frame_every: 0,
            single_mesh_dir: String::new(),
        }
    }
}

/// `[integrator]`: the TSDF volume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntegratorConfig {
    /// Side of the cubic volume, m.
    pub volume_side_m: f64,
    /// Voxels per side (multiple of 8, ≤ 80).
    pub resolution: u32,
    /// Truncation distance, voxels.
    pub truncation_voxels: f64,
    /// How far the volume starts below the target box's base, m.
    pub below_base_m: f64,
    /// Initial surface-noise estimate τ₀ (Table I), in `noise_unit_m`.
    pub tau0: f64,
    /// Initial variance v₀ of the τ̂² estimate (Table I), in `noise_unit_m`⁴.
    pub v0: f64,
    /// The length unit of τ₀ and v₀, m (Table I gives no unit; 1 mm makes τ₀ comparable with σ_s).
    pub noise_unit_m: f64,
    /// Threads that integrate a frame (1 or 2: the machine has two cores).
    pub threads: u32,
    /// Variance factor of clipped free-space measurements (≥ 1; 1 = the paper's plain update).
    pub free_space_variance_factor: f64,
}

impl Default for IntegratorConfig {
    fn default() -> Self {
        Self {
            volume_side_m: 0.3,
            resolution: 80,
            truncation_voxels: 4.0,
            below_base_m: 0.05,
            tau0: 0.9,
            v0: 0.0375,
            noise_unit_m: 0.001,
            threads: 2,
            free_space_variance_factor: 10.0,
        }
    }
}

/// `[planner]`: view candidates and utility.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Policy.
    pub policy: PlannerPolicy,
    /// Polar angles of the candidate rings (0 = straight above), degrees.
    pub polar_angles_deg: Vec<f64>,
    /// Candidates per ring, evenly spaced in azimuth.
    pub azimuth_count: u32,
    /// View-sphere radius beyond half the target box height, m.
    pub radius_margin_m: f64,
    /// Weight γ of the motion cost in the utility (eq. 8).
    pub gamma: f64,
    /// Circular baseline: distance at which a waypoint counts as reached, m.
    pub reached_tolerance_m: f64,
    /// Circular baseline: polar angle of its ring, degrees.
    pub circular_polar_deg: f64,
    /// Rays per row of the virtual image the gain is raycast from.
    pub ray_width: u32,
    /// Rows of rays of that image (its field of view is the camera's).
    pub ray_height: u32,
    /// Length unit of σ in the voxel entropy, m.
    pub entropy_unit_m: f64,
    /// Prior standard deviation of an unobserved voxel in the entropy, m.
    pub unobserved_std_m: f64,
    /// Observed voxels with μ̂ ≥ this fraction of the truncation count as free space.
    pub free_space_margin: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            policy: PlannerPolicy::AverageEntropy,
            polar_angles_deg: vec![15.0, 30.0],
            azimuth_count: 8,
            radius_margin_m: 0.3,
            gamma: 0.05,
            reached_tolerance_m: 0.02,
            circular_polar_deg: 30.0,
            ray_width: 80,
            ray_height: 60,
            entropy_unit_m: 0.001,
            unobserved_std_m: 0.015 / 3f64.sqrt(),
            free_space_margin: 0.98,
        }
    }
}

/// `[grasper]`: grasp evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GrasperConfig {
    /// Probability a grasp needs before it is executed (P_thr, eq. 20).
    pub probability_threshold: f64,
    /// Largest finger opening, m.
    pub max_opening_m: f64,
    /// Friction-cone half-angle arctan(f), degrees (Table I).
    pub friction_cone_deg: f64,
    /// Start points of antipodal pairs per map at most (every k-th surface point beyond it).
    pub max_start_points: u32,
    /// Passing pairs checked for collision per map at most, best probability first.
    pub max_collision_checks: u32,
    /// Hand points must keep this far from observed surfaces (interpolated μ̂), m.
    pub collision_clearance_m: f64,
    /// Predict where each finger pad first touches and require P ≥ P_thr there too.
    pub predict_finger_contacts: bool,
}

impl Default for GrasperConfig {
    fn default() -> Self {
        Self {
            probability_threshold: 0.85,
            max_opening_m: 0.08,
            friction_cone_deg: 20.0,
            max_start_points: 600,
            max_collision_checks: 64,
            collision_clearance_m: 0.001,
            predict_finger_contacts: true,
        }
    }
}

/// `[controller]`: the Cartesian velocity controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Camera speed limit while exploring, m/s (paper: 5 cm/s).
    pub max_linear_speed_m_s: f64,
    /// Angular speed limit, rad/s.
    pub max_angular_speed_rad_s: f64,
    /// Linear acceleration limit, m/s².
    pub max_linear_accel_m_s2: f64,
    /// Angular acceleration limit, rad/s².
    pub max_angular_accel_rad_s2: f64,
    /// Proportional gain of the position error, 1/s.
    pub position_gain_per_s: f64,
    /// Proportional gain of the orientation error, 1/s.
    pub orientation_gain_per_s: f64,
    /// A plan older than this many policy periods brings the camera to a stop.
    pub plan_timeout_periods: f64,
    /// Views after which exploration ends as aborted (paper: 100).
    pub max_views: u32,
    /// Camera workspace minimum corner, world, m.
    pub workspace_min_m: [f64; 3],
    /// Camera workspace maximum corner, world, m.
    pub workspace_max_m: [f64; 3],
    /// Real time: lock the process's memory (mlockall); warns when not permitted.
    pub lock_memory: bool,
    /// Real time: SCHED_FIFO priority (0 = normal scheduling); warns when not permitted.
    pub sched_fifo_priority: u32,
    /// Real time: CPU to pin the control thread to (-1 = no pinning).
    pub cpu: i32,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            max_linear_speed_m_s: 0.05,
            max_angular_speed_rad_s: 0.6,
            max_linear_accel_m_s2: 1.0,
            max_angular_accel_rad_s2: 4.0,
            position_gain_per_s: 1.0,
            orientation_gain_per_s: 2.0,
            plan_timeout_periods: 3.0,
            max_views: 100,
            workspace_min_m: [-0.8, -0.8, 0.05],
            workspace_max_m: [0.8, 0.8, 1.2],
            lock_memory: false,
            sched_fifo_priority: 0,
            cpu: -1,
        }
    }
}

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Time and rates.
    pub clock: ClockConfig,
    /// Depth camera.
    pub camera: CameraConfig,
    /// Simulated world and arm.
    pub sim: SimConfig,
    /// TSDF volume.
    pub integrator: IntegratorConfig,
    /// View planning.
    pub planner: PlannerConfig,
    /// Grasp evaluation.
    pub grasper: GrasperConfig,
    /// Velocity control.
    pub controller: ControllerConfig,
    /// Grasp physics of the simulator.
    pub physics: PhysicsConfig,
}

/// A configuration that cannot be used, naming the key.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// `section.key`, or empty when the file itself is unreadable.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.key.is_empty() {
            write!(f, "configuration: {}", self.message)
        } else {
            write!(f, "configuration key `{}`: {}", self.key, self.message)
        }
    }
}

impl std::error::Error for ConfigError {}

/// Documentation of every key, `section.key` → text. `pcag config` prints it beside the
/// default; a test keeps it in step with the structs.
pub const KEY_DOCS: &[(&str, &str)] = &[
    ("clock.mode", "\"lockstep\": the sim waits for every reply (deterministic per seed); \"realtime\": follows the wall clock"),
    ("clock.control_rate_hz", "control rate: RobotState and TwistCmd per second [Hz], 10..=1000"),
    ("clock.camera_rate_hz", "depth frames per second [Hz]; an integer multiple (1..=6) of the policy rate"),
    ("clock.policy_rate_hz", "policy updates (map, view plan, grasp plan) per second [Hz] (paper: 5)"),
    ("clock.lockstep_policy_budget_s", "lockstep: world time after a policy frame at which the sim waits for its plans [s]"),
    ("clock.lockstep_reply_timeout_s", "lockstep: wall time to wait for a reply before re-sending [s]"),
    ("clock.stall_limit_s", "lockstep: wall time without any reply after which the episode aborts [s]"),
    ("clock.max_episode_time_s", "world-time limit of an episode [s]"),
    ("camera.width", "image width [px], ≤ 640 (peer: 320)"),
    ("camera.height", "image height [px], ≤ 480 (peer: 240)"),
    ("camera.vertical_fov_deg", "vertical field of view [deg] (peer: 55)"),
    ("camera.min_range_m", "nearest measurable depth [m]"),
    ("camera.max_range_m", "farthest measurable depth [m]"),
    ("camera.noise", "sensor noise: \"none\", \"nguyen\" (Nguyen et al. 2012: axial + lateral) or \"d435\" (RealSense D435 axial fit)"),
    ("camera.grazing_dropout", "probability of a missing pixel = this × (1 − cos θ), θ the incidence angle (vcpd: 1; ours: 0.5)"),
    ("sim.clutter_objects", "objects in the clutter setup (paper: 4), 1..=8"),
    ("sim.workspace_side_m", "side of the square the objects are placed in [m] (peer: 0.3)"),
    ("sim.arm_max_linear_speed_m_s", "arm's camera speed limit [m/s]"),
    ("sim.arm_max_angular_speed_rad_s", "arm's angular speed limit [rad/s]"),
    ("sim.arm_max_linear_accel_m_s2", "arm's linear acceleration limit [m/s²]"),
    ("sim.arm_max_angular_accel_rad_s2", "arm's angular acceleration limit [rad/s²]"),
    ("sim.start_perturbation_m", "seeded perturbation of the start position, per axis [m]"),
    ("sim.single_mesh_dir", "single setup: a folder of mesh folders (OBJ, one convex hull per part, model.urdf for scale/mass/friction); \"\" = built-in bottle, can, mug, bowl, banana"),
    ("sim.inject_bad_frame_every", "fault injection: a malformed frame after every N good ones (0 = off)"),
    ("integrator.volume_side_m", "side of the cubic TSDF volume [m] (paper: 0.3)"),
    ("integrator.resolution", "voxels per side, a multiple of 8, ≤ 80 (paper: 80)"),
    ("integrator.truncation_voxels", "truncation distance [voxels] (ours: 4, as VGN)"),
    ("integrator.below_base_m", "how far the volume starts below the target box's base [m]"),
    ("integrator.tau0", "initial surface-noise estimate τ₀ [noise_unit_m] (Table I: 0.9)"),
    ("integrator.v0", "initial variance v₀ of the τ̂² estimate [noise_unit_m⁴] (Table I: 0.0375)"),
    ("integrator.threads", "threads that integrate a frame, 1..=2"),
    ("integrator.free_space_variance_factor", "variance factor of clipped free-space measurements, ≥ 1 (1 = plain update)"),
    ("integrator.noise_unit_m", "length unit of τ₀ and v₀ [m]; Table I gives none, 0.001 (mm) matches σ_s"),
    ("planner.policy", "\"average-entropy\" (paper), \"summed-entropy\", \"rear-side\" (ablations), \"initial-view\", \"top-view\", \"circular\" (baselines)"),
    ("planner.polar_angles_deg", "polar angles of the candidate rings, 0 = above the box [deg] (peer: 15, 30)"),
    ("planner.azimuth_count", "candidates per ring, evenly spaced in azimuth (peer: 8)"),
    ("planner.radius_margin_m", "view-sphere radius beyond half the box height [m] (peer: 0.3)"),
    ("planner.gamma", "weight γ of the motion cost in the utility, eq. 8 (paper: 0.05)"),
    ("planner.reached_tolerance_m", "circular baseline: distance at which a waypoint counts as reached [m]"),
    ("planner.circular_polar_deg", "circular baseline: polar angle of its ring [deg]"),
    ("planner.ray_width", "rays per row of the virtual image the gain is raycast from (only those in the projected box are cast)"),
    ("planner.ray_height", "rows of that image; its field of view is the camera's"),
    ("planner.entropy_unit_m", "length unit of σ in the voxel entropy, eq. 7 [m] (ours: 0.001, as the noise unit)"),
    ("planner.unobserved_std_m", "prior σ of an unobserved voxel in the entropy [m] (ours: truncation/√3, uniform over the band)"),
    ("planner.free_space_margin", "observed voxels with μ̂ ≥ this fraction of the truncation are free space, not counted"),
    ("grasper.probability_threshold", "grasp probability needed to execute, P_thr of eq. 20 (paper: 0.85), 0.5..=1 (a mean outside the cone then rules a pair out exactly)"),
    ("grasper.max_opening_m", "largest finger opening [m] (Panda: 0.08)"),
    ("grasper.friction_cone_deg", "friction-cone half-angle arctan(f) [deg] (Table I: 20)"),
    ("grasper.max_start_points", "start points of antipodal pairs per map at most; beyond it every k-th surface point (deterministic)"),
    ("grasper.max_collision_checks", "passing pairs checked for collision per map at most, most probable first, until one is collision-free"),
    ("grasper.collision_clearance_m", "hand points closer than this to an observed surface collide; near surfaces μ̂ is interpolated trilinearly [m] (paper: 0, the voxel's μ̂ < 0)"),
    ("grasper.predict_finger_contacts", "close each finger pad through the map to where it first touches and require P ≥ P_thr at those contacts, not only at the pair's points (paper: false)"),
    ("controller.max_linear_speed_m_s", "camera speed limit while exploring [m/s] (paper: 0.05)"),
    ("controller.max_angular_speed_rad_s", "angular speed limit [rad/s]"),
    ("controller.max_linear_accel_m_s2", "linear acceleration limit [m/s²] (Panda: 13)"),
    ("controller.max_angular_accel_rad_s2", "angular acceleration limit [rad/s²]"),
    ("controller.position_gain_per_s", "proportional gain on the position error [1/s] (peer: 1)"),
    ("controller.orientation_gain_per_s", "proportional gain on the orientation error [1/s]"),
    ("controller.plan_timeout_periods", "a plan older than this many policy periods stops the camera"),
    ("controller.max_views", "views after which exploration ends as aborted (paper: 100)"),
    ("controller.workspace_min_m", "camera workspace minimum corner, world [m]"),
    ("controller.workspace_max_m", "camera workspace maximum corner, world [m]"),
    ("controller.lock_memory", "real time: mlockall the controller; warns when not permitted"),
    ("controller.sched_fifo_priority", "real time: SCHED_FIFO priority, 0 = normal scheduling; warns when not permitted"),
    ("controller.cpu", "real time: CPU to pin the control thread to, -1 = none"),
    ("physics.preset", "\"pcag\" (objects' own friction, pads 1.0, 20 N) or \"paper\" (objects 0.2, fingers 0.5, 10 N); keys given explicitly override it"),
    ("physics.friction_combine", "how object and finger friction combine: \"multiply\" (PyBullet), \"average\" (rapier's default), \"min\", \"max\""),
    ("physics.finger_friction", "friction coefficient of the finger pads (paper: 0.5)"),
    ("physics.override_object_friction", "give every object `object_friction` instead of its own (paper: true)"),
    ("physics.object_friction", "object friction when overridden (paper: 0.2)"),
    ("physics.finger_force_n", "squeezing force per finger [N] (paper: 10)"),
    ("physics.mass_scale", "factor on every object's mass (from its density or URDF)"),
    ("physics.finger_mass_kg", "mass of one finger [kg]"),
    ("physics.step_rate_hz", "physics steps per second [Hz] (PyBullet: 240)"),
    ("physics.substeps", "solver substeps per step, 1..=16"),
    ("physics.inner_iterations", "solver iterations per substep, 1..=16 (1 lets cylinders squeeze out)"),
    ("physics.length_unit_m", "rapier's length unit [m]: scales allowed penetration and prediction distance"),
    ("physics.contact_frequency_hz", "natural frequency of contact softness [Hz] (rapier's 30 lets fingers sink 7 mm)"),
    ("physics.contact_recycling", "rapier's contact recycling (froze finger–cylinder contacts: off)"),
    ("physics.closing_speed_m_s", "closing speed of each finger [m/s]"),
    ("physics.contact_tolerance_m", "a contact closer than this counts as touching [m]"),
    ("physics.success_rise_m", "success: the target rose at least this much and both fingers still hold it [m]"),
];

fn bad(key: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        key: key.to_string(),
        message: message.into(),
    }
}

fn check_range(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(bad(key, format!("{v} is outside {lo}..={hi}")))
    }
}

impl Config {
    /// Parses TOML text and validates it. Keys left out take their defaults.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e: toml::de::Error| ConfigError {
                key: String::new(),
                message: e.to_string().trim().to_string(),
            })?;
        physics::apply_preset(&mut table).map_err(|m| bad("physics.preset", m))?;
        let config: Config = table.try_into().map_err(|e: toml::de::Error| {
            let message = e.message().to_string();
            let full = e.to_string();
            // toml names the unknown key in the message and its table after "in"; report
            // both as the key (`controller.max_speed`).
            let field = message
                .strip_prefix("unknown field `")
                .and_then(|rest| rest.split('`').next())
                .unwrap_or("");
            let section = full
                .rsplit_once("in `")
                .and_then(|(_, rest)| rest.split('`').next())
                .filter(|s| !s.is_empty());
            let key = match section {
                Some(section) if !field.is_empty() => format!("{section}.{field}"),
                _ => field.to_string(),
            };
            ConfigError {
                key,
                message: message.trim().to_string(),
            }
        })?;
        config.validate()?;
        Ok(config)
    }

    /// Reads and validates a TOML file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| bad("", format!("{}: {e}", path.display())))?;
        Self::from_toml_str(&text).map_err(|mut e| {
            e.message = format!("{} ({})", e.message, path.display());
            e
        })
    }

    /// Checks every value against its range; the error names the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let c = &self.clock;
        check_range("clock.control_rate_hz", c.control_rate_hz, 10.0, 1000.0)?;
        check_range("clock.policy_rate_hz", c.policy_rate_hz, 0.5, 30.0)?;
        check_range(
            "clock.camera_rate_hz",
            c.camera_rate_hz,
            c.policy_rate_hz,
            90.0,
        )?;
        let ratio = c.camera_rate_hz / c.policy_rate_hz;
        if (ratio - ratio.round()).abs() > 1e-9 || ratio.round() > 6.0 {
            return Err(bad(
                "clock.camera_rate_hz",
                format!(
                    "must be 1 to 6 times clock.policy_rate_hz ({}), is {ratio:.3} times",
                    c.policy_rate_hz
                ),
            ));
        }
        let control_per_frame = c.control_rate_hz / c.camera_rate_hz;
        if (control_per_frame - control_per_frame.round()).abs() > 1e-9 {
            return Err(bad(
                "clock.camera_rate_hz",
                format!(
                    "must divide clock.control_rate_hz ({}) evenly",
                    c.control_rate_hz
                ),
            ));
        }
        check_range(
            "clock.lockstep_policy_budget_s",
            c.lockstep_policy_budget_s,
            0.0,
            1.0 / c.policy_rate_hz,
        )?;
        check_range(
            "clock.lockstep_reply_timeout_s",
            c.lockstep_reply_timeout_s,
            0.005,
            10.0,
        )?;
        check_range(
            "clock.stall_limit_s",
            c.stall_limit_s,
            c.lockstep_reply_timeout_s,
            600.0,
        )?;
        check_range(
            "clock.max_episode_time_s",
            c.max_episode_time_s,
            0.1,
            3600.0,
        )?;

        let cam = &self.camera;
        check_range(
            "camera.width",
            cam.width as f64,
            16.0,
            wire::DEPTH_MAX_WIDTH as f64,
        )?;
        check_range(
            "camera.height",
            cam.height as f64,
            16.0,
            wire::DEPTH_MAX_HEIGHT as f64,
        )?;
        check_range("camera.vertical_fov_deg", cam.vertical_fov_deg, 10.0, 120.0)?;
        check_range("camera.min_range_m", cam.min_range_m, 0.01, 5.0)?;
        check_range("camera.max_range_m", cam.max_range_m, cam.min_range_m, 20.0)?;
        check_range("camera.grazing_dropout", cam.grazing_dropout, 0.0, 1.0)?;

        let s = &self.sim;
        check_range("sim.clutter_objects", s.clutter_objects as f64, 1.0, 8.0)?;
        check_range("sim.workspace_side_m", s.workspace_side_m, 0.1, 1.0)?;
        check_range(
            "sim.arm_max_linear_speed_m_s",
            s.arm_max_linear_speed_m_s,
            0.01,
            1.7,
        )?;
        check_range(
            "sim.arm_max_angular_speed_rad_s",
            s.arm_max_angular_speed_rad_s,
            0.01,
            10.0,
        )?;
        check_range(
            "sim.arm_max_linear_accel_m_s2",
            s.arm_max_linear_accel_m_s2,
            0.01,
            13.0,
        )?;
        check_range(
            "sim.arm_max_angular_accel_rad_s2",
            s.arm_max_angular_accel_rad_s2,
            0.01,
            100.0,
        )?;
        check_range("sim.start_perturbation_m", s.start_perturbation_m, 0.0, 0.1)?;

        let i = &self.integrator;
        check_range("integrator.volume_side_m", i.volume_side_m, 0.05, 2.0)?;
        if wire::grid::GridLayout::new(i.resolution as usize).is_none() {
            return Err(bad(
                "integrator.resolution",
                format!(
                    "{} is not a multiple of 8 in 8..={}",
                    i.resolution,
                    wire::grid::MAX_GRID_SIDE
                ),
            ));
        }
        check_range(
            "integrator.truncation_voxels",
            i.truncation_voxels,
            1.0,
            16.0,
        )?;
        check_range(
            "integrator.below_base_m",
            i.below_base_m,
            0.0,
            i.volume_side_m,
        )?;
        check_range("integrator.tau0", i.tau0, 0.0, 1e6)?;
        check_range("integrator.v0", i.v0, 1e-12, 1e12)?;
        check_range("integrator.noise_unit_m", i.noise_unit_m, 1e-6, 1.0)?;
        check_range("integrator.threads", i.threads as f64, 1.0, 2.0)?;
        check_range(
            "integrator.free_space_variance_factor",
            i.free_space_variance_factor,
            1.0,
            1e6,
        )?;

        let p = &self.planner;
        if p.polar_angles_deg.is_empty() {
            return Err(bad("planner.polar_angles_deg", "needs at least one angle"));
        }
        for a in &p.polar_angles_deg {
            check_range("planner.polar_angles_deg", *a, 0.0, 85.0)?;
        }
        let count = p.polar_angles_deg.len() * p.azimuth_count as usize;
        if p.azimuth_count == 0 || count > wire::MAX_VIEW_CANDIDATES {
            return Err(bad(
                "planner.azimuth_count",
                format!(
                    "{count} candidates; 1..={} fit in a ViewPlan",
                    wire::MAX_VIEW_CANDIDATES
                ),
            ));
        }
        check_range("planner.radius_margin_m", p.radius_margin_m, 0.05, 2.0)?;
        check_range("planner.gamma", p.gamma, 0.0, 1.0)?;
        check_range(
            "planner.reached_tolerance_m",
            p.reached_tolerance_m,
            0.001,
            0.2,
        )?;
        check_range(
            "planner.circular_polar_deg",
            p.circular_polar_deg,
            0.0,
            85.0,
        )?;
        check_range("planner.ray_width", p.ray_width as f64, 1.0, 640.0)?;
        check_range("planner.ray_height", p.ray_height as f64, 1.0, 480.0)?;
        check_range("planner.entropy_unit_m", p.entropy_unit_m, 1e-6, 1.0)?;
        check_range("planner.unobserved_std_m", p.unobserved_std_m, 0.0, 1.0)?;
        check_range("planner.free_space_margin", p.free_space_margin, 0.5, 1.0)?;

        let g = &self.grasper;
        check_range(
            "grasper.probability_threshold",
            g.probability_threshold,
            0.5,
            1.0,
        )?;
        // The hand's own limit, not a number of this file's.
        check_range(
            "grasper.max_opening_m",
            g.max_opening_m,
            0.01,
            pcag_core::hand::MAX_OPENING,
        )?;
        check_range("grasper.friction_cone_deg", g.friction_cone_deg, 0.1, 89.0)?;
        check_range(
            "grasper.max_start_points",
            g.max_start_points as f64,
            1.0,
            1e6,
        )?;
        check_range(
            "grasper.max_collision_checks",
            g.max_collision_checks as f64,
            1.0,
            1e4,
        )?;
        check_range(
            "grasper.collision_clearance_m",
            g.collision_clearance_m,
            0.0,
            0.05,
        )?;

        let k = &self.controller;
        check_range(
            "controller.max_linear_speed_m_s",
            k.max_linear_speed_m_s,
            0.001,
            1.7,
        )?;
        check_range(
            "controller.max_angular_speed_rad_s",
            k.max_angular_speed_rad_s,
            0.01,
            5.0,
        )?;
        check_range(
            "controller.max_linear_accel_m_s2",
            k.max_linear_accel_m_s2,
            0.01,
            13.0,
        )?;
        check_range(
            "controller.max_angular_accel_rad_s2",
            k.max_angular_accel_rad_s2,
            0.01,
            50.0,
        )?;
        check_range(
            "controller.position_gain_per_s",
            k.position_gain_per_s,
            0.01,
            100.0,
        )?;
        check_range(
            "controller.orientation_gain_per_s",
            k.orientation_gain_per_s,
            0.01,
            100.0,
        )?;
        check_range(
            "controller.plan_timeout_periods",
            k.plan_timeout_periods,
            1.0,
            100.0,
        )?;
        check_range("controller.max_views", k.max_views as f64, 1.0, 10_000.0)?;
        for axis in 0..3 {
            if !(k.workspace_min_m[axis].is_finite()
                && k.workspace_max_m[axis].is_finite()
                && k.workspace_min_m[axis] < k.workspace_max_m[axis])
            {
                return Err(bad(
                    "controller.workspace_max_m",
                    "must exceed controller.workspace_min_m in every axis",
                ));
            }
        }
        check_range(
            "controller.sched_fifo_priority",
            k.sched_fifo_priority as f64,
            0.0,
            99.0,
        )?;
        check_range("controller.cpu", k.cpu as f64, -1.0, 1023.0)?;
        let p = &self.physics;
        check_range("physics.finger_friction", p.finger_friction, 0.0, 10.0)?;
        check_range("physics.object_friction", p.object_friction, 0.0, 10.0)?;
        check_range("physics.finger_force_n", p.finger_force_n, 0.1, 1000.0)?;
        check_range("physics.mass_scale", p.mass_scale, 0.001, 1000.0)?;
        check_range("physics.finger_mass_kg", p.finger_mass_kg, 0.001, 10.0)?;
        check_range("physics.step_rate_hz", p.step_rate_hz, 60.0, 10_000.0)?;
        check_range("physics.substeps", p.substeps as f64, 1.0, 16.0)?;
        check_range(
            "physics.inner_iterations",
            p.inner_iterations as f64,
            1.0,
            16.0,
        )?;
        check_range("physics.length_unit_m", p.length_unit_m, 0.001, 10.0)?;
        check_range(
            "physics.contact_frequency_hz",
            p.contact_frequency_hz,
            1.0,
            10_000.0,
        )?;
        check_range("physics.closing_speed_m_s", p.closing_speed_m_s, 0.001, 1.0)?;
        check_range(
            "physics.contact_tolerance_m",
            p.contact_tolerance_m,
            0.0,
            0.01,
        )?;
        // The target can rise at most as far as the hand lifts it.
        check_range(
            "physics.success_rise_m",
            p.success_rise_m,
            0.001,
            pcag_core::hand::LIFT_M,
        )?;
        Ok(())
    }

    /// The configuration as TOML with every key documented (what `pcag config` prints).
    pub fn documented_toml(&self) -> String {
        let table = toml::Table::try_from(self).expect("the configuration serialises");
        let mut out = String::from(
            "# pcag configuration. Every key is optional; the values shown are the defaults.\n\
             # Units are in brackets. Unknown keys and out-of-range values stop start-up.\n",
        );
        for (section, value) in &table {
            out.push_str(&format!("\n[{section}]\n"));
            let Some(keys) = value.as_table() else {
                continue;
            };
            for (key, v) in keys {
                let full = format!("{section}.{key}");
                let doc = KEY_DOCS
                    .iter()
                    .find(|(k, _)| *k == full)
                    .map(|(_, d)| *d)
                    .unwrap_or("");
                out.push_str(&format!("# {doc}\n{key} = {v}\n"));
            }
        }
        out
    }

    /// Every `section.key` of the configuration, from the serialised form.
    pub fn keys(&self) -> Vec<String> {
        let table = toml::Table::try_from(self).expect("the configuration serialises");
        let mut keys = Vec::new();
        for (section, value) in &table {
            if let Some(inner) = value.as_table() {
                keys.extend(inner.keys().map(|k| format!("{section}.{k}")));
            }
        }
        keys
    }

    /// The policy period in world nanoseconds.
    pub fn policy_period_ns(&self) -> u64 {
        wire::time::period_ns(self.clock.policy_rate_hz)
    }

    /// The control period in world nanoseconds.
    pub fn control_period_ns(&self) -> u64 {
        wire::time::period_ns(self.clock.control_rate_hz)
    }

    /// Control steps per camera frame.
    pub fn control_steps_per_frame(&self) -> u64 {
        (self.clock.control_rate_hz / self.clock.camera_rate_hz).round() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_every_key_is_documented() {
        let c = Config::default();
        c.validate().unwrap();
        let keys = c.keys();
        for k in &keys {
            assert!(
                KEY_DOCS.iter().any(|(d, _)| d == k),
                "key {k} has no documentation"
            );
        }
        for (d, _) in KEY_DOCS {
            assert!(
                keys.iter().any(|k| k == d),
                "documented key {d} does not exist"
            );
        }
    }

    #[test]
    fn printed_defaults_parse_back_to_the_defaults() {
        let text = Config::default().documented_toml();
        assert_eq!(Config::from_toml_str(&text).unwrap(), Config::default());
    }

    #[test]
    fn the_paper_preset_is_the_base_and_explicit_keys_override_it() {
        let paper = Config::from_toml_str("[physics]\npreset = \"paper\"\n").unwrap();
        assert_eq!(paper.physics, PhysicsConfig::preset(PhysicsPreset::Paper));
        // Under the paper's values, 2·μ·F/g is 0.2 kg (NOTES §7).
        let mu = paper.physics.effective_friction(0.9);
        assert!((mu - 0.1).abs() < 1e-12);
        assert!((paper.physics.liftable_mass_kg(mu) - 0.2039).abs() < 1e-3);
        let mixed = Config::from_toml_str("[physics]\npreset = \"paper\"\nfinger_force_n = 30.0\n")
            .unwrap();
        assert_eq!(mixed.physics.finger_force_n, 30.0);
        assert_eq!(mixed.physics.object_friction, 0.2);
        let err = Config::from_toml_str("[physics]\npreset = \"pybullet\"\n").unwrap_err();
        assert_eq!(err.key, "physics.preset");
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = Config::from_toml_str("[clock]\ncontrol_rate = 100\n").unwrap_err();
        assert_eq!(
            e.key, "clock.control_rate",
            "the key is named with its section"
        );
        assert!(e.to_string().contains("control_rate"), "{e}");
        let e = Config::from_toml_str("[nonsense]\n").unwrap_err();
        assert_eq!(e.key, "nonsense");
    }

    #[test]
    fn out_of_range_values_are_named() {
        let e = Config::from_toml_str("[clock]\ncontrol_rate_hz = 5000.0\n").unwrap_err();
        assert_eq!(e.key, "clock.control_rate_hz");
        let e = Config::from_toml_str("[integrator]\nresolution = 81\n").unwrap_err();
        assert_eq!(e.key, "integrator.resolution");
        let e = Config::from_toml_str("[clock]\ncamera_rate_hz = 12.5\n").unwrap_err();
        assert_eq!(e.key, "clock.camera_rate_hz");
        let e = Config::from_toml_str("[grasper]\nprobability_threshold = nan\n").unwrap_err();
        assert_eq!(e.key, "grasper.probability_threshold");
    }

    #[test]
    fn limits_that_belong_to_the_hand_are_checked_against_it() {
        let over = pcag_core::hand::MAX_OPENING + 0.01;
        let e = Config::from_toml_str(&format!("[grasper]\nmax_opening_m = {over}\n")).unwrap_err();
        assert_eq!(e.key, "grasper.max_opening_m");
        let higher = pcag_core::hand::LIFT_M + 0.01;
        let e =
            Config::from_toml_str(&format!("[physics]\nsuccess_rise_m = {higher}\n")).unwrap_err();
        assert_eq!(e.key, "physics.success_rise_m");
        assert!(Config::from_toml_str("[physics]\nsuccess_rise_m = 0.09\n").is_ok());
    }
}
