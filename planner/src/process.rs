//! The `planner` process as a task of `avatar_core::runtime`: one camera frame (33 ticks) a step.
//!
//! Reads `robot/state`, `control/feedback` (pen contacts: the drawn points) and
//! `control/paper_calibration`; writes `planner/camera_target` (the camera arm's joint target)
//! and `planner/viewpoint` (the viewpoint quality of the camera's measured pose and the counters)
//! every frame, in every camera condition.
//!
//! - Lockstep: waits for the state of each frame tick (a multiple of `planner.frame_ticks`);
//!   rt-control waits for this frame's target before it answers that tick, so runs repeat exactly.
//! - Realtime: wakes on its own absolute clock at each frame boundary (the schedule taken from
//!   the first state's stamp) and plans from the newest state. A state older than
//!   `planner.stale_state_ms` holds the camera. A step that overruns its frame is counted and the
//!   frames it overlapped are skipped, never queued.
//!
//! `te` reads keys live from the terminal (stdin, unbuffered, no echo; Ctrl-C still stops the
//! stack), from the operator's web page (`--page-keys`: `console/camera_keys`), or from a key script (see [`crate::teleop`]); keys queue and take effect one per
//! frame. The canvas memory (drawn points, when each was last seen) is saved to
//! `planner_canvas.json` in the run directory every second, by a thread of its own (a step only
//! copies the grid into a buffer that thread gave back), and restored when the planner starts
//! again in the same run directory, so a restarted planner keeps what was drawn.

use std::collections::VecDeque;
use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use avatar_core::alloc_count::CycleAllocations;
use avatar_core::config::{Config, Mode};
use avatar_core::histogram::Histogram;
use avatar_core::row_major::{from_row_major, to_row_major};
use avatar_core::rt;
use avatar_core::runtime::{Cycle, Ended, Flow, Task};
use avatar_core::shutdown;
use avatar_core::summary::{Percentiles, PlannerSummary};
use shm_types::ipc::{Ipc, Reader, Writer};
use shm_types::services::{CAMERA_KEYS, CAMERA_TARGET, CONTROLLER_FEEDBACK, PAPER_CALIBRATION, ROBOT_STATE, VIEWPOINT};
use shm_types::{
    CAMERA_ARM, CameraCondition, CameraKey, CameraTarget, ControllerFeedback, DRAWING_ARM, PaperCalibration, RobotMode,
    RobotState, Validate, ValidationError, ViewpointReport,
};

use crate::frame::KeyRefused;
use crate::score::CanvasGrid;
use crate::teleop::KeyScript;
use crate::{CameraPlanner, FrameInput};

/// How long the robot side may stay silent before the planner ends.
const ROBOT_SILENT: Duration = Duration::from_secs(3);
/// How often a planner waiting for a state updates its writers' connections.
const CONNECTION_POLL: Duration = Duration::from_millis(20);
/// Realtime: the planner wakes this long after a frame's tick boundary, ns.
const REALTIME_PHASE_NS: u64 = 500_000;
/// The canvas memory is saved every this many frames.
const SAVE_EVERY_FRAMES: u64 = 30;
/// The canvas memory's file in the run directory.
pub const CANVAS_FILE: &str = "planner_canvas.json";

/// What a planning step has to say (formatted by the runtime's log thread, not in the step).
#[derive(Debug)]
pub enum Note {
    StateRejected {
        tick: u64,
        error: ValidationError,
    },
    CanvasOnPaper,
    KeyRefused {
        key: u8,
        why: KeyRefused,
    },
    ClearanceViolated {
        camera: &'static str,
        pair: Option<(Arc<str>, Arc<str>)>,
        measured_mm: f64,
        min_mm: f64,
        now_s: f64,
        frames: u64,
    },
    BacksOff {
        camera: &'static str,
        pair: Option<(Arc<str>, Arc<str>)>,
        measured_mm: f64,
        target_mm: f64,
        act_mm: f64,
        now_s: f64,
        frames: u64,
    },
    DrawingArmStopped,
}

impl fmt::Display for Note {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let between = |f: &mut fmt::Formatter<'_>, pair: &Option<(Arc<str>, Arc<str>)>| match pair {
            Some((cam, draw)) => write!(f, ", {cam} to {draw}"),
            None => Ok(()),
        };
        match self {
            Self::StateRejected { tick, error } => {
                write!(f, "robot state of tick {tick} rejected: {error}; the camera holds")
            }
            Self::CanvasOnPaper => write!(f, "canvas moved onto the calibrated paper"),
            Self::KeyRefused { key, why } => write!(f, "key '{}' refused: {why}", (*key as char).escape_default()),
            Self::ClearanceViolated { camera, pair, measured_mm, min_mm, now_s, frames } => {
                write!(
                    f,
                    "clearance violated ({camera}): the camera arm is {measured_mm:.1} mm from the drawing arm (minimum {min_mm:.0} mm)"
                )?;
                between(f, pair)?;
                write!(f, ", at t = {now_s:.3} s ({frames} frames so far)")
            }
            Self::BacksOff { camera, pair, measured_mm, target_mm, act_mm, now_s, frames } => {
                write!(
                    f,
                    "the camera backs away ({camera}): measured {measured_mm:.1} mm, target {target_mm:.1} mm from the drawing arm \
                     (acting below {act_mm:.1} mm)"
                )?;
                between(f, pair)?;
                write!(f, ", at t = {now_s:.3} s ({frames} frames so far)")
            }
            Self::DrawingArmStopped => write!(f, "the drawing arm stopped; the camera keeps its view"),
        }
    }
}

/// The terminal in unbuffered, no-echo mode while the planner reads keys from it; restored on drop.
/// Signals stay on, so Ctrl-C still reaches the whole stack.
struct RawTerminal {
    saved: libc::termios,
}

impl RawTerminal {
    fn enable() -> Option<Self> {
        // SAFETY: isatty/tcgetattr/tcsetattr on fd 0 with a properly sized termios.
        unsafe {
            if libc::isatty(0) != 1 {
                return None;
            }
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(0, &mut t) != 0 {
                return None;
            }
            let saved = t;
            t.c_lflag &= !(libc::ICANON | libc::ECHO);
            t.c_cc[libc::VMIN] = 1;
            t.c_cc[libc::VTIME] = 0;
            if libc::tcsetattr(0, libc::TCSANOW, &t) != 0 {
                return None;
            }
            Some(RawTerminal { saved })
        }
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        // SAFETY: restores the attributes read in `enable`.
        unsafe { libc::tcsetattr(0, libc::TCSANOW, &self.saved) };
    }
}

/// Where `te` keys come from.
enum Keys {
    None,
    Script(KeyScript),
    /// Keys from the reader thread; the terminal is restored when this is dropped.
    Live(Receiver<u8>, #[allow(dead_code)] RawTerminal),
    /// Keys pressed on the operator's page (`console/camera_keys`).
    Page(Box<Reader<CameraKey>>),
}

impl Keys {
    fn open(
        condition: CameraCondition,
        script: Option<&Path>,
        page: Option<Reader<CameraKey>>,
    ) -> Result<Self, String> {
        if condition != CameraCondition::Teleoperated {
            return Ok(Keys::None);
        }
        if let Some(p) = script {
            return Ok(Keys::Script(KeyScript::load(p)?));
        }
        if let Some(page) = page {
            return Ok(Keys::Page(Box::new(page)));
        }
        let Some(raw) = RawTerminal::enable() else {
            eprintln!("planner: --camera te without --keys and stdin is not a terminal: the camera holds");
            return Ok(Keys::None);
        };
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let mut b = [0u8; 1];
            while std::io::stdin().read(&mut b).is_ok_and(|n| n == 1) {
                if tx.send(b[0]).is_err() {
                    break;
                }
            }
        });
        eprintln!("planner: camera keys: w/s a/d r/f move x/y/z, q/e i/k j/l roll/pitch/yaw");
        Ok(Keys::Live(rx, raw))
    }
}

/// A copy of the canvas memory, on its way to the file.
struct Snapshot {
    drawn: Vec<u8>,
    last_seen_s: Vec<f64>,
}

/// Writes the canvas memory off the planning step: [`CanvasSaver::offer`] copies the grid into a
/// buffer the thread gave back (none free: this save is skipped) and the thread writes it.
struct CanvasSaver {
    to_thread: Option<SyncSender<Snapshot>>,
    free: Receiver<Snapshot>,
    thread: Option<JoinHandle<()>>,
}

impl CanvasSaver {
    fn spawn(path: PathBuf, points: usize) -> Self {
        let (to_thread, inbox) = mpsc::sync_channel::<Snapshot>(2);
        let (give_back, free) = mpsc::sync_channel(2);
        for _ in 0..2 {
            let _ = give_back.send(Snapshot { drawn: vec![0; points], last_seen_s: vec![0.0; points] });
        }
        let thread = std::thread::Builder::new()
            .name("planner-canvas".into())
            .spawn(move || {
                for s in inbox {
                    if let Err(e) = write_canvas(&s, &path) {
                        eprintln!("planner: canvas memory not saved: {e}");
                    }
                    let _ = give_back.send(s);
                }
            })
            .expect("spawning the canvas saver thread");
        Self { to_thread: Some(to_thread), free, thread: Some(thread) }
    }

    fn fill(mut s: Snapshot, grid: &CanvasGrid) -> Snapshot {
        for (d, &g) in s.drawn.iter_mut().zip(grid.drawn()) {
            *d = g as u8;
        }
        s.last_seen_s.copy_from_slice(grid.last_seen_s());
        s
    }

    /// Hands a copy of `grid` to the thread, if a buffer is free.
    fn offer(&mut self, grid: &CanvasGrid) {
        if let (Ok(s), Some(tx)) = (self.free.try_recv(), &self.to_thread) {
            let _ = tx.try_send(Self::fill(s, grid));
        }
    }

    /// Saves `grid` and waits until everything offered is written.
    fn finish(mut self, grid: &CanvasGrid) {
        if let (Ok(s), Some(tx)) = (self.free.recv_timeout(Duration::from_secs(5)), self.to_thread.take()) {
            let _ = tx.send(Self::fill(s, grid));
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn write_canvas(s: &Snapshot, path: &Path) -> Result<(), String> {
    let json = serde_json::json!({
        "grid_points": s.drawn.len(),
        "drawn": s.drawn,
        "last_seen_s": s.last_seen_s,
    });
    avatar_core::whole_file::write(path, json.to_string().as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
}

/// Restores the canvas memory a planner before this one saved; the number of points drawn.
fn restore_canvas(cp: &mut CameraPlanner, path: &Path) -> Result<usize, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let n = cp.grid().len();
    let drawn = v["drawn"].as_array().filter(|a| a.len() == n);
    let seen = v["last_seen_s"].as_array().filter(|a| a.len() == n);
    let (Some(drawn), Some(seen)) = (drawn, seen) else {
        return Err(format!("{}: not a canvas of {n} points (another grid size?)", path.display()));
    };
    let mut count = 0;
    for i in 0..n {
        let d = drawn[i].as_u64() == Some(1);
        let t = seen[i].as_f64().filter(|t| t.is_finite()).unwrap_or(0.0);
        cp.grid_mut().set_point(i, d, t);
        count += d as usize;
    }
    Ok(count)
}

/// What the wait for a frame gave.
enum Wait {
    /// Plan this frame's tick; whether the state is fresh (realtime: not stale).
    Frame(u64, bool),
    /// Nothing to plan yet (or a shutdown came).
    Again,
    /// The robot side went silent.
    Silent,
}

/// The planner process: the camera planner, its ports, its clock and what it counts.
pub struct PlannerProcess {
    cp: CameraPlanner,
    condition: CameraCondition,
    mode: Mode,
    keys: Keys,
    /// Keys not taken yet, with the tick they were pressed at (0: take at once).
    pending: VecDeque<(u8, u64)>,
    canvas: CanvasSaver,
    _ipc: Ipc,
    states: Reader<RobotState>,
    feedback: Reader<ControllerFeedback>,
    calibrations: Reader<PaperCalibration>,
    targets: Writer<CameraTarget>,
    reports: Writer<ViewpointReport>,
    period_ns: u64,
    frame_ticks: u64,
    stale_ns: u64,
    min_arm_mm: f64,
    act_mm: f64,
    steps: Histogram,
    frames: u64,
    overruns: u64,
    invalid: u64,
    skipped_frames: u64,
    quality_sum: f64,
    drawn_marks: u64,
    started: bool,
    drawing_stopped: bool,
    last: Option<RobotState>,
    /// The next frame's tick (a multiple of `frame_ticks`) and, in realtime, the clock's origin.
    next_frame: Option<u64>,
    clock: Option<u64>,
    /// Clearance messages, at most one a second of simulated time each.
    violation_said_s: f64,
    backoff_said_s: f64,
}

impl PlannerProcess {
    /// The planner (its canvas memory restored from `out` if a planner before it saved one), the
    /// keys and the ports, before anything real-time.
    pub fn new(
        cfg: &Config,
        mode: Mode,
        run_id: &str,
        condition: CameraCondition,
        keys: Option<&Path>,
        page_keys: bool,
        out: &Path,
    ) -> Result<Self, String> {
        let mut cp = CameraPlanner::new(cfg, condition)?;
        let canvas_path = out.join(CANVAS_FILE);
        if canvas_path.is_file() {
            match restore_canvas(&mut cp, &canvas_path) {
                Ok(n) => eprintln!("planner: restarted: canvas memory restored, {n} points drawn so far"),
                Err(e) => eprintln!("planner: canvas memory not restored ({e}); starting with an empty canvas"),
            }
        }
        let ipc = Ipc::new(run_id, "planner").map_err(|e| e.to_string())?;
        let port = |e: shm_types::ipc::IpcError| e.to_string();
        let page = if page_keys { Some(ipc.reader(&CAMERA_KEYS).map_err(port)?) } else { None };
        let keys = Keys::open(condition, keys, page)?;
        Ok(Self {
            canvas: CanvasSaver::spawn(canvas_path, cp.grid().len()),
            cp,
            condition,
            mode,
            keys,
            pending: VecDeque::with_capacity(256),
            states: ipc.reader(&ROBOT_STATE).map_err(port)?,
            feedback: ipc.reader(&CONTROLLER_FEEDBACK).map_err(port)?,
            calibrations: ipc.reader(&PAPER_CALIBRATION).map_err(port)?,
            targets: ipc.writer(&CAMERA_TARGET).map_err(port)?,
            reports: ipc.writer(&VIEWPOINT).map_err(port)?,
            _ipc: ipc,
            period_ns: cfg.run.period_us * 1000,
            frame_ticks: cfg.planner.frame_ticks,
            stale_ns: cfg.planner.stale_state_ms * 1_000_000,
            min_arm_mm: cfg.planner.clearance_arm_m * 1e3,
            act_mm: (cfg.planner.clearance_arm_m + crate::frame::clearance_guard_m(cfg)) * 1e3,
            steps: Histogram::new(1_000_000),
            frames: 0,
            overruns: 0,
            invalid: 0,
            skipped_frames: 0,
            quality_sum: 0.0,
            drawn_marks: 0,
            started: false,
            drawing_stopped: false,
            last: None,
            next_frame: None,
            clock: None,
            violation_said_s: f64::NEG_INFINITY,
            backoff_said_s: f64::NEG_INFINITY,
        })
    }

    /// The tick up to which states have been seen, rounded up to a frame.
    fn up_to_frame(&self, tick: u64) -> u64 {
        tick.div_ceil(self.frame_ticks) * self.frame_ticks
    }

    /// Lockstep, and realtime before its clock is set: waits for the state of the next frame.
    fn wait_for_state(&mut self) -> Wait {
        // A subscriber that connected after the last send (rt-control starting after the planner
        // answered frame 0) gets that target only on a connection update: keep the writers'
        // connections current while waiting, or both sides would wait.
        let waiting = Instant::now();
        let next_frame = self.next_frame;
        let s = loop {
            let s = self.states.wait_for_unless(
                CONNECTION_POLL,
                Duration::from_micros(50),
                |s| next_frame.is_none_or(|f| s.tick >= f),
                shutdown::requested,
            );
            if s.is_some() || shutdown::requested() || waiting.elapsed() >= ROBOT_SILENT {
                break s;
            }
            self.targets.update_connections();
            self.reports.update_connections();
        };
        let Some(mut s) = s else {
            return if shutdown::requested() { Wait::Again } else { Wait::Silent };
        };
        // States queued behind this one mean rt-control is already past it: it went on without
        // the planner (a restart, or a wait that ran out). Planning the backlog frame by frame
        // would keep rt-control's next wait too; take the newest. While rt-control waits for this
        // frame, nothing newer than the frame's tick exists.
        if self.mode == Mode::Lockstep {
            while let Some(newer) = self.states.try_next() {
                s = newer;
            }
        }
        let f = self.up_to_frame(s.tick);
        self.last = Some(s);
        if self.mode == Mode::Realtime {
            self.clock = Some(s.header.stamp_ns.saturating_sub(s.tick * self.period_ns));
            self.next_frame = Some(f);
            return Wait::Again;
        }
        if s.tick != f {
            // Joined between frames (a restart, or rt-control went on without the planner): wait
            // for the next frame's tick.
            self.next_frame = Some(f);
            return Wait::Again;
        }
        Wait::Frame(f, true)
    }

    /// Realtime, once the clock is set: sleeps to frame `f`'s boundary and takes the newest state.
    fn wake_for_frame(&mut self, origin: u64, f: u64) -> Wait {
        rt::sleep_until_ns(origin + f * self.period_ns + REALTIME_PHASE_NS);
        if let Some(s) = self.states.latest() {
            self.last = Some(s);
        }
        let age = self.last.map_or(u64::MAX, |s| rt::now_ns().saturating_sub(s.header.stamp_ns));
        if age > ROBOT_SILENT.as_nanos() as u64 {
            return Wait::Silent;
        }
        Wait::Frame(f, age <= self.stale_ns)
    }

    /// The drawing so far (every pen contact since the last frame) and the paper.
    fn read_drawing(&mut self, cycle: &mut Cycle<'_, Note>, dt: f64) {
        while let Some(f) = self.feedback.try_next() {
            if f.validate().is_err() {
                self.invalid += 1;
                continue;
            }
            if f.contact == 1 {
                self.drawn_marks += self.cp.note_contact(&f.p_br_pen, f.tick as f64 * dt) as u64;
            }
        }
        while let Some(c) = self.calibrations.try_next() {
            match (c.validate(), from_row_major(&c.t_br_paper)) {
                (Ok(()), Ok(t)) if c.valid == 1 => {
                    self.cp.set_paper(&t);
                    cycle.note(Note::CanvasOnPaper);
                }
                _ => self.invalid += 1,
            }
        }
    }

    /// Keys queue up and take effect one per frame (30 steps/s however fast they come), so a
    /// burst never asks the camera arm for a jump. A key stamped with the tick it was pressed at
    /// (a simulated operator's) waits for a frame at least a frame after it: by then, in
    /// lockstep, every key of that time has arrived, so the run repeats exactly.
    fn press_next_key(&mut self, frame: u64, now_s: f64, cycle: &mut Cycle<'_, Note>) {
        match &mut self.keys {
            Keys::None => {}
            Keys::Script(script) => self.pending.extend(script.due(now_s).map(|k| (k, 0))),
            Keys::Live(rx, _) => self.pending.extend(rx.try_iter().map(|k| (k, 0))),
            Keys::Page(reader) => {
                self.pending.extend(std::iter::from_fn(|| reader.try_next()).map(|k| (k.key.min(255) as u8, k.tick)))
            }
        }
        let due = |&(_, tick): &(u8, u64)| tick == 0 || tick + self.frame_ticks <= frame;
        if self.pending.front().is_some_and(due)
            && let Some((key, _)) = self.pending.pop_front()
            && let Err(why) = self.cp.press(key)
        {
            cycle.note(Note::KeyRefused { key, why });
        }
    }

    /// Plans frame `frame` from the last state and sends its target and report.
    fn plan(&mut self, frame: u64, fresh: bool, cycle: &mut Cycle<'_, Note>) {
        let t_frame = rt::now_ns();
        let Some(state) = self.last else { return };
        self.next_frame = Some(frame + self.frame_ticks);
        if let Err(error) = state.validate() {
            self.invalid += 1;
            cycle.note(Note::StateRejected { tick: state.tick, error });
            return;
        }
        if !self.started {
            self.cp.start_from(state.arms[CAMERA_ARM].q, state.arms[CAMERA_ARM].dq);
            self.started = true;
        }
        let dt = self.period_ns as f64 * 1e-9;
        self.read_drawing(cycle, dt);
        let now_s = frame as f64 * dt;
        self.press_next_key(frame, now_s, cycle);
        let drawing = &state.arms[DRAWING_ARM];
        let o = self.cp.frame(&FrameInput {
            now_s,
            drawing_q: drawing.q,
            drawing_fresh: fresh,
            camera_q: state.arms[CAMERA_ARM].q,
        });
        if o.violation && now_s - self.violation_said_s >= 1.0 {
            cycle.note(Note::ClearanceViolated {
                camera: self.condition.as_str(),
                pair: self.cp.measured_pair(),
                measured_mm: o.clearance_arm_m * 1e3,
                min_mm: self.min_arm_mm,
                now_s,
                frames: self.cp.clearance_violations,
            });
            self.violation_said_s = now_s;
        }
        if o.backed_off && now_s - self.backoff_said_s >= 1.0 {
            cycle.note(Note::BacksOff {
                camera: self.condition.as_str(),
                pair: self.cp.measured_pair(),
                measured_mm: o.clearance_arm_m * 1e3,
                target_mm: o.clearance_target_m * 1e3,
                act_mm: self.act_mm,
                now_s,
                frames: self.cp.backoff_frames,
            });
            self.backoff_said_s = now_s;
        }
        let target = CameraTarget {
            tick: frame,
            q_d: o.q_target,
            t_w_cam: to_row_major(&o.t_w_cam_target),
            quality: o.quality_target.clamp(0.0, 1.0),
            valid: 1,
            ..Default::default()
        };
        let targets = &mut self.targets;
        let _ = cycle.send(|| targets.send(target));
        let step_ns = rt::now_ns() - t_frame;
        self.steps.record_ns(step_ns);
        self.frames += 1;
        self.quality_sum += o.quality;
        if let (Mode::Realtime, Some(origin)) = (self.mode, self.clock) {
            // Overran into the next frame: count it, and skip every frame boundary already past.
            let now = rt::now_ns();
            let wake = |f: u64| origin + f * self.period_ns + REALTIME_PHASE_NS;
            if now > wake(frame + self.frame_ticks) {
                self.overruns += 1;
                let mut f = frame + self.frame_ticks;
                while wake(f) < now {
                    f += self.frame_ticks;
                    self.skipped_frames += 1;
                }
                self.next_frame = Some(f);
            }
        }
        let report = ViewpointReport {
            tick: frame,
            quality: o.quality.clamp(0.0, 1.0),
            quality_target: o.quality_target.clamp(0.0, 1.0),
            clearance_arm_m: o.clearance_arm_m,
            step_ns,
            overruns: self.overruns,
            stale_frames: self.cp.stale_frames,
            unreachable_frames: self.cp.unreachable_frames,
            condition: self.condition as u32,
            status: o.status as u32,
            pen_tip_visible: o.pen_tip_visible as u32,
            reachable: o.reachable as u32,
            drawn_points: self.cp.grid().drawn_count() as u32,
            clearance_violations: self.cp.clearance_violations,
            clearance_backoffs: self.cp.backoff_frames,
            clearance_min_m: self.cp.clearance_min_m,
            readable_quality: o.actual.readable_quality.clamp(0.0, 1.0),
            readable_quality_target: o.target.readable_quality.clamp(0.0, 1.0),
            drawn_px_per_mm: o.actual.drawn_px_per_mm,
            drawn_px_per_mm_target: o.target.drawn_px_per_mm,
            drawn_legible_share: if o.actual.drawn > 0 {
                o.actual.drawn_legible as f64 / o.actual.drawn as f64
            } else {
                1.0
            },
            ..Default::default()
        };
        let reports = &mut self.reports;
        let _ = cycle.send(|| reports.send(report));
        if self.frames.is_multiple_of(SAVE_EVERY_FRAMES) {
            self.canvas.offer(self.cp.grid());
        }
        let stopped = drawing.robot_mode() == RobotMode::Stopped;
        if stopped && !self.drawing_stopped {
            cycle.note(Note::DrawingArmStopped);
        }
        self.drawing_stopped = stopped;
    }
}

impl Task for PlannerProcess {
    const NAME: &'static str = "planner";
    type Note = Note;
    type Summary = PlannerSummary;

    fn ready_line(&self) -> String {
        format!("camera {}", self.condition.as_str())
    }

    fn step(&mut self, cycle: &mut Cycle<'_, Note>) -> Flow {
        let wait = match (self.mode, self.clock, self.next_frame) {
            (Mode::Realtime, Some(origin), Some(f)) => self.wake_for_frame(origin, f),
            _ => self.wait_for_state(),
        };
        match wait {
            Wait::Frame(frame, fresh) => self.plan(frame, fresh, cycle),
            Wait::Again => {}
            Wait::Silent => return Flow::Stop("the robot side went silent"),
        }
        Flow::Continue
    }

    fn stop(self, ended: Ended, allocations: &CycleAllocations) -> Result<PlannerSummary, String> {
        drop(self.keys); // restores the terminal
        self.canvas.finish(self.cp.grid());
        let frames = self.frames;
        Ok(PlannerSummary {
            camera: self.condition.as_str().to_string(),
            ended: ended.as_str().to_string(),
            frames,
            viewpoint_quality_mean: if frames > 0 { self.quality_sum / frames as f64 } else { 0.0 },
            step_ms: Percentiles::scaled(self.steps.summary(), 1e-3),
            overruns: self.overruns,
            skipped_frames: self.skipped_frames,
            stale_frames: self.cp.stale_frames,
            unreachable_frames: self.cp.unreachable_frames,
            refused_keys: self.cp.refused_keys,
            pressed_keys: self.cp.pressed_keys,
            clearance_violations: self.cp.clearance_violations,
            clearance_backoff_frames: self.cp.backoff_frames,
            clearance_min_m: self.cp.clearance_min_m,
            invalid_messages: self.invalid,
            drawn_points: self.cp.grid().drawn_count() as u64,
            drawn_marks: self.drawn_marks,
            cycle_allocations: allocations.allocations,
            transport_allocations: allocations.transport,
            transport_sends: allocations.sends,
            cycles_counted: allocations.cycles,
        })
    }

    fn done_line(s: &PlannerSummary) -> String {
        format!(
            "{} frames, {}; step p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms, {} overruns",
            s.frames, s.ended, s.step_ms.p50, s.step_ms.p99, s.step_ms.max, s.overruns
        )
    }
}
