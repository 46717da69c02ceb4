//! Harness for the integration tests: finding the built binaries, a per-test configuration and
//! run id, starting processes and waiting for their ready line, and a controller that speaks
//! the robot contract from the test process over iceoryx2 (the test is the controller; the
//! simulator under test is the real `sim` binary).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

pub mod cdp;

use avatar_core::record_batch::{self, Digest};
use shm_types::ipc::{Ipc, Reader, Writer};
use shm_types::services::{ROBOT_STATE, RUN_ID_ENV, TORQUE_COMMAND};
use shm_types::{RobotState, TorqueCommand, WireBytes};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// A binary of this workspace, built in the same profile as the running test
/// (`target/<profile>/deps/<test>` -> `target/<profile>/<name>`).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let p = exe.parent().unwrap().parent().unwrap().join(name);
    assert!(p.is_file(), "{} is not built (run the tests with `cargo test --workspace`)", p.display());
    p
}

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A run id no other test (or stack) uses: its services never cross another's.
pub fn run_id(tag: &str) -> String {
    format!("test-{tag}-{}-{}", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed))
}

/// A scratch folder for one test, `target/test-runs/<run id>`. A drawing run leaves about 80 MB
/// there; the folders that earlier test processes left for the same tag are removed first, so a
/// failing test's results stay for inspection until it runs again and repeated runs do not fill
/// the disk.
pub fn scratch(tag: &str) -> PathBuf {
    let base = root().join("target/test-runs");
    remove_earlier_runs(&base, tag);
    let d = base.join(run_id(tag));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Removes `base/test-<tag>-<pid>-<n>` folders whose process is gone.
fn remove_earlier_runs(base: &Path, tag: &str) {
    let prefix = format!("test-{tag}-");
    let Ok(entries) = std::fs::read_dir(base) else { return };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some((pid, n)) = name.strip_prefix(&prefix).and_then(|rest| rest.split_once('-')) else { continue };
        let (Ok(pid), Ok(_)) = (pid.parse::<u32>(), n.parse::<u32>()) else { continue };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// A copy of `config/avatar.toml` in `dir` with absolute paths, no real-time scheduling (tests
/// run side by side on two cores), and `edits` applied as (exact text, replacement) pairs.
pub fn config(dir: &Path, edits: &[(&str, &str)]) -> PathBuf {
    config_with(dir, edits, true)
}

/// [`config`] with the shipped cores and priorities kept (SCHED_FIFO as root in realtime): for a
/// bench that runs one stack alone, as a user would.
pub fn config_as_shipped(dir: &Path, edits: &[(&str, &str)]) -> PathBuf {
    config_with(dir, edits, false)
}

fn config_with(dir: &Path, edits: &[(&str, &str)], unpinned: bool) -> PathBuf {
    let mut text = std::fs::read_to_string(root().join("config/avatar.toml")).unwrap();
    let assets = root().join("robot-model/assets");
    let paths = [
        (
            "\"../robot-model/assets/avatar_panda/urdf/panda.urdf\"",
            format!("\"{}\"", assets.join("avatar_panda/urdf/panda.urdf").display()),
        ),
        ("[\"../robot-model/assets\"]", format!("[\"{}\"]", assets.display())),
    ];
    // Every process of the test stack runs SCHED_OTHER and unpinned (all occurrences).
    let processes = [("core = 0 ", "core = -1 ".to_string()), ("priority = 80 ", "priority = 0 ".to_string())];
    let crowded = [
        // Many stacks share two cores in a test run: a planner can be starved for a quarter of a
        // second, so rt-control waits longer for a camera frame before it goes on without it.
        ("lockstep_wait_ms = 250 ", "lockstep_wait_ms = 1000 ".to_string()),
        // The camera renders and encodes a small view: dozens of stacks share two cores.
        ("resolution = [1280, 720]", "resolution = [320, 180]".to_string()),
        // ... so the readable view's thresholds, in px/mm of that view, scale with it (a quarter
        // of 720p's): the same angular resolution, the same choices.
        ("saturation_px_per_mm = 2.0 ", "saturation_px_per_mm = 0.5 ".to_string()),
        ("legible_px_per_mm = 1.0 ", "legible_px_per_mm = 0.25 ".to_string()),
    ];
    let all = paths.iter().chain(unpinned.then_some(&processes).into_iter().flatten()).chain(&crowded);
    for (from, to) in all.map(|(f, t)| (*f, t.as_str())) {
        assert!(text.contains(from), "config/avatar.toml no longer contains {from:?}");
        text = text.replace(from, to);
    }
    if unpinned {
        text = text.replace("core = 1\n", "core = -1\n").replace("core = 1 ", "core = -1 ");
    }
    for (from, to) in edits.iter().copied() {
        assert!(text.contains(from), "config/avatar.toml no longer contains {from:?}");
        text = text.replacen(from, to, 1);
    }
    let path = dir.join("avatar.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Waits for `child` to exit and reaps it, failing the test if it still runs after `limit`.
pub fn wait_exit(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(t0.elapsed() < limit, "process {} still running after {limit:?}", child.id());
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A started process whose ready line was seen; killed and reaped on drop if still running.
pub struct Proc {
    /// The child.
    pub child: Child,
    /// Lines it printed after the ready line.
    pub lines: std::sync::mpsc::Receiver<String>,
}

impl Proc {
    /// Starts `exe args` with `AVATAR_RUN_ID=run_id` and waits for a stdout line starting with
    /// `ready_prefix`.
    pub fn start(exe: &Path, args: &[&str], run_id: &str, ready_prefix: &str) -> Proc {
        let mut child = Command::new(exe)
            .args(args)
            .env(RUN_ID_ENV, run_id)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let out = child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for l in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        let t0 = Instant::now();
        loop {
            match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(l) if l.starts_with(ready_prefix) => break,
                Ok(_) => {}
                Err(_) => {
                    if let Ok(Some(s)) = child.try_wait() {
                        panic!("{} exited before it was ready: {s}", exe.display());
                    }
                    assert!(t0.elapsed() < Duration::from_secs(30), "{} not ready after 30 s", exe.display());
                }
            }
        }
        Proc { child, lines: rx }
    }

    /// Waits for the process to exit (at most `limit`), returning its status.
    pub fn wait(&mut self, limit: Duration) -> std::process::ExitStatus {
        wait_exit(&mut self.child, limit)
    }

    /// Sends a signal.
    pub fn signal(&self, sig: i32) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.child.id() as libc::pid_t, sig) };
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

/// A controller in the test process: answers robot states with torque commands.
pub struct Controller {
    _ipc: Ipc,
    states: Reader<RobotState>,
    commands: Writer<TorqueCommand>,
}

impl Controller {
    /// Connects to the stack `run_id`.
    pub fn connect(run_id: &str) -> Controller {
        let ipc = Ipc::new(run_id, "test-controller").unwrap();
        let states = ipc.reader(&ROBOT_STATE).unwrap();
        let commands = ipc.writer(&TORQUE_COMMAND).unwrap();
        Controller { _ipc: ipc, states, commands }
    }

    /// The next state (oldest first), waiting at most `timeout`.
    pub fn next_state(&mut self, timeout: Duration) -> Option<RobotState> {
        self.states.wait_for(timeout, Duration::from_micros(200), |_| true)
    }

    /// Sends a command.
    pub fn send(&mut self, c: TorqueCommand) {
        self.commands.send(c).unwrap();
    }

    /// Every state still to come, until none came for `idle` (the simulator's end).
    pub fn drain(&mut self, idle: Duration) -> Vec<RobotState> {
        std::iter::from_fn(|| self.next_state(idle)).collect()
    }

    /// Answers every state with `law(state)` until `stop(state)` or no state came for `idle`.
    /// Returns the states seen.
    pub fn serve(
        &mut self,
        idle: Duration,
        mut law: impl FnMut(&RobotState) -> Option<TorqueCommand>,
    ) -> Vec<RobotState> {
        let mut seen = Vec::new();
        while let Some(s) = self.next_state(idle) {
            seen.push(s);
            match law(&s) {
                Some(c) => self.send(c),
                None => break,
            }
        }
        seen
    }
}

/// A joint-space PD law holding `q_hold` on both arms, with a small excitation on the drawing
/// arm so that the run exercises the dynamics. A function of the state only: deterministic.
pub fn hold_law(q_hold: [[f64; 7]; 2]) -> impl FnMut(&RobotState) -> Option<TorqueCommand> {
    move |s: &RobotState| {
        let k = [60.0, 60.0, 60.0, 60.0, 25.0, 15.0, 5.0];
        let d = [8.0, 8.0, 8.0, 8.0, 3.0, 2.0, 1.0];
        let mut c = TorqueCommand { tick: s.tick, enabled: [1, 1], ..Default::default() };
        let t = s.time_ns as f64 * 1e-9;
        for (arm, (tau, q_hold)) in c.tau_d.iter_mut().zip(&q_hold).enumerate() {
            let state = &s.arms[arm];
            for j in 0..7 {
                let target = q_hold[j] + if arm == 0 { 0.2 * (2.0 * t + j as f64).sin() } else { 0.0 };
                tau[j] = k[j] * (target - state.q[j]) - d[j] * state.dq[j];
            }
        }
        Some(c)
    }
}

/// A `sim` started for one test, with the test's controller connected to it.
pub struct SimRun {
    /// The run folder (config, results).
    pub dir: PathBuf,
    /// The run id (service prefix).
    pub id: String,
    /// The simulator process.
    pub sim: Proc,
    /// The controller in the test process.
    pub ctl: Controller,
}

impl SimRun {
    /// Starts `sim` for `seconds` of simulated time with the config `edits` and `extra` arguments,
    /// waits for it to be ready and connects a controller.
    pub fn start(tag: &str, edits: &[(&str, &str)], seconds: &str, extra: &[&str]) -> SimRun {
        let dir = scratch(tag);
        let cfg = config(&dir, edits);
        let id = run_id(tag);
        let (cfg, out) = (cfg.display().to_string(), dir.display().to_string());
        let mut args = vec!["--config", &cfg, "--out", &out, "--duration-s", seconds];
        args.extend_from_slice(extra);
        let sim = Proc::start(&bin("sim"), &args, &id, "sim ready");
        let ctl = Controller::connect(&id);
        SimRun { dir, id, sim, ctl }
    }

    /// Waits for the simulator to finish its run successfully and returns its summary.
    pub fn finish(&mut self) -> serde_json::Value {
        let status = self.sim.wait(Duration::from_secs(60));
        assert!(status.success(), "sim {status}");
        summary(&self.dir)
    }

    /// [`finish`](Self::finish), first taking the states the controller has not yet read after
    /// `seen` (those it answered); checks that together they are every state the simulator
    /// published, and returns them with the summary.
    pub fn finish_recorded(&mut self, mut seen: Vec<RobotState>) -> (serde_json::Value, Vec<RobotState>) {
        seen.extend(self.ctl.drain(Duration::from_secs(1)));
        let s = self.finish();
        assert_all_published(&seen, &s);
        (s, seen)
    }
}

/// Every record of `topic` in a run's `log.mcap`, in order, read back with the `mcap` crate's
/// reader (each message a batch of records, `avatar_core::record_batch`).
pub fn log_records<T: WireBytes>(log: &Path, topic: &str) -> Vec<T> {
    let bytes = std::fs::read(log).unwrap_or_else(|e| panic!("{}: {e}", log.display()));
    let mut out = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap_or_else(|e| panic!("{}: {e}", log.display()));
        if msg.channel.topic != topic {
            continue;
        }
        assert_eq!(msg.channel.message_encoding, record_batch::ENCODING, "{topic}");
        record_batch::decode(&msg.data, size_of::<T>(), |r| out.push(T::from_wire_bytes(r).unwrap()))
            .unwrap_or_else(|e| panic!("{}: {topic}: {e}", log.display()));
    }
    out
}

/// Asserts that `states` are every state the simulator published in the run, in order and bit
/// for bit (their count and digest, headers aside, as in its `sim_summary.json`).
pub fn assert_all_published(states: &[RobotState], sim_summary: &serde_json::Value) {
    let mut d = Digest::default();
    states.iter().for_each(|s| d.add_message(s));
    let published = &sim_summary["states_published"];
    assert_eq!(published["count"], d.count(), "states seen vs published");
    assert_eq!(published["digest"], d.hex(), "the states differ from what the simulator published");
}

/// Reads a run's `sim_summary.json`.
pub fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("sim_summary.json")).unwrap()).unwrap()
}

/// The drawing and camera arms' start configurations from the shipped config.
pub fn q_start() -> [[f64; 7]; 2] {
    let c = avatar_core::config::Config::load(&root().join("config/avatar.toml")).unwrap();
    [c.scene.drawing_arm.q_start, c.scene.camera_arm.q_start]
}

/// The pid of `parent`'s child process named `name` (its `comm`, from /proc), if there is one.
pub fn child_pid(parent: u32, name: &str) -> Option<i32> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { continue };
        // pid (comm) state ppid ...
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else { continue };
        let ppid: u32 = stat[close + 2..].split_whitespace().nth(1).and_then(|p| p.parse().ok()).unwrap_or(0);
        if ppid == parent && &stat[open + 1..close] == name {
            return Some(pid);
        }
    }
    None
}

/// `avatar draw` started with its output read in threads: every line of stdout and stderr goes
/// to `lines` (stderr prefixed `E `), and the whole of both to `all` once the process ends.
pub struct Draw {
    pub child: Child,
    lines: std::sync::mpsc::Receiver<String>,
    readers: Vec<std::thread::JoinHandle<String>>,
}

impl Draw {
    /// Starts `avatar draw ARGS` in `cwd`.
    pub fn start(args: &[&str], cwd: &Path) -> Draw {
        Self::start_command("draw", args, cwd)
    }

    /// Starts `avatar COMMAND ARGS` in `cwd` (`draw`, `console`).
    pub fn start_command(command: &str, args: &[&str], cwd: &Path) -> Draw {
        let mut child = Command::new(bin("avatar"))
            .arg(command)
            .args(args)
            .current_dir(cwd)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (tx, lines) = std::sync::mpsc::channel();
        let mut readers = Vec::new();
        let out: Box<dyn std::io::Read + Send> = Box::new(child.stdout.take().unwrap());
        let err: Box<dyn std::io::Read + Send> = Box::new(child.stderr.take().unwrap());
        for (prefix, stream) in [("", out), ("E ", err)] {
            let tx = tx.clone();
            readers.push(std::thread::spawn(move || {
                let mut all = String::new();
                for l in BufReader::new(stream).lines().map_while(Result::ok) {
                    let _ = tx.send(format!("{prefix}{l}"));
                    all.push_str(&l);
                    all.push('\n');
                }
                all
            }));
        }
        Draw { child, lines, readers }
    }

    /// Waits (at most 120 s) for a line containing `needle`.
    pub fn wait_for(&self, needle: &str) -> String {
        let t0 = Instant::now();
        loop {
            match self.lines.recv_timeout(Duration::from_millis(100)) {
                Ok(l) if l.contains(needle) => return l,
                Ok(_) => {}
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => panic!("avatar ended before {needle:?}"),
                Err(_) => assert!(t0.elapsed() < Duration::from_secs(120), "no {needle:?} after 120 s"),
            }
        }
    }

    /// Waits for avatar itself to end (at most `limit`) and reaps it.
    pub fn reap(&mut self, limit: Duration) -> std::process::ExitStatus {
        wait_exit(&mut self.child, limit)
    }

    /// Waits for the end (at most `limit`) and returns the status, stdout and stderr (once every
    /// process that shares them has closed them).
    pub fn finish(mut self, limit: Duration) -> (std::process::ExitStatus, String, String) {
        let status = self.reap(limit);
        let err = self.readers.pop().unwrap().join().unwrap();
        let out = self.readers.pop().unwrap().join().unwrap();
        (status, out, err)
    }
}

impl Drop for Draw {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
