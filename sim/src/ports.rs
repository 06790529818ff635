//! The sim's ports: what it receives and sends in an episode.

use runtime::ipc::{Inbox, Outbox};
use wire::*;

/// The error of the sim's loop.
pub(crate) type BoxError = Box<dyn std::error::Error>;

/// Every stream the sim reads or writes.
pub(crate) struct Ports {
    pub(crate) commands: Inbox<EpisodeCmd>,
    pub(crate) twists: Inbox<TwistCmd>,
    pub(crate) grippers: Inbox<GripperCmd>,
    pub(crate) views: Inbox<ViewPlan>,
    pub(crate) grasps: Inbox<GraspPlan>,
    pub(crate) starts: Outbox<EpisodeStart>,
    pub(crate) frames: Outbox<DepthFrame>,
    pub(crate) states: Outbox<RobotState>,
    pub(crate) results: Outbox<EpisodeResult>,
    /// Lockstep: the integrator's maps (the released one is held), the restore stream and the
    /// restarted integrator's request for it.
    pub(crate) resume: Option<ResumePorts>,
}

/// Lockstep: what a restarted integrator resumes from.
pub(crate) struct ResumePorts {
    pub(crate) maps: Inbox<MapSnapshot>,
    pub(crate) restores: Outbox<MapSnapshot>,
    pub(crate) requests: Inbox<ResumeRequest>,
}
