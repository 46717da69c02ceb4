//! Proves that `TabletIo::step` allocates nothing, with a counting global allocator (this file is
//! its own test binary; the one test keeps the counter to its own thread's work).

use std::os::fd::OwnedFd;

use avatar_core::alloc_count::{CountingAllocator, count};
use avatar_core::config::Config;
use shm_types::TabletSample;
use tablet_io::evdev::synth::EventStream;
use tablet_io::evdev::{ABS_TILT_X, ABS_X, AbsRanges, BTN_TOOL_PEN, BTN_TOUCH, DeviceSource};
use tablet_io::recording::{RecordedSample, Recording, RecordingSource};
use tablet_io::sample::{IN_RANGE, TOUCH};
use tablet_io::shapes::{ReferenceShape, ShapeSource};
use tablet_io::{Source, TabletIo};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn step_does_not_allocate() {
    let cfg = Config::load(&Config::default_path()).unwrap();
    let paper = cfg.nominal_t_br_paper();
    let shape = ShapeSource::from_config(ReferenceShape::Circle, &cfg).unwrap();
    let samples = (0..2000)
        .map(|i| RecordedSample {
            t_s: i as f64 * 0.005,
            sample: TabletSample {
                x: 0.2 + 1e-4 * i as f64,
                y: 0.5,
                pressure: if i % 7 == 0 { f64::NAN } else { 0.5 },
                altitude_rad: 1.3,
                azimuth_rad: 0.4,
                buttons: if i % 100 < 60 { TOUCH | IN_RANGE } else { IN_RANGE },
                ..Default::default()
            },
        })
        .collect();
    let rec = RecordingSource::new(Recording { samples, rejected: vec![] }).unwrap();
    let (rx, mut tx) = std::io::pipe().unwrap();
    let device = DeviceSource::from_fd(OwnedFd::from(rx), AbsRanges::pth860());
    let mut stream = EventStream::new(0);
    for i in 0..4000 {
        stream.advance_ns(5_000_000).key(BTN_TOOL_PEN, true).key(BTN_TOUCH, i % 3 != 0);
        stream.abs(ABS_X, 10 * i).abs(ABS_TILT_X, i % 50 - 25).report();
    }
    let bytes = stream.bytes().to_vec();
    let mut ios = [
        TabletIo::new(&cfg, Source::Shape(shape)),
        TabletIo::new(&cfg, Source::Recording(rec)),
        TabletIo::new(&cfg, Source::Device(Box::new(device))),
    ];
    let chunk = bytes.len() / 4000;
    let mut sink = 0.0;
    let ((), allocations) = count(|| {
        for k in 0..4000u64 {
            // Feed the "device" one sample's records per step (a pipe write does not allocate).
            std::io::Write::write_all(&mut tx, &bytes[k as usize * chunk..(k as usize + 1) * chunk]).unwrap();
            for io in &mut ios {
                let t = io.step(5 * k, 5_000_000 * k, &paper);
                sink += t.t_br_pen[3] + t.force_n;
            }
        }
    });
    assert!(sink.is_finite());
    assert!(ios[1].rejected() > 100, "the NaN pressures were rejected");
    assert_eq!(allocations, 0, "{allocations} allocations in 3 x 4000 steps");
}
