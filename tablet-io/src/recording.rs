//! Recorded tablet samples: a small text format, its reader and writer, and [`RecordingSource`],
//! which replays a recording at any requested time.
//!
//! # Format `avatar tablet recording v1`
//!
//! ```text
//! # avatar tablet recording v1
//! # t_s x y pressure altitude_rad azimuth_rad buttons
//! 0.000 0.5000 0.5000 0.00 1.5708 0.00 2
//! 0.005 0.5010 0.5000 0.31 1.4000 0.70 3   # comments may follow a sample
//! ```
//!
//! - The first non-blank line is exactly `# avatar tablet recording v1`.
//! - `#` starts a comment, to the end of the line; blank lines are ignored.
//! - Every other line is one sample of seven whitespace-separated fields: `t_s` seconds since the
//!   recording began (strictly increasing), `x` and `y` in `[0, 1]` (x along the tablet's width,
//!   which maps onto the paper's long edge; y along its height), `pressure` in `[0, 1]`,
//!   `altitude_rad` in `[0, pi/2]` (pi/2 upright), `azimuth_rad` in `[0, 2 pi)` (from +x towards
//!   +y, the direction the back of the pen leans to), `buttons` as in
//!   [`shm_types::TabletSample::buttons`] (decimal or `0x` hex).
//! - A line that is not seven numbers is a syntax error: the file is refused, naming it and the
//!   line. A line of seven numbers whose values are unusable (NaN, infinite, out of range beyond
//!   [`crate::sample::RANGE_TOLERANCE`], unknown button bits, a time not after the previous one) is
//!   *rejected*: left out of the recording and listed in [`Recording::rejected`] with its line
//!   number, so that one bad sample does not stop a replay.

use std::io::Write;
use std::path::{Path, PathBuf};

use shm_types::TabletSample;

use crate::sample::{SampleError, TOUCH, validate};

/// The header line of the format.
pub const HEADER: &str = "# avatar tablet recording v1";

/// Samples further apart than this are not interpolated between (the pen was lost), s.
pub const MAX_INTERPOLATION_GAP_S: f64 = 0.1;

/// [`MAX_INTERPOLATION_GAP_S`] in ns. Gaps are compared on whole nanoseconds (each time rounded to
/// the nearest ns), so that a gap written `0.100` in the file, which subtracts to 0.1 + 3e-17 in
/// f64, is exactly the limit and is interpolated.
pub const MAX_INTERPOLATION_GAP_NS: i64 = 100_000_000;

/// A time in s as whole nanoseconds (rounded to the nearest).
fn to_ns(t_s: f64) -> i64 {
    (t_s * 1e9).round() as i64
}

/// One recorded sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedSample {
    /// Seconds since the recording began.
    pub t_s: f64,
    /// The sample (`time_ns` is not stored in the file and reads as 0).
    pub sample: TabletSample,
}

/// Why a sample line was left out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LineRejection {
    /// A value is unusable.
    Sample(SampleError),
    /// `t_s` is NaN, infinite or negative.
    BadTime {
        /// The value.
        t_s: f64,
    },
    /// `t_s` is not after the previous sample's.
    TimeNotIncreasing {
        /// This line's time, s.
        t_s: f64,
        /// The previous accepted sample's time, s.
        previous_s: f64,
    },
}

impl core::fmt::Display for LineRejection {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Sample(e) => write!(f, "{e}"),
            Self::BadTime { t_s } => write!(f, "t_s = {t_s} is not a time >= 0"),
            Self::TimeNotIncreasing { t_s, previous_s } => {
                write!(f, "t_s = {t_s} is not after the previous sample's {previous_s}")
            }
        }
    }
}

/// A sample line left out of a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RejectedLine {
    /// 1-based line number.
    pub line: usize,
    /// Why.
    pub reason: LineRejection,
}

/// Why a recording could not be read.
#[derive(Debug)]
pub enum RecordingError {
    /// The file could not be read.
    Read {
        /// The file.
        file: PathBuf,
        /// The OS error.
        reason: String,
    },
    /// The first non-blank line is not [`HEADER`].
    MissingHeader {
        /// The file.
        file: PathBuf,
        /// 1-based line number of what was found instead (0: the file is empty).
        line: usize,
    },
    /// A sample line is not seven numbers.
    Syntax {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// No usable sample.
    Empty {
        /// The file.
        file: PathBuf,
        /// Sample lines rejected.
        rejected: usize,
    },
}

impl core::fmt::Display for RecordingError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Read { file, reason } => write!(f, "cannot read recording {}: {reason}", file.display()),
            Self::MissingHeader { file, line } => {
                write!(f, "recording {} line {line}: expected the header '{HEADER}'", file.display())
            }
            Self::Syntax { file, line, reason } => write!(f, "recording {} line {line}: {reason}", file.display()),
            Self::Empty { file, rejected } => {
                write!(f, "recording {} holds no usable sample ({rejected} lines rejected)", file.display())
            }
        }
    }
}

impl std::error::Error for RecordingError {}

/// A recording: accepted samples in time order and the lines that were left out.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// Accepted samples, `t_s` strictly increasing.
    pub samples: Vec<RecordedSample>,
    /// Sample lines left out, in file order.
    pub rejected: Vec<RejectedLine>,
}

impl Recording {
    /// Reads a recording file.
    pub fn load(path: &Path) -> Result<Recording, RecordingError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| RecordingError::Read { file: path.to_path_buf(), reason: e.to_string() })?;
        Self::parse(&text, path)
    }

    /// Parses `text` as if read from `file` (named in errors).
    pub fn parse(text: &str, file: &Path) -> Result<Recording, RecordingError> {
        let mut rec = Recording::default();
        let mut header_seen = false;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            if !header_seen {
                if raw.trim().is_empty() {
                    continue;
                }
                if raw.trim_end() != HEADER {
                    return Err(RecordingError::MissingHeader { file: file.to_path_buf(), line });
                }
                header_seen = true;
                continue;
            }
            let body = raw.split('#').next().unwrap_or("").trim();
            if body.is_empty() {
                continue;
            }
            let syntax = |reason: String| RecordingError::Syntax { file: file.to_path_buf(), line, reason };
            let fields: Vec<&str> = body.split_whitespace().collect();
            if fields.len() != 7 {
                return Err(syntax(format!(
                    "expected 7 fields (t_s x y pressure altitude_rad azimuth_rad buttons), found {}",
                    fields.len()
                )));
            }
            const NAMES: [&str; 6] = ["t_s", "x", "y", "pressure", "altitude_rad", "azimuth_rad"];
            let mut v = [0.0; 6];
            for (k, name) in NAMES.iter().enumerate() {
                v[k] = fields[k].parse().map_err(|_| syntax(format!("{name} '{}' is not a number", fields[k])))?;
            }
            let b = fields[6];
            let buttons = match b.strip_prefix("0x") {
                Some(hex) => u32::from_str_radix(hex, 16),
                None => b.parse(),
            }
            .map_err(|_| syntax(format!("buttons '{b}' is not an unsigned integer")))?;
            let t_s = v[0];
            let raw_sample = TabletSample {
                x: v[1],
                y: v[2],
                pressure: v[3],
                altitude_rad: v[4],
                azimuth_rad: v[5],
                buttons,
                ..Default::default()
            };
            let reason = if !(t_s.is_finite() && t_s >= 0.0) {
                Some(LineRejection::BadTime { t_s })
            } else if let Some(prev) = rec.samples.last()
                && t_s <= prev.t_s
            {
                Some(LineRejection::TimeNotIncreasing { t_s, previous_s: prev.t_s })
            } else {
                match validate(&raw_sample) {
                    Ok(sample) => {
                        rec.samples.push(RecordedSample { t_s, sample });
                        None
                    }
                    Err(e) => Some(LineRejection::Sample(e)),
                }
            };
            if let Some(reason) = reason {
                rec.rejected.push(RejectedLine { line, reason });
            }
        }
        if !header_seen {
            return Err(RecordingError::MissingHeader { file: file.to_path_buf(), line: 0 });
        }
        if rec.samples.is_empty() {
            return Err(RecordingError::Empty { file: file.to_path_buf(), rejected: rec.rejected.len() });
        }
        Ok(rec)
    }

    /// Writes the samples in the format above (values printed exactly, so that reading the file
    /// back gives the same numbers bit for bit).
    pub fn write(&self, mut w: impl Write) -> std::io::Result<()> {
        writeln!(w, "{HEADER}")?;
        writeln!(w, "# t_s x y pressure altitude_rad azimuth_rad buttons")?;
        for r in &self.samples {
            let s = &r.sample;
            writeln!(w, "{} {} {} {} {} {} {}", r.t_s, s.x, s.y, s.pressure, s.altitude_rad, s.azimuth_rad, s.buttons)?;
        }
        Ok(())
    }

    /// Writes the recording to `path`.
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
        self.write(&mut f)?;
        f.flush()
    }
}

/// Replays a [`Recording`]: the sample at any time, interpolated between neighbours.
///
/// Between two samples with the same `buttons` at most [`MAX_INTERPOLATION_GAP_S`] apart
/// (compared on whole ns, [`MAX_INTERPOLATION_GAP_NS`]), x, y, pressure and altitude are
/// interpolated linearly and the azimuth along the shorter arc; otherwise (a touch or a button
/// changes, or the pen was lost for a while) the earlier sample is held, but for at most
/// [`MAX_INTERPOLATION_GAP_S`]: later in a longer gap it is returned with the tip lifted (pressure
/// 0, touch bit clear, still in range: the pen hovers over its last position) until the next
/// sample, so that one far-off sample never presses the pen on one spot for the whole gap. Before
/// the first sample the first one is returned lifted; after the last, the last one the same way.
#[derive(Debug, Clone)]
pub struct RecordingSource {
    samples: Vec<RecordedSample>,
    /// Index of the sample at or before the last requested time.
    cursor: usize,
}

/// A recording with no samples cannot be replayed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmptyRecording;

impl core::fmt::Display for EmptyRecording {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("the recording holds no sample")
    }
}

impl std::error::Error for EmptyRecording {}

impl RecordingSource {
    /// Takes the samples of `recording` (time order, as [`Recording::parse`] guarantees).
    pub fn new(recording: Recording) -> Result<Self, EmptyRecording> {
        if recording.samples.is_empty() {
            return Err(EmptyRecording);
        }
        Ok(Self { samples: recording.samples, cursor: 0 })
    }

    /// Time of the last sample, s.
    pub fn duration_s(&self) -> f64 {
        self.samples[self.samples.len() - 1].t_s
    }

    /// The gaps between neighbouring samples longer than [`MAX_INTERPOLATION_GAP_S`] (during
    /// which the pen is lifted after the limit): how many, and the longest as (its start, its
    /// length), s.
    pub fn long_gaps(&self) -> (usize, Option<(f64, f64)>) {
        let mut count = 0;
        let mut longest: Option<(f64, f64)> = None;
        for w in self.samples.windows(2) {
            if to_ns(w[1].t_s) - to_ns(w[0].t_s) > MAX_INTERPOLATION_GAP_NS {
                count += 1;
                let len = w[1].t_s - w[0].t_s;
                if longest.is_none_or(|(_, l)| len > l) {
                    longest = Some((w[0].t_s, len));
                }
            }
        }
        (count, longest)
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Never true (a source holds at least one sample); for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The sample at `t_s` seconds into the recording. `time_ns` is left 0 (the caller stamps
    /// it). Allocation-free; amortised O(1) for increasing times.
    pub fn sample_at(&mut self, t_s: f64) -> TabletSample {
        let n = self.samples.len();
        if t_s < self.samples[0].t_s {
            return lifted(self.samples[0].sample);
        }
        if t_s >= self.samples[n - 1].t_s {
            return lifted(self.samples[n - 1].sample);
        }
        if self.samples[self.cursor].t_s > t_s {
            self.cursor = 0;
        }
        while self.cursor + 1 < n && self.samples[self.cursor + 1].t_s <= t_s {
            self.cursor += 1;
        }
        let a = self.samples[self.cursor];
        let b = self.samples[self.cursor + 1];
        let gap_ns = to_ns(b.t_s) - to_ns(a.t_s);
        if gap_ns > MAX_INTERPOLATION_GAP_NS && to_ns(t_s) - to_ns(a.t_s) > MAX_INTERPOLATION_GAP_NS {
            return lifted(a.sample);
        }
        if a.sample.buttons != b.sample.buttons || gap_ns > MAX_INTERPOLATION_GAP_NS {
            return a.sample;
        }
        let u = (t_s - a.t_s) / (b.t_s - a.t_s);
        let lerp = |p: f64, q: f64| p + u * (q - p);
        let (sa, sb) = (a.sample, b.sample);
        let mut d_az = (sb.azimuth_rad - sa.azimuth_rad).rem_euclid(core::f64::consts::TAU);
        if d_az > core::f64::consts::PI {
            d_az -= core::f64::consts::TAU;
        }
        TabletSample {
            x: lerp(sa.x, sb.x),
            y: lerp(sa.y, sb.y),
            pressure: lerp(sa.pressure, sb.pressure),
            altitude_rad: lerp(sa.altitude_rad, sb.altitude_rad),
            azimuth_rad: (sa.azimuth_rad + u * d_az).rem_euclid(core::f64::consts::TAU),
            ..sa
        }
    }
}

fn lifted(mut s: TabletSample) -> TabletSample {
    s.buttons &= !TOUCH;
    s.pressure = 0.0;
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file() -> &'static Path {
        Path::new("test.rec")
    }

    fn rec(samples: &[(f64, f64, u32)]) -> Recording {
        Recording {
            samples: samples
                .iter()
                .map(|&(t_s, x, buttons)| RecordedSample {
                    t_s,
                    sample: TabletSample {
                        x,
                        y: 0.5,
                        pressure: 0.5,
                        altitude_rad: 1.2,
                        azimuth_rad: 6.2,
                        buttons,
                        ..Default::default()
                    },
                })
                .collect(),
            rejected: vec![],
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let mut r = rec(&[(0.0, 0.1, 2), (0.005, 0.2, 3), (0.01, 0.30000000000000004, 3)]);
        r.samples[1].sample.azimuth_rad = 1.0 / 3.0;
        r.samples[2].sample.altitude_rad = core::f64::consts::FRAC_PI_2;
        let mut text = Vec::new();
        r.write(&mut text).unwrap();
        let back = Recording::parse(std::str::from_utf8(&text).unwrap(), file()).unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn comments_blank_lines_and_hex_buttons() {
        let text =
            "\n# avatar tablet recording v1\n# a comment\n\n0 0.1 0.2 0 1.5 0 0x2 # hover\n0.5 0.1 0.2 0.3 1.5 0 3\n";
        let r = Recording::parse(text, file()).unwrap();
        assert_eq!(r.samples.len(), 2);
        assert_eq!(r.samples[0].sample.buttons, 2);
        assert_eq!(r.samples[1].t_s, 0.5);
    }

    #[test]
    fn structural_errors_name_the_file_and_line() {
        let e = Recording::parse("0 1 2\n", file()).unwrap_err().to_string();
        assert!(e.contains("test.rec line 1") && e.contains("header"), "{e}");
        let e = Recording::parse("", file()).unwrap_err().to_string();
        assert!(e.contains("header"), "{e}");
        let e = Recording::parse(&format!("{HEADER}\n0 0.1 0.2 0 1.5 0 2\n0.1 0.1 0.2 0 1.5 2\n"), file())
            .unwrap_err()
            .to_string();
        assert!(e.contains("test.rec line 3") && e.contains("found 6"), "{e}");
        let e = Recording::parse(&format!("{HEADER}\n0 0.1 zero 0 1.5 0 2\n"), file()).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("y 'zero'"), "{e}");
        let e = Recording::parse(&format!("{HEADER}\n0 0.1 0.2 0 1.5 0 -1\n"), file()).unwrap_err().to_string();
        assert!(e.contains("buttons '-1'"), "{e}");
    }

    #[test]
    fn bad_values_are_rejected_with_their_line_and_the_rest_is_kept() {
        let text = format!(
            "{HEADER}\n0.00 0.1 0.2 0.5 1.5 0 3\n0.01 NaN 0.2 0.5 1.5 0 3\n0.02 1.5 0.2 0.5 1.5 0 3\n\
             0.03 0.1 0.2 0.5 1.5 0 64\n0.03 0.1 0.2 0.5 1.5 0 3\n0.005 0.1 0.2 0.5 1.5 0 3\n\
             inf 0.1 0.2 0.5 1.5 0 3\n0.04 1.004 0.2 0.5 1.5 0 3\n"
        );
        let r = Recording::parse(&text, file()).unwrap();
        let lines: Vec<usize> = r.rejected.iter().map(|l| l.line).collect();
        assert_eq!(lines, [3, 4, 5, 7, 8]);
        assert_eq!(r.rejected[0].reason, LineRejection::Sample(SampleError::NonFinite { field: "x" }));
        assert!(matches!(r.rejected[1].reason, LineRejection::Sample(SampleError::OutOfRange { field: "x", .. })));
        assert!(matches!(r.rejected[2].reason, LineRejection::Sample(SampleError::UnknownButtons { buttons: 64 })));
        assert!(matches!(r.rejected[3].reason, LineRejection::TimeNotIncreasing { .. }));
        assert!(matches!(r.rejected[4].reason, LineRejection::BadTime { .. }));
        let ts: Vec<f64> = r.samples.iter().map(|s| s.t_s).collect();
        assert_eq!(ts, [0.0, 0.03, 0.04]);
        // Within the tolerance: clamped.
        assert_eq!(r.samples[2].sample.x, 1.0);
        let only_bad = format!("{HEADER}\n0 NaN 0.2 0.5 1.5 0 3\n");
        assert!(matches!(Recording::parse(&only_bad, file()), Err(RecordingError::Empty { rejected: 1, .. })));
    }

    #[test]
    fn replay_interpolates_holds_and_lifts() {
        let mut src =
            RecordingSource::new(rec(&[(1.0, 0.1, 3), (1.01, 0.2, 3), (1.02, 0.3, 2), (1.5, 0.9, 2)])).unwrap();
        // Before the first sample: the first, lifted.
        let s = src.sample_at(0.0);
        assert_eq!((s.x, s.buttons, s.pressure), (0.1, 2, 0.0));
        // Linear between samples with the same buttons; azimuth 6.2 -> 6.2 stays put.
        let s = src.sample_at(1.0025);
        assert!((s.x - 0.125).abs() < 1e-12, "{}", s.x);
        assert_eq!(s.buttons, 3);
        // Held across a button change and across a long gap.
        assert_eq!(src.sample_at(1.015).x, 0.2);
        assert_eq!(src.sample_at(1.4).x, 0.3);
        // After the end: the last, lifted. And backwards in time works too.
        let s = src.sample_at(9.0);
        assert_eq!((s.x, s.buttons), (0.9, 2));
        assert!((src.sample_at(1.005).x - 0.15).abs() < 1e-12);
        assert_eq!(src.duration_s(), 1.5);
    }

    #[test]
    fn a_gap_of_exactly_the_limit_written_with_three_decimals_is_interpolated() {
        // 10 Hz, as a file would say it: 0.300 -> 0.400 subtracts to 0.10000000000000003 in f64.
        let text = format!(
            "{HEADER}\n0.000 0.10 0.5 0.5 1.5 0 3\n0.100 0.20 0.5 0.5 1.5 0 3\n0.200 0.30 0.5 0.5 1.5 0 3\n\
             0.300 0.40 0.5 0.5 1.5 0 3\n0.400 0.50 0.5 0.5 1.5 0 3\n0.501 0.60 0.5 0.5 1.5 0 3\n"
        );
        let r = Recording::parse(&text, file()).unwrap();
        assert!(r.samples[4].t_s - r.samples[3].t_s > MAX_INTERPOLATION_GAP_S, "the f64 difference exceeds 0.1");
        let mut src = RecordingSource::new(r).unwrap();
        for (t, x) in [(0.05, 0.15), (0.15, 0.25), (0.25, 0.35), (0.35, 0.45)] {
            let s = src.sample_at(t);
            assert!((s.x - x).abs() < 1e-9, "at {t} s: x {} instead of {x}", s.x);
            assert_eq!(s.buttons, 3);
        }
        // 0.101 s is longer than the limit: held (not interpolated), then lifted.
        assert_eq!(src.sample_at(0.45).x, 0.5);
        assert_eq!(src.long_gaps(), (1, Some((0.4, 0.501 - 0.4))));
    }

    #[test]
    fn in_a_gap_longer_than_the_limit_the_pen_is_held_for_the_limit_then_lifted_until_the_next_sample() {
        let mut src =
            RecordingSource::new(rec(&[(0.0, 0.1, 3), (0.005, 0.2, 3), (600.0, 0.7, 3), (600.005, 0.8, 3)])).unwrap();
        // Within the limit after the last sample before the gap: held, pressing.
        for t in [0.005, 0.05, 0.105] {
            let s = src.sample_at(t);
            assert_eq!((s.x, s.buttons, s.pressure), (0.2, 3, 0.5), "at {t} s");
        }
        // Beyond it, for the rest of the gap: over the same spot, in range, tip lifted.
        for t in [0.106, 1.0, 300.0, 599.999] {
            let s = src.sample_at(t);
            assert_eq!((s.x, s.buttons, s.pressure), (0.2, 2, 0.0), "at {t} s");
        }
        // Down again at the next sample.
        let s = src.sample_at(600.0);
        assert_eq!((s.x, s.buttons, s.pressure), (0.7, 3, 0.5));
        assert!((src.sample_at(600.0025).x - 0.75).abs() < 1e-9);
        // The duration is the recording's own.
        assert_eq!(src.duration_s(), 600.005);
        assert_eq!(src.long_gaps(), (1, Some((0.005, 600.0 - 0.005))));
        // A long gap across a button change is bounded the same way.
        let mut src = RecordingSource::new(rec(&[(0.0, 0.1, 3), (5.0, 0.7, 2), (5.1, 0.7, 2)])).unwrap();
        assert_eq!(src.sample_at(0.1).buttons, 3);
        assert_eq!(src.sample_at(0.2).buttons, 2);
    }

    #[test]
    fn azimuth_is_interpolated_along_the_shorter_arc() {
        let mut r = rec(&[(0.0, 0.1, 3), (0.01, 0.1, 3)]);
        r.samples[0].sample.azimuth_rad = 6.2;
        r.samples[1].sample.azimuth_rad = 0.1;
        let mut src = RecordingSource::new(r).unwrap();
        let mid = src.sample_at(0.005).azimuth_rad;
        let expect = (6.2 + (0.1 + core::f64::consts::TAU - 6.2) / 2.0) % core::f64::consts::TAU;
        assert!((mid - expect).abs() < 1e-12, "{mid} vs {expect}");
    }
}
