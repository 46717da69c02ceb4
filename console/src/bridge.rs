//! The console's shared-memory side, a task of `avatar_core::runtime` on the main thread: what the
//! pages send goes out on `console/pen`, `console/camera_keys` and `console/keyframe_request`; the
//! camera's access units, rt-control's feedback, the arms' wrench, the pen targets and the
//! viewpoint reports come in and go to the pages (the video as it arrives, the rest as one state
//! message [`crate::STATE`] times a second).
//!
//! The web side (tokio threads, `crate::web`) and this task talk through channels only: a std
//! channel in (the task waits on it up to a millisecond, so a pen sample is published within about
//! that of its arrival) and tokio broadcast channels out (a slow page loses old messages, never
//! holds this task up).

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use avatar_core::alloc_count::CycleAllocations;
use avatar_core::config::{Config, Mode};
use avatar_core::histogram::Histogram;
use avatar_core::runtime::{Cycle, Ended, Flow, Task};
use bytes::Bytes;
use serde_json::{Value, json};
use shm_types::ipc::{BlobReader, Ipc, Reader, Writer};
use shm_types::services::{
    CAMERA_KEYS, CAMERA_REPORT, CONSOLE_PEN, CONTROLLER_FEEDBACK, KEYFRAME_REQUEST, PEN_TARGET, ROBOT_STATE, VIDEO,
    VIEWPOINT,
};
use shm_types::{
    CameraKey, CameraReport, ConsolePen, ControllerFeedback, DRAWING_ARM, KeyframeRequest, PenTarget, Phase,
    RobotState, TabletSample, VideoHeader, ViewpointReport,
};
use tokio::sync::broadcast;

use crate::protocol::{Clocks, Percentiles, StateMessage};
use crate::summary::{ConsoleSummary, Latency};
use crate::{Shared, ToPages, ToRobot, VideoFrame};

/// Once the robot side has published, this long without a state and no publisher left means it
/// is gone.
const ROBOT_SILENT: Duration = Duration::from_secs(5);
/// The page's plots get every this many ticks of feedback and wrench (100 Hz at 1 kHz: a point
/// every 6 px of a 10 s plot 600 px wide, and half the drawing the page does each frame).
const PLOT_EVERY_TICKS: u64 = 10;
/// Published page samples remembered to match the pen targets made from them.
const PEN_RING: usize = 512;
/// `PenTarget::source` of the page's samples (tablet-io's `SourceKind::Console`).
const PAGE_SOURCE: u32 = 3;

/// A published page sample's times, CLOCK_MONOTONIC ns: its pointer event, the page's send of
/// its message, that message's arrival, its publication on `console/pen`.
#[derive(Debug, Clone, Copy)]
struct PenTimes {
    event: u64,
    sent: u64,
    arrived: u64,
    published: u64,
}

/// What a cycle has to say.
#[derive(Debug)]
pub enum Note {
    RobotGone { silent_s: f64 },
    VideoGap { missed: u64 },
}

impl std::fmt::Display for Note {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::RobotGone { silent_s } => write!(f, "the robot side is gone (silent for {silent_s:.1} s); ending"),
            Self::VideoGap { missed } => write!(f, "{missed} access unit(s) of camera/video missed"),
        }
    }
}

/// The channels to and from the web side, and what both share.
pub struct WebSide {
    pub from_web: Receiver<ToRobot>,
    pub video_tx: broadcast::Sender<Arc<VideoFrame>>,
    pub state_tx: broadcast::Sender<Arc<ToPages>>,
    pub shared: Arc<Shared>,
}

/// The console's shared-memory task.
pub struct Bridge {
    mode: Mode,
    listen: String,
    frame_ticks: u64,
    state_period: Duration,
    from_web: Receiver<ToRobot>,
    video_tx: broadcast::Sender<Arc<VideoFrame>>,
    state_tx: broadcast::Sender<Arc<ToPages>>,
    shared: Arc<Shared>,
    _ipc: Ipc,
    video: BlobReader<VideoHeader>,
    feedback: Reader<ControllerFeedback>,
    states: Reader<RobotState>,
    targets: Reader<PenTarget>,
    viewpoints: Reader<ViewpointReport>,
    camera: Reader<CameraReport>,
    pen_out: Writer<ConsolePen>,
    keys_out: Writer<CameraKey>,
    keyframes_out: Writer<KeyframeRequest>,
    /// The state message being gathered: feedback rows, wrench rows, pen rows.
    fb_rows: Vec<Value>,
    wrench_rows: Vec<Value>,
    pen_rows: Vec<Value>,
    last_feedback: Option<ControllerFeedback>,
    last_view: Option<ViewpointReport>,
    last_camera: Option<CameraReport>,
    last_state_sent: Instant,
    last_heard: Option<Instant>,
    last_video_seq: Option<u64>,
    /// Published page samples (time zeroed), newest last, with their times.
    pens: VecDeque<(TabletSample, PenTimes)>,
    last_matched: Option<TabletSample>,
    pen_to_target: Histogram,
    /// Its two parts: the pointer event to the console's publication (the browser, its main
    /// thread, the WebSocket), and that to the pen target (shared memory, tablet-io's 5 ms step).
    pen_to_console: Histogram,
    console_to_target: Histogram,
    /// The first part's own parts: the event to the page's send (the page's main thread), the
    /// send to the message's arrival (the WebSocket and the console's web thread), the arrival to
    /// the publication (the channel to this task).
    event_to_send: Histogram,
    send_to_arrival: Histogram,
    arrival_to_publish: Histogram,
    pen_samples: u64,
    pen_send_failures: u64,
    keys: u64,
    keyframe_requests: u64,
    frames_in: u64,
    frames_missed: u64,
    finished: bool,
}

impl Bridge {
    /// The ports, before anything real-time.
    pub fn new(cfg: &Config, mode: Mode, run_id: &str, listen: String, web: WebSide) -> Result<Self, String> {
        let WebSide { from_web, video_tx, state_tx, shared } = web;
        let ipc = Ipc::new(run_id, "console").map_err(|e| e.to_string())?;
        let port = |e: shm_types::ipc::IpcError| e.to_string();
        Ok(Self {
            mode,
            listen,
            frame_ticks: cfg.planner.frame_ticks,
            state_period: Duration::from_secs_f64(1.0 / cfg.console.state_rate_hz),
            from_web,
            video_tx,
            state_tx,
            shared,
            video: ipc.blob_reader(&VIDEO).map_err(port)?,
            feedback: ipc.reader(&CONTROLLER_FEEDBACK).map_err(port)?,
            states: ipc.reader(&ROBOT_STATE).map_err(port)?,
            targets: ipc.reader(&PEN_TARGET).map_err(port)?,
            viewpoints: ipc.reader(&VIEWPOINT).map_err(port)?,
            camera: ipc.reader(&CAMERA_REPORT).map_err(port)?,
            pen_out: ipc.writer(&CONSOLE_PEN).map_err(port)?,
            keys_out: ipc.writer(&CAMERA_KEYS).map_err(port)?,
            keyframes_out: ipc.writer(&KEYFRAME_REQUEST).map_err(port)?,
            _ipc: ipc,
            fb_rows: Vec::with_capacity(64),
            wrench_rows: Vec::with_capacity(64),
            pen_rows: Vec::with_capacity(16),
            last_feedback: None,
            last_view: None,
            last_camera: None,
            last_state_sent: Instant::now(),
            last_heard: None,
            last_video_seq: None,
            pens: VecDeque::with_capacity(PEN_RING),
            last_matched: None,
            pen_to_target: Histogram::new(10_000_000),
            pen_to_console: Histogram::new(10_000_000),
            console_to_target: Histogram::new(10_000_000),
            event_to_send: Histogram::new(10_000_000),
            send_to_arrival: Histogram::new(10_000_000),
            arrival_to_publish: Histogram::new(10_000_000),
            pen_samples: 0,
            pen_send_failures: 0,
            keys: 0,
            keyframe_requests: 0,
            frames_in: 0,
            frames_missed: 0,
            finished: false,
        })
    }

    /// Sends what the pages asked for; waits up to a millisecond for the first of it.
    fn send_page_input(&mut self) {
        let mut next = self.from_web.recv_timeout(Duration::from_millis(1)).ok();
        while let Some(m) = next {
            match m {
                ToRobot::Pen { pen: p, sent_ns, arrived_ns } => {
                    self.finished |= p.finished == 1;
                    self.pen_samples += 1;
                    if self.pens.len() == PEN_RING {
                        self.pens.pop_front();
                    }
                    let times = PenTimes {
                        event: p.page_event_ns,
                        sent: sent_ns,
                        arrived: arrived_ns,
                        published: shm_types::ipc::monotonic_ns(),
                    };
                    self.pens.push_back((TabletSample { time_ns: 0, ..p.sample }, times));
                    if self.pen_out.send(p).is_err() {
                        self.pen_send_failures += 1;
                    }
                }
                ToRobot::Key { key, client } => {
                    self.keys += 1;
                    let _ = self.keys_out.send(CameraKey { key: key as u32, client, ..Default::default() });
                }
                ToRobot::Keyframe => {
                    self.keyframe_requests += 1;
                    let _ = self
                        .keyframes_out
                        .send(KeyframeRequest { count: self.keyframe_requests, ..Default::default() });
                }
            }
            next = self.from_web.try_recv().ok();
        }
    }

    /// The camera's new access units, to every page.
    fn video(&mut self, cycle: &mut Cycle<'_, Note>) {
        let frame_ticks = self.frame_ticks;
        let tx = &self.video_tx;
        let mut seqs = Vec::new();
        while let Some(seq) = self.video.try_next(|h, bytes| {
            let _ = tx.send(Arc::new(VideoFrame {
                number: h.tick / frame_ticks,
                rendered_ns: h.rendered_ns,
                keyframe: h.keyframe == 1,
                data: Bytes::copy_from_slice(bytes),
            }));
            h.header.seq
        }) {
            seqs.push(seq);
        }
        for seq in seqs {
            self.frames_in += 1;
            if let Some(last) = self.last_video_seq
                && seq > last + 1
            {
                self.frames_missed += seq - last - 1;
                cycle.note(Note::VideoGap { missed: seq - last - 1 });
            }
            self.last_video_seq = Some(seq);
        }
    }

    /// Gathers the state message's rows and the pen-to-target latencies.
    fn robot(&mut self, clocks: &Clocks) {
        while let Some(f) = self.feedback.try_next() {
            if f.tick.is_multiple_of(PLOT_EVERY_TICKS) {
                let (p, d) = (f.p_br_pen, f.p_br_pen_d);
                self.fb_rows.push(json!([
                    round3(clocks.mono_to_page_ms(f.header.stamp_ns)),
                    f.phase,
                    f.contact,
                    round4(f.force_n),
                    round4(f.force_d_n),
                    round4(f.tank_energy_j),
                    round5(p[0]),
                    round5(p[1]),
                    round5(p[2]),
                    round5(d[0]),
                    round5(d[1]),
                    round5(d[2]),
                ]));
            }
            self.last_feedback = Some(f);
        }
        while let Some(s) = self.states.try_next() {
            self.last_heard = Some(Instant::now());
            if s.tick.is_multiple_of(PLOT_EVERY_TICKS) {
                let w = s.arms[DRAWING_ARM].o_f_ext_hat_k;
                let mut row = vec![json!(round3(clocks.mono_to_page_ms(s.header.stamp_ns)))];
                row.extend(w.iter().map(|v| json!(round4(*v))));
                self.wrench_rows.push(Value::Array(row));
            }
        }
        while let Some(t) = self.targets.try_next() {
            let s = &t.sample;
            self.pen_rows.push(json!([round5(s.x), round5(s.y), round4(s.pressure), s.buttons, t.pen_down, t.source]));
            // The first target made from a page sample (tablet-io keeps its values, and its time
            // only as far as the order allows): the newest sample with these values, its page
            // event to this target's publication.
            let values = TabletSample { time_ns: 0, ..*s };
            if t.source == PAGE_SOURCE
                && self.last_matched != Some(values)
                && let Some(&(_, at)) = self.pens.iter().rev().find(|(v, _)| *v == values)
            {
                self.last_matched = Some(values);
                let stamp = t.header.stamp_ns;
                if at.event > 0 && stamp >= at.published && at.published >= at.event {
                    self.pen_to_target.record_ns(stamp - at.event);
                    self.pen_to_console.record_ns(at.published - at.event);
                    self.console_to_target.record_ns(stamp - at.published);
                    // The page's clock and this host's agree to the clock offset's estimate
                    // (exact on one host); a part that comes out negative is left out.
                    if at.event <= at.sent && at.sent <= at.arrived && at.arrived <= at.published {
                        self.event_to_send.record_ns(at.sent - at.event);
                        self.send_to_arrival.record_ns(at.arrived - at.sent);
                        self.arrival_to_publish.record_ns(at.published - at.arrived);
                    }
                }
            }
        }
        while let Some(v) = self.viewpoints.try_next() {
            self.last_view = Some(v);
        }
        while let Some(c) = self.camera.try_next() {
            self.last_camera = Some(c);
        }
    }

    /// The state message, when its time has come.
    fn send_state(&mut self, clocks: &Clocks) {
        if self.last_state_sent.elapsed() < self.state_period {
            return;
        }
        self.last_state_sent = Instant::now();
        let f = self.last_feedback;
        let phase = f.and_then(|f| Phase::from_u32(f.phase));
        let msg = StateMessage {
            t: "state",
            phase: phase.map_or("starting", |p| p.as_str()),
            tick: f.map_or(0, |f| f.tick),
            fb: std::mem::take(&mut self.fb_rows),
            wrench: std::mem::take(&mut self.wrench_rows),
            pen: std::mem::take(&mut self.pen_rows),
            quality: self.last_view.map(|v| round4(v.quality)),
            visible_ink: self.last_camera.map(|c| round4(c.visible_ink_fraction)),
            view: self.last_camera.map(|c| crate::protocol::ViewNow {
                px_per_mm_ink: round4(c.px_per_mm_ink),
                px_per_mm_tip: round4(c.px_per_mm_tip),
                legible_ink: round4(c.legible_ink_fraction),
                sheet_share: round4(c.sheet_share),
            }),
            pen_to_target_ms: Percentiles {
                p50: round3(self.pen_to_target.percentile_us(0.5) * 1e-3),
                p99: round3(self.pen_to_target.percentile_us(0.99) * 1e-3),
                count: self.pen_to_target.count(),
            },
            // The person's time the arm draws now (rt-control's followed sample), page ms.
            followed_ms: f
                .filter(|f| f.followed_sample_ns > 0)
                .map(|f| round3(clocks.mono_to_page_ms(f.followed_sample_ns))),
            finished: self.finished,
        };
        let text = serde_json::to_string(&msg).expect("a state message serialises (finite numbers, string keys)");
        let _ = self.state_tx.send(Arc::new(ToPages { text, last: false }));
    }
}

fn round3(v: f64) -> f64 {
    (v * 1e3).round() * 1e-3
}
fn round4(v: f64) -> f64 {
    (v * 1e4).round() * 1e-4
}
fn round5(v: f64) -> f64 {
    (v * 1e5).round() * 1e-5
}

impl Task for Bridge {
    const NAME: &'static str = "console";
    type Note = Note;
    type Summary = ConsoleSummary;

    fn ready_line(&self) -> String {
        format!("the page on http://{}", self.listen)
    }

    fn step(&mut self, cycle: &mut Cycle<'_, Note>) -> Flow {
        self.send_page_input();
        self.video(cycle);
        let clocks = Clocks::now();
        self.robot(&clocks);
        self.send_state(&clocks);
        if let Some(t) = self.last_heard {
            let quiet = t.elapsed();
            if avatar_core::lifecycle::peer_gone(quiet, ROBOT_SILENT, self.states.publisher_count()) {
                cycle.note(Note::RobotGone { silent_s: quiet.as_secs_f64() });
                return Flow::Stop("the robot side is gone");
            }
        }
        Flow::Continue
    }

    fn stop(self, ended: Ended, _allocations: &CycleAllocations) -> Result<ConsoleSummary, String> {
        let text = json!({"t": "ended", "why": ended.as_str()}).to_string();
        let _ = self.state_tx.send(Arc::new(ToPages { text, last: true }));
        let sessions = self.shared.sessions.lock().map_err(|_| "the session state was poisoned")?;
        let web = self.shared.web.lock().map_err(|_| "the web statistics were poisoned")?;
        Ok(ConsoleSummary {
            ended: ended.as_str().to_string(),
            mode: format!("{:?}", self.mode).to_lowercase(),
            listen: self.listen.clone(),
            pages_connected: sessions.connected,
            pages_at_once: sessions.most_at_once,
            refused: sessions.refused,
            pen_samples: self.pen_samples,
            pen_send_failures: self.pen_send_failures,
            camera_keys: self.keys,
            finished_by_operator: self.finished,
            keyframe_requests: self.keyframe_requests,
            video_frames_in: self.frames_in,
            video_frames_missed: self.frames_missed,
            video_frames_sent: web.frames_sent,
            pen_to_target_ms: Latency::of(&self.pen_to_target),
            pen_to_console_ms: Latency::of(&self.pen_to_console),
            console_to_target_ms: Latency::of(&self.console_to_target),
            pen_event_to_send_ms: Latency::of(&self.event_to_send),
            pen_send_to_arrival_ms: Latency::of(&self.send_to_arrival),
            pen_arrival_to_publish_ms: Latency::of(&self.arrival_to_publish),
            glass_to_glass_ms: Latency::of(&web.glass_to_glass),
            feedback_to_plot_ms: Latency::of(&web.plot),
            receiver: web.receiver.clone(),
            pages_with_playout_delay: web.pages_with_playout_delay,
        })
    }

    fn done_line(s: &ConsoleSummary) -> String {
        format!(
            "{}; {} page(s) connected ({} at once), {} pen samples, {} video frames sent, input refused: {} without the \
             token, {} from a watching holder, {} malformed; pen to target p50 {:.1} ms, p99 {:.1} ms ({} samples)",
            s.ended,
            s.pages_connected,
            s.pages_at_once,
            s.pen_samples,
            s.video_frames_sent,
            s.refused.no_token,
            s.refused.not_driver,
            s.refused.malformed,
            s.pen_to_target_ms.p50,
            s.pen_to_target_ms.p99,
            s.pen_to_target_ms.count
        )
    }
}

/// What the web side counts for the summary.
#[derive(Debug)]
pub struct WebStats {
    pub frames_sent: u64,
    pub glass_to_glass: Histogram,
    pub plot: Histogram,
    /// The last `getStats()` figures of each page, by connection number.
    pub receiver: serde_json::Map<String, Value>,
    /// Pages whose browser took the playout-delay extension in its answer.
    pub pages_with_playout_delay: u64,
}

impl Default for WebStats {
    fn default() -> Self {
        Self {
            frames_sent: 0,
            glass_to_glass: Histogram::new(10_000_000),
            plot: Histogram::new(10_000_000),
            receiver: serde_json::Map::new(),
            pages_with_playout_delay: 0,
        }
    }
}
