//! The process plumbing on top of iceoryx2: one node per process with the run's prefix,
//! streams (publish-subscribe + wake-up event), in-place sending, and bounded event waits.

use crate::signals;
use core::fmt::Debug;
use core::time::Duration;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use wire::services::{Stream, StreamSpec};
use wire::ZeroValid;

/// The iceoryx2 service flavour used everywhere (inter-process, single-threaded ports).
pub type Svc = ipc::Service;

/// The wake-up listener of a stream, to wait on with [`wait_any`].
pub type StreamListener = Listener<Svc>;

/// A received sample, read in place; released when dropped.
pub type Received<T> = Sample<Svc, T, ()>;

/// Longest single wait: every loop re-checks the termination flag at least this often, so a
/// process ends within 100 ms of SIGINT/SIGTERM.
pub const MAX_WAIT: Duration = Duration::from_millis(50);

/// An error of the IPC layer with a message that names the service.
#[derive(Debug)]
pub struct IpcError(pub String);

impl core::fmt::Display for IpcError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for IpcError {}

fn err(context: impl core::fmt::Display, e: impl Debug) -> IpcError {
    IpcError(format!("{context}: {e:?}"))
}

/// The iceoryx2 configuration of a run: the default with our own prefix, so that parallel
/// runs and tests never see each other's services.
pub fn config_for_prefix(prefix: &str) -> Result<Config, IpcError> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|e| err(format!("iceoryx2 prefix {prefix:?}"), e))?;
    Ok(config)
}

/// Messages sent and received by one process, per stream (index into
/// [`wire::services::ALL_STREAMS`]).
#[derive(Debug, Default)]
pub struct StreamCounters {
    sent: [core::cell::Cell<u64>; STREAM_COUNT],
    received: [core::cell::Cell<u64>; STREAM_COUNT],
}

/// Number of streams.
pub const STREAM_COUNT: usize = wire::services::ALL_STREAMS.len();

impl StreamCounters {
    /// Messages sent per stream.
    pub fn sent(&self) -> [u64; STREAM_COUNT] {
        core::array::from_fn(|i| self.sent[i].get())
    }

    /// Messages received per stream.
    pub fn received(&self) -> [u64; STREAM_COUNT] {
        core::array::from_fn(|i| self.received[i].get())
    }
}

/// One process's iceoryx2 node.
pub struct Ipc {
    node: Node<Svc>,
    counters: std::rc::Rc<StreamCounters>,
}

impl Ipc {
    /// Creates the node (which removes the resources of dead nodes of this prefix first).
    pub fn open(prefix: &str, node_name: &str) -> Result<Self, IpcError> {
        let config = config_for_prefix(prefix)?;
        let name =
            NodeName::new(node_name).map_err(|e| err(format!("node name {node_name:?}"), e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| err(format!("creating iceoryx2 node {node_name:?}"), e))?;
        Ok(Self {
            node,
            counters: std::rc::Rc::default(),
        })
    }

    /// Messages sent and received so far, per stream.
    pub fn counters(&self) -> &StreamCounters {
        &self.counters
    }

    /// The node.
    pub fn node(&self) -> &Node<Svc> {
        &self.node
    }

    fn pubsub<T: Debug + ZeroCopySend + 'static>(
        &self,
        spec: &StreamSpec,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>, IpcError>
    {
        let name = ServiceName::new(spec.name).map_err(|e| err(spec.name, e))?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .history_size(spec.history.max(spec.window))
            .subscriber_max_buffer_size(spec.buffer.max(spec.window))
            .subscriber_max_borrowed_samples(spec.borrowed)
            .max_subscribers(spec.max_subscribers)
            .max_publishers(spec.max_publishers)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| {
                err(
                    format!(
                        "opening service {} for {} (a process of another build, or QoS differs)",
                        spec.name,
                        core::any::type_name::<T>()
                    ),
                    e,
                )
            })
    }

    fn event(
        &self,
        spec: &StreamSpec,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>, IpcError> {
        let name = ServiceName::new(spec.name).map_err(|e| err(spec.name, e))?;
        self.node
            .service_builder(&name)
            .event()
            .max_notifiers(spec.max_publishers + 2)
            .max_listeners(spec.max_subscribers + 2)
            .open_or_create()
            .map_err(|e| err(format!("opening event service {}", spec.name), e))
    }

    fn plain_event(
        &self,
        name: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>, IpcError> {
        let service = ServiceName::new(name).map_err(|e| err(name, e))?;
        self.node
            .service_builder(&service)
            .event()
            .max_notifiers(8)
            .max_listeners(2)
            .open_or_create()
            .map_err(|e| err(format!("opening event service {name}"), e))
    }

    /// The notifier of a plain event service (a request without payload).
    pub fn request_notifier(&self, name: &str) -> Result<Notifier<Svc>, IpcError> {
        self.plain_event(name)?
            .notifier_builder()
            .create()
            .map_err(|e| err(format!("notifier of {name}"), e))
    }

    /// The listener of a plain event service.
    pub fn request_listener(&self, name: &str) -> Result<Listener<Svc>, IpcError> {
        self.plain_event(name)?
            .listener_builder()
            .create()
            .map_err(|e| err(format!("listener of {name}"), e))
    }

    /// Creates the publishing end of a stream.
    pub fn outbox<T: Debug + ZeroCopySend + ZeroValid + 'static>(
        &self,
        stream: &Stream<T>,
    ) -> Result<Outbox<T>, IpcError> {
        let spec = &stream.spec;
        let publisher = self
            .pubsub::<T>(spec)?
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| err(format!("publisher of {}", spec.name), e))?;
        let notifier = self
            .event(spec)?
            .notifier_builder()
            .create()
            .map_err(|e| err(format!("notifier of {}", spec.name), e))?;
        Ok(Outbox {
            publisher,
            notifier,
            sent: core::cell::Cell::new(0),
            name: spec.name,
            index: spec.index,
            counters: self.counters.clone(),
        })
    }

    /// Creates the receiving end of a stream.
    pub fn inbox<T: Debug + ZeroCopySend + 'static>(
        &self,
        stream: &Stream<T>,
    ) -> Result<Inbox<T>, IpcError> {
        self.inbox_sized(stream, stream.spec.buffer, stream.spec.history)
    }

    /// Creates a receiving end that queues the stream's window of recent samples
    /// ([`StreamSpec::window`]) and gets as many on connecting.
    pub fn window_inbox<T: Debug + ZeroCopySend + 'static>(
        &self,
        stream: &Stream<T>,
    ) -> Result<Inbox<T>, IpcError> {
        let window = stream.spec.window;
        if window == 0 {
            return Err(err(
                stream.spec.name,
                "the stream keeps no window of recent samples",
            ));
        }
        self.inbox_sized(stream, window, window)
    }

    fn inbox_sized<T: Debug + ZeroCopySend + 'static>(
        &self,
        stream: &Stream<T>,
        buffer: usize,
        history: usize,
    ) -> Result<Inbox<T>, IpcError> {
        let spec = &stream.spec;
        let subscriber = self
            .pubsub::<T>(spec)?
            .subscriber_builder()
            .buffer_size(buffer)
            .history_request(history)
            .create()
            .map_err(|e| err(format!("subscriber of {}", spec.name), e))?;
        let listener = self
            .event(spec)?
            .listener_builder()
            .create()
            .map_err(|e| err(format!("listener of {}", spec.name), e))?;
        Ok(Inbox {
            subscriber,
            listener,
            received: core::cell::Cell::new(0),
            name: spec.name,
            index: spec.index,
            counters: self.counters.clone(),
        })
    }
}

/// The publishing end of a stream: a publisher and the notifier that wakes its consumers.
pub struct Outbox<T: Debug + ZeroCopySend + 'static> {
    publisher: Publisher<Svc, T, ()>,
    notifier: Notifier<Svc>,
    sent: core::cell::Cell<u64>,
    name: &'static str,
    index: usize,
    counters: std::rc::Rc<StreamCounters>,
}

impl<T: Debug + ZeroCopySend + ZeroValid + 'static> Outbox<T> {
    /// Loans a sample, zeroes it in place, lets `fill` write it, sends it and wakes consumers.
    /// The value is never built on the stack, so multi-megabyte messages are safe.
    pub fn send_with(&self, fill: impl FnOnce(&mut T)) -> Result<(), IpcError> {
        // SAFETY: zeroing writes every byte, and T is ZeroValid, so the reference handed to
        // `fill` points to a valid T.
        unsafe {
            self.send_with_raw(|ptr| {
                core::ptr::write_bytes(ptr, 0, 1);
                fill(&mut *ptr);
            })
        }
    }

    /// Loans a sample and lets `fill` initialise it through a raw pointer, then sends it and
    /// wakes consumers. For payloads where zeroing first would double the memory traffic
    /// (the 8 MB map). Returns what `fill` returned.
    ///
    /// # Safety
    /// `fill` must write every byte of the `T` behind the pointer (fields through raw pointers,
    /// for example `addr_of_mut!`), and must not create a reference to the whole `T` before.
    /// A sample is loaned from the publisher's own pool; it may hold what an earlier `fill`
    /// wrote into it, and then `fill` may leave those bytes as they are.
    pub unsafe fn send_with_raw<R>(&self, fill: impl FnOnce(*mut T) -> R) -> Result<R, IpcError> {
        let mut sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| err(format!("loan on {}", self.name), e))?;
        let filled = fill(sample.payload_mut().as_mut_ptr());
        // SAFETY: the caller initialised every byte.
        let sample = unsafe { sample.assume_init() };
        sample
            .send()
            .map_err(|e| err(format!("send on {}", self.name), e))?;
        self.sent.set(self.sent.get() + 1);
        let c = &self.counters.sent[self.index];
        c.set(c.get() + 1);
        let _ = self.notifier.notify();
        Ok(filled)
    }

    /// Faults in every page of the publisher's pool of samples without writing a byte
    /// ([`crate::prefault`]), so that the first write of each sample costs no page faults (for
    /// the 8 MB map, 2048 a sample); returns the bytes faulted in. It loans a sample to find the
    /// pool and returns it unsent: consumers see nothing.
    pub fn prefault(&self) -> Result<usize, IpcError> {
        let mut sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| err(format!("loan on {}", self.name), e))?;
        let payload = sample.payload_mut().as_mut_ptr().cast::<u8>();
        crate::prefault::populate_mapping_of(payload)
            .map_err(|e| err(format!("prefaulting the samples of {}", self.name), e))
    }

    /// [`Self::prefault`] at a process's start, with one line on stderr (`who` in front) of what
    /// it faulted in, or a warning that each sample will fault its pages in at its first write.
    pub fn prefault_at_start(&self, who: &str) {
        let start = std::time::Instant::now();
        match self.prefault() {
            Ok(bytes) => eprintln!(
                "{who}: {} samples faulted in ({} MB in {:.1} ms)",
                self.name,
                bytes >> 20,
                start.elapsed().as_secs_f64() * 1e3
            ),
            Err(e) => eprintln!(
                "{who}: warning: {e}; each sample of {} faults in at its first write",
                self.name
            ),
        }
    }

    /// Connects subscribers that appeared since the last send and hands them the history.
    /// iceoryx2 does this on every send; a stream that sends rarely (episode starts) must call
    /// it periodically so that a restarted consumer gets the history at once.
    pub fn refresh(&self) {
        use iceoryx2::port::update_connections::UpdateConnections;
        let _ = self.publisher.update_connections();
    }

    /// Samples sent so far.
    pub fn sent(&self) -> u64 {
        self.sent.get()
    }
}

/// The receiving end of a stream: a subscriber and the listener its publisher notifies.
pub struct Inbox<T: Debug + ZeroCopySend + 'static> {
    subscriber: Subscriber<Svc, T, ()>,
    listener: Listener<Svc>,
    received: core::cell::Cell<u64>,
    name: &'static str,
    index: usize,
    counters: std::rc::Rc<StreamCounters>,
}

impl<T: Debug + ZeroCopySend + 'static> Inbox<T> {
    /// Takes the oldest queued sample, if any, without blocking.
    pub fn receive(&self) -> Result<Option<Sample<Svc, T, ()>>, IpcError> {
        let s = self
            .subscriber
            .receive()
            .map_err(|e| err(format!("receive on {}", self.name), e))?;
        if s.is_some() {
            self.received.set(self.received.get() + 1);
            let c = &self.counters.received[self.index];
            c.set(c.get() + 1);
        }
        Ok(s)
    }

    /// Takes every queued sample and returns only the newest. Each older sample is released
    /// before the next is taken, so this works with one borrowed sample per subscriber.
    pub fn receive_newest(&self) -> Result<Option<Sample<Svc, T, ()>>, IpcError> {
        loop {
            let Some(sample) = self.receive()? else {
                return Ok(None);
            };
            let more = self
                .subscriber
                .has_samples()
                .map_err(|e| err(format!("has_samples on {}", self.name), e))?;
            if !more {
                return Ok(Some(sample));
            }
        }
    }

    /// The listener, to attach to a [`WaitSet`].
    pub fn listener(&self) -> &Listener<Svc> {
        &self.listener
    }

    /// Consumes pending wake-ups.
    pub fn drain_events(&self) {
        let _ = self.listener.try_wait(|_| {});
    }

    /// Blocks until the publisher notifies or `timeout` passes (at most [`MAX_WAIT`]).
    pub fn wait(&self, timeout: Duration) {
        let _ = self.listener.timed_wait(|_| {}, timeout.min(MAX_WAIT));
    }

    /// Samples received so far.
    pub fn received(&self) -> u64 {
        self.received.get()
    }
}

/// Creates the wait set a process blocks on (signal handling is ours, see [`signals`]).
pub fn waitset() -> Result<WaitSet, IpcError> {
    WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| err("creating wait set", e))
}

/// What a bounded wait ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// An event arrived or the timeout passed: look at the inboxes.
    Check,
    /// SIGINT/SIGTERM arrived: end the process.
    Terminate,
}

/// Waits on `ws` for at most `timeout` (capped at [`MAX_WAIT`]), then drains the listeners so the
/// wait set does not spin.
pub fn wait_any(ws: &WaitSet, listeners: &[&Listener<Svc>], timeout: Duration) -> Wake {
    if signals::termination_requested() {
        return Wake::Terminate;
    }
    let _ = ws.wait_and_process_once_with_timeout(
        |_| CallbackProgression::Continue,
        timeout.min(MAX_WAIT),
    );
    for l in listeners {
        let _ = l.try_wait(|_| {});
    }
    if signals::termination_requested() {
        Wake::Terminate
    } else {
        Wake::Check
    }
}

/// Removes the resources of every dead node of `prefix`; returns (removed, failed).
pub fn remove_dead_nodes(prefix: &str) -> Result<(u64, u64), IpcError> {
    let config = config_for_prefix(prefix)?;
    let mut removed = 0;
    let mut failed = 0;
    Node::<Svc>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => removed += 1,
                Err(_) => failed += 1,
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| err(format!("listing nodes of prefix {prefix}"), e))?;
    Ok((removed, failed))
}

/// Counts the nodes of `prefix` that are still alive.
pub fn alive_nodes(prefix: &str) -> Result<usize, IpcError> {
    let config = config_for_prefix(prefix)?;
    let mut alive = 0;
    Node::<Svc>::list(&config, |state| {
        if matches!(state, NodeState::Alive(_)) {
            alive += 1;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| err(format!("listing nodes of prefix {prefix}"), e))?;
    Ok(alive)
}

/// Files of `prefix` left in `/dev/shm` and under iceoryx2's root path (for leak checks; never
/// delete them by hand, see [`remove_dead_nodes`]).
pub fn leftover_files(prefix: &str) -> Vec<std::path::PathBuf> {
    let mut found = Vec::new();
    let mut scan = |dir: &std::path::Path, depth: usize| {
        let mut stack = vec![(dir.to_path_buf(), depth)];
        while let Some((d, left)) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&d) else {
                continue;
            };
            for e in entries.flatten() {
                let p = e.path();
                if e.file_name().to_string_lossy().starts_with(prefix) {
                    found.push(p.clone());
                }
                if left > 0 && p.is_dir() {
                    stack.push((p, left - 1));
                }
            }
        }
    };
    scan(std::path::Path::new("/dev/shm"), 0);
    let root = Config::default().global.root_path().as_string().to_string();
    scan(std::path::Path::new(&root), 3);
    found
}

/// Ends a run's iceoryx2 domain: removes the resources of its dead nodes and, when no node of
/// the prefix is alive any more, the domain's persistent node-counter segment (iceoryx2 keeps it
/// on purpose; with one prefix per run it would pile up in `/dev/shm`). Returns
/// (dead nodes removed, removal failures, nodes still alive).
pub fn finish_domain(prefix: &str) -> Result<(u64, u64, usize), IpcError> {
    let (removed, failed) = remove_dead_nodes(prefix)?;
    let alive = alive_nodes(prefix)?;
    if alive == 0 {
        let config = config_for_prefix(prefix)?;
        // SAFETY: no node of this prefix is alive, and the prefix is private to the run, so no
        // process uses the segment.
        unsafe { iceoryx2::testing::remove_global_mgmt_segment::<Svc>(&config) }
            .map_err(|e| err(format!("removing the node counter of prefix {prefix}"), e))?;
        let orphans = remove_orphan_files(prefix);
        return Ok((removed + orphans, failed, alive));
    }
    Ok((removed, failed, alive))
}

/// Removes the files of `prefix` that no node owns any more: a process killed while it was
/// creating its node leaves node details that iceoryx2 does not list (the node has no
/// monitoring token yet, so it is neither alive nor dead). Only call it when no node of the
/// prefix is alive. Returns the files removed.
fn remove_orphan_files(prefix: &str) -> u64 {
    let root =
        std::path::PathBuf::from(Config::default().global.root_path().as_string().to_string())
            .join("nodes");
    let mut removed = 0;
    for path in leftover_files(prefix) {
        let gone = if path.is_dir() {
            std::fs::remove_dir_all(&path).is_ok()
        } else {
            std::fs::remove_file(&path).is_ok()
        };
        if gone {
            removed += 1;
            // A node's folder (under the iceoryx2 root) holds only its own files: remove it
            // once empty.
            if let Some(parent) = path.parent().filter(|p| p.starts_with(&root)) {
                let _ = std::fs::remove_dir(parent);
            }
        }
    }
    removed
}

/// The wait set type of every process.
pub type WaitSet = iceoryx2::prelude::WaitSet<Svc>;

/// Makes every shared-memory file of `prefix` in `/dev/shm` readable and writable by its owner
/// only; returns the files that were open to group or others. iceoryx2 creates its ports' memory
/// that way but the domain's node-counter segment world-writable (so that several users can
/// share a domain); a run's domain is private to its user, so the launcher closes it right
/// after creating its own node, before any stage starts.
pub fn restrict_to_owner(prefix: &str) -> std::io::Result<Vec<std::path::PathBuf>> {
    use std::os::unix::fs::PermissionsExt;
    let mut tightened = Vec::new();
    for path in leftover_files(prefix) {
        if !path.starts_with("/dev/shm") {
            continue;
        }
        let mode = std::fs::metadata(&path)?.permissions().mode();
        if mode & 0o077 != 0 {
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode & 0o700))?;
            tightened.push(path);
        }
    }
    Ok(tightened)
}

/// Ends the iceoryx2 domain of `prefix` ([`finish_domain`]) when dropped, also when a test
/// panics. Declare it before the [`Ipc`] handles of the domain, so that it is dropped after
/// them.
#[derive(Debug)]
pub struct DomainCleanup {
    prefix: String,
}

impl DomainCleanup {
    /// Guards the domain `prefix`.
    pub fn new(prefix: impl Into<String>) -> Self {
        Self {
            prefix: prefix.into(),
        }
    }

    /// The guarded prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }
}

impl Drop for DomainCleanup {
    fn drop(&mut self) {
        let _ = finish_domain(&self.prefix);
    }
}
