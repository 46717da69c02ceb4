//! What the page and the console say to each other over the WebSocket: JSON objects tagged by
//! `t`, one per WebSocket text message. The page's side is `web/console.js`.
//!
//! Times crossing the socket are the page's clock, milliseconds since the Unix epoch
//! (`performance.timeOrigin + performance.now()`, or an event's `timeStamp` on the same base):
//! the console maps them onto CLOCK_MONOTONIC: through [`PageClock`] (the least delay seen, so on
//! any host, whatever its clock) for the robot, and through this host's wall clock ([`Clocks`]),
//! which holds only when the browser shares this host (the latency bench), for
//! [`shm_types::ConsolePen::page_event_ns`].

use serde::{Deserialize, Serialize};
use shm_types::TabletSample;
use shm_types::buttons::KNOWN;

/// A message from the page.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "t", rename_all = "lowercase")]
pub enum FromPage {
    /// Pen samples (coalesced events included), oldest first, sent at page time `sent`.
    Pen { sent: f64, s: Vec<PenSample> },
    /// The operator has finished the drawing.
    Finish,
    /// A camera key (condition `te`).
    Key { k: String },
    /// The page's SDP answer to the console's offer.
    Answer { sdp: serde_json::Value },
    /// Frames the page showed: (stamped frame number, page time it was presented).
    Frames { f: Vec<(u64, f64)> },
    /// Feedback-to-plot latencies the page measured, ms.
    Plot { ms: Vec<f64> },
    /// The page's `getStats()` inbound video figures, as it read them.
    Stats { s: serde_json::Map<String, serde_json::Value> },
    /// The questionnaire's answers, by item (`--questionnaire`).
    Answers { a: serde_json::Map<String, serde_json::Value> },
}

/// The robot's state as the page gets it, about 120 times a second. Its text starts with
/// [`STATE_PREFIX`] (the tag first: a struct's fields serialise in order), so that the page hands
/// it to its painter worker without parsing it on the thread that takes the pen's events.
#[derive(Debug, Clone, Serialize)]
pub struct StateMessage<'a> {
    /// Always `"state"`.
    pub t: &'static str,
    /// rt-control's phase (`Phase::as_str`), or `starting` before its first feedback.
    pub phase: &'a str,
    pub tick: u64,
    /// Feedback rows: `[page ms, phase, contact, force, desired force, tank energy, pen xyz, desired xyz]`.
    pub fb: Vec<serde_json::Value>,
    /// The drawing arm's external wrench: `[page ms, fx, fy, fz, tx, ty, tz]`.
    pub wrench: Vec<serde_json::Value>,
    /// tablet-io's targets: `[x, y, pressure, buttons, pen down, source]`.
    pub pen: Vec<serde_json::Value>,
    /// The planner's viewpoint quality (the seed's measure) and the share of the ink the newest
    /// frame shows: never shown alone, but beside `view`.
    pub quality: Option<f64>,
    pub visible_ink: Option<f64>,
    /// What the newest frame shows a person (`camera/report`): `None` before the first.
    pub view: Option<ViewNow>,
    pub pen_to_target_ms: Percentiles,
    /// Where in the person's drawing the arm is, page ms: the time of the sample its goal
    /// follows (rt-control's retimer; `None` outside teleoperation). The page shows how far behind
    /// the pen the arm draws.
    pub followed_ms: Option<f64>,
    pub finished: bool,
}

/// What the newest camera frame shows a person (`camera::measure`).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ViewNow {
    /// The resolution on the paper over the visible ink and at the pen tip, px/mm (0 when there
    /// is none to see).
    pub px_per_mm_ink: f64,
    pub px_per_mm_tip: f64,
    /// The share of the inked canvas shown unhidden at `camera.legible_px_per_mm` or better.
    pub legible_ink: f64,
    /// The sheet's share of the frame.
    pub sheet_share: f64,
}

/// What a state message starts with.
pub const STATE_PREFIX: &str = r#"{"t":"state","#;

/// A latency's median and 99th percentile, ms, over `count` samples.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p99: f64,
    pub count: u64,
}

/// One pen sample as the page sends it: `[seq, t, x, y, pressure, altitude, azimuth, buttons]`,
/// `t` the event's page time, `x`, `y` fractions of the drawing surface, the angles in radians
/// (`altitudeAngle`, `azimuthAngle`), `buttons` the bits of [`shm_types::buttons`].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct PenSample(pub u64, pub f64, pub f64, pub f64, pub f64, pub f64, pub f64, pub u32);

/// A message from the page that cannot be used, in words.
#[derive(Debug, Clone, PartialEq)]
pub struct Malformed(pub String);

impl core::fmt::Display for Malformed {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Parses one text message from the page.
pub fn parse(text: &str) -> Result<FromPage, Malformed> {
    serde_json::from_str(text).map_err(|e| {
        let head: String = text.chars().take(80).collect();
        Malformed(format!("'{head}': {e}"))
    })
}

impl PenSample {
    /// As a tablet sample at `time_ns` (CLOCK_MONOTONIC). Values are passed on as they are: the
    /// range check is tablet-io's, the same as every source's. Unknown button bits are dropped
    /// here (a browser may report buttons the tablet has no name for).
    pub fn to_tablet(&self, time_ns: u64) -> TabletSample {
        TabletSample {
            time_ns,
            x: self.2,
            y: self.3,
            pressure: self.4,
            altitude_rad: self.5,
            azimuth_rad: self.6,
            buttons: self.7 & KNOWN,
            _pad: 0,
        }
    }
}

/// This host's wall clock against CLOCK_MONOTONIC, read at the moment of use.
#[derive(Debug, Clone, Copy)]
pub struct Clocks {
    /// `CLOCK_REALTIME - CLOCK_MONOTONIC`, ns.
    offset_ns: i128,
}

impl Clocks {
    /// Reads both clocks now.
    pub fn now() -> Self {
        let read = |clock| {
            let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
            // SAFETY: clock_gettime writes only into the timespec we own.
            unsafe { libc::clock_gettime(clock, &mut ts) };
            ts.tv_sec as i128 * 1_000_000_000 + ts.tv_nsec as i128
        };
        let mono = read(libc::CLOCK_MONOTONIC);
        let real = read(libc::CLOCK_REALTIME);
        Self { offset_ns: real - mono }
    }

    /// A page time (ms since the epoch) on CLOCK_MONOTONIC, ns (0 if before the clock's start).
    pub fn page_to_mono_ns(&self, page_ms: f64) -> u64 {
        let ns = (page_ms * 1e6) as i128 - self.offset_ns;
        ns.clamp(0, u64::MAX as i128) as u64
    }

    /// A CLOCK_MONOTONIC time as a page time, ms since the epoch.
    pub fn mono_to_page_ms(&self, mono_ns: u64) -> f64 {
        (mono_ns as i128 + self.offset_ns) as f64 * 1e-6
    }
}

/// A page's clock on CLOCK_MONOTONIC, reckoned from its messages' arrivals without trusting that
/// the two hosts' clocks agree: the offset is the least `arrival - sent` seen (the message that
/// crossed fastest), allowed to grow by [`PageClock::DRIFT`] of the time since (two clocks drift
/// apart by some ppm). A sample's time is then its page time plus the offset: the page's own
/// spacing of its events, without the transport's jitter.
#[derive(Debug, Clone, Copy, Default)]
pub struct PageClock {
    offset_ns: Option<i128>,
    last_arrival_ns: u64,
}

impl PageClock {
    /// How fast the least-delay offset may grow: 100 ppm of the time between messages.
    pub const DRIFT: f64 = 1e-4;

    /// A message sent at page time `sent_ms` arrived at `arrived_ns` (CLOCK_MONOTONIC).
    pub fn arrived(&mut self, arrived_ns: u64, sent_ms: f64) {
        let d = arrived_ns as i128 - (sent_ms * 1e6) as i128;
        let since = arrived_ns.saturating_sub(self.last_arrival_ns) as f64;
        self.offset_ns = Some(match self.offset_ns {
            Some(o) => (o + (since * Self::DRIFT) as i128).min(d),
            None => d,
        });
        self.last_arrival_ns = arrived_ns;
    }

    /// Page time `event_ms` on CLOCK_MONOTONIC: never after the last arrival, never more than a
    /// second before it.
    pub fn to_mono_ns(&self, event_ms: f64) -> u64 {
        let Some(o) = self.offset_ns else { return self.last_arrival_ns };
        let t = (event_ms * 1e6) as i128 + o;
        let last = self.last_arrival_ns as i128;
        t.clamp(last - 1_000_000_000, last).max(0) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_message_starts_with_its_tag() {
        let m = StateMessage {
            t: "state",
            phase: "teleoperation",
            tick: 3,
            fb: vec![],
            wrench: vec![],
            pen: vec![],
            quality: None,
            visible_ink: Some(0.5),
            view: Some(ViewNow { px_per_mm_ink: 1.5, px_per_mm_tip: 1.25, legible_ink: 0.75, sheet_share: 0.25 }),
            pen_to_target_ms: Percentiles { p50: 1.0, p99: 2.0, count: 3 },
            followed_ms: None,
            finished: false,
        };
        let text = serde_json::to_string(&m).unwrap();
        assert!(text.starts_with(STATE_PREFIX), "{text}");
        assert!(text.contains(r#""pen_to_target_ms":{"p50":1.0,"p99":2.0,"count":3}"#), "{text}");
        // The page routes by the same prefix.
        let page = include_str!("../web/console.js");
        assert!(page.contains(&format!("const STATE_PREFIX = '{STATE_PREFIX}';")), "console.js's STATE_PREFIX differs");
    }

    #[test]
    fn page_messages_parse_and_bad_ones_say_what_they_were() {
        let m = parse(r#"{"t":"pen","sent":1000.5,"s":[[3,1000.0,0.25,0.5,0.7,1.2,3.0,3]]}"#).unwrap();
        let FromPage::Pen { sent, s } = m else { panic!("{m:?}") };
        assert_eq!(sent, 1000.5);
        assert_eq!(s, vec![PenSample(3, 1000.0, 0.25, 0.5, 0.7, 1.2, 3.0, 3)]);
        assert_eq!(parse(r#"{"t":"key","k":"w"}"#).unwrap(), FromPage::Key { k: "w".into() });
        assert_eq!(parse(r#"{"t":"finish"}"#).unwrap(), FromPage::Finish);
        let e = parse(r#"{"t":"pen","sent":1,"s":[[1,2,"x",0,0,0,0,0]]}"#).unwrap_err();
        assert!(e.0.contains("invalid type"), "{e}");
        assert!(parse(r#"{"t":"jump"}"#).unwrap_err().0.contains("unknown variant"));
        assert!(parse("not json").is_err());
    }

    #[test]
    fn samples_keep_their_values_for_tablet_io_to_check_and_lose_unknown_buttons() {
        let s = PenSample(1, 0.0, 1.5, -0.1, 0.3, 0.9, 6.0, 0xff).to_tablet(42);
        assert_eq!((s.time_ns, s.x, s.y, s.buttons), (42, 1.5, -0.1, KNOWN));
    }

    #[test]
    fn page_times_map_onto_the_monotonic_clock_and_back() {
        let c = Clocks::now();
        let mono = 5_000_000_000u64;
        let page = c.mono_to_page_ms(mono);
        assert!((c.page_to_mono_ns(page) as i128 - mono as i128).abs() < 1_000, "within a microsecond");
    }

    #[test]
    fn a_pages_clock_takes_the_fastest_crossing_so_its_events_keep_their_spacing() {
        let ms = 1_000_000u64;
        let mut c = PageClock::default();
        // Messages sent every 10 ms (page time 500 000 + 10 k) crossing in 3, 9, 1, 6 ms.
        for (k, delay) in [3u64, 9, 1, 6].iter().enumerate() {
            let sent = 500_000.0 + 10.0 * k as f64;
            c.arrived(7_000 * ms + 10 * k as u64 * ms + delay * ms, sent);
        }
        // The offset is the 1 ms crossing's (less what it may have drifted since): events 10 ms
        // apart on the page are 10 ms apart here, whichever message carried them.
        let a = c.to_mono_ns(500_020.0);
        let b = c.to_mono_ns(500_030.0);
        assert_eq!(b - a, 10 * ms);
        assert!((a as i64 - (7_021 * ms) as i64).abs() < 10_000, "{a}");
        assert_eq!(c.to_mono_ns(600_000.0), 7_036 * ms, "no event after the last arrival");
        assert_eq!(c.to_mono_ns(0.0), 6_036 * ms, "at most a second before it");
    }
}
