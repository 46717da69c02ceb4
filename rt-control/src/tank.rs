//! The energy tank that keeps the force branch passive (REFERENCE.md section 6).
//!
//! Tank energy `T = x_t^2 / 2` (J). Each cycle of `dt` s:
//! `T <- max(0, T + dt (beta P_d - alpha P_f))`, with
//! - `P_d = xdot~^T D xdot~ >= 0` (W), the power the impedance's damping dissipates, which refills
//!   the tank (`xdot~ = xdot - xdot_d`: the damper acts on the velocity error, see `impedance.rs`);
//! - `P_f = xdot^T rho F_f` (W), the power the (unscaled) force branch would inject into the robot;
//! - `alpha`: 1 while `T >= T_low + band`, 0 at and below `T_low`, and a C1 smoothstep in between
//!   (the "small band to avoid chattering"), evaluated from the energy *before* the update, so the
//!   caller scales the force branch with the same `alpha` the tank books;
//! - `beta`: 1 while `T <= T_high`, else 0 (the tank does not hoard energy).
//!
//! Because `alpha` reaches 0 at `T_low > 0`, a force branch that keeps injecting energy switches
//! itself off before the tank is empty; the `max(0, .)` guards the last cycle regardless.

/// Tank thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TankConfig {
    /// Energy at start and after [`EnergyTank::reset`], J. Default 3.
    pub initial_j: f64,
    /// `T_low`, J: below it the force branch is off. Default 1 (REFERENCE.md).
    pub low_j: f64,
    /// Width of the band above `T_low` over which `alpha` goes from 0 to 1, J. Default 0.25.
    pub band_j: f64,
    /// `T_high`, J: above it the damping no longer refills. Default 5.
    pub high_j: f64,
}

impl Default for TankConfig {
    fn default() -> Self {
        Self { initial_j: 3.0, low_j: 1.0, band_j: 0.25, high_j: 5.0 }
    }
}

/// The tank.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyTank {
    /// Thresholds.
    pub config: TankConfig,
    energy_j: f64,
}

impl Default for EnergyTank {
    fn default() -> Self {
        Self::new(TankConfig::default())
    }
}

impl EnergyTank {
    /// A tank filled to `config.initial_j`.
    pub fn new(config: TankConfig) -> Self {
        Self { config, energy_j: config.initial_j }
    }

    /// Refills to `initial_j` (a new session).
    pub fn reset(&mut self) {
        self.energy_j = self.config.initial_j;
    }

    /// `T`, J.
    pub fn energy_j(&self) -> f64 {
        self.energy_j
    }

    /// The tank state `x_t = sqrt(2 T)`, sqrt(J).
    pub fn x_t(&self) -> f64 {
        (2.0 * self.energy_j).sqrt()
    }

    /// `alpha` in [0, 1] for the current energy.
    pub fn alpha(&self) -> f64 {
        let c = &self.config;
        if c.band_j <= 0.0 {
            return if self.energy_j >= c.low_j { 1.0 } else { 0.0 };
        }
        let s = ((self.energy_j - c.low_j) / c.band_j).clamp(0.0, 1.0);
        s * s * (3.0 - 2.0 * s)
    }

    /// `beta` in {0, 1} for the current energy.
    pub fn beta(&self) -> f64 {
        if self.energy_j <= self.config.high_j { 1.0 } else { 0.0 }
    }

    /// One cycle: books `dt (beta P_d - alpha P_f)` with the gates of the energy before the update
    /// and returns the `alpha` used. `p_d` W (a negative or non-finite value counts as 0), `p_f` W
    /// (a non-finite value switches the branch off for this cycle and books nothing).
    pub fn update(&mut self, p_d: f64, p_f: f64, dt: f64) -> f64 {
        let alpha = self.alpha();
        let beta = self.beta();
        let p_d = if p_d.is_finite() { p_d.max(0.0) } else { 0.0 };
        if !p_f.is_finite() {
            self.energy_j = (self.energy_j + dt * beta * p_d).max(0.0);
            return 0.0;
        }
        self.energy_j = (self.energy_j + dt * (beta * p_d - alpha * p_f)).max(0.0);
        alpha
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn never_below_zero_whatever_the_drain() {
        let mut t = EnergyTank::new(TankConfig { band_j: 0.0, ..TankConfig::default() });
        for k in 0..10_000 {
            t.update(0.0, 1e4 * (1.0 + (k as f64).sin()), 1e-3);
            assert!(t.energy_j() >= 0.0);
        }
        let mut t = EnergyTank::default();
        for _ in 0..10_000 {
            t.update(0.0, 50.0, 1e-3);
            assert!(t.energy_j() >= 0.0);
        }
    }

    #[test]
    fn books_the_energy_of_a_constructed_power_sequence() {
        // Stays inside (T_low + band, T_high): alpha = beta = 1, so T_end = T_0 + sum dt (P_d - P_f).
        let mut t = EnergyTank::default();
        let dt = 1e-3;
        let mut expected = t.energy_j();
        for k in 0..4000 {
            let ph = k as f64 * 0.01;
            let p_d = 0.5 + 0.5 * ph.sin().abs();
            let p_f = 0.5 + 0.6 * ph.cos();
            expected += dt * (p_d - p_f);
            assert_eq!(t.update(p_d, p_f, dt), 1.0);
            assert!(t.energy_j() > 1.25 && t.energy_j() < 5.0);
        }
        assert!((t.energy_j() - expected).abs() < 1e-12, "{} vs {expected}", t.energy_j());
        assert!((t.x_t().powi(2) / 2.0 - t.energy_j()).abs() < 1e-12);
    }

    #[test]
    fn alpha_falls_to_zero_when_the_force_branch_keeps_injecting() {
        let mut t = EnergyTank::default();
        let dt = 1e-3;
        let p_f = 2.0; // 2 W into the robot, no dissipation
        let mut injected = 0.0;
        let mut last_alpha = 1.0;
        for _ in 0..20_000 {
            let a = t.update(0.0, p_f, dt);
            assert!(a <= last_alpha + 1e-15, "alpha rose while draining");
            last_alpha = a;
            injected += a * p_f * dt;
        }
        // The smooth gate approaches 0 as T approaches T_low (the drain is proportional to alpha).
        assert!(t.alpha() < 1e-4, "alpha {}", t.alpha());
        // Passivity: what the branch injected never exceeds what the tank held above zero.
        let c = TankConfig::default();
        assert!(injected <= c.initial_j - t.energy_j() + 1e-12);
        assert!(t.energy_j() >= c.low_j - 1e-9);
        // Damping refills it and the branch comes back.
        for _ in 0..1000 {
            t.update(2.0, 0.0, dt);
        }
        assert_eq!(t.alpha(), 1.0);
    }

    #[test]
    fn beta_stops_the_refill_above_t_high() {
        let mut t = EnergyTank::default();
        for _ in 0..100_000 {
            t.update(10.0, 0.0, 1e-3);
        }
        assert!(t.energy_j() <= t.config.high_j + 10.0 * 1e-3 + 1e-12);
        assert_eq!(t.beta(), 0.0);
    }
}
