use super::{Header, PlannedGrasp, Rejections, ZeroValid};
use crate::Pose;
use iceoryx2::prelude::ZeroCopySend;

wire_enum! {
    /// Which of the paper's setups an episode runs.
    pub enum Setup {
        /// Four upright boxes or cylinders; the target is the most occluded visible one.
        Clutter = 0 => "clutter",
        /// One object.
        Single = 1 => "single",
        /// A short target packed among taller neighbours, visible only through two openings
        /// (see the sim's `occluded` module).
        Occluded = 2 => "occluded",
        /// The clutter layout with a shiny pair of faces on every object (see the sim's `noisy`
        /// module).
        Noisy = 3 => "noisy",
    }
}

wire_enum! {
    /// What the launcher asks of the processes.
    pub enum EpisodeAction {
        /// Start a new episode with `setup` and `seed`.
        Reset = 1 => "reset",
        /// End the current episode now (reported as aborted).
        Stop = 2 => "stop",
    }
}

/// A command from the launcher (`pcag`) to the sim.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pcag.EpisodeCmd.v1")]
#[repr(C)]
pub struct EpisodeCmd {
    /// `episode` = the episode to start or stop; `seq` = command count.
    pub header: Header,
    /// [`EpisodeAction`] as u32.
    pub action: u32,
    /// [`Setup`] as u32.
    pub setup: u32,
    /// Scene and noise seed.
    pub seed: u64,
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for EpisodeCmd {}

/// Published by the sim when an episode starts (history 1, so that a restarted process learns
/// the current episode at once): the target box and the start pose.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pcag.EpisodeStart.v1")]
#[repr(C)]
pub struct EpisodeStart {
    /// `episode` = the new episode; world time 0.
    pub header: Header,
    /// [`Setup`] as u32.
    pub setup: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// Seed of the episode.
    pub seed: u64,
    /// Target box minimum corner, world, metres.
    pub target_min: [f64; 3],
    /// Target box maximum corner, world, metres.
    pub target_max: [f64; 3],
    /// Camera pose at the start.
    pub camera_pose: Pose,
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for EpisodeStart {}

wire_enum! {
    /// How an episode ended.
    pub enum Outcome {
        /// The target was lifted and held.
        Success = 0 => "success",
        /// A grasp was executed and did not hold the target.
        Failure = 1 => "failure",
        /// No grasp was executed.
        Aborted = 2 => "aborted",
    }
}

wire_enum! {
    /// Why an episode ended as it did.
    pub enum OutcomeReason {
        /// Success: lifted and held.
        Held = 0 => "held",
        /// Exploration reached the maximum number of views without a grasp.
        MaxViews = 1 => "max_views",
        /// World-time limit of the episode reached.
        TimeLimit = 2 => "time_limit",
        /// The launcher stopped the episode.
        Stopped = 3 => "stopped",
        /// A stage stopped answering in lockstep for longer than the stall limit.
        StageTimeout = 4 => "stage_timeout",
        /// Fingers closed without touching anything.
        NoContact = 5 => "no_contact",
        /// The object slipped out while lifting.
        Slipped = 6 => "slipped",
        /// The hand collided on the approach.
        CollisionOnApproach = 7 => "collision_on_approach",
        /// Another object than the target was lifted.
        WrongObject = 8 => "wrong_object",
        /// The robot made a protective stop: too many cycles without a usable command.
        ProtectiveStop = 9 => "protective_stop",
    }
}

/// Largest number of objects in a scene record.
pub const MAX_SCENE_OBJECTS: usize = 16;
/// Capacity of a mesh path in an [`ObjectRecord`], bytes.
pub const MESH_PATH_BYTES: usize = 192;

wire_enum! {
    /// Shape kinds of scene objects.
    pub enum ShapeKind {
        /// A box; `size` = full extents (x, y, z).
        Box = 0 => "box",
        /// An upright cylinder; `size` = (diameter, diameter, height).
        Cylinder = 1 => "cylinder",
        /// A mesh from `mesh_path`, scaled by `scale`; `size` = scaled extents.
        Mesh = 2 => "mesh",
        /// A built-in procedural object named in `mesh_path` (`builtin:<name>`, fixed dimensions);
        /// `size` = extents.
        Builtin = 3 => "builtin",
    }
}

/// Everything needed to rebuild one scene object elsewhere.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
pub struct ObjectRecord {
    /// [`ShapeKind`] as u32.
    pub kind: u32,
    /// 1 for the target object.
    pub is_target: u32,
    /// Extents, metres (see [`ShapeKind`]).
    pub size: [f64; 3],
    /// Mesh scale (1 for primitives).
    pub scale: f64,
    /// Pose of the object's centre in the world.
    pub pose: Pose,
    /// Mass, kg.
    pub mass: f64,
    /// Friction coefficient of the surface.
    pub friction: f64,
    /// Extra surface noise σ_m (the τ of eq. 1), metres.
    pub surface_noise: f64,
    /// Mesh path (UTF-8, zero-terminated) for meshes; empty otherwise.
    pub mesh_path: [u8; MESH_PATH_BYTES],
}

impl Default for ObjectRecord {
    fn default() -> Self {
        Self {
            kind: 0,
            is_target: 0,
            size: [0.0; 3],
            scale: 1.0,
            pose: Pose::IDENTITY,
            mass: 0.0,
            friction: 0.0,
            surface_noise: 0.0,
            mesh_path: [0; MESH_PATH_BYTES],
        }
    }
}

/// The executed grasp, in the world.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
pub struct ExecutedGrasp {
    /// 1 when a grasp was executed.
    pub executed: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// Hand pose at closing.
    pub hand_pose: Pose,
    /// Opening before closing, metres.
    pub opening: f64,
    /// Squeezing force per finger, newtons.
    pub force: f64,
    /// The grasper's probability for it.
    pub probability: f64,
}

wire_enum! {
    /// A part of the hand.
    pub enum HandPart {
        /// The hand body.
        Palm = 0 => "palm",
        /// The finger on the grasp frame's +y side.
        FingerPlusY = 1 => "finger_+y",
        /// The finger on the −y side.
        FingerMinusY = 2 => "finger_-y",
    }
}

/// The first contact of the hand with anything before closing: what made a grasp end in
/// `collision_on_approach`.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
pub struct ApproachContact {
    /// 1 when a contact was recorded.
    pub touched: u32,
    /// [`HandPart`] as u32.
    pub part: u32,
    /// Scene index of the body touched; −1 for the table.
    pub object: i32,
    /// [`crate::ControllerPhase`] as u32 when it happened (pre-grasp transfer or approach).
    pub phase: u32,
    /// The contact point on the hand, world, metres.
    pub point: [f64; 3],
    /// How far the hand overlaps the body there (the contact's negative distance; negative
    /// for a gap within the physics' contact tolerance), metres.
    pub depth: f64,
    /// The hand's grasp frame at the contact, world.
    pub hand_pose: Pose,
}

/// How the exploration went, as the sim saw the view plans.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct Exploration {
    /// Mean entropy of the target box in the episode's first view plan (nats).
    pub first_box_entropy: f64,
    /// The same in its last view plan.
    pub last_box_entropy: f64,
    /// Bit i set: candidate i was chosen at least once (candidates ≥ 64 are not recorded).
    pub chosen_views: u64,
    /// View plans received in the episode.
    pub plans: u32,
    /// Times the chosen candidate differed from the previous plan's.
    pub view_changes: u32,
    /// The last plan's chosen candidate.
    pub last_chosen: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
}

impl Exploration {
    /// Records a plan's box entropy and chosen candidate; plans arrive in order.
    pub fn record(&mut self, box_entropy: f64, chosen: u32) {
        if self.plans == 0 {
            self.first_box_entropy = box_entropy;
        } else if chosen != self.last_chosen {
            self.view_changes += 1;
        }
        self.last_box_entropy = box_entropy;
        self.plans += 1;
        if chosen < 64 {
            self.chosen_views |= 1 << chosen;
        }
        self.last_chosen = chosen;
    }

    /// Distinct candidates chosen.
    pub fn distinct_views(&self) -> u32 {
        self.chosen_views.count_ones()
    }
}

/// The end of an episode, published by the sim.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("pcag.EpisodeResult.v6")]
#[repr(C)]
pub struct EpisodeResult {
    /// `episode` = the finished episode; world time at the end.
    pub header: Header,
    /// [`Outcome`] as u32.
    pub outcome: u32,
    /// [`OutcomeReason`] as u32.
    pub reason: u32,
    /// [`Setup`] as u32.
    pub setup: u32,
    /// Views (released view plans) before the grasp decision, as the controller counted them.
    pub views: u32,
    /// Seed of the episode.
    pub seed: u64,
    /// World time from the first frame to the grasp decision (or the abort), seconds.
    pub search_time_s: f64,
    /// Path length of the camera until then, metres.
    pub distance_m: f64,
    /// Best grasp probability the controller saw.
    pub grasp_probability: f64,
    /// The executed grasp (as the hand closed).
    pub grasp: ExecutedGrasp,
    /// The grasp decided on, as planned (recorded from the first execution phase).
    pub planned_grasp: PlannedGrasp,
    /// The hand's first contact before closing (set for `collision_on_approach`).
    pub approach_contact: ApproachContact,
    /// Number of valid entries in `objects`.
    pub object_count: u32,
    /// Index of the target in `objects`.
    pub target_index: u32,
    /// View plans released while the grasp was being executed.
    pub execution_views: u32,
    /// Explicit padding; 0.
    pub reserved: u32,
    /// The scene.
    pub objects: [ObjectRecord; MAX_SCENE_OBJECTS],
    /// Depth frames published.
    pub frames: u64,
    /// Control steps simulated.
    pub control_steps: u64,
    /// The exploration as seen in the view plans.
    pub exploration: Exploration,
    /// The sim's counters (rejected commands, lockstep timeouts).
    pub sim_rejections: Rejections,
    /// The controller's counters, as of its last command.
    pub controller_rejections: Rejections,
    /// The integrator's counters, as of the last policy update the sim waited for.
    pub integrator_rejections: Rejections,
    /// The planner's counters, as of the last policy update the sim waited for.
    pub planner_rejections: Rejections,
    /// The grasper's counters, as of the last policy update the sim waited for.
    pub grasper_rejections: Rejections,
    /// The robot side's cycle contract (zero for the free-flying camera).
    pub robot: RobotCounters,
    /// How far the map's surface is from the true one, at the grasp decision (or the end).
    pub map_surface: SurfaceError,
}

/// How far a fused map's surface lies from the true surface: the zero crossings of μ̂ between
/// observed neighbours within the target's box, each measured to the nearest true surface
/// (objects and table). Lockstep only (`points` 0 otherwise).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct SurfaceError {
    /// Surface points measured.
    pub points: u64,
    /// Mean distance, m.
    pub mean_m: f64,
    /// Median distance, m.
    pub median_m: f64,
    /// 90th percentile, m.
    pub p90_m: f64,
}

// SAFETY: plain numbers.
unsafe impl ZeroValid for SurfaceError {}

/// The robot side's counters of one episode (see the README's "Robot contract").
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct RobotCounters {
    /// 1 for an arm, 0 for the free-flying camera.
    pub arm: u32,
    /// Protective stops.
    pub protective_stops: u32,
    /// Robot cycles run.
    pub cycles: u64,
    /// Cycles whose command did not arrive before the deadline (real time; lockstep waits).
    pub missed: u64,
    /// Longest run of consecutive cycles without a usable command.
    pub longest_miss_run: u64,
    /// Commands refused as not finite.
    pub refused_non_finite: u64,
    /// Commands refused for a speed, acceleration or jerk jump past the limits.
    pub refused_limits: u64,
    /// Cycles at which a joint met its position limit and was held there.
    pub position_limit_holds: u64,
    /// Commands the controller's IK rate-limited joint by joint.
    pub rate_limited: u64,
    /// View candidates the arm could not reach, summed over the released view plans.
    pub unreachable_views: u64,
    /// Collision-free grasps skipped as unreachable, summed over the released grasp plans.
    pub unreachable_grasps: u64,
    /// Real time: cycles the sim began more than a period late (its own lateness, not counted
    /// as misses).
    pub sim_overruns: u64,
    /// Protective stops recovered from (the episode went on).
    pub recoveries: u64,
    /// Robot cycles spent in a protective stop.
    pub stopped_cycles: u64,
}

// SAFETY: plain integers.
unsafe impl ZeroValid for RobotCounters {}

// SAFETY: plain numbers.
unsafe impl ZeroValid for EpisodeResult {}

/// Heartbeat and readiness of a stage process; see [`crate::services::STAGE_STATUS`].
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pcag.StageStatus.v2")]
#[repr(C)]
pub struct StageStatus {
    /// `seq` = heartbeat count.
    pub header: Header,
    /// Stage index (see `services::Stage`).
    pub stage: u32,
    /// 1 once every port is created.
    pub ready: u32,
    /// Process id.
    pub pid: u64,
    /// Messages sent by this process, per stream (index into `services::ALL_STREAMS`).
    pub sent: [u64; STATUS_STREAMS],
    /// Messages received by this process, per stream.
    pub received: [u64; STATUS_STREAMS],
}

/// Stream slots in a [`StageStatus`] (at least the number of streams).
pub const STATUS_STREAMS: usize = 13;

// SAFETY: plain numbers.
unsafe impl ZeroValid for StageStatus {}
