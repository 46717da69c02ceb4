//! `round_trip [CYCLES=10000]`: ArmServer (1 kHz, toy arm) and FciRobot in two threads on
//! loopback. The server measures state sent → matching command received (monotonic clock) and
//! prints p50 / p99 / max in µs plus lost and late commands.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use fci::toy::{PANDA_READY, ToyArm};
use fci::{ArmEvent, ArmServer, FciRobot, libfranka_urdf};

fn main() {
    let cycles: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let mut server = ArmServer::bind(
        "127.0.0.1:0".parse().unwrap_or_else(|_| unreachable!()),
        libfranka_urdf(include_str!("../tests/data/panda.urdf")),
    )
    .unwrap_or_else(|e| panic!("bind: {e}"));
    server.set_max_lost_commands(1_000_000); // measure, do not abort
    let addr = server.local_addr();
    let (tx, rx) = mpsc::channel();
    let client = std::thread::spawn(move || {
        let mut robot = FciRobot::connect(addr, Duration::from_secs(1)).unwrap_or_else(|e| panic!("{e}"));
        robot.start_torque_control().unwrap_or_else(|e| panic!("{e}"));
        let target = PANDA_READY.map(|q| q + 0.05);
        let mut tau = [0.0; 7];
        for _ in 0..cycles {
            let s = robot.next_state(Duration::from_secs(1)).unwrap_or_else(|e| panic!("{e}"));
            tau = std::array::from_fn(|i| 25.0 * (target[i] - s.q[i]) - 8.0 * s.dq[i]);
            robot.send_torque(&tau).unwrap_or_else(|e| panic!("{e}"));
        }
        robot.finish(&tau).unwrap_or_else(|e| panic!("{e}"));
        let _ = tx.send(robot.counters());
    });
    let mut arm = ToyArm::new(PANDA_READY);
    let mut rtt_ns: Vec<u64> = Vec::with_capacity(cycles + 1000);
    let mut moving = false;
    let mut deadline = Instant::now();
    let started = Instant::now();
    loop {
        deadline += Duration::from_millis(1);
        server.poll();
        let _ = server.publish(&arm.measured());
        server.receive_until(deadline);
        if let Some(rt) = server.take_round_trip()
            && moving
        {
            rtt_ns.push(rt.as_nanos() as u64);
        }
        arm.step(server.setpoint());
        while let Some(ev) = server.take_event() {
            match ev {
                ArmEvent::MoveStarted(..) => moving = true,
                ArmEvent::MotionEnded(s) => {
                    moving = false;
                    println!("motion ended: {}", s.name());
                }
                _ => {}
            }
        }
        if let Ok(c) = rx.try_recv() {
            let st = server.status();
            rtt_ns.sort_unstable();
            let pct = |p: f64| rtt_ns[((rtt_ns.len() - 1) as f64 * p) as usize] as f64 / 1000.0;
            println!("{cycles} cycles in {:.2} s", started.elapsed().as_secs_f64());
            println!(
                "round trip (state sent -> command received, server side): p50 {:.1} us, p99 {:.1} us, max {:.1} us ({} samples)",
                pct(0.5),
                pct(0.99),
                pct(1.0),
                rtt_ns.len()
            );
            println!(
                "server: states sent {}, commands on time {}, lost {}, late {}; client: {c:?}",
                st.states_sent, st.commands_received, st.lost_total, st.commands_late
            );
            break;
        }
        if let Some(d) = deadline.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    let _ = client.join();
}
