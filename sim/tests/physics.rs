//! The simulator's physics against invariants and known answers.

use avatar_core::config::Config;
use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
use robot_model::Model;
use robot_model::ik::PandaIk;
use shm_types::{DRAWING_ARM, RobotMode, StopReason, TorqueCommand};
use sim::{ArmOptions, Simulator};

fn config() -> Config {
    Config::load(&Config::default_path()).unwrap()
}

fn options(cfg: &Config) -> ArmOptions {
    ArmOptions::from_config(&cfg.sim, cfg.run.max_lost_in_a_row, 1e-3)
}

fn command(tau: [f64; 7]) -> TorqueCommand {
    TorqueCommand { tau_d: [tau, [0.0; 7]], enabled: [1, 0], ..Default::default() }
}

#[test]
fn free_swing_without_friction_conserves_energy() {
    let mut cfg = config();
    // Keep the paper out of the way: this is the integrator alone.
    cfg.scene.paper.nominal.xyz[2] = -10.0;
    let opts = ArmOptions {
        gravity_compensation: false,
        friction: None,
        joint_limit_stops: false,
        reflexes: false,
        ..options(&cfg)
    };
    cfg.scene.drawing_arm.q_start = [0.3, 0.4, -0.2, -1.2, 0.5, 1.2, 0.1];
    let mut sim = Simulator::new(Model::panda().unwrap(), &cfg, opts).unwrap();
    let e0 = sim.arms_mut()[DRAWING_ARM].energy();
    let zero = command([0.0; 7]);
    let mut worst = 0.0f64;
    let mut travelled = 0.0;
    for _ in 0..10_000 {
        sim.step(Some(&zero));
        let e = sim.arms_mut()[DRAWING_ARM].energy();
        worst = worst.max((e - e0).abs());
        travelled += sim.arms()[DRAWING_ARM].dq().norm() * 1e-3;
    }
    assert_eq!(sim.arms()[DRAWING_ARM].mode(), RobotMode::Move);
    // The arm really swings (tens of radians of joint travel), and energy stays put.
    assert!(travelled > 5.0, "joint-space travel {travelled} rad");
    assert!(worst / e0.abs() < 1e-3, "energy drift {worst} J of {e0} J");
    eprintln!("energy drift over 10 s: {:.3e} of {e0:.3} J", worst / e0.abs());
}

#[test]
fn gravity_compensated_arm_with_zero_torque_holds_still() {
    let cfg = config();
    let mut sim = Simulator::from_config(&cfg).unwrap();
    let q0 = *sim.arms()[DRAWING_ARM].q();
    let zero = command([0.0; 7]);
    let mut worst = 0.0f64;
    for _ in 0..10_000 {
        sim.step(Some(&zero));
        worst = worst.max((sim.arms()[DRAWING_ARM].q() - q0).abs().max());
    }
    assert_eq!(sim.arms()[DRAWING_ARM].mode(), RobotMode::Move);
    assert!(worst < 1e-4, "drifted {worst} rad");
}

#[test]
fn lost_commands_are_counted_and_twenty_one_in_a_row_stop_the_arm() {
    let cfg = config();
    let mut sim = Simulator::from_config(&cfg).unwrap();
    let zero = command([0.0; 7]);
    sim.step(Some(&zero));
    for i in 0..20 {
        sim.step(None);
        assert_eq!(sim.arms()[DRAWING_ARM].mode(), RobotMode::Move, "stopped after {} losses", i + 1);
    }
    assert_eq!(sim.robot_state().arms[DRAWING_ARM].lost_commands, 20);
    assert!((sim.robot_state().arms[DRAWING_ARM].control_command_success_rate - 1.0 / 21.0).abs() < 1e-12);
    sim.step(None);
    let s = sim.robot_state().arms[DRAWING_ARM];
    assert_eq!(s.robot_mode(), RobotMode::Stopped);
    assert_eq!(StopReason::from_u32(s.stop_reason), Some(StopReason::CommunicationConstraintsViolation));
    // Stopped means braked: further commands do nothing.
    let q = *sim.arms()[DRAWING_ARM].q();
    sim.step(Some(&command([5.0; 7])));
    assert_eq!(*sim.arms()[DRAWING_ARM].q(), q);
    // The camera arm never had a session: idle, no losses.
    assert_eq!(sim.robot_state().arms[1].robot_mode(), RobotMode::Idle);
    assert_eq!(sim.robot_state().arms[1].lost_commands, 0);
}

#[test]
fn a_non_finite_command_stops_the_arm_with_its_reason() {
    let mut sim = Simulator::from_config(&config()).unwrap();
    let mut tau = [0.0; 7];
    tau[3] = f64::NAN;
    sim.step(Some(&command(tau)));
    let s = sim.robot_state().arms[DRAWING_ARM];
    assert_eq!(StopReason::from_u32(s.stop_reason), Some(StopReason::NonFiniteCommand));
    assert!(s.q.iter().chain(&s.tau_c).all(|v| v.is_finite()));
}

#[test]
fn applied_torque_is_saturated_and_rate_limited() {
    let mut sim = Simulator::from_config(&config()).unwrap();
    let step = command([500.0, -500.0, 30.0, 0.0, 20.0, -20.0, 0.0]);
    let mut prev = [0.0; 7];
    for _ in 0..300 {
        sim.step(Some(&step));
        if sim.arms()[DRAWING_ARM].mode() != RobotMode::Move {
            // The arm swings into a reflex eventually; braking drops the motor torque to zero.
            break;
        }
        let tau = sim.robot_state().arms[DRAWING_ARM].tau_c;
        for k in 0..7 {
            assert!((tau[k] - prev[k]).abs() <= 1.0 + 1e-12, "joint {k} jumped {} Nm", tau[k] - prev[k]);
            assert!(tau[k].abs() <= [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0][k]);
        }
        prev = tau;
    }
    // It ramped by exactly the rate limit while the filter asked for more.
    assert!(prev[0] >= 10.0, "joint 1 reached only {} Nm", prev[0]);
}

/// Drives the drawing arm as a Cartesian impedance controller in the test: stiff in x, y and
/// orientation around a pose with the pen perpendicular to the table, free along z, with a
/// constant force `f_z` along world z.
struct PressController {
    model: Model,
    data: robot_model::Data,
    flange: usize,
    p_d: Vector3<f64>,
    r_d: Matrix3<f64>,
    pen: f64,
}

impl PressController {
    fn torque(&mut self, q: &SVector<f64, 7>, dq: &SVector<f64, 7>, f_z: f64) -> [f64; 7] {
        let j = robot_model::jacobian(&self.model, &mut self.data, q.as_slice(), self.flange).clone();
        let o = self.data.o_m_i[self.flange];
        let r = o.rotation * Vector3::new(0.0, 0.0, self.pen);
        let p = o.translation + r;
        let mut jt = SMatrix::<f64, 6, 7>::zeros();
        jt.copy_from(&j.fixed_view::<6, 7>(0, 0));
        for k in 0..7 {
            let w = Vector3::new(jt[(3, k)], jt[(4, k)], jt[(5, k)]);
            let dv = w.cross(&r);
            for a in 0..3 {
                jt[(a, k)] += dv[a];
            }
        }
        let v = jt * dq;
        let e_r = self.r_d * o.rotation.transpose();
        let rot_err = UnitQuaternion::from_matrix(&e_r).scaled_axis();
        let (kp, kr, dp, dr) = (800.0, 40.0, 60.0, 3.0);
        let f = Vector3::new(kp * (self.p_d.x - p.x) - dp * v[0], kp * (self.p_d.y - p.y) - dp * v[1], f_z - dp * v[2]);
        let m = rot_err * kr - Vector3::new(v[3], v[4], v[5]) * dr;
        let wrench = SVector::<f64, 6>::new(f.x, f.y, f.z, m.x, m.y, m.z);
        let tau = jt.transpose() * wrench - dq * 1.0;
        tau.into()
    }
}

fn press_setup(f_z: f64) -> (Simulator, Vector3<f64>, [f64; 3]) {
    let mut cfg = config();
    let paper = cfg.scene.paper.nominal.to_isometry() * cfg.sim.paper_error.to_isometry();
    // A point on the sheet, in the world, and the pen 1 mm above it, perpendicular to the table.
    let p_paper = Vector3::new(0.2, 0.15, 0.0);
    let p_w = paper.transform_point(&p_paper.into()).coords;
    let r_d = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    let pen = cfg.scene.pen.length_m;
    let t_b_flange = Isometry3::from_parts(
        Translation3::from(p_w + Vector3::new(0.0, 0.0, 0.001 + pen)),
        UnitQuaternion::from_matrix(&r_d),
    );
    let q_start = PandaIk::default()
        .solve_case_consistent(&t_b_flange, std::f64::consts::FRAC_PI_4, &cfg.scene.drawing_arm.q_start)
        .unwrap();
    cfg.scene.drawing_arm.q_start = q_start;
    let sim = Simulator::from_config(&cfg).unwrap();
    let model = Model::panda().unwrap();
    let mut ctl = PressController {
        data: robot_model::Data::new(&model),
        flange: model.frame_id("panda_link8").unwrap(),
        model,
        p_d: p_w,
        r_d,
        pen,
    };
    let mut sim = sim;
    for _ in 0..3000 {
        let arm = &sim.arms()[DRAWING_ARM];
        let tau = ctl.torque(arm.q(), arm.dq(), f_z);
        sim.step(Some(&command(tau)));
    }
    (sim, p_paper, [p_w.x, p_w.y, p_w.z])
}

#[test]
fn a_known_press_shows_the_spring_deflection_and_the_wrench_estimate() {
    let f = 5.0;
    let (sim, _, _) = press_setup(-f);
    let truth = sim.truth();
    let state = sim.robot_state().arms[DRAWING_ARM];
    assert_eq!(state.robot_mode(), RobotMode::Move);
    let k = sim.pen().spring.stiffness_n_per_m;
    // The paper pushes back with the commanded force; the spring shows F / k.
    assert!((truth.normal_force_n - f).abs() < 0.02 * f, "normal force {}", truth.normal_force_n);
    assert!((truth.pen_compression_m - f / k).abs() < 0.02 * f / k, "compression {} m", truth.pen_compression_m);
    // The robot estimates what it applies to the paper: 5 N downwards.
    let fz_hat = state.o_f_ext_hat_k[2];
    eprintln!(
        "press {f} N: normal force {:.4} N, compression {:.4} mm (F/k {:.4} mm), estimated fz {fz_hat:.4} N",
        truth.normal_force_n,
        truth.pen_compression_m * 1e3,
        f / k * 1e3
    );
    assert!((fz_hat + f).abs() < 0.02 * f, "estimated fz {fz_hat}");
    assert!(state.o_f_ext_hat_k[0].abs() < 0.1 && state.o_f_ext_hat_k[1].abs() < 0.1);
}

#[test]
fn ink_appears_only_where_the_tip_pressed() {
    let (sim, p_paper, _) = press_setup(-3.0);
    let canvas = sim.canvas();
    assert!(canvas.inked_pixels() > 0);
    let (w, h) = canvas.size();
    let px = canvas.pixel_m();
    for row in 0..h {
        for col in 0..w {
            if canvas.is_inked(col, row) {
                let (x, y) = ((col as f64 + 0.5) * px, (row as f64 + 0.5) * px);
                let d = ((x - p_paper.x).powi(2) + (y - p_paper.y).powi(2)).sqrt();
                assert!(d < 0.002, "ink at ({x}, {y}), {d} m from the press point");
            }
        }
    }
    // Lifting: a pen held up (force upwards) never touches and never inks.
    let (sim, _, _) = press_setup(3.0);
    assert_eq!(sim.canvas().inked_pixels(), 0);
    assert_eq!(sim.truth().in_contact, 0);
}

#[test]
fn the_same_commands_give_bit_identical_states() {
    let run = || {
        let mut sim = Simulator::from_config(&config()).unwrap();
        let mut out = Vec::new();
        for k in 0..2000u64 {
            let t = k as f64 * 1e-3;
            let tau = [2.0 * t.sin(), -1.5, 0.5 * (3.0 * t).cos(), 1.0, 0.2, -0.1, 0.05];
            let c = command(tau);
            sim.step(if k % 97 == 5 { None } else { Some(&c) });
            out.push(sim.robot_state());
        }
        out
    };
    assert!(run() == run());
}
