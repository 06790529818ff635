//! The run's configuration: one TOML file, one section a process.
//!
//! Every key has a default equal to the paper's Table I or its notes (`../shared/paper/NOTES.md`),
//! units are in the key name or its documentation, and [`Config::documented_toml`] prints every
//! key with its documentation (`pcag config`). Unknown keys and out-of-range values stop start-up
//! with a message naming the key ([`ConfigError`]).

use serde::{Deserialize, Serialize};

#[macro_use]
mod section;
mod map_geometry;
mod physics;
mod robot;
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

config_section! {
    /// `[clock]`: time, rates and lockstep waits.
    ClockConfig "clock" (c) {
        /// "lockstep": the sim waits for every reply (deterministic per seed); "realtime": follows
        /// the wall clock
        mode: Mode = Mode::Lockstep;
        /// control rate: RobotState and TwistCmd per second [Hz], 10..=1000
        control_rate_hz: f64 = 500.0, [10.0, 1000.0];
        /// depth frames per second [Hz]; an integer multiple (1..=6) of the policy rate
        camera_rate_hz: f64 = 10.0, [c.policy_rate_hz, 90.0];
        /// policy updates (map, view plan, grasp plan) per second [Hz] (paper: 5)
        policy_rate_hz: f64 = 5.0, [0.5, 30.0];
        /// lockstep: world time after a policy frame at which the sim waits for its plans [s]
        lockstep_policy_budget_s: f64 = 0.04, [0.0, 1.0 / c.policy_rate_hz];
        /// lockstep: a wait (for a reply or a policy frame's plans) longer than this is a stall:
        /// counted and reported, a state re-sent, and the wait goes on [s]
        lockstep_reply_timeout_s: f64 = 2.0, [0.005, 10.0];
        /// lockstep: wall time of one wait without progress after which the episode ends
        /// (`stage_timeout`) [s]
        stall_limit_s: f64 = 20.0, [c.lockstep_reply_timeout_s, 600.0];
        /// world-time limit of an episode [s]
        max_episode_time_s: f64 = 60.0, [0.1, 3600.0];
    }
}

config_section! {
    /// `[camera]`: the depth camera.
    CameraConfig "camera" (cam) {
        /// image width [px], ≤ 640 (peer: 320)
        width: u32 = 320, [16.0, wire::DEPTH_MAX_WIDTH as f64];
        /// image height [px], ≤ 480 (peer: 240)
        height: u32 = 240, [16.0, wire::DEPTH_MAX_HEIGHT as f64];
        /// vertical field of view [deg] (peer: 55)
        vertical_fov_deg: f64 = 55.0, [10.0, 120.0];
        /// nearest measurable depth [m]
        min_range_m: f64 = 0.1, [0.01, 5.0];
        /// farthest measurable depth [m]
        max_range_m: f64 = 2.0, [cam.min_range_m, 20.0];
        /// sensor noise: "none", "nguyen" (Nguyen et al. 2012: axial + lateral) or "d435"
        /// (RealSense D435 axial fit)
        noise: NoiseModel = NoiseModel::Nguyen;
        /// probability of a missing pixel = this × (1 − cos θ), θ the incidence angle (vcpd: 1;
        /// ours: 0.5)
        grazing_dropout: f64 = 0.5, [0.0, 1.0];
    }
}

config_section! {
    /// `[sim]`: the simulated world and arm.
    SimConfig "sim" (s) {
        /// objects in the clutter setup (paper: 4), 1..=8
        clutter_objects: u32 = 4, [1.0, 8.0];
        /// side of the square the objects are placed in [m] (peer: 0.3)
        workspace_side_m: f64 = 0.3, [0.1, 1.0];
        /// arm's camera speed limit [m/s]
        arm_max_linear_speed_m_s: f64 = 0.5, [0.01, 1.7];
        /// arm's angular speed limit [rad/s]
        arm_max_angular_speed_rad_s: f64 = 2.0, [0.01, 10.0];
        /// arm's linear acceleration limit [m/s²]
        arm_max_linear_accel_m_s2: f64 = 5.0, [0.01, 13.0];
        /// arm's angular acceleration limit [rad/s²]
        arm_max_angular_accel_rad_s2: f64 = 20.0, [0.01, 100.0];
        /// seeded perturbation of the start position, per axis [m]
        start_perturbation_m: f64 = 0.02, [0.0, 0.1];
        /// fault injection: a malformed frame after every N good ones (0 = off)
        inject_bad_frame_every: u32 = 0;
        /// camera latency the driver does not see: each image is exposed this long before the
        /// capture time it is stamped with (rounded to control periods) [s]
        camera_latency_s: f64 = 0.0, [0.0, 0.1];
        /// error of the camera mount (hand-eye transform) the robot does not know: the camera
        /// really sits this far off the configured mount, along its optical x, y, z [mm]
        camera_mount_error_mm: [f64; 3] = [0.0, 0.0, 0.0];
        /// and turned by this much about its optical x, y, z (applied in that order) [deg]
        camera_mount_error_deg: [f64; 3] = [0.0, 0.0, 0.0];
        /// real time: mlockall the sim (the robot side); warns when not permitted
        lock_memory: bool = false;
        /// real time: SCHED_FIFO priority of the sim's robot loop, 0 = normal scheduling; warns
        /// when not permitted
        sched_fifo_priority: u32 = 0, [0.0, 99.0];
        /// real time: CPU to pin the sim's robot loop to, -1 = none
        cpu: i32 = -1, [-1.0, 1023.0];
        /// single setup: a folder of mesh folders (OBJ, one convex hull per part, model.urdf for
        /// scale/mass/friction); "" = built-in bottle, can, mug, bowl, banana
        single_mesh_dir: String = String::new();
    }
}

config_section! {
    /// `[integrator]`: the TSDF volume.
    IntegratorConfig "integrator" (i) {
        /// CPU to pin this stage to (the threads it starts follow), -1 = none; warns when the
        /// CPU is not there
        cpu: i32 = -1, [-1.0, 1023.0];
        /// SCHED_FIFO priority of this stage (the threads it starts follow), 0 = normal
        /// scheduling; warns when not permitted. On shared cores a stage with it is woken at
        /// once when its input arrives instead of queueing behind normal tasks
        sched_fifo_priority: u32 = 0, [0.0, 99.0];
        /// side of the cubic TSDF volume [m] (paper: 0.3)
        volume_side_m: f64 = 0.3, [0.05, 2.0];
        /// voxels per side, a multiple of 8, ≤ 80 (paper: 80)
        resolution: u32 = 80;
        /// truncation distance [voxels] (ours: 4, as VGN)
        truncation_voxels: f64 = 4.0, [1.0, 16.0];
        /// how far the volume starts below the target box's base [m]
        below_base_m: f64 = 0.05, [0.0, i.volume_side_m];
        /// initial surface-noise estimate τ₀ [noise_unit_m] (Table I: 0.9)
        tau0: f64 = 0.9, [0.0, 1e6];
        /// initial variance v₀ of the τ̂² estimate [noise_unit_m⁴] (Table I: 0.0375)
        v0: f64 = 0.0375, [1e-12, 1e12];
        /// length unit of τ₀ and v₀ [m]; Table I gives none, 0.001 (mm) matches σ_s
        noise_unit_m: f64 = 0.001, [1e-6, 1.0];
        /// threads that integrate a frame, 1..=2
        threads: u32 = 2, [1.0, 2.0];
        /// variance factor of clipped free-space measurements, ≥ 1 (1 = plain update)
        free_space_variance_factor: f64 = 10.0, [1.0, 1e6];
        /// the camera's latency from exposure to the capture time it stamps (a calibration):
        /// taken off each frame's capture time before its pose is looked up in the robot's
        /// states [s]
        camera_latency_s: f64 = 0.0, [0.0, 0.1];
        /// real time: how long a frame waits for the robot state that follows its exposure;
        /// then it is rejected (`pose_unavailable`) [s]
        pose_wait_s: f64 = 0.05, [0.001, 1.0];
    }
}

config_section! {
    /// `[planner]`: view candidates and utility.
    PlannerConfig "planner" (p) {
        /// CPU to pin this stage to (the threads it starts follow), -1 = none; warns when the
        /// CPU is not there
        cpu: i32 = -1, [-1.0, 1023.0];
        /// SCHED_FIFO priority of this stage (the threads it starts follow), 0 = normal
        /// scheduling; warns when not permitted. On shared cores a stage with it is woken at
        /// once when its input arrives instead of queueing behind normal tasks
        sched_fifo_priority: u32 = 0, [0.0, 99.0];
        /// fault injection: a malformed ViewPlan after every N maps (NaN pose, chosen index out
        /// of range, a future episode, a future frame, in turn; 0 = off)
        inject_bad_plan_every: u32 = 0;
        /// "average-entropy" (paper), "summed-entropy", "rear-side" (ablations), "initial-view",
        /// "top-view", "circular" (baselines)
        policy: PlannerPolicy = PlannerPolicy::AverageEntropy;
        /// polar angles of the candidate rings, 0 = above the box [deg] (peer: 15, 30)
        polar_angles_deg: Vec<f64> = vec![15.0, 30.0];
        /// candidates per ring, evenly spaced in azimuth (peer: 8)
        azimuth_count: u32 = 8;
        /// view-sphere radius beyond half the box height [m] (peer: 0.3)
        radius_margin_m: f64 = 0.3, [0.05, 2.0];
        /// weight γ of the motion cost in the utility, eq. 8 (paper: 0.05)
        gamma: f64 = 0.05, [0.0, 1.0];
        /// circular baseline: distance at which a waypoint counts as reached [m]
        reached_tolerance_m: f64 = 0.02, [0.001, 0.2];
        /// circular baseline: polar angle of its ring [deg]
        circular_polar_deg: f64 = 30.0, [0.0, 85.0];
        /// rays per row of the virtual image the gain is raycast from (only those in the projected
        /// box are cast)
        ray_width: u32 = 80, [1.0, 640.0];
        /// rows of that image; its field of view is the camera's
        ray_height: u32 = 60, [1.0, 480.0];
        /// length unit of σ in the voxel entropy, eq. 7 [m] (ours: 0.001, as the noise unit)
        entropy_unit_m: f64 = 0.001, [1e-6, 1.0];
        /// prior σ of an unobserved voxel in the entropy [m] (ours: truncation/√3, uniform over the
        /// band)
        unobserved_std_m: f64 = 0.015 / 3f64.sqrt(), [0.0, 1.0];
        /// observed voxels with μ̂ ≥ this fraction of the truncation are free space, not counted
        free_space_margin: f64 = 0.98, [0.5, 1.0];
        /// threads that raycast the candidates' gains, 1..=2; with 2, one more takes candidates
        /// below the stages (one SCHED_FIFO priority lower, or SCHED_IDLE), so that it takes
        /// only core time they leave idle and the plan never waits for it; the plan is the same
        /// for either number; with `cpu` set they share that CPU
        threads: u32 = 1, [1.0, 2.0];
    }
}

config_section! {
    /// `[grasper]`: grasp evaluation.
    GrasperConfig "grasper" (g) {
        /// CPU to pin this stage to (the threads it starts follow), -1 = none; warns when the
        /// CPU is not there
        cpu: i32 = -1, [-1.0, 1023.0];
        /// SCHED_FIFO priority of this stage (the threads it starts follow), 0 = normal
        /// scheduling; warns when not permitted. On shared cores a stage with it is woken at
        /// once when its input arrives instead of queueing behind normal tasks
        sched_fifo_priority: u32 = 0, [0.0, 99.0];
        /// fault injection: a malformed GraspPlan after every N maps (probability out of range,
        /// NaN pose, a future episode, a future frame, in turn; 0 = off)
        inject_bad_plan_every: u32 = 0;
        /// grasp probability needed to execute, P_thr of eq. 20 (paper: 0.85), 0.5..=1 (a mean
        /// outside the cone then rules a pair out exactly)
        probability_threshold: f64 = 0.85, [0.5, 1.0];
        /// largest finger opening [m] (Panda: 0.08)
        max_opening_m: f64 = 0.08, [0.01, pcag_core::hand::MAX_OPENING];
        /// friction-cone half-angle arctan(f) [deg] (Table I: 20)
        friction_cone_deg: f64 = 20.0, [0.1, 89.0];
        /// start points of antipodal pairs per map at most; beyond it every k-th surface point
        /// (deterministic)
        max_start_points: u32 = 600, [1.0, 1e6];
        /// threads of the grasp step, 1..=2; with 2, a helper below the stages (one SCHED_FIFO
        /// priority lower, or SCHED_IDLE) scores the start points' pairs (eq. 20) that the step
        /// has not taken and checks later pairs' approaches ahead of the step from its second
        /// pair on (the step's long tail, which checks many pairs), so that it takes only core
        /// time the stages leave idle and the step never waits for it; the result is the same
        /// for either number; with `cpu` set they share that CPU
        threads: u32 = 1, [1.0, 2.0];
        /// passing pairs checked for collision per map at most, most probable first, until one is
        /// collision-free
        max_collision_checks: u32 = 64, [1.0, 1e4];
        /// fixed part of the clearance a hand point needs from an observed surface; near surfaces
        /// μ̂ is interpolated trilinearly [m] (paper: 0, the voxel's μ̂ < 0; ours: 2 mm, as the
        /// fused surface is off by about a millimetre at edges and corners)
        collision_clearance_m: f64 = 0.002, [0.0, 0.05];
        /// the clearance grows by this many standard deviations √(1/W + τ̂²) of the surface near
        /// the point, so an uncertain surface needs more room (paper: 0)
        clearance_sigmas: f64 = 2.0, [0.0, 10.0];
        /// check the volume the hand sweeps on its straight approach from the pre-grasp pose, not
        /// only the grasp pose (paper: false)
        check_approach: bool = true;
        /// how far the hand may be from where the map's last frame was taken when the transfer
        /// into the pre-grasp pose starts (the camera's speed times a policy period or two): the
        /// transfer check adds it to the clearance, shrinking to 0 at the pre-grasp pose [m]
        transfer_start_tolerance_m: f64 = 0.02, [0.0, 0.2];
        /// transfers checked per map at most (each costs about a millisecond); once spent, no
        /// further grasp is accepted on that map
        max_transfer_checks: u32 = 4, [1.0, 1000.0];
        /// close each finger pad through the map to where it first touches and require P ≥ P_thr at
        /// those contacts, not only at the pair's points (paper: false)
        predict_finger_contacts: bool = true;
        /// write the map of each grasp step slower than this to `grasp-maps/` in the stage's
        /// output folder (a run's `hist/`), for `cargo bench -p grasper --bench grasp_replay`
        /// (0 = off; the first `record_max_maps` of a process; each write takes some
        /// milliseconds) [ms]
        record_steps_over_ms: f64 = 0.0, [0.0, 1e6];
        /// maps one grasper process records at most (8.2 MB each; with a tiny
        /// `record_steps_over_ms`, every map of a run, for `--bench grasp_sequence`)
        record_max_maps: u32 = 64, [1.0, 1e6];
    }
}

config_section! {
    /// `[controller]`: the Cartesian velocity controller.
    ControllerConfig "controller" (k) {
        /// fault injection: a malformed TwistCmd after every N good ones (NaN with a NaN
        /// gripper close, a reply to a future state, a future episode, in turn; 0 = off)
        inject_bad_command_every: u32 = 0;
        /// camera speed limit while exploring [m/s] (paper: 0.05)
        max_linear_speed_m_s: f64 = 0.05, [0.001, 1.7];
        /// angular speed limit [rad/s]
        max_angular_speed_rad_s: f64 = 0.6, [0.01, 5.0];
        /// linear acceleration limit [m/s²] (Panda: 13)
        max_linear_accel_m_s2: f64 = 1.0, [0.01, 13.0];
        /// angular acceleration limit [rad/s²]
        max_angular_accel_rad_s2: f64 = 4.0, [0.01, 50.0];
        /// proportional gain on the position error [1/s] (peer: 1)
        position_gain_per_s: f64 = 1.0, [0.01, 100.0];
        /// proportional gain on the orientation error [1/s]
        orientation_gain_per_s: f64 = 2.0, [0.01, 100.0];
        /// a plan older than this many policy periods stops the camera
        plan_timeout_periods: f64 = 3.0, [1.0, 100.0];
        /// views after which exploration ends as aborted (paper: 100)
        max_views: u32 = 100, [1.0, 10_000.0];
        /// camera workspace minimum corner, world [m]
        workspace_min_m: [f64; 3] = [-0.8, -0.8, 0.05];
        /// camera workspace maximum corner, world [m]
        workspace_max_m: [f64; 3] = [0.8, 0.8, 1.2];
        /// real time: mlockall the controller; warns when not permitted
        lock_memory: bool = false;
        /// real time: SCHED_FIFO priority, 0 = normal scheduling; warns when not permitted
        sched_fifo_priority: u32 = 0, [0.0, 99.0];
        /// real time: CPU to pin the control thread to, -1 = none
        cpu: i32 = -1, [-1.0, 1023.0];
    }
}

/// What sits between the controller and the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotModel {
    /// A free-flying camera that follows Cartesian twists within `[sim]`'s arm limits.
    FreeFlying,
    /// A 7-DoF Franka Panda under joint-velocity control: the controller's twist goes through
    /// differential IK, the robot side enforces the joint limits and the cycle contract.
    Panda,
}

config_section! {
    /// `[robot]`: the arm between the controller and the world, and the robot side's cycle
    /// contract (see the README's "Robot contract").
    RobotConfig "robot" (r) {
        /// "free_flying" (a camera following twists) or "panda" (a 7-DoF arm, joint velocities)
        model: RobotModel = RobotModel::FreeFlying;
        /// the arm's base in the world [m]
        base_position_m: [f64; 3] = [0.0, -0.6, 0.0];
        /// the base's rotation about the world z; 90 faces the arm towards +y [deg]
        base_yaw_deg: f64 = 90.0, [-180.0, 180.0];
        /// consecutive cycles without a usable command (late, missing or rejected) that cause a
        /// protective stop (libfranka's communication constraint: 20)
        miss_limit: u32 = 20, [1.0, 10_000.0];
        /// after a protective stop has braked the arm to rest, this many usable commands in a
        /// row recover it (what a driver does by libfranka's automatic error recovery once its
        /// controller answers again); 0 = a protective stop ends the episode
        recovery_cycles: u32 = 100, [0.0, 100_000.0];
        /// protective stops an episode may recover from; the one after ends it
        max_protective_stops: u32 = 3, [1.0, 1000.0];
        /// fraction of each joint's acceleration limit with which the robot brakes a missed
        /// cycle's repeated command and a protective stop
        brake_accel_fraction: f64 = 0.5, [0.05, 1.0];
        /// the hand's speed on the transfer into the pre-grasp pose, at the arm's pace (approach,
        /// closing and lift keep the controller's careful speed) [m/s]
        transfer_speed_m_s: f64 = 0.25, [0.01, 1.7];
        /// the turn rate allowed on that transfer [rad/s]
        transfer_angular_speed_rad_s: f64 = 1.5, [0.01, 2.5];
        /// differential IK: damping at zero manipulability
        ik_damping_max: f64 = 0.05, [0.0, 1.0];
        /// differential IK: manipulability below which the damping grows
        ik_manipulability_threshold: f64 = 0.02, [1e-6, 1.0];
        /// differential IK: pull of every joint towards mid-range in the null space [1/s]
        ik_null_gain_per_s: f64 = 0.5, [0.0, 10.0];
    }
}

config_section! {
    /// `[supervisor]`: how the launcher restarts stage processes that die.
    SupervisorConfig "supervisor" (v) {
        /// restarts of one stage allowed within `restart_interval_s`; one more ends the run
        /// with a report (systemd's StartLimitBurst)
        restart_burst: u32 = 5, [1.0, 1000.0];
        /// the window of `restart_burst` [s] (systemd's StartLimitIntervalSec)
        restart_interval_s: f64 = 60.0, [1.0, 86_400.0];
        /// fault injection: every stage sends a malformed status after every N heartbeats (an
        /// unknown stage, a process not the stage's, a heartbeat from the future, in turn; 0 =
        /// off)
        inject_bad_status_every: u32 = 0;
        /// a stage that sent no heartbeat for this long is stuck: it is killed and restarted
        /// (systemd's WatchdogSec; stages beat every 0.1 s) [s]
        liveness_timeout_s: f64 = 5.0, [0.5, 3600.0];
    }
}

config_section! {
    /// `[host]`: what the launcher asks of the machine while a run lasts.
    HostConfig "host" (h) {
        /// the CPUs' wake-up latency to hold through /dev/cpu_dma_latency (PM QoS) from the
        /// start of a run to its end [µs]: 0 keeps every core out of deep idle states, whose
        /// exit (and, on many CPUs, flushed caches) slows a stage woken by its input; -1 asks
        /// for nothing. Needs root or write access to the device; the launcher warns and the
        /// run goes on without it when refused
        cpu_dma_latency_us: i32 = -1, [-1.0, 2_000_000_000.0];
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
    /// The arm and its cycle contract.
    pub robot: RobotConfig,
    /// Grasp physics of the simulator.
    pub physics: PhysicsConfig,
    /// Restarts of the stage processes.
    pub supervisor: SupervisorConfig,
    /// What the launcher asks of the machine.
    pub host: HostConfig,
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

fn bad(key: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        key: key.to_string(),
        message: message.into(),
    }
}

pub(crate) fn check_range(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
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
        self.clock.check_ranges()?;
        self.camera.check_ranges()?;
        self.sim.check_ranges()?;
        self.integrator.check_ranges()?;
        self.planner.check_ranges()?;
        self.grasper.check_ranges()?;
        self.controller.check_ranges()?;
        self.robot.check_ranges()?;
        self.physics.check_ranges()?;
        self.supervisor.check_ranges()?;
        self.host.check_ranges()?;
        let c = &self.clock;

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

        let i = &self.integrator;
        // A restarted integrator re-fuses the frames after the last released policy frame,
        // with the states it gets on connecting: they must reach back to the oldest exposure.
        let states_needed = (c.control_rate_hz
            * (1.0 / c.policy_rate_hz + c.lockstep_policy_budget_s + i.camera_latency_s))
            .ceil() as usize
            + 2;
        if c.mode == Mode::Lockstep && states_needed > wire::services::ROBOT_STATE_WINDOW {
            return Err(bad(
                "clock.control_rate_hz",
                format!(
                    "lockstep: a policy period, its budget and the camera latency span \
                     {states_needed} robot states, more than the {} the integrator keeps; \
                     lower the control rate or raise the policy rate",
                    wire::services::ROBOT_STATE_WINDOW
                ),
            ));
        }
        if c.mode == Mode::Lockstep && c.lockstep_policy_budget_s * c.control_rate_hz < 1.0 - 1e-9 {
            return Err(bad(
                "clock.lockstep_policy_budget_s",
                format!(
                    "must be at least one control period (1 / {} Hz): the integrator fuses a \
                     frame once the robot state of its capture time is in",
                    c.control_rate_hz
                ),
            ));
        }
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

        let k = &self.controller;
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
        Ok(())
    }

    /// The configuration as TOML with every key documented (what `pcag config` prints).
    pub fn documented_toml(&self) -> String {
        let table = toml::Table::try_from(self).expect("the configuration serialises");
        let mut out = String::from(
            "# pcag configuration. Every key is optional; the values shown are the defaults.\n\
             # Units are in brackets. Unknown keys and out-of-range values stop start-up.\n",
        );
        let docs = Self::key_docs();
        for (section, value) in &table {
            out.push_str(&format!("\n[{section}]\n"));
            let Some(keys) = value.as_table() else {
                continue;
            };
            for (key, v) in keys {
                let full = format!("{section}.{key}");
                let doc = docs
                    .iter()
                    .find(|(k, _)| *k == full)
                    .map_or("", |(_, d)| d.as_str());
                out.push_str(&format!("# {doc}\n{key} = {v}\n"));
            }
        }
        out
    }

    /// Every declared `section.key` with its documentation.
    pub fn key_docs() -> Vec<(String, String)> {
        let sections: [(&str, &[(&str, &str)]); 11] = [
            (ClockConfig::SECTION, ClockConfig::KEYS),
            (CameraConfig::SECTION, CameraConfig::KEYS),
            (SimConfig::SECTION, SimConfig::KEYS),
            (IntegratorConfig::SECTION, IntegratorConfig::KEYS),
            (PlannerConfig::SECTION, PlannerConfig::KEYS),
            (GrasperConfig::SECTION, GrasperConfig::KEYS),
            (ControllerConfig::SECTION, ControllerConfig::KEYS),
            (PhysicsConfig::SECTION, PhysicsConfig::KEYS),
            (RobotConfig::SECTION, RobotConfig::KEYS),
            (SupervisorConfig::SECTION, SupervisorConfig::KEYS),
            (HostConfig::SECTION, HostConfig::KEYS),
        ];
        sections
            .iter()
            .flat_map(|(section, keys)| {
                keys.iter()
                    .map(move |(k, d)| (format!("{section}.{k}"), d.trim().to_string()))
            })
            .collect()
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
        let docs = Config::key_docs();
        for k in &keys {
            assert!(
                docs.iter().any(|(d, text)| d == k && !text.is_empty()),
                "key {k} has no documentation"
            );
        }
        for (d, _) in &docs {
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
    fn lockstep_refuses_what_the_integrators_window_of_states_cannot_cover() {
        // 1 kHz for a 1 Hz policy: a policy period spans 1000 states, more than the window.
        let e = Config::from_toml_str(
            "[clock]
control_rate_hz = 1000.0
policy_rate_hz = 1.0
camera_rate_hz = 2.0
",
        )
        .unwrap_err();
        assert_eq!(e.key, "clock.control_rate_hz", "{e}");
        // Real time keeps no such promise (no resume from re-sent frames).
        assert!(Config::from_toml_str(
            "[clock]
mode = \"realtime\"
control_rate_hz = 1000.0
policy_rate_hz = 1.0
camera_rate_hz = 2.0
"
        )
        .is_ok());
        // The frame's state must come before the wait for its plans.
        let e = Config::from_toml_str(
            "[clock]
lockstep_policy_budget_s = 0.0
",
        )
        .unwrap_err();
        assert_eq!(e.key, "clock.lockstep_policy_budget_s", "{e}");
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

    #[test]
    fn the_shipped_real_time_priorities_put_the_robot_side_above_the_map_stages() {
        let text = include_str!("../../docs/realtime-two-cores.toml");
        let mut c = Config::from_toml_str(text).unwrap();
        let (sim, controller) = (c.sim.sched_fifo_priority, c.controller.sched_fifo_priority);
        let stages = [
            c.integrator.sched_fifo_priority,
            c.planner.sched_fifo_priority,
            c.grasper.sched_fifo_priority,
        ];
        assert!(sim > controller, "the robot loop preempts the controller");
        assert!(
            stages.iter().all(|&p| p > 0 && p < controller),
            "every map stage runs in real time below the controller: {stages:?}"
        );
        assert!(
            stages[0] > stages[1].max(stages[2]),
            "the integrator comes first"
        );
        // Nothing else departs from the defaults.
        c.sim.sched_fifo_priority = 0;
        c.controller.sched_fifo_priority = 0;
        c.integrator.sched_fifo_priority = 0;
        c.planner.sched_fifo_priority = 0;
        c.grasper.sched_fifo_priority = 0;
        assert_eq!(c, Config::default());
    }
}
