//! The camera arm's joint target: targets arrive at 30 Hz (one camera frame); the arm follows a
//! smooth reference through them, and holds where it is when they stop.
//!
//! The targets are first joined by straight segments, one frame behind (so the follower always
//! interpolates between two known targets). That piecewise-linear path has a velocity step at
//! every target, and a joint impedance fed such steps (through the robot's torque filter and rate
//! limit) rings: in simulation the camera arm's joints oscillated past their velocity limits and
//! the reflex stopped the arm. So the goal is the path through a critically damped second-order
//! filter (natural frequency `omega_n`): position and velocity are continuous, the velocity never
//! overshoots the path's (monotone response to a velocity step), and a ramp is followed with a
//! lag of `2 v / omega_n` (33 ms at the default 60 rad/s). Before the filter the path is
//! slew-limited to `v_max` per joint; the filter's impulse response is non-negative with unit
//! area, so the reference velocity never exceeds `v_max` whatever the targets do (a planner
//! restarting from a moving arm, a teleoperation burst).

use crate::{DOF, Vec7};

/// Default natural frequency of the reference filter, rad/s (about 10 Hz: settles within two
/// camera frames).
pub const REFERENCE_OMEGA_RAD_S: f64 = 60.0;
/// Default joint speed limit of the reference, rad/s (the Panda's limits are 2.175 for joints 1-4
/// and 2.61 for 5-7; the rest is room for the impedance's tracking error; the planner asks for at
/// most 1.0).
pub const REFERENCE_V_MAX_RAD_S: f64 = 1.3;

/// Follows joint targets arriving every `period_ticks` (see the module docs), and holds when none
/// came for `stale_ticks`.
#[derive(Debug, Clone)]
pub struct CameraFollower {
    period_ticks: u64,
    stale_ticks: u64,
    from: Vec7,
    to: Vec7,
    since: u64,
    last_target_tick: Option<u64>,
    /// The slew-limited path.
    q_path: Vec7,
    /// The filtered reference and its velocity.
    q_ref: Vec7,
    v_ref: Vec7,
    /// Natural frequency of the reference filter, rad/s.
    pub omega_rad_s: f64,
    /// Largest joint speed of the reference, rad/s.
    pub v_max_rad_s: f64,
    /// The most a target may differ from the current path per joint, rad (a larger jump is
    /// refused and counted).
    pub max_jump_rad: f64,
    rejected: u64,
}

impl CameraFollower {
    /// Starts holding `q_hold`.
    pub fn new(q_hold: [f64; DOF], period_ticks: u64, stale_ticks: u64) -> Self {
        let q = Vec7::from(q_hold);
        Self {
            period_ticks: period_ticks.max(1),
            stale_ticks,
            from: q,
            to: q,
            since: 0,
            last_target_tick: None,
            q_path: q,
            q_ref: q,
            v_ref: Vec7::zeros(),
            omega_rad_s: REFERENCE_OMEGA_RAD_S,
            v_max_rad_s: REFERENCE_V_MAX_RAD_S,
            max_jump_rad: 0.5,
            rejected: 0,
        }
    }

    /// Targets refused (non-finite or a jump).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The piecewise-linear path at `tick`.
    fn at(&self, tick: u64) -> Vec7 {
        let s = ((tick.saturating_sub(self.since)) as f64 / self.period_ticks as f64).min(1.0);
        self.from + (self.to - self.from) * s
    }

    /// A new target `q_d` at `tick`; returns false if it was refused.
    pub fn push(&mut self, tick: u64, q_d: &[f64; DOF]) -> bool {
        let q = Vec7::from(*q_d);
        let now = self.at(tick);
        if q.iter().any(|v| !v.is_finite()) || (q - now).amax() > self.max_jump_rad {
            self.rejected += 1;
            return false;
        }
        self.from = now;
        self.to = q;
        self.since = tick;
        self.last_target_tick = Some(tick);
        true
    }

    /// The joint goal, its velocity and its acceleration for `tick`, one call per tick of `dt` s.
    /// When the targets went stale the path stops where the reference is, and the reference
    /// comes to rest there.
    pub fn goal(&mut self, tick: u64, dt: f64) -> (Vec7, Vec7, Vec7) {
        let stale = self.last_target_tick.is_some_and(|t| tick.saturating_sub(t) > self.stale_ticks);
        if stale {
            self.from = self.q_ref;
            self.to = self.q_ref;
            self.q_path = self.q_ref;
            self.last_target_tick = None;
        }
        let step = self.v_max_rad_s * dt;
        let towards = self.at(tick) - self.q_path;
        self.q_path += towards.map(|d| d.clamp(-step, step));
        let path = self.q_path;
        // Critically damped: a = w^2 (path - q) - 2 w v, semi-implicit Euler (stable for w dt < 1).
        let w = self.omega_rad_s;
        let a = (path - self.q_ref) * (w * w) - self.v_ref * (2.0 * w);
        self.v_ref += a * dt;
        self.q_ref += self.v_ref * dt;
        (self.q_ref, self.v_ref, a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_targets_smoothly_and_holds_when_they_stop() {
        let dt = 1e-3;
        let mut f = CameraFollower::new([0.0; 7], 33, 100);
        assert_eq!(f.goal(0, dt).0, Vec7::zeros());
        // A target every frame, 0.033 rad apart: a ramp at 1 rad/s.
        let (mut v_max, mut dv_max, mut v_prev) = (0.0f64, 0.0f64, 0.0);
        let mut q = [0.0; 7];
        for k in 1..400u64 {
            if k % 33 == 0 && k <= 330 {
                q[0] = 0.033 * (k / 33) as f64;
                assert!(f.push(k, &q));
            }
            let (g, v, _) = f.goal(k, dt);
            v_max = v_max.max(v[0]);
            dv_max = dv_max.max((v[0] - v_prev).abs());
            v_prev = v[0];
            if k == 300 {
                // Steady ramp: velocity 1 rad/s, lagging the path by 2 v / w (and one frame).
                assert!((v[0] - 1.0).abs() < 0.02, "v {}", v[0]);
                let path = 0.033 * (k as f64 / 33.0 - 1.0);
                assert!((path - g[0] - 2.0 / REFERENCE_OMEGA_RAD_S).abs() < 0.003, "lag {}", path - g[0]);
            }
        }
        assert!(v_max <= 1.0 + 1e-9, "the velocity overshot: {v_max}");
        // Continuous velocity: no step larger than w^2 * lag * dt-ish (here < 0.07 rad/s per tick).
        assert!(dv_max < 0.07, "velocity step {dv_max} rad/s in one tick");
        // A target 0.4 rad away (accepted: below the jump limit) is approached at v_max at most.
        q[2] = 0.4;
        assert!(f.push(400, &q));
        let mut v2 = 0.0f64;
        for k in 400..700 {
            v2 = v2.max(f.goal(k, dt).1[2].abs());
        }
        assert!(v2 <= REFERENCE_V_MAX_RAD_S + 1e-9 && v2 > 0.9 * REFERENCE_V_MAX_RAD_S, "v {v2}");
        // A jump and a NaN are refused.
        q[1] = 2.0;
        assert!(!f.push(701, &q));
        q[1] = f64::NAN;
        assert!(!f.push(702, &q));
        assert_eq!(f.rejected(), 2);
        // Stale: no target for more than 100 ticks: it comes to rest where the reference was then
        // (within millimetres of the last target).
        let mut g = Vec7::zeros();
        let mut v = Vec7::zeros();
        for k in 702..1800 {
            (g, v, _) = f.goal(k, dt);
        }
        assert!((g[0] - 0.33).abs() < 3e-3 && v.amax() < 1e-6, "{g:?} {v:?}");
    }
}
