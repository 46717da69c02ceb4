//! The operator's web page as a tablet (`--source console`): the pen samples the console process
//! publishes on `console/pen`, from the page's Pointer Events (a pen with its pressure, altitude
//! and azimuth; a mouse or a finger with a fixed pressure).
//!
//! [`ConsoleSource`] is the state the samples leave: the process hands it every sample that
//! arrives ([`ConsoleSource::offer`]) and asks it for the sample of now at each step
//! ([`ConsoleSource::sample`]); each is then checked and transformed as any other source's.
//! Between samples the pen stays where the page last put it (a pen held still sends nothing new;
//! the page repeats its last sample while the pen is on or over the surface, so that silence
//! means a lost connection). A sample older than `[console] pen_stale_ms`, or the page's
//! connection closing ([`ConsolePen::left`]), makes the stream *lost* ([`ConsoleSource::lost`]):
//! tablet-io marks its targets `hold`, which rt-control takes as no target at once (its stale
//! rule: it drops the path it has not drawn yet, lifts the pen and holds), until the page speaks
//! again. Once the operator finishes ([`ConsolePen::finished`]) the pen is up for good.

use shm_types::buttons::TOUCH;
use shm_types::{ConsolePen, TabletSample};

/// The page's samples, as they stand.
#[derive(Debug, Clone)]
pub struct ConsoleSource {
    latest: Option<TabletSample>,
    stale_ns: u64,
    finished: bool,
    /// The page's connection closed (until it speaks again).
    left: bool,
    received: u64,
    last_seq: Option<u64>,
    gaps: u64,
    stale_lifts: u64,
    stale: bool,
}

impl ConsoleSource {
    /// A page that has not drawn yet; a sample older than `stale_ms` lifts the pen.
    pub fn new(stale_ms: u64) -> Self {
        Self {
            latest: None,
            stale_ns: stale_ms * 1_000_000,
            finished: false,
            left: false,
            received: 0,
            last_seq: None,
            gaps: 0,
            stale_lifts: 0,
            stale: false,
        }
    }

    /// A sample from the page (whatever its content: the check comes at [`Self::sample`]'s
    /// caller, as for every source).
    pub fn offer(&mut self, p: &ConsolePen) {
        self.received += 1;
        if self.finished {
            return;
        }
        if let Some(last) = self.last_seq
            && p.seq > last + 1
        {
            self.gaps += p.seq - last - 1;
        }
        self.last_seq = Some(p.seq);
        self.latest = Some(p.sample);
        self.finished = p.finished == 1;
        self.left = p.left == 1;
    }

    /// Whether the page's stream is lost at `now_ns`: its connection closed, or its newest sample
    /// is stale (never before its first sample, nor after the end).
    pub fn lost(&self, now_ns: u64) -> bool {
        let Some(s) = self.latest else { return false };
        !self.finished && (self.left || now_ns.saturating_sub(s.time_ns) > self.stale_ns)
    }

    /// The sample at `now_ns` (CLOCK_MONOTONIC): the latest from the page, lifted if it is stale
    /// or the operator has finished. `None` before the page's first sample.
    pub fn sample(&mut self, now_ns: u64) -> Option<TabletSample> {
        let mut s = self.latest?;
        let stale = now_ns.saturating_sub(s.time_ns) > self.stale_ns;
        if stale && !self.stale && s.buttons & TOUCH != 0 {
            self.stale_lifts += 1;
        }
        self.stale = stale;
        if stale || self.finished {
            s.buttons &= !TOUCH;
            s.pressure = 0.0;
        }
        Some(s)
    }

    /// Whether the operator has said the drawing is finished.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// Samples received (after the end too), samples the page numbered but that never arrived,
    /// and the times a stale sample lifted the pen.
    pub fn counts(&self) -> (u64, u64, u64) {
        (self.received, self.gaps, self.stale_lifts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::buttons::IN_RANGE;

    const MS: u64 = 1_000_000;

    fn pen(seq: u64, t_ms: u64, x: f64, touching: bool) -> ConsolePen {
        ConsolePen {
            sample: TabletSample {
                time_ns: t_ms * MS,
                x,
                y: 0.5,
                pressure: if touching { 0.4 } else { 0.0 },
                altitude_rad: 1.2,
                azimuth_rad: 0.3,
                buttons: IN_RANGE | if touching { TOUCH } else { 0 },
                _pad: 0,
            },
            seq,
            ..Default::default()
        }
    }

    #[test]
    fn the_newest_sample_holds_until_it_is_stale_then_the_pen_lifts_over_it() {
        let mut c = ConsoleSource::new(100);
        assert_eq!(c.sample(0), None);
        c.offer(&pen(1, 1_000, 0.2, true));
        c.offer(&pen(2, 1_010, 0.3, true));
        let s = c.sample(1_060 * MS).unwrap();
        assert_eq!((s.x, s.buttons & TOUCH, s.pressure), (0.3, TOUCH, 0.4));
        assert!(!c.lost(1_110 * MS));
        // 101 ms after the last sample: lost, up over the same spot, still in range.
        assert!(c.lost(1_111 * MS));
        let up = c.sample(1_111 * MS).unwrap();
        assert_eq!((up.x, up.buttons, up.pressure), (0.3, IN_RANGE, 0.0));
        assert_eq!(c.sample(5_000 * MS).unwrap().buttons & TOUCH, 0);
        assert_eq!(c.counts(), (2, 0, 1), "one lift, however long it lasts");
        // The page speaks again: down again.
        c.offer(&pen(3, 5_001, 0.4, true));
        assert_eq!(c.sample(5_002 * MS).unwrap().buttons & TOUCH, TOUCH);
        assert!(!c.lost(5_002 * MS));
        // Its connection closes: lost at once, until it speaks again.
        c.offer(&ConsolePen { left: 1, ..pen(4, 5_003, 0.4, false) });
        assert!(c.lost(5_004 * MS));
        c.offer(&pen(5, 6_000, 0.4, false));
        assert!(!c.lost(6_001 * MS));
    }

    #[test]
    fn missing_sequence_numbers_are_counted_and_finishing_lifts_for_good() {
        let mut c = ConsoleSource::new(100);
        c.offer(&pen(1, 0, 0.1, true));
        c.offer(&pen(5, 1, 0.1, true));
        assert_eq!(c.counts().1, 3);
        c.offer(&ConsolePen { finished: 1, ..pen(6, 2, 0.2, true) });
        assert!(c.finished());
        assert_eq!(c.sample(3 * MS).unwrap().buttons & TOUCH, 0);
        c.offer(&pen(7, 4, 0.9, true));
        let s = c.sample(5 * MS).unwrap();
        assert_eq!((s.x, s.buttons & TOUCH), (0.2, 0), "nothing after the end is drawn");
        assert_eq!(c.counts().0, 4, "though every sample is counted");
    }
}
