//! Minimum-jerk (quintic) Cartesian moves from a start pose to a goal pose, for the handshake
//! ("the arm moves smoothly to the first target") and for calibration moves.
//!
//! Time scaling `s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`, `tau = t / T` in [0, 1] (Flash and Hogan
//! 1985): zero velocity and acceleration at both ends. Position `p = p_0 + s (p_1 - p_0)`;
//! orientation `R = slerp(R_0, R_1, s)` (the shortest rotation, angle `theta`). Peaks:
//! `max ds/dtau = 15/8` at `tau = 1/2`, `max |d2s/dtau2| = 10 / sqrt(3)`. The duration is the
//! smallest `T >= min_duration` that keeps the pen tip under `v_max` (m/s) and `a_max` (m/s^2) and
//! the rotation under `w_max` (rad/s) and `dw_max` (rad/s^2).

use nalgebra::{Isometry3, Translation3, Vector3};

use crate::Vec6;

/// Peak of `ds/dtau`.
const PEAK_VEL: f64 = 15.0 / 8.0;
/// Peak of `|d2s/dtau2|`, at `tau = 1/2 -+ sqrt(3)/6`.
const PEAK_ACC: f64 = 5.773_502_691_896_258; // 10 / sqrt(3)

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
        let p = self.start.translation.vector + self.dp * s;
        let r = self.start.rotation.slerp(&self.goal.rotation, s);
        let pose = Isometry3::from_parts(Translation3::from(p), r);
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
}
