//! Opening the stack's topics over iceoryx2 with the options in [`crate::services`].
//!
//! Ports are created up front (`Ipc::writer`/`Ipc::reader`), before any real-time phase: sending on
//! them afterwards never allocates. A [`Writer`] sends a sample and then notifies the paired event
//! service; a [`Reader`] polls, and can sleep on that event with [`Reader::wait`].

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::messages::Header;

type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;
type BlobFactory<H> = PubSubFactory<ipc::Service, [u8], H>;
use crate::services::{self, BlobTopic, MAX_EVENT_PORTS, MAX_NODES, Topic};

/// Why a topic could not be opened. Names the service.
#[derive(Debug)]
pub struct IpcError {
    /// Full service name.
    pub service: String,
    /// What failed, in iceoryx2's words.
    pub reason: String,
}

impl core::fmt::Display for IpcError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "iceoryx2 service '{}': {}", self.service, self.reason)
    }
}

impl std::error::Error for IpcError {}

/// Why a send failed on the real-time path. No heap data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SendError {
    /// No sample could be loaned (all in flight).
    Loan,
    /// The sample could not be delivered.
    Deliver,
    /// A blob longer than its topic's `max_len`.
    TooLong,
}

impl core::fmt::Display for SendError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Loan => f.write_str("no sample could be loaned"),
            Self::Deliver => f.write_str("the sample could not be delivered"),
            Self::TooLong => f.write_str("the blob is longer than its topic allows"),
        }
    }
}

impl std::error::Error for SendError {}

/// A message type with a [`Header`] the writer fills in.
pub trait Stamped {
    /// The header to fill.
    fn header_mut(&mut self) -> &mut Header;
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            fn header_mut(&mut self) -> &mut Header { &mut self.header }
        }
    )*};
}
stamped!(
    crate::RobotState,
    crate::TorqueCommand,
    crate::SimTruth,
    crate::PenTarget,
    crate::PaperCalibration,
    crate::ControllerFeedback,
    crate::CameraTarget,
    crate::ViewpointReport,
    crate::InkDelta,
    crate::CameraReport,
    crate::VideoHeader,
    crate::ImageHeader,
    crate::CanvasHeader,
    crate::ConsolePen,
    crate::CameraKey,
    crate::KeyframeRequest
);

/// The shortest sleep [`Reader::wait`] asks iceoryx2 for (see there).
const MIN_WAIT: Duration = Duration::from_micros(1);

/// CLOCK_MONOTONIC now, ns.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime only writes into the timespec we own; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// One process's connection to one stack instance.
pub struct Ipc {
    node: Node<ipc::Service>,
    prefix: String,
}

impl Ipc {
    /// Creates this process's node for the stack `run_id`. The node is named `<name>@<run_id>`
    /// in iceoryx2's node list (e.g. `sim@20261213-0601-4242`), which is how a supervisor or a test
    /// finds what a dead child of its own run left behind.
    pub fn new(run_id: &str, name: &str) -> Result<Self, IpcError> {
        quiet_logs();
        let prefix = services::prefix(run_id);
        let err = |reason: String| IpcError { service: prefix.clone(), reason };
        let full = node_name(name, run_id);
        let node_name = NodeName::new(&full).map_err(|e| err(format!("node name '{full}': {e:?}")))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            // The processes handle SIGINT/SIGTERM themselves (the supervisor stops them in order).
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| err(format!("node creation failed: {e:?}")))?;
        Ok(Self { node, prefix })
    }

    /// The underlying node.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The full service name of a topic in this stack.
    pub fn service_name<T>(&self, topic: &Topic<T>) -> String {
        format!("{}{}", self.prefix, topic.name)
    }

    /// The event service paired with the publish-subscribe service `name` (`full`, for errors).
    fn event(&self, name: &ServiceName, full: &str) -> Result<EventFactory, IpcError> {
        self.node
            .service_builder(name)
            .event()
            .max_notifiers(MAX_EVENT_PORTS)
            .max_listeners(MAX_EVENT_PORTS)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| IpcError { service: full.to_string(), reason: format!("event open_or_create failed: {e:?}") })
    }

    fn open<T>(&self, topic: &Topic<T>) -> Result<(PubSubFactory<ipc::Service, T, ()>, EventFactory), IpcError>
    where
        T: Debug + ZeroCopySend + Copy + 'static,
    {
        let full = self.service_name(topic);
        let err = |reason: String| IpcError { service: full.clone(), reason };
        let name = ServiceName::new(&full).map_err(|e| err(format!("invalid name: {e:?}")))?;
        let pubsub = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .history_size(topic.history)
            .subscriber_max_buffer_size(topic.buffer)
            .subscriber_max_borrowed_samples(2)
            .enable_safe_overflow(true)
            .max_publishers(topic.max_publishers)
            .max_subscribers(topic.max_subscribers)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| err(format!("publish-subscribe open_or_create failed: {e:?}")))?;
        Ok((pubsub, self.event(&name, &full)?))
    }

    /// Opens a topic for writing.
    pub fn writer<T>(&self, topic: &Topic<T>) -> Result<Writer<T>, IpcError>
    where
        T: Debug + ZeroCopySend + Copy + Stamped + 'static,
    {
        let (pubsub, event) = self.open(topic)?;
        let full = self.service_name(topic);
        let publisher = pubsub
            .publisher_builder()
            .max_loaned_samples(2)
            .create()
            .map_err(|e| IpcError { service: full.clone(), reason: format!("publisher: {e:?}") })?;
        let notifier = notifier(&event, &full)?;
        Ok(Writer { publisher, notifier, pubsub, seq: 0 })
    }

    /// Opens a topic for reading.
    pub fn reader<T>(&self, topic: &Topic<T>) -> Result<Reader<T>, IpcError>
    where
        T: Debug + ZeroCopySend + Copy + 'static,
    {
        let (pubsub, event) = self.open(topic)?;
        let full = self.service_name(topic);
        let subscriber = pubsub
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError { service: full.clone(), reason: format!("subscriber: {e:?}") })?;
        let listener = listener(&event, &full)?;
        Ok(Reader { subscriber, listener, pubsub })
    }

    fn open_blob<H>(&self, topic: &BlobTopic<H>) -> Result<(BlobFactory<H>, EventFactory), IpcError>
    where
        H: Debug + ZeroCopySend + Copy + Default + 'static,
    {
        let full = format!("{}{}", self.prefix, topic.name);
        let err = |reason: String| IpcError { service: full.clone(), reason };
        let name = ServiceName::new(&full).map_err(|e| err(format!("invalid name: {e:?}")))?;
        let pubsub = self
            .node
            .service_builder(&name)
            .publish_subscribe::<[u8]>()
            .user_header::<H>()
            .history_size(topic.history)
            .subscriber_max_buffer_size(topic.buffer)
            .subscriber_max_borrowed_samples(1)
            .enable_safe_overflow(true)
            .max_publishers(1)
            .max_subscribers(topic.max_subscribers)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| err(format!("publish-subscribe open_or_create failed: {e:?}")))?;
        Ok((pubsub, self.event(&name, &full)?))
    }

    /// Opens a blob topic for writing blobs of at most `max_len` bytes (its shared memory is
    /// sized for that: `max_len` times the samples in flight).
    pub fn blob_writer<H>(&self, topic: &BlobTopic<H>, max_len: usize) -> Result<BlobWriter<H>, IpcError>
    where
        H: Debug + ZeroCopySend + Copy + Default + Stamped + 'static,
    {
        let (pubsub, event) = self.open_blob(topic)?;
        let full = format!("{}{}", self.prefix, topic.name);
        let publisher = pubsub
            .publisher_builder()
            .initial_max_slice_len(max_len)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| IpcError { service: full.clone(), reason: format!("publisher: {e:?}") })?;
        let notifier = notifier(&event, &full)?;
        Ok(BlobWriter { publisher, notifier, pubsub, max_len, seq: 0 })
    }

    /// Opens a blob topic for reading.
    pub fn blob_reader<H>(&self, topic: &BlobTopic<H>) -> Result<BlobReader<H>, IpcError>
    where
        H: Debug + ZeroCopySend + Copy + Default + 'static,
    {
        let (pubsub, event) = self.open_blob(topic)?;
        let full = format!("{}{}", self.prefix, topic.name);
        let subscriber = pubsub
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError { service: full.clone(), reason: format!("subscriber: {e:?}") })?;
        let listener = listener(&event, &full)?;
        Ok(BlobReader { subscriber, listener, pubsub })
    }
}

/// The notifier of a topic's event service (`full`: the topic's name, for errors).
fn notifier(event: &EventFactory, full: &str) -> Result<Notifier<ipc::Service>, IpcError> {
    event
        .notifier_builder()
        .create()
        .map_err(|e| IpcError { service: full.to_string(), reason: format!("notifier: {e:?}") })
}

/// The listener of a topic's event service.
fn listener(event: &EventFactory, full: &str) -> Result<Listener<ipc::Service>, IpcError> {
    event
        .listener_builder()
        .create()
        .map_err(|e| IpcError { service: full.to_string(), reason: format!("listener: {e:?}") })
}

/// Fills a message header as it is sent: the writer's next sequence number, CLOCK_MONOTONIC.
fn stamp(h: &mut Header, seq: &mut u64) {
    h.seq = *seq;
    h.stamp_ns = monotonic_ns();
    *seq += 1;
}

/// Sleeps on `listener` until a writer notifies or `timeout` passes; consumes the pending
/// notifications.
fn wait(listener: &Listener<ipc::Service>, timeout: Duration) {
    // iceoryx2 0.10 waits on a unix datagram socket whose SO_RCVTIMEO is the timeout cut to whole
    // microseconds, and a zero timeval means no timeout at all: a wait of under 1 us (the
    // remainder of a longer one) would sleep until the next notification, however late it comes,
    // or forever once the writer is gone. Never ask for less than 1 us.
    let _ = listener.timed_wait(|_| {}, timeout.max(MIN_WAIT));
}

/// The writing end of a blob topic.
pub struct BlobWriter<H: Debug + ZeroCopySend + Copy + Default + 'static> {
    publisher: Publisher<ipc::Service, [u8], H>,
    notifier: Notifier<ipc::Service>,
    pubsub: PubSubFactory<ipc::Service, [u8], H>,
    max_len: usize,
    seq: u64,
}

impl<H: Debug + ZeroCopySend + Copy + Default + Stamped + 'static> BlobWriter<H> {
    /// The longest blob it sends.
    pub fn max_len(&self) -> usize {
        self.max_len
    }

    /// Subscribers currently connected to the topic (from the service's dynamic config): a
    /// writer of a large blob nobody reads can skip it.
    pub fn subscriber_count(&self) -> usize {
        self.pubsub.dynamic_config().number_of_subscribers()
    }

    /// Sends `header` (stamped) and a blob of `len` bytes that `fill` writes straight into the
    /// shared memory (zero-copy: a frame is rendered or copied once, into the sample; the sample
    /// is zeroed first).
    pub fn send_with(&mut self, header: H, len: usize, fill: impl FnOnce(&mut [u8])) -> Result<(), SendError> {
        self.publish(header, len, |sample| {
            let mut sample = sample.write_from_fn(|_| 0u8);
            fill(sample.payload_mut());
            sample
        })
    }

    /// Sends `header` and a copy of `bytes`, in one pass over them (the sample is not zeroed
    /// first, as for [`BlobWriter::send_with`]; a 720p camera frame is 2.7 MB).
    pub fn send(&mut self, header: H, bytes: &[u8]) -> Result<(), SendError> {
        self.publish(header, bytes.len(), |sample| sample.write_from_slice(bytes))
    }

    fn publish(
        &mut self,
        mut header: H,
        len: usize,
        write: impl FnOnce(
            iceoryx2::sample_mut_uninit::SampleMutUninit<ipc::Service, [core::mem::MaybeUninit<u8>], H>,
        ) -> iceoryx2::sample_mut::SampleMut<ipc::Service, [u8], H>,
    ) -> Result<(), SendError> {
        if len > self.max_len {
            return Err(SendError::TooLong);
        }
        stamp(header.header_mut(), &mut self.seq);
        let mut sample = self.publisher.loan_slice_uninit(len).map_err(|_| SendError::Loan)?;
        *sample.user_header_mut() = header;
        write(sample).send().map_err(|_| SendError::Deliver)?;
        self.notifier.notify().map_err(|_| SendError::Deliver)?;
        Ok(())
    }
}

/// The reading end of a blob topic.
pub struct BlobReader<H: Debug + ZeroCopySend + Copy + Default + 'static> {
    subscriber: Subscriber<ipc::Service, [u8], H>,
    listener: Listener<ipc::Service>,
    pubsub: BlobFactory<H>,
}

impl<H: Debug + ZeroCopySend + Copy + Default + 'static> BlobReader<H> {
    /// Hands the next buffered blob, oldest first, and its header to `f` (the bytes stay in shared
    /// memory meanwhile), without waiting.
    pub fn try_next<R>(&mut self, f: impl FnOnce(&H, &[u8]) -> R) -> Option<R> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Some(f(sample.user_header(), sample.payload())),
            _ => None,
        }
    }

    /// Sleeps until a writer notifies or `timeout` passes (see [`Reader::wait`]).
    pub fn wait(&mut self, timeout: Duration) {
        wait(&self.listener, timeout);
    }

    /// Publishers currently connected to the topic.
    pub fn publisher_count(&self) -> usize {
        self.pubsub.dynamic_config().number_of_publishers()
    }
}

/// The writing end of a topic.
pub struct Writer<T: Debug + ZeroCopySend + Copy + 'static> {
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    pubsub: PubSubFactory<ipc::Service, T, ()>,
    seq: u64,
}

impl<T: Debug + ZeroCopySend + Copy + Stamped + 'static> Writer<T> {
    /// Stamps the header (sequence number, CLOCK_MONOTONIC), sends and wakes sleeping readers.
    /// Once the set of subscribers is stable it allocates one small block per call, inside
    /// iceoryx2 0.10's `loan_uninit` (the sample's shared state; `tests/tests/ipc_no_alloc.rs`).
    pub fn send(&mut self, mut value: T) -> Result<(), SendError> {
        stamp(value.header_mut(), &mut self.seq);
        let sample = self.publisher.loan_uninit().map_err(|_| SendError::Loan)?;
        sample.write_payload(value).send().map_err(|_| SendError::Deliver)?;
        self.notifier.notify().map_err(|_| SendError::Deliver)?;
        Ok(())
    }

    /// Connects subscribers that arrived since the last send and hands them the history (a send
    /// does this implicitly). For a writer that waits before it sends again, such as the
    /// simulator holding tick 0 until a controller answers it.
    pub fn update_connections(&self) {
        let _ = self.publisher.update_connections();
    }

    /// Subscribers currently connected to the topic (from the service's dynamic config).
    pub fn subscriber_count(&self) -> usize {
        self.pubsub.dynamic_config().number_of_subscribers()
    }
}

/// The reading end of a topic.
pub struct Reader<T: Debug + ZeroCopySend + Copy + 'static> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
    pubsub: PubSubFactory<ipc::Service, T, ()>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Reader<T> {
    /// The next buffered message, oldest first, without waiting. A transport error reads as empty.
    pub fn try_next(&mut self) -> Option<T> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Some(*sample.payload()),
            _ => None,
        }
    }

    /// Drains the buffer and returns the newest message, if any arrived.
    pub fn latest(&mut self) -> Option<T> {
        let mut last = None;
        while let Some(v) = self.try_next() {
            last = Some(v);
        }
        last
    }

    /// Sleeps until a writer notifies or `timeout` passes; consumes the pending notifications.
    /// Messages themselves are taken with [`Self::try_next`].
    pub fn wait(&mut self, timeout: Duration) {
        wait(&self.listener, timeout);
    }

    /// Returns the first message (draining older ones) for which `accept` holds, waiting at most
    /// `timeout`. Messages `accept` rejects are dropped. Spins for `spin` first (cheap when the
    /// writer answers within microseconds), then sleeps on the event.
    pub fn wait_for(&mut self, timeout: Duration, spin: Duration, accept: impl FnMut(&T) -> bool) -> Option<T> {
        self.wait_for_unless(timeout, spin, accept, || false)
    }

    /// [`Self::wait_for`] that also gives up as soon as `cancel()` holds (checked at least every
    /// 10 ms), e.g. when a shutdown was requested.
    pub fn wait_for_unless(
        &mut self,
        timeout: Duration,
        spin: Duration,
        mut accept: impl FnMut(&T) -> bool,
        cancel: impl Fn() -> bool,
    ) -> Option<T> {
        let start = std::time::Instant::now();
        loop {
            while let Some(v) = self.try_next() {
                if accept(&v) {
                    return Some(v);
                }
            }
            let elapsed = start.elapsed();
            if elapsed >= timeout || cancel() {
                return None;
            }
            if elapsed < spin {
                std::hint::spin_loop();
                std::thread::yield_now();
            } else {
                self.wait((timeout - elapsed).min(Duration::from_millis(10)));
            }
        }
    }

    /// Publishers currently connected to the topic.
    pub fn publisher_count(&self) -> usize {
        self.pubsub.dynamic_config().number_of_publishers()
    }
}

/// iceoryx2 warns about its missing (optional) config file on first use; keep its log to errors
/// unless `IOX2_LOG_LEVEL` says otherwise.
fn quiet_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Removes what dead processes (e.g. a SIGKILLed child) left registered with iceoryx2, so their
/// services can be opened again. Returns (cleaned, failed).
pub fn cleanup_dead_nodes() -> (usize, usize) {
    quiet_logs();
    let mut cleaned = 0;
    let mut failed = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            match view.blocking_remove_stale_resources(Duration::from_millis(500)) {
                Ok(()) => cleaned += 1,
                Err(_) => failed += 1,
            }
        }
        CallbackProgression::Continue
    });
    (cleaned, failed)
}

/// The iceoryx2 node name of process `name` in stack `run_id`.
pub fn node_name(name: &str, run_id: &str) -> String {
    format!("{name}@{run_id}")
}

/// Nodes of stack `run_id` in iceoryx2's node list: (alive, dead). A dead one is what a killed
/// process left behind until [`cleanup_dead_nodes`] removes it.
pub fn nodes_of_run(run_id: &str) -> (usize, usize) {
    quiet_logs();
    let suffix = format!("@{run_id}");
    let (mut alive, mut dead) = (0, 0);
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        let named =
            |d: &Option<iceoryx2::node::NodeDetails>| d.as_ref().is_some_and(|d| d.name().as_str().ends_with(&suffix));
        match state {
            NodeState::Alive(v) if named(v.details()) => alive += 1,
            NodeState::Dead(v) if named(v.details()) => dead += 1,
            _ => {}
        }
        CallbackProgression::Continue
    });
    (alive, dead)
}
