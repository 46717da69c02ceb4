//! The committed raw event capture `fixtures/two_strokes.events` (with its sidecar
//! `two_strokes.events.abs`) through the recorded path, `events:FILE`, exactly as the process
//! reads it.
//!
//! The fixture is written by [`fixture`] below, record by record as the kernel writes
//! `struct input_event`; the first test checks the committed bytes are what it writes. To
//! regenerate after changing it (one test, so that no other reads the file while it is written):
//! `TABLET_IO_WRITE_FIXTURES=1 cargo test -p tablet-io --test evdev_fixture the_committed_fixture`.

use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
use std::path::{Path, PathBuf};

use shm_types::TabletSample;
use tablet_io::evdev::synth::EventStream;
use tablet_io::evdev::*;
use tablet_io::recording::RecordingSource;
use tablet_io::sample::{ERASER, IN_RANGE, STYLUS, STYLUS2, TOUCH};

/// Not an event code the decoder uses: `EV_MSC` (the Wacom driver sends `MSC_SERIAL`).
const EV_MSC: u16 = 0x04;

/// A Wacom Intuos Pro M (PTH-660), so that the sidecar, not the PTH-860 default, must be read.
fn ranges() -> AbsRanges {
    AbsRanges {
        x: AbsInfo::new(0, 44800, 200),
        y: AbsInfo::new(0, 29600, 200),
        pressure: AbsInfo::new(0, 8191, 0),
        distance: Some(AbsInfo::new(0, 63, 0)),
        tilt_x: Some(AbsInfo::new(-64, 63, 57)),
        tilt_y: Some(AbsInfo::new(-64, 63, 57)),
    }
}

/// Two strokes: the pen tip (hover, touch, tilts, a side button, a SYN_DROPPED gap, lift,
/// leave), then the eraser end (hover, touch with the second button, leave).
fn fixture() -> Vec<u8> {
    let mut s = EventStream::new(1_765_000_000_000_000_000);
    // 1: in range, hovering at (0.25, 0.5), upright.
    s.key(BTN_TOOL_PEN, true).abs(ABS_X, 11200).abs(ABS_Y, 14800).abs(ABS_DISTANCE, 30);
    s.abs(ABS_TILT_X, 0).abs(ABS_TILT_Y, 0).event(EV_MSC, 0, 0x0a5c_0001).report();
    // 2: touch, pressure 4096, tilted 1 rad (57 units) towards +x.
    s.advance_ns(5_000_000).abs(ABS_DISTANCE, 0).key(BTN_TOUCH, true).abs(ABS_PRESSURE, 4096).abs(ABS_TILT_X, 57);
    s.report();
    // 3: to x = 0.5, tilted 1 rad towards +x and +y, first button down.
    s.advance_ns(5_000_000).abs(ABS_X, 22400).abs(ABS_TILT_Y, 57).key(BTN_STYLUS, true).report();
    // A gap: these never count.
    s.advance_ns(5_000_000).dropped().abs(ABS_X, 30000).abs(ABS_PRESSURE, 100).report();
    // 4: to x = 0.75, tilted towards -x, button up, full pressure.
    s.advance_ns(5_000_000).abs(ABS_X, 33600).abs(ABS_TILT_X, -57).abs(ABS_TILT_Y, 0);
    s.key(BTN_STYLUS, false).abs(ABS_PRESSURE, 8191).report();
    // 5: lift.
    s.advance_ns(5_000_000).key(BTN_TOUCH, false).abs(ABS_PRESSURE, 0).abs(ABS_DISTANCE, 10).report();
    // 6: leave; the driver zeroes the axes.
    s.advance_ns(5_000_000).key(BTN_TOOL_PEN, false).abs(ABS_X, 0).abs(ABS_Y, 0).abs(ABS_TILT_X, 0).report();
    // 7: the eraser end at (0.1, 0.1), leaning towards -y.
    s.advance_ns(70_000_000).key(BTN_TOOL_RUBBER, true).abs(ABS_X, 4480).abs(ABS_Y, 2960).abs(ABS_TILT_Y, -57);
    s.report();
    // 8: touch with the second button.
    s.advance_ns(5_000_000).key(BTN_TOUCH, true).abs(ABS_PRESSURE, 2048).key(BTN_STYLUS2, true).report();
    // 9: leave.
    s.advance_ns(5_000_000).key(BTN_TOUCH, false).key(BTN_STYLUS2, false).key(BTN_TOOL_RUBBER, false);
    s.abs(ABS_PRESSURE, 0).report();
    s.bytes().to_vec()
}

fn fixture_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/two_strokes.events")
}

#[test]
fn the_committed_fixture_is_what_the_generator_writes() {
    let path = fixture_path();
    let side = sidecar_path(&path);
    if std::env::var_os("TABLET_IO_WRITE_FIXTURES").is_some() {
        std::fs::write(&path, fixture()).unwrap();
        std::fs::write(&side, ranges().to_sidecar()).unwrap();
    }
    assert_eq!(std::fs::read(&path).unwrap(), fixture(), "{} is stale", path.display());
    assert_eq!(std::fs::read_to_string(&side).unwrap(), ranges().to_sidecar());
    assert_eq!(fixture().len() % EVENT_SIZE, 0);
}

#[test]
fn the_fixture_decodes_to_hand_computed_samples() {
    let e = events_recording(&fixture_path()).unwrap();
    assert_eq!(e.ranges, ranges(), "the sidecar was read");
    assert_eq!((e.syn_dropped, e.trailing_bytes), (1, 0));
    assert!(e.recording.rejected.is_empty());
    let v: Vec<(f64, TabletSample)> = e.recording.samples.iter().map(|r| (r.t_s, r.sample)).collect();
    assert_eq!(v.len(), 9);
    let t: Vec<f64> = v.iter().map(|x| (x.0 * 1e3).round()).collect();
    assert_eq!(t, [0.0, 5.0, 10.0, 20.0, 25.0, 30.0, 100.0, 105.0, 110.0]);
    let s: Vec<TabletSample> = v.iter().map(|x| x.1).collect();
    let close = |a: f64, b: f64| (a - b).abs() < 1e-15;
    // 1: hovering upright at (0.25, 0.5).
    assert_eq!((s[0].x, s[0].y, s[0].pressure, s[0].buttons), (0.25, 0.5, 0.0, IN_RANGE));
    assert_eq!((s[0].altitude_rad, s[0].azimuth_rad), (FRAC_PI_2, 0.0));
    // 2: pressure 4096/8191, tilt 57/57 = 1 rad towards +x: altitude pi/2 - 1, azimuth 0.
    assert_eq!(s[1].buttons, TOUCH | IN_RANGE);
    assert!(close(s[1].pressure, 0.5000610426077402));
    assert!(close(s[1].altitude_rad, 0.5707963267948966) && s[1].azimuth_rad == 0.0);
    // 3: both tilts 1 rad: azimuth pi/4, altitude atan(1 / (sqrt 2 tan 1)) = 0.42619859577444885.
    assert_eq!((s[2].x, s[2].buttons), (0.5, TOUCH | IN_RANGE | STYLUS));
    assert!(close(s[2].azimuth_rad, FRAC_PI_4) && close(s[2].altitude_rad, 0.42619859577444885));
    // 4: after the gap: x = 0.75 (never 30000/44800), full pressure, tilt towards -x.
    assert_eq!((s[3].x, s[3].pressure, s[3].buttons), (0.75, 1.0, TOUCH | IN_RANGE));
    assert!(close(s[3].azimuth_rad, PI) && close(s[3].altitude_rad, FRAC_PI_2 - 1.0));
    // 5: lifted; 6: gone.
    assert_eq!((s[4].buttons, s[4].pressure), (IN_RANGE, 0.0));
    assert_eq!((s[5].buttons, s[5].x, s[5].y), (0, 0.0, 0.0));
    // 7-9: the eraser, leaning towards -y: azimuth 3 pi/2.
    assert_eq!((s[6].x, s[6].y, s[6].buttons), (0.1, 0.1, IN_RANGE | ERASER));
    assert!(close(s[6].azimuth_rad, 1.5 * PI));
    assert_eq!(s[7].buttons, TOUCH | IN_RANGE | ERASER | STYLUS2);
    assert!(close(s[7].pressure, 0.2500305213038701));
    assert_eq!(s[8].buttons, 0);
}

#[test]
fn the_fixture_replays_with_holds_across_touch_changes() {
    let e = events_recording(&fixture_path()).unwrap();
    let mut src = RecordingSource::new(e.recording).unwrap();
    // Between samples 3 (10 ms) and 4 (20 ms) the buttons differ (stylus released): held.
    assert_eq!(src.sample_at(0.015).x, 0.5);
    // Between 1 (0 ms, hover) and 2 (5 ms, touch): held as well.
    assert_eq!(src.sample_at(0.004).buttons, IN_RANGE);
    // After the end: the last sample, out of range.
    assert_eq!(src.sample_at(5.0).buttons, 0);
}

#[test]
fn without_a_sidecar_the_pth860_ranges_are_used() {
    let dir = std::env::temp_dir().join(format!("tablet-io-nosidecar-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("capture.events");
    std::fs::write(&p, fixture()).unwrap();
    let e = events_recording(&p).unwrap();
    assert_eq!((e.ranges, e.sidecar), (AbsRanges::pth860(), None));
    assert_eq!(e.recording.samples[0].sample.x, 11200.0 / 62200.0);
    std::fs::write(sidecar_path(&p), "# avatar evdev ranges v1\nABS_X 0 10 0\n").unwrap();
    let err = events_recording(&p).unwrap_err().to_string();
    assert!(err.contains("capture.events.abs") && err.contains("ABS_Y"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
