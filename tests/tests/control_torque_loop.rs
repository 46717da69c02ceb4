//! The whole sequence against the simulator library: calibrate from the nominal paper, hand
//! shake onto the first target, follow a stream of 200 Hz targets along a line, lift on a stale
//! stream.

use avatar_core::config::Config;
use avatar_core::row_major::to_row_major;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use robot_model::Model;
use rt_control::{LoopConfig, LoopInput, PenTargetIn, Phase, TorqueLoop};
use shm_types::{CAMERA_ARM, DRAWING_ARM, RobotMode, TorqueCommand};
use sim::Simulator;

#[test]
fn calibrate_handshake_draw_a_line_and_lift_when_the_stream_stops() {
    let cfg = Config::load(&Config::default_path()).unwrap();
    let mut sim = Simulator::from_config(&cfg).unwrap();
    let model = Model::from_urdf(&cfg.robot.urdf).unwrap();
    let flange = model.frame_id(&cfg.robot.flange_frame).unwrap();
    let lc = LoopConfig::from_config(&cfg);
    let every = lc.target_period_ticks as u64;
    let mut tl = TorqueLoop::new(model, flange, lc).unwrap();
    let t_w_br = sim.arms()[DRAWING_ARM].t_w_b;
    let t_br_paper_true = t_w_br.inverse() * sim.pen().t_w_paper;
    let mut calibrated = None;
    let mut t_start = None;
    let (mut err2, mut n_err, mut worst) = (0.0, 0usize, 0.0f64);
    let mut force_err2 = (0.0, 0usize);
    let stop_stream_at = 40_000u64;
    for tick in 0..45_000u64 {
        let s = sim.robot_state();
        let d = s.arms[DRAWING_ARM];
        let c = s.arms[CAMERA_ARM];
        // The "tablet": once teleoperating, a line across the calibrated paper at 3 cm/s, pen down
        // after 0.5 s; before that, the line's start, hovering.
        let target = (tick % every == 0 && tick < stop_stream_at).then(|| {
            let paper = calibrated.map(|c: rt_control::Calibrated| c.t_br_paper).unwrap_or(*tl.t_br_paper());
            let t = t_start.map_or(0.0, |t0: u64| (tick - t0) as f64 * 1e-3);
            let along = (t - 0.5).clamp(0.0, 6.0) * 0.03;
            let down = t > 0.5 && t < 6.5;
            let p = paper.transform_point(&Vector3::new(0.12 + along, 0.15, if down { 0.0 } else { 0.01 }).into());
            let r = paper.rotation * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
            PenTargetIn {
                t_br_pen: to_row_major(&Isometry3::from_parts(Translation3::from(p.coords), r)),
                force_n: 3.0,
                pen_down: down,
                sample_ns: tick * 1_000_000,
                hold: false,
            }
        });
        let out = tl.step(&LoopInput {
            tick,
            drawing: rt_control::ArmMeasurement { q: d.q, dq: d.dq, f_ext_hat: d.o_f_ext_hat_k },
            camera_q: c.q,
            camera_dq: c.dq,
            target,
            camera_target: None,
        });
        if let Some(c) = out.calibrated {
            calibrated = Some(c);
        }
        if t_start.is_none() {
            t_start = out.teleoperation_since;
        }
        sim.step(Some(&TorqueCommand {
            tick,
            tau_d: [out.tau_drawing, out.tau_camera],
            enabled: [1, 1],
            ..Default::default()
        }));
        assert_eq!(
            sim.arms()[DRAWING_ARM].mode(),
            RobotMode::Move,
            "stopped: {:?} at tick {tick}",
            sim.arms()[DRAWING_ARM].stop_reason()
        );
        let truth = sim.truth();
        if truth.inking == 1 && out.phase == Phase::Teleoperation {
            // Distance of the (true) tip from the commanded line, in the calibrated paper's plane.
            let paper = calibrated.unwrap().t_br_paper;
            let tip =
                paper.inverse_transform_point(&t_w_br.inverse_transform_point(&Vector3::from(truth.p_w_pen).into()));
            let e = (tip.y - 0.15).abs().max(if tip.x < 0.115 || tip.x > 0.305 { 1.0 } else { 0.0 });
            err2 += e * e;
            n_err += 1;
            worst = worst.max(e);
        }
        if truth.in_contact == 1 && out.phase == Phase::Teleoperation && out.goal.pen_down {
            force_err2.0 += (truth.normal_force_n - out.goal.force_n).powi(2);
            force_err2.1 += 1;
        }
        if tick == 44_999 {
            assert_eq!(out.phase, Phase::PenUpHold, "a stale stream lifts the pen");
            assert_eq!(truth.in_contact, 0);
        }
    }
    let cal = calibrated.expect("the calibration finished");
    let n_true = t_br_paper_true.rotation * Vector3::z();
    let tilt = cal.fit.normal.angle(&n_true).to_degrees();
    let offset = (cal.fit.offset_m - n_true.dot(&t_br_paper_true.translation.vector)) * 1e3;
    let rms = (err2 / n_err.max(1) as f64).sqrt() * 1e3;
    let f_rms = (force_err2.0 / force_err2.1.max(1) as f64).sqrt();
    eprintln!(
        "calibration tilt {tilt:.4} deg, offset {offset:.4} mm; teleoperation from tick {t_start:?}; \
         line: {n_err} inked ticks, cross-track RMS {rms:.3} mm, max {:.3} mm; force RMS {f_rms:.3} N",
        worst * 1e3
    );
    assert!(tilt < 0.2 && offset.abs() < 0.5);
    assert!(n_err > 4000, "the line was drawn ({n_err} inked ticks)");
    assert!(rms < 1.0 && worst < 3e-3);
    assert!(f_rms < 0.3);
}

/// Drives the loop with the simulator until `until(tick, out)` holds; `target(tick)` gives the
/// pen targets.
struct Rig {
    sim: Simulator,
    tl: TorqueLoop,
    every: u64,
    prev_tau: [f64; 7],
    max_tau_step: f64,
    tick: u64,
}

impl Rig {
    fn new() -> Rig {
        let cfg = Config::load(&Config::default_path()).unwrap();
        let sim = Simulator::from_config(&cfg).unwrap();
        let model = Model::from_urdf(&cfg.robot.urdf).unwrap();
        let flange = model.frame_id(&cfg.robot.flange_frame).unwrap();
        let lc = LoopConfig::from_config(&cfg);
        let every = lc.target_period_ticks as u64;
        Rig {
            sim,
            tl: TorqueLoop::new(model, flange, lc).unwrap(),
            every,
            prev_tau: [0.0; 7],
            max_tau_step: 0.0,
            tick: 0,
        }
    }

    fn step(&mut self, target: Option<PenTargetIn>) -> rt_control::LoopOutput {
        let s = self.sim.robot_state();
        let (d, c) = (s.arms[DRAWING_ARM], s.arms[CAMERA_ARM]);
        // Drawn when it is given (the sample's time on the loop's clock, as in lockstep).
        let target = target
            .filter(|_| self.tick.is_multiple_of(self.every))
            .map(|t| PenTargetIn { sample_ns: self.tick * 1_000_000, ..t });
        let out = self.tl.step(&LoopInput {
            tick: self.tick,
            drawing: rt_control::ArmMeasurement { q: d.q, dq: d.dq, f_ext_hat: d.o_f_ext_hat_k },
            camera_q: c.q,
            camera_dq: c.dq,
            target,
            camera_target: None,
        });
        for k in 0..7 {
            self.max_tau_step = self.max_tau_step.max((out.tau_drawing[k] - self.prev_tau[k]).abs());
        }
        self.prev_tau = out.tau_drawing;
        self.sim.step(Some(&TorqueCommand {
            tick: self.tick,
            tau_d: [out.tau_drawing, out.tau_camera],
            enabled: [1, 1],
            ..Default::default()
        }));
        let arm = &self.sim.arms()[DRAWING_ARM];
        assert_eq!(
            arm.mode(),
            RobotMode::Move,
            "the drawing arm stopped at tick {}: {:?}",
            self.tick,
            arm.stop_reason()
        );
        self.tick += 1;
        out
    }

    fn tip_br(&self) -> Vector3<f64> {
        let t_w_br = self.sim.arms()[DRAWING_ARM].t_w_b;
        t_w_br.inverse_transform_point(&Vector3::from(self.sim.truth().p_w_pen).into()).coords
    }
}

fn hover_target(paper: &Isometry3<f64>, x: f64, y: f64, h: f64, down: bool) -> PenTargetIn {
    let p = paper.transform_point(&Vector3::new(x, y, h).into());
    let r = paper.rotation * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    PenTargetIn {
        t_br_pen: to_row_major(&Isometry3::from_parts(Translation3::from(p.coords), r)),
        force_n: 3.0,
        pen_down: down,
        sample_ns: 0,
        hold: false,
    }
}

#[test]
fn handshake_from_a_far_start_keeps_the_torque_rate_and_does_not_overshoot() {
    let mut rig = Rig::new();
    // Calibrate without targets.
    while rig.tl.phase() == Phase::Calibration {
        rig.step(None);
    }
    let paper = *rig.tl.t_br_paper();
    // The first target far from where the calibration ended: the paper's opposite corner region,
    // 5 cm up.
    let far = hover_target(&paper, 0.36, 0.26, 0.05, false);
    let goal = Vector3::new(far.t_br_pen[3], far.t_br_pen[7], far.t_br_pen[11]);
    let start = rig.tip_br();
    let dir = (goal - start).normalize();
    let distance = (goal - start).norm();
    let mut overshoot = 0.0f64;
    for _ in 0..6000 {
        let out = rig.step(Some(far));
        overshoot = overshoot.max((rig.tip_br() - goal).dot(&dir));
        if out.phase == Phase::Teleoperation && rig.tick > 0 {
            continue;
        }
    }
    assert_eq!(rig.tl.phase(), Phase::Teleoperation);
    let settled = (rig.tip_br() - goal).norm();
    eprintln!(
        "handshake over {:.0} mm: overshoot {:.3} mm, final error {:.3} mm, largest torque step {:.3} Nm/tick",
        distance * 1e3,
        overshoot * 1e3,
        settled * 1e3,
        rig.max_tau_step
    );
    assert!(distance > 0.15, "the start is far ({distance} m)");
    assert!(overshoot < 5e-3, "overshoot {overshoot} m");
    assert!(settled < 1e-3);
    assert!(rig.max_tau_step <= 1.0 + 1e-9, "torque stepped {} Nm in one tick", rig.max_tau_step);
}

#[test]
fn a_stream_that_stops_mid_stroke_lifts_the_pen_within_150_ms_and_holds() {
    let mut rig = Rig::new();
    while rig.tl.phase() == Phase::Calibration {
        rig.step(None);
    }
    let paper = *rig.tl.t_br_paper();
    // Hand shake onto a hover, then press and draw a little, then the stream stops mid-stroke.
    while rig.tl.phase() != Phase::Teleoperation {
        rig.step(Some(hover_target(&paper, 0.2, 0.15, 0.01, false)));
    }
    let t0 = rig.tick;
    while rig.tick < t0 + 1500 {
        let along = (rig.tick - t0) as f64 * 1e-3 * 0.02;
        rig.step(Some(hover_target(&paper, 0.2 + along, 0.15, 0.0, true)));
    }
    assert_eq!(rig.sim.truth().in_contact, 1, "drawing when the stream stops");
    let last_target = rig.tick - (rig.tick % rig.every);
    let mut lifted_at = None;
    let held_from;
    loop {
        rig.step(None);
        if lifted_at.is_none() && rig.sim.truth().in_contact == 0 {
            lifted_at = Some(rig.tick);
        }
        if rig.tick > last_target + 1000 {
            held_from = rig.tip_br();
            break;
        }
    }
    let lift_ms = (lifted_at.unwrap() - last_target) as f64;
    for _ in 0..1000 {
        rig.step(None);
    }
    let drift = (rig.tip_br() - held_from).norm();
    eprintln!("stream stopped: pen off the paper after {lift_ms} ms; drift while holding {:.4} mm", drift * 1e3);
    assert_eq!(rig.tl.phase(), Phase::PenUpHold);
    assert!(lift_ms <= 150.0, "the pen lifted after {lift_ms} ms");
    assert!(drift < 0.5e-3, "the arm drifted {drift} m while holding");
}

/// The pen target tablet-io makes of a hovering sample at pad `(x, y)` with the pen at
/// `altitude` and `azimuth` (rad) over `paper`.
fn tablet_hover(
    map: &tablet_io::transform::SpaceMap,
    paper: &Isometry3<f64>,
    x: f64,
    y: f64,
    altitude: f64,
    azimuth: f64,
) -> PenTargetIn {
    let sample = shm_types::TabletSample {
        x,
        y,
        altitude_rad: altitude,
        azimuth_rad: azimuth,
        buttons: shm_types::buttons::IN_RANGE,
        ..Default::default()
    };
    PenTargetIn {
        t_br_pen: to_row_major(&(paper * map.t_paper_pen(&sample, false))),
        force_n: 0.0,
        pen_down: false,
        sample_ns: 0,
        hold: false,
    }
}

#[test]
fn a_first_hover_anywhere_over_the_pad_hands_shake_within_the_joint_limits() {
    // Tried as an operator would: teleoperation starts, and the first the tablet reports is the
    // pen hovering somewhere over the pad. The handshake's move to it was minimum-jerk in
    // Cartesian space with no joint bound: with the pen out of range for a second (tablet-io's
    // target waits upright over the middle) and then hovering tilted at the pad's centre, the
    // hover came as a jump, then as a restart, and its handshake asked joint 7 for 2.616 rad/s
    // (limit 2.61): the arm stopped. Every hover of a 5 x 5 grid over the pad, corners and centre
    // included, as tablet-io maps it (upright, and tilted as the committed recordings hold the
    // pen), first and after that wait, must hand shake with no reflex of either arm and every
    // joint inside the drawing's joint bound (`joint_velocity_fraction` of its limit) but for the
    // impedance loop's tracking.
    let cfg = Config::load(&Config::default_path()).unwrap();
    let map = tablet_io::transform::SpaceMap::from_config(&cfg);
    let model = Model::from_urdf(&cfg.robot.urdf).unwrap();
    let dq_max: Vec<f64> = model.joint_limits().map(|l| l.velocity).collect();
    let fraction = LoopConfig::from_config(&cfg).shaping.joint_velocity_fraction;
    let grid = [0.0, 0.25, 0.5, 0.75, 1.0];
    let upright = std::f64::consts::FRAC_PI_2;
    // (x, y, altitude, azimuth, after the wait over the middle)
    let cases: Vec<(f64, f64, f64, f64, bool)> = grid
        .iter()
        .flat_map(|&x| grid.iter().map(move |&y| (x, y)))
        .flat_map(|(x, y)| [(x, y, upright, 0.0, false), (x, y, 1.3, 0.5, false), (x, y, 1.3, 0.5, true)])
        .collect();
    let results: Vec<(f64, usize, (f64, f64, f64, f64, bool))> = std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .chunks(cases.len().div_ceil(2))
            .map(|chunk| {
                let (map, dq_max) = (&map, &dq_max);
                s.spawn(move || {
                    chunk
                        .iter()
                        .map(|&case| {
                            let (x, y, altitude, azimuth, after_wait) = case;
                            let mut rig = Rig::new();
                            while rig.tl.phase() == Phase::Calibration {
                                rig.step(None);
                            }
                            let calibrated_at = rig.tick;
                            let paper = *rig.tl.t_br_paper();
                            let hover = tablet_hover(map, &paper, x, y, altitude, azimuth);
                            let wait = tablet_hover(map, &paper, 0.5, 0.5, upright, 0.0);
                            let (mut peak, mut joint) = (0.0f64, 0);
                            let (mut waited, mut hovered) = (if after_wait { 0 } else { 1000 }, 0);
                            while hovered < 1500 {
                                let target = if waited < 1000 { wait } else { hover };
                                let out = rig.step(Some(target));
                                if out.phase == Phase::Teleoperation {
                                    if waited < 1000 { waited += 1 } else { hovered += 1 }
                                }
                                for arm in [DRAWING_ARM, CAMERA_ARM] {
                                    let a = &rig.sim.arms()[arm];
                                    assert_eq!(
                                        a.mode(),
                                        RobotMode::Move,
                                        "arm {arm} stopped, {case:?}: {:?}",
                                        a.stop_reason()
                                    );
                                    let dq = rig.sim.robot_state().arms[arm].dq;
                                    for i in 0..7 {
                                        if dq[i].abs() / dq_max[i] > peak {
                                            (peak, joint) = (dq[i].abs() / dq_max[i], i + 1);
                                        }
                                    }
                                }
                                assert!(rig.tick < calibrated_at + 30_000, "no teleoperation, {case:?}");
                            }
                            (peak, joint, case)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    let &(peak, joint, case) = results.iter().max_by(|a, b| a.0.total_cmp(&b.0)).unwrap();
    eprintln!(
        "{} first hovers: the fastest joint at {:.1} % of its limit (joint {joint}, {case:?})",
        results.len(),
        peak * 100.0
    );
    assert!(peak <= fraction + 0.05, "joint {joint} at {:.1} % of its limit, {case:?}", peak * 100.0);
}
