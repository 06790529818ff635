//! The soak's view of the run's streams: when each stage's output flows again after a kill.

use runtime::ipc::{Inbox, Ipc, IpcError};
use wire::services::{GRASP_PLAN, MAP_SNAPSHOT, TWIST_CMD, VIEW_PLAN};
use wire::{GraspPlan, MapSnapshot, TwistCmd, ViewPlan};

/// Subscriptions to the output stream of each pipeline stage.
pub struct Watch {
    maps: Inbox<MapSnapshot>,
    views: Inbox<ViewPlan>,
    grasps: Inbox<GraspPlan>,
    twists: Inbox<TwistCmd>,
    // Dropped last: the ports above belong to this node.
    _ipc: Ipc,
}

/// Send times (monotonic ns) of the messages one drain found, by stage name.
pub type Sent = Vec<(&'static str, u64)>;

impl Watch {
    /// Subscribes to the run with iceoryx2 prefix `prefix`.
    pub fn open(prefix: &str) -> Result<Self, IpcError> {
        let ipc = Ipc::open(prefix, "soak")?;
        Ok(Self {
            maps: ipc.inbox(&MAP_SNAPSHOT)?,
            views: ipc.inbox(&VIEW_PLAN)?,
            grasps: ipc.inbox(&GRASP_PLAN)?,
            twists: ipc.inbox(&TWIST_CMD)?,
            _ipc: ipc,
        })
    }

    /// Takes every queued message and returns who sent one when, oldest first per stream.
    pub fn drain(&self) -> Result<Sent, IpcError> {
        let mut sent = Vec::new();
        while let Some(m) = self.maps.receive()? {
            sent.push(("integrator", m.header.sent_mono_ns));
        }
        while let Some(m) = self.views.receive()? {
            sent.push(("planner", m.header.sent_mono_ns));
        }
        while let Some(m) = self.grasps.receive()? {
            sent.push(("grasper", m.header.sent_mono_ns));
        }
        while let Some(m) = self.twists.receive()? {
            sent.push(("controller", m.header.sent_mono_ns));
        }
        Ok(sent)
    }
}
