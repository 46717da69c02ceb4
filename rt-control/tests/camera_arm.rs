//! The camera arm in the simulator following 30 Hz joint targets through rt-control's follower and
//! joint impedance (as `TorqueLoop` drives it), with late commands (up to 15 ticks, re-used by the
//! robot): its joint speeds stay those of the targets, and the robot never stops it.

use avatar_core::config::Config;
use avatar_core::rng::SplitMix64;
use rt_control::camera::CameraFollower;
use rt_control::{JointImpedance, TorqueLimiter};
use shm_types::{CAMERA_ARM, DRAWING_ARM, RobotMode, TorqueCommand};
use sim::Simulator;

type V7 = nalgebra::SVector<f64, 7>;

#[test]
fn the_camera_arm_tracks_moving_targets_through_late_commands_without_a_reflex() {
    let cfg = Config::load(&Config::default_path()).unwrap();
    let mut sim = Simulator::from_config(&cfg).unwrap();
    let q0 = cfg.scene.camera_arm.q_start;
    let q_draw = cfg.scene.drawing_arm.q_start;
    let mut follower = CameraFollower::new(q0, cfg.planner.frame_ticks, 3 * cfg.planner.frame_ticks + 1);
    let gains = JointImpedance::default();
    let mut limiter = TorqueLimiter::new([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0], 1.0);
    let mut rng = SplitMix64(9);
    // Every joint swings 0.25 rad at its own frequency: peaks of 0.63-1.10 rad/s, about the
    // planner's 1 rad/s bound.
    let freq = |j: usize| 0.4 + 0.05 * j as f64;
    let (amplitude, tau) = (0.25, std::f64::consts::TAU);
    let (mut dq_max, mut err_max, mut late_ticks) = ([0.0f64; 7], 0.0f64, 0);
    let mut gap = 0;
    for k in 0..20_000u64 {
        let s = sim.robot_state();
        let t = k as f64 * 1e-3;
        if k % cfg.planner.frame_ticks == 0 {
            let q: [f64; 7] = std::array::from_fn(|j| q0[j] + amplitude * (tau * freq(j) * t).sin());
            assert!(follower.push(k, &q));
        }
        let (goal, v_goal) = follower.goal(k, 1e-3);
        let c = &s.arms[CAMERA_ARM];
        let (tau_c, _) = limiter.apply(&gains.torque(&goal, &v_goal, &V7::from(c.q), &V7::from(c.dq)));
        let d = &s.arms[DRAWING_ARM];
        let tau_d = gains.torque(&V7::from(q_draw), &V7::zeros(), &V7::from(d.q), &V7::from(d.dq));
        if k > 1000 {
            for j in 0..7 {
                dq_max[j] = dq_max[j].max(c.dq[j].abs());
                let want = q0[j] + amplitude * (tau * freq(j) * t).sin();
                err_max = err_max.max((c.q[j] - want).abs());
            }
        }
        if gap == 0 && rng.unit() < 0.004 {
            gap = 1 + (rng.unit() * 15.0) as u32;
        }
        if gap > 0 {
            gap -= 1;
            late_ticks += 1;
            sim.step(None);
        } else {
            let cmd =
                TorqueCommand { tick: k, tau_d: [tau_d.into(), tau_c.into()], enabled: [1, 1], ..Default::default() };
            sim.step(Some(&cmd));
        }
    }
    let state = sim.robot_state();
    println!("{late_ticks} late ticks; max |dq| {dq_max:?} rad/s; largest lag behind the path {err_max:.3} rad");
    assert!(late_ticks > 200);
    assert_ne!(state.arms[CAMERA_ARM].robot_mode(), RobotMode::Stopped, "{:?}", state.arms[CAMERA_ARM].stop_reason);
    for j in 0..7 {
        let peak = amplitude * tau * freq(j);
        assert!(dq_max[j] <= 1.1 * peak, "joint {}: {} rad/s for a path of {peak} rad/s", j + 1, dq_max[j]);
    }
    // One frame behind and the reference filter's lag: about 0.07 s at up to 1.1 rad/s.
    assert!(err_max < 0.1, "lag {err_max} rad");
}
