//! Every topic of the stack: its payload type, its name below the stack's prefix, and its options.
//!
//! A stack instance (one run) owns the prefix `avatar/<run_id>/`, so parallel tests and two stacks on
//! one machine never share a service. Each publish-subscribe service has an event service of the same
//! name, notified after every send, so that a reader can sleep instead of polling.

use core::marker::PhantomData;

use crate::messages::{
    CameraKey, CameraReport, CameraTarget, CanvasHeader, ConsolePen, ControllerFeedback, ImageHeader, InkDelta,
    KeyframeRequest, PaperCalibration, PenTarget, RobotState, SimTruth, TorqueCommand, VideoHeader, ViewpointReport,
};

/// A topic: name, payload type and the options it is created with.
#[derive(Debug)]
pub struct Topic<T> {
    /// Name below the stack prefix.
    pub name: &'static str,
    /// Samples a late-joining subscriber receives on connection.
    pub history: usize,
    /// Samples a subscriber buffers before the oldest is overwritten (safe overflow is on: a slow
    /// reader loses old data, never blocks the writer).
    pub buffer: usize,
    /// Publishers allowed at once.
    pub max_publishers: usize,
    /// Subscribers allowed at once.
    pub max_subscribers: usize,
    _payload: PhantomData<fn() -> T>,
}

impl<T> Topic<T> {
    const fn new(
        name: &'static str,
        history: usize,
        buffer: usize,
        max_publishers: usize,
        max_subscribers: usize,
    ) -> Self {
        Self { name, history, buffer, max_publishers, max_subscribers, _payload: PhantomData }
    }
}

// Buffers of the per-tick topics hold 4096 ticks (about 0.2 s of a release build in lockstep), so
// that the recorder, which polls on a shared core, loses nothing while the machine is busy.

/// Robot side -> everyone: both arms' state, once per 1 ms tick.
pub const ROBOT_STATE: Topic<RobotState> = Topic::new("robot/state", 1, 4096, 1, 8);
/// Controller -> robot side: the torque command answering a tick. One controller at a time.
pub const TORQUE_COMMAND: Topic<TorqueCommand> = Topic::new("robot/command", 0, 16, 1, 4);
/// Simulator -> tests and recorder: contact ground truth, once per tick.
pub const SIM_TRUTH: Topic<SimTruth> = Topic::new("sim/truth", 1, 4096, 1, 8);

/// tablet-io -> rt-control: the desired pen pose and force, 200 Hz.
pub const PEN_TARGET: Topic<PenTarget> = Topic::new("tablet/pen_target", 1, 1024, 1, 8);
/// rt-control -> planner, tablet-io, recorder: feedback each tick (consumers take the latest).
pub const CONTROLLER_FEEDBACK: Topic<ControllerFeedback> = Topic::new("control/feedback", 1, 4096, 1, 8);
/// rt-control -> tablet-io: the calibrated paper, once per calibration (history keeps it for late
/// joiners).
pub const PAPER_CALIBRATION: Topic<PaperCalibration> = Topic::new("control/paper_calibration", 1, 4, 1, 8);
/// planner -> rt-control: the camera arm's joint target, 30 Hz.
pub const CAMERA_TARGET: Topic<CameraTarget> = Topic::new("planner/camera_target", 1, 8, 1, 8);
/// planner -> recorder: the viewpoint quality and the planner's counters, every camera frame.
pub const VIEWPOINT: Topic<ViewpointReport> = Topic::new("planner/viewpoint", 1, 256, 1, 8);

/// Simulator -> camera: the ink since the last camera frame, at every frame tick (the buffer holds
/// the lockstep lead of the camera several times over).
pub const INK: Topic<InkDelta> = Topic::new("sim/ink", 4, 256, 1, 4);
/// camera -> recorder, rt-control (lockstep pacing): one report per rendered frame.
pub const CAMERA_REPORT: Topic<CameraReport> = Topic::new("camera/report", 1, 256, 1, 8);

/// console -> tablet-io, recorder: the operator's pen samples from the web page, as they come (up to
/// the pen's rate, coalesced events included; the buffer holds a second of a 240 Hz pen).
pub const CONSOLE_PEN: Topic<ConsolePen> = Topic::new("console/pen", 0, 256, 1, 4);
/// console -> planner, recorder: camera keys pressed on the page (condition `te`).
pub const CAMERA_KEYS: Topic<CameraKey> = Topic::new("console/camera_keys", 0, 64, 1, 4);
/// console -> camera: a viewer lost video (RTCP PLI or FIR); the next access unit is an IDR.
pub const KEYFRAME_REQUEST: Topic<KeyframeRequest> = Topic::new("console/keyframe_request", 0, 4, 1, 2);

/// A topic of byte blobs with a fixed header (an encoded video frame, an image). One publisher;
/// its shared memory is sized by the writer's `max_len` times the samples in flight
/// (`max_subscribers * buffer + history + 1`), so these stay small.
#[derive(Debug)]
pub struct BlobTopic<H> {
    /// Name below the stack prefix.
    pub name: &'static str,
    /// Samples a late-joining subscriber receives on connection.
    pub history: usize,
    /// Samples a subscriber buffers before the oldest is overwritten.
    pub buffer: usize,
    /// Subscribers allowed at once.
    pub max_subscribers: usize,
    _header: PhantomData<fn() -> H>,
}

impl<H> BlobTopic<H> {
    const fn new(name: &'static str, history: usize, buffer: usize, max_subscribers: usize) -> Self {
        Self { name, history, buffer, max_subscribers, _header: PhantomData }
    }
}

/// camera -> recorder, console: each frame's H.264 access unit (Annex B).
pub const VIDEO: BlobTopic<VideoHeader> = BlobTopic::new("camera/video", 0, 32, 2);
/// Longest access unit `camera/video` carries, bytes (an IDR at 1080p is well below).
pub const VIDEO_MAX_BYTES: usize = 1 << 18;
/// Simulator -> camera: the whole canvas about once a second (the newest is kept for a camera
/// that starts late).
pub const CANVAS: BlobTopic<CanvasHeader> = BlobTopic::new("sim/canvas", 1, 1, 2);
/// Simulator ticks between two `sim/canvas` snapshots (at a camera frame tick).
pub const CANVAS_EVERY_TICKS: u64 = 990;
/// camera -> console: each rendered frame, RGB8 (only the newest matters).
pub const IMAGE: BlobTopic<ImageHeader> = BlobTopic::new("camera/image", 1, 1, 2);

/// Upper bound on processes of one stack that open the same service (sim, rt-control, planner,
/// tablet-io, supervisor/recorder, tests).
pub const MAX_NODES: usize = 16;
/// Notifiers/listeners per event service.
pub const MAX_EVENT_PORTS: usize = 16;

/// The service-name prefix of one stack instance.
pub fn prefix(run_id: &str) -> String {
    format!("avatar/{run_id}/")
}

/// The environment variable through which the supervisor hands a child its run id.
pub const RUN_ID_ENV: &str = "AVATAR_RUN_ID";
