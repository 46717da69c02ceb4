//! The camera conditions over the real processes (issue 4): the planner killed and restarted
//! mid-drawing, keyboard teleoperation from a key script, and bad camera arguments.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use robot_model::ik::PandaIk;
use serde_json::Value;
use shm_types::{CAMERA_ARM, RobotState};
use tests::{bin, child_pid, config, scratch};

fn metrics(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).expect("metrics.json")).unwrap()
}

/// The robot state of tick `k` from the run's log.
fn state_at(out: &Path, k: usize) -> RobotState {
    let states: Vec<RobotState> = tests::log_records(&out.join("log.mcap"), "robot/state");
    assert!(states.len() > k, "the log has {} states", states.len());
    let s = states[k];
    assert_eq!(s.tick, k as u64);
    s
}

#[test]
fn the_planner_killed_mid_drawing_is_restarted_and_the_drawing_goes_on() {
    let dir = scratch("kill-planner");
    let cfg = config(&dir, &[]);
    let out = dir.join("run");
    let mut child = Command::new(bin("avatar"))
        .args(["draw", "circle", "--camera", "au", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout_lines = BufReader::new(child.stdout.take().unwrap()).lines();
    // stderr in a thread: rt-control says there when teleoperation starts.
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line.clone());
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    // Once the person is drawing, the planner hangs (SIGSTOP) long enough for rt-control's
    // lockstep wait (1 s in the tests' config) to run out, then dies (SIGKILL). A restart alone
    // takes tens of milliseconds and would land within the wait, with no frame lost.
    while let Ok(line) = rx.recv_timeout(Duration::from_secs(60)) {
        if line.contains("phase teleoperation") {
            break;
        }
    }
    let pid = child_pid(child.id(), "planner").expect("a planner child");
    unsafe { libc::kill(pid, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(1200));
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let rest: Vec<String> = stdout_lines.map_while(Result::ok).collect();
    let status = child.wait().unwrap();
    let err = reader.join().unwrap();
    let stdout = rest.join("\n");
    assert!(status.success(), "{stdout}\n{err}");
    assert!(stdout.contains("planner was killed by signal 9"), "{stdout}");
    assert!(stdout.contains("planner running again"), "{stdout}");
    assert!(err.contains("canvas memory restored"), "the new planner took over the drawing's memory: {err}");
    let m = metrics(&out);
    eprintln!("planner killed: {m}");
    // The drawing went on, within its targets, without a lost command.
    assert!(m["tracking_samples"].as_f64().unwrap() > 1000.0);
    assert!(m["tracking_rms_mm"].as_f64().unwrap() < 1.0 && m["force_rms_n"].as_f64().unwrap() < 0.3, "{m}");
    assert_eq!(m["lost_commands"], 0);
    assert_eq!(m["planner_restarts"], 1);
    assert_eq!(m["arms_stopped"], serde_json::json!([]), "the new planner took over the moving arm safely: {m}");
    // The camera held: one lockstep wait ran out and rt-control went on without the planner...
    assert_eq!(m["camera_waits_timed_out"], 1, "{m}\n{err}");
    let held = m["camera_held_s"].as_f64().unwrap();
    // How long it held in simulated time is how far rt-control got while the planner restarted:
    // the machine's load decides, so only that it held is checked.
    assert!(held > 0.0, "the camera did not hold: {m}");
    assert!(err.contains("the camera holds") && err.contains("camera targets are back"), "{err}");
    // ... and resumed: frames cover the drawing except the hold.
    let hold = m["camera_hold_max_s"].as_f64().unwrap();
    assert!(hold > 0.033 && hold < 20.0, "{m}");
    let frames = m["viewpoint_frames"].as_f64().unwrap();
    let expected = (m["completion_time_s"].as_f64().unwrap() - hold) / 0.033;
    assert!(frames >= expected - 3.0, "{frames} frames, expected about {expected:.0}: {m}");
    assert!(m["viewpoint_quality_mean"].as_f64().unwrap() > 0.2);
}

#[test]
fn keys_from_a_script_steer_the_camera_and_unsafe_steps_are_refused() {
    let dir = scratch("teleop");
    let cfg_path = config(&dir, &[]);
    let out = dir.join("run");
    // 5 cm up at 0.5 s, turn 2 degrees at 1.0 s; from 2.0 s, down until a step is refused (a
    // clearance, or a joint that would have to move too fast; keys take effect one per frame).
    let keys = dir.join("keys.txt");
    std::fs::write(&keys, format!("# test\n0.5 rrrrr\n1.0 jj\n2.0 {}\n", "f".repeat(80))).unwrap();
    let o = Command::new(bin("avatar"))
        .args(["draw", "line", "--camera", "te", "--keys", keys.to_str().unwrap()])
        .args(["--config", cfg_path.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{}\n{err}", String::from_utf8_lossy(&o.stdout));
    let m = metrics(&out);
    eprintln!("teleoperated: {m}");
    assert_eq!(m["camera"], "te");
    assert_eq!(m["arms_stopped"], serde_json::json!([]), "{m}");
    assert!(m["planner_refused_keys"].as_u64().unwrap() > 0, "{m}");
    assert!(err.contains("key 'f' refused: "), "{err}");
    assert!(m["tracking_rms_mm"].as_f64().unwrap() < 1.0);
    // Where the camera really went: forward kinematics of the measured camera arm.
    let cfg = avatar_core::config::Config::load(&cfg_path).unwrap();
    let ik = PandaIk::default();
    let t_w_bl = cfg.scene.camera_arm.base.to_isometry();
    let mount = cfg.scene.camera.mount.to_isometry();
    let cam = |k: usize| -> Isometry3<f64> { t_w_bl * ik.fk_flange(&state_at(&out, k).arms[CAMERA_ARM].q) * mount };
    let (t0, t1, t2) = (cam(400), cam(900), cam(1900));
    let up = t1.translation.vector - t0.translation.vector;
    eprintln!("after rrrrr the camera moved by {up:?}");
    assert!((up - Vector3::new(0.0, 0.0, 0.05)).norm() < 0.003, "moved {up:?}");
    let turn: UnitQuaternion<f64> = t2.rotation * t1.rotation.inverse();
    // Within the camera arm's joint-impedance tracking against the simulated joint friction.
    assert!((turn.angle() - 2f64.to_radians()).abs() < 0.4f64.to_radians(), "turned {} deg", turn.angle().to_degrees());
    // The descent went on until steps were refused.
    let low = cam(6000).translation.vector.z;
    assert!(low < t2.translation.vector.z - 0.05, "the camera went down ({low} m)");
}

#[test]
fn bad_camera_arguments_are_refused_by_name_before_anything_starts() {
    let dir = scratch("camera-args");
    let cfg = config(&dir, &[]);
    let bad_script = dir.join("bad.txt");
    std::fs::write(&bad_script, "0.5 w\n0.2 s\n").unwrap();
    let cases: [(&[&str], &str); 3] = [
        (&["--camera", "xy"], "'xy' for '--camera"),
        (&["--camera", "au", "--keys", "k.txt"], "--keys is for --camera te"),
        (&["--camera", "te", "--keys", "/nonexistent/keys.txt"], "no such file"),
    ];
    for (args, expect) in cases {
        let o = Command::new(bin("avatar"))
            .args(["draw", "line", "--config", cfg.to_str().unwrap(), "--out", dir.join("run").to_str().unwrap()])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
        // Refused before it started: no process ran, and nothing was written.
        assert!(!String::from_utf8_lossy(&o.stdout).contains("[sim]"), "{args:?} started the stack");
        let run = dir.join("run");
        assert!(std::fs::read_dir(&run).map_or(true, |mut d| d.next().is_none()), "{args:?} wrote into {run:?}");
    }
    // A key script with a time going back: refused naming the line, before anything runs.
    let o = Command::new(bin("avatar"))
        .args(["draw", "line", "--config", cfg.to_str().unwrap(), "--out", dir.join("run2").to_str().unwrap()])
        .args(["--camera", "te", "--keys", bad_script.to_str().unwrap()])
        .output()
        .unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_eq!(o.status.code(), Some(2), "{text}");
    assert!(text.contains("bad.txt:2: time 0.2 is before the previous line's 0.5"), "{text}");
    assert!(!text.contains("[sim]"), "{text}");
}

#[test]
fn a_realtime_planner_counts_and_skips_overruns_and_holds_on_a_stale_state() {
    // 2 ms frames and 343 candidates: every step overruns its frame. The simulator alone
    // (arms braked) publishes the states.
    let dir = scratch("planner-rt");
    let cfg = config(
        &dir,
        &[("frame_ticks = 33 ", "frame_ticks = 2 "), ("samples_per_half_axis = 2 ", "samples_per_half_axis = 3 ")],
    );
    let (cfg_s, out) = (cfg.to_str().unwrap(), dir.join("run"));
    let out_s = out.to_str().unwrap();
    let run_id = tests::run_id("planner-rt");
    let common = ["--config", cfg_s, "--out", out_s, "--mode", "realtime"];
    let sim_args: Vec<&str> = common.iter().copied().chain(["--duration-s", "30", "--controller", "none"]).collect();
    let mut sim = tests::Proc::start(&bin("sim"), &sim_args, &run_id, "sim ready");
    let planner_args: Vec<&str> = common.iter().copied().chain(["--camera", "au"]).collect();
    let mut planner = tests::Proc::start(&bin("planner"), &planner_args, &run_id, "planner ready");
    std::thread::sleep(Duration::from_millis(1000));
    // The robot side freezes for 0.4 s: its last state goes stale (> 100 ms) and the camera holds.
    sim.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(400));
    sim.signal(libc::SIGCONT);
    std::thread::sleep(Duration::from_millis(600));
    planner.signal(libc::SIGTERM);
    assert!(planner.wait(Duration::from_secs(10)).success());
    sim.signal(libc::SIGTERM);
    sim.wait(Duration::from_secs(10));
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("planner_summary.json")).unwrap()).unwrap();
    eprintln!("realtime planner: {s}");
    let n = |k: &str| s[k].as_u64().unwrap_or_else(|| panic!("{k} missing: {s}"));
    // About 2 s of 2 ms frames: each overrun skips the frames it overlapped instead of queueing.
    assert!(n("overruns") > 10, "{s}");
    assert!(n("skipped_frames") > n("overruns"), "{s}");
    assert!(n("frames") + n("skipped_frames") <= 1200, "{s}");
    assert!(n("stale_frames") >= 1, "{s}");
}

/// Follower lag allowed below `planner.clearance_arm_m` for the measured camera arm: rt-control
/// follows the 30 Hz targets through a slew-limited reference, so the measured arm may trail a
/// backing-off target by millimetres.
const FOLLOWER_TOLERANCE_M: f64 = 0.010;

/// `avatar draw circle --camera te --keys` with `keys` from 1 s on: (metrics, planner summary, stderr).
fn teleoperated_circle(tag: &str, keys: &str) -> (Value, Value, String) {
    let dir = scratch(tag);
    let cfg_path = config(&dir, &[]);
    let out = dir.join("run");
    let script = dir.join("keys.txt");
    std::fs::write(&script, format!("1.0 {keys}\n")).unwrap();
    let o = Command::new(bin("avatar"))
        .args(["draw", "circle", "--camera", "te", "--keys", script.to_str().unwrap()])
        .args(["--config", cfg_path.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{}\n{err}", String::from_utf8_lossy(&o.stdout));
    let summary = serde_json::from_str(&std::fs::read_to_string(out.join("planner_summary.json")).unwrap()).unwrap();
    (metrics(&out), summary, err)
}

#[test]
fn the_teleoperated_camera_keeps_its_clearance_from_the_moving_drawing_arm() {
    let cfg = avatar_core::config::Config::load(&avatar_core::config::Config::default_path()).unwrap();
    let min = cfg.planner.clearance_arm_m;
    // Issue 8's script: 300 x f. Before the fix the camera arm came to 12.8 mm of the drawing arm
    // (minimum 50 mm): the keys were checked when pressed, the drawing arm then moved into it.
    // Then sideways towards the drawing arm (d) before going down: keys refused for clearance.
    for (tag, keys) in [("clear-f300", "f".repeat(300)), ("clear-d150-f300", "d".repeat(150) + &"f".repeat(300))] {
        let (m, s, err) = teleoperated_circle(tag, &keys);
        eprintln!("{tag}: {m}\nplanner: {s}");
        let measured_min = m["camera_clearance_min_m"].as_f64().unwrap();
        assert!(
            measured_min >= min - FOLLOWER_TOLERANCE_M,
            "{tag}: the measured camera arm came {:.1} mm from the drawing arm (minimum {:.0} mm)",
            measured_min * 1e3,
            min * 1e3
        );
        assert_eq!(m["arms_stopped"], serde_json::json!([]), "{m}");
        assert!(m["tracking_rms_mm"].as_f64().unwrap() < 1.0, "{m}");
        // Violations are counted (frames below the minimum) and named; here there is none.
        let violations = m["camera_clearance_violations"].as_u64().unwrap();
        assert_eq!(violations > 0, err.contains("clearance violated (te)"), "{err}");
        assert_eq!(violations > 0, measured_min < min, "{m}");
        // The camera backed away from the approaching drawing arm by itself, and said so.
        assert!(s["clearance_backoff_frames"].as_u64().unwrap() > 0, "{s}");
        assert!(err.contains("the camera backs away (te)"), "{err}");
        // Every refused key names why. Which refusal comes first here (the clearance, or a joint
        // that would move too fast near a singularity) depends on where the drawing arm is when
        // the camera gets there; the clearance refusal itself is tested deterministically in
        // planner/tests/frames.rs.
        let refused = err.lines().filter(|l| l.contains("refused")).count() as u64;
        assert_eq!(refused, m["planner_refused_keys"].as_u64().unwrap(), "{err}");
        assert!(
            err.lines()
                .filter(|l| l.contains("refused"))
                .all(|l| l.contains("would come within") || l.contains("too fast") || l.contains("cannot reach")),
            "{err}"
        );
    }
}

#[test]
fn samples_rejected_from_a_recording_reach_the_metrics() {
    // Issue 8 (c): a recording's bad samples are left out by tablet-io; metrics.json counted only
    // rt-control's rejections. A short stroke (0.5 s hover, 1.5 s along x) with two bad lines.
    let dir = scratch("rejected-samples");
    let cfg_path = config(&dir, &[]);
    let out = dir.join("run");
    let rec = dir.join("stroke.rec");
    let mut text = String::from("# avatar tablet recording v1\n");
    for i in 0..=400 {
        let t = i as f64 * 0.005;
        let (x, p, b) = if t < 0.5 { (0.3, 0.0, 2) } else { (0.3 + 0.2 * (t - 0.5) / 1.5, 0.5, 3) };
        match i {
            200 => text.push_str(&format!("{t:.3} NaN 0.5 {p} 1.5708 0 {b}\n")),
            300 => text.push_str(&format!("{t:.3} {x:.4} 0.5 1.7 1.5708 0 {b}\n")),
            _ => text.push_str(&format!("{t:.3} {x:.4} 0.5 {p} 1.5708 0 {b}\n")),
        }
    }
    std::fs::write(&rec, text).unwrap();
    let o = Command::new(bin("avatar"))
        .args(["draw", rec.to_str().unwrap(), "--camera", "st"])
        .args(["--config", cfg_path.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{}\n{err}", String::from_utf8_lossy(&o.stdout));
    let m = metrics(&out);
    eprintln!("recording with two bad samples: {m}");
    assert_eq!(m["rejected_samples"], 2, "{m}");
    assert!(m["rejected_inputs"].as_u64().unwrap() >= 2, "{m}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("tablet_io_summary.json")).unwrap()).unwrap();
    assert_eq!((s["samples"].as_u64(), s["rejected_at_read"].as_u64()), (Some(399), Some(2)), "{s}");
    assert!(err.contains("line 202 rejected: x is not finite"), "{err}");
}
