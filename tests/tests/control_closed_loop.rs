//! Closed-loop tests of `DrawingController` against the real simulator (library, lockstep by
//! construction). Every figure is printed with `--nocapture`.

mod control_common;

use control_common::{Cell, rms};
use rt_control::PenGoal;
use rt_control::guard::{GuardConfig, PenTargetIn, Rejection, TargetGuard, TargetStatus};
use rt_control::retiming::Retimer;

/// Paper point used for pressing, m (paper frame).
const P: (f64, f64) = (0.2, 0.15);

#[test]
fn a_move_to_one_centimetre_above_the_paper_holds_within_half_a_millimetre() {
    let mut cell = Cell::new(true);
    let goal = cell.pose_at(P.0, P.1, 0.01);
    cell.move_to(goal, 0);
    let mut errs = Vec::new();
    for _ in 0..1000 {
        cell.step(&PenGoal::at_rest(goal, false, 0.0));
        errs.push((cell.p_br_tip_true() - goal.translation.vector).norm());
    }
    let tail = &errs[500..];
    let max = tail.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "hold 1 cm above: error at end {:.4} mm, max over last 0.5 s {:.4} mm, rms {:.4} mm",
        errs[999] * 1e3,
        max * 1e3,
        rms(tail) * 1e3
    );
    assert!(max < 0.5e-3, "hold error {max} m");
    assert_eq!(cell.sim.truth().in_contact, 0);
}

/// Moves above `P`, lowers the pen, presses with `f_d` for `ticks`; returns per-tick (true normal
/// force, estimated force).
fn press(cell: &mut Cell, x: f64, y: f64, f_d: f64, ticks: usize) -> Vec<(f64, f64)> {
    let above = cell.pose_at(x, y, 0.01);
    cell.move_to(above, 200);
    let on = cell.pose_at(x, y, 0.0);
    let mut out = Vec::new();
    for _ in 0..ticks {
        let o = cell.step(&PenGoal::at_rest(on, true, f_d));
        out.push((cell.sim.truth().normal_force_n, o.force_n));
    }
    out
}

#[test]
fn pressing_with_three_newtons_settles_on_three_newtons() {
    let mut cell = Cell::new(true);
    let trace = press(&mut cell, P.0, P.1, 3.0, 3000);
    let peak = trace.iter().map(|t| t.0).fold(0.0, f64::max);
    let settle = trace.iter().rposition(|t| (t.0 - 3.0).abs() > 0.1).map_or(0, |k| k + 1);
    let tail = &trace[2000..];
    let f_true = tail.iter().map(|t| t.0).sum::<f64>() / tail.len() as f64;
    let f_hat = tail.iter().map(|t| t.1).sum::<f64>() / tail.len() as f64;
    let worst = tail.iter().map(|t| (t.0 - 3.0).abs()).fold(0.0, f64::max);
    let est_err = tail.iter().map(|t| ((t.1 - t.0) / t.0).abs()).fold(0.0, f64::max);
    let out = cell.last.unwrap();
    eprintln!(
        "press 3 N: true {f_true:.4} N (worst {worst:.4} N in the last 1 s), estimate {f_hat:.4} N (worst rel. err {:.3} %), \
         peak {peak:.3} N, within 0.1 N after {settle} ms, tank {:.3} J, alpha {:.3}",
        est_err * 100.0,
        out.tank_energy_j,
        out.alpha
    );
    assert!(worst < 0.1, "normal force off by {worst} N");
    assert!(est_err < 0.02, "estimate off by {} %", est_err * 100.0);
    assert!(cell.sim.truth().inking == 1);
}

#[test]
fn sliding_ten_centimetres_at_three_centimetres_per_second_tracks_path_and_force() {
    let mut cell = Cell::new(true);
    let (x0, y0, len, speed): (f64, f64, f64, f64) = (0.15, 0.15, 0.10, 0.03);
    press(&mut cell, x0, y0, 3.0, 1000);
    let mut guard = TargetGuard::new(GuardConfig::default());
    // The product's path from targets to per-tick goals, one sample (5 ticks) behind.
    let mut clock = Retimer::new(1e-3, 5, 5);
    let duration_ticks = (len / speed * 1000.0).round() as u64;
    let (mut e_stream, mut e_goal, mut e_force, mut e_cross) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let t_br_paper = cell.t_br_paper;
    for tick in 0..duration_ticks + 500 {
        if tick % 5 == 0 {
            let s = (tick.min(duration_ticks) as f64 * 1e-3 * speed).min(len);
            let pose = cell.pose_at(x0 + s, y0, 0.0);
            let m = pose.to_homogeneous();
            let mut t = [0.0; 16];
            for r in 0..4 {
                for c in 0..4 {
                    t[4 * r + c] = m[(r, c)];
                }
            }
            let a = guard
                .submit(
                    tick,
                    &PenTargetIn {
                        t_br_pen: t,
                        force_n: 3.0,
                        pen_down: true,
                        sample_ns: tick * 1_000_000,
                        hold: false,
                    },
                )
                .unwrap();
            if tick == 0 {
                clock.start_at(tick, a.goal, &cell.t_br_paper);
            } else {
                clock.push(tick, tick * 1_000_000, a.goal);
            }
        }
        let goal = clock.step(tick, false).unwrap();
        cell.step(&goal);
        let truth = cell.sim.truth();
        // Commanded path, time-indexed: the target stream at this tick (includes the clock's
        // one-sample delay) and the per-tick goal the controller got.
        let s_now = (tick as f64 * 1e-3 * speed).min(len);
        let g_paper = t_br_paper.inverse_transform_point(&goal.pose.translation.vector.into());
        let (px, py) = (truth.p_paper_pen[0], truth.p_paper_pen[1]);
        e_stream.push(((px - (x0 + s_now)).powi(2) + (py - y0).powi(2)).sqrt());
        e_goal.push(((px - g_paper.x).powi(2) + (py - g_paper.y).powi(2)).sqrt());
        e_cross.push(py - y0);
        if truth.in_contact == 1 {
            e_force.push(truth.normal_force_n - 3.0);
        } else {
            e_force.push(3.0);
        }
    }
    let max = |v: &[f64]| v.iter().map(|x| x.abs()).fold(0.0, f64::max);
    eprintln!(
        "slide 10 cm at 3 cm/s, 3 N: path error vs target stream rms {:.3} mm max {:.3} mm; vs per-tick goal rms {:.3} mm max {:.3} mm; \
         cross-track rms {:.3} mm; force error rms {:.3} N max {:.3} N; ink {} px",
        rms(&e_stream) * 1e3,
        max(&e_stream) * 1e3,
        rms(&e_goal) * 1e3,
        max(&e_goal) * 1e3,
        rms(&e_cross) * 1e3,
        rms(&e_force),
        max(&e_force),
        cell.sim.truth().inked_pixels
    );
    // The clock follows the path point for point, never faster than the stream on paper, so the
    // lag it built while starting from rest stays (about 70 ms here): judged on the path (the
    // goal the controller got, the cross-track error), and the lag bounded.
    assert!(rms(&e_goal) < 0.3e-3, "tracking of the goal rms {} m", rms(&e_goal));
    assert!(rms(&e_cross) < 0.1e-3, "cross-track rms {} m", rms(&e_cross));
    assert!(max(&e_stream) < 3e-3, "behind the stream by {} m", max(&e_stream));
    assert!(rms(&e_force) < 0.3, "force rms {} N", rms(&e_force));
    assert_eq!(guard.total_rejections(), 0);
}

#[test]
fn a_nan_or_a_ten_centimetre_jump_is_rejected_and_the_arm_holds() {
    let mut cell = Cell::new(true);
    let hold = cell.pose_at(P.0, P.1, 0.01);
    cell.move_to(hold, 300);
    let mut guard = TargetGuard::new(GuardConfig::default());
    let mut clock = Retimer::new(1e-3, 5, 5);
    let to_in = |pose: nalgebra::Isometry3<f64>| {
        let m = pose.to_homogeneous();
        let mut t = [0.0; 16];
        for r in 0..4 {
            for c in 0..4 {
                t[4 * r + c] = m[(r, c)];
            }
        }
        PenTargetIn { t_br_pen: t, force_n: 0.0, pen_down: false, sample_ns: 0, hold: false }
    };
    let good = to_in(hold);
    let mut nan = good;
    nan.t_br_pen[7] = f64::NAN;
    let mut jump = good;
    jump.t_br_pen[3] += 0.10;
    let mut worst = 0.0f64;
    for tick in 0..1500u64 {
        if tick % 5 == 0 {
            let t = match tick {
                500 => nan,
                // 17 jumps in a row (85 ms): short of staleness, which would make the next target
                // a restart (accepted, to be reached by a handshake move; see guard.rs).
                600..=680 => jump,
                _ => good,
            };
            if let Ok(a) = guard.submit(tick, &t) {
                if tick == 0 {
                    clock.start_at(tick, a.goal, &cell.t_br_paper);
                } else {
                    clock.push(tick, tick * 1_000_000, a.goal);
                }
            }
        }
        let goal = clock.step(tick, false).unwrap();
        assert!(goal.pose.translation.vector.iter().all(|v| v.is_finite()));
        cell.step(&goal);
        if tick > 100 {
            worst = worst.max((cell.p_br_tip_true() - hold.translation.vector).norm());
        }
    }
    eprintln!(
        "rejections: non_finite {}, jump {}; worst deviation while holding {:.4} mm",
        guard.rejections(Rejection::NonFinite),
        guard.rejections(Rejection::Jump),
        worst * 1e3
    );
    assert_eq!(guard.rejections(Rejection::NonFinite), 1);
    assert_eq!(guard.rejections(Rejection::Jump), 17);
    assert!(worst < 0.5e-3, "moved {worst} m");
    // The stream stops: stale after 100 ticks.
    assert_eq!(guard.status(1495 + 99), TargetStatus::Fresh);
    assert_eq!(guard.status(1495 + 100), TargetStatus::Stale);
    // After staleness the jump target is a restart, not a step.
    let a = guard.submit(1495 + 100, &jump).unwrap();
    assert!(a.restart);
}
