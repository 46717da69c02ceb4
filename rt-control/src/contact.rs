//! Contact shaping `rho` in [0, 1] (REFERENCE.md section 6): the force branch is faded out when
//! the pen tip has travelled too far past its target along the force direction, which is what
//! happens when the paper is not where the target says (contact lost: the force branch would
//! otherwise accelerate the arm into free space).
//!
//! Input: `overshoot_m = (p - p_d) . d_f` (m), the signed distance of the pen tip beyond its
//! target along the force direction `d_f = -n` (into the paper). While pressing it is the
//! spring's compression plus the paper's deviation from the target plane (a few mm);
//! while the tip is still above its target it is negative (approach) and `rho = 1`.
//! `rho = 1` for `overshoot_m <= band_m`, a C1 smoothstep down to 0 at `band_m + fade_m`, 0 beyond.

/// The shaping function.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactShaping {
    /// Overshoot still in contact, m. Default 0.010 (pen travel 8 mm + calibration error).
    pub band_m: f64,
    /// Width of the fade to 0 beyond the band, m. Default 0.005.
    pub fade_m: f64,
}

impl Default for ContactShaping {
    fn default() -> Self {
        Self { band_m: 0.010, fade_m: 0.005 }
    }
}

impl ContactShaping {
    /// `rho` for `overshoot_m` (m). A non-finite input gives 0.
    pub fn rho(&self, overshoot_m: f64) -> f64 {
        if !overshoot_m.is_finite() {
            return 0.0;
        }
        if self.fade_m <= 0.0 {
            return if overshoot_m <= self.band_m { 1.0 } else { 0.0 };
        }
        let s = ((overshoot_m - self.band_m) / self.fade_m).clamp(0.0, 1.0);
        1.0 - s * s * (3.0 - 2.0 * s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_inside_zero_beyond_smooth_and_monotone_between() {
        let c = ContactShaping::default();
        assert_eq!(c.rho(-0.05), 1.0);
        assert_eq!(c.rho(0.0025), 1.0);
        assert_eq!(c.rho(0.010), 1.0);
        assert_eq!(c.rho(0.016), 0.0);
        assert!((c.rho(0.0125) - 0.5).abs() < 1e-12);
        let mut last = 1.0;
        for k in 0..=1000 {
            let r = c.rho(0.009 + k as f64 * 7e-6);
            assert!(r <= last && (last - r) < 0.01, "a step at {k}");
            last = r;
        }
        assert_eq!(c.rho(f64::NAN), 0.0);
    }
}
