//! Minimum-jerk (quintic) Cartesian moves from a start pose to a goal pose, for the handshake
//! ("the arm moves smoothly to the first target") and for calibration moves.
//!
//! Time scaling `s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`, `tau = t / T` in [0, 1] (Flash and Hogan
//! 1985): zero velocity and acceleration at both ends. Position `p = p_0 + s (p_1 - p_0)`;
//! orientation `R = slerp(R_0, R_1, s)` (the shortest rotation, angle `theta`). Peaks:
//! `max ds/dtau = 15/8` at `tau = 1/2`, `max |d2s/dtau2| = 10 / sqrt(3)`. The duration is the
//! smallest `T >= min_duration` that keeps the pen tip under `v_max` (m/s) and `a_max` (m/s^2) and
//! the rotation under `w_max` (rad/s) and `dw_max` (rad/s^2).
//!
//! A Cartesian bound says nothing of the joints: a move whose pen turns about its own axis while
//! the arm swings across the sheet needs joint 7 to do both (a first hover at the pad's centre
//! asked it for 2.616 rad/s against its 2.61). [`MinJerk::within_joint_limits`] stretches a move
//! so that the joint path under it, `q(s)`, keeps every joint's velocity, acceleration and jerk
//! bound: with `s(t)`'s peaks above, `|dq/dt| <= |q'| 15/8 / T`, `|d2q/dt2| <= (|q''| (15/8)^2 +
//! |q'| 10/sqrt 3) / T^2`, and `|d3q/dt3| <= (3 |q''| 15/8 10/sqrt 3 + |q'| 60) / T^3` (the
//! `q'''` term left out: the path is a straight line and a slerp, whose joint path bends
//! slowly), each peak bounded as if they coincided.

use nalgebra::{Isometry3, Translation3, Vector3};

use crate::Vec6;

/// Peak of `ds/dtau`.
const PEAK_VEL: f64 = 15.0 / 8.0;
/// Peak of `|d2s/dtau2|`, at `tau = 1/2 -+ sqrt(3)/6`.
const PEAK_ACC: f64 = 5.773_502_691_896_258; // 10 / sqrt(3)
/// Peak of `|d3s/dtau3|`, at `tau = 0` and `1`.
const PEAK_JERK: f64 = 60.0;

/// One point of a move: pose, twist and acceleration, base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryPoint {
    /// Pose `T_bR_pen`.
    pub pose: Isometry3<f64>,
    /// `(v, w)`, m/s and rad/s.
    pub twist: Vec6,
    /// `(a, dw)`, m/s^2 and rad/s^2.
    pub accel: Vec6,
}

/// A minimum-jerk move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinJerk {
    start: Isometry3<f64>,
    goal: Isometry3<f64>,
    /// Translation `p_1 - p_0`, m.
    dp: Vector3<f64>,
    /// Rotation axis-angle from start to goal, base frame, rad.
    dr: Vector3<f64>,
    duration_s: f64,
}

impl MinJerk {
    /// A move over exactly `duration_s` (> 0; anything smaller is raised to 1 ms).
    pub fn with_duration(start: Isometry3<f64>, goal: Isometry3<f64>, duration_s: f64) -> Self {
        let dp = goal.translation.vector - start.translation.vector;
        let dr = (goal.rotation * start.rotation.inverse()).scaled_axis();
        let duration_s = if duration_s.is_finite() { duration_s.max(1e-3) } else { 1e-3 };
        Self { start, goal, dp, dr, duration_s }
    }

    /// A move whose duration respects the limits (see the module doc): `v_max` m/s, `a_max` m/s^2,
    /// `w_max` rad/s, `dw_max` rad/s^2, at least `min_duration_s`.
    pub fn with_limits(
        start: Isometry3<f64>,
        goal: Isometry3<f64>,
        v_max: f64,
        a_max: f64,
        w_max: f64,
        dw_max: f64,
        min_duration_s: f64,
    ) -> Self {
        let d = (goal.translation.vector - start.translation.vector).norm();
        let th = (goal.rotation * start.rotation.inverse()).angle();
        let t = [
            PEAK_VEL * d / v_max,
            (PEAK_ACC * d / a_max).sqrt(),
            PEAK_VEL * th / w_max,
            (PEAK_ACC * th / dw_max).sqrt(),
        ]
        .into_iter()
        .fold(min_duration_s, f64::max);
        Self::with_duration(start, goal, t)
    }

    /// The move stretched, never shortened, so that a joint path under it whose derivatives in the
    /// path parameter `s` are at most `dq_ds[i]` and `d2q_ds2[i]` (rad per whole move, rad per
    /// whole move squared) keeps joint `i` within `v_max[i]` rad/s, `a_max[i]` rad/s^2 and
    /// `j_max[i]` rad/s^3 (see the module doc).
    pub fn within_joint_limits(
        self,
        dq_ds: &[f64; crate::DOF],
        d2q_ds2: &[f64; crate::DOF],
        v_max: &[f64; crate::DOF],
        a_max: &[f64; crate::DOF],
        j_max: &[f64; crate::DOF],
    ) -> Self {
        let mut t = self.duration_s;
        for i in 0..crate::DOF {
            let (d1, d2) = (dq_ds[i].abs(), d2q_ds2[i].abs());
            t = t
                .max(PEAK_VEL * d1 / v_max[i])
                .max(((d2 * PEAK_VEL * PEAK_VEL + d1 * PEAK_ACC) / a_max[i]).sqrt())
                .max(((3.0 * d2 * PEAK_VEL * PEAK_ACC + d1 * PEAK_JERK) / j_max[i]).cbrt());
        }
        if t > self.duration_s { Self::with_duration(self.start, self.goal, t) } else { self }
    }

    /// The pose at the path parameter `s` (0 the start, 1 the goal; clamped).
    pub fn pose_at(&self, s: f64) -> Isometry3<f64> {
        let s = s.clamp(0.0, 1.0);
        let p = self.start.translation.vector + self.dp * s;
        Isometry3::from_parts(Translation3::from(p), self.start.rotation.slerp(&self.goal.rotation, s))
    }

    /// The duration, s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The goal pose.
    pub fn goal(&self) -> &Isometry3<f64> {
        &self.goal
    }

    /// The point at time `t_s` s since the start (clamped to [0, T]).
    pub fn sample(&self, t_s: f64) -> TrajectoryPoint {
        let big_t = self.duration_s;
        let tau = (t_s / big_t).clamp(0.0, 1.0);
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let s = 10.0 * t3 - 15.0 * t3 * tau + 6.0 * t3 * t2;
        let ds = (30.0 * t2 - 60.0 * t3 + 30.0 * t2 * t2) / big_t;
        let dds = (60.0 * tau - 180.0 * t2 + 120.0 * t3) / (big_t * big_t);
        let pose = self.pose_at(s);
        // Slerp about a fixed axis: w = ds * dr, dw = dds * dr.
        let v = self.dp * ds;
        let w = self.dr * ds;
        let a = self.dp * dds;
        let dw = self.dr * dds;
        TrajectoryPoint {
            pose,
            twist: Vec6::new(v.x, v.y, v.z, w.x, w.y, w.z),
            accel: Vec6::new(a.x, a.y, a.z, dw.x, dw.y, dw.z),
        }
    }

    /// True once `t_s >= T`.
    pub fn done(&self, t_s: f64) -> bool {
        t_s >= self.duration_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn poses() -> (Isometry3<f64>, Isometry3<f64>) {
        let a = Isometry3::new(Vector3::new(0.3, 0.0, 0.4), Vector3::new(3.1, 0.0, 0.0));
        let b = Isometry3::new(Vector3::new(0.45, -0.1, 0.0), Vector3::new(3.0, 0.2, 0.1));
        (a, b)
    }

    #[test]
    fn ends_at_rest_and_at_the_poses() {
        let (a, b) = poses();
        let m = MinJerk::with_duration(a, b, 2.0);
        let p0 = m.sample(0.0);
        let p1 = m.sample(2.0);
        assert!((p0.pose.translation.vector - a.translation.vector).norm() < 1e-12);
        assert!((p1.pose.translation.vector - b.translation.vector).norm() < 1e-12);
        assert!(p1.pose.rotation.angle_to(&b.rotation) < 1e-9);
        assert!(p0.twist.norm() < 1e-12 && p1.twist.norm() < 1e-12);
        assert!(p0.accel.norm() < 1e-12 && p1.accel.norm() < 1e-12);
        assert!(m.done(2.0) && !m.done(1.999));
    }

    #[test]
    fn twist_and_acceleration_match_finite_differences() {
        let (a, b) = poses();
        let m = MinJerk::with_duration(a, b, 1.5);
        let h = 1e-6;
        for k in 1..15 {
            let t = k as f64 * 0.1;
            let (pm, p, pp) = (m.sample(t - h), m.sample(t), m.sample(t + h));
            let v = (pp.pose.translation.vector - pm.pose.translation.vector) / (2.0 * h);
            let w = (pp.pose.rotation * pm.pose.rotation.inverse()).scaled_axis() / (2.0 * h);
            let acc = (pp.twist - pm.twist) / (2.0 * h);
            assert!((v - p.twist.fixed_rows::<3>(0)).norm() < 1e-6);
            assert!((w - p.twist.fixed_rows::<3>(3)).norm() < 1e-6);
            assert!((acc - p.accel).norm() < 1e-5);
        }
    }

    #[test]
    fn duration_respects_the_speed_limits() {
        let (a, b) = poses();
        let (v_max, a_max, w_max, dw_max) = (0.1, 0.5, 0.5, 2.0);
        let m = MinJerk::with_limits(a, b, v_max, a_max, w_max, dw_max, 0.5);
        let (mut v_peak, mut a_peak, mut w_peak) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..=10_000 {
            let p = m.sample(m.duration_s() * k as f64 / 10_000.0);
            v_peak = v_peak.max(p.twist.fixed_rows::<3>(0).norm());
            w_peak = w_peak.max(p.twist.fixed_rows::<3>(3).norm());
            a_peak = a_peak.max(p.accel.fixed_rows::<3>(0).norm());
        }
        assert!(v_peak <= v_max * (1.0 + 1e-9) && a_peak <= a_max * (1.0 + 1e-6) && w_peak <= w_max * (1.0 + 1e-9));
        // ... and is the tightest such (one of them is reached).
        assert!(v_peak > 0.999 * v_max || a_peak > 0.999 * a_max || w_peak > 0.999 * w_max);
    }

    #[test]
    fn a_move_stretched_to_the_joints_keeps_their_velocity_acceleration_and_jerk() {
        // A joint path q(s) = a s + b s^2 under the move: q' = a + 2 b s, q'' = 2 b.
        let (p0, p1) = poses();
        let a: [f64; 7] = [1.2, -0.4, 0.3, 0.8, -2.0, 0.1, 2.5];
        let b: [f64; 7] = [0.3, 0.2, -0.1, 0.0, 0.5, -0.05, 0.4];
        let d1: [f64; 7] = core::array::from_fn(|i| (a[i] + 2.0 * b[i]).abs().max(a[i].abs()));
        let d2: [f64; 7] = core::array::from_fn(|i| 2.0 * b[i].abs());
        let (v, acc, jerk) = ([2.175 * 0.8; 7], [7.5; 7], [3750.0; 7]);
        let quick = MinJerk::with_limits(p0, p1, 1.7, 13.0, 2.5, 25.0, 0.05);
        let m = quick.within_joint_limits(&d1, &d2, &v, &acc, &jerk);
        assert!(m.duration_s() > quick.duration_s(), "the joints need longer than the Cartesian limits");
        assert_eq!(m.within_joint_limits(&d1, &d2, &v, &acc, &jerk).duration_s(), m.duration_s(), "stretched once");
        // The joint path's derivatives in time by finite differences of q(s(t)).
        let t_end = m.duration_s();
        let h = t_end / 20_000.0;
        let s_of = |t: f64| {
            let tau = (t / t_end).clamp(0.0, 1.0);
            10.0 * tau.powi(3) - 15.0 * tau.powi(4) + 6.0 * tau.powi(5)
        };
        let q = |i: usize, t: f64| a[i] * s_of(t) + b[i] * s_of(t).powi(2);
        let mut ratio = 0.0f64;
        for i in 0..7 {
            for k in 2..20_000 - 1 {
                let t = k as f64 * h;
                let vel = (q(i, t + h) - q(i, t - h)) / (2.0 * h);
                let ac = (q(i, t + h) - 2.0 * q(i, t) + q(i, t - h)) / (h * h);
                let je =
                    (q(i, t + 2.0 * h) - 2.0 * q(i, t + h) + 2.0 * q(i, t - h) - q(i, t - 2.0 * h)) / (2.0 * h * h * h);
                assert!(vel.abs() <= v[i] * 1.001 && ac.abs() <= acc[i] * 1.001 && je.abs() <= jerk[i] * 1.001);
                ratio = ratio.max(vel.abs() / v[i]).max(ac.abs() / acc[i]);
            }
        }
        // Not far longer than it needs: some joint comes within 20 % of a bound.
        assert!(ratio > 0.8, "the tightest joint at {ratio} of its bound");
    }
}
