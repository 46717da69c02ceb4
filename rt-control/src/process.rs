//! The `rt-control` process as a task of `avatar_core::runtime`: the torque loop of both arms
//! with its ports, its waits (lockstep: the simulator's tick and the tick's pen and camera
//! targets; realtime: the robot's state, as libfranka's control callback) and what it counts.

use std::time::Duration;

use avatar_core::alloc_count::CycleAllocations;
use avatar_core::config::{Config, Mode};
use avatar_core::histogram::Histogram;
use avatar_core::row_major::to_row_major;
use avatar_core::runtime::{Cycle, Ended, Flow, Task};
use avatar_core::summary::{Percentiles, RtControlSummary};
use avatar_core::{rt, shutdown};
use robot_model::Model;
use shm_types::ipc::{Ipc, Reader, Writer};
use shm_types::services::{
    CAMERA_REPORT, CAMERA_TARGET, CONTROLLER_FEEDBACK, PAPER_CALIBRATION, PEN_TARGET, ROBOT_STATE, TORQUE_COMMAND,
};
use shm_types::{
    CAMERA_ARM, CameraReport, CameraTarget, ControllerFeedback, DRAWING_ARM, PaperCalibration, PenTarget, Phase,
    RobotMode, RobotState, TorqueCommand, Validate, ValidationError,
};

use crate::fci_link::{ArmLinkConfig, FciArms, LinkError};
use crate::{ArmMeasurement, LoopConfig, LoopInput, PenTargetIn, TorqueLoop};
use fci::wire::ERROR_COUNT;

/// How long the robot side may stay silent before the loop ends.
const ROBOT_SILENT: Duration = Duration::from_secs(3);

/// What the loop says while it runs: pushed in the cycle (no formatting, no I/O there), written by
/// the event log's own thread.
#[derive(Debug, Clone, Copy)]
pub enum Note {
    StateRejected {
        tick: u64,
        error: ValidationError,
    },
    PenTargetInvalid {
        tick: u64,
        error: ValidationError,
    },
    NoCameraTarget {
        tick: u64,
        waited_ms: u64,
    },
    CameraTargetsBack {
        tick: u64,
    },
    NoCameraFrame {
        tick: u64,
        waited_ms: u64,
    },
    CameraFramesBack {
        tick: u64,
    },
    CameraTargetInvalid {
        tick: u64,
        error: ValidationError,
    },
    PenTargetRejected {
        tick: u64,
        reason: &'static str,
    },
    Calibrated {
        points: usize,
        rms_residual_m: f64,
    },
    Phase {
        tick: u64,
        phase: Phase,
    },
    /// The drawing arm's FCI motion was aborted by the robot's reflex (its `reflex_reason` bits).
    Reflex {
        tick: u64,
        reasons: [bool; ERROR_COUNT],
    },
    /// The drawing arm's FCI connection failed (its error is in the summary).
    LinkLost {
        tick: u64,
    },
    /// The camera arm's FCI thread ended with an error.
    CameraLinkFailed {
        tick: u64,
    },
}

impl std::fmt::Display for Note {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::StateRejected { tick, error } => write!(f, "robot state of tick {tick} rejected: {error}"),
            Self::PenTargetInvalid { tick, error } => write!(f, "pen target of tick {tick} rejected: {error}"),
            Self::NoCameraTarget { tick, waited_ms } => write!(
                f,
                "tick {tick}: no camera target within {waited_ms} ms; the camera holds and the loop goes on without waiting for the planner"
            ),
            Self::CameraTargetsBack { tick } => write!(f, "tick {tick}: camera targets are back"),
            Self::NoCameraFrame { tick, waited_ms } => write!(
                f,
                "tick {tick}: the camera rendered no frame within {waited_ms} ms; the loop goes on without waiting for it"
            ),
            Self::CameraFramesBack { tick } => write!(f, "tick {tick}: camera frames are back"),
            Self::CameraTargetInvalid { tick, error } => write!(f, "camera target of tick {tick} rejected: {error}"),
            Self::PenTargetRejected { tick, reason } => {
                write!(f, "tick {tick}: pen target rejected ({reason}); keeping the last good one")
            }
            Self::Calibrated { points, rms_residual_m } => {
                write!(f, "paper calibrated from {points} touches, rms residual {:.3} mm", rms_residual_m * 1e3)
            }
            Self::Phase { tick, phase } => write!(f, "tick {tick}: phase {}", phase.as_str()),
            Self::Reflex { tick, reasons } => write!(
                f,
                "tick {tick}: the drawing arm's motion was aborted by the robot's reflex: {}",
                fci::ErrorNames(&reasons)
            ),
            Self::LinkLost { tick } => {
                write!(f, "after tick {tick}: the drawing arm's FCI connection failed; ending the run")
            }
            Self::CameraLinkFailed { tick } => write!(
                f,
                "tick {tick}: the camera arm's FCI connection ended with an error (printed at the end); the camera arm is no longer driven"
            ),
        }
    }
}

/// The torque loop as a task of the runtime: its ports, the loop, and what it counts.
pub struct Controller {
    mode: Mode,
    period_us: u64,
    /// Ticks per pen target, per camera frame; the control period, s.
    every: u64,
    frame_ticks: u64,
    dt: f64,
    /// Lockstep: how long to wait for a pen target, for a camera target.
    timeout: Duration,
    camera_wait: Duration,
    tl: TorqueLoop,
    _ipc: Ipc,
    states: Reader<RobotState>,
    targets: Reader<PenTarget>,
    camera_targets: Reader<CameraTarget>,
    commands: Writer<TorqueCommand>,
    feedback: Writer<ControllerFeedback>,
    calibration: Writer<PaperCalibration>,
    compute: Histogram,
    wakeup: Histogram,
    /// The retimer's lag behind the operator in teleoperation: us recorded as ns, so that the
    /// summary's "us" read as ms (1 % resolution, up to 10 s).
    lag: Histogram,
    /// How far the shaped goal was from the retimed target while pressing: nm recorded as ns, the
    /// summary's "us" read as um (0.1 um resolution to 0.1 mm, 1 % above, up to 50 mm).
    shaper_lag: Histogram,
    phase_ticks: [u64; 6],
    last_phase: Option<Phase>,
    invalid_messages: u64,
    target_waits_timed_out: u64,
    last_rejection_print: Option<u64>,
    /// Lockstep: wait for each camera frame's target while a planner answers; after one that did
    /// not come in time, go on without waiting until targets arrive again.
    planner_answering: bool,
    camera_waits_timed_out: u64,
    camera_held_ticks: u64,
    view: ViewPacing,
    expected_tick: Option<u64>,
    last_wakeup_ns: u64,
    ticks: u64,
    /// The arms on FCI (`[arms.*] robot = "fci"`); the others stay on shared memory.
    fci: Option<FciArms>,
    fci_started: bool,
    camera_link_failed: bool,
    /// The camera arm's state until its FCI thread sends one: braked at its start.
    camera_q_start: [f64; 7],
    period_ns: u64,
}

/// Lockstep: the camera process renders every camera frame, slower than the rest of the stack
/// runs; the stack runs at most `lead_ticks` ahead of the camera's last frame, so the camera
/// misses none (its inputs stay in their buffers). A camera that does not answer within `wait`
/// is not waited for again until its frames come back. Without a camera process, no wait.
struct ViewPacing {
    reports: Reader<CameraReport>,
    lead_ticks: u64,
    wait: Duration,
    last_tick: Option<u64>,
    answering: bool,
    waits_timed_out: u64,
}

impl ViewPacing {
    fn pace(&mut self, k: u64, cycle: &mut Cycle<'_, Note>) {
        while let Some(r) = self.reports.try_next() {
            self.last_tick = Some(r.tick);
            if !self.answering {
                self.answering = true;
                cycle.note(Note::CameraFramesBack { tick: k });
            }
        }
        let Some(need) = k.checked_sub(self.lead_ticks) else { return };
        if !self.answering || self.last_tick.is_some_and(|t| t >= need) || self.reports.publisher_count() == 0 {
            return;
        }
        match self.reports.wait_for_unless(
            self.wait,
            Duration::from_micros(50),
            |r| r.tick >= need,
            shutdown::requested,
        ) {
            Some(r) => self.last_tick = Some(r.tick),
            None if !shutdown::requested() => {
                self.answering = false;
                self.waits_timed_out += 1;
                cycle.note(Note::NoCameraFrame { tick: k, waited_ms: self.wait.as_millis() as u64 });
            }
            None => {}
        }
    }
}

impl Controller {
    /// The loop and every port, before anything real-time.
    pub fn new(cfg: &Config, mode: Mode, run_id: &str) -> Result<Self, String> {
        let model = Model::from_urdf(&cfg.robot.urdf).map_err(|e| e.to_string())?;
        cfg.check_start_within(&model.position_limits()).map_err(|e| e.to_string())?;
        let flange = model
            .frame_id(&cfg.robot.flange_frame)
            .ok_or_else(|| format!("robot.flange_frame '{}' is not in the URDF", cfg.robot.flange_frame))?;
        let lc = LoopConfig::from_config(cfg);
        let (every, dt) = (lc.target_period_ticks as u64, lc.dt);
        let fci = fci_arms(cfg, mode, &model)?;
        let tl = TorqueLoop::new(model, flange, lc).map_err(|e| format!("{e:?}"))?;
        let ipc = Ipc::new(run_id, "rt-control").map_err(|e| e.to_string())?;
        let port = |e: shm_types::ipc::IpcError| e.to_string();
        let view_reports = ipc.reader(&CAMERA_REPORT).map_err(port)?;
        Ok(Self {
            mode,
            period_us: cfg.run.period_us,
            every,
            frame_ticks: cfg.planner.frame_ticks,
            dt,
            timeout: Duration::from_millis(cfg.run.lockstep_timeout_ms),
            camera_wait: Duration::from_millis(cfg.planner.lockstep_wait_ms),
            tl,
            states: ipc.reader(&ROBOT_STATE).map_err(port)?,
            targets: ipc.reader(&PEN_TARGET).map_err(port)?,
            camera_targets: ipc.reader(&CAMERA_TARGET).map_err(port)?,
            commands: ipc.writer(&TORQUE_COMMAND).map_err(port)?,
            feedback: ipc.writer(&CONTROLLER_FEEDBACK).map_err(port)?,
            calibration: ipc.writer(&PAPER_CALIBRATION).map_err(port)?,
            _ipc: ipc,
            compute: Histogram::new(10_000),
            wakeup: Histogram::new(10_000),
            lag: Histogram::new(10_000),
            shaper_lag: Histogram::new(50_000),
            phase_ticks: [0; 6],
            last_phase: None,
            invalid_messages: 0,
            target_waits_timed_out: 0,
            last_rejection_print: None,
            planner_answering: true,
            camera_waits_timed_out: 0,
            camera_held_ticks: 0,
            view: ViewPacing {
                reports: view_reports,
                lead_ticks: cfg.camera.lockstep_lead_frames * cfg.planner.frame_ticks,
                wait: Duration::from_millis(cfg.camera.lockstep_wait_ms),
                last_tick: None,
                answering: true,
                waits_timed_out: 0,
            },
            expected_tick: None,
            last_wakeup_ns: 0,
            ticks: 0,
            fci,
            fci_started: false,
            camera_link_failed: false,
            camera_q_start: cfg.scene.camera_arm.q_start,
            period_ns: cfg.run.period_us * 1000,
        })
    }
}

/// The arms the config puts on FCI, connected and checked (realtime only: the robot is the clock).
fn fci_arms(cfg: &Config, mode: Mode, model: &Model) -> Result<Option<FciArms>, String> {
    use avatar_core::config::RobotBackend;
    if !cfg.arms.any_fci() {
        return Ok(None);
    }
    if mode != Mode::Realtime {
        return Err("an arm on FCI ([arms] robot = \"fci\") runs in realtime only (--mode realtime): the robot's 1 kHz clock paces the loop".into());
    }
    let link = |name: &'static str, a: &avatar_core::config::ArmRobotConfig| {
        (a.robot == RobotBackend::Fci).then_some(ArmLinkConfig {
            name,
            address: a.address,
            error_recovery: cfg.control.fci_error_recovery,
            conditioning: fci::TorqueConditioning { cutoff_hz: a.cutoff_hz, limit_rate: a.limit_rate },
        })
    };
    let rt_req = cfg.control.process.rt_request(mode);
    FciArms::open(link("drawing", &cfg.arms.drawing), link("camera", &cfg.arms.camera), model, rt_req).map(Some)
}

impl Task for Controller {
    const NAME: &'static str = "rt-control";
    type Note = Note;
    type Summary = RtControlSummary;

    fn ready_line(&self) -> String {
        format!(
            "pen targets followed {} ms behind the operator (lookahead)",
            self.tl.lookahead_ticks() * self.period_us / 1000
        )
    }

    /// The torque motions of the arms on FCI start with the loop.
    fn start(&mut self, _cycle: &mut Cycle<'_, Note>) {
        if let Some(f) = &mut self.fci {
            match f.start() {
                Ok(()) => self.fci_started = true,
                Err(e) => eprintln!("rt-control: {e}"),
            }
        }
    }

    /// One tick: the state, the targets, the laws, the feedback and the command.
    fn step(&mut self, cycle: &mut Cycle<'_, Note>) -> Flow {
        if self.fci.is_some() && !self.fci_started {
            return Flow::Stop("torque control over FCI did not start");
        }
        let (mode, every, dt, timeout, frame_ticks, camera_wait) =
            (self.mode, self.every, self.dt, self.timeout, self.frame_ticks, self.camera_wait);
        let Self {
            tl,
            states,
            targets,
            camera_targets,
            commands,
            feedback,
            calibration,
            compute,
            wakeup,
            lag,
            shaper_lag,
            phase_ticks,
            last_phase,
            invalid_messages,
            target_waits_timed_out,
            last_rejection_print,
            planner_answering,
            camera_waits_timed_out,
            camera_held_ticks,
            view,
            expected_tick,
            last_wakeup_ns,
            ticks,
            fci,
            camera_link_failed,
            camera_q_start,
            period_ns,
            ..
        } = self;
        // The next state: in lockstep the one after the last answered; in realtime the newest.
        let state = match mode {
            // The drawing arm on FCI: its robot's next state paces the loop; the camera arm's is
            // its own connection's newest, or the simulator's.
            Mode::Realtime if fci.as_ref().is_some_and(FciArms::drives_drawing) => {
                let f = fci.as_mut().expect("checked");
                let (drawing, tick) = match f.next_drawing() {
                    Ok(s) => s,
                    Err(LinkError::Reflex(reasons)) => {
                        cycle.note(Note::Reflex { tick: expected_tick.unwrap_or(0), reasons });
                        return Flow::Stop("the drawing arm stopped (a reflex)");
                    }
                    Err(LinkError::Lost) => {
                        cycle.note(Note::LinkLost { tick: expected_tick.unwrap_or(0) });
                        return Flow::Stop("the drawing arm's FCI connection failed");
                    }
                };
                // The camera arm on FCI replaces this below, once its thread has a state.
                let braked = shm_types::ArmState { q: *camera_q_start, ..Default::default() };
                let camera = states.latest().map_or(braked, |s| s.arms[CAMERA_ARM]);
                Some(RobotState {
                    header: Default::default(),
                    tick,
                    time_ns: tick * *period_ns,
                    arms: [drawing, camera],
                })
            }
            Mode::Lockstep => states.wait_for_unless(
                ROBOT_SILENT,
                Duration::from_micros(50),
                |s| expected_tick.is_none_or(|k| s.tick >= k),
                shutdown::requested,
            ),
            // Paced by the robot, as libfranka's control callback is: sleep until a state newer
            // than the last answered arrives and answer the newest (the older ones' ticks are
            // gone). The robot gives each state one period; the answer goes out within the
            // cycle's compute time of the state's arrival.
            Mode::Realtime => {
                let s = states.wait_for_unless(
                    ROBOT_SILENT,
                    Duration::ZERO,
                    |s| expected_tick.is_none_or(|k| s.tick >= k),
                    shutdown::requested,
                );
                s.map(|first| {
                    let newest = states.latest().filter(|n| n.tick > first.tick).unwrap_or(first);
                    *last_wakeup_ns = rt::now_ns().saturating_sub(newest.header.stamp_ns);
                    wakeup.record_ns(*last_wakeup_ns);
                    newest
                })
            }
        };
        let Some(mut state) = state else {
            return if shutdown::requested() { Flow::Continue } else { Flow::Stop("the robot side went silent") };
        };
        if let Some(c) = fci.as_mut().and_then(FciArms::camera_state) {
            state.arms[CAMERA_ARM] = c;
        }
        if !*camera_link_failed && fci.as_ref().is_some_and(FciArms::camera_failed) {
            *camera_link_failed = true;
            cycle.note(Note::CameraLinkFailed { tick: state.tick });
        }
        if let Err(error) = state.validate() {
            *invalid_messages += 1;
            cycle.note(Note::StateRejected { tick: state.tick, error });
            return Flow::Continue;
        }
        let k = state.tick;
        if state.arms[DRAWING_ARM].robot_mode() == RobotMode::Stopped {
            return Flow::Stop("the drawing arm stopped");
        }
        // The pen target for this tick: waited for in lockstep (deterministic), the newest in
        // realtime.
        let mut target: Option<PenTarget> = None;
        match mode {
            Mode::Lockstep if k % every == 0 => {
                target =
                    targets.wait_for_unless(timeout, Duration::from_micros(50), |t| t.tick >= k, shutdown::requested);
                if target.is_none() {
                    *target_waits_timed_out += 1;
                }
            }
            Mode::Lockstep => {}
            Mode::Realtime => target = targets.latest(),
        }
        let target_in = match target {
            Some(t) => match t.validate() {
                Ok(()) => Some(PenTargetIn {
                    t_br_pen: t.t_br_pen,
                    force_n: t.force_n,
                    pen_down: t.pen_down == 1,
                    sample_ns: t.sample.time_ns,
                    hold: t.hold == 1,
                }),
                Err(error) => {
                    *invalid_messages += 1;
                    cycle.note(Note::PenTargetInvalid { tick: t.tick, error });
                    None
                }
            },
            None => None,
        };
        // The camera arm's target: in lockstep, waited for on each camera frame's tick while the
        // planner answers (so runs repeat exactly); otherwise the newest.
        let camera_msg = match mode {
            Mode::Lockstep if k % frame_ticks == 0 && *planner_answering => {
                let t = camera_targets.wait_for_unless(
                    camera_wait,
                    Duration::from_micros(50),
                    |t| t.tick >= k,
                    shutdown::requested,
                );
                if t.is_none() && !shutdown::requested() {
                    *planner_answering = false;
                    *camera_waits_timed_out += 1;
                    cycle.note(Note::NoCameraTarget { tick: k, waited_ms: camera_wait.as_millis() as u64 });
                }
                t
            }
            _ => {
                let t = camera_targets.latest();
                if t.is_some() && !*planner_answering {
                    *planner_answering = true;
                    cycle.note(Note::CameraTargetsBack { tick: k });
                }
                t
            }
        };
        if !*planner_answering {
            *camera_held_ticks += 1;
        }
        if mode == Mode::Lockstep && k % frame_ticks == 0 {
            view.pace(k, cycle);
        }
        let camera_target = match camera_msg {
            Some(t) if t.valid == 1 => match t.validate() {
                Ok(()) => Some(t.q_d),
                Err(error) => {
                    *invalid_messages += 1;
                    cycle.note(Note::CameraTargetInvalid { tick: t.tick, error });
                    None
                }
            },
            _ => None,
        };
        let d = &state.arms[DRAWING_ARM];
        let c = &state.arms[CAMERA_ARM];
        // Compute time starts once the inputs are in (the lockstep wait for a target is not work).
        let t_compute = rt::now_ns();
        let out = tl.step(&LoopInput {
            tick: k,
            drawing: ArmMeasurement { q: d.q, dq: d.dq, f_ext_hat: d.o_f_ext_hat_k },
            camera_q: c.q,
            camera_dq: c.dq,
            target: target_in,
            camera_target,
        });
        if let Some(r) = out.rejected
            && last_rejection_print.is_none_or(|t| k >= t + 1000)
        {
            cycle.note(Note::PenTargetRejected { tick: k, reason: r.as_str() });
            *last_rejection_print = Some(k);
        }
        if let Some(cal) = out.calibrated {
            let msg = PaperCalibration {
                t_br_paper: to_row_major(&cal.t_br_paper),
                rms_residual_m: cal.fit.rms_residual_m,
                points: cal.points as u32,
                valid: 1,
                ..Default::default()
            };
            let _ = cycle.send(|| calibration.send(msg));
            cycle.note(Note::Calibrated { points: cal.points, rms_residual_m: cal.fit.rms_residual_m });
        }
        let phase = out.phase;
        if *last_phase != Some(phase) {
            cycle.note(Note::Phase { tick: k, phase });
            *last_phase = Some(phase);
        }
        phase_ticks[phase as usize] += 1;
        let compute_ns = rt::now_ns() - t_compute;
        let fb = ControllerFeedback {
            tick: k,
            phase: phase as u32,
            contact: (out.force_n > crate::drawing::CONTACT_FORCE_N) as u32,
            p_br_pen: out.pen.translation.vector.into(),
            p_br_pen_d: out.goal.pose.translation.vector.into(),
            q_br_pen: out.pen.rotation.coords.into(),
            q_br_pen_d: out.goal.pose.rotation.coords.into(),
            force_n: out.force_n,
            force_d_n: if out.goal.pen_down { out.goal.force_n } else { 0.0 },
            tank_energy_j: out.tank_energy_j,
            cycle_compute_ns: compute_ns,
            // Realtime: how long after the robot sent the state this cycle woke.
            wakeup_latency_ns: *last_wakeup_ns,
            rejected_inputs: out.rejected_total + *invalid_messages,
            followed_tick: if out.phase == Phase::Teleoperation { tl.retimer().followed_tick() } else { 0 },
            followed_sample_ns: if out.phase == Phase::Teleoperation { tl.retimer().followed_sample_ns() } else { 0 },
            ..Default::default()
        };
        // An arm on FCI: its answer goes out first, the robot's deadline is the tightest.
        if let Some(f) = fci.as_mut() {
            f.send(&out.tau_drawing, &out.tau_camera);
        }
        // Feedback first: it must be in every reader's buffer before the next state exists.
        let _ = cycle.send(|| feedback.send(fb));
        let cmd =
            TorqueCommand { tick: k, tau_d: [out.tau_drawing, out.tau_camera], enabled: [1, 1], ..Default::default() };
        let _ = cycle.send(|| commands.send(cmd));
        compute.record_ns(compute_ns);
        if out.phase == Phase::Teleoperation {
            lag.record_ns((tl.retimer().lag_ticks(k) * dt * 1e6) as u64);
            if out.goal.pen_down {
                shaper_lag.record_ns((tl.shaper_lag_m() * 1e9) as u64);
            }
        }
        *expected_tick = Some(k + 1);
        *ticks += 1;
        Flow::Continue
    }

    fn stop(mut self, ended: Ended, allocations: &CycleAllocations) -> Result<RtControlSummary, String> {
        // The arms on FCI first: their robots' states keep coming and want answers.
        let robot_errors = self.fci.as_mut().map(FciArms::finish).unwrap_or_default();
        for e in &robot_errors {
            eprintln!("rt-control: {e}");
        }
        {
            // End the control session as libfranka does when a motion finishes: answer the next
            // state with both arms disabled, so that the robot brakes and goes idle instead of
            // counting the commands that stop coming as lost (and, after 20, stopping the arms
            // with a communication_constraints_violation the run did not have). However the loop
            // ended: when the drawing arm stopped on a reflex, the camera arm, still in its
            // session, was left without commands and stopped too; one arm's reflex must not cost
            // the other its commands. (A silent robot side answers nothing within the wait, and
            // nothing is sent.)
            let expected = self.expected_tick;
            let next = self.states.wait_for_unless(
                Duration::from_millis(100),
                Duration::ZERO,
                |s| expected.is_none_or(|k| s.tick >= k),
                || false,
            );
            if let Some(first) = next {
                let s = self.states.latest().filter(|n| n.tick > first.tick).unwrap_or(first);
                let _ = self.commands.send(TorqueCommand { tick: s.tick, enabled: [0, 0], ..Default::default() });
            }
        }
        // The last word on the feedback topic: stopped.
        let _ = self.feedback.send(ControllerFeedback {
            tick: self.expected_tick.unwrap_or(0),
            phase: Phase::Stopped as u32,
            rejected_inputs: self.tl.guard().total_rejections() + self.invalid_messages,
            ..Default::default()
        });
        eprintln!("rt-control: phase stopped ({})", ended.as_str());
        self.phase_ticks[Phase::Stopped as usize] += 1;
        let tl = &self.tl;
        let phases =
            [Phase::Idle, Phase::Calibration, Phase::Handshake, Phase::Teleoperation, Phase::PenUpHold, Phase::Stopped];
        Ok(RtControlSummary {
            ticks: self.ticks,
            ended: ended.as_str().to_string(),
            phase_ticks: phases.iter().map(|p| (p.as_str().to_string(), self.phase_ticks[*p as usize])).collect(),
            rejected_inputs: tl.guard().total_rejections() + self.invalid_messages,
            invalid_messages: self.invalid_messages,
            target_waits_timed_out: self.target_waits_timed_out,
            camera_waits_timed_out: self.camera_waits_timed_out,
            view_waits_timed_out: self.view.waits_timed_out,
            camera_held_ticks: self.camera_held_ticks,
            lookahead_ticks: tl.lookahead_ticks(),
            shaper_failures: tl.shaper().failures(),
            retimed_lag_ms: self.lag.summary().into(),
            retimer_skipped_targets: tl.retimer().skipped(),
            shaper_lag_pressing_mm: Percentiles::scaled(self.shaper_lag.summary(), 1e-3),
            retimer_holds_expired: tl.retimer().holds_expired(),
            cycle_compute_us: self.compute.summary().into(),
            wakeup_latency_us: self.wakeup.summary().into(),
            wakeup_histogram_us: if self.mode == Mode::Realtime { self.wakeup.bins_us() } else { Vec::new() },
            robot_errors,
            cycle_allocations: allocations.allocations,
            transport_allocations: allocations.transport,
            transport_sends: allocations.sends,
            cycles_counted: allocations.cycles,
        })
    }

    fn done_line(s: &RtControlSummary) -> String {
        format!(
            "{} ticks, {}; cycle compute p50 {:.1} us, p99 {:.1} us",
            s.ticks, s.ended, s.cycle_compute_us.p50, s.cycle_compute_us.p99
        )
    }
}
