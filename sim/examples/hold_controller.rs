//! A minimal external controller: joint impedance holding both arms where they start, over
//! iceoryx2, against a running `sim` (lockstep or realtime). Start the simulator first:
//!
//! ```sh
//! target/release/sim --run-id demo --duration-s 5 --out /tmp/demo &
//! cargo run --release -p sim --example hold_controller -- demo
//! ```

use std::time::Duration;

use shm_types::ipc::Ipc;
use shm_types::services::{ROBOT_STATE, TORQUE_COMMAND};
use shm_types::{TorqueCommand, Validate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let run_id = std::env::args().nth(1).unwrap_or_else(|| "demo".into());
    let ipc = Ipc::new(&run_id, "hold-controller")?;
    let mut states = ipc.reader(&ROBOT_STATE)?;
    let mut commands = ipc.writer(&TORQUE_COMMAND)?;
    // libfranka's joint impedance example gains (REFERENCE.md section 5).
    let k = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0];
    let d = [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0];
    let mut hold = None;
    while let Some(s) = states.wait_for(Duration::from_secs(2), Duration::from_micros(50), |_| true) {
        if let Err(e) = s.validate() {
            eprintln!("state rejected: {e}");
            continue;
        }
        let q_hold = *hold.get_or_insert([s.arms[0].q, s.arms[1].q]);
        let mut c = TorqueCommand { tick: s.tick, enabled: [1, 1], ..Default::default() };
        for ((tau, q_hold), state) in c.tau_d.iter_mut().zip(&q_hold).zip(&s.arms) {
            for j in 0..7 {
                tau[j] = k[j] * (q_hold[j] - state.q[j]) - d[j] * state.dq[j];
            }
        }
        commands.send(c)?;
    }
    println!("no state for 2 s: the simulator has ended");
    Ok(())
}
