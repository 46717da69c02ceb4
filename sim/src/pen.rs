//! The spring-loaded pen touching the paper.
//!
//! The tip is massless and slides in the holder along the pen axis against a spring. Touching the
//! paper plane, the tip penetrates the plane by `delta` (as if the spring were relaxed); the spring
//! is compressed by `s = delta / cos(theta)` along the axis (theta between the axis and the paper
//! normal) and the paper pushes back along its normal with `N = k delta + d (-v_n)` (the spring's
//! normal stiffness for a pen held close to perpendicular, which is how it draws). Beyond the
//! travel the holder bottoms out on a stiff stop. Sliding friction is Coulomb, regularised below
//! `v_eps`: `F_t = -mu N v_t / sqrt(|v_t|^2 + v_eps^2)`. The plane extends beyond the sheet (the
//! table is under it), but ink lands only on the sheet.

use avatar_core::config::PenSpringConfig;
use nalgebra::{Isometry3, Vector3};

/// The contact as it is at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Contact {
    /// Force of the paper on the pen tip, world frame, N.
    pub f_w: Vector3<f64>,
    /// Normal force, N (>= 0).
    pub normal_force_n: f64,
    /// Spring compression along the pen axis, m.
    pub compression_m: f64,
    /// The tip (relaxed) in the paper frame, m.
    pub p_paper_tip: Vector3<f64>,
    /// Touching at all.
    pub in_contact: bool,
    /// Pressing harder than the ink threshold, on the sheet.
    pub inking: bool,
}

/// The paper (its true pose) and the pen's spring.
#[derive(Debug, Clone)]
pub struct PenContact {
    /// Spring and contact parameters.
    pub spring: PenSpringConfig,
    /// `T_w_paper`, the sheet's true pose.
    pub t_w_paper: Isometry3<f64>,
    /// Sheet size (paper x, y), m.
    pub size_m: [f64; 2],
}

/// Below this |cos(theta)| the pen is treated as lying on the paper (no axial compression model).
const MIN_COS: f64 = 0.2;

impl PenContact {
    /// The contact for the tip at `p_w_tip` (world, relaxed spring) moving at `v_w_tip`, with the
    /// pen axis (flange towards tip, unit) `axis_w`.
    pub fn evaluate(&self, p_w_tip: &Vector3<f64>, v_w_tip: &Vector3<f64>, axis_w: &Vector3<f64>) -> Contact {
        let p = self.t_w_paper.inverse_transform_point(&(*p_w_tip).into()).coords;
        let delta = -p.z;
        if delta <= 0.0 {
            return Contact { p_paper_tip: p, ..Contact::default() };
        }
        let n_w = self.t_w_paper.rotation * Vector3::z();
        let cos = (-axis_w.dot(&n_w)).max(MIN_COS);
        let s = delta / cos;
        let k = self.spring.stiffness_n_per_m;
        let v_n = v_w_tip.dot(&n_w);
        let mut normal = k * delta - self.spring.damping_n_s_per_m * v_n;
        if s > self.spring.travel_m {
            normal += self.spring.hard_stop_stiffness_n_per_m * (s - self.spring.travel_m) * cos;
        }
        let normal = normal.max(0.0);
        let v_t = v_w_tip - n_w * v_n;
        let eps = self.spring.friction_velocity_m_s;
        let f_t = -v_t * (self.spring.friction_coefficient * normal / (v_t.norm_squared() + eps * eps).sqrt());
        let on_sheet = (0.0..=self.size_m[0]).contains(&p.x) && (0.0..=self.size_m[1]).contains(&p.y);
        Contact {
            f_w: n_w * normal + f_t,
            normal_force_n: normal,
            compression_m: s,
            p_paper_tip: p,
            in_contact: true,
            inking: on_sheet && normal > self.spring.ink_threshold_n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pen() -> PenContact {
        PenContact {
            spring: PenSpringConfig {
                stiffness_n_per_m: 2000.0,
                travel_m: 0.008,
                damping_n_s_per_m: 15.0,
                hard_stop_stiffness_n_per_m: 5e4,
                friction_coefficient: 0.25,
                friction_velocity_m_s: 0.005,
                ink_threshold_n: 0.3,
            },
            t_w_paper: Isometry3::translation(0.3, -0.2, -0.05),
            size_m: [0.42, 0.297],
        }
    }

    #[test]
    fn perpendicular_press_follows_the_spring() {
        let c = pen().evaluate(&Vector3::new(0.4, -0.1, -0.0525), &Vector3::zeros(), &-Vector3::z());
        assert!(c.in_contact && c.inking);
        assert!((c.compression_m - 0.0025).abs() < 1e-12);
        assert!((c.normal_force_n - 5.0).abs() < 1e-9);
        assert!((c.f_w - Vector3::new(0.0, 0.0, 5.0)).norm() < 1e-9);
    }

    #[test]
    fn above_the_paper_nothing_and_off_the_sheet_no_ink() {
        let p = pen();
        assert!(!p.evaluate(&Vector3::new(0.4, -0.1, -0.049), &Vector3::zeros(), &-Vector3::z()).in_contact);
        let c = p.evaluate(&Vector3::new(0.1, -0.1, -0.0525), &Vector3::zeros(), &-Vector3::z());
        assert!(c.in_contact && !c.inking);
    }

    #[test]
    fn friction_opposes_sliding_and_is_bounded_by_mu_n() {
        let c = pen().evaluate(&Vector3::new(0.4, -0.1, -0.0525), &Vector3::new(0.05, 0.0, 0.0), &-Vector3::z());
        assert!(c.f_w.x < 0.0);
        assert!(c.f_w.x.abs() <= 0.25 * c.normal_force_n + 1e-12);
        assert!(c.f_w.x.abs() > 0.24 * c.normal_force_n);
    }

    #[test]
    fn bottoming_out_is_much_stiffer() {
        let p = pen();
        let at_travel = p.evaluate(&Vector3::new(0.4, -0.1, -0.058), &Vector3::zeros(), &-Vector3::z()).normal_force_n;
        let beyond = p.evaluate(&Vector3::new(0.4, -0.1, -0.059), &Vector3::zeros(), &-Vector3::z()).normal_force_n;
        assert!(beyond - at_travel > 40.0);
    }
}
