//! The `sim` process under the robot contract, over real shared memory.

use std::time::Duration;

use shm_types::{RobotMode, RobotState, StopReason, WireBytes};
use tests::{Controller, Proc, SimRun, bin, config, hold_law, q_start, run_id, scratch};

/// One lockstep run of `seconds` with the test controller; returns the run folder and every state
/// the simulator published.
fn lockstep_run(tag: &str, seconds: &str) -> (std::path::PathBuf, Vec<RobotState>) {
    let mut run = SimRun::start(tag, &[], seconds, &[]);
    let seen = run.ctl.serve(Duration::from_secs(5), hold_law(q_start()));
    let (_, states) = run.finish_recorded(seen);
    assert!(states.len() > 1000, "saw {} states", states.len());
    (run.dir.clone(), states)
}

#[test]
fn two_lockstep_runs_with_the_same_inputs_give_identical_state_logs() {
    let (a, sa) = lockstep_run("det-a", "1.5");
    let (b, sb) = lockstep_run("det-b", "1.5");
    assert_eq!(sa.len(), 1501);
    // The arm really moved (the law excites it), every tick was answered in time ...
    let moved = sa.iter().map(|s| (s.arms[0].q[0] - sa[0].arms[0].q[0]).abs()).fold(0.0, f64::max);
    assert!(moved > 0.05, "joint 1 moved only {moved} rad");
    let last = sa.last().unwrap();
    assert_eq!(last.arms[0].robot_mode(), RobotMode::Move);
    assert_eq!(last.arms[0].lost_commands, 0);
    // ... and the two runs agree bit for bit (after the header's send time).
    let header = size_of::<shm_types::Header>();
    for (k, (x, y)) in sa.iter().zip(&sb).enumerate() {
        assert!(x.wire_bytes()[header..] == y.wire_bytes()[header..], "runs differ at tick {k}");
    }
    assert_eq!(std::fs::read(a.join("ink.png")).unwrap(), std::fs::read(b.join("ink.png")).unwrap());
}

#[test]
fn lockstep_counts_a_dead_controller_and_stops_the_arm() {
    let mut run = SimRun::start(
        "lockstep_counts_a_dead_c",
        &[
            ("lockstep_timeout_ms = 2000", "lockstep_timeout_ms = 100"),
            ("lockstep_wait_ms = 1500", "lockstep_wait_ms = 50"),
            ("lockstep_wait_ms = 1000", "lockstep_wait_ms = 20"),
        ],
        "1.0",
        &[],
    );
    let mut law = hold_law(q_start());
    // Answer 300 ticks, then fall silent as a crashed controller would.
    let seen = run.ctl.serve(Duration::from_secs(5), |s| if s.tick < 300 { law(s) } else { None });
    assert_eq!(seen.last().unwrap().tick, 300);
    let (s, log) = run.finish_recorded(seen);
    let drawing = &s["arms"][0];
    assert_eq!(drawing["stop_reason"], "communication_constraints_violation", "{s}");
    assert_eq!(drawing["lost_commands"], 21);
    assert_eq!(s["ticks"], 1000);
    let stop_tick = log.iter().position(|x| x.arms[0].robot_mode() == RobotMode::Stopped).unwrap();
    assert_eq!(stop_tick, 301 + 20, "stopped at tick {stop_tick}");
    // Braked from then on.
    assert!(log[stop_tick..].windows(2).all(|w| w[0].arms[0].q == w[1].arms[0].q));
}

#[test]
fn realtime_mode_reuses_the_last_command_counts_losses_and_stops_after_twenty_in_a_row() {
    let mut run = SimRun::start("realtime_mode_reuses_the", &[], "1.0", &["--mode", "realtime"]);
    let mut law = hold_law(q_start());
    let seen = run.ctl.serve(Duration::from_secs(5), |s| if s.tick < 400 { law(s) } else { None });
    assert!(seen.len() >= 300);
    let s = run.finish();
    assert_eq!(s["mode"], "realtime");
    // The realtime tick, counted while it ran, allocated nothing outside iceoryx2's sends.
    assert!(s["ticks_counted"].as_u64().unwrap() >= 800, "{s}");
    assert_eq!(s["tick_allocations"], 0, "{s}");
    assert_eq!(s["arms"][0]["stop_reason"], "communication_constraints_violation", "{s}");
    assert!(s["arms"][0]["lost_commands"].as_u64().unwrap() >= 21, "{s}");
    assert!(s["wakeup_latency_us"]["count"].as_u64().unwrap() >= 999);
    // The camera arm was commanded too and stops for the same reason.
    assert_eq!(s["arms"][1]["stop_reason"], "communication_constraints_violation");
}

/// The simulator's own stall (its CPU taken for 60 ms, here by SIGSTOP; on this machine the
/// hypervisor does it) is not the controller's fault: the missed ticks are caught up back to back,
/// but each still gives the controller time to answer, so a controller that answers every state
/// in 0.3 ms loses no command to it and the arm is not stopped. Without that, every caught-up tick
/// counted lost and the stall stopped the arm (communication_constraints_violation).
#[test]
fn a_stall_of_the_simulator_itself_costs_the_controller_no_command() {
    let mut run = SimRun::start("a_stall_of_the_simulator", &[], "1.0", &["--mode", "realtime"]);
    let pid = run.sim.child.id() as libc::pid_t;
    let stall = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(400));
        // SAFETY: kill(2) on the test's own child.
        unsafe { libc::kill(pid, libc::SIGSTOP) };
        std::thread::sleep(Duration::from_millis(60));
        unsafe { libc::kill(pid, libc::SIGCONT) };
    });
    // A controller that takes 0.3 ms to answer, as a real one may (wake-up, compute): it keeps up
    // with a 1 ms tick, not with ticks that leave it no time.
    let mut law = hold_law(q_start());
    run.ctl.serve(Duration::from_secs(5), |s| {
        std::thread::sleep(Duration::from_micros(300));
        law(s)
    });
    stall.join().unwrap();
    let s = run.finish();
    // The stall's 60 caught-up ticks back to back did not count lost: counted, they were 20 in a
    // row and stopped the arm (communication_constraints_violation). What else was lost was lost
    // to the machine's wake-up noise, whose count depends on the load, not on the product (a few
    // here when quiet; 248 and 260 under stress-ng on both cores, with none 20 in a row), so it is
    // printed, not bounded.
    assert_eq!(s["arms"][0]["stop_reason"], "none", "{s}");
    assert!(s["caught_up_ticks"].as_u64().unwrap() >= 50, "{s}");
    eprintln!(
        "sim stalled 60 ms: {} ticks caught up, {} commands lost",
        s["caught_up_ticks"], s["arms"][0]["lost_commands"]
    );
}

#[test]
fn a_nan_command_stops_the_arm_with_its_reason_and_the_run_completes() {
    let mut run = SimRun::start("a_nan_command_stops_the_", &[], "0.5", &[]);
    let mut law = hold_law(q_start());
    let seen = run.ctl.serve(Duration::from_secs(5), |s| {
        let mut c = law(s)?;
        if s.tick == 100 {
            c.tau_d[0][4] = f64::NAN;
        }
        Some(c)
    });
    let (s, log) = run.finish_recorded(seen);
    assert_eq!(s["arms"][0]["stop_reason"], "non_finite_command");
    assert_eq!(s["arms"][1]["mode"], "move", "the camera arm carries on");
    assert!(log.iter().all(|x| x.arms[0].q.iter().chain(&x.arms[0].tau_c).all(|v| v.is_finite())));
    assert_eq!(StopReason::from_u32(log.last().unwrap().arms[0].stop_reason), Some(StopReason::NonFiniteCommand));
}

#[test]
fn a_malformed_enabled_flag_is_rejected_and_counted() {
    let mut run = SimRun::start(
        "a_malformed_enabled_flag",
        &[
            ("lockstep_timeout_ms = 2000", "lockstep_timeout_ms = 50"),
            ("lockstep_wait_ms = 1500", "lockstep_wait_ms = 25"),
            ("lockstep_wait_ms = 1000", "lockstep_wait_ms = 20"),
        ],
        "0.3",
        &[],
    );
    let mut law = hold_law(q_start());
    run.ctl.serve(Duration::from_secs(5), |s| {
        let mut c = law(s)?;
        if s.tick == 50 {
            c.enabled[0] = 7;
        }
        Some(c)
    });
    let s = run.finish();
    assert_eq!(s["rejected_commands"], 1, "{s}");
    assert_eq!(s["arms"][0]["lost_commands"], 1);
    assert_eq!(s["arms"][0]["mode"], "move");
}

#[test]
fn a_bad_config_stops_the_start_naming_the_key() {
    let dir = scratch("badcfg");
    let cfg = config(&dir, &[("stiffness_n_per_m = 2000.0", "stiffness_n_per_m = -1.0")]);
    let out = std::process::Command::new(bin("sim"))
        .args(["--config", cfg.to_str().unwrap(), "--controller", "none"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("scene.pen.spring.stiffness_n_per_m"), "{err}");
    let out = std::process::Command::new(bin("sim"))
        .args(["--config", cfg.to_str().unwrap(), "--duration-s", "-3"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--duration-s"));
}

#[test]
fn a_killed_simulator_leaves_nothing_a_new_one_cannot_reuse() {
    let dir = scratch("kill");
    let cfg = config(&dir, &[]);
    let id = run_id("kill");
    let args = [
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--duration-s",
        "30",
        "--mode",
        "realtime",
        "--controller",
        "none",
    ];
    let mut sim = Proc::start(&bin("sim"), &args, &id, "sim ready");
    sim.signal(libc::SIGKILL);
    assert!(!sim.wait(Duration::from_secs(10)).success());
    // Another stack on this machine may run its own cleanup at any moment, so count this run's
    // nodes rather than what this call removed.
    let (_, failed) = shm_types::ipc::cleanup_dead_nodes();
    assert_eq!(failed, 0);
    assert_eq!(shm_types::ipc::nodes_of_run(&id), (0, 0), "the killed sim's node is still registered");
    // The same run's services open again and work.
    let mut sim = Proc::start(&bin("sim"), &args, &id, "sim ready");
    let mut ctl = Controller::connect(&id);
    assert!(ctl.next_state(Duration::from_secs(5)).is_some());
    assert_eq!(shm_types::ipc::nodes_of_run(&id), (2, 0), "the new sim and this test's controller");
    sim.signal(libc::SIGTERM);
    assert!(sim.wait(Duration::from_secs(10)).success(), "SIGTERM ends the run in order");
    // It wrote its results on the way out.
    assert!(dir.join("sim_summary.json").is_file());
}
