//! Lockstep: what the sim keeps so that a restarted integrator resumes bit for bit.
//!
//! At every release of a policy frame the sim takes the integrator's map of that frame from
//! the map stream and holds it (read in place: iceoryx2 keeps a sample valid after its
//! publisher died); the frames sent after it stay in a [`FrameLog`]. When a restarted
//! integrator asks, the sim sends it the held map on `MAP_RESTORE` and the logged frames again,
//! unchanged, on the frame stream (see `integrator::resume`).

use crate::lockstep::{FrameLog, LoggedFrame};
use crate::render::Camera;
use runtime::clock::monotonic_ns;
use runtime::ipc::{Inbox, IpcError, Outbox, Received};
use wire::{DepthFrame, MapSnapshot};

/// The held map and the frames after it.
pub struct RestoreSource {
    held: Option<Received<MapSnapshot>>,
    log: FrameLog,
    /// The requests answered in this episode (each integrator process asks until answered).
    answered: Vec<u64>,
}

impl RestoreSource {
    /// Nothing held yet.
    pub fn new() -> Self {
        Self {
            held: None,
            log: FrameLog::new(),
            answered: Vec::new(),
        }
    }

    /// The frame log, to record each frame sent.
    pub fn log(&mut self) -> &mut FrameLog {
        &mut self.log
    }

    /// The surface error of the held map against `objects` (see [`crate::surface_error`]),
    /// `None` if no map is held.
    pub fn held_surface_error(
        &self,
        objects: &[crate::scene::SceneObject],
    ) -> Option<wire::SurfaceError> {
        let map = self.held.as_deref()?;
        Some(crate::surface_error::surface_error(map, objects))
    }

    /// Frames up to this one are in the held map (0: none held).
    pub fn held_frame(&self) -> u64 {
        self.held.as_ref().map_or(0, |m| m.frame_seq)
    }

    /// A policy frame was released: hold the newest map of this episode and drop the frames it
    /// contains from the log. (The held sample is released first: one borrowed sample per
    /// subscriber.)
    pub fn on_release(&mut self, maps: &Inbox<MapSnapshot>, episode: u32) -> Result<(), IpcError> {
        self.held = None;
        if let Some(map) = maps.receive_newest()? {
            if map.header.episode == episode {
                self.held = Some(map);
            }
        }
        self.log.forget_through(self.held_frame());
        Ok(())
    }

    /// Answers the request `nonce` of a restarted integrator, once per episode: sends the held
    /// map (or "from the reset" if none is held) and every logged frame after it. Returns
    /// false for a request answered before (an integrator repeats its request until answered).
    pub fn answer(
        &mut self,
        nonce: u64,
        restores: &Outbox<MapSnapshot>,
        frames: &Outbox<DepthFrame>,
        episode: u32,
        camera: &Camera,
    ) -> Result<bool, Box<dyn std::error::Error>> {
        if self.answered.contains(&nonce) {
            return Ok(false);
        }
        match self.held.as_deref() {
            // SAFETY: copying the whole held map writes every byte of the sample.
            Some(map) => unsafe {
                restores.send_with_raw(|m| {
                    core::ptr::copy_nonoverlapping(map as *const MapSnapshot, m, 1);
                    core::ptr::addr_of_mut!((*m).header.sent_mono_ns).write(monotonic_ns());
                })?
            },
            None => restores.send_with(|m| {
                m.header.episode = episode;
                m.frame_seq = 0;
                m.header.sent_mono_ns = monotonic_ns();
            })?,
        }
        for frame in self.log.after(self.held_frame()) {
            match frame {
                LoggedFrame::Rendered { seq, t_ns, depth } => frames.send_with(|f| {
                    crate::publish::describe_frame(f, episode, *seq, *t_ns, camera);
                    f.depth[..depth.len()].copy_from_slice(depth);
                    f.header.sent_mono_ns = monotonic_ns();
                })?,
                LoggedFrame::Malformed { seq, t_ns, index } => {
                    crate::publish::send_bad_frame(frames, episode, *seq, *t_ns, camera, *index)?
                }
            }
        }
        self.answered.push(nonce);
        Ok(true)
    }
}

impl Default for RestoreSource {
    fn default() -> Self {
        Self::new()
    }
}
