//! The `tablet-io` process over real shared memory, driven by a fake robot written here: a
//! `RobotState` writer publishing ticks in lockstep (each 5th tick waits for its pen target, as
//! the simulator will).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use avatar_core::config::Config;
use nalgebra::{Matrix4, Vector3, Vector4};
use shm_types::ipc::Ipc;
use shm_types::services::{PEN_TARGET, ROBOT_STATE, RUN_ID_ENV};
use shm_types::{PenTarget, RobotState};
use tablet_io::sample::{IN_RANGE, TOUCH};
use tablet_io::shapes::{ReferenceShape, ShapeSource};

fn run_id(tag: &str) -> String {
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    format!("tio-{tag}-{}-{}", std::process::id(), N.fetch_add(1, std::sync::atomic::Ordering::Relaxed))
}

/// The started binary, its stdout lines after the ready line, and everything it wrote to stderr.
struct Proc {
    child: Child,
    stdout: Receiver<String>,
    stderr: Arc<Mutex<Vec<String>>>,
}

impl Proc {
    fn start(args: &[&str], run_id: &str) -> Proc {
        let mut child = Command::new(env!("CARGO_BIN_EXE_tablet-io"))
            .args(args)
            .env(RUN_ID_ENV, run_id)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (tx, stdout) = std::sync::mpsc::channel();
        let out = child.stdout.take().unwrap();
        std::thread::spawn(move || {
            for l in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        let stderr = Arc::new(Mutex::new(Vec::new()));
        let err = child.stderr.take().unwrap();
        let sink = stderr.clone();
        std::thread::spawn(move || {
            for l in BufReader::new(err).lines().map_while(Result::ok) {
                eprintln!("[tablet-io] {l}");
                sink.lock().unwrap().push(l);
            }
        });
        let t0 = Instant::now();
        loop {
            match stdout.recv_timeout(Duration::from_millis(50)) {
                Ok(l) if l.starts_with("tablet-io ready") => break,
                Ok(_) => {}
                Err(_) => {
                    if let Ok(Some(s)) = child.try_wait() {
                        panic!("tablet-io exited before it was ready: {s}; stderr: {:?}", stderr.lock().unwrap());
                    }
                    assert!(t0.elapsed() < Duration::from_secs(30), "tablet-io not ready after 30 s");
                }
            }
        }
        Proc { child, stdout, stderr }
    }

    /// Waits for the exit and returns the `tablet-io done` line.
    fn finish(&mut self) -> String {
        let t0 = Instant::now();
        while self.child.try_wait().unwrap().is_none() {
            assert!(t0.elapsed() < Duration::from_secs(30), "tablet-io still running");
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(self.child.wait().unwrap().success());
        let lines: Vec<String> = self.stdout.try_iter().collect();
        lines.into_iter().find(|l| l.starts_with("tablet-io done")).expect("no done line")
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Publishes ticks `0..=last` as a lockstep robot would and returns the pen targets answered,
/// checking that exactly every 5th tick is answered, with its own tick.
fn drive(run_id: &str, last: u64) -> Vec<PenTarget> {
    let ipc = Ipc::new(run_id, "fake-robot").unwrap();
    let mut states = ipc.writer(&ROBOT_STATE).unwrap();
    let mut targets = ipc.reader(&PEN_TARGET).unwrap();
    let mut got = Vec::new();
    for tick in 0..=last {
        states.send(RobotState { tick, time_ns: tick * 1_000_000, ..Default::default() }).unwrap();
        if tick % 5 == 0 {
            let t = targets
                .wait_for(Duration::from_secs(10), Duration::from_micros(100), |_| true)
                .unwrap_or_else(|| panic!("no pen target for tick {tick}"));
            assert_eq!(t.tick, tick, "the target answers the tick");
            got.push(t);
        }
    }
    std::thread::sleep(Duration::from_millis(50));
    assert!(targets.try_next().is_none(), "a target for a tick that is not a multiple of 5");
    got
}

fn config_path() -> PathBuf {
    Config::default_path()
}

/// `T_bR_paper` of the nominal paper, computed here with general 4x4 matrices.
fn nominal_paper(cfg: &Config) -> Matrix4<f64> {
    let w_br = cfg.scene.drawing_arm.base.to_isometry().to_homogeneous();
    w_br.try_inverse().unwrap() * cfg.scene.paper.nominal.to_isometry().to_homogeneous()
}

/// Checks a target's pose and force against the space transformation written out here.
fn check_pose(cfg: &Config, t: &PenTarget) {
    let br_paper = nominal_paper(cfg);
    let m = Matrix4::from_row_slice(&t.t_br_pen);
    let s = &t.sample;
    let down = s.buttons & TOUCH != 0 && s.buttons & IN_RANGE != 0;
    let [w, h] = cfg.scene.paper.size_m;
    let z = if down { 0.0 } else { cfg.tablet.pen_up_height_m };
    let expect = br_paper * Vector4::new(s.x * w, s.y * h, z, 1.0);
    assert!((m.column(3) - expect).norm() < 1e-12, "tick {}: tip {} vs {expect}", t.tick, m.column(3));
    // The pen's z: (pi/2 - altitude) from the paper's -z, its back leaning towards the azimuth.
    let r_br_paper = br_paper.fixed_view::<3, 3>(0, 0).into_owned();
    let z_paper_pen = r_br_paper.transpose() * m.fixed_view::<3, 1>(0, 2).into_owned();
    let lean = core::f64::consts::FRAC_PI_2 - s.altitude_rad;
    assert!((z_paper_pen.angle(&-Vector3::z()) - lean).abs() < 1e-9, "tick {}", t.tick);
    let back = -z_paper_pen;
    let dir = Vector3::new(s.azimuth_rad.cos(), s.azimuth_rad.sin(), 0.0);
    assert!((back - back.dot(&Vector3::z()) * Vector3::z()).normalize().dot(&dir) > 1.0 - 1e-9);
    assert_eq!(t.pen_down, down as u32);
    let f = if down {
        cfg.tablet.force_min_n + s.pressure * (cfg.tablet.force_max_n - cfg.tablet.force_min_n)
    } else {
        0.0
    };
    assert!((t.force_n - f).abs() < 1e-12);
}

#[test]
fn lockstep_line_targets_every_fifth_tick_with_the_shape_s_poses() {
    let cfg = Config::load(&config_path()).unwrap();
    let id = run_id("line");
    let mut p = Proc::start(
        &["--config", config_path().to_str().unwrap(), "--source", "line", "--mode", "lockstep", "--duration-s", "2.0"],
        &id,
    );
    let targets = drive(&id, 2000);
    let done = p.finish();
    assert_eq!(targets.len(), 401);
    assert!(done.contains("401 targets published (last tick 2000)") && done.contains(" 0 samples rejected"), "{done}");
    let shape = ShapeSource::from_config(ReferenceShape::Line, &cfg).unwrap();
    let mut prev_x = 0.0;
    for t in &targets {
        // Deterministic: the sample is the shape's at simulated time tick * 1 ms.
        let time_s = (t.tick * 1_000_000) as f64 * 1e-9;
        let mut expect = shape.sample_at(time_s);
        expect.time_ns = t.tick * 1_000_000;
        assert_eq!(t.sample, expect, "tick {}", t.tick);
        assert_eq!(t.source, 0);
        check_pose(&cfg, t);
        // Along the line: y in the middle, x never going back.
        assert!((t.sample.y - 0.5).abs() < 1e-12 && t.sample.x >= prev_x);
        prev_x = t.sample.x;
    }
    // Hover for 0.5 s, then down; by 2 s the pen has moved at about the configured speed.
    assert!(targets.iter().take_while(|t| t.tick < 500).all(|t| t.pen_down == 0));
    assert!(targets.iter().filter(|t| t.tick > 500).all(|t| t.pen_down == 1));
    let moved_m = (targets[400].sample.x - targets[0].sample.x) * cfg.scene.paper.size_m[0];
    let expect_m = cfg.tablet.shape_speed_m_s * (1.5 - 0.15);
    assert!((moved_m - expect_m).abs() < 1e-9, "moved {moved_m} m, expected {expect_m}");
    assert!(p.stderr.lock().unwrap().iter().any(|l| l.contains("using the nominal paper")));
}

fn write_recording(path: &Path) -> usize {
    let mut text = String::from("# avatar tablet recording v1\n# t_s x y pressure altitude_rad azimuth_rad buttons\n");
    let mut nan_line = 0;
    for i in 0..=100 {
        let x = 0.2 + 0.001 * i as f64;
        if i == 50 {
            nan_line = i + 3;
            text.push_str(&format!("{} NaN 0.4 0.5 1.3 0.5 3\n", i as f64 * 0.005));
        } else {
            text.push_str(&format!("{} {x} 0.4 0.5 1.3 0.5 3\n", i as f64 * 0.005));
        }
    }
    std::fs::write(path, text).unwrap();
    nan_line
}

#[test]
fn a_nan_in_a_replay_is_rejected_and_counted_and_the_stream_continues() {
    let cfg = Config::load(&config_path()).unwrap();
    let dir = std::env::temp_dir().join(run_id("replay-dir"));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("stroke.rec");
    let nan_line = write_recording(&file);
    let id = run_id("replay");
    let source = format!("replay:{}", file.display());
    let out = dir.to_str().unwrap();
    let mut p = Proc::start(
        &["--config", config_path().to_str().unwrap(), "--source", &source, "--duration-s", "0.6", "--out", out],
        &id,
    );
    let targets = drive(&id, 600);
    let done = p.finish();
    assert!(done.contains(" 1 samples rejected (1 when the source was read"), "{done}");
    // The counts reach the run folder, for the supervisor's metrics.
    let s = <avatar_core::summary::TabletIoSummary as avatar_core::summary::Summary>::read(&dir).unwrap();
    assert_eq!((s.samples, s.duration_s, s.long_gaps), (Some(100), Some(0.5), 0), "{s:?}");
    assert_eq!((s.rejected_at_read, s.rejected_while_streaming, s.rejected), (1, 0, 1), "{s:?}");
    assert_eq!(s.targets_published, 121, "{s:?}");
    let err = p.stderr.lock().unwrap().join("\n");
    assert!(err.contains(&format!("line {nan_line} rejected: x is not finite")), "{err}");
    assert_eq!(targets.len(), 121);
    for t in &targets {
        assert!(t.t_br_pen.iter().all(|v| v.is_finite()) && t.sample.x.is_finite());
        assert_eq!(t.source, 1);
        check_pose(&cfg, t);
    }
    // At the rejected sample's time the replay interpolates between its neighbours.
    let at = targets.iter().find(|t| t.tick == 250).unwrap();
    assert!((at.sample.x - 0.25).abs() < 1e-12 && at.pen_down == 1, "{}", at.sample.x);
    // After the recording's end (0.5 s): pen up, held at the last position.
    let end = targets.last().unwrap();
    assert_eq!((end.pen_down, end.force_n), (0, 0.0));
    assert!((end.sample.x - 0.3).abs() < 1e-12);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn realtime_publishes_on_its_own_clock_follows_the_tick_and_stops_on_sigterm() {
    let cfg = Config::load(&config_path()).unwrap();
    let id = run_id("realtime");
    let mut p =
        Proc::start(&["--config", config_path().to_str().unwrap(), "--source", "circle", "--mode", "realtime"], &id);
    let ipc = Ipc::new(&id, "fake-robot").unwrap();
    let mut states = ipc.writer(&ROBOT_STATE).unwrap();
    let mut targets = ipc.reader(&PEN_TARGET).unwrap();
    let next = |targets: &mut shm_types::ipc::Reader<PenTarget>| {
        targets.wait_for(Duration::from_secs(10), Duration::from_micros(100), |_| true).expect("no pen target")
    };
    // Nobody ticks: targets come anyway, stamped on an absolute 5 ms grid.
    let a = next(&mut targets);
    let b = next(&mut targets);
    let step_ns = (1e9 / cfg.tablet.rate_hz) as u64;
    assert!(b.sample.time_ns > a.sample.time_ns && (b.sample.time_ns - a.sample.time_ns) % step_ns == 0);
    assert_eq!(a.tick, 0);
    // A robot appears: its latest tick is carried.
    states.send(RobotState { tick: 4242, time_ns: 4_242_000_000, ..Default::default() }).unwrap();
    let t0 = Instant::now();
    let carried = loop {
        let t = next(&mut targets);
        if t.tick == 4242 {
            break t;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "the tick never arrived");
    };
    assert_eq!(carried.source, 0);
    check_pose(&cfg, &carried);
    // SIGTERM ends it in order.
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(p.child.id() as libc::pid_t, libc::SIGTERM) };
    let done = p.finish();
    assert!(done.contains("targets published") && done.contains(" 0 samples rejected"), "{done}");
}

/// `tablet-io --check ARGS`: exit code, stdout lines, stderr.
fn check(args: &[&str], run_id: &str) -> (i32, Vec<String>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tablet-io"))
        .arg("--check")
        .args(args)
        .env(RUN_ID_ENV, run_id)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stdout = String::from_utf8(out.stdout).unwrap().lines().map(str::to_string).collect();
    (out.status.code().unwrap_or(-1), stdout, String::from_utf8(out.stderr).unwrap())
}

#[test]
fn check_reports_a_shape_s_samples_and_duration() {
    let cfg = Config::load(&config_path()).unwrap();
    let id = run_id("check-shape");
    let (code, out, err) = check(&["--config", config_path().to_str().unwrap(), "--source", "circle"], &id);
    assert_eq!(code, 0, "stderr: {err}");
    let shape = ShapeSource::from_config(ReferenceShape::Circle, &cfg).unwrap();
    let d = shape.duration_s();
    let n = (d * cfg.tablet.rate_hz + 1e-9).floor() as u64 + 1;
    assert_eq!(out, [format!("source ok: {n} samples, {d} s")]);
    assert!(d > 1.0 && n > 200, "{d} s, {n} samples");
}

#[test]
fn check_counts_a_recording_s_accepted_samples_and_names_the_rejected_line() {
    let dir = std::env::temp_dir().join(run_id("check-dir"));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("stroke.rec");
    let nan_line = write_recording(&file);
    let source = format!("replay:{}", file.display());
    let (code, out, err) = check(&["--config", config_path().to_str().unwrap(), "--source", &source], &run_id("c"));
    assert_eq!(code, 0, "stderr: {err}");
    assert_eq!(out, ["source ok: 100 samples, 0.5 s"]);
    assert!(err.contains(&format!("line {nan_line} rejected: x is not finite")), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn check_refuses_a_malformed_recording_naming_file_and_line_with_exit_2() {
    let dir = std::env::temp_dir().join(run_id("check-bad"));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("broken.rec");
    std::fs::write(&file, "# avatar tablet recording v1\n0 0.5 0.5 0 1.5 0 2\n0.005 0.5 0.5 0 1.5\n").unwrap();
    let source = format!("replay:{}", file.display());
    let (code, out, err) = check(&["--config", config_path().to_str().unwrap(), "--source", &source], &run_id("c"));
    assert_eq!(code, 2);
    assert!(out.is_empty(), "{out:?}");
    assert!(err.contains(&format!("{} line 3", file.display())) && err.contains("found 5"), "{err}");
    // A missing file, and a config that a run would refuse, are refused the same way.
    let missing = format!("replay:{}", dir.join("none.rec").display());
    let (code, _, err) = check(&["--config", config_path().to_str().unwrap(), "--source", &missing], &run_id("c"));
    assert!(code == 2 && err.contains("none.rec"), "{code} {err}");
    let bad_cfg = dir.join("bad.toml");
    let text = std::fs::read_to_string(config_path()).unwrap();
    let mut cfg_text = String::new();
    let mut in_tablet = false;
    for l in text.lines() {
        if l.trim_start().starts_with('[') {
            in_tablet = l.trim() == "[tablet]";
        }
        // 300 Hz is not a whole number of 1 ms ticks per sample.
        if in_tablet && l.trim_start().starts_with("rate_hz") {
            cfg_text.push_str("rate_hz = 300.0\n");
        } else {
            // Paths in the config are relative to its file.
            let cfg_dir = config_path().parent().unwrap().display().to_string();
            cfg_text.push_str(&l.replace("\"../", &format!("\"{cfg_dir}/../")));
            cfg_text.push('\n');
        }
    }
    std::fs::write(&bad_cfg, cfg_text).unwrap();
    let (code, _, err) = check(&["--config", bad_cfg.to_str().unwrap(), "--source", "line"], &run_id("c"));
    assert!(code == 2 && err.contains("tablet.rate_hz"), "{code} {err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
