//! Service names and QoS, in one place.
//!
//! Every stream is an iceoryx2 publish-subscribe service plus an event service of the same name
//! that the publisher notifies after each send, so that consumers wait on events instead of
//! polling. Every process opens a stream with the same [`StreamSpec`], so QoS never mismatches.

/// The processes of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Stage {
    /// The simulated robot and camera.
    Sim = 0,
    /// Depth fusion.
    Integrator = 1,
    /// Next-best-view planning.
    Planner = 2,
    /// Grasp evaluation.
    Grasper = 3,
    /// Cartesian velocity control and grasp execution.
    Controller = 4,
}

impl Stage {
    /// Every stage, in start-up order.
    pub const ALL: [Stage; 5] = [
        Stage::Sim,
        Stage::Integrator,
        Stage::Planner,
        Stage::Grasper,
        Stage::Controller,
    ];

    /// The subcommand and file-name stem of the stage.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Sim => "sim",
            Stage::Integrator => "integrator",
            Stage::Planner => "planner",
            Stage::Grasper => "grasper",
            Stage::Controller => "controller",
        }
    }

    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Stage> {
        Stage::ALL.into_iter().find(|s| *s as u32 == v)
    }
}

/// Name and QoS of one stream.
#[derive(Debug, Clone, Copy)]
pub struct StreamSpec {
    /// Service name.
    pub name: &'static str,
    /// Samples a late subscriber receives on connecting (lets a restarted process catch up).
    pub history: usize,
    /// Samples queued per subscriber; older ones are overwritten (safe overflow).
    pub buffer: usize,
    /// Samples a subscriber may hold at once.
    pub borrowed: usize,
    /// Subscribers the service accepts.
    pub max_subscribers: usize,
    /// Publishers the service accepts (a restarted publisher needs a slot while the dead one is
    /// cleaned up).
    pub max_publishers: usize,
}

/// Launcher → sim: reset or stop an episode.
pub const EPISODE_CMD: StreamSpec = StreamSpec {
    name: "pcag/episode_cmd",
    history: 0,
    buffer: 4,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 2,
};

/// Sim → all: the episode started (history 1: a restarted process learns it at once).
pub const EPISODE_START: StreamSpec = StreamSpec {
    name: "pcag/episode_start",
    history: 1,
    buffer: 2,
    borrowed: 1,
    max_subscribers: 8,
    max_publishers: 2,
};

/// Sim → integrator: depth frames at the camera rate. The buffer holds more frames than a
/// policy period can contain, so that lockstep never overwrites an unread frame.
pub const DEPTH_FRAME: StreamSpec = StreamSpec {
    name: "pcag/depth_frame",
    history: 1,
    buffer: 8,
    borrowed: 1,
    max_subscribers: 3,
    max_publishers: 2,
};

/// Integrator → planner, grasper, launcher: the map at the policy rate, read in place.
pub const MAP_SNAPSHOT: StreamSpec = StreamSpec {
    name: "pcag/map_snapshot",
    history: 1,
    buffer: 1,
    borrowed: 1,
    max_subscribers: 4,
    max_publishers: 2,
};

/// Sim → controller: robot state at the control rate.
pub const ROBOT_STATE: StreamSpec = StreamSpec {
    name: "pcag/robot_state",
    history: 1,
    buffer: 4,
    borrowed: 1,
    max_subscribers: 3,
    max_publishers: 2,
};

/// Controller → sim: one velocity command per control step.
pub const TWIST_CMD: StreamSpec = StreamSpec {
    name: "pcag/twist_cmd",
    history: 0,
    buffer: 8,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 2,
};

/// Controller → sim: gripper commands.
pub const GRIPPER_CMD: StreamSpec = StreamSpec {
    name: "pcag/gripper_cmd",
    history: 1,
    buffer: 8,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 2,
};

/// Planner → controller, sim, launcher: the next-best view.
pub const VIEW_PLAN: StreamSpec = StreamSpec {
    name: "pcag/view_plan",
    history: 1,
    buffer: 8,
    borrowed: 1,
    max_subscribers: 4,
    max_publishers: 2,
};

/// Grasper → controller, sim, launcher: the best grasp.
pub const GRASP_PLAN: StreamSpec = StreamSpec {
    name: "pcag/grasp_plan",
    history: 1,
    buffer: 8,
    borrowed: 1,
    max_subscribers: 4,
    max_publishers: 2,
};

/// Sim → launcher: the end of an episode.
pub const EPISODE_RESULT: StreamSpec = StreamSpec {
    name: "pcag/episode_result",
    history: 1,
    buffer: 4,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 2,
};

/// Every stage → launcher: readiness and heartbeats.
pub const STAGE_STATUS: StreamSpec = StreamSpec {
    name: "pcag/stage_status",
    history: 0,
    buffer: 32,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 12,
};

/// Event service by which a consumer asks the integrator for the current map at once (a
/// restarted planner or grasper does at start-up).
pub const MAP_REQUEST: &str = "pcag/map_request";

/// Every stream, for reports and clean-up checks.
pub const ALL_STREAMS: [StreamSpec; 11] = [
    EPISODE_CMD,
    EPISODE_START,
    DEPTH_FRAME,
    MAP_SNAPSHOT,
    ROBOT_STATE,
    TWIST_CMD,
    GRIPPER_CMD,
    VIEW_PLAN,
    GRASP_PLAN,
    EPISODE_RESULT,
    STAGE_STATUS,
];
