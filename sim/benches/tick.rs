//! One simulator tick for both arms (`cargo bench -p sim`): both arms under a control session
//! (RK4: four forward-dynamics evaluations per arm), the pen pressing on the paper, ink. Target
//! from the issue: under 20 us per tick on this machine.

use avatar_core::bench::{machine, measure, pin, report};
use avatar_core::config::Config;
use shm_types::TorqueCommand;
use sim::Simulator;

fn main() {
    println!("sim benchmarks on {}", machine());
    pin(1);
    let cfg = Config::load(&Config::default_path()).unwrap();
    let mut idle = Simulator::from_config(&cfg).unwrap();
    report(
        "tick, both arms idle (braked)",
        &measure(31, 20.0, || {
            idle.step(None);
            idle.tick()
        }),
        None,
    );
    let mut sim = Simulator::from_config(&cfg).unwrap();
    let q0 = [cfg.scene.drawing_arm.q_start, cfg.scene.camera_arm.q_start];
    let mut k = 0u64;
    // A joint PD law tracking a slow sinusoid keeps both arms moving in a session for the whole
    // measurement, clear of limits and reflexes.
    let m = measure(31, 20.0, || {
        k += 1;
        let t = k as f64 * 1e-3;
        let s = sim.robot_state();
        let mut c = TorqueCommand { tick: k, enabled: [1, 1], ..Default::default() };
        for arm in 0..2 {
            for j in 0..7 {
                let target = q0[arm][j] + 0.3 * (0.5 * t + j as f64).sin();
                c.tau_d[arm][j] = 40.0 * (target - s.arms[arm].q[j]) - 5.0 * s.arms[arm].dq[j];
            }
        }
        sim.step(Some(&c));
        sim.tick()
    });
    report("tick, both arms moving (rk4)", &m, Some(20_000.0));
    assert!(
        sim.arms().iter().all(|a| a.mode() == shm_types::RobotMode::Move),
        "an arm left its session during the benchmark"
    );
}
