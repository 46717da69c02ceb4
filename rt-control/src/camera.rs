//! The camera arm's joint target: targets arrive at 30 Hz (one camera frame); the arm follows a
//! smooth per-tick interpolation between the last two, and holds where it is when they stop.

use crate::{DOF, Vec7};

/// Follows joint targets arriving every `period_ticks`, one target behind (so it always
/// interpolates between two known targets), and holds when none came for `stale_ticks`.
#[derive(Debug, Clone)]
pub struct CameraFollower {
    period_ticks: u64,
    stale_ticks: u64,
    from: Vec7,
    to: Vec7,
    since: u64,
    last_target_tick: Option<u64>,
    /// The most a target may differ from the current goal per joint, rad (a larger jump is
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
            max_jump_rad: 0.5,
            rejected: 0,
        }
    }

    /// Targets refused (non-finite or a jump).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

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

    /// The joint goal and its velocity for `tick`, dt s per tick. Holds (zero velocity) at the
    /// reached goal when the targets went stale.
    pub fn goal(&mut self, tick: u64, dt: f64) -> (Vec7, Vec7) {
        let stale = self.last_target_tick.is_some_and(|t| tick.saturating_sub(t) > self.stale_ticks);
        if stale {
            let here = self.at(tick);
            self.from = here;
            self.to = here;
            self.last_target_tick = None;
        }
        let moving = tick.saturating_sub(self.since) < self.period_ticks && self.from != self.to;
        let v = if moving { (self.to - self.from) / (self.period_ticks as f64 * dt) } else { Vec7::zeros() };
        (self.at(tick), v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_between_targets_and_holds_when_they_stop() {
        let mut f = CameraFollower::new([0.0; 7], 33, 100);
        assert_eq!(f.goal(0, 1e-3).0, Vec7::zeros());
        let mut q = [0.0; 7];
        q[0] = 0.033;
        assert!(f.push(10, &q));
        // Halfway through the frame, halfway there; velocity = step / frame.
        let (g, v) = f.goal(10 + 16, 1e-3);
        assert!((g[0] - 0.016).abs() < 1e-12 && (v[0] - 1.0).abs() < 1e-12);
        assert!((f.goal(10 + 33, 1e-3).0[0] - 0.033).abs() < 1e-12);
        // A jump and a NaN are refused; the goal stays smooth.
        q[1] = 2.0;
        assert!(!f.push(50, &q));
        q[1] = f64::NAN;
        assert!(!f.push(51, &q));
        assert_eq!(f.rejected(), 2);
        // A new target mid-way continues from where the goal is, without a step.
        q[1] = 0.0;
        q[0] = 0.066;
        assert!(f.push(60, &q));
        let before = f.goal(60, 1e-3).0;
        assert!((before[0] - 0.033).abs() < 1e-12);
        // Stale: no target for more than 100 ticks: hold where it is, at rest.
        let (g, v) = f.goal(300, 1e-3);
        assert!((g[0] - 0.066).abs() < 1e-12 && v == Vec7::zeros());
        assert_eq!(f.goal(400, 1e-3).0, g);
    }
}
