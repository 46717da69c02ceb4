//! The last stage before a torque leaves rt-control: per-joint saturation at `tau_max`
//! (87/87/87/87/12/12/12 Nm), a rate limit of `rate_max` Nm per tick (1 Nm per 1 ms tick, i.e.
//! 1000 Nm/s, REFERENCE.md section 2) against the previous command sent, and NaN safety: a
//! command with any non-finite element is replaced, whole, by the last good command and flagged.
//! Every command returned satisfies `|tau_i| <= tau_max_i` and `|tau_i - tau_prev_i| <= rate_max`.

use crate::{DOF, Vec7};

/// Panda torque limits, Nm (REFERENCE.md section 2).
pub const TAU_MAX_NM: [f64; DOF] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// What the limiter did to one command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LimitReport {
    /// The computed command held a NaN or infinity; the last good command went out instead.
    pub non_finite: bool,
    /// At least one joint was saturated.
    pub saturated: bool,
    /// At least one joint was rate-limited.
    pub rate_limited: bool,
}

/// Saturation, rate limit, NaN guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLimiter {
    /// Per-joint bound, Nm.
    pub tau_max: [f64; DOF],
    /// Largest change per tick, Nm.
    pub rate_max: f64,
    last: Vec7,
    non_finite_count: u64,
}

impl Default for TorqueLimiter {
    /// Panda limits, 1 Nm per tick, starting from zero torque (what the robot applies when a
    /// session starts).
    fn default() -> Self {
        Self { tau_max: TAU_MAX_NM, rate_max: 1.0, last: Vec7::zeros(), non_finite_count: 0 }
    }
}

impl TorqueLimiter {
    /// A limiter with bounds `tau_max` Nm and `rate_max` Nm per tick, starting from zero torque.
    pub fn new(tau_max: [f64; DOF], rate_max: f64) -> Self {
        Self { tau_max, rate_max, ..Self::default() }
    }

    /// Starts the rate limit from `tau` (e.g. the robot's `tau_c` when taking over), Nm.
    pub fn reset(&mut self, tau: &Vec7) {
        self.last = if tau.iter().all(|t| t.is_finite()) { *tau } else { Vec7::zeros() };
    }

    /// The last command returned, Nm.
    pub fn last(&self) -> &Vec7 {
        &self.last
    }

    /// Commands replaced because they were not finite, since creation.
    pub fn non_finite_count(&self) -> u64 {
        self.non_finite_count
    }

    /// The command to send for computed torque `tau` (Nm) and what was done to it.
    pub fn apply(&mut self, tau: &Vec7) -> (Vec7, LimitReport) {
        let mut report = LimitReport::default();
        if tau.iter().any(|t| !t.is_finite()) {
            self.non_finite_count += 1;
            report.non_finite = true;
            // The last good command is within the limits already; re-sending it is a zero step.
            return (self.last, report);
        }
        let mut out = Vec7::zeros();
        for i in 0..DOF {
            let m = self.tau_max[i];
            let sat = tau[i].clamp(-m, m);
            report.saturated |= sat != tau[i];
            let step = (sat - self.last[i]).clamp(-self.rate_max, self.rate_max);
            report.rate_limited |= step != sat - self.last[i];
            out[i] = (self.last[i] + step).clamp(-m, m);
        }
        self.last = out;
        (out, report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn never_steps_beyond_the_limits() {
        let mut l = TorqueLimiter::default();
        let mut prev = Vec7::zeros();
        let mut seed = 12345u64;
        for k in 0..5000 {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let r = (seed >> 11) as f64 / (1u64 << 53) as f64;
            let tau = if k % 7 == 0 { Vec7::repeat(f64::NAN) } else { Vec7::repeat((r - 0.5) * 400.0) };
            let (out, rep) = l.apply(&tau);
            assert_eq!(rep.non_finite, k % 7 == 0);
            for i in 0..DOF {
                assert!(out[i].abs() <= TAU_MAX_NM[i]);
                assert!((out[i] - prev[i]).abs() <= 1.0 + 1e-12);
            }
            prev = out;
        }
        assert_eq!(l.non_finite_count(), 715);
    }

    #[test]
    fn a_reachable_command_passes_unchanged_and_nan_holds() {
        let mut l = TorqueLimiter::default();
        let tau = Vec7::from([0.5, -0.5, 0.2, 0.0, 0.1, -0.1, 0.05]);
        let (out, rep) = l.apply(&tau);
        assert_eq!(out, tau);
        assert_eq!(rep, LimitReport::default());
        let mut bad = tau;
        bad[3] = f64::INFINITY;
        let (out, rep) = l.apply(&bad);
        assert!(rep.non_finite);
        assert_eq!(out, tau);
        // Ramps to a saturated target at 1 Nm per tick.
        let (out, rep) = l.apply(&Vec7::repeat(100.0));
        assert!(rep.saturated && rep.rate_limited);
        assert!((out[0] - 1.5).abs() < 1e-12 && (out[6] - 1.05).abs() < 1e-12);
    }
}
