//! `avatar draw`: the whole stack draws a shape or a recording in simulation.
//!
//! Starts `sim`, `planner`, `rt-control` and `tablet-io` in that order (each waits for the
//! previous one's ready line), records every topic into `log.mcap` while it runs, decides when the
//! drawing is over (the pen out of the tablet's range, or up for two seconds after drawing), stops
//! the processes in reverse order and writes `drawing.png`, `metrics.json` and a summary.
//!
//! The planner runs in every camera condition (`--camera st|te|au`): it publishes the camera
//! target and, every frame, the viewpoint quality of the camera's measured pose. If it dies
//! during the run it is started again (the drawing goes on, the camera holds meanwhile); any other
//! child's death stops the run.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use avatar_core::config::{Config, Mode};
use avatar_core::shutdown;
use nalgebra::{Isometry3, Vector3};
use serde_json::json;
use shm_types::buttons::IN_RANGE;
use shm_types::ipc::{BlobReader, Ipc, Reader};
use shm_types::services::{
    CAMERA_REPORT, CAMERA_TARGET, CONSOLE_PEN, CONTROLLER_FEEDBACK, PAPER_CALIBRATION, PEN_TARGET, ROBOT_STATE,
    SIM_TRUTH, VIDEO, VIEWPOINT,
};
use shm_types::{
    CameraCondition, CameraReport, CameraTarget, ConsolePen, ControllerFeedback, PaperCalibration, PenTarget, Phase,
    RobotState, SimTruth, StopReason, VideoHeader, ViewpointReport, WireBytes,
};

use crate::children::{Stack, clean_dead_nodes, describe, sibling};
use crate::foxglove_topics::FoxgloveTopics;
use crate::metrics::{arm_name, reason_name, stopped_arms};
use crate::run_log::{Raw, RunLog};

/// Whether a `PenTarget::source` is live (2 a tablet, 3 the page): its sample carries its own
/// time. (4, the simulated operator, is made for its tick, as a shape or a recording is.)
fn live_source(source: u32) -> bool {
    matches!(source, 2 | 3)
}
/// The drawing is over once the pen has been up this long after drawing, s.
const PEN_UP_DONE_S: f64 = 2.0;
/// ... or out of the tablet's range this long, s.
const OUT_OF_RANGE_DONE_S: f64 = 0.5;
/// The simulator's cap on simulated time is the source's own duration (from `tablet-io
/// --check`) plus this allowance before the drawing starts (calibration and handshake take about
/// 20 s of simulated time; the rest is headroom)...
const START_ALLOWANCE_S: f64 = 60.0;
/// ... plus this margin after it (the 2 s pen-up end and the stop).
const END_MARGIN_S: f64 = 10.0;
/// The planner, and the camera process, are each started again at most this many times in a run.
const MAX_RESTARTS: u32 = 5;

pub(crate) fn pose(m: &[f64; 16]) -> Isometry3<f64> {
    avatar_core::row_major::from_row_major(m).unwrap_or_else(|_| Isometry3::identity())
}

/// A point of the pen tip at a tick (m; the frame is the holder's to say).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct TimedPoint {
    pub(crate) tick: u64,
    pub(crate) p: Vector3<f64>,
}

/// One `sim/truth` sample, as the metrics use it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Truth {
    pub(crate) tick: u64,
    pub(crate) in_contact: bool,
    pub(crate) inking: bool,
    /// The pen's normal force, N.
    pub(crate) normal_force_n: f64,
    /// The pen tip in the world, m.
    pub(crate) tip_w: Vector3<f64>,
}

/// One teleoperation target: at the operator's tick, the tip in `bR`, m.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct OperatorTarget {
    pub(crate) tick: u64,
    pub(crate) tip_br: Vector3<f64>,
    pub(crate) pen_down: bool,
}

/// The shaped goal rt-control followed at a robot tick (its feedback).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct FollowedGoal {
    pub(crate) tick: u64,
    /// The goal's tip in `bR`, m.
    pub(crate) tip_br: Vector3<f64>,
    /// A pen-down goal (a desired normal force).
    pub(crate) pressing: bool,
    /// The operator's tick it follows (0 where rt-control reported none).
    pub(crate) operator_tick: u64,
}

/// What the recorder keeps for the metrics.
#[derive(Default)]
pub(crate) struct Track {
    /// The operator draws live on the console's page: the drawing is over when they say so, not
    /// when the pen has been up or away for a while (a person thinks between strokes).
    pub(crate) live: bool,
    /// Page samples logged.
    pub(crate) page_samples: u64,
    /// Live targets (a tablet, the page): the first one's `tick - sample tick`, the base of their
    /// operator ticks.
    pub(crate) live_offset: Option<i64>,
    /// Live: the last (robot tick, operator tick) rt-control reported following.
    pub(crate) last_followed: Option<(u64, u64)>,
    pub(crate) teleop_start_tick: Option<u64>,
    /// The operator's tick at which the drawing was over (pen up or away long enough).
    pub(crate) operator_done_tick: Option<u64>,
    /// The robot's tick at which rt-control's clock reached that point: the drawing is done.
    pub(crate) done_tick: Option<u64>,
    pub(crate) drew: bool,
    pub(crate) last_pen_down_tick: u64,
    pub(crate) out_of_range_since: Option<u64>,
    /// Every SimTruth.
    pub(crate) truths: Vec<Truth>,
    /// Desired normal force of each tick's command (from the feedback), indexed by tick.
    pub(crate) force_d: Vec<f64>,
    /// Whether each tick's pen target (held between targets) was pen down, indexed by tick.
    pub(crate) target_down: Vec<bool>,
    pub(crate) calibration: Option<PaperCalibration>,
    pub(crate) last_state: Option<RobotState>,
    pub(crate) last_feedback: Option<ControllerFeedback>,
    pub(crate) phase: Option<Phase>,
    pub(crate) gaps: u64,
    pub(crate) last_ticks: [Option<u64>; 3],
    /// Every viewpoint report, in arrival order.
    pub(crate) viewpoints: Vec<ViewpointReport>,
    /// Camera targets received.
    pub(crate) camera_targets: u64,
    /// Every camera process frame's report, in arrival order.
    pub(crate) camera_frames: Vec<CameraReport>,
    /// H.264 access units logged.
    pub(crate) video_frames: u64,
    /// Every teleoperation target; the pen-down ones are the commanded path the drawing is
    /// measured against.
    pub(crate) operator: Vec<OperatorTarget>,
    /// The shaped goal rt-control followed each tick.
    pub(crate) goals: Vec<FollowedGoal>,
}

/// After a pen-up target the tip needs a moment to leave the paper; ink within this many ticks
/// is the lift itself, not drawing with the pen up.
pub(crate) const PEN_UP_GRACE_TICKS: u64 = 150;

/// Reserves room for `n` more elements of `v` and writes it (the pages are touched now, so the
/// process's resident memory does not grow while the run goes).
fn prefault<T: Default>(v: &mut Vec<T>, n: usize) {
    v.reserve_exact(n);
    for x in v.spare_capacity_mut() {
        x.write(T::default());
    }
}

impl Track {
    /// A track with room for a whole run of at most `max_s` simulated seconds (the simulator's
    /// cap) at `period_ns` per tick, `target_period` ticks per tablet target and `frame_ticks` per
    /// camera frame, all of it allocated and written before the run starts: the recorder's memory
    /// stays flat while the run goes (bounded by the cap, about 110 bytes a tick).
    pub(crate) fn for_run(max_s: f64, period_ns: u64, target_period: u64, frame_ticks: u64) -> Self {
        let ticks = (max_s * 1e9 / period_ns.max(1) as f64).ceil() as usize + 1;
        let mut t = Self::default();
        prefault(&mut t.truths, ticks);
        prefault(&mut t.force_d, ticks);
        prefault(&mut t.target_down, ticks);
        prefault(&mut t.goals, ticks);
        prefault(&mut t.operator, ticks / target_period.max(1) as usize + 1);
        prefault(&mut t.viewpoints, ticks / frame_ticks.max(1) as usize + 1);
        prefault(&mut t.camera_frames, ticks / frame_ticks.max(1) as usize + 1);
        t
    }

    /// A live target's operator tick: its sample time `sample_ns` on the ticks of the first live
    /// target (which arrived at `tick`).
    fn live_tick(&mut self, sample_ns: u64, tick: u64, period_ns: u64) -> u64 {
        let sample_tick = (sample_ns / period_ns) as i64;
        let base = *self.live_offset.get_or_insert(tick as i64 - sample_tick);
        (sample_tick + base).max(0) as u64
    }

    fn note_tick(&mut self, topic: usize, tick: u64, step: u64) {
        if let Some(t) = self.last_ticks[topic]
            && tick > t + step
        {
            self.gaps += (tick - t) / step - 1;
        }
        self.last_ticks[topic] = Some(tick);
    }
}

struct Recorder {
    log: RunLog,
    foxglove: FoxgloveTopics,
    states: Reader<RobotState>,
    truths: Reader<SimTruth>,
    targets: Reader<PenTarget>,
    feedback: Reader<ControllerFeedback>,
    calibrations: Reader<PaperCalibration>,
    camera_targets: Reader<CameraTarget>,
    viewpoints: Reader<ViewpointReport>,
    camera_reports: Reader<CameraReport>,
    video: BlobReader<VideoHeader>,
    console_pens: Reader<ConsolePen>,
    period_ns: u64,
}

impl Recorder {
    fn new(ipc: &Ipc, path: &Path, cfg: &Config) -> Result<Self, String> {
        let reader = |e: shm_types::ipc::IpcError| e.to_string();
        let period_ns = cfg.run.period_us * 1000;
        let mut log = RunLog::create(path, period_ns)?;
        Ok(Self {
            foxglove: FoxgloveTopics::new(&mut log, cfg)?,
            log,
            states: ipc.reader(&ROBOT_STATE).map_err(reader)?,
            truths: ipc.reader(&SIM_TRUTH).map_err(reader)?,
            targets: ipc.reader(&PEN_TARGET).map_err(reader)?,
            feedback: ipc.reader(&CONTROLLER_FEEDBACK).map_err(reader)?,
            calibrations: ipc.reader(&PAPER_CALIBRATION).map_err(reader)?,
            camera_targets: ipc.reader(&CAMERA_TARGET).map_err(reader)?,
            viewpoints: ipc.reader(&VIEWPOINT).map_err(reader)?,
            camera_reports: ipc.reader(&CAMERA_REPORT).map_err(reader)?,
            video: ipc.blob_reader(&VIDEO).map_err(reader)?,
            console_pens: ipc.reader(&CONSOLE_PEN).map_err(reader)?,
            period_ns,
        })
    }

    /// Closes the log.
    fn finish(self) -> Result<(), String> {
        self.log.finish()
    }

    /// Drains every topic; returns how many messages were recorded.
    fn poll(&mut self, t: &mut Track) -> Result<usize, String> {
        let mut n = 0;
        while let Some(r) = self.camera_reports.try_next() {
            self.log.record(Raw::CameraReport, r.tick, r.wire_bytes())?;
            self.foxglove.camera_view(&mut self.log, &r)?;
            t.camera_frames.push(r);
            n += 1;
        }
        let (log, foxglove) = (&mut self.log, &mut self.foxglove);
        while let Some(r) = self.video.try_next(|h, bytes| {
            t.video_frames += 1;
            foxglove.video(log, h, bytes)
        }) {
            r?;
            n += 1;
        }
        while let Some(s) = self.states.try_next() {
            self.log.record(Raw::State, s.tick, s.wire_bytes())?;
            self.foxglove.state(&mut self.log, &s)?;
            t.note_tick(0, s.tick, 1);
            t.last_state = Some(s);
            n += 1;
        }
        while let Some(f) = self.feedback.try_next() {
            self.log.record(Raw::Feedback, f.tick, f.wire_bytes())?;
            self.foxglove.feedback(&mut self.log, &f)?;
            t.note_tick(1, f.tick, 1);
            let phase = Phase::from_u32(f.phase);
            if phase == Some(Phase::Teleoperation) && t.teleop_start_tick.is_none() {
                t.teleop_start_tick = Some(f.tick);
            }
            t.phase = phase;
            t.last_feedback = Some(f);
            let k = f.tick as usize;
            if t.force_d.len() <= k {
                t.force_d.resize(k + 1, 0.0);
            }
            t.force_d[k] = f.force_d_n;
            // The operator's time followed, on the targets' ticks (live: from its sample time;
            // while rt-control follows none, lifting and holding after a lost stream or reaching
            // the next target, it runs on from the last on the robot's clock, in the same basis).
            let followed = match (t.live_offset, t.last_followed) {
                (Some(base), _) if f.followed_sample_ns > 0 => {
                    let k = ((f.followed_sample_ns / self.period_ns) as i64 + base).max(0) as u64;
                    t.last_followed = Some((f.tick, k));
                    k
                }
                (Some(_), Some((tick, k))) => k + f.tick.saturating_sub(tick),
                _ => f.followed_tick,
            };
            if t.teleop_start_tick.is_some() {
                t.goals.push(FollowedGoal {
                    tick: f.tick,
                    tip_br: Vector3::from(f.p_br_pen_d),
                    pressing: f.force_d_n > 0.0,
                    operator_tick: followed,
                });
            }
            // Done once rt-control's clock has reached the operator's end (it follows the path
            // at the pace the arm allows, up to seconds behind), or it has lifted and holds.
            if let (Some(end), None) = (t.operator_done_tick, t.done_tick)
                && (followed >= end || phase == Some(Phase::PenUpHold))
            {
                t.done_tick = Some(f.tick);
            }
            n += 1;
        }
        while let Some(c) = self.calibrations.try_next() {
            self.log.record(Raw::Calibration, t.last_state.map_or(0, |s| s.tick), c.wire_bytes())?;
            self.foxglove.calibration(&c);
            t.calibration = Some(c);
            n += 1;
        }
        while let Some(p) = self.targets.try_next() {
            self.log.record(Raw::PenTarget, p.tick, p.wire_bytes())?;
            self.foxglove.target(&mut self.log, &p)?;
            n += 1;
            // The operator's tick of the target: its own for a shape or a recording (made for that
            // tick); for a live tablet or the page, its sample's time, on the robot's ticks from
            // the first such target (rt-control reports the sample time it follows on the same
            // clock), so that the pen-up rules and the tracking judge the arm at the operator's
            // time it followed, not at the target's arrival some milliseconds later.
            let op_tick =
                if live_source(p.source) { t.live_tick(p.sample.time_ns, p.tick, self.period_ns) } else { p.tick };
            // Targets hold until the next one: fill the ticks since the previous target.
            let (k, down) = (op_tick as usize, p.pen_down == 1);
            let last = t.target_down.last().copied().unwrap_or(false);
            if t.target_down.len() <= k {
                t.target_down.resize(k, last);
                t.target_down.push(down);
            }
            let Some(t0) = t.teleop_start_tick else { continue };
            if p.tick < t0 {
                continue;
            }
            t.operator.push(OperatorTarget {
                tick: op_tick,
                tip_br: Vector3::new(p.t_br_pen[3], p.t_br_pen[7], p.t_br_pen[11]),
                pen_down: down,
            });
            if down {
                t.drew = true;
                t.last_pen_down_tick = p.tick;
            }
            if p.sample.buttons & IN_RANGE == 0 {
                t.out_of_range_since.get_or_insert(p.tick);
            } else {
                t.out_of_range_since = None;
            }
            let secs = |ticks: u64| ticks as f64 * self.period_ns as f64 * 1e-9;
            let up_long = t.drew && !down && secs(p.tick - t.last_pen_down_tick) >= PEN_UP_DONE_S;
            let away = t.drew && t.out_of_range_since.is_some_and(|s| secs(p.tick - s) >= OUT_OF_RANGE_DONE_S);
            if (up_long || away) && !t.live && t.operator_done_tick.is_none() {
                t.operator_done_tick = Some(p.tick);
            }
        }
        while let Some(p) = self.console_pens.try_next() {
            let tick = t.last_state.map_or(0, |s| s.tick);
            self.log.record(Raw::ConsolePen, tick, p.wire_bytes())?;
            t.page_samples += 1;
            n += 1;
            // The operator finished on the page: the drawing is over at the latest target.
            if p.finished == 1 && t.live && t.operator_done_tick.is_none() {
                t.operator_done_tick = Some(t.target_down.len().saturating_sub(1) as u64);
            }
        }
        while let Some(c) = self.camera_targets.try_next() {
            self.log.record(Raw::CameraTarget, c.tick, c.wire_bytes())?;
            t.camera_targets += 1;
            n += 1;
        }
        while let Some(v) = self.viewpoints.try_next() {
            self.log.record(Raw::Viewpoint, v.tick, v.wire_bytes())?;
            self.foxglove.viewpoint(&mut self.log, &v)?;
            t.viewpoints.push(v);
            n += 1;
        }
        while let Some(s) = self.truths.try_next() {
            self.log.record(Raw::Truth, s.tick, s.wire_bytes())?;
            self.foxglove.truth(&mut self.log, &s)?;
            t.note_tick(2, s.tick, 1);
            n += 1;
            t.truths.push(Truth {
                tick: s.tick,
                in_contact: s.in_contact == 1,
                inking: s.inking == 1,
                normal_force_n: s.normal_force_n,
                tip_w: Vector3::from(s.p_w_pen),
            });
        }
        Ok(n)
    }
}

/// The terminal's attributes, if stdin is one.
fn saved_terminal() -> Option<libc::termios> {
    // SAFETY: isatty/tcgetattr on fd 0 with a zeroed termios of the right size.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        (libc::isatty(0) == 1 && libc::tcgetattr(0, &mut t) == 0).then_some(t)
    }
}

fn run_stamp() -> String {
    crate::run_cmd::run_stamp()
}

/// What `avatar draw` was asked to draw, as tablet-io's `--source`.
fn source_arg(what: &str) -> Result<(String, String), String> {
    match what {
        "line" | "square" | "triangle" | "circle" | "star" | "spiral" | "signature" => {
            Ok((what.to_string(), what.to_string()))
        }
        // A simulated operator (`avatar study sim`): tablet-io checks the shape and the seed.
        op if op.starts_with("operator:") => {
            let shape = op.trim_start_matches("operator:").split(':').next().unwrap_or("").to_string();
            Ok((op.to_string(), shape))
        }
        path if Path::new(path).is_file() => {
            let kind = if path.ends_with(".events") { "events" } else { "replay" };
            let name = Path::new(path).file_stem().map_or("recording".into(), |s| s.to_string_lossy().into_owned());
            Ok((format!("{kind}:{path}"), name))
        }
        other => Err(format!(
            "draw: '{other}' is neither a shape (line, square, triangle, circle, star, spiral, signature), a simulated operator \
                 (operator:SHAPE:SEED) nor a recording file"
        )),
    }
}

/// What `tablet-io --check` says of a source: it loads (a recording's every line is read) and
/// lasts this many seconds. Run before anything starts, so that a malformed recording stops the
/// start with tablet-io's message (file and line) and leaves no run folder.
fn check_source(config: &Path, source: &str) -> Result<f64, String> {
    let exe = sibling("tablet-io");
    if !exe.is_file() {
        return Err(crate::children::SpawnError::NotFound { exe }.to_string());
    }
    let o = std::process::Command::new(&exe)
        .args(["--check", "--config", &config.display().to_string(), "--source", source])
        .stdin(std::process::Stdio::null())
        .output()
        .map_err(|e| format!("draw: cannot run {} --check: {e}", exe.display()))?;
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() {
        return Err(format!("draw: {source} was refused before anything started:\n{}", stderr.trim_end()));
    }
    // `source ok: <N> samples, <D> s`
    let duration = stdout
        .lines()
        .find_map(|l| l.strip_prefix("source ok: "))
        .and_then(|rest| rest.split(", ").nth(1))
        .and_then(|d| d.strip_suffix(" s"))
        .and_then(|d| d.trim().parse::<f64>().ok())
        .filter(|d| d.is_finite() && *d >= 0.0);
    duration.ok_or_else(|| {
        format!(
            "draw: {} --check --source {source} answered {:?}, not 'source ok: <N> samples, <D> s'",
            exe.display(),
            stdout.trim()
        )
    })
}

/// What `planner --check` says of the camera condition: that the camera arm can show the whole
/// sheet legibly (issue 25), and that a key script loads as a run would load it.
fn check_planner(config: &Path, camera: CameraCondition, keys: Option<&str>) -> Result<(), String> {
    let exe = sibling("planner");
    if !exe.is_file() {
        return Err(crate::children::SpawnError::NotFound { exe }.to_string());
    }
    let o = std::process::Command::new(&exe)
        .args(["--check", "--camera", camera.as_str(), "--config", &config.display().to_string()])
        .args(keys.iter().flat_map(|k| ["--keys", k]))
        .stdin(std::process::Stdio::null())
        .output()
        .map_err(|e| format!("draw: cannot run {} --check: {e}", exe.display()))?;
    if o.status.success() {
        return Ok(());
    }
    let stderr = String::from_utf8_lossy(&o.stderr);
    let what = keys.map_or_else(|| format!("--camera {}", camera.as_str()), |k| format!("--keys {k}"));
    Err(format!("draw: {what} was refused before anything started:\n{}", stderr.trim_end()))
}

/// What `avatar draw` and `avatar console` take alike.
#[derive(Debug, clap::Args)]
pub struct StackArgs {
    #[command(flatten)]
    run: crate::run_dir::RunOptions,
    /// The camera condition (te: keys steer the camera, the terminal's, or the page's with
    /// `avatar console`).
    #[arg(long, value_name = "COND", default_value = "au", value_parser = avatar_core::cli::camera())]
    camera: CameraCondition,
    /// A key script for --camera te instead of live keys.
    #[arg(long, value_name = "KEYFILE")]
    keys: Option<String>,
}

/// `avatar draw`: the stack draws a shape or a recording in simulation.
#[derive(Debug, clap::Args)]
pub struct DrawArgs {
    /// line, square, triangle, circle, star, spiral, signature, a tablet recording file, or
    /// operator:SHAPE:SEED (a simulated operator drawing SHAPE, as `avatar study sim` runs it).
    #[arg(value_name = "SHAPE|RECORDING")]
    what: String,
    #[command(flatten)]
    stack: StackArgs,
    /// Run without the camera process: no rendered view, no video in the log (for a machine
    /// short of CPU, or to measure what the camera costs the rest).
    #[arg(long)]
    no_video: bool,
}

/// `avatar console`: `avatar draw` with the operator's web page, and drawing live from it.
#[derive(Debug, clap::Args)]
pub struct ConsoleArgs {
    /// live (the person draws on the page), or what `avatar draw` takes: line, square, triangle,
    /// circle, or a tablet recording file (the page then watches).
    #[arg(value_name = "live|SHAPE|RECORDING", default_value = "live")]
    what: String,
    /// (--mode: default realtime here, the operator's own time; lockstep is for shapes and
    /// recordings.)
    #[command(flatten)]
    stack: StackArgs,
    /// The page's address and port (default: console.listen of the config; port 0 picks a free
    /// one). Anything but a loopback address needs the session token for every page.
    #[arg(long, value_name = "ADDR:PORT")]
    listen: Option<std::net::SocketAddr>,
    /// Live drawing ends after this long at most (the simulator's cap), minutes.
    #[arg(long, value_name = "MIN", default_value_t = 20.0, value_parser = positive_minutes)]
    max_minutes: f64,
    /// A shape the person copies, shown faintly on the page's drawing pad (its reference
    /// drawing, as the study's shape distance compares against).
    #[arg(long, value_name = "SHAPE")]
    reference: Option<String>,
    /// A questionnaire the page shows once the drawing is finished (JSON, see
    /// console::questionnaire); the run waits for the answers (RUN_DIR/questionnaire.json).
    #[arg(long, value_name = "FILE")]
    questionnaire: Option<PathBuf>,
    /// More drawings follow on the same URL: the page waits for the next one and reloads into it
    /// (`avatar study human`).
    #[arg(long)]
    session: bool,
}

fn positive_minutes(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 600.0 => Ok(v),
        _ => Err(format!("'{s}' is not a number of minutes in (0, 600]")),
    }
}

/// What `avatar console` adds to a draw.
struct Console {
    listen: Option<std::net::SocketAddr>,
    max_minutes: f64,
    reference: Option<String>,
    questionnaire: Option<PathBuf>,
    session: bool,
}

pub fn run(a: DrawArgs) -> Result<(), String> {
    run_stack(a, None)
}

pub fn run_console(c: ConsoleArgs) -> Result<(), String> {
    let ConsoleArgs { what, stack, listen, max_minutes, reference, questionnaire, session } = c;
    if let Some(q) = &questionnaire
        && !q.is_file()
    {
        return Err(format!("console: --questionnaire {}: no such file", q.display()));
    }
    run_stack(
        DrawArgs { what, stack, no_video: false },
        Some(Console { listen, max_minutes, reference, questionnaire, session }),
    )
}

/// A free TCP port on `ip` now (for `--listen ADDR:0`; the console binds it a moment later).
pub(crate) fn free_port(ip: std::net::IpAddr) -> Result<std::net::SocketAddr, String> {
    std::net::TcpListener::bind((ip, 0))
        .and_then(|l| l.local_addr())
        .map_err(|e| format!("console: no free port on {ip}: {e}"))
}

fn run_stack(a: DrawArgs, console: Option<Console>) -> Result<(), String> {
    let DrawArgs { what, stack: StackArgs { run, camera: condition, keys }, no_video } = a;
    let crate::run_dir::RunOptions { config, mode, out: out_arg, force } = run;
    let camera = condition.as_str();
    let live = console.is_some() && what == "live";
    if keys.is_some() && condition != CameraCondition::Teleoperated {
        return Err(format!("draw: --keys is for --camera te, not {camera}"));
    }
    if let Some(k) = &keys
        && !Path::new(k).is_file()
    {
        return Err(format!("draw: --keys {k}: no such file"));
    }
    let (source, shape) = if live { ("console".to_string(), "live".to_string()) } else { source_arg(&what)? };
    let config = crate::run_dir::config_path(config)?;
    // Checked by the planner itself before anything starts, so that a bad script (file and
    // line) or a camera that cannot show the sheet stops the start with the planner's message.
    check_planner(&config, condition, keys.as_deref())?;
    let cfg = Config::load(&config).map_err(|e| e.to_string())?;
    let model =
        robot_model::Model::from_urdf(&cfg.robot.urdf).map_err(|e| format!("{}: {e}", cfg.robot.urdf.display()))?;
    // The start configurations within the URDF's joint limits, before anything starts.
    cfg.check_start_within(&model.position_limits()).map_err(|e| e.to_string())?;
    // The joints' velocity limits, as the simulator's reflex reads them, for the stop messages.
    let dq_max: Vec<f64> = model.joint_limits().map(|l| l.velocity).collect();
    let mode = mode.unwrap_or(if console.is_some() { Mode::Realtime } else { cfg.run.mode });
    let mode_s = if mode == Mode::Lockstep { "lockstep" } else { "realtime" };
    if live && mode == Mode::Lockstep {
        return Err("console: live drawing runs in realtime (the robot keeps the operator's time); --mode lockstep \
                    is for shapes and recordings"
            .into());
    }
    check_arms(&cfg, mode)?;
    let source_s = match &console {
        Some(c) if live => c.max_minutes * 60.0,
        _ => check_source(&config, &source)?,
    };
    let listen = match &console {
        Some(c) => {
            let a = match c.listen {
                Some(a) => a,
                None => {
                    cfg.console.listen.parse().map_err(|e| format!("console.listen '{}': {e}", cfg.console.listen))?
                }
            };
            if a.port() == 0 {
                Some(free_port(a.ip())?)
            } else {
                // Taken (another avatar console?): say so now, before anything starts.
                std::net::TcpListener::bind(a).map_err(|e| {
                    format!("console: cannot serve the page on {a}: {e} (another avatar console? choose with --listen ADDR:PORT)")
                })?;
                Some(a)
            }
        }
        None => None,
    };
    // The simulated-time cap follows the source: start allowance, the drawing, a margin.
    let max_s = START_ALLOWANCE_S + source_s + END_MARGIN_S;
    // Only now, with everything checked, the run folder: a new one, or --out as allowed.
    let stamp = run_stamp();
    let out = crate::run_dir::create(Path::new("runs"), &stamp, out_arg.as_deref(), force)?;
    crate::run_dir::reserve_metrics(&out)?;
    let run_id = crate::run_dir::run_id(&stamp);
    // From here a start that fails says so in the reserved metrics.json, too.
    let stopped = |e: String| {
        crate::run_dir::note_stopped(&out, &e);
        e
    };
    clean_dead_nodes("before the run");
    shutdown::install();
    let period_ns = cfg.run.period_us * 1000;
    let ipc = Ipc::new(&run_id, "supervisor").map_err(|e| stopped(e.to_string()))?;
    let mut rec = Recorder::new(&ipc, &out.join("log.mcap"), &cfg).map_err(stopped)?;
    let target_period = ((1e6 / cfg.tablet.rate_hz) / cfg.run.period_us as f64).round().max(1.0) as u64;
    let mut track = Track::for_run(max_s, period_ns, target_period, cfg.planner.frame_ticks);
    track.live = live;
    let (cfg_s, out_s) = (config.display().to_string(), out.display().to_string());
    let common = ["--config", cfg_s.as_str(), "--mode", mode_s];
    let mut stack = Stack::new(&run_id);
    println!("avatar: drawing {shape} ({mode_s}, camera {camera}), run {run_id}, results in {out_s}");
    let spawn = |stack: &mut Stack, name: &str, extra: &[&str], terminal: bool| -> Result<(), String> {
        let mut args: Vec<String> = common.iter().chain(extra).map(|s| s.to_string()).collect();
        args.push("--out".into());
        args.push(out_s.clone());
        stack.spawn(name, &sibling(name), &args, terminal, Duration::from_secs(20)).map_err(|e| e.to_string())
    };
    spawn(&mut stack, "sim", &["--duration-s", &max_s.to_string()], false).map_err(stopped)?;
    // The camera before rt-control too: in lockstep rt-control keeps the stack within a few
    // frames of it.
    if !no_video {
        spawn(&mut stack, "camera", &[], false).map_err(stopped)?;
    }
    // The planner before rt-control: in lockstep rt-control waits for its first camera frame.
    let mut planner_args = vec!["--camera", camera];
    if let Some(k) = &keys {
        planner_args.extend(["--keys", k.as_str()]);
    }
    let teleop_keys = condition == CameraCondition::Teleoperated && keys.is_none();
    // With the console the camera keys come from the page, not this terminal; a simulated
    // operator presses its own (through the same topic).
    let simulated = source.starts_with("operator:");
    if teleop_keys && (console.is_some() || simulated) {
        planner_args.push("--page-keys");
    }
    let live_keys = teleop_keys && console.is_none() && !simulated;
    // The planner puts the terminal in no-echo mode for live keys; a planner killed mid-run cannot
    // restore it, so the supervisor keeps the original and restores it at the end.
    let terminal = live_keys.then(saved_terminal).flatten();
    spawn(&mut stack, "planner", &planner_args, live_keys).map_err(stopped)?;
    spawn(&mut stack, "rt-control", &[], false).map_err(stopped)?;
    // tablet-io writes tablet_io_summary.json (its rejected samples) into the run folder.
    let tablet_args: Vec<String> = common
        .iter()
        .map(|s| s.to_string())
        .chain(["--source".into(), source.clone(), "--out".into(), out_s.clone()])
        .chain((simulated && teleop_keys).then(|| "--steer-camera".to_string()))
        .collect();
    stack
        .spawn("tablet-io", &sibling("tablet-io"), &tablet_args, false, Duration::from_secs(20))
        .map_err(|e| stopped(e.to_string()))?;
    // The console last: the pages find the whole stack running, and it stops first.
    if let (Some(listen), Some(c)) = (listen, &console) {
        // A token given in the environment (`avatar study human`: one URL for all its drawings)
        // or a new one.
        let token = match std::env::var(avatar_core::token::TOKEN_ENV) {
            Ok(t) if t.len() >= 16 && t.bytes().all(|b| b.is_ascii_alphanumeric()) => t,
            _ => avatar_core::token::new().map_err(stopped)?,
        };
        let listen_s = listen.to_string();
        let label = if live { "the page".to_string() } else { shape.clone() };
        let mut args: Vec<String> = common
            .iter()
            .map(|s| s.to_string())
            .chain(["--out", &out_s, "--listen", &listen_s, "--camera", camera, "--source", &label].map(String::from))
            .collect();
        if let Some(shape) = &c.reference {
            let png = out.join("reference.png");
            let o = std::process::Command::new(sibling("tablet-io"))
                .args(["--reference-png", &png.display().to_string(), "--source", shape, "--config", &cfg_s])
                .output()
                .map_err(|e| stopped(format!("tablet-io --reference-png: {e}")))?;
            if !o.status.success() {
                return Err(stopped(format!(
                    "console --reference {shape}: {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                )));
            }
            args.extend(["--reference".to_string(), png.display().to_string()]);
        }
        if let Some(q) = &c.questionnaire {
            args.extend(["--questionnaire".to_string(), q.display().to_string()]);
        }
        if c.session {
            args.push("--session".into());
        }
        let env = [(avatar_core::token::TOKEN_ENV.to_string(), token.clone())];
        stack
            .spawn_with_env("console", &sibling("console"), &args, &env, false, Duration::from_secs(20))
            .map_err(|e| stopped(e.to_string()))?;
        println!("avatar: the operator's page: http://{listen}/?token={token}");
        if live {
            println!(
                "avatar: draw on the page once the paper is calibrated; its Finish button (or Ctrl-C here) ends the \
                 drawing"
            );
        }
    }

    let wall0 = Instant::now();
    let mut last_progress = Instant::now();
    let mut last_child_check = Instant::now();
    let (mut planner_restarts, mut camera_restarts, mut console_restarts) = (0u32, 0u32, 0u32);
    let mut waiting_for_answers = false;
    let failure: Option<String> = loop {
        let n = match rec.poll(&mut track) {
            Ok(n) => n,
            Err(e) => {
                eprintln!("avatar: {e}; stopping the run");
                break Some(e);
            }
        };
        if shutdown::requested() {
            break Some("interrupted".into());
        }
        if track.done_tick.is_some() {
            // With a questionnaire the page asks it once the drawing is done: the run waits for
            // the answers (Ctrl-C ends it without them).
            match console.as_ref().and_then(|c| c.questionnaire.as_ref()) {
                Some(_) if !out.join("questionnaire.json").is_file() => {
                    if !waiting_for_answers {
                        println!("avatar: the drawing is done; waiting for the questionnaire's answers on the page");
                        waiting_for_answers = true;
                    }
                }
                _ => break None,
            }
        }
        if let Some(cause) = track.last_state.as_ref().and_then(|s| robot_stop(s, period_ns, &dq_max)) {
            break Some(cause);
        }
        if last_child_check.elapsed() > Duration::from_millis(10) {
            if let Some((name, status)) = stack.poll() {
                if name == "sim" && status.success() {
                    break Some(format!(
                        "sim reached the cap of {max_s:.1} s of simulated time ({START_ALLOWANCE_S} s to start, the source's \
                         {source_s:.1} s, {END_MARGIN_S} s margin) before the drawing was over"
                    ));
                }
                let restarts = match name.as_str() {
                    "planner" => &mut planner_restarts,
                    "camera" => &mut camera_restarts,
                    "console" => &mut console_restarts,
                    _ => break Some(format!("{name} {}", describe(&status))),
                };
                if *restarts >= MAX_RESTARTS || shutdown::requested() {
                    break Some(format!("{name} {}", describe(&status)));
                }
                // The drawing goes on without the camera planner (rt-control holds the camera
                // arm; a new planner takes over with the canvas memory the old one saved) or
                // without the camera process (the view pauses; rt-control stops waiting for it; a
                // new camera starts from the simulator's canvas).
                *restarts += 1;
                let what = match name.as_str() {
                    "planner" => "the camera holds",
                    "camera" => "the view pauses",
                    _ => "the pen lifts and the page reconnects",
                };
                println!(
                    "avatar: {name} {}; {what}; starting it again ({} of at most {MAX_RESTARTS})",
                    describe(&status),
                    *restarts
                );
                clean_dead_nodes(&format!("after the {name} died"));
                let t0 = Instant::now();
                if let Err(e) = stack.restart(&name, Duration::from_secs(20)) {
                    break Some(format!("{name} could not be started again: {e}"));
                }
                println!("avatar: {name} running again after {:.0} ms", t0.elapsed().as_secs_f64() * 1e3);
            }
            last_child_check = Instant::now();
        }
        if last_progress.elapsed() > Duration::from_secs(2) {
            let tick = track.last_state.map_or(0, |s| s.tick);
            let phase = track.phase.map_or("starting", |p| p.as_str());
            println!(
                "avatar: {:.1} s simulated, {phase}, {:.1} s wall",
                tick as f64 * period_ns as f64 * 1e-9,
                wall0.elapsed().as_secs_f64()
            );
            last_progress = Instant::now();
        }
        // Nothing new: the smallest buffer the recorder reads holds 8 camera frames (266 ms) and
        // the per-tick ones 4096 ticks, so 2 ms between polls loses nothing. (At 200 us the
        // recorder woke 3 300 times a second in realtime, 7 % of a core, beside the camera and
        // the operator's browser.)
        if n == 0 {
            std::thread::sleep(Duration::from_millis(2));
        }
    };
    if let Some(f) = &failure {
        crate::run_dir::note_stopped(&out, f)
    }
    // Stop in reverse order: tablet-io, rt-control, then the robot side, which writes the canvas.
    let ended = stack.stop_all(Duration::from_secs(2));
    if let Some(t) = &terminal {
        // SAFETY: tcsetattr on fd 0 with the attributes tcgetattr returned at the start.
        unsafe { libc::tcsetattr(0, libc::TCSANOW, t) };
    }
    let _ = rec.poll(&mut track);
    let log_error = rec.finish().err();
    clean_dead_nodes("after the run");
    // Whatever ended the run, the root cause first: an arm the robot stopped explains a child
    // that exited after it.
    let mut failure = failure;
    if let (Some(f), Some(stop)) = (&failure, track.last_state.as_ref().and_then(|s| robot_stop(s, period_ns, &dq_max)))
        && !f.starts_with("the robot stopped")
    {
        failure = Some(format!("{stop} (then {f})"));
    }
    if failure.is_none() {
        if let Some((name, status)) = ended.iter().find(|(_, s)| !s.success()) {
            failure = Some(format!("{name} {} while stopping", describe(status)));
        } else if let Some(e) = &log_error {
            failure = Some(e.clone());
        }
    }
    let outcome = match &failure {
        None => json!({"status": "completed"}),
        Some(f) if f == "interrupted" => json!({"status": "interrupted", "cause": "Ctrl-C or SIGTERM"}),
        // Which arms the robot stopped, and with what, is the metrics' `arms_stopped`.
        Some(f) => json!({"status": "stopped", "cause": f}),
    };
    // The drawing, whole or not at all (a full disk leaves no empty PNG); without the simulator's
    // ink.png there is nothing to copy.
    let drawing = out.join("drawing.png");
    if let Ok(ink) = std::fs::read(out.join("ink.png"))
        && let Err(e) = avatar_core::whole_file::write(&drawing, &ink)
    {
        eprintln!("avatar: writing {}: {e}", drawing.display());
    }
    let mut metrics = crate::metrics::metrics(&cfg, mode_s, camera, planner_restarts, &track, &shape, &out)?;
    metrics["camera_restarts"] = json!(camera_restarts);
    if console.is_some() {
        metrics["console_restarts"] = json!(console_restarts);
        metrics["page_samples_logged"] = json!(track.page_samples);
        metrics["console"] = std::fs::read_to_string(out.join("console_summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or(serde_json::Value::Null);
    }
    metrics["outcome"] = outcome;
    crate::run_dir::write_metrics(&out, &metrics)?;
    if let Some(f) = failure {
        let what = if f == "interrupted" { "interrupted".to_string() } else { format!("stopped: {f}") };
        let stopped: Vec<String> = ended.iter().map(|(n, s)| format!("{n} ({})", describe(s))).collect();
        return Err(format!(
            "{what}; stopped {}; metrics and results so far in {out_s}",
            if stopped.is_empty() { "nothing (all had ended)".to_string() } else { stopped.join(", ") }
        ));
    }
    let m = &metrics;
    println!(
        "avatar: done in {:.1} s wall. {shape}: completion {:.2} s, ink coverage {:.1} %, lag behind the operator p50/max {:.0}/{:.0} ms, \
         tracking RMS {:.3} mm (max {:.3}), force RMS {:.3} N, contact {:.2} s, \
         calibration {:.3} mm / {:.4} deg, lost commands {}, rejected inputs {}; cycle compute p50/p99/max {}/{}/{} us, {}; \
         camera {camera}: viewpoint quality {:.3}, pen tip visible {:.0} %, planner step p50/p99/max {:.2}/{:.2}/{:.2} ms",
        wall0.elapsed().as_secs_f64(),
        m["completion_time_s"].as_f64().unwrap_or(0.0),
        m["ink_coverage"].as_f64().unwrap_or(0.0) * 100.0,
        m["lag_ms"].as_f64().unwrap_or(0.0),
        m["lag_ms_max"].as_f64().unwrap_or(0.0),
        m["tracking_rms_mm"].as_f64().unwrap_or(0.0),
        m["tracking_max_mm"].as_f64().unwrap_or(0.0),
        m["force_rms_n"].as_f64().unwrap_or(0.0),
        m["contact_time_s"].as_f64().unwrap_or(0.0),
        m["calibration_offset_mm"].as_f64().unwrap_or(0.0),
        m["calibration_tilt_deg"].as_f64().unwrap_or(0.0),
        m["lost_commands"],
        m["rejected_inputs"],
        m["cycle_compute_us"]["p50"],
        m["cycle_compute_us"]["p99"],
        m["cycle_compute_us"]["max"],
        wakeup_text(m),
        m["viewpoint_quality_mean"].as_f64().unwrap_or(0.0),
        m["pen_tip_visible_fraction"].as_f64().unwrap_or(0.0) * 100.0,
        m["planner_step_ms"]["p50"].as_f64().unwrap_or(0.0),
        m["planner_step_ms"]["p99"].as_f64().unwrap_or(0.0),
        m["planner_step_ms"]["max"].as_f64().unwrap_or(0.0),
    );
    println!("  {}", out.join("drawing.png").display());
    if let Some(c) = m["console"].as_object() {
        let ms = |k: &str, p: &str| c[k][p].as_f64().unwrap_or(0.0);
        println!(
            "  the console: {} page(s), {} pen samples, pen to robot p50/p99 {:.1}/{:.1} ms, glass to glass p50/p95 \
             {:.0}/{:.0} ms ({} frames measured), input refused {} (no token) + {} (not driving)",
            c["pages_connected"],
            c["pen_samples"],
            ms("pen_to_target_ms", "p50"),
            ms("pen_to_target_ms", "p99"),
            ms("glass_to_glass_ms", "p50"),
            ms("glass_to_glass_ms", "p95"),
            c["glass_to_glass_ms"]["count"],
            c["refused"]["no_token"],
            c["refused"]["not_driver"],
        );
    }
    if let Some(v) = m["video"].as_object() {
        println!(
            "  the camera's view: {} frames of {} x {}, {:.0} kbit/s, visible ink {:.1} % (min {:.1} %); \
             `avatar export video {out_s}` writes it as an MP4",
            v["frames"],
            v["size"][0],
            v["size"][1],
            v["kbit_s"].as_f64().unwrap_or(0.0),
            m["visible_ink_fraction_mean"].as_f64().unwrap_or(0.0) * 100.0,
            m["visible_ink_fraction_min"].as_f64().unwrap_or(0.0) * 100.0,
        );
        let w = &m["view"];
        let f = |k: &str, p: &str| w[k][p].as_f64().unwrap_or(0.0);
        println!(
            "  what it showed of the drawing: the sheet {:.0} % of the frame (p10 {:.0} %), the ink at {:.2} px/mm \
             (least {:.2}), legible ink {:.0} % (p10 {:.0} %); the seed's viewpoint quality beside it {:.3}",
            f("sheet_share", "mean") * 100.0,
            f("sheet_share", "p10") * 100.0,
            f("px_per_mm_ink", "mean"),
            f("px_per_mm_ink_least", "min"),
            f("legible_ink_fraction", "mean") * 100.0,
            f("legible_ink_fraction", "p10") * 100.0,
            m["viewpoint_quality_mean"].as_f64().unwrap_or(0.0),
        );
        // The frames the planner could not move the camera: it held the last pose there.
        let held = m["planner_unreachable_frames"].as_u64().unwrap_or(0);
        if held > 0 {
            println!(
                "  the planner reached no candidate view in {held} frames ({:.1} s): the camera held its last pose \
                 there (metrics.json planner_unreachable_frames)",
                held as f64 * cfg.planner.frame_ticks as f64 * 1e-3
            );
        }
    }
    Ok(())
}

/// Why the robot stopped an arm, in words, if it stopped one: which arm, which reflex or rule,
/// when, and the joint and value (with the joint's velocity limit `dq_max`, rad/s) where there is
/// one.
fn robot_stop(s: &RobotState, period_ns: u64, dq_max: &[f64]) -> Option<String> {
    let (i, a) = stopped_arms(s).next()?;
    let detail = match StopReason::from_u32(a.stop_reason) {
        Some(StopReason::JointVelocityViolation) if a.stop_joint > 0 => {
            let j = a.stop_joint as usize;
            let limit = dq_max.get(j - 1).copied().unwrap_or(f64::NAN);
            format!(": joint {j} at {:.3} rad/s (limit {limit} rad/s)", a.stop_value)
        }
        Some(StopReason::CollisionReflex) => format!(": contact force {:.1} N", a.stop_value),
        Some(StopReason::CommunicationConstraintsViolation) => format!(": {:.0} commands lost in a row", a.stop_value),
        _ => String::new(),
    };
    Some(format!(
        "the robot stopped the {} arm at {:.3} s of simulated time: {}{detail}",
        arm_name(i),
        a.stop_tick as f64 * period_ns as f64 * 1e-9,
        reason_name(a)
    ))
}

/// An arm on FCI: the simulator must serve it (`[sim] fci = true`), in realtime. A real robot
/// cannot be drawn with yet: the paper, the ink, the camera's view and the state every other
/// process reads come from the simulator, which would then simulate an arm nobody drives.
fn check_arms(cfg: &Config, mode: Mode) -> Result<(), String> {
    use avatar_core::config::RobotBackend;
    let arms = [("drawing", &cfg.arms.drawing), ("camera", &cfg.arms.camera)];
    let Some((name, arm)) = arms.iter().find(|(_, a)| a.robot == RobotBackend::Fci) else { return Ok(()) };
    if !cfg.sim.fci {
        return Err(format!(
            "draw: [arms.{name}] robot = \"fci\" at {} with [sim] fci = false would drive a real robot, which avatar draw cannot do yet: \
             the paper, the ink and the camera's view come from the simulator. Set [sim] fci = true to drive the simulated arms over FCI",
            arm.address
        ));
    }
    if mode == Mode::Lockstep {
        return Err(format!(
            "draw: [arms.{name}] robot = \"fci\" runs in realtime (the robot's 1 kHz clock paces the loop): use --mode realtime"
        ));
    }
    Ok(())
}

/// The loop's wake-up latency for the done line; over FCI (no send stamp in the robot's state)
/// the round trip the simulator measured instead.
fn wakeup_text(m: &serde_json::Value) -> String {
    let w = &m["wakeup_latency_us"];
    if w["count"].as_u64().unwrap_or(0) > 0 || m["fci_round_trip_us"].is_null() {
        return format!("wake-up {}/{}/{} us", w["p50"], w["p99"], w["max"]);
    }
    let r = &m["fci_round_trip_us"];
    let f = |k: &str| r[k].as_f64().unwrap_or(0.0);
    format!("FCI round trip p50/p99/max {:.0}/{:.0}/{:.0} us", f("p50"), f("p99"), f("max"))
}
