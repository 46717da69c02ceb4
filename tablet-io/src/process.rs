//! The `tablet-io` process as a task of `avatar_core::runtime`: the source, its ports, the paper
//! in use and what it counts; lockstep on the simulator's tick, realtime on its own
//! CLOCK_MONOTONIC period.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use avatar_core::alloc_count::CycleAllocations;
use avatar_core::config::{Config, Mode};
use avatar_core::runtime::{Cycle, Ended, Flow, Task};
use avatar_core::summary::{OperatorInput, PageInput, TabletIoSummary};
use avatar_core::{rt, shutdown};
use nalgebra::{Isometry3, Vector3};
use shm_types::ipc::{Ipc, Reader, Writer};
use shm_types::services::{
    CAMERA_KEYS, CAMERA_REPORT, CONSOLE_PEN, CONTROLLER_FEEDBACK, PAPER_CALIBRATION, PEN_TARGET, ROBOT_STATE,
};
use shm_types::{
    CameraKey, CameraReport, ConsolePen, ControllerFeedback, PaperCalibration, PenTarget, PenTipView, Phase,
    RobotState, Validate,
};

use crate::operator::View;
use crate::sample::SampleError;
use crate::{CalibrationError, SourceSpec, TabletIo, calibrated_t_br_paper};

/// What a cycle has to say (formatted by the runtime's log thread, not in the cycle).
#[derive(Debug)]
pub enum Note {
    SampleRejected {
        error: SampleError,
        so_far: u64,
    },
    CalibratedPaper {
        rms_residual_m: f64,
    },
    CalibrationIgnored(CalibrationError),
    NominalPaper,
    RobotGone {
        silent_s: f64,
    },
    SourceEnded,
    /// Lockstep: the camera's frame the simulated operator needed did not come in time.
    ViewLate {
        tick: u64,
        frame: u64,
    },
}

impl std::fmt::Display for Note {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::SampleRejected { error, so_far } => {
                write!(f, "sample rejected: {error} ({so_far} rejected while streaming so far)")
            }
            Self::CalibratedPaper { rms_residual_m } => {
                write!(f, "using the calibrated paper (rms residual {rms_residual_m:.2e} m)")
            }
            Self::CalibrationIgnored(e) => write!(f, "paper calibration ignored: {e}"),
            Self::NominalPaper => write!(f, "no paper calibration yet: using the nominal paper from the config"),
            Self::RobotGone { silent_s } => write!(f, "the robot side is gone (silent for {silent_s:.1} s); ending"),
            Self::SourceEnded => write!(f, "the source ended; holding the pen up at its last position"),
            Self::ViewLate { tick, frame } => write!(
                f,
                "tick {tick}: the camera's frame {frame} was not in after {} ms; the operator acts on an older one",
                VIEW_WAIT.as_millis()
            ),
        }
    }
}

/// Says why samples were rejected, at most once a second, with the running count.
struct RejectionLog {
    last_print: Option<Instant>,
    printed_count: u64,
}

impl RejectionLog {
    fn report(&mut self, io: &TabletIo, cycle: &mut Cycle<'_, Note>) {
        if io.rejected() == self.printed_count {
            return;
        }
        if self.last_print.is_some_and(|t| t.elapsed() < Duration::from_secs(1)) {
            return;
        }
        if let Some(e) = io.last_rejection() {
            cycle.note(Note::SampleRejected { error: e, so_far: io.rejected() });
        }
        self.printed_count = io.rejected();
        self.last_print = Some(Instant::now());
    }
}

/// The paper in use: nominal until a valid calibration arrives.
struct Paper {
    t_br_paper: Isometry3<f64>,
    calibrated: bool,
}

impl Paper {
    fn update(&mut self, reader: &mut Reader<PaperCalibration>, cycle: &mut Cycle<'_, Note>) {
        let Some(c) = reader.latest() else { return };
        match calibrated_t_br_paper(&c) {
            Ok(t) => {
                if !self.calibrated {
                    cycle.note(Note::CalibratedPaper { rms_residual_m: c.rms_residual_m });
                }
                self.t_br_paper = t;
                self.calibrated = true;
            }
            Err(error) => cycle.note(Note::CalibrationIgnored(error)),
        }
    }
}

/// Once the robot side has published, this long without a new state (and at least the lockstep
/// timeout plus 3 s) with no state publisher left means it is gone: the process ends in order; so
/// does `lifecycle::PEER_DEAD` without a state, even if its publisher is still registered
/// (`avatar_core::lifecycle::peer_gone`).
const ROBOT_SILENT: Duration = Duration::from_secs(5);

/// Lockstep: how long the simulated operator waits for the camera frame it is due to see.
const VIEW_WAIT: Duration = Duration::from_millis(1000);
/// Camera reports kept for the simulated operator (a visual delay's worth and more).
const VIEWS_KEPT: usize = 64;

/// The simulated operator's eyes and hand on the camera: the camera's reports, delayed by the
/// visual feedback delay, and (`te`) the keys it presses.
struct Eyes {
    reports: Reader<CameraReport>,
    keys: Option<Writer<CameraKey>>,
    /// Reports received, oldest first, the newest `VIEWS_KEPT`.
    views: VecDeque<View>,
    delay_ticks: u64,
    frame_ticks: u64,
    late: u64,
    invalid: u64,
    keys_sent: u64,
}

impl Eyes {
    fn take(&mut self) {
        while let Some(r) = self.reports.try_next() {
            if r.validate().is_err() {
                self.invalid += 1;
                continue;
            }
            if self.views.len() == VIEWS_KEPT {
                self.views.pop_front();
            }
            let tip = PenTipView::from_u32(r.pen_tip).unwrap_or(PenTipView::OutOfView);
            let m = &r.t_w_cam;
            self.views.push_back(View {
                tick: r.tick,
                tip,
                tip_px: r.pen_tip_px,
                ink_fraction: r.visible_ink_fraction,
                px_per_mm_tip: r.px_per_mm_tip,
                px_per_mm_ink: r.px_per_mm_ink,
                cam_position_m: Vector3::new(m[3], m[7], m[11]),
                cam_axis: Vector3::new(m[2], m[6], m[10]),
                cam_right: Vector3::new(m[0], m[4], m[8]),
                cam_down: Vector3::new(m[1], m[5], m[9]),
                arm_px: r.arm_px,
            });
        }
    }

    /// The newest frame at least the visual delay old at `tick`. In lockstep it is waited for
    /// (while a camera is there): the frames' ticks, not their arrival, decide what the operator
    /// sees, so a run repeats exactly.
    fn view_at(&mut self, tick: u64, wait: bool, cycle: &mut Cycle<'_, Note>) -> Option<View> {
        let seen_by = tick.checked_sub(self.delay_ticks)?;
        let frame = seen_by / self.frame_ticks * self.frame_ticks;
        self.take();
        if wait && self.views.back().is_none_or(|v| v.tick < frame) {
            let start = Instant::now();
            while self.views.back().is_none_or(|v| v.tick < frame) && self.reports.publisher_count() > 0 {
                if start.elapsed() >= VIEW_WAIT || shutdown::requested() {
                    self.late += 1;
                    cycle.note(Note::ViewLate { tick, frame });
                    break;
                }
                self.reports.wait(Duration::from_millis(10));
                self.take();
            }
        }
        self.views.iter().rev().find(|v| v.tick <= seen_by).copied()
    }
}

/// The tablet as a task of the runtime: the source, the ports, the paper and what it counts.
pub struct Tablet {
    io: TabletIo,
    mode: Mode,
    description: String,
    every: u64,
    period_ns: u64,
    sample_ns: u64,
    /// Stop after this much simulated (lockstep) or wall (realtime) time, ns.
    limit_ns: Option<u64>,
    rate_hz: f64,
    silent: Duration,
    _ipc: Ipc,
    states: Reader<RobotState>,
    calibrations: Reader<PaperCalibration>,
    feedback: Reader<ControllerFeedback>,
    targets: Writer<PenTarget>,
    /// `--source console`: the page's samples.
    page: Option<Reader<ConsolePen>>,
    /// `--source operator:..`: the camera's views, and the keys it presses (`--steer-camera`).
    eyes: Option<Eyes>,
    paper: Paper,
    rejections: RejectionLog,
    rejected_at_load: u64,
    source_samples: Option<u64>,
    long_gaps: u64,
    published: u64,
    send_failures: u64,
    last_tick: Option<u64>,
    ended_reported: bool,
    last_state: Option<Instant>,
    /// The source's clock starts when rt-control reports teleoperation.
    started: bool,
    /// Lockstep: the next tick to answer. Realtime: the clock's origin, the sample count, the
    /// newest tick seen.
    next: u64,
    t0: u64,
    n: u64,
    tick: u64,
}

impl Tablet {
    /// The source, read and checked, and the ports, before anything real-time.
    /// `duration_s`: stop after this much simulated (lockstep) or wall (realtime) time.
    pub fn new(
        cfg: &Config,
        mode: Mode,
        run_id: &str,
        source: &SourceSpec,
        duration_s: Option<f64>,
        steer_camera: bool,
    ) -> Result<Self, String> {
        let opened = source.open(cfg).map_err(|e| e.to_string())?;
        for n in opened.notes.iter().chain(&opened.rejected) {
            eprintln!("tablet-io: {n}");
        }
        let rejected_at_load = opened.rejected.len() as u64;
        let source_samples = opened.sample_count(cfg.tablet.rate_hz);
        let long_gaps = match &opened.source {
            crate::Source::Recording(r) => r.long_gaps().0 as u64,
            _ => 0,
        };
        let description = opened.description.clone();
        let from_page = matches!(opened.source, crate::Source::Console(_));
        if from_page && mode == Mode::Lockstep {
            return Err("--source console draws live, in realtime mode (--mode realtime): in lockstep the robot's \
                        time is not the operator's"
                .into());
        }
        let simulated = matches!(opened.source, crate::Source::Operator(_));
        if steer_camera && !simulated {
            return Err("--steer-camera is for a simulated operator (--source operator:SHAPE:SEED)".into());
        }
        let mut io = TabletIo::new(cfg, opened.source);
        if let Some(o) = io.operator_mut() {
            o.set_steering(steer_camera);
        }
        io.start(u64::MAX);
        let ipc = Ipc::new(run_id, "tablet-io").map_err(|e| e.to_string())?;
        let port = |e: shm_types::ipc::IpcError| e.to_string();
        let limit = duration_s.map(|d| (d * 1e9).round() as u64);
        Ok(Self {
            io,
            mode,
            description,
            every: cfg.ticks_per_pen_target(),
            period_ns: cfg.run.period_us * 1000,
            sample_ns: (1e9 / cfg.tablet.rate_hz).round() as u64,
            limit_ns: limit,
            rate_hz: cfg.tablet.rate_hz,
            silent: ROBOT_SILENT.max(Duration::from_millis(cfg.run.lockstep_timeout_ms) + Duration::from_secs(3)),
            states: ipc.reader(&ROBOT_STATE).map_err(port)?,
            calibrations: ipc.reader(&PAPER_CALIBRATION).map_err(port)?,
            feedback: ipc.reader(&CONTROLLER_FEEDBACK).map_err(port)?,
            targets: ipc.writer(&PEN_TARGET).map_err(port)?,
            page: if from_page { Some(ipc.reader(&CONSOLE_PEN).map_err(port)?) } else { None },
            eyes: if simulated {
                Some(Eyes {
                    reports: ipc.reader(&CAMERA_REPORT).map_err(port)?,
                    keys: if steer_camera { Some(ipc.writer(&CAMERA_KEYS).map_err(port)?) } else { None },
                    views: VecDeque::with_capacity(VIEWS_KEPT),
                    delay_ticks: (cfg.operator.visual_delay_ms * 1000.0 / cfg.run.period_us as f64).round() as u64,
                    frame_ticks: cfg.planner.frame_ticks,
                    late: 0,
                    invalid: 0,
                    keys_sent: 0,
                })
            } else {
                None
            },
            _ipc: ipc,
            paper: Paper { t_br_paper: cfg.nominal_t_br_paper(), calibrated: false },
            rejections: RejectionLog { last_print: None, printed_count: 0 },
            rejected_at_load,
            source_samples,
            long_gaps,
            published: 0,
            send_failures: 0,
            last_tick: None,
            ended_reported: false,
            last_state: None,
            started: false,
            next: 0,
            t0: 0,
            n: 0,
            tick: 0,
        })
    }

    fn publish(&mut self, target: PenTarget, cycle: &mut Cycle<'_, Note>) {
        let targets = &mut self.targets;
        if cycle.send(|| targets.send(target)).is_err() {
            self.send_failures += 1;
        }
        self.published += 1;
        self.last_tick = Some(target.tick);
    }

    /// Whether the robot side is gone (silent long enough, its publisher gone).
    fn robot_gone(&self, cycle: &mut Cycle<'_, Note>) -> bool {
        let Some(quiet) = self.last_state.map(|t| t.elapsed()) else { return false };
        let gone = avatar_core::lifecycle::peer_gone(quiet, self.silent, self.states.publisher_count());
        if gone {
            cycle.note(Note::RobotGone { silent_s: quiet.as_secs_f64() });
        }
        gone
    }

    /// The source's clock starts at the tick rt-control first reports teleoperation (until then,
    /// calibration and handshake, the source holds its first sample); without a controller (no
    /// feedback publisher), at once.
    fn maybe_start(&mut self, origin_ns: u64) {
        if !self.started {
            let teleoperating =
                std::iter::from_fn(|| self.feedback.try_next()).any(|f| f.phase == Phase::Teleoperation as u32);
            if teleoperating || self.feedback.publisher_count() == 0 {
                self.io.start(origin_ns);
                self.started = true;
            }
        }
    }

    /// A simulated operator: hands it the frame it sees at `tick`.
    fn operator_sees(&mut self, tick: u64, wait: bool, cycle: &mut Cycle<'_, Note>) {
        if let (Some(eyes), Some(op)) = (self.eyes.as_mut(), self.io.operator_mut())
            && let Some(v) = eyes.view_at(tick, wait, cycle)
        {
            op.see(v);
        }
    }

    /// A simulated operator's camera key, sent before the target of the same tick (in lockstep
    /// the planner takes it a frame later, when it is sure to be in).
    fn operator_presses(&mut self, tick: u64, cycle: &mut Cycle<'_, Note>) {
        if let (Some(eyes), Some(op)) = (self.eyes.as_mut(), self.io.operator_mut())
            && let Some(key) = op.take_key()
            && let Some(keys) = eyes.keys.as_mut()
        {
            let _ = cycle.send(|| keys.send(CameraKey { key: key as u32, tick: tick.max(1), ..Default::default() }));
            eyes.keys_sent += 1;
        }
    }

    fn note_the_end(&mut self, time_ns: u64, cycle: &mut Cycle<'_, Note>) {
        self.rejections.report(&self.io, cycle);
        if !self.ended_reported && self.io.finished(time_ns) {
            cycle.note(Note::SourceEnded);
            self.ended_reported = true;
        }
    }
}

impl Task for Tablet {
    const NAME: &'static str = "tablet-io";
    type Note = Note;
    type Summary = TabletIoSummary;

    fn ready_line(&self) -> String {
        format!("source {}, a target every {} ticks ({} Hz)", self.description, self.every, self.rate_hz)
    }

    fn start(&mut self, cycle: &mut Cycle<'_, Note>) {
        self.paper.update(&mut self.calibrations, cycle);
        if !self.paper.calibrated {
            cycle.note(Note::NominalPaper);
        }
        self.t0 = rt::now_ns();
    }

    /// Lockstep: the pen target of the next tick that carries one, answered when its state
    /// arrives. Realtime: the next sample on an absolute CLOCK_MONOTONIC period.
    fn step(&mut self, cycle: &mut Cycle<'_, Note>) -> Flow {
        match self.mode {
            Mode::Lockstep => {
                self.paper.update(&mut self.calibrations, cycle);
                let Some(s) = self.states.wait_for_unless(
                    Duration::from_millis(100),
                    Duration::from_micros(50),
                    |_| true,
                    shutdown::requested,
                ) else {
                    return if self.robot_gone(cycle) { Flow::Stop("the robot side is gone") } else { Flow::Continue };
                };
                self.last_state = Some(Instant::now());
                // The newest multiple of `every` not yet answered (ticks lost in transit are
                // answered by the next one that arrives).
                let k = s.tick / self.every * self.every;
                if k < self.next {
                    return Flow::Continue;
                }
                self.maybe_start(k * self.period_ns);
                let time_ns = k * self.period_ns;
                self.operator_sees(k, true, cycle);
                let target = self.io.step(k, time_ns, &self.paper.t_br_paper);
                self.operator_presses(k, cycle);
                self.publish(target, cycle);
                self.next = k + self.every;
                self.note_the_end(time_ns, cycle);
                if self.limit_ns.is_some_and(|l| time_ns >= l) {
                    return Flow::Stop("the run's duration is over");
                }
                Flow::Continue
            }
            Mode::Realtime => {
                let deadline = self.t0 + self.n * self.sample_ns;
                rt::sleep_until_ns(deadline);
                if shutdown::requested() {
                    return Flow::Continue;
                }
                if self.limit_ns.is_some_and(|l| deadline > self.t0 + l) {
                    return Flow::Stop("the run's duration is over");
                }
                self.paper.update(&mut self.calibrations, cycle);
                if let Some(s) = self.states.latest() {
                    self.tick = s.tick;
                    self.last_state = Some(Instant::now());
                } else if self.robot_gone(cycle) {
                    return Flow::Stop("the robot side is gone");
                }
                self.maybe_start(deadline);
                if let (Some(page), Some(source)) = (self.page.as_mut(), self.io.console_mut()) {
                    while let Some(p) = page.try_next() {
                        source.offer(&p);
                    }
                }
                self.operator_sees(self.tick, false, cycle);
                let target = self.io.step(self.tick, deadline, &self.paper.t_br_paper);
                self.operator_presses(self.tick, cycle);
                self.publish(target, cycle);
                self.note_the_end(deadline, cycle);
                self.n += 1;
                Flow::Continue
            }
        }
    }

    fn stop(self, _ended: Ended, allocations: &CycleAllocations) -> Result<TabletIoSummary, String> {
        Ok(TabletIoSummary {
            samples: self.source_samples,
            duration_s: self.io.source().duration_s(),
            rejected_at_read: self.rejected_at_load,
            rejected_while_streaming: self.io.rejected(),
            rejected: self.rejected_at_load + self.io.rejected(),
            targets_published: self.published,
            last_tick: self.last_tick,
            send_failures: self.send_failures,
            long_gaps: self.long_gaps,
            page: match self.io.source() {
                crate::Source::Console(c) => {
                    let (samples, missing, stale_lifts) = c.counts();
                    Some(PageInput { samples, missing, stale_lifts })
                }
                _ => None,
            },
            operator: match (self.io.source(), &self.eyes) {
                (crate::Source::Operator(o), Some(eyes)) => {
                    let c = o.counts();
                    Some(OperatorInput {
                        speed_m_s: c.speed_m_s,
                        scale: c.scale,
                        nominal_duration_s: o.nominal_duration_s(),
                        steering: o.steers(),
                        keys: c.keys,
                        keys_sent: eyes.keys_sent,
                        episodes: c.episodes,
                        steering_s: c.steering_s,
                        unseen_s: c.unseen_s,
                        max_error_m: c.max_error_m,
                        views_late: eyes.late,
                        invalid_reports: eyes.invalid,
                    })
                }
                _ => None,
            },
            cycle_allocations: allocations.allocations,
            transport_allocations: allocations.transport,
            transport_sends: allocations.sends,
            cycles_counted: allocations.cycles,
        })
    }

    fn done_line(s: &TabletIoSummary) -> String {
        format!(
            "{} targets published (last tick {}), {} samples rejected ({} when the source was read, {} while \
             streaming), {} send failures",
            s.targets_published,
            s.last_tick.map_or("none".to_string(), |t| t.to_string()),
            s.rejected,
            s.rejected_at_read,
            s.rejected_while_streaming,
            s.send_failures
        )
    }
}
