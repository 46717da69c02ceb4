//! rt-control's cycle compute for both arms (`cargo bench -p rt-control`): `TorqueLoop::step`
//! timed call by call in closed loop with the simulator library, through calibration, handshake
//! and drawing a line from 200 Hz targets. Targets from issue 3: median under 5 us, p99 under
//! 15 us on this machine.

use avatar_core::bench::{machine, pin};
use avatar_core::config::Config;
use avatar_core::histogram::Histogram;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use robot_model::Model;
use rt_control::{ArmMeasurement, LoopConfig, LoopInput, PenTargetIn, TorqueLoop};
use shm_types::{CAMERA_ARM, DRAWING_ARM, TorqueCommand};
use sim::Simulator;

fn main() {
    println!("rt-control cycle benchmark on {}", machine());
    pin(1);
    let cfg = Config::load(&Config::default_path()).unwrap();
    let mut sim = Simulator::from_config(&cfg).unwrap();
    let model = Model::from_urdf(&cfg.robot.urdf).unwrap();
    let flange = model.frame_id(&cfg.robot.flange_frame).unwrap();
    let lc = LoopConfig::from_config(&cfg);
    let every = lc.target_period_ticks as u64;
    let paper = lc.t_br_paper_nominal;
    let mut tl = TorqueLoop::new(model, flange, lc).unwrap();
    let mut hist = Histogram::new(1000);
    let mut start = None;
    for tick in 0..40_000u64 {
        let s = sim.robot_state();
        let (d, c) = (s.arms[DRAWING_ARM], s.arms[CAMERA_ARM]);
        let target = (tick % every == 0).then(|| {
            let t = start.map_or(0.0, |t0: u64| (tick - t0) as f64 * 1e-3);
            let along = (t - 0.5).clamp(0.0, 6.0) * 0.03;
            let down = t > 0.5 && t < 6.5;
            let p = paper.transform_point(&Vector3::new(0.12 + along, 0.15, if down { 0.0 } else { 0.01 }).into());
            let r = paper.rotation * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
            let m = Isometry3::from_parts(Translation3::from(p.coords), r).to_homogeneous();
            PenTargetIn {
                t_br_pen: std::array::from_fn(|i| m[(i / 4, i % 4)]),
                force_n: 3.0,
                pen_down: down,
                sample_ns: tick * 1_000_000,
                hold: false,
            }
        });
        let input = LoopInput {
            tick,
            drawing: ArmMeasurement { q: d.q, dq: d.dq, f_ext_hat: d.o_f_ext_hat_k },
            camera_q: c.q,
            camera_dq: c.dq,
            target,
            camera_target: None,
        };
        let t0 = std::time::Instant::now();
        let out = std::hint::black_box(tl.step(&input));
        hist.record_ns(t0.elapsed().as_nanos() as u64);
        if start.is_none() {
            start = out.teleoperation_since;
        }
        sim.step(Some(&TorqueCommand {
            tick,
            tau_d: [out.tau_drawing, out.tau_camera],
            enabled: [1, 1],
            ..Default::default()
        }));
    }
    let s = hist.summary();
    println!(
        "TorqueLoop::step, both arms, {} cycles: p50 {:.1} us (target < 5), p99 {:.1} us (target < 15), max {:.1} us",
        s.count, s.p50, s.p99, s.max
    );
}
