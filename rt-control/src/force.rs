//! Force PI along the paper normal (REFERENCE.md section 6):
//! `F_f = F_d + K_p e_F + K_i integral(e_F) dt`, `e_F = F_d - F_ext`, all scalars in N along the
//! force direction (into the paper, `-n`), `F_ext` with the robot's sign (what the pen applies to
//! the paper, positive while pressing).
//!
//! Gains. libfranka's force example uses `k_p = 1`, `k_i = 2 1/s` on a robot that is otherwise free
//! along the force direction. Here the arm presses a 2000 N/m pen spring under the low normal
//! stiffness of the impedance and the estimate is low-pass filtered (50 Hz in the simulator, like
//! the robot's), so the proportional gain multiplies the contact's stiffness by `1 + K_p`: the
//! default keeps `K_p = 0.5` (a visibly damped contact) and raises `K_i` to `10 1/s` (settles the
//! static error left by the normal spring and the friction in ~0.1-0.3 s). No derivative term.
//!
//! Anti-windup: the integral's contribution `K_i integral` is clamped to `+-integral_limit_n`, the
//! integration stops while the output is saturated in the same direction, and it is scaled by the
//! caller's gate (`alpha rho`) so that nothing accumulates while the branch is shaped off. The
//! output is clamped to `[0, output_max_n]`: a pen can push, not pull.

/// Gains and limits of the force PI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceGains {
    /// Proportional gain, 1 (N/N). Default 0.5.
    pub k_p: f64,
    /// Integral gain, 1/s. Default 10.
    pub k_i: f64,
    /// Bound on `|K_i integral(e_F)|`, N. Default 3.
    pub integral_limit_n: f64,
    /// Largest force the branch commands, N. Default 15.
    pub output_max_n: f64,
}

impl Default for ForceGains {
    fn default() -> Self {
        Self { k_p: 0.5, k_i: 10.0, integral_limit_n: 3.0, output_max_n: 15.0 }
    }
}

/// The force PI with its integrator.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForcePi {
    /// Gains.
    pub gains: ForceGains,
    /// `K_i integral(e_F) dt`, N.
    integral_n: f64,
}

impl ForcePi {
    /// A PI with `gains` and an empty integrator.
    pub fn new(gains: ForceGains) -> Self {
        Self { gains, integral_n: 0.0 }
    }

    /// Empties the integrator (pen lifted, contact lost, phase change).
    pub fn reset(&mut self) {
        self.integral_n = 0.0;
    }

    /// The integral's contribution, N.
    pub fn integral_n(&self) -> f64 {
        self.integral_n
    }

    /// One cycle of `dt` s: desired force `f_d` N, estimated force `f_ext` N (both along the force
    /// direction), `gate` in [0, 1] (the tank's `alpha` times the contact's `rho`; the integrator
    /// advances by `gate dt`). Returns `F_f`, N, in `[0, output_max_n]`. A non-finite input leaves
    /// the integrator untouched and returns `f_d` clamped (0 if `f_d` is not finite either).
    pub fn update(&mut self, f_d: f64, f_ext: f64, dt: f64, gate: f64) -> f64 {
        let g = &self.gains;
        if !(f_d.is_finite() && f_ext.is_finite() && dt.is_finite() && gate.is_finite()) {
            return if f_d.is_finite() { f_d.clamp(0.0, g.output_max_n) } else { 0.0 };
        }
        let e = f_d - f_ext;
        let unsat = f_d + g.k_p * e + self.integral_n;
        let pushing_out = (unsat >= g.output_max_n && e > 0.0) || (unsat <= 0.0 && e < 0.0);
        if !pushing_out {
            self.integral_n = (self.integral_n + g.k_i * e * dt * gate.clamp(0.0, 1.0))
                .clamp(-g.integral_limit_n, g.integral_limit_n);
        }
        (f_d + g.k_p * e + self.integral_n).clamp(0.0, g.output_max_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_the_desired_force_it_feeds_forward_f_d() {
        let mut pi = ForcePi::default();
        for _ in 0..1000 {
            assert!((pi.update(3.0, 3.0, 1e-3, 1.0) - 3.0).abs() < 1e-12);
        }
        assert_eq!(pi.integral_n(), 0.0);
    }

    #[test]
    fn integral_removes_a_static_loss() {
        // A plant that loses 0.5 N of whatever is commanded: F_ext = F_f - 0.5, first order, 20 ms.
        let mut pi = ForcePi::default();
        let mut f_ext = 0.0;
        for _ in 0..3000 {
            let f = pi.update(3.0, f_ext, 1e-3, 1.0);
            f_ext += (f - 0.5 - f_ext) * (1e-3 / 0.02);
        }
        assert!((f_ext - 3.0).abs() < 1e-3, "{f_ext}");
        assert!((pi.integral_n() - 0.5).abs() < 1e-3);
    }

    #[test]
    fn anti_windup_clamps_and_reset_empties() {
        let mut pi = ForcePi::default();
        // No contact at all: the error stays 3 N for 10 s.
        for _ in 0..10_000 {
            let f = pi.update(3.0, 0.0, 1e-3, 1.0);
            assert!(f <= pi.gains.output_max_n);
        }
        assert!(pi.integral_n() <= pi.gains.integral_limit_n + 1e-12);
        pi.reset();
        assert_eq!(pi.integral_n(), 0.0);
        // Gated off: nothing accumulates.
        for _ in 0..1000 {
            pi.update(3.0, 0.0, 1e-3, 0.0);
        }
        assert_eq!(pi.integral_n(), 0.0);
    }

    #[test]
    fn never_pulls_and_survives_nan() {
        let mut pi = ForcePi::default();
        assert_eq!(pi.update(1.0, 20.0, 1e-3, 1.0), 0.0);
        let i = pi.integral_n();
        assert_eq!(pi.update(3.0, f64::NAN, 1e-3, 1.0), 3.0);
        assert_eq!(pi.integral_n(), i);
        assert_eq!(pi.update(f64::NAN, 1.0, 1e-3, 1.0), 0.0);
    }
}
