//! The stack's lifecycle (issue 8): children die with their supervisor, processes whose peers are
//! gone end by themselves, every run gets its own folder, `--out` never silently overwrites an
//! earlier run, and a full disk names the file and keeps the metrics. Real processes, real shared
//! memory, real files (and a real tmpfs for the full disk).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use shm_types::RobotState;
use shm_types::ipc::Ipc;
use shm_types::services::ROBOT_STATE;
use tests::{Draw, Proc, SimRun, bin, config, hold_law, q_start, run_id, scratch};

/// A process as /proc knows it: pid, name and start time (so that a reused pid is not taken for
/// the same process).
#[derive(Debug, Clone, PartialEq)]
struct Pid {
    pid: i32,
    comm: String,
    start: u64,
}

/// `(comm, state, ppid, starttime)` of `pid`, from `/proc/<pid>/stat`.
fn stat(pid: i32) -> Option<(String, char, u32, u64)> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let (open, close) = (s.find('(')?, s.rfind(')')?);
    // After "pid (comm) ": state ppid pgrp session tty_nr tpgid flags minflt cminflt majflt
    // cmajflt utime stime cutime cstime priority nice num_threads itrealvalue starttime
    let rest: Vec<&str> = s[close + 2..].split_whitespace().collect();
    Some((
        s[open + 1..close].to_string(),
        rest.first()?.chars().next()?,
        rest.get(1)?.parse().ok()?,
        rest.get(19)?.parse().ok()?,
    ))
}

/// Every child process of `parent`.
fn children_of(parent: u32) -> Vec<Pid> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else { continue };
        if let Some((comm, _, ppid, start)) = stat(pid)
            && ppid == parent
        {
            found.push(Pid { pid, comm, start });
        }
    }
    found.sort_by(|a, b| a.comm.cmp(&b.comm));
    found
}

/// Whether that process still runs (a zombie nobody reaped yet has ended).
fn alive(p: &Pid) -> bool {
    stat(p.pid).is_some_and(|(_, state, _, start)| start == p.start && !matches!(state, 'Z' | 'X' | 'x'))
}

/// Names, sizes and modification times of everything in `dir`.
fn listing(dir: &Path) -> Vec<(String, u64, std::time::SystemTime)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| {
            let m = e.metadata().unwrap();
            (e.file_name().to_string_lossy().into_owned(), m.len(), m.modified().unwrap())
        })
        .collect();
    v.sort();
    v
}

fn metrics(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("metrics.json"))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join("metrics.json").display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}: {text}", dir.join("metrics.json").display()))
}

#[test]
fn a_killed_supervisor_takes_its_children_with_it_and_the_next_draw_replaces_its_run_with_force() {
    let dir = scratch("lifecycle-kill");
    let cfg = config(&dir, &[]);
    let out = dir.join("run");
    let (cfg_s, out_s) = (cfg.to_str().unwrap(), out.to_str().unwrap());
    let mut draw = Draw::start(&["circle", "--mode", "lockstep", "--config", cfg_s, "--out", out_s], &dir);
    let started = draw.wait_for(", run ");
    let run = started.split(", run ").nth(1).unwrap().split(',').next().unwrap().to_string();
    // The drawing is under way: every child runs.
    draw.wait_for("phase teleoperation");
    let children = children_of(draw.child.id());
    let names: Vec<&str> = children.iter().map(|p| p.comm.as_str()).collect();
    assert_eq!(names, ["camera", "planner", "rt-control", "sim", "tablet-io"], "{children:?}");
    // The simulated-time cap follows the source: 60 s to start, the circle's own duration (as
    // tablet-io --check gives it), 10 s margin.
    let sim = children.iter().find(|p| p.comm == "sim").unwrap();
    let cmdline = std::fs::read_to_string(format!("/proc/{}/cmdline", sim.pid)).unwrap();
    let args: Vec<&str> = cmdline.split('\0').collect();
    let cap: f64 = args[args.iter().position(|a| *a == "--duration-s").unwrap() + 1].parse().unwrap();
    let check =
        Command::new(bin("tablet-io")).args(["--check", "--config", cfg_s, "--source", "circle"]).output().unwrap();
    let line = String::from_utf8_lossy(&check.stdout);
    let d: f64 = line.trim().strip_suffix(" s").unwrap().rsplit(", ").next().unwrap().parse().unwrap();
    assert!(d > 5.0 && (cap - (60.0 + d + 10.0)).abs() < 1e-6, "sim --duration-s {cap}, the circle lasts {d} s");
    unsafe { libc::kill(draw.child.id() as libc::pid_t, libc::SIGKILL) };
    let t0 = Instant::now();
    let status = draw.reap(Duration::from_secs(10));
    assert_eq!(status.code(), None, "avatar was killed");
    // Each child got SIGTERM from the kernel when its parent died, and ended in order (writing its
    // results) within issue 8's second. Measured 0.45 s for these dev-profile binaries with the
    // other lifecycle tests on the two cores, 0.21-0.26 s for release ones (3 runs).
    let mut ended_after = vec![None; children.len()];
    while children.iter().any(alive) && t0.elapsed() < Duration::from_secs(1) {
        for (p, t) in children.iter().zip(&mut ended_after) {
            if t.is_none() && !alive(p) {
                *t = Some(t0.elapsed().as_secs_f64());
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    eprintln!("ended after (s): {:?}", children.iter().map(|p| &p.comm).zip(&ended_after).collect::<Vec<_>>());
    // What is left, with its /proc state.
    let left: Vec<String> = children.iter().filter(|p| alive(p)).map(|p| format!("{p:?}: {:?}", stat(p.pid))).collect();
    assert!(
        left.is_empty(),
        "still running {:.1} s after the supervisor was killed: {left:?}",
        t0.elapsed().as_secs_f64()
    );
    eprintln!("supervisor killed: its children were gone after {:.3} s", t0.elapsed().as_secs_f64());
    // Every writer of avatar's stderr is gone: it ends.
    let (_, _, err) = draw.finish(Duration::from_secs(10));
    // They stopped in order: each wrote its results.
    for f in ["sim_summary.json", "rt_control_summary.json"] {
        assert!(out.join(f).is_file(), "{f} missing after the kill:\n{err}");
    }
    // A killed supervisor had no time to write its metrics: the reserved file says so.
    assert_eq!(metrics(&out)["outcome"], "running");

    // The next draw onto the same --out: refused, naming the folder and --force, nothing touched.
    std::fs::write(out.join("left-by-the-killed-run.txt"), "old").unwrap();
    let before = listing(&out);
    let again = Draw::start(&["line", "--config", cfg_s, "--out", out_s], &dir);
    let (status, stdout, err) = again.finish(Duration::from_secs(30));
    assert_eq!(status.code(), Some(2), "{stdout}\n{err}");
    assert!(err.contains(out_s) && err.contains("--force"), "{err}");
    assert!(!stdout.contains("[sim]"), "nothing may start: {stdout}");
    assert_eq!(listing(&out), before, "the refused run changed the old one");

    // With --force it replaces the killed run and succeeds; what the dead supervisor left in
    // shared memory is cleaned up by this start.
    let again = Draw::start(&["line", "--config", cfg_s, "--out", out_s, "--force"], &dir);
    let (status, stdout, err) = again.finish(Duration::from_secs(300));
    assert!(status.success(), "{stdout}\n{err}");
    assert!(!out.join("left-by-the-killed-run.txt").exists(), "--force kept a file of the old run");
    let m = metrics(&out);
    assert_eq!(m["shape"], "line", "{m}");
    assert!(m["tracking_rms_mm"].as_f64().is_some_and(|v| v < 1.0), "{m}");
    assert_eq!(shm_types::ipc::nodes_of_run(&run), (0, 0), "run {run} left nodes behind");
}

#[test]
fn a_supervisor_killed_in_any_phase_leaves_no_child_running_a_second_later() {
    // Issue 8's second, in every phase, not only the drawing's: as the first child is ready (the
    // others still starting), in the calibration, the handshake, the drawing, and at the end
    // (the source over, the pen lifting). A child counts as gone once it has exited: its zombie
    // waits for this machine's init to reap it (this host's reaps orphans about every 2 s), and
    // holds nothing but its process-table entry.
    let dir = scratch("lifecycle-kill-phases");
    let cfg = config(&dir, &[]);
    let cfg_s = cfg.to_str().unwrap();
    let phases = [
        ("start", "sim ready"),
        ("calibration", "phase calibration"),
        ("handshake", "phase handshake"),
        ("drawing", "phase teleoperation"),
        ("end", "the source ended"),
    ];
    let mut gone_after = vec![];
    for (phase, marker) in phases {
        let out = dir.join(format!("run-{phase}"));
        let draw =
            Draw::start(&["line", "--mode", "lockstep", "--config", cfg_s, "--out", out.to_str().unwrap()], &dir);
        draw.wait_for(marker);
        let children = children_of(draw.child.id());
        assert!(!children.is_empty(), "{phase}: no children");
        unsafe { libc::kill(draw.child.id() as libc::pid_t, libc::SIGKILL) };
        let t0 = Instant::now();
        while children.iter().any(alive) && t0.elapsed() < Duration::from_secs(1) {
            std::thread::sleep(Duration::from_millis(5));
        }
        let left: Vec<String> =
            children.iter().filter(|p| alive(p)).map(|p| format!("{p:?}: {:?}", stat(p.pid))).collect();
        assert!(left.is_empty(), "{phase}: still running 1 s after the supervisor was killed: {left:?}");
        gone_after.push((phase, children.len(), t0.elapsed().as_secs_f64()));
        // Everything that shares avatar's output is gone: it ends.
        let _ = draw.finish(Duration::from_secs(10));
    }
    eprintln!("supervisor killed: (phase, children, gone after s) {gone_after:?}");
}

#[test]
fn two_draws_started_at_once_get_their_own_folders_and_complete_metrics() {
    let dir = scratch("lifecycle-two");
    let cfg = config(&dir, &[]);
    let cfg_s = cfg.to_str().unwrap();
    // The default --out: runs/<UTC stamp> under the current folder.
    let a = Draw::start(&["line", "--config", cfg_s], &dir);
    let b = Draw::start(&["line", "--config", cfg_s], &dir);
    let (sa, out_a, err_a) = a.finish(Duration::from_secs(400));
    let (sb, out_b, err_b) = b.finish(Duration::from_secs(400));
    assert!(sa.success(), "{out_a}\n{err_a}");
    assert!(sb.success(), "{out_b}\n{err_b}");
    let folder = |out: &str| -> PathBuf {
        let l = out.lines().find(|l| l.contains("results in ")).unwrap();
        dir.join(l.split("results in ").nth(1).unwrap().trim())
    };
    let (fa, fb) = (folder(&out_a), folder(&out_b));
    eprintln!("two runs at once: {} and {}", fa.display(), fb.display());
    assert_ne!(fa, fb);
    let mut runs: Vec<String> = std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    runs.sort();
    assert_eq!(runs.len(), 2, "{runs:?}");
    for f in [&fa, &fb] {
        assert!(f.starts_with(dir.join("runs")), "{}", f.display());
        let m = metrics(f);
        assert_eq!(m["shape"], "line", "{}: {m}", f.display());
        assert!(m["tracking_rms_mm"].as_f64().is_some_and(|v| v < 1.0), "{}: {m}", f.display());
        // Each log is whole (its own writer, closed at the end).
        let log = std::fs::read(f.join("log.mcap")).unwrap();
        let magic = [0x89, b'M', b'C', b'A', b'P', b'0', b'\r', b'\n'];
        assert!(log.len() > 1000 && log[..8] == magic && log[log.len() - 8..] == magic, "{}", f.display());
    }
}

#[test]
fn a_malformed_recording_is_refused_before_anything_starts_and_leaves_no_run_folder() {
    let dir = scratch("lifecycle-badrec");
    let cfg = config(&dir, &[]);
    let rec = dir.join("some_recording.txt");
    std::fs::write(&rec, "# avatar tablet recording v1\n0.0 0.5 0.5 0.0 1.4 0.7 2\n0.005 0.5 0.5\n").unwrap();
    let o = Command::new(bin("avatar"))
        .args(["draw", rec.to_str().unwrap(), "--config", cfg.to_str().unwrap()])
        .current_dir(&dir)
        .output()
        .unwrap();
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_eq!(o.status.code(), Some(2), "{out}\n{err}");
    assert!(err.contains(rec.to_str().unwrap()) && err.contains("line 3"), "{err}");
    assert!(!out.contains("ready"), "a process started: {out}");
    assert!(!dir.join("runs").exists(), "a run folder was made");
}

/// A tmpfs mounted for one test, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(at: &Path, size: &str) -> Result<Tmpfs, String> {
        std::fs::create_dir_all(at).unwrap();
        let o = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs", at.to_str().unwrap()])
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if !o.status.success() {
            return Err(format!("mount refused: {}", String::from_utf8_lossy(&o.stderr).trim()));
        }
        Ok(Tmpfs(at.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let ok = Command::new("umount").arg(&self.0).status().is_ok_and(|s| s.success());
        if !ok {
            let _ = Command::new("umount").arg("-l").arg(&self.0).status();
        }
    }
}

#[test]
fn a_full_disk_names_the_file_stops_in_order_and_keeps_the_metrics() {
    let dir = scratch("lifecycle-full");
    let cfg = config(&dir, &[]);
    // Room for the start, not for the whole log of a drawing (about 23 MB for this circle).
    // The suite runs as root (as `.ci/run` and the README's test command do, on the machine
    // tools/setup.sh prepared): a mount that fails here is a failure, not a pass that checked
    // nothing.
    let fs = Tmpfs::mount(&dir.join("full"), "8m").unwrap_or_else(|e| {
        panic!("a full disk needs a small tmpfs, and mounting one failed (run the suite as root): {e}")
    });
    let out = fs.0.join("run");
    let draw = Draw::start(&["circle", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()], &dir);
    let (status, stdout, err) = draw.finish(Duration::from_secs(300));
    eprintln!("full disk: {}", err.lines().filter(|l| l.starts_with("avatar")).collect::<Vec<_>>().join("\n"));
    assert_eq!(status.code(), Some(2), "{stdout}\n{err}");
    let last = err.lines().rev().find(|l| l.starts_with("avatar: ")).unwrap_or_default();
    assert!(last.contains("log.mcap") && last.contains("No space left"), "{last}\n{err}");
    // The reservation kept the metrics' place: the file is whole and says how the run ended.
    let m = metrics(&out);
    assert_ne!(m["outcome"], "running", "{m}");
    assert!(m.to_string().contains("log.mcap"), "{m}");
    // Every process ended: nothing of the run holds the file system.
    drop(fs);
}

#[test]
fn a_child_whose_supervisor_is_gone_exits_at_once() {
    let dir = scratch("lifecycle-orphan");
    let cfg = config(&dir, &[]);
    for name in ["sim", "rt-control", "planner", "tablet-io"] {
        // Pid 1 is never the test's child's parent: as if the supervisor had died before the
        // child's death signal was set.
        let o = Command::new(bin(name))
            .args(["--config", cfg.to_str().unwrap()])
            .env(avatar_core::lifecycle::SUPERVISOR_PID_ENV, "1")
            .env(shm_types::services::RUN_ID_ENV, run_id("orphan"))
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(&format!("{name}: its supervisor (pid 1) is gone")), "{name}: {err}");
        assert!(!String::from_utf8_lossy(&o.stdout).contains("ready"), "{name} started anyway");
    }
}

#[test]
fn the_simulator_ends_by_itself_when_its_controller_is_gone() {
    for mode in ["lockstep", "realtime"] {
        // A run capped at 600 s of simulated time, of which the controller serves 0.2 s.
        let run = SimRun::start(&format!("lifecycle-silent-{mode}"), &[], "600", &["--mode", mode]);
        let SimRun { dir, mut sim, mut ctl, .. } = run;
        let mut law = hold_law(q_start());
        ctl.serve(Duration::from_secs(5), |s| if s.tick < 200 { law(s) } else { None });
        // The controller goes away (its process ends: its publisher is gone).
        drop(ctl);
        let t0 = Instant::now();
        assert!(sim.wait(Duration::from_secs(25)).success(), "the simulator did not end in order");
        let s = tests::summary(&dir);
        eprintln!("{mode}: the simulator ended {:.1} s after its controller fell silent", t0.elapsed().as_secs_f64());
        assert_eq!(s["arms"][0]["stop_reason"], "communication_constraints_violation", "{s}");
        assert!(s["ticks"].as_u64().unwrap() < 600_000, "{s}");
    }
}

#[test]
fn tablet_io_ends_by_itself_when_the_robot_side_is_gone() {
    let dir = scratch("lifecycle-tablet");
    let cfg = config(&dir, &[]);
    for mode in ["lockstep", "realtime"] {
        let id = run_id("lifecycle-tablet");
        let mut tablet = Proc::start(
            &bin("tablet-io"),
            &["--config", cfg.to_str().unwrap(), "--mode", mode],
            &id,
            "tablet-io ready",
        );
        {
            // A robot that publishes a few ticks and dies.
            let ipc = Ipc::new(&id, "fake-robot").unwrap();
            let mut states = ipc.writer(&ROBOT_STATE).unwrap();
            for tick in 0..50 {
                states.send(RobotState { tick, time_ns: tick * 1_000_000, ..Default::default() }).unwrap();
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        let t0 = Instant::now();
        // Without a peer it would publish pen targets for ever (no --duration-s).
        let status = tablet.wait(Duration::from_secs(30));
        eprintln!("{mode}: tablet-io ended {:.1} s after the robot side went away", t0.elapsed().as_secs_f64());
        assert!(status.success(), "{status}");
        // Every line it wrote, up to the pipe's end (the reader thread may still hold the last
        // one when the exit is seen).
        let lines: Vec<String> =
            std::iter::from_fn(|| tablet.lines.recv_timeout(Duration::from_secs(5)).ok()).collect();
        assert!(lines.iter().any(|l| l.starts_with("tablet-io done")), "{lines:?}");
    }
}

/// A controller told to stop (SIGTERM: the supervisor ending a run) ends its control session as
/// libfranka does when a motion finishes: it answers one more state with both arms disabled, and
/// the robot brakes and goes idle. Without that the simulator counted the commands that stopped
/// coming and, after 20, stopped both arms with communication_constraints_violation: every
/// completed realtime run read as a stop in `sim_summary.json`.
#[test]
fn a_controller_that_is_stopped_ends_its_session_and_the_arms_brake_idle() {
    let dir = scratch("lifecycle-end-session");
    let cfg = config(&dir, &[]);
    for mode in ["lockstep", "realtime"] {
        let id = run_id("lifecycle-end-session");
        let out = dir.join(mode);
        let args = ["--config", cfg.to_str().unwrap(), "--mode", mode, "--out", out.to_str().unwrap()];
        let mut sim = Proc::start(&bin("sim"), &[&args[..], &["--duration-s", "600"]].concat(), &id, "sim ready");
        let mut rtc = Proc::start(&bin("rt-control"), &args, &id, "rt-control ready");
        std::thread::sleep(Duration::from_millis(1500));
        rtc.signal(libc::SIGTERM);
        assert!(rtc.wait(Duration::from_secs(10)).success(), "{mode}: rt-control did not end in order");
        // The simulator ends by itself once its controller is gone.
        assert!(sim.wait(Duration::from_secs(30)).success(), "{mode}: the simulator did not end in order");
        let s = tests::summary(&out);
        for arm in 0..2 {
            assert_eq!(s["arms"][arm]["mode"], "idle", "{mode}: {s}");
            assert_eq!(s["arms"][arm]["stop_reason"], "none", "{mode}: {s}");
        }
        // (In lockstep without tablet-io each pen target is waited for until it times out.)
        assert!(s["ticks"].as_u64().unwrap() > 100, "{mode}: {s}");
    }
}
