//! Service names and QoS, in one place.
//!
//! Every stream is an iceoryx2 publish-subscribe service plus an event service of the same name
//! that the publisher notifies after each send, so that consumers wait on events instead of
//! polling. Every process opens a stream with the same [`StreamSpec`], so QoS never mismatches.

wire_enum! {
    /// The processes of a run.
    pub enum Stage {
        /// The simulated robot and camera.
        Sim = 0 => "sim",
        /// Depth fusion.
        Integrator = 1 => "integrator",
        /// Next-best-view planning.
        Planner = 2 => "planner",
        /// Grasp evaluation.
        Grasper = 3 => "grasper",
        /// Cartesian velocity control and grasp execution.
        Controller = 4 => "controller",
    }
}

/// Name and QoS of one stream.
#[derive(Debug, Clone, Copy)]
pub struct StreamSpec {
    /// Service name.
    pub name: &'static str,
    /// Index in [`ALL_STREAMS`] (and in the per-stream counters of a `StageStatus`).
    pub index: usize,
    /// Samples a late subscriber receives on connecting (lets a restarted process catch up).
    pub history: usize,
    /// Samples queued per subscriber; older ones are overwritten (safe overflow).
    pub buffer: usize,
    /// A subscriber that asks for the stream's recent past (`Ipc::window_inbox`) queues this
    /// many samples and gets as many on connecting; the service is sized for it (0: none may).
    pub window: usize,
    /// Samples a subscriber may hold at once.
    pub borrowed: usize,
    /// Subscribers the service accepts.
    pub max_subscribers: usize,
    /// Publishers the service accepts: 1 but for the status stream (every stage). A restarted
    /// publisher gets the slot back, since creating its node removes the dead node's ports; a
    /// second live publisher is refused (least privilege: one writer per stream).
    pub max_publishers: usize,
    /// Carries messages only when a stage is restarted (a fault-free run sends none).
    pub recovery_only: bool,
}

/// A stream tied to its payload type: ports opened from it carry exactly `T`, so a stream cannot
/// be opened with another message type by mistake.
#[derive(Debug)]
pub struct Stream<T> {
    /// Name, QoS and report index.
    pub spec: StreamSpec,
    payload: core::marker::PhantomData<fn() -> T>,
}

impl<T> Stream<T> {
    const fn new(spec: StreamSpec) -> Self {
        Self {
            spec,
            payload: core::marker::PhantomData,
        }
    }
}

/// Launcher → sim: reset or stop an episode.
pub const EPISODE_CMD: Stream<crate::EpisodeCmd> = Stream::new(StreamSpec {
    name: "pcag/episode_cmd",
    index: 0,
    history: 0,
    buffer: 4,
    window: 0,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 1,
    recovery_only: false,
});

/// Sim → all: the episode started (history 1: a restarted process learns it at once).
pub const EPISODE_START: Stream<crate::EpisodeStart> = Stream::new(StreamSpec {
    name: "pcag/episode_start",
    index: 1,
    history: 1,
    buffer: 2,
    window: 0,
    borrowed: 1,
    max_subscribers: 8,
    max_publishers: 1,
    recovery_only: false,
});

/// Sim → integrator: depth frames at the camera rate. The buffer holds more frames than a
/// policy period can contain, so that lockstep never overwrites an unread frame.
pub const DEPTH_FRAME: Stream<crate::DepthFrame> = Stream::new(StreamSpec {
    name: "pcag/depth_frame",
    index: 2,
    history: 1,
    buffer: 8,
    window: 0,
    borrowed: 1,
    max_subscribers: 3,
    max_publishers: 1,
    recovery_only: false,
});

/// Integrator → planner, grasper, sim: the map at every policy frame, read in place. A restarted
/// consumer gets the newest map as history (the integrator refreshes its connections with
/// every heartbeat), so it answers the same policy frame it would have answered; the sim holds
/// the map of the newest released policy frame for a restarted integrator ([`MAP_RESTORE`]).
pub const MAP_SNAPSHOT: Stream<crate::MapSnapshot> = Stream::new(StreamSpec {
    name: "pcag/map_snapshot",
    index: 3,
    history: 1,
    buffer: 1,
    window: 0,
    borrowed: 1,
    max_subscribers: 4,
    max_publishers: 1,
    recovery_only: false,
});

/// Sim → controller and integrator: robot state at the control rate. The integrator keeps a
/// window of [`ROBOT_STATE_WINDOW`] states, from which it takes the camera pose at each frame's
/// capture time; a restarted one gets them on connecting.
pub const ROBOT_STATE: Stream<crate::RobotState> = Stream::new(StreamSpec {
    name: "pcag/robot_state",
    index: 4,
    history: 1,
    buffer: 4,
    window: ROBOT_STATE_WINDOW,
    borrowed: 1,
    max_subscribers: 3,
    max_publishers: 1,
    recovery_only: false,
});

/// States in the integrator's window of [`ROBOT_STATE`]: at 1 kHz, half a second.
pub const ROBOT_STATE_WINDOW: usize = 512;

/// Controller → sim: one velocity command per control step.
pub const TWIST_CMD: Stream<crate::TwistCmd> = Stream::new(StreamSpec {
    name: "pcag/twist_cmd",
    index: 5,
    history: 0,
    buffer: 8,
    window: 0,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 1,
    recovery_only: false,
});

/// Controller → sim: gripper commands.
pub const GRIPPER_CMD: Stream<crate::GripperCmd> = Stream::new(StreamSpec {
    name: "pcag/gripper_cmd",
    index: 6,
    history: 1,
    buffer: 8,
    window: 0,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 1,
    recovery_only: false,
});

/// Planner → controller, sim, launcher: the next-best view.
pub const VIEW_PLAN: Stream<crate::ViewPlan> = Stream::new(StreamSpec {
    name: "pcag/view_plan",
    index: 7,
    history: 1,
    buffer: 8,
    window: 0,
    borrowed: 1,
    max_subscribers: 4,
    max_publishers: 1,
    recovery_only: false,
});

/// Grasper → controller, sim, launcher: the best grasp.
pub const GRASP_PLAN: Stream<crate::GraspPlan> = Stream::new(StreamSpec {
    name: "pcag/grasp_plan",
    index: 8,
    history: 1,
    buffer: 8,
    window: 0,
    borrowed: 1,
    max_subscribers: 4,
    max_publishers: 1,
    recovery_only: false,
});

/// Sim → launcher: the end of an episode.
pub const EPISODE_RESULT: Stream<crate::EpisodeResult> = Stream::new(StreamSpec {
    name: "pcag/episode_result",
    index: 9,
    history: 1,
    buffer: 4,
    window: 0,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 1,
    recovery_only: false,
});

/// Every stage → launcher: readiness and heartbeats.
pub const STAGE_STATUS: Stream<crate::StageStatus> = Stream::new(StreamSpec {
    name: "pcag/stage_status",
    index: 10,
    history: 0,
    buffer: 32,
    window: 0,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 12,
    recovery_only: false,
});

/// Sim → a restarted integrator (lockstep): the map of the newest released policy frame, from
/// which the integrator resumes; the frames after it follow on [`DEPTH_FRAME`]. A map with
/// `frame_seq` 0 means "start from the reset; every frame of the episode follows".
pub const MAP_RESTORE: Stream<crate::MapSnapshot> = Stream::new(StreamSpec {
    name: "pcag/map_restore",
    index: 11,
    history: 0,
    buffer: 1,
    window: 0,
    borrowed: 1,
    max_subscribers: 2,
    max_publishers: 1,
    recovery_only: true,
});

/// A restarted integrator → sim (lockstep): the request for [`MAP_RESTORE`] and the frames
/// after it.
pub const RESUME_REQUEST: Stream<crate::ResumeRequest> = Stream::new(StreamSpec {
    name: "pcag/resume_request",
    index: 12,
    history: 0,
    buffer: 4,
    window: 0,
    borrowed: 1,
    max_subscribers: 1,
    max_publishers: 1,
    recovery_only: true,
});

/// Every stream, for reports and clean-up checks.
pub const ALL_STREAMS: [StreamSpec; 13] = [
    EPISODE_CMD.spec,
    EPISODE_START.spec,
    DEPTH_FRAME.spec,
    MAP_SNAPSHOT.spec,
    ROBOT_STATE.spec,
    TWIST_CMD.spec,
    GRIPPER_CMD.spec,
    VIEW_PLAN.spec,
    GRASP_PLAN.spec,
    EPISODE_RESULT.spec,
    STAGE_STATUS.spec,
    MAP_RESTORE.spec,
    RESUME_REQUEST.spec,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stream_sits_at_its_index_with_a_unique_name() {
        for (i, spec) in ALL_STREAMS.iter().enumerate() {
            assert_eq!(spec.index, i, "{} is listed at {i}", spec.name);
            assert_eq!(
                ALL_STREAMS.iter().filter(|s| s.name == spec.name).count(),
                1,
                "{} is declared twice",
                spec.name
            );
        }
    }
}
