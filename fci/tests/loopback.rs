//! FciRobot against ArmServer on loopback, with the toy arm at 1 kHz in a thread.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use fci::toy::{PANDA_READY, ToyArm};
use fci::{ArmServer, ArmStatus, FciError, FciRobot, libfranka_urdf};

struct Arm {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<ArmStatus>>,
}

impl Arm {
    fn spawn(max_lost: u32) -> Arm {
        let mut server =
            ArmServer::bind("127.0.0.1:0".parse().unwrap(), libfranka_urdf(include_str!("data/panda.urdf"))).unwrap();
        server.set_max_lost_commands(max_lost);
        let addr = server.local_addr();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut arm = ToyArm::new(PANDA_READY);
            let mut deadline = Instant::now();
            while !flag.load(Ordering::Relaxed) {
                deadline += Duration::from_millis(1);
                server.poll();
                server.publish(&arm.measured()).unwrap();
                server.receive_until(deadline);
                arm.step(server.setpoint());
                if let Some(d) = deadline.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
            }
            server.status()
        });
        Arm { addr, stop, thread: Some(thread) }
    }

    fn finish(mut self) -> ArmStatus {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap()
    }
}

fn pd(q: &[f64; 7], dq: &[f64; 7], target: &[f64; 7]) -> [f64; 7] {
    std::array::from_fn(|i| 25.0 * (target[i] - q[i]) - 8.0 * dq[i])
}

#[test]
fn torque_pd_reaches_target_and_finishes() {
    let arm = Arm::spawn(500); // not a real-time machine: tolerate stalls in this test
    let mut robot = FciRobot::connect(arm.addr, Duration::from_secs(1)).unwrap();
    assert_eq!(robot.server_version(), 10);
    let urdf = robot.robot_model().unwrap();
    assert!(urdf.contains("position_based_velocity_limits") && urdf.contains("<link name=\"link8\"/>"));
    robot.set_collision_behavior([20.0; 7], [40.0; 7], [20.0; 6], [40.0; 6]).unwrap();
    robot.set_joint_impedance([3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0]).unwrap();
    let start = robot.state().q;
    let target: [f64; 7] = std::array::from_fn(|i| start[i] + if i % 2 == 0 { 0.1 } else { -0.1 });
    robot.start_torque_control().unwrap();
    let nan = [0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0];
    let err = robot.send_torque(&nan).unwrap_err();
    assert!(err.to_string().contains("joint 3"), "{err}");
    let mut tau = [0.0; 7];
    for _ in 0..2000 {
        let s = robot.next_state(Duration::from_millis(200)).unwrap();
        tau = pd(&s.q, &s.dq, &target);
        assert_eq!(s.tau_J_d.len(), 7);
        robot.send_torque(&tau).unwrap();
    }
    robot.finish(&tau).unwrap();
    let q = robot.state().q;
    for i in 0..7 {
        assert!((q[i] - target[i]).abs() < 0.01, "joint {} at {} not near {}", i + 1, q[i], target[i]);
    }
    let c = robot.counters();
    drop(robot);
    std::thread::sleep(Duration::from_millis(20));
    let st = arm.finish();
    eprintln!("client {c:?}\nserver {st:?}");
    assert!(c.commands_sent >= 2000 && c.states_received > 2000);
    assert!(st.commands_received <= c.commands_sent);
    assert!(st.commands_received + st.commands_late <= c.commands_sent);
    assert!(st.states_sent >= c.states_received + c.states_skipped);
    assert!(st.commands_received >= 1000, "most commands should be on time: {st:?}");
}

#[test]
fn communication_reflex_then_recovery() {
    let arm = Arm::spawn(fci::server::MAX_LOST_COMMANDS);
    let mut robot = FciRobot::connect(arm.addr, Duration::from_secs(1)).unwrap();
    robot.start_torque_control().unwrap();
    for _ in 0..100 {
        robot.next_state(Duration::from_millis(200)).unwrap();
        robot.send_torque(&[0.0; 7]).unwrap();
    }
    // 20 lost commands in a row trip the reflex; sleep well past that so that a stalled server
    // thread on a loaded machine still counts 20 of its own ticks without a command.
    std::thread::sleep(Duration::from_millis(150));
    let err = (0..1000)
        .find_map(|_| match robot.next_state(Duration::from_millis(200)) {
            Ok(_) => robot.send_torque(&[0.0; 7]).err(),
            Err(e) => Some(e),
        })
        .expect("a reflex after 150 ms without commands");
    assert!(matches!(err, FciError::Reflex { .. }), "{err}");
    assert!(err.to_string().contains("motion aborted by reflex: communication_constraints_violation"), "{err}");
    assert!(matches!(robot.start_torque_control(), Err(FciError::Rejected { command: "Move", .. })));
    robot.automatic_error_recovery().unwrap();
    robot.next_state(Duration::from_millis(200)).unwrap();
    robot.start_torque_control().unwrap();
    for _ in 0..200 {
        robot.next_state(Duration::from_millis(200)).unwrap();
        robot.send_torque(&[0.1; 7]).unwrap();
    }
    robot.finish(&[0.0; 7]).unwrap();
    drop(robot);
    arm.finish();
}

#[test]
fn wrong_version_is_refused_with_version_10() {
    let arm = Arm::spawn(20);
    let mut tcp = TcpStream::connect(arm.addr).unwrap();
    tcp.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let mut msg = Vec::new();
    for v in [0u32, 0, 16] {
        msg.extend_from_slice(&v.to_le_bytes());
    }
    msg.extend_from_slice(&9u16.to_le_bytes());
    msg.extend_from_slice(&5555u16.to_le_bytes());
    tcp.write_all(&msg).unwrap();
    let mut resp = [0u8; 15];
    tcp.read_exact(&mut resp).unwrap();
    assert_eq!(&resp[..12], &[0, 0, 0, 0, 0, 0, 0, 0, 15, 0, 0, 0]);
    assert_eq!(resp[12], 1, "kIncompatibleLibraryVersion");
    assert_eq!(u16::from_le_bytes([resp[13], resp[14]]), 10);
    assert_eq!(tcp.read(&mut resp).unwrap(), 0, "server closes after refusing");
    arm.finish();
}

#[test]
fn client_names_the_version_mismatch() {
    let e = FciError::IncompatibleVersion { peer: "127.0.0.1:1337".parse().unwrap(), server: 9, client: 10 };
    assert_eq!(e.to_string(), "the robot at 127.0.0.1:1337 speaks FCI version 9; this client speaks 10");
}

#[test]
fn panda_urdf_is_made_libfranka_compatible() {
    let raw = include_str!("data/panda.urdf");
    let out = libfranka_urdf(raw);
    assert_eq!(out.matches("<position_based_velocity_limits").count(), 7);
    assert!(out.contains("<link name=\"link8\"/>"));
    assert!(out.contains("<parent link=\"panda_link8\"/>"));
    assert!(!raw.contains("position_based") && raw.len() < out.len());
    assert_eq!(libfranka_urdf(&out), out);
    // every limits element sits inside its joint
    let j1 = &out[out.find("<joint name=\"panda_joint1\"").unwrap()..];
    let j1 = &j1[..j1.find("</joint>").unwrap()];
    assert!(j1.contains("velocity_offset=\"0.652\" deceleration_limit=\"2.585\""));
}
