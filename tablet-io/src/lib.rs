//! tablet-io: tablet samples turned into the drawing arm's pen targets (DESIGN.md "One stroke
//! sample, end to end", step 1), at 200 Hz.
//!
//! A [`Source`] gives the [`TabletSample`] for a time: a reference shape ([`shapes`]), a
//! recording ([`recording`], or a raw evdev capture decoded by [`evdev`]), a live tablet
//! ([`evdev::DeviceSource`]), or the operator's web page ([`console::ConsoleSource`]). [`TabletIo`] checks each sample ([`sample::validate`]), maps it onto
//! the paper and to a force ([`transform`]) and returns the [`PenTarget`]. It is a plain struct:
//! `new` parses and allocates, `step` allocates nothing; [`process`] wraps it with iceoryx2 and
//! the clock (lockstep or realtime), as the `tablet-io` process.

pub mod console;
pub mod evdev;
pub mod operator;
pub mod process;
pub mod recording;
pub mod reference;
pub mod sample;
pub mod shapes;
pub mod transform;

use std::path::PathBuf;

use avatar_core::config::Config;
use nalgebra::Isometry3;
use shm_types::{PaperCalibration, PenTarget, TabletSample};

use crate::console::ConsoleSource;
use crate::evdev::{DeviceError, DeviceSource, EventsFileError};
use crate::operator::OperatorSource;
use crate::recording::{Recording, RecordingError, RecordingSource};
use crate::sample::{IN_RANGE, SampleError, TOUCH, validate};
use crate::shapes::{ReferenceShape, ShapeError, ShapeSource};
use crate::transform::{PoseError, SpaceMap, is_pen_down, to_row_major};

/// [`PenTarget::source`] values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum SourceKind {
    /// A reference shape.
    Shape = 0,
    /// A recording (text samples or a raw event capture).
    Recording = 1,
    /// A live tablet.
    Device = 2,
    /// The operator's web page (the console).
    Console = 3,
    /// A simulated operator (`avatar study sim`).
    Operator = 4,
}

/// Where the samples come from.
#[derive(Debug)]
pub enum Source {
    /// A reference shape.
    Shape(ShapeSource),
    /// A recording, replayed from its start.
    Recording(RecordingSource),
    /// A live tablet, polled at each step.
    Device(Box<DeviceSource>),
    /// The operator's web page: the console's samples, handed in as they arrive.
    Console(ConsoleSource),
    /// A simulated operator, handed the camera's views as they become old enough to act on.
    Operator(Box<OperatorSource>),
}

impl Source {
    /// The wire code.
    pub fn kind(&self) -> SourceKind {
        match self {
            Self::Shape(_) => SourceKind::Shape,
            Self::Recording(_) => SourceKind::Recording,
            Self::Device(_) => SourceKind::Device,
            Self::Console(_) => SourceKind::Console,
            Self::Operator(_) => SourceKind::Operator,
        }
    }

    /// When the source ends, s from its start; `None` for a live tablet or the page. A
    /// simulated operator: at most then (its drawing without pauses, twice, and a minute for
    /// steering the camera).
    pub fn duration_s(&self) -> Option<f64> {
        match self {
            Self::Shape(s) => Some(s.duration_s()),
            Self::Recording(r) => Some(r.duration_s()),
            Self::Operator(o) => Some(2.0 * o.nominal_duration_s() + OPERATOR_STEERING_ALLOWANCE_S),
            Self::Device(_) | Self::Console(_) => None,
        }
    }

    /// Whether the source's samples carry their own (event) time, CLOCK_MONOTONIC.
    fn live(&self) -> bool {
        matches!(self, Self::Device(_) | Self::Console(_))
    }

    /// The sample at `t_s` seconds from the start, `now_ns` on the step's clock (a device: the
    /// newest one; the page: its newest, lifted when stale); `None` before the page's first.
    /// Allocation-free.
    fn sample_at(&mut self, t_s: f64, now_ns: u64) -> Option<TabletSample> {
        match self {
            Self::Shape(s) => Some(s.sample_at(t_s)),
            Self::Recording(r) => Some(r.sample_at(t_s)),
            Self::Device(d) => Some(d.poll()),
            Self::Console(c) => c.sample(now_ns),
            Self::Operator(o) => Some(o.sample_at(t_s)),
        }
    }
}

/// What a simulated operator's source allows, beyond twice its drawing, for steering, s.
pub const OPERATOR_STEERING_ALLOWANCE_S: f64 = 60.0;

/// The `--source` of the command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SourceSpec {
    /// `line`, `square`, `triangle`, `circle`.
    Shape(ReferenceShape),
    /// `replay:FILE`: a text recording ([`recording`]).
    Replay(PathBuf),
    /// `device:/dev/input/eventN`: a live tablet.
    Device(PathBuf),
    /// `events:FILE`: a raw evdev capture with its `FILE.abs` sidecar ([`evdev`]).
    Events(PathBuf),
    /// `console`: the operator's web page (the console process's `console/pen`).
    Console,
    /// `operator:SHAPE:SEED`: a simulated operator drawing a reference shape, its trial drawn
    /// from the seed ([`operator`]).
    Operator(ReferenceShape, u64),
}

/// A `--source` that is not one of the forms of [`SourceSpec`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseSourceError {
    /// What was given.
    pub given: String,
}

impl core::fmt::Display for ParseSourceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "'{}' is not a source (line, square, triangle, circle, replay:FILE, device:/dev/input/eventN, events:FILE, console)",
            self.given
        )
    }
}

impl std::error::Error for ParseSourceError {}

impl core::str::FromStr for SourceSpec {
    type Err = ParseSourceError;
    fn from_str(s: &str) -> Result<Self, ParseSourceError> {
        let bad = || ParseSourceError { given: s.to_string() };
        let path = |p: &str| if p.is_empty() { Err(bad()) } else { Ok(PathBuf::from(p)) };
        if let Some(p) = s.strip_prefix("replay:") {
            Ok(Self::Replay(path(p)?))
        } else if let Some(p) = s.strip_prefix("device:") {
            Ok(Self::Device(path(p)?))
        } else if let Some(p) = s.strip_prefix("events:") {
            Ok(Self::Events(path(p)?))
        } else if s == "console" {
            Ok(Self::Console)
        } else if let Some(rest) = s.strip_prefix("operator:") {
            let (shape, seed) = rest.split_once(':').ok_or_else(bad)?;
            Ok(Self::Operator(shape.parse().map_err(|_| bad())?, seed.parse().map_err(|_| bad())?))
        } else {
            s.parse().map(Self::Shape).map_err(|_| bad())
        }
    }
}

/// Why a source could not be opened.
#[derive(Debug)]
pub enum OpenSourceError {
    /// The shape does not fit the paper.
    Shape(ShapeError),
    /// The recording could not be read.
    Recording(RecordingError),
    /// The event capture could not be read.
    Events(EventsFileError),
    /// The tablet could not be opened.
    Device(DeviceError),
}

impl core::fmt::Display for OpenSourceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Shape(e) => {
                write!(f, "shape: {e} (scene.paper.size_m, tablet.shape_margin_m, tablet.shape_speed_m_s)")
            }
            Self::Recording(e) => write!(f, "{e}"),
            Self::Events(e) => write!(f, "{e}"),
            Self::Device(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for OpenSourceError {}

/// An opened source with what opening it found out.
#[derive(Debug)]
pub struct OpenedSource {
    /// The source.
    pub source: Source,
    /// One line describing it, for the ready line.
    pub description: String,
    /// Samples of a recording left out when it was read, one message each (with the line or
    /// report number); they count as rejected samples.
    pub rejected: Vec<String>,
    /// Anything else worth saying once (e.g. default ranges used).
    pub notes: Vec<String>,
}

impl OpenedSource {
    /// How many samples the source holds: a recording's accepted samples; a reference shape's
    /// samples at `rate_hz` over its duration (`floor(duration * rate_hz) + 1`, the first at 0);
    /// `None` for a live tablet.
    pub fn sample_count(&self, rate_hz: f64) -> Option<u64> {
        match &self.source {
            Source::Shape(s) => Some((s.duration_s() * rate_hz + 1e-9).floor() as u64 + 1),
            Source::Recording(r) => Some(r.len() as u64),
            Source::Operator(_) => self.source.duration_s().map(|d| (d * rate_hz).floor() as u64 + 1),
            Source::Device(_) | Source::Console(_) => None,
        }
    }
}

/// What `tablet-io --check` found: the source loads and would run.
#[derive(Debug)]
pub struct SourceCheck {
    /// [`OpenedSource::sample_count`].
    pub samples: u64,
    /// Simulated drawing time the source takes, s ([`Source::duration_s`]).
    pub duration_s: f64,
    /// Samples left out when it was read, one message each (file and line named).
    pub rejected: Vec<String>,
    /// [`OpenedSource::notes`].
    pub notes: Vec<String>,
}

impl SourceCheck {
    /// The one line `tablet-io --check` prints on stdout.
    pub fn line(&self) -> String {
        format!("source ok: {} samples, {} s", self.samples, self.duration_s)
    }
}

/// Why `tablet-io --check` refused a source.
#[derive(Debug)]
pub enum CheckError {
    /// The source does not open.
    Open(OpenSourceError),
    /// A live tablet has no samples to check before the run.
    Device(PathBuf),
    /// Nor has the page.
    Console,
}

impl core::fmt::Display for CheckError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Open(e) => write!(f, "{e}"),
            Self::Device(p) => {
                write!(
                    f,
                    "--check: device:{} is a live tablet; only shapes, replay: and events: can be checked",
                    p.display()
                )
            }
            Self::Console => f.write_str(
                "--check: console is the operator's live page; only shapes, replay: and events: can be checked",
            ),
        }
    }
}

impl std::error::Error for CheckError {}

impl SourceSpec {
    /// Loads and validates the source as a run would (the same [`Self::open`]), without shared
    /// memory: `tablet-io --check`. (The config, loaded, already gives a whole number of ticks
    /// per sample.)
    pub fn check(&self, cfg: &Config) -> Result<SourceCheck, CheckError> {
        match self {
            Self::Device(p) => return Err(CheckError::Device(p.clone())),
            Self::Console => return Err(CheckError::Console),
            _ => {}
        }
        let opened = self.open(cfg).map_err(CheckError::Open)?;
        let samples = opened.sample_count(cfg.tablet.rate_hz).expect("not live");
        let duration_s = opened.source.duration_s().expect("not live");
        Ok(SourceCheck { samples, duration_s, rejected: opened.rejected, notes: opened.notes })
    }

    /// Opens the source: lays out the shape, reads the file, or opens the device.
    pub fn open(&self, cfg: &Config) -> Result<OpenedSource, OpenSourceError> {
        let rejected_lines = |file: &std::path::Path, what: &str, r: &Recording| -> Vec<String> {
            r.rejected.iter().map(|l| format!("{} {what} {} rejected: {}", file.display(), l.line, l.reason)).collect()
        };
        match self {
            Self::Shape(shape) => {
                let s = ShapeSource::from_config(*shape, cfg).map_err(OpenSourceError::Shape)?;
                Ok(OpenedSource {
                    description: format!(
                        "shape {} ({:.3} m in {:.1} s)",
                        shape.as_str(),
                        s.path_length_m(),
                        s.duration_s()
                    ),
                    source: Source::Shape(s),
                    rejected: vec![],
                    notes: vec![],
                })
            }
            Self::Replay(path) => {
                let r = Recording::load(path).map_err(OpenSourceError::Recording)?;
                let rejected = rejected_lines(path, "line", &r);
                let description = format!(
                    "replay {} ({} samples, {:.1} s)",
                    path.display(),
                    r.samples.len(),
                    r.samples.last().map_or(0.0, |s| s.t_s)
                );
                let source = RecordingSource::new(r).expect("Recording::load refuses empty recordings");
                let notes = gap_note(&source).into_iter().collect();
                Ok(OpenedSource { source: Source::Recording(source), description, rejected, notes })
            }
            Self::Events(path) => {
                let e = evdev::events_recording(path).map_err(OpenSourceError::Events)?;
                let rejected = rejected_lines(path, "report", &e.recording);
                let mut notes = vec![];
                match &e.sidecar {
                    Some(p) => notes.push(format!("axis ranges from {}", p.display())),
                    None => notes.push(format!(
                        "no {}: using the Intuos Pro L (PTH-860) ranges",
                        evdev::sidecar_path(path).display()
                    )),
                }
                if e.syn_dropped > 0 {
                    notes.push(format!("{} SYN_DROPPED gaps in the capture (state not resynced)", e.syn_dropped));
                }
                if e.trailing_bytes > 0 {
                    notes.push(format!("{} trailing bytes of an incomplete record ignored", e.trailing_bytes));
                }
                let description = format!(
                    "events {} ({} samples, {:.1} s)",
                    path.display(),
                    e.recording.samples.len(),
                    e.recording.samples.last().map_or(0.0, |s| s.t_s)
                );
                let source = RecordingSource::new(e.recording).expect("events_recording refuses empty streams");
                notes.extend(gap_note(&source));
                Ok(OpenedSource { source: Source::Recording(source), description, rejected, notes })
            }
            Self::Device(path) => {
                let d = DeviceSource::open(path).map_err(OpenSourceError::Device)?;
                let r = d.ranges();
                let description = format!(
                    "device {} '{}' (x 0..{} y 0..{} pressure 0..{}, tilt {})",
                    path.display(),
                    d.name(),
                    r.x.maximum,
                    r.y.maximum,
                    r.pressure.maximum,
                    if r.tilt_x.is_some() && r.tilt_y.is_some() { "yes" } else { "no" }
                );
                Ok(OpenedSource { source: Source::Device(Box::new(d)), description, rejected: vec![], notes: vec![] })
            }
            Self::Operator(shape, seed) => {
                let o = OperatorSource::new(*shape, *seed, false, cfg).map_err(OpenSourceError::Shape)?;
                let c = o.counts();
                Ok(OpenedSource {
                    description: format!(
                        "simulated operator drawing a {} (seed {seed}: {:.3} m/s, size x{:.3}, {:.1} s without pauses)",
                        shape.as_str(),
                        c.speed_m_s,
                        c.scale,
                        o.nominal_duration_s()
                    ),
                    source: Source::Operator(Box::new(o)),
                    rejected: vec![],
                    notes: vec![],
                })
            }
            Self::Console => Ok(OpenedSource {
                source: Source::Console(ConsoleSource::new(cfg.console.pen_stale_ms)),
                description: format!(
                    "the operator's page (console/pen; a sample older than {} ms lifts the pen)",
                    cfg.console.pen_stale_ms
                ),
                rejected: vec![],
                notes: vec![],
            }),
        }
    }
}

/// Says how many gaps of a recording are longer than the interpolation limit (the pen is lifted
/// in them after the limit) and which is the longest; `None` without one.
fn gap_note(r: &RecordingSource) -> Option<String> {
    let (n, longest) = r.long_gaps();
    let (at_s, len_s) = longest?;
    Some(format!(
        "{n} gap(s) between samples longer than {} s (the pen is held for that long, then lifted over its last \
         position until the next sample); the longest {len_s:.3} s from t = {at_s:.3} s; the recording lasts \
         {:.3} s",
        recording::MAX_INTERPOLATION_GAP_S,
        r.duration_s()
    ))
}

/// Why a [`PaperCalibration`] was not used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CalibrationError {
    /// Its `valid` flag is not 1.
    NotValid,
    /// Its `t_br_paper` is not a pose.
    BadPose(PoseError),
}

impl core::fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NotValid => f.write_str("marked not valid"),
            Self::BadPose(e) => write!(f, "t_br_paper: {e}"),
        }
    }
}

impl std::error::Error for CalibrationError {}

/// `T_bR_paper` of a calibration, if it is usable.
pub fn calibrated_t_br_paper(c: &PaperCalibration) -> Result<Isometry3<f64>, CalibrationError> {
    if c.valid != 1 {
        return Err(CalibrationError::NotValid);
    }
    transform::from_row_major(&c.t_br_paper).map_err(CalibrationError::BadPose)
}

/// A live pen with no new sample for this long is where the person holds it, until now less this,
/// ns: longer than a sample takes to arrive and than the gaps between samples while the pen moves
/// (a shorter one would cut a moving stroke into steps: a page's samples reach tablet-io up to
/// some 70 ms after their event on a loaded machine), short enough that a pen held still costs
/// the robot's clock no more than this behind the person's.
pub const LIVE_HOLD_NS: u64 = 250_000_000;

/// The tablet process's algorithm: a source, the sample check, the space transformation.
#[derive(Debug)]
pub struct TabletIo {
    map: SpaceMap,
    source: Source,
    kind: SourceKind,
    duration_s: Option<f64>,
    origin_ns: u64,
    /// The last sample that passed the check (held when one fails).
    last_good: TabletSample,
    /// The last sample with the pen in range (its position is held while the pen is away).
    last_in_range: TabletSample,
    rejected: u64,
    last_rejection: Option<SampleError>,
    /// A live source: the time the last target carried.
    last_time_ns: u64,
}

impl TabletIo {
    /// From `[tablet]` and `scene.paper` of the configuration. Until the first in-range sample
    /// the pen is held up over the middle of the paper, upright.
    pub fn new(cfg: &Config, source: Source) -> Self {
        let centre = TabletSample {
            x: 0.5,
            y: 0.5,
            pressure: 0.0,
            altitude_rad: core::f64::consts::FRAC_PI_2,
            azimuth_rad: 0.0,
            buttons: 0,
            ..Default::default()
        };
        Self {
            map: SpaceMap::from_config(cfg),
            kind: source.kind(),
            duration_s: source.duration_s(),
            source,
            origin_ns: 0,
            last_good: centre,
            last_in_range: centre,
            rejected: 0,
            last_rejection: None,
            last_time_ns: 0,
        }
    }

    /// Sets the time (ns, the clock `step` is given) at which the source starts: 0 in lockstep,
    /// the first deadline in realtime. Default 0.
    pub fn start(&mut self, origin_ns: u64) {
        self.origin_ns = origin_ns;
    }

    /// The source's time at `time_ns`, s.
    pub fn source_time_s(&self, time_ns: u64) -> f64 {
        time_ns.saturating_sub(self.origin_ns) as f64 * 1e-9
    }

    /// Whether the source has ended by `time_ns` (a live tablet never; the page when the
    /// operator says so).
    pub fn finished(&self, time_ns: u64) -> bool {
        match &self.source {
            Source::Console(c) => c.finished(),
            Source::Operator(o) => o.finished(),
            _ => self.duration_s.is_some_and(|d| self.source_time_s(time_ns) > d),
        }
    }

    /// The pen target for robot tick `tick` at `time_ns` (simulated time in lockstep,
    /// CLOCK_MONOTONIC in realtime), with the paper at `t_br_paper`.
    ///
    /// A sample that fails [`validate`] is counted ([`Self::rejected`]) and the last good one is
    /// used instead. While the pen is out of range it stays up over its last in-range position;
    /// after the source's end it is up. `sample.time_ns` is `time_ns`, except for a live tablet
    /// or the page: there it is the sample's event time, or `time_ns - LIVE_HOLD_NS` once that is
    /// later (the pen held still), never going back. Before the page's first sample the pen
    /// waits as before any sample. The header is left for the writer. Allocation-free.
    pub fn step(&mut self, tick: u64, time_ns: u64, t_br_paper: &Isometry3<f64>) -> PenTarget {
        let t_s = self.source_time_s(time_ns);
        let raw = self.source.sample_at(t_s, time_ns).unwrap_or(self.last_good);
        let mut s = match validate(&raw) {
            Ok(s) => s,
            Err(e) => {
                self.rejected += 1;
                self.last_rejection = Some(e);
                self.last_good
            }
        };
        let event_ns = s.time_ns;
        if self.finished(time_ns) {
            s.buttons &= !TOUCH;
            s.pressure = 0.0;
        }
        self.last_good = s;
        s.time_ns = if self.source.live() {
            // rt-control follows the person's timing on this clock (its retimer: a knot per
            // target, a target of the same time replacing the last), so it runs as the person's
            // does: the sample's event time while samples come; a pen held still (or awaited)
            // for longer than [`LIVE_HOLD_NS`] is held there until now less that; never back in
            // time (a sample that arrived after a later one takes its time), never after now.
            event_ns.max(time_ns.saturating_sub(LIVE_HOLD_NS)).max(self.last_time_ns).min(time_ns)
        } else {
            time_ns
        };
        self.last_time_ns = s.time_ns;
        if s.buttons & IN_RANGE != 0 {
            self.last_in_range = s;
        }
        let pose = if s.buttons & IN_RANGE != 0 { s } else { self.last_in_range };
        // The page's stream lost: no target to follow, the pen up.
        let hold = matches!(&self.source, Source::Console(c) if c.lost(time_ns));
        let down = is_pen_down(&s) && !hold;
        let t_br_pen = t_br_paper * self.map.t_paper_pen(&pose, down);
        PenTarget {
            header: Default::default(),
            tick,
            t_br_pen: to_row_major(&t_br_pen),
            force_n: if down { self.map.force_n(s.pressure) } else { 0.0 },
            pen_down: down as u32,
            source: self.kind as u32,
            hold: hold as u32,
            _pad: 0,
            sample: s,
        }
    }

    /// Samples rejected by `step` so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Why the last rejected sample was rejected.
    pub fn last_rejection(&self) -> Option<SampleError> {
        self.last_rejection
    }

    /// The space map in use.
    pub fn map(&self) -> &SpaceMap {
        &self.map
    }

    /// The source.
    pub fn source(&self) -> &Source {
        &self.source
    }

    /// The simulated operator, to hand it the views and take its keys (`None` for any other
    /// source).
    pub fn operator_mut(&mut self) -> Option<&mut OperatorSource> {
        match &mut self.source {
            Source::Operator(o) => Some(o),
            _ => None,
        }
    }

    /// The page's source, to hand it the console's samples (`None` for any other source).
    pub fn console_mut(&mut self) -> Option<&mut ConsoleSource> {
        match &mut self.source {
            Source::Console(c) => Some(c),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use core::f64::consts::FRAC_PI_2;

    use nalgebra::{Matrix4, Translation3, UnitQuaternion, Vector3, Vector4};

    use super::*;
    use crate::recording::RecordedSample;

    fn cfg() -> Config {
        Config::load(&Config::default_path()).unwrap()
    }

    fn paper() -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(0.6, -0.2, -0.05), UnitQuaternion::from_euler_angles(0.01, -0.02, 1.6))
    }

    fn matrix(m: &[f64; 16]) -> Matrix4<f64> {
        Matrix4::from_row_slice(m)
    }

    fn recording(samples: &[(f64, TabletSample)]) -> Source {
        let r = Recording {
            samples: samples.iter().map(|&(t_s, sample)| RecordedSample { t_s, sample }).collect(),
            rejected: vec![],
        };
        Source::Recording(RecordingSource::new(r).unwrap())
    }

    fn touching(x: f64, y: f64, pressure: f64) -> TabletSample {
        TabletSample {
            x,
            y,
            pressure,
            altitude_rad: FRAC_PI_2,
            azimuth_rad: 0.0,
            buttons: TOUCH | IN_RANGE,
            ..Default::default()
        }
    }

    #[test]
    fn sources_parse_from_the_command_line() {
        assert_eq!("circle".parse::<SourceSpec>().unwrap(), SourceSpec::Shape(ReferenceShape::Circle));
        assert_eq!("replay:a.rec".parse::<SourceSpec>().unwrap(), SourceSpec::Replay("a.rec".into()));
        assert_eq!(
            "device:/dev/input/event3".parse::<SourceSpec>().unwrap(),
            SourceSpec::Device("/dev/input/event3".into())
        );
        assert_eq!("events:x.ev".parse::<SourceSpec>().unwrap(), SourceSpec::Events("x.ev".into()));
        assert!("replay:".parse::<SourceSpec>().is_err());
        assert!("blob".parse::<SourceSpec>().unwrap_err().to_string().contains("'blob'"));
    }

    #[test]
    fn a_touching_sample_becomes_the_paper_point_in_the_base_frame_with_its_force() {
        let c = cfg();
        let (w, h) = (c.scene.paper.size_m[0], c.scene.paper.size_m[1]);
        let mut io =
            TabletIo::new(&c, recording(&[(0.45, touching(0.25, 0.75, 0.5)), (0.55, touching(0.25, 0.75, 0.5))]));
        let t = io.step(35, 500_000_000, &paper());
        // Independently: the tip's homogeneous point (x W, y H, 0, 1) through the 4x4 paper pose.
        let p = paper().to_homogeneous() * Vector4::new(0.25 * w, 0.75 * h, 0.0, 1.0);
        let m = matrix(&t.t_br_pen);
        assert!((m.column(3) - p).norm() < 1e-12);
        // Upright: the pen's z is the paper's -z.
        let z_paper = paper().rotation * Vector3::z();
        assert!((m.fixed_view::<3, 1>(0, 2) + z_paper).norm() < 1e-12);
        let expect_force = c.tablet.force_min_n + 0.5 * (c.tablet.force_max_n - c.tablet.force_min_n);
        assert_eq!((t.tick, t.pen_down, t.source), (35, 1, SourceKind::Recording as u32));
        assert!((t.force_n - expect_force).abs() < 1e-12);
        assert_eq!(t.sample.time_ns, 500_000_000);
    }

    #[test]
    fn a_bad_sample_is_counted_and_the_last_good_one_held() {
        let c = cfg();
        let bad = TabletSample { x: 1.5, ..touching(0.3, 0.3, 0.2) };
        let mut io =
            TabletIo::new(&c, recording(&[(0.0, touching(0.2, 0.3, 0.2)), (0.2, bad), (0.4, touching(0.4, 0.3, 0.2))]));
        let a = io.step(0, 100_000_000, &paper());
        let b = io.step(1, 300_000_000, &paper());
        assert_eq!(io.rejected(), 1);
        assert!(matches!(io.last_rejection(), Some(SampleError::OutOfRange { field: "x", .. })));
        assert_eq!(a.t_br_pen, b.t_br_pen);
        assert_eq!(b.sample.x, 0.2);
        assert_eq!(b.sample.time_ns, 300_000_000);
        let c2 = io.step(2, 400_000_000, &paper());
        assert!(c2.t_br_pen.iter().all(|v| v.is_finite()) && c2.sample.x == 0.4);
    }

    #[test]
    fn the_pen_stays_up_over_its_last_position_when_it_leaves_and_after_the_end() {
        let c = cfg();
        let away = TabletSample { x: 0.0, y: 0.0, buttons: 0, ..touching(0.0, 0.0, 0.0) };
        let mut io = TabletIo::new(
            &c,
            recording(&[(0.0, touching(0.6, 0.4, 0.7)), (0.5, away), (1.0, touching(0.1, 0.1, 0.7))]),
        );
        let down = io.step(0, 0, &paper());
        let up = io.step(1, 700_000_000, &paper());
        assert_eq!((down.pen_down, up.pen_down, up.force_n), (1, 0, 0.0));
        let (md, mu) = (matrix(&down.t_br_pen), matrix(&up.t_br_pen));
        let lift = mu.column(3) - md.column(3);
        let normal = paper().rotation * Vector3::z();
        assert!((lift.xyz() - c.tablet.pen_up_height_m * normal).norm() < 1e-12, "{lift}");
        // After the end (1.0 s): pen up over the last sample.
        assert!(!io.finished(1_000_000_000) && io.finished(1_000_000_001));
        let end = io.step(2, 2_000_000_000, &paper());
        assert_eq!(end.pen_down, 0);
        assert_eq!((end.sample.x, end.sample.buttons & TOUCH), (0.1, 0));
    }

    #[test]
    fn a_far_future_sample_lifts_the_pen_after_the_interpolation_limit_and_it_comes_down_there() {
        let c = cfg();
        let mut io = TabletIo::new(
            &c,
            recording(&[
                (0.0, touching(0.3, 0.4, 0.6)),
                (0.005, touching(0.3, 0.4, 0.6)),
                (600.0, touching(0.6, 0.4, 0.6)),
                (600.005, touching(0.6, 0.4, 0.6)),
            ]),
        );
        let ms = 1_000_000;
        let pressing = io.step(0, 100 * ms, &paper());
        assert_eq!(pressing.pen_down, 1);
        // Down for at most the limit after the last sample, then up over the same spot all gap long.
        assert_eq!(io.step(1, 105 * ms, &paper()).pen_down, 1);
        for t_ns in [106 * ms, 1_000 * ms, 599_999 * ms] {
            let up = io.step(2, t_ns, &paper());
            assert_eq!((up.pen_down, up.force_n), (0, 0.0), "at {t_ns} ns");
            let lift = matrix(&up.t_br_pen).column(3) - matrix(&pressing.t_br_pen).column(3);
            let normal = paper().rotation * Vector3::z();
            assert!((lift.xyz() - c.tablet.pen_up_height_m * normal).norm() < 1e-12, "{lift}");
        }
        let again = io.step(3, 600_000 * ms, &paper());
        assert_eq!((again.pen_down, again.sample.x), (1, 0.6));
        assert!(!io.finished(600_005 * ms) && io.finished(600_005 * ms + 1));
        assert_eq!(io.rejected(), 0);
    }

    #[test]
    fn before_any_sample_the_pen_waits_up_over_the_middle_of_the_paper() {
        let c = cfg();
        let out_of_range = TabletSample { buttons: 0, ..touching(0.9, 0.9, 0.0) };
        let mut io = TabletIo::new(&c, recording(&[(0.0, out_of_range)]));
        let t = io.step(0, 0, &paper());
        let expect = paper().to_homogeneous()
            * Vector4::new(0.5 * c.scene.paper.size_m[0], 0.5 * c.scene.paper.size_m[1], c.tablet.pen_up_height_m, 1.0);
        assert!((matrix(&t.t_br_pen).column(3) - expect).norm() < 1e-12);
    }

    #[test]
    fn shape_targets_follow_the_shape() {
        let c = cfg();
        let shape = ShapeSource::from_config(ReferenceShape::Square, &c).unwrap();
        let mut io = TabletIo::new(&c, Source::Shape(shape.clone()));
        io.start(1_000);
        let t = io.step(10, 1_000 + 2_000_000_000, &paper());
        assert_eq!(t.sample.x, shape.sample_at(2.0).x);
        assert_eq!((t.pen_down, t.source), (1, SourceKind::Shape as u32));
    }

    #[test]
    fn a_live_pen_keeps_the_persons_time_while_it_waits_or_holds_and_its_time_never_goes_back() {
        let c = cfg();
        let mut io = TabletIo::new(&c, Source::Console(ConsoleSource::new(100)));
        let ms = 1_000_000;
        let hold = LIVE_HOLD_NS / ms;
        // Before the page's first sample: waiting, the time following now.
        assert_eq!(io.step(0, 1_000 * ms, &paper()).sample.time_ns, (1_000 - hold) * ms);
        assert_eq!(io.step(1, 1_005 * ms, &paper()).sample.time_ns, (1_005 - hold) * ms);
        let page = |t_ms: u64, x: f64| shm_types::ConsolePen {
            sample: TabletSample { time_ns: t_ms * ms, ..touching(x, 0.5, 0.5) },
            ..Default::default()
        };
        // Moving: each sample's event time, the same for the targets between two samples.
        io.console_mut().unwrap().offer(&page(1_003, 0.2));
        let a = io.step(2, 1_010 * ms, &paper());
        assert_eq!((a.sample.time_ns, a.pen_down), (1_003 * ms, 1));
        assert_eq!(io.step(3, 1_015 * ms, &paper()).sample.time_ns, 1_003 * ms);
        io.console_mut().unwrap().offer(&page(1_017, 0.3));
        assert_eq!(io.step(4, 1_020 * ms, &paper()).sample.time_ns, 1_017 * ms);
        // One that arrives after a later one takes the later one's time.
        io.console_mut().unwrap().offer(&page(1_012, 0.31));
        let late = io.step(5, 1_025 * ms, &paper());
        assert_eq!((late.sample.time_ns, late.sample.x), (1_017 * ms, 0.31));
        // Stale (over 100 ms since the page spoke): up over the same spot, at the same time, and
        // marked lost for rt-control.
        let up = io.step(6, 1_200 * ms, &paper());
        assert_eq!((up.pen_down, up.hold, up.sample.time_ns, up.sample.x), (0, 1, 1_017 * ms, 0.31));
        // Held (here: up, waiting) longer than the hold: the time follows now, the hold behind.
        let t = 1_017 + hold + 40;
        assert_eq!(io.step(7, t * ms, &paper()).sample.time_ns, (t - hold) * ms);
    }

    #[test]
    fn calibrations_are_checked() {
        let mut cal = PaperCalibration { t_br_paper: to_row_major(&paper()), valid: 1, ..Default::default() };
        assert!((calibrated_t_br_paper(&cal).unwrap().to_homogeneous() - paper().to_homogeneous()).abs().max() < 1e-12);
        cal.valid = 0;
        assert_eq!(calibrated_t_br_paper(&cal), Err(CalibrationError::NotValid));
        cal.valid = 1;
        cal.t_br_paper[0] = f64::NAN;
        assert!(matches!(calibrated_t_br_paper(&cal), Err(CalibrationError::BadPose(_))));
    }
}
