//! `DrawingController::torque` allocates nothing: a counting global allocator over 5000 calls
//! in closed loop with the simulator, pen up and pen down (the only test in this binary, so no
//! other thread allocates while counting).

mod control_common;

use avatar_core::alloc_count::{CountingAllocator, count};
use control_common::Cell;
use rt_control::PenGoal;
use shm_types::TorqueCommand;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn torque_allocates_nothing_over_5000_calls() {
    let mut cell = Cell::new(true);
    let above = cell.pose_at(0.2, 0.15, 0.005);
    let on = cell.pose_at(0.2, 0.15, 0.0);
    let n = cell.normal();
    let mut calls = 0;
    let mut allocs = 0;
    for k in 0..5000 {
        let goal = if k < 1500 { PenGoal::at_rest(above, false, 0.0) } else { PenGoal::at_rest(on, true, 3.0) };
        let m = cell.measurement();
        let (out, a) = count(|| cell.ctl.torque(&m, &goal, &n));
        allocs += a;
        calls += 1;
        let cmd = TorqueCommand { tau_d: [out.tau, [0.0; 7]], enabled: [1, 0], ..Default::default() };
        cell.sim.step(Some(&cmd));
    }
    eprintln!("{allocs} allocations in {calls} calls of DrawingController::torque");
    assert_eq!(allocs, 0);
    assert_eq!(calls, 5000);
}

/// The whole per-tick sequence, `TorqueLoop::step` for both arms, through handshake and
/// teleoperation with pen and camera targets (the calibration's one plane fit, which allocates,
/// runs before counting starts).
#[test]
fn the_torque_loop_allocates_nothing_per_tick() {
    use avatar_core::config::Config;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use rt_control::{ArmMeasurement, LoopConfig, LoopInput, PenTargetIn, Phase, TorqueLoop};
    use shm_types::{CAMERA_ARM, DRAWING_ARM};

    let cfg = Config::load(&Config::default_path()).unwrap();
    let mut sim = sim::Simulator::from_config(&cfg).unwrap();
    let model = robot_model::Model::from_urdf(&cfg.robot.urdf).unwrap();
    let flange = model.frame_id(&cfg.robot.flange_frame).unwrap();
    let lc = LoopConfig::from_config(&cfg);
    let paper = lc.t_br_paper_nominal;
    let q_cam = cfg.scene.camera_arm.q_start;
    let mut tl = TorqueLoop::new(model, flange, lc).unwrap();
    let mut allocations = 0;
    let mut counted = 0;
    for tick in 0..30_000u64 {
        let s = sim.robot_state();
        let (d, c) = (s.arms[DRAWING_ARM], s.arms[CAMERA_ARM]);
        let along = (tick % 6000) as f64 * 1e-3 * 0.02;
        let p = paper.transform_point(&Vector3::new(0.15 + along, 0.15, 0.0).into());
        let r = paper.rotation * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let m = Isometry3::from_parts(Translation3::from(p.coords), r).to_homogeneous();
        let target = (tick % 5 == 0).then(|| PenTargetIn {
            t_br_pen: std::array::from_fn(|i| m[(i / 4, i % 4)]),
            force_n: 3.0,
            pen_down: tick % 6000 > 500,
            sample_ns: tick * 1_000_000,
            hold: false,
        });
        let mut q_d = q_cam;
        q_d[0] += 0.05 * (tick as f64 * 1e-3).sin();
        let input = LoopInput {
            tick,
            drawing: ArmMeasurement { q: d.q, dq: d.dq, f_ext_hat: d.o_f_ext_hat_k },
            camera_q: c.q,
            camera_dq: c.dq,
            target,
            camera_target: (tick % 33 == 0).then_some(q_d),
        };
        let phase = tl.phase();
        let (out, a) = count(|| tl.step(&input));
        if phase != Phase::Calibration && tl.phase() != Phase::Calibration {
            allocations += a;
            counted += 1;
        }
        sim.step(Some(&TorqueCommand {
            tick,
            tau_d: [out.tau_drawing, out.tau_camera],
            enabled: [1, 1],
            ..Default::default()
        }));
    }
    assert!(counted > 5000, "only {counted} ticks after calibration");
    assert_eq!(allocations, 0, "{allocations} allocations in {counted} ticks of TorqueLoop::step");
}
