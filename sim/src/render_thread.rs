//! Real time: depth frames rendered on a thread of their own, so that the robot loop keeps its
//! cycle (a 15 ms render inside a 1 kHz loop would be 15 cycles late in a row). A frame is
//! requested with its capture time and camera pose, rendered there, and published by the loop
//! when it is done, stamped with its capture time, as a real camera's frame arrives after its
//! exposure.

use crate::depth_renderer::DepthRenderer;
use crate::scene::SceneObject;
use crossbeam_channel::{bounded, Receiver, Sender, TryRecvError};
use nalgebra::Isometry3;
use std::thread::JoinHandle;
use std::time::Instant;

/// A frame to render.
#[derive(Debug, Clone)]
pub struct FrameRequest {
    /// Episode.
    pub episode: u32,
    /// Capture time, world ns.
    pub t_ns: u64,
    /// Where the camera really was at its exposure (camera to world).
    pub camera: Isometry3<f64>,
    /// Where the grasp physics has moved the objects, once it runs.
    pub moved: Option<Vec<Isometry3<f64>>>,
}

/// A rendered frame.
#[derive(Debug)]
pub struct RenderedFrame {
    /// What was asked for.
    pub request: FrameRequest,
    /// Depth, row-major, metres.
    pub depth: Vec<f32>,
    /// Wall time the render took, ns.
    pub render_ns: u64,
}

enum Job {
    Episode(Box<DepthRenderer>, Vec<SceneObject>),
    Frame(FrameRequest, Vec<f32>),
}

/// The render thread and its queues (one frame in flight at a time).
pub struct RenderThread {
    jobs: Option<Sender<Job>>,
    done: Receiver<RenderedFrame>,
    spare: Vec<Vec<f32>>,
    in_flight: bool,
    handle: Option<JoinHandle<()>>,
}

impl RenderThread {
    /// Starts the thread.
    pub fn spawn() -> std::io::Result<Self> {
        let (jobs, job_rx) = bounded::<Job>(2);
        let (done_tx, done) = bounded::<RenderedFrame>(2);
        let handle = std::thread::Builder::new()
            .name("sim-render".into())
            .spawn(move || {
                let mut episode: Option<(Box<DepthRenderer>, Vec<SceneObject>)> = None;
                for job in job_rx {
                    match job {
                        Job::Episode(renderer, objects) => episode = Some((renderer, objects)),
                        Job::Frame(request, mut depth) => {
                            let start = Instant::now();
                            if let Some((renderer, objects)) = episode.as_mut() {
                                let cam = renderer.camera();
                                depth.resize(cam.width * cam.height, 0.0);
                                renderer.render(
                                    objects,
                                    request.moved.as_deref(),
                                    &request.camera,
                                    &mut depth,
                                );
                            }
                            let render_ns = start.elapsed().as_nanos() as u64;
                            if done_tx
                                .send(RenderedFrame {
                                    request,
                                    depth,
                                    render_ns,
                                })
                                .is_err()
                            {
                                return;
                            }
                        }
                    }
                }
            })?;
        Ok(Self {
            jobs: Some(jobs),
            done,
            spare: Vec::new(),
            in_flight: false,
            handle: Some(handle),
        })
    }

    fn send(&self, job: Job) {
        if let Some(jobs) = &self.jobs {
            // The thread only ends when the jobs channel closes, in Drop.
            let _ = jobs.send(job);
        }
    }

    /// A new episode's renderer and objects.
    pub fn start_episode(&mut self, renderer: DepthRenderer, objects: Vec<SceneObject>) {
        self.send(Job::Episode(Box::new(renderer), objects));
    }

    /// Asks for a frame; false (nothing asked) while the previous one is still rendering.
    pub fn request(&mut self, request: FrameRequest) -> bool {
        if self.in_flight {
            return false;
        }
        let buffer = self.spare.pop().unwrap_or_default();
        self.in_flight = true;
        self.send(Job::Frame(request, buffer));
        true
    }

    /// The frame rendered since the last call, if one is done.
    pub fn try_finished(&mut self) -> Option<RenderedFrame> {
        match self.done.try_recv() {
            Ok(frame) => {
                self.in_flight = false;
                Some(frame)
            }
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => None,
        }
    }

    /// Gives a frame's buffer back for the next request.
    pub fn recycle(&mut self, depth: Vec<f32>) {
        self.spare.push(depth);
    }
}

impl Drop for RenderThread {
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}
