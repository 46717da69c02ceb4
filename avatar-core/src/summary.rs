//! What each process reports at the end of a run, `<process>_summary.json` in its `--out` folder:
//! one typed definition each, written by the process and read back by the supervisor with the
//! same type (serde both ways), so a renamed or retyped field is a compile error on both sides,
//! not a `null` in `metrics.json`.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::config::Mode;
use crate::histogram;

/// Percentiles of a duration or a distance, in the unit the field's name says.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p99: f64,
    /// 99.9th percentile (absent in summaries written before it existed).
    #[serde(default)]
    pub p999: f64,
    pub max: f64,
    /// Samples behind them.
    pub count: u64,
}

impl Percentiles {
    /// From a histogram's summary (microseconds), scaled by `scale` (1e-3 for milliseconds).
    pub fn scaled(s: histogram::Summary, scale: f64) -> Self {
        Self { p50: s.p50 * scale, p99: s.p99 * scale, p999: s.p999 * scale, max: s.max * scale, count: s.count }
    }
}

impl From<histogram::Summary> for Percentiles {
    fn from(s: histogram::Summary) -> Self {
        Self::scaled(s, 1.0)
    }
}

/// Why a summary cannot be written or read.
#[derive(Debug)]
pub enum SummaryError {
    /// The file system refused.
    Io { path: PathBuf, source: std::io::Error },
    /// The file is not the summary its reader expects (a process that crashed while writing,
    /// another version of it).
    Malformed { path: PathBuf, reason: String },
}

impl fmt::Display for SummaryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Malformed { path, reason } => write!(f, "{}: not a process summary: {reason}", path.display()),
        }
    }
}

impl std::error::Error for SummaryError {}

/// A process's end-of-run summary.
pub trait Summary: Serialize + DeserializeOwned {
    /// Its file name in the run folder.
    const FILE: &'static str;

    /// Writes `dir/FILE` whole or not at all ([`crate::whole_file`]).
    fn write(&self, dir: &Path) -> Result<PathBuf, SummaryError> {
        let path = dir.join(Self::FILE);
        let mut text = serde_json::to_string_pretty(self)
            .map_err(|e| SummaryError::Malformed { path: path.clone(), reason: e.to_string() })?;
        text.push('\n');
        crate::whole_file::write(&path, text.as_bytes())
            .map_err(|source| SummaryError::Io { path: path.clone(), source })?;
        Ok(path)
    }

    /// Reads `dir/FILE`.
    fn read(dir: &Path) -> Result<Self, SummaryError> {
        let path = dir.join(Self::FILE);
        let text = std::fs::read_to_string(&path).map_err(|source| SummaryError::Io { path: path.clone(), source })?;
        serde_json::from_str(&text).map_err(|e| SummaryError::Malformed { path, reason: e.to_string() })
    }
}

/// One arm at the end of a simulator run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmSummary {
    /// `drawing` or `camera`.
    pub arm: String,
    /// `shm_types::RobotMode::as_str`.
    pub mode: String,
    /// `shm_types::StopReason::as_str`.
    pub stop_reason: String,
    pub lost_commands: u64,
    /// Share of the last 100 commands that arrived in time.
    pub success_rate: f64,
    /// How the arm was commanded: `iceoryx2` (shared memory) or `fci` (the simulator's FCI
    /// endpoint, `sim --fci`).
    #[serde(default)]
    pub transport: String,
    /// Ticks of the control session whose command arrived in time (with `lost_commands`, the
    /// loss per 10 000).
    #[serde(default)]
    pub commands_on_time: u64,
    /// Commands that answered an older state than the last sent (dropped).
    #[serde(default)]
    pub commands_late: u64,
    /// Realtime: from a state's send to the arrival of the command answering it (iceoryx2: to the
    /// command's send stamp, the same clock), us.
    #[serde(default)]
    pub round_trip_us: Percentiles,
}

/// The canvas the simulator wrote.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CanvasFile {
    pub file: String,
    pub width: usize,
    pub height: usize,
    pub pixel_m: f64,
}

/// The count and digest of every message a process published on a topic
/// (`crate::record_batch::Digest`), for a reader of the log to check against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Published {
    pub record: String,
    pub record_bytes: usize,
    pub count: u64,
    /// 16 hex digits.
    pub digest: String,
}

/// `sim_summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimSummary {
    pub mode: Mode,
    pub ticks: u64,
    pub wall_time_s: f64,
    pub arms: Vec<ArmSummary>,
    pub inked_pixels: u64,
    pub canvas: CanvasFile,
    /// Commands refused as malformed (an `enabled` flag other than 0 or 1).
    pub rejected_commands: u64,
    pub states_published: Published,
    pub tick_compute_us: Percentiles,
    /// Realtime: how late each tick woke.
    pub wakeup_latency_us: Percentiles,
    /// Realtime: ticks caught up after the simulator itself was held up.
    pub caught_up_ticks: u64,
    /// Heap allocations in the ticks after the first hundred (`ticks_counted` of them), from the
    /// wait for the command to the state published, outside the transport's sends: 0.
    pub tick_allocations: u64,
    /// Those inside the sends (iceoryx2 0.10: one per sample, `avatar_core::alloc_count`).
    pub transport_allocations: u64,
    /// The sends those are in, as the process counted them (0 in a summary from before).
    #[serde(default)]
    pub transport_sends: u64,
    pub ticks_counted: u64,
}

impl Summary for SimSummary {
    const FILE: &'static str = "sim_summary.json";
}

/// `rt_control_summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RtControlSummary {
    pub ticks: u64,
    /// What went wrong on an arm's FCI connection (a reflex, a lost connection, a motion that
    /// did not finish); empty on shared memory.
    #[serde(default)]
    pub robot_errors: Vec<String>,
    /// What ended the run, as printed.
    pub ended: String,
    /// Ticks in each phase, by `shm_types::Phase::as_str`.
    pub phase_ticks: BTreeMap<String, u64>,
    pub rejected_inputs: u64,
    pub invalid_messages: u64,
    pub target_waits_timed_out: u64,
    pub camera_waits_timed_out: u64,
    pub camera_held_ticks: u64,
    /// Lockstep: waits for the camera process's frames that ran out (`camera.lockstep_wait_ms`).
    pub view_waits_timed_out: u64,
    pub lookahead_ticks: u64,
    pub shaper_failures: u64,
    pub retimed_lag_ms: Percentiles,
    pub retimer_skipped_targets: u64,
    pub shaper_lag_pressing_mm: Percentiles,
    pub retimer_holds_expired: u64,
    pub cycle_compute_us: Percentiles,
    pub wakeup_latency_us: Percentiles,
    /// Realtime: the wake-up latencies as `(bin upper edge in us, samples)`, for `avatar jitter`'s
    /// histogram (0.1 us bins to 100 us, 1 % above).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wakeup_histogram_us: Vec<(f64, u64)>,
    /// Heap allocations in the loop's cycles after the first hundred (`cycles_counted` of them),
    /// from the wait for the state to the command sent, outside the transport's sends: 0.
    pub cycle_allocations: u64,
    /// Those inside the sends (iceoryx2 0.10: one per sample, `avatar_core::alloc_count`).
    pub transport_allocations: u64,
    /// The sends those are in, as the process counted them (0 in a summary from before).
    #[serde(default)]
    pub transport_sends: u64,
    pub cycles_counted: u64,
}

impl Summary for RtControlSummary {
    const FILE: &'static str = "rt_control_summary.json";
}

/// `planner_summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerSummary {
    /// `st`, `te` or `au`.
    pub camera: String,
    pub ended: String,
    pub frames: u64,
    pub viewpoint_quality_mean: f64,
    pub step_ms: Percentiles,
    pub overruns: u64,
    pub skipped_frames: u64,
    pub stale_frames: u64,
    pub unreachable_frames: u64,
    pub refused_keys: u64,
    /// `te`: key presses that stepped the camera's target.
    #[serde(default)]
    pub pressed_keys: u64,
    pub clearance_violations: u64,
    pub clearance_backoff_frames: u64,
    pub clearance_min_m: f64,
    pub invalid_messages: u64,
    pub drawn_points: u64,
    pub drawn_marks: u64,
    /// Heap allocations in the loop's cycles after the first hundred (`cycles_counted` of them),
    /// from the wait for the state to the report sent, outside the transport's sends.
    pub cycle_allocations: u64,
    /// Those inside the sends (iceoryx2 0.10: one per sample, `avatar_core::alloc_count`).
    pub transport_allocations: u64,
    /// The sends those are in, as the process counted them (0 in a summary from before).
    #[serde(default)]
    pub transport_sends: u64,
    pub cycles_counted: u64,
}

impl Summary for PlannerSummary {
    const FILE: &'static str = "planner_summary.json";
}

/// `camera_summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraSummary {
    pub ended: String,
    pub width: u32,
    pub height: u32,
    /// Frames rendered (and encoded).
    pub frames: u64,
    /// IDR access units among them.
    pub keyframes: u64,
    /// Frames made IDRs because a viewer of the console asked (an RTCP PLI or FIR).
    #[serde(default)]
    pub requested_keyframes: u64,
    /// Realtime: camera frames skipped because a frame overran.
    pub skipped_frames: u64,
    /// Frames rendered but missing from the video (the encoder failed, or the access unit was
    /// longer than the topic carries).
    pub video_missing_frames: u64,
    pub video_bytes: u64,
    /// Mean bit rate of the video over the frames, kbit/s.
    pub video_kbit_s: f64,
    pub render_ms: Percentiles,
    pub encode_ms: Percentiles,
    /// Share of the inked canvas the frames showed unoccluded, over every frame (1 while nothing
    /// was inked).
    pub visible_ink_fraction_mean: f64,
    pub visible_ink_fraction_min: f64,
    /// What the frames showed of the drawing (`camera::measure`), over every frame: the sheet's
    /// share of the frame, the resolution at the pen tip and over the visible ink (px/mm), the
    /// legible ink's share. `metrics.json` has the same over the drawing's frames, with p10.
    #[serde(default)]
    pub sheet_share: MeanMin,
    #[serde(default)]
    pub px_per_mm_tip: MeanMin,
    #[serde(default)]
    pub px_per_mm_ink: MeanMin,
    #[serde(default)]
    pub legible_ink_fraction: MeanMin,
    /// Canvas pixels inked, as the camera's copy has them, and those it missed (lost deltas not
    /// yet mended from a snapshot).
    pub ink_pixels: u64,
    pub ink_pixels_missed: u64,
    /// The simulator's whole canvas taken over (at the start, and after a gap).
    pub ink_snapshots: u64,
    pub invalid_messages: u64,
    /// Heap allocations in the loop's cycles after the first hundred, outside the transport's
    /// sends.
    pub cycle_allocations: u64,
    pub transport_allocations: u64,
    /// The sends those are in, as the process counted them (0 in a summary from before).
    #[serde(default)]
    pub transport_sends: u64,
    pub cycles_counted: u64,
}

impl Summary for CameraSummary {
    const FILE: &'static str = "camera_summary.json";
}

/// A mean and a minimum over frames (the frames without a value left out).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MeanMin {
    pub mean: f64,
    pub min: f64,
    /// Frames with a value.
    pub frames: u64,
}

/// Accumulates a [`MeanMin`] without allocating.
#[derive(Debug, Clone, Copy, Default)]
pub struct MeanMinAcc {
    sum: f64,
    min: f64,
    n: u64,
}

impl MeanMinAcc {
    /// Adds one frame's value.
    pub fn add(&mut self, v: f64) {
        self.min = if self.n == 0 { v } else { self.min.min(v) };
        self.sum += v;
        self.n += 1;
    }

    /// The mean and minimum so far (zeros without a value).
    pub fn get(&self) -> MeanMin {
        MeanMin { mean: if self.n > 0 { self.sum / self.n as f64 } else { 0.0 }, min: self.min, frames: self.n }
    }
}

/// `tablet_io_summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TabletIoSummary {
    /// Samples in the source; `None` for a live tablet.
    pub samples: Option<u64>,
    /// The source's duration, s; `None` for a live tablet.
    pub duration_s: Option<f64>,
    pub rejected_at_read: u64,
    pub rejected_while_streaming: u64,
    /// Their sum.
    pub rejected: u64,
    pub targets_published: u64,
    /// The tick of the last target published.
    pub last_tick: Option<u64>,
    /// Targets the transport refused.
    pub send_failures: u64,
    /// Gaps in a recording longer than a sample period allows.
    pub long_gaps: u64,
    /// `--source console`: samples from the page, those the page numbered that never arrived,
    /// and the times a stale sample (a stalled connection) lifted the pen; `None` otherwise.
    #[serde(default)]
    pub page: Option<PageInput>,
    /// `--source operator:..`: what the simulated operator drew and did; `None` otherwise.
    #[serde(default)]
    pub operator: Option<OperatorInput>,
    /// Heap allocations in the loop's cycles after the first hundred (`cycles_counted` of them),
    /// outside the transport's sends.
    pub cycle_allocations: u64,
    /// Those inside the sends (iceoryx2 0.10: one per sample, `avatar_core::alloc_count`).
    pub transport_allocations: u64,
    /// The sends those are in, as the process counted them (0 in a summary from before).
    #[serde(default)]
    pub transport_sends: u64,
    pub cycles_counted: u64,
}

/// What tablet-io counted of the page's samples (`TabletIoSummary::page`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PageInput {
    pub samples: u64,
    pub missing: u64,
    pub stale_lifts: u64,
}

/// What the simulated operator did (`TabletIoSummary::operator`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatorInput {
    /// This trial's speed along the path, m/s, and size against the reference.
    pub speed_m_s: f64,
    pub scale: f64,
    /// Its drawing without pauses, s.
    pub nominal_duration_s: f64,
    /// Whether it steered the camera (`te`).
    pub steering: bool,
    /// Camera keys pressed (and sent), steering episodes, and the time they kept it from drawing, s.
    pub keys: u64,
    pub keys_sent: u64,
    pub episodes: u64,
    pub steering_s: f64,
    /// Drawing time the frame did not show the pen tip, s.
    pub unseen_s: f64,
    /// The hand's largest distance from its reference, m.
    pub max_error_m: f64,
    /// Lockstep: frames that came too late to be seen on time; camera reports that failed their check.
    pub views_late: u64,
    pub invalid_reports: u64,
}

impl Summary for TabletIoSummary {
    const FILE: &'static str = "tablet_io_summary.json";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_summary_reads_back_as_written_and_a_foreign_file_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("avatar-summary-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let s = TabletIoSummary {
            samples: None,
            duration_s: Some(1.5),
            rejected_at_read: 1,
            rejected_while_streaming: 2,
            rejected: 3,
            targets_published: 300,
            last_tick: Some(1500),
            send_failures: 0,
            long_gaps: 0,
            page: Some(PageInput { samples: 10, missing: 1, stale_lifts: 0 }),
            operator: Some(OperatorInput {
                speed_m_s: 0.05,
                scale: 1.02,
                nominal_duration_s: 12.5,
                steering: true,
                keys: 12,
                keys_sent: 12,
                episodes: 2,
                steering_s: 4.5,
                unseen_s: 1.25,
                max_error_m: 0.004,
                views_late: 0,
                invalid_reports: 0,
            }),
            cycle_allocations: 0,
            transport_allocations: 300,
            transport_sends: 300,
            cycles_counted: 1400,
        };
        let path = s.write(&dir).unwrap();
        assert_eq!(path, dir.join("tablet_io_summary.json"));
        assert_eq!(TabletIoSummary::read(&dir).unwrap(), s);
        std::fs::write(dir.join(PlannerSummary::FILE), "{\"camera\": \"au\"}").unwrap();
        let e = PlannerSummary::read(&dir).unwrap_err();
        assert!(matches!(e, SummaryError::Malformed { .. }) && e.to_string().contains("planner_summary.json"), "{e}");
        let e = SimSummary::read(&dir).unwrap_err();
        assert!(matches!(e, SummaryError::Io { .. }) && e.to_string().contains("sim_summary.json"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
