//! The Franka Control Interface end to end: the simulator's FCI endpoint (`sim --fci`) against
//! the real libfranka (franky-control 2.0.0 from PyPI, libfranka 0.21.2, in a venv under
//! `target/`), and rt-control's FCI backend drawing a circle through it (`avatar draw`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use tests::{Proc, bin, config, root, run_id, scratch, summary};

/// franky-control's wheel bundles libfranka 0.21.2 (robot server version 10), CPython 3.11.
const FRANKY: &str = "franky-control==2.0.0";

/// The venv's python with franky installed: made once under the test target directory (a
/// network install from PyPI; a later run reuses it).
fn franky_python() -> PathBuf {
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("franky-venv");
    let python = venv.join("bin/python");
    let ready = venv.join(".franky-installed");
    if ready.is_file() {
        return python;
    }
    let system =
        ["/usr/bin/python3", "python3"].into_iter().find(|p| Command::new(p).arg("--version").output().is_ok());
    let system = system.expect("no python3: tools/setup.sh installs python3-venv");
    let ok = |what: &str, c: &mut Command| {
        let out = c.output().unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(
            out.status.success(),
            "{what} failed ({}): {}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    };
    ok("python3 -m venv", Command::new(system).args(["-m", "venv", "--clear"]).arg(&venv));
    ok(&format!("pip install {FRANKY}"), Command::new(&python).args(["-m", "pip", "install", "-q", FRANKY]));
    std::fs::write(&ready, FRANKY).unwrap();
    python
}

/// Two loopback addresses of this test alone, for the drawing and the camera arm (all of 127/8 is
/// the loopback): the robot's port 1337 on them is free even while other stacks serve theirs.
fn loopback_pair() -> (String, String) {
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let pid = std::process::id();
    let net = format!("127.{}.{}", 1 + pid % 250, (pid / 250) % 250);
    (format!("{net}.{}", 10 + 2 * n), format!("{net}.{}", 11 + 2 * n))
}

#[test]
fn libfranka_completes_a_joint_motion_against_the_simulator() {
    let python = franky_python();
    let dir = scratch("fci-franky");
    let (host, camera) = loopback_pair();
    let cfg = config(&dir, &[("address = \"127.0.0.2\"", &format!("address = \"{camera}\""))]);
    let (cfg, out) = (cfg.display().to_string(), dir.display().to_string());
    let id = run_id("fci-franky");
    let args = ["--config", &cfg, "--out", &out, "--mode", "realtime", "--controller", "none", "--fci", &host];
    let mut sim = Proc::start(&bin("sim"), &args, &id, "sim ready");
    let script = root().join("tests/fci/franky_motion.py");
    let run = Command::new(&python).arg(&script).arg(&host).output().unwrap();
    sim.signal(libc::SIGINT);
    assert!(sim.wait(Duration::from_secs(30)).success());
    let stdout = String::from_utf8_lossy(&run.stdout);
    let line = stdout.lines().last().unwrap_or_else(|| panic!("no output: {}", String::from_utf8_lossy(&run.stderr)));
    let r: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    assert!(run.status.success() && r.get("error").is_none(), "libfranka failed: {r}");
    assert!(r["urdf_bytes"].as_u64().unwrap() > 5000, "the robot model libfranka fetched: {r}");
    for key in ["max_error_rad", "max_error_back_rad"] {
        assert!(r[key].as_f64().unwrap() < 0.01, "the joint motion did not arrive: {r}");
    }
    assert_eq!(r["has_errors"], false);
    let s = summary(&dir);
    let drawing = &s["arms"][0];
    assert_eq!(drawing["transport"], "fci");
    assert_eq!(drawing["mode"], "idle", "the motion ended and the arm is braked: {drawing}");
    assert_eq!(drawing["stop_reason"], "none");
    // The second motion's session: ~760 commands, as good as all in time.
    let on_time = drawing["commands_on_time"].as_u64().unwrap();
    let lost = drawing["lost_commands"].as_u64().unwrap();
    assert!(on_time > 500 && lost * 20 < on_time, "{drawing}");
}

/// The config for a stack whose two arms are on FCI, served by the simulator at this test's
/// own loopback addresses.
fn fci_config(dir: &Path, sim_serves: bool) -> PathBuf {
    let (drawing, camera) = loopback_pair();
    let d = format!("robot = \"fci\"\naddress = \"{drawing}\"");
    let c = format!("robot = \"fci\"\naddress = \"{camera}\"");
    let serve = if sim_serves { "fci = true  " } else { "fci = false " };
    config(
        dir,
        &[
            ("robot = \"sim\"\naddress = \"127.0.0.1\"", &d),
            ("robot = \"sim\"\naddress = \"127.0.0.2\"", &c),
            ("fci = false ", serve),
        ],
    )
}

#[test]
fn rt_control_draws_a_circle_through_the_simulators_fci_endpoint() {
    let dir = scratch("fci-draw");
    let cfg = fci_config(&dir, true);
    let out = dir.join("run");
    let o = Command::new(bin("avatar"))
        .args([
            "draw",
            "circle",
            "--mode",
            "realtime",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["drawing_transport"], "fci", "{m}");
    assert_eq!(m["robot_errors"], serde_json::json!([]), "{m}");
    // The drawing targets that hold over shared memory (tests/tests/draw.rs).
    let (tracking, force) = (m["tracking_rms_mm"].as_f64().unwrap(), m["force_rms_n"].as_f64().unwrap());
    assert!(tracking < 1.0 && force < 0.3, "tracking RMS {tracking} mm, force RMS {force} N");
    assert!(m["ink_coverage"].as_f64().unwrap() > 0.95, "{m}");
    // Both arms were commanded over FCI the whole run, and their motions ended as libfranka ends
    // them (the last torque with torque_command_finished: the arms idle, not stopped).
    let s = summary(&out);
    for arm in s["arms"].as_array().unwrap() {
        assert_eq!(arm["transport"], "fci", "{arm}");
        assert_eq!(arm["mode"], "idle", "{arm}");
        assert!(arm["commands_on_time"].as_u64().unwrap() > 20_000, "{arm}");
    }
    assert!(m["fci_round_trip_us"]["count"].as_u64().unwrap() > 20_000, "{m}");
    // The cycles over FCI allocate nothing, the loop's nor the simulator's ticks.
    let rt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("rt_control_summary.json")).unwrap()).unwrap();
    assert_eq!(rt["cycle_allocations"], 0, "{rt}");
    assert_eq!(s["tick_allocations"], 0, "{s}");
    assert!(stdout.contains("FCI round trip p50/p99/max"), "{stdout}");
}

#[test]
fn draw_refuses_an_fci_arm_the_simulator_does_not_serve() {
    let dir = scratch("fci-refuse");
    let cfg = fci_config(&dir, false);
    let o = Command::new(bin("avatar"))
        .args(["draw", "circle", "--mode", "realtime", "--config", cfg.to_str().unwrap()])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("[arms.drawing] robot = \"fci\"") && err.contains("[sim] fci = true"), "{err}");
    assert!(!dir.join("runs").exists(), "nothing started, no run folder");
    let cfg = fci_config(&dir, true);
    let o = Command::new(bin("avatar"))
        .args(["draw", "circle", "--mode", "lockstep", "--config", cfg.to_str().unwrap()])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--mode realtime"), "{err}");
}
