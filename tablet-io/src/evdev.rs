//! A pen tablet through Linux evdev (REFERENCE.md section 8): decoding the kernel's event stream
//! into [`TabletSample`]s, reading the axis ranges, and the two ways to feed the decoder.
//!
//! - **Device**: [`DeviceSource::open`] opens `/dev/input/eventN` non-blocking, asks the kernel for
//!   the event clock CLOCK_MONOTONIC (`EVIOCSCLOCKID`), reads every axis's range with `EVIOCGABS`
//!   ([`eviocgabs`]) and drains whatever events arrived at each [`DeviceSource::poll`].
//! - **Recorded**: [`events_recording`] decodes a raw event-stream file (the bytes `cat
//!   /dev/input/eventN > FILE` captures) with the ranges from a sidecar file `FILE.abs`
//!   ([`AbsRanges::parse_sidecar`]), or the PTH-860's when there is none, into a
//!   [`Recording`] replayed like any other.
//!
//! Both go through the same [`Decoder`]: it accumulates the axis and key state and emits one
//! sample per `SYN_REPORT`. After `SYN_DROPPED` (the kernel's buffer overran) it drops everything
//! up to and including the next `SYN_REPORT`, as the kernel documentation says, and flags that its
//! state needs a resync: the device path re-reads the state with `EVIOCGABS`/`EVIOCGKEY`; a recorded
//! stream cannot, so there the state is what the events after the gap set.
//!
//! The record layout is `struct input_event` of 64-bit Linux (x86-64, aarch64): 24 bytes,
//! `tv_sec: i64, tv_usec: i64, type: u16, code: u16, value: i32`, native byte order.
//!
//! # Sidecar format `avatar evdev ranges v1`
//!
//! ```text
//! # avatar evdev ranges v1
//! # axis minimum maximum resolution
//! ABS_X 0 62200 200
//! ABS_Y 0 43200 200
//! ABS_PRESSURE 0 8191 0
//! ABS_DISTANCE 0 63 0
//! ABS_TILT_X -64 63 57
//! ABS_TILT_Y -64 63 57
//! ```
//!
//! One line per axis, named as in `linux/input-event-codes.h` (or by its code, `0x1a`);
//! resolution as the kernel reports it (units/mm for x and y, units/rad for the tilts). `#`
//! starts a comment. `ABS_X`, `ABS_Y` and `ABS_PRESSURE` are required; without the tilts the pen
//! reads as upright. [`AbsRanges::to_sidecar`] writes one.

use std::io::Read;
use std::os::fd::{AsRawFd, OwnedFd};
use std::path::{Path, PathBuf};

use shm_types::TabletSample;

use crate::recording::{LineRejection, RecordedSample, Recording, RejectedLine};
use crate::sample::{ERASER, IN_RANGE, STYLUS, STYLUS2, TOUCH, validate};

/// Bytes of one `struct input_event` on 64-bit Linux.
pub const EVENT_SIZE: usize = 24;

/// Event type: synchronisation.
pub const EV_SYN: u16 = 0x00;
/// Event type: keys and buttons.
pub const EV_KEY: u16 = 0x01;
/// Event type: absolute axes.
pub const EV_ABS: u16 = 0x03;
/// `EV_SYN` code: end of one sample.
pub const SYN_REPORT: u16 = 0;
/// `EV_SYN` code: the kernel's buffer overran; events were lost.
pub const SYN_DROPPED: u16 = 3;
/// Axis: x, across the active width.
pub const ABS_X: u16 = 0x00;
/// Axis: y, across the active height.
pub const ABS_Y: u16 = 0x01;
/// Axis: tip pressure.
pub const ABS_PRESSURE: u16 = 0x18;
/// Axis: hover distance.
pub const ABS_DISTANCE: u16 = 0x19;
/// Axis: tilt towards +x (the top of the pen towards the right is positive).
pub const ABS_TILT_X: u16 = 0x1a;
/// Axis: tilt towards +y (the top of the pen towards the bottom is positive).
pub const ABS_TILT_Y: u16 = 0x1b;
/// Key: the pen's tip end is in range.
pub const BTN_TOOL_PEN: u16 = 0x140;
/// Key: the pen's eraser end is in range.
pub const BTN_TOOL_RUBBER: u16 = 0x141;
/// Key: the tool touches the surface.
pub const BTN_TOUCH: u16 = 0x14a;
/// Key: the first side button.
pub const BTN_STYLUS: u16 = 0x14b;
/// Key: the second side button.
pub const BTN_STYLUS2: u16 = 0x14c;

/// Highest key code (`KEY_MAX`), for the `EVIOCGKEY` bitmap.
const KEY_MAX: usize = 0x2ff;
const KEY_BITMAP_BYTES: usize = KEY_MAX / 8 + 1;

/// `_IOC(dir, type, nr, size)` of the asm-generic ioctl encoding (x86-64, aarch64):
/// `dir << 30 | size << 16 | type << 8 | nr`.
pub const fn ioc(dir: u32, ty: u8, nr: u8, size: u32) -> u32 {
    (dir << 30) | (size << 16) | ((ty as u32) << 8) | nr as u32
}
const IOC_WRITE: u32 = 1;
const IOC_READ: u32 = 2;

/// `EVIOCGABS(abs) = _IOR('E', 0x40 + abs, struct input_absinfo)`: read one axis's
/// [`AbsInfo`] (24 bytes). For `ABS_X` it is `0x80184540`.
pub const fn eviocgabs(abs: u16) -> u32 {
    ioc(IOC_READ, b'E', 0x40 + abs as u8, size_of::<libc::input_absinfo>() as u32)
}
/// `EVIOCGKEY(len) = _IOC(_IOC_READ, 'E', 0x18, len)`: the bitmap of keys held down.
pub const fn eviocgkey(len: u32) -> u32 {
    ioc(IOC_READ, b'E', 0x18, len)
}
/// `EVIOCGNAME(len) = _IOC(_IOC_READ, 'E', 0x06, len)`: the device's name.
pub const fn eviocgname(len: u32) -> u32 {
    ioc(IOC_READ, b'E', 0x06, len)
}
/// `EVIOCSCLOCKID = _IOW('E', 0xa0, int)`: which clock stamps the events.
pub const EVIOCSCLOCKID: u32 = ioc(IOC_WRITE, b'E', 0xa0, 4);

const _: () = assert!(eviocgabs(ABS_X) == 0x8018_4540);
#[cfg(target_pointer_width = "64")]
const _: () = assert!(size_of::<libc::input_event>() == EVENT_SIZE);

/// One `struct input_event`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputEvent {
    /// Timestamp, whole seconds (the event clock: CLOCK_REALTIME unless set with `EVIOCSCLOCKID`).
    pub sec: i64,
    /// Timestamp, microseconds within the second.
    pub usec: i64,
    /// `EV_*`.
    pub type_: u16,
    /// `SYN_*`, `ABS_*`, `BTN_*` ...
    pub code: u16,
    /// Axis value, 1/0 for a key pressed/released (2: autorepeat).
    pub value: i32,
}

impl InputEvent {
    /// Decodes one record (native byte order).
    pub fn from_bytes(b: &[u8; EVENT_SIZE]) -> Self {
        let i64_at = |o: usize| i64::from_ne_bytes(b[o..o + 8].try_into().unwrap());
        Self {
            sec: i64_at(0),
            usec: i64_at(8),
            type_: u16::from_ne_bytes([b[16], b[17]]),
            code: u16::from_ne_bytes([b[18], b[19]]),
            value: i32::from_ne_bytes([b[20], b[21], b[22], b[23]]),
        }
    }

    /// Encodes one record, as the kernel writes it.
    pub fn to_bytes(&self) -> [u8; EVENT_SIZE] {
        let mut b = [0u8; EVENT_SIZE];
        b[0..8].copy_from_slice(&self.sec.to_ne_bytes());
        b[8..16].copy_from_slice(&self.usec.to_ne_bytes());
        b[16..18].copy_from_slice(&self.type_.to_ne_bytes());
        b[18..20].copy_from_slice(&self.code.to_ne_bytes());
        b[20..24].copy_from_slice(&self.value.to_ne_bytes());
        b
    }

    /// The timestamp, ns (negative times read as 0).
    pub fn time_ns(&self) -> u64 {
        (self.sec.max(0) as u64) * 1_000_000_000 + (self.usec.clamp(0, 999_999) as u64) * 1000
    }
}

/// One axis's `struct input_absinfo`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AbsInfo {
    /// Current value (only meaningful from the device).
    pub value: i32,
    /// Smallest value, inclusive.
    pub minimum: i32,
    /// Largest value, inclusive.
    pub maximum: i32,
    /// Noise filter width.
    pub fuzz: i32,
    /// Dead zone.
    pub flat: i32,
    /// Units/mm for x and y, units/rad for tilts; 0 when unknown.
    pub resolution: i32,
}

impl AbsInfo {
    /// An axis from its range and resolution.
    pub const fn new(minimum: i32, maximum: i32, resolution: i32) -> Self {
        Self { value: 0, minimum, maximum, fuzz: 0, flat: 0, resolution }
    }

    /// `(v - min) / (max - min)`: 0 at the minimum, 1 at the maximum (not clamped).
    pub fn normalise(&self, v: i32) -> f64 {
        (v as f64 - self.minimum as f64) / (self.maximum as f64 - self.minimum as f64)
    }

    /// A tilt value in rad: `v / resolution`; a resolution of 0 (not reported) is taken as one
    /// unit per degree, what Wacom tablets natively report.
    pub fn tilt_rad(&self, v: i32) -> f64 {
        let units_per_rad = if self.resolution > 0 { self.resolution as f64 } else { 180.0 / core::f64::consts::PI };
        v as f64 / units_per_rad
    }

    fn has_range(&self) -> bool {
        self.maximum > self.minimum
    }
}

/// The ranges of the axes a pen tablet reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AbsRanges {
    /// `ABS_X`.
    pub x: AbsInfo,
    /// `ABS_Y`.
    pub y: AbsInfo,
    /// `ABS_PRESSURE`.
    pub pressure: AbsInfo,
    /// `ABS_DISTANCE`, if reported.
    pub distance: Option<AbsInfo>,
    /// `ABS_TILT_X`, if reported.
    pub tilt_x: Option<AbsInfo>,
    /// `ABS_TILT_Y`, if reported.
    pub tilt_y: Option<AbsInfo>,
}

/// The sidecar's header line.
pub const SIDECAR_HEADER: &str = "# avatar evdev ranges v1";

const AXES: [(&str, u16); 6] = [
    ("ABS_X", ABS_X),
    ("ABS_Y", ABS_Y),
    ("ABS_PRESSURE", ABS_PRESSURE),
    ("ABS_DISTANCE", ABS_DISTANCE),
    ("ABS_TILT_X", ABS_TILT_X),
    ("ABS_TILT_Y", ABS_TILT_Y),
];

/// Why a sidecar could not be read.
#[derive(Debug)]
pub enum SidecarError {
    /// The file could not be read.
    Read {
        /// The file.
        file: PathBuf,
        /// The OS error.
        reason: String,
    },
    /// A line is wrong (the header, an unknown axis, a number, a range).
    Syntax {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A required axis is missing.
    MissingAxis {
        /// The file.
        file: PathBuf,
        /// The axis name.
        axis: &'static str,
    },
}

impl core::fmt::Display for SidecarError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Read { file, reason } => write!(f, "cannot read axis ranges {}: {reason}", file.display()),
            Self::Syntax { file, line, reason } => write!(f, "axis ranges {} line {line}: {reason}", file.display()),
            Self::MissingAxis { file, axis } => write!(f, "axis ranges {}: no {axis} line", file.display()),
        }
    }
}

impl std::error::Error for SidecarError {}

impl AbsRanges {
    /// The Wacom Intuos Pro L (PTH-860), REFERENCE.md section 8.
    pub const fn pth860() -> Self {
        Self {
            x: AbsInfo::new(0, 62200, 200),
            y: AbsInfo::new(0, 43200, 200),
            pressure: AbsInfo::new(0, 8191, 0),
            distance: Some(AbsInfo::new(0, 63, 0)),
            tilt_x: Some(AbsInfo::new(-64, 63, 57)),
            tilt_y: Some(AbsInfo::new(-64, 63, 57)),
        }
    }

    /// The axis with evdev code `code`, if it is one of these and present.
    pub fn axis(&self, code: u16) -> Option<&AbsInfo> {
        match code {
            ABS_X => Some(&self.x),
            ABS_Y => Some(&self.y),
            ABS_PRESSURE => Some(&self.pressure),
            ABS_DISTANCE => self.distance.as_ref(),
            ABS_TILT_X => self.tilt_x.as_ref(),
            ABS_TILT_Y => self.tilt_y.as_ref(),
            _ => None,
        }
    }

    /// Reads a sidecar file (format in the module doc).
    pub fn load_sidecar(path: &Path) -> Result<Self, SidecarError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SidecarError::Read { file: path.to_path_buf(), reason: e.to_string() })?;
        Self::parse_sidecar(&text, path)
    }

    /// Parses sidecar text as if read from `file` (named in errors).
    pub fn parse_sidecar(text: &str, file: &Path) -> Result<Self, SidecarError> {
        let mut found: [Option<AbsInfo>; 6] = [None; 6];
        let mut header_seen = false;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let syntax = |reason: String| SidecarError::Syntax { file: file.to_path_buf(), line, reason };
            if !header_seen {
                if raw.trim().is_empty() {
                    continue;
                }
                if raw.trim_end() != SIDECAR_HEADER {
                    return Err(syntax(format!("expected the header '{SIDECAR_HEADER}'")));
                }
                header_seen = true;
                continue;
            }
            let body = raw.split('#').next().unwrap_or("").trim();
            if body.is_empty() {
                continue;
            }
            let f: Vec<&str> = body.split_whitespace().collect();
            if f.len() != 4 {
                return Err(syntax(format!("expected 'axis minimum maximum resolution', found {} fields", f.len())));
            }
            let code = match f[0].strip_prefix("0x") {
                Some(hex) => u16::from_str_radix(hex, 16).ok(),
                None => AXES.iter().find(|(n, _)| *n == f[0]).map(|(_, c)| *c),
            };
            let Some(slot) = code.and_then(|c| AXES.iter().position(|(_, k)| *k == c)) else {
                let names: Vec<&str> = AXES.iter().map(|(n, _)| *n).collect();
                return Err(syntax(format!("'{}' is not one of {}", f[0], names.join(", "))));
            };
            let mut v = [0i32; 3];
            for (k, name) in ["minimum", "maximum", "resolution"].iter().enumerate() {
                v[k] = f[k + 1].parse().map_err(|_| syntax(format!("{name} '{}' is not an integer", f[k + 1])))?;
            }
            if v[1] <= v[0] {
                return Err(syntax(format!("{}: maximum {} is not above minimum {}", AXES[slot].0, v[1], v[0])));
            }
            if v[2] < 0 {
                return Err(syntax(format!("{}: resolution {} is negative", AXES[slot].0, v[2])));
            }
            if found[slot].is_some() {
                return Err(syntax(format!("{} is given twice", AXES[slot].0)));
            }
            found[slot] = Some(AbsInfo::new(v[0], v[1], v[2]));
        }
        if !header_seen {
            return Err(SidecarError::Syntax {
                file: file.to_path_buf(),
                line: 0,
                reason: format!("empty; expected the header '{SIDECAR_HEADER}'"),
            });
        }
        let need =
            |slot: usize| found[slot].ok_or(SidecarError::MissingAxis { file: file.to_path_buf(), axis: AXES[slot].0 });
        Ok(Self {
            x: need(0)?,
            y: need(1)?,
            pressure: need(2)?,
            distance: found[3],
            tilt_x: found[4],
            tilt_y: found[5],
        })
    }

    /// The sidecar text for these ranges.
    pub fn to_sidecar(&self) -> String {
        let mut s = format!("{SIDECAR_HEADER}\n# axis minimum maximum resolution\n");
        for (name, code) in AXES {
            if let Some(a) = self.axis(code) {
                s.push_str(&format!("{name} {} {} {}\n", a.minimum, a.maximum, a.resolution));
            }
        }
        s
    }
}

/// Tilts to angles (REFERENCE.md section 8, the Pointer Events convention): with `tx`, `ty` the
/// tilts in rad, `azimuth = atan2(tan ty, tan tx)` wrapped into `[0, 2 pi)` and `altitude =
/// atan(1 / sqrt(tan^2 tx + tan^2 ty))`; both zero gives `(pi/2, 0)`. Returns `(altitude_rad,
/// azimuth_rad)`. Tilts are clamped just inside `+-pi/2`.
pub fn tilt_to_angles(tx_rad: f64, ty_rad: f64) -> (f64, f64) {
    if tx_rad == 0.0 && ty_rad == 0.0 {
        return (core::f64::consts::FRAC_PI_2, 0.0);
    }
    let lim = core::f64::consts::FRAC_PI_2 - 1e-9;
    let (a, b) = (tx_rad.clamp(-lim, lim).tan(), ty_rad.clamp(-lim, lim).tan());
    let mut azimuth = b.atan2(a);
    if azimuth < 0.0 {
        azimuth += core::f64::consts::TAU;
    }
    let altitude = (1.0 / a.hypot(b)).atan();
    // atan2 of a tiny negative y gives -0.0 or a value that wraps to 2 pi itself.
    (altitude, if azimuth >= core::f64::consts::TAU { 0.0 } else { azimuth })
}

/// The evdev state machine: fed events, emits one sample per `SYN_REPORT`.
#[derive(Debug, Clone)]
pub struct Decoder {
    ranges: AbsRanges,
    x: i32,
    y: i32,
    pressure: i32,
    distance: i32,
    tilt_x: i32,
    tilt_y: i32,
    tool_pen: bool,
    tool_rubber: bool,
    touch: bool,
    stylus: bool,
    stylus2: bool,
    dropping: bool,
    needs_resync: bool,
    partial: [u8; EVENT_SIZE],
    partial_len: usize,
    reports: u64,
    syn_dropped: u64,
}

impl Decoder {
    /// A decoder for a device with these ranges; all state zero, no key down.
    pub fn new(ranges: AbsRanges) -> Self {
        Self {
            ranges,
            x: 0,
            y: 0,
            pressure: 0,
            distance: 0,
            tilt_x: 0,
            tilt_y: 0,
            tool_pen: false,
            tool_rubber: false,
            touch: false,
            stylus: false,
            stylus2: false,
            dropping: false,
            needs_resync: false,
            partial: [0; EVENT_SIZE],
            partial_len: 0,
            reports: 0,
            syn_dropped: 0,
        }
    }

    /// The ranges it normalises with.
    pub fn ranges(&self) -> &AbsRanges {
        &self.ranges
    }

    /// Samples emitted so far.
    pub fn reports(&self) -> u64 {
        self.reports
    }

    /// `SYN_DROPPED` events seen so far.
    pub fn syn_dropped(&self) -> u64 {
        self.syn_dropped
    }

    /// True after a `SYN_DROPPED` gap ended, until [`Self::clear_resync`]: the state may be stale.
    pub fn needs_resync(&self) -> bool {
        self.needs_resync
    }

    /// Marks the state as re-read (after [`Self::set_abs`]/[`Self::set_key`] from the device).
    pub fn clear_resync(&mut self) {
        self.needs_resync = false;
    }

    /// Sets an axis's value (an `EV_ABS` event without emitting). Unknown codes are ignored.
    pub fn set_abs(&mut self, code: u16, value: i32) {
        match code {
            ABS_X => self.x = value,
            ABS_Y => self.y = value,
            ABS_PRESSURE => self.pressure = value,
            ABS_DISTANCE => self.distance = value,
            ABS_TILT_X => self.tilt_x = value,
            ABS_TILT_Y => self.tilt_y = value,
            _ => {}
        }
    }

    /// Sets a key's state (an `EV_KEY` event without emitting). Unknown codes are ignored.
    pub fn set_key(&mut self, code: u16, down: bool) {
        match code {
            BTN_TOOL_PEN => self.tool_pen = down,
            BTN_TOOL_RUBBER => self.tool_rubber = down,
            BTN_TOUCH => self.touch = down,
            BTN_STYLUS => self.stylus = down,
            BTN_STYLUS2 => self.stylus2 = down,
            _ => {}
        }
    }

    /// Applies one event; returns the sample a `SYN_REPORT` completes.
    pub fn push_event(&mut self, ev: &InputEvent) -> Option<TabletSample> {
        match (ev.type_, ev.code) {
            (EV_SYN, SYN_DROPPED) => {
                self.dropping = true;
                self.syn_dropped += 1;
                None
            }
            (EV_SYN, SYN_REPORT) if self.dropping => {
                self.dropping = false;
                self.needs_resync = true;
                None
            }
            (EV_SYN, SYN_REPORT) => {
                self.reports += 1;
                Some(self.current_sample(ev.time_ns()))
            }
            _ if self.dropping => None,
            (EV_ABS, code) => {
                self.set_abs(code, ev.value);
                None
            }
            (EV_KEY, code) => {
                self.set_key(code, ev.value != 0);
                None
            }
            _ => None,
        }
    }

    /// Feeds raw bytes (any split: a record cut between two calls is completed by the next) and
    /// calls `on_sample` for every sample completed. Allocation-free.
    pub fn push_bytes(&mut self, mut bytes: &[u8], mut on_sample: impl FnMut(TabletSample)) {
        if self.partial_len > 0 {
            let take = (EVENT_SIZE - self.partial_len).min(bytes.len());
            self.partial[self.partial_len..self.partial_len + take].copy_from_slice(&bytes[..take]);
            self.partial_len += take;
            bytes = &bytes[take..];
            if self.partial_len < EVENT_SIZE {
                return;
            }
            self.partial_len = 0;
            let rec = self.partial;
            if let Some(s) = self.push_event(&InputEvent::from_bytes(&rec)) {
                on_sample(s);
            }
        }
        let mut chunks = bytes.chunks_exact(EVENT_SIZE);
        for rec in &mut chunks {
            if let Some(s) = self.push_event(&InputEvent::from_bytes(rec.try_into().unwrap())) {
                on_sample(s);
            }
        }
        let rest = chunks.remainder();
        self.partial[..rest.len()].copy_from_slice(rest);
        self.partial_len = rest.len();
    }

    /// Bytes of an incomplete record held back.
    pub fn pending_bytes(&self) -> usize {
        self.partial_len
    }

    /// The sample the current state describes, stamped `time_ns`.
    pub fn current_sample(&self, time_ns: u64) -> TabletSample {
        let r = &self.ranges;
        let tx = r.tilt_x.map_or(0.0, |a| a.tilt_rad(self.tilt_x));
        let ty = r.tilt_y.map_or(0.0, |a| a.tilt_rad(self.tilt_y));
        let (altitude_rad, azimuth_rad) = tilt_to_angles(tx, ty);
        let in_range = self.tool_pen || self.tool_rubber;
        let bit = |on: bool, b: u32| if on { b } else { 0 };
        TabletSample {
            time_ns,
            x: r.x.normalise(self.x),
            y: r.y.normalise(self.y),
            pressure: r.pressure.normalise(self.pressure),
            altitude_rad,
            azimuth_rad,
            buttons: bit(self.touch, TOUCH)
                | bit(in_range, IN_RANGE)
                | bit(self.stylus, STYLUS)
                | bit(self.stylus2, STYLUS2)
                | bit(self.tool_rubber, ERASER),
            _pad: 0,
        }
    }
}

/// What decoding a whole stream gave.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedStream {
    /// One per `SYN_REPORT` outside a dropped gap, stamped with its event time.
    pub samples: Vec<TabletSample>,
    /// `SYN_DROPPED` events.
    pub syn_dropped: u64,
    /// Bytes of a last, incomplete record (a capture cut short).
    pub trailing_bytes: usize,
}

/// Decodes everything `r` yields.
pub fn decode_stream(mut r: impl Read, ranges: AbsRanges) -> std::io::Result<DecodedStream> {
    let mut d = Decoder::new(ranges);
    let mut samples = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        let n = match r.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        d.push_bytes(&buf[..n], |s| samples.push(s));
    }
    Ok(DecodedStream { samples, syn_dropped: d.syn_dropped(), trailing_bytes: d.pending_bytes() })
}

/// Why a recorded event stream could not be used.
#[derive(Debug)]
pub enum EventsFileError {
    /// The stream could not be read.
    Read {
        /// The file.
        file: PathBuf,
        /// The OS error.
        reason: String,
    },
    /// The sidecar exists but is wrong.
    Sidecar(SidecarError),
    /// The stream holds no usable sample.
    Empty {
        /// The file.
        file: PathBuf,
    },
}

impl core::fmt::Display for EventsFileError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Read { file, reason } => write!(f, "cannot read event stream {}: {reason}", file.display()),
            Self::Sidecar(e) => write!(f, "{e}"),
            Self::Empty { file } => write!(f, "event stream {} holds no usable sample", file.display()),
        }
    }
}

impl std::error::Error for EventsFileError {}

/// A decoded recorded stream, ready to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct EventsRecording {
    /// Samples with `t_s` from the first sample's event time; [`Recording::rejected`] lists
    /// samples left out, numbered by their `SYN_REPORT` (1-based) in place of a line.
    pub recording: Recording,
    /// The ranges used.
    pub ranges: AbsRanges,
    /// The sidecar read, or `None` when there was none and the PTH-860's ranges were used.
    pub sidecar: Option<PathBuf>,
    /// `SYN_DROPPED` events in the stream.
    pub syn_dropped: u64,
    /// Bytes of an incomplete last record, ignored.
    pub trailing_bytes: usize,
}

/// The sidecar of an event stream: `FILE.abs` beside `FILE`.
pub fn sidecar_path(events: &Path) -> PathBuf {
    let mut s = events.as_os_str().to_owned();
    s.push(".abs");
    PathBuf::from(s)
}

/// Reads a raw event stream and its sidecar ([`sidecar_path`]; the PTH-860's ranges if absent)
/// and decodes it with [`Decoder`].
pub fn events_recording(path: &Path) -> Result<EventsRecording, EventsFileError> {
    let side = sidecar_path(path);
    let (ranges, sidecar) = if side.exists() {
        (AbsRanges::load_sidecar(&side).map_err(EventsFileError::Sidecar)?, Some(side))
    } else {
        (AbsRanges::pth860(), None)
    };
    let file = std::fs::File::open(path)
        .map_err(|e| EventsFileError::Read { file: path.to_path_buf(), reason: e.to_string() })?;
    let d = decode_stream(std::io::BufReader::new(file), ranges)
        .map_err(|e| EventsFileError::Read { file: path.to_path_buf(), reason: e.to_string() })?;
    let mut recording = Recording::default();
    let t0 = d.samples.first().map_or(0, |s| s.time_ns);
    for (i, s) in d.samples.iter().enumerate() {
        let t_s = s.time_ns.saturating_sub(t0) as f64 * 1e-9;
        let line = i + 1;
        if let Some(prev) = recording.samples.last()
            && t_s <= prev.t_s
        {
            recording
                .rejected
                .push(RejectedLine { line, reason: LineRejection::TimeNotIncreasing { t_s, previous_s: prev.t_s } });
            continue;
        }
        match validate(s) {
            Ok(sample) => recording.samples.push(RecordedSample { t_s, sample }),
            Err(e) => recording.rejected.push(RejectedLine { line, reason: LineRejection::Sample(e) }),
        }
    }
    if recording.samples.is_empty() {
        return Err(EventsFileError::Empty { file: path.to_path_buf() });
    }
    Ok(EventsRecording { recording, ranges, sidecar, syn_dropped: d.syn_dropped, trailing_bytes: d.trailing_bytes })
}

/// Why a tablet device could not be opened.
#[derive(Debug)]
pub enum DeviceError {
    /// `open` failed.
    Open {
        /// The device.
        path: PathBuf,
        /// The OS error.
        reason: String,
    },
    /// `EVIOCGABS` failed for a required axis.
    Ioctl {
        /// The device.
        path: PathBuf,
        /// The axis name.
        axis: &'static str,
        /// The OS error.
        reason: String,
    },
    /// A required axis has no range: not a pen tablet.
    NotATablet {
        /// The device.
        path: PathBuf,
        /// The axis without a range.
        axis: &'static str,
    },
}

impl core::fmt::Display for DeviceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Open { path, reason } => write!(f, "cannot open tablet {}: {reason}", path.display()),
            Self::Ioctl { path, axis, reason } => {
                write!(f, "tablet {}: EVIOCGABS({axis}) failed: {reason}", path.display())
            }
            Self::NotATablet { path, axis } => {
                write!(f, "{} reports no range for {axis}: not a pen tablet", path.display())
            }
        }
    }
}

impl std::error::Error for DeviceError {}

/// Events read per `read(2)` call.
const READ_EVENTS: usize = 64;

/// A live tablet: the device file, drained without blocking at each [`Self::poll`].
#[derive(Debug)]
pub struct DeviceSource {
    file: std::fs::File,
    decoder: Decoder,
    latest: TabletSample,
    buf: [u8; READ_EVENTS * EVENT_SIZE],
    /// Whether `EVIOCG*` can re-read the state after a drop (a real device, not a pipe).
    is_device: bool,
    name: String,
    read_errors: u64,
}

fn ioctl_abs(fd: i32, code: u16) -> std::io::Result<AbsInfo> {
    let mut a = libc::input_absinfo { value: 0, minimum: 0, maximum: 0, fuzz: 0, flat: 0, resolution: 0 };
    // SAFETY: EVIOCGABS writes exactly one input_absinfo into the struct we own.
    let rc = unsafe { libc::ioctl(fd, eviocgabs(code) as _, &mut a as *mut libc::input_absinfo) };
    if rc < 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(AbsInfo {
        value: a.value,
        minimum: a.minimum,
        maximum: a.maximum,
        fuzz: a.fuzz,
        flat: a.flat,
        resolution: a.resolution,
    })
}

impl DeviceSource {
    /// Opens `/dev/input/eventN` (read-only, non-blocking), sets its event clock to
    /// CLOCK_MONOTONIC (best effort), reads the axis ranges with `EVIOCGABS` and the current
    /// state, so the first poll already reflects where the pen is.
    pub fn open(path: &Path) -> Result<Self, DeviceError> {
        use std::os::unix::fs::OpenOptionsExt;
        let file = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(path)
            .map_err(|e| DeviceError::Open { path: path.to_path_buf(), reason: e.to_string() })?;
        let fd = file.as_raw_fd();
        let clock: libc::c_int = libc::CLOCK_MONOTONIC;
        // SAFETY: EVIOCSCLOCKID reads one int we own. Failure leaves the default clock (realtime).
        unsafe { libc::ioctl(fd, EVIOCSCLOCKID as _, &clock as *const libc::c_int) };
        let required = |code: u16, axis: &'static str| -> Result<AbsInfo, DeviceError> {
            let a = ioctl_abs(fd, code).map_err(|e| DeviceError::Ioctl {
                path: path.to_path_buf(),
                axis,
                reason: e.to_string(),
            })?;
            if a.has_range() { Ok(a) } else { Err(DeviceError::NotATablet { path: path.to_path_buf(), axis }) }
        };
        let optional = |code: u16| ioctl_abs(fd, code).ok().filter(AbsInfo::has_range);
        let ranges = AbsRanges {
            x: required(ABS_X, "ABS_X")?,
            y: required(ABS_Y, "ABS_Y")?,
            pressure: required(ABS_PRESSURE, "ABS_PRESSURE")?,
            distance: optional(ABS_DISTANCE),
            tilt_x: optional(ABS_TILT_X),
            tilt_y: optional(ABS_TILT_Y),
        };
        let mut name_buf = [0u8; 256];
        // SAFETY: EVIOCGNAME writes at most len bytes into the buffer we own.
        let n = unsafe { libc::ioctl(fd, eviocgname(name_buf.len() as u32) as _, name_buf.as_mut_ptr()) };
        let name = if n > 0 {
            let end = name_buf.iter().position(|b| *b == 0).unwrap_or(name_buf.len());
            String::from_utf8_lossy(&name_buf[..end]).into_owned()
        } else {
            String::from("(unnamed)")
        };
        let mut s = Self::with_file(file, ranges, true, name);
        s.resync();
        Ok(s)
    }

    /// Reads events from any file descriptor (made non-blocking here) with the given ranges: a
    /// pipe in tests, a device opened elsewhere. Without `EVIOCG*` a drop cannot be resynced.
    pub fn from_fd(fd: OwnedFd, ranges: AbsRanges) -> Self {
        let raw = fd.as_raw_fd();
        // SAFETY: plain fcntl on a descriptor we own.
        unsafe {
            let flags = libc::fcntl(raw, libc::F_GETFL);
            libc::fcntl(raw, libc::F_SETFL, flags | libc::O_NONBLOCK);
        }
        Self::with_file(std::fs::File::from(fd), ranges, false, String::from("(descriptor)"))
    }

    fn with_file(file: std::fs::File, ranges: AbsRanges, is_device: bool, name: String) -> Self {
        let decoder = Decoder::new(ranges);
        let latest = decoder.current_sample(0);
        Self { file, decoder, latest, buf: [0; READ_EVENTS * EVENT_SIZE], is_device, name, read_errors: 0 }
    }

    /// The device's name (`EVIOCGNAME`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The ranges read from the device.
    pub fn ranges(&self) -> &AbsRanges {
        self.decoder.ranges()
    }

    /// Read errors other than "nothing to read" so far (e.g. the device unplugged).
    pub fn read_errors(&self) -> u64 {
        self.read_errors
    }

    /// The decoder (counters, state).
    pub fn decoder(&self) -> &Decoder {
        &self.decoder
    }

    /// Drains the events that arrived and returns the newest sample (the previous one if none
    /// arrived; the tablet only reports changes). Allocation-free, never blocks. When reading
    /// fails (the device is gone), the last sample is returned with the pen out of range.
    pub fn poll(&mut self) -> TabletSample {
        loop {
            match std::io::Read::read(&mut self.file, &mut self.buf) {
                Ok(0) => break,
                Ok(n) => {
                    let latest = &mut self.latest;
                    self.decoder.push_bytes(&self.buf[..n], |s| *latest = s);
                    if n < self.buf.len() {
                        break;
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(_) => {
                    self.read_errors += 1;
                    self.latest.buttons = 0;
                    break;
                }
            }
        }
        if self.decoder.needs_resync() && self.is_device {
            self.resync();
        }
        self.latest
    }

    /// Re-reads the axis values and key state from the device (after `SYN_DROPPED`).
    fn resync(&mut self) {
        let fd = self.file.as_raw_fd();
        for (_, code) in AXES {
            if let Ok(a) = ioctl_abs(fd, code) {
                self.decoder.set_abs(code, a.value);
            }
        }
        let mut keys = [0u8; KEY_BITMAP_BYTES];
        // SAFETY: EVIOCGKEY writes at most len bytes into the bitmap we own.
        let rc = unsafe { libc::ioctl(fd, eviocgkey(keys.len() as u32) as _, keys.as_mut_ptr()) };
        if rc >= 0 {
            for code in [BTN_TOOL_PEN, BTN_TOOL_RUBBER, BTN_TOUCH, BTN_STYLUS, BTN_STYLUS2] {
                let c = code as usize;
                self.decoder.set_key(code, keys[c / 8] & (1 << (c % 8)) != 0);
            }
        }
        self.decoder.clear_resync();
        self.latest = self.decoder.current_sample(avatar_core::rt::now_ns());
    }
}

/// Writing raw event streams, byte for byte as the kernel does: for tests and fixtures.
pub mod synth {
    use super::*;

    /// A growing event stream with a clock.
    #[derive(Debug, Clone, Default)]
    pub struct EventStream {
        bytes: Vec<u8>,
        time_ns: u64,
    }

    impl EventStream {
        /// An empty stream whose clock starts at `start_ns`.
        pub fn new(start_ns: u64) -> Self {
            Self { bytes: Vec::new(), time_ns: start_ns }
        }

        /// Moves the clock forward by `ns`.
        pub fn advance_ns(&mut self, ns: u64) -> &mut Self {
            self.time_ns += ns;
            self
        }

        /// Appends one event stamped with the clock (microsecond resolution, as the kernel).
        pub fn event(&mut self, type_: u16, code: u16, value: i32) -> &mut Self {
            let ev = InputEvent {
                sec: (self.time_ns / 1_000_000_000) as i64,
                usec: ((self.time_ns % 1_000_000_000) / 1000) as i64,
                type_,
                code,
                value,
            };
            self.bytes.extend_from_slice(&ev.to_bytes());
            self
        }

        /// `EV_ABS code value`.
        pub fn abs(&mut self, code: u16, value: i32) -> &mut Self {
            self.event(EV_ABS, code, value)
        }

        /// `EV_KEY code 1/0`.
        pub fn key(&mut self, code: u16, down: bool) -> &mut Self {
            self.event(EV_KEY, code, down as i32)
        }

        /// `EV_SYN SYN_REPORT 0`.
        pub fn report(&mut self) -> &mut Self {
            self.event(EV_SYN, SYN_REPORT, 0)
        }

        /// `EV_SYN SYN_DROPPED 0`.
        pub fn dropped(&mut self) -> &mut Self {
            self.event(EV_SYN, SYN_DROPPED, 0)
        }

        /// The bytes so far.
        pub fn bytes(&self) -> &[u8] {
            &self.bytes
        }
    }
}

#[cfg(test)]
mod tests {
    use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    use super::synth::EventStream;
    use super::*;

    const EV_MSC: u16 = 0x04;

    fn decode_all(bytes: &[u8], ranges: AbsRanges) -> Vec<TabletSample> {
        decode_stream(bytes, ranges).unwrap().samples
    }

    #[test]
    fn ioctl_numbers_match_the_kernel_headers() {
        // Values from linux/input.h as compiled for x86-64.
        assert_eq!(eviocgabs(ABS_X), 0x8018_4540);
        assert_eq!(eviocgabs(ABS_TILT_Y), 0x8018_455b);
        assert_eq!(eviocgkey(96), 0x8060_4518);
        assert_eq!(EVIOCSCLOCKID, 0x4004_45a0);
    }

    #[test]
    fn event_records_round_trip_and_carry_their_time() {
        let ev = InputEvent { sec: 1_700_000_000, usec: 123_456, type_: EV_ABS, code: ABS_TILT_X, value: -57 };
        let b = ev.to_bytes();
        assert_eq!(InputEvent::from_bytes(&b), ev);
        assert_eq!(ev.time_ns(), 1_700_000_000_123_456_000);
        // The layout of struct input_event: type at 16, code at 18, value at 20.
        assert_eq!(u16::from_ne_bytes([b[16], b[17]]), EV_ABS);
        assert_eq!(i32::from_ne_bytes([b[20], b[21], b[22], b[23]]), -57);
    }

    #[test]
    fn tilt_formulas_against_hand_computed_values() {
        assert_eq!(tilt_to_angles(0.0, 0.0), (FRAC_PI_2, 0.0));
        let (alt, az) = tilt_to_angles(1.0, 0.0);
        assert!((alt - (FRAC_PI_2 - 1.0)).abs() < 1e-15 && az == 0.0);
        // atan(1 / (sqrt 2 tan 1)) = 0.42619859577444885 rad.
        let (alt, az) = tilt_to_angles(1.0, 1.0);
        assert!((alt - 0.42619859577444885).abs() < 1e-15 && (az - FRAC_PI_4).abs() < 1e-15);
        let (_, az) = tilt_to_angles(-1.0, 0.0);
        assert!((az - PI).abs() < 1e-15);
        let (_, az) = tilt_to_angles(0.0, -0.3);
        assert!((az - 1.5 * PI).abs() < 1e-15);
    }

    #[test]
    fn a_stroke_with_a_drop_decodes_to_the_expected_samples() {
        let r = AbsRanges::pth860();
        let mut s = EventStream::new(5_000_000_000);
        // Pen comes into range, hovering, upright.
        s.key(BTN_TOOL_PEN, true).abs(ABS_X, 31100).abs(ABS_Y, 10800).abs(ABS_DISTANCE, 20);
        s.event(EV_MSC, 0, 0x1234).report();
        // Touches down with half pressure, tilted 1 rad to the right.
        s.advance_ns(5_000_000).key(BTN_TOUCH, true).abs(ABS_PRESSURE, 4096).abs(ABS_TILT_X, 57).report();
        // The kernel's buffer overran: this x and this button never count.
        s.advance_ns(5_000_000).dropped().abs(ABS_X, 1).key(BTN_STYLUS, true).report();
        // Moves on, tilted to the left, full pressure.
        s.advance_ns(5_000_000).abs(ABS_X, 62200).abs(ABS_TILT_X, -57).abs(ABS_PRESSURE, 8191).report();
        // Lifts, then leaves (the driver zeroes the axes on leaving).
        s.advance_ns(5_000_000).key(BTN_TOUCH, false).abs(ABS_PRESSURE, 0).report();
        s.advance_ns(5_000_000).key(BTN_TOOL_PEN, false).abs(ABS_X, 0).abs(ABS_Y, 0).abs(ABS_TILT_X, 0).report();
        let d = decode_stream(s.bytes(), r).unwrap();
        assert_eq!(d.syn_dropped, 1);
        let v = d.samples;
        assert_eq!(v.len(), 5);
        assert_eq!(v[0].time_ns, 5_000_000_000);
        assert_eq!((v[0].x, v[0].y, v[0].pressure, v[0].buttons), (0.5, 0.25, 0.0, IN_RANGE));
        assert_eq!((v[0].altitude_rad, v[0].azimuth_rad), (FRAC_PI_2, 0.0));
        assert_eq!(v[1].buttons, TOUCH | IN_RANGE);
        assert!((v[1].pressure - 0.5000610426077402).abs() < 1e-15);
        assert!((v[1].altitude_rad - 0.5707963267948966).abs() < 1e-15 && v[1].azimuth_rad == 0.0);
        // After the gap: x is the new value, the stylus press inside the gap never happened.
        assert_eq!(v[2].time_ns, 5_015_000_000);
        assert_eq!((v[2].x, v[2].pressure, v[2].buttons), (1.0, 1.0, TOUCH | IN_RANGE));
        assert!((v[2].azimuth_rad - PI).abs() < 1e-15);
        assert_eq!((v[3].buttons, v[3].pressure), (IN_RANGE, 0.0));
        assert_eq!((v[4].buttons, v[4].x), (0, 0.0));
    }

    #[test]
    fn byte_splits_do_not_change_the_result() {
        let mut s = EventStream::new(0);
        for i in 0..20 {
            s.advance_ns(5_000_000).key(BTN_TOOL_PEN, true).abs(ABS_X, 1000 * i).abs(ABS_TILT_Y, i - 10).report();
        }
        let whole = decode_all(s.bytes(), AbsRanges::pth860());
        for chunk in [1, 7, 23, 24, 25, 100] {
            let mut d = Decoder::new(AbsRanges::pth860());
            let mut got = Vec::new();
            for c in s.bytes().chunks(chunk) {
                d.push_bytes(c, |x| got.push(x));
            }
            assert_eq!(got, whole, "chunks of {chunk}");
            assert_eq!(d.pending_bytes(), 0);
        }
        assert_eq!(whole.len(), 20);
        let cut = decode_stream(&s.bytes()[..s.bytes().len() - 5], AbsRanges::pth860()).unwrap();
        assert_eq!((cut.samples.len(), cut.trailing_bytes), (19, 19));
    }

    #[test]
    fn eraser_and_side_buttons_map_to_their_bits() {
        let mut s = EventStream::new(0);
        s.key(BTN_TOOL_RUBBER, true).key(BTN_STYLUS2, true).report();
        s.key(BTN_TOUCH, true).key(BTN_STYLUS, true).key(BTN_STYLUS2, false).report();
        let v = decode_all(s.bytes(), AbsRanges::pth860());
        assert_eq!(v[0].buttons, IN_RANGE | ERASER | STYLUS2);
        assert_eq!(v[1].buttons, IN_RANGE | ERASER | TOUCH | STYLUS);
    }

    #[test]
    fn sidecar_round_trip_and_errors() {
        let f = Path::new("x.events.abs");
        let r = AbsRanges::pth860();
        assert_eq!(AbsRanges::parse_sidecar(&r.to_sidecar(), f).unwrap(), r);
        let no_tilt = format!("{SIDECAR_HEADER}\nABS_X 0 100 10 # comment\n0x01 0 50 10\nABS_PRESSURE 0 1023 0\n");
        let p = AbsRanges::parse_sidecar(&no_tilt, f).unwrap();
        assert_eq!((p.y.maximum, p.tilt_x), (50, None));
        // Without tilt axes the pen reads as upright whatever arrives.
        let mut s = EventStream::new(0);
        s.key(BTN_TOOL_PEN, true).abs(ABS_TILT_X, 30).abs(ABS_X, 25).report();
        let v = decode_all(s.bytes(), p);
        assert_eq!((v[0].x, v[0].altitude_rad), (0.25, FRAC_PI_2));
        let e = AbsRanges::parse_sidecar(&format!("{SIDECAR_HEADER}\nABS_X 0 100 10\nABS_Y 0 100 10\n"), f)
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.events.abs") && e.contains("ABS_PRESSURE"), "{e}");
        let e = AbsRanges::parse_sidecar(&format!("{SIDECAR_HEADER}\nABS_X 100 100 10\n"), f).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("not above"), "{e}");
        let e = AbsRanges::parse_sidecar(&format!("{SIDECAR_HEADER}\nABS_WHEEL 0 1 0\n"), f).unwrap_err().to_string();
        assert!(e.contains("'ABS_WHEEL'"), "{e}");
        let e = AbsRanges::parse_sidecar("ABS_X 0 1 0\n", f).unwrap_err().to_string();
        assert!(e.contains("header"), "{e}");
    }

    #[test]
    fn a_device_source_drains_a_descriptor_without_blocking() {
        let (rx, mut tx) = std::io::pipe().unwrap();
        let mut dev = DeviceSource::from_fd(OwnedFd::from(rx), AbsRanges::pth860());
        // Nothing yet: the initial state (out of range), and no blocking.
        assert_eq!(dev.poll().buttons, 0);
        let mut s = EventStream::new(1_000_000);
        s.key(BTN_TOOL_PEN, true).abs(ABS_X, 62200).report();
        s.advance_ns(1_000_000).key(BTN_TOUCH, true).abs(ABS_Y, 43200).report();
        // Half a record now, the rest later: the sample completes on the next poll.
        let b = s.bytes();
        std::io::Write::write_all(&mut tx, &b[..b.len() - 10]).unwrap();
        let p = dev.poll();
        assert_eq!((p.x, p.y, p.buttons), (1.0, 0.0, IN_RANGE));
        std::io::Write::write_all(&mut tx, &b[b.len() - 10..]).unwrap();
        let p = dev.poll();
        assert_eq!((p.y, p.buttons, p.time_ns), (1.0, TOUCH | IN_RANGE, 2_000_000));
        assert_eq!(dev.poll(), p, "no news holds the last sample");
        assert_eq!(dev.read_errors(), 0);
    }
}
