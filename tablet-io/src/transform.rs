//! The space transformation (DESIGN.md "One stroke sample, end to end", step 1): a normalised
//! tablet sample to the pen-tip pose on the paper and the force to press with.
//!
//! # The pen frame
//!
//! `pen` has its origin at the tip and its **z axis along the pen's tip direction**: from the
//! back of the pen towards the tip, so it points *into* the paper (`z_pen = -z_paper`) for an
//! upright pen. The controller aligns the flange's z with it (the pen is held along the flange's
//! z, DESIGN.md "Scene defaults").
//!
//! DESIGN.md's rotation, taken literally, is `R = Rz(pi/2 - OA) Rx(OE)`
//! ([`r_paper_pen_design_literal`]). For an upright pen (`OE = pi/2`) that puts the pen's axis on
//! the frame's **y** (`y = +z_paper`, pointing out of the paper, towards the back of the pen) and
//! lays z in the paper plane; and its y leans towards `(-cos OA, sin OA)` in the paper plane,
//! the mirror image of the azimuth of the position map `(x W, y H)`. So no fixed rotation appended
//! to it gives "z into the paper, leaning towards the azimuth". This module uses instead
//!
//! ```text
//! R_paper_pen = Rot(k, pi/2 - OE) * Rx(pi),   k = (-sin OA, cos OA, 0) = z_paper x a,
//! a = (cos OA, sin OA, 0)  (the azimuth direction, in paper axes)
//! ```
//!
//! `Rx(pi)` is the upright pen (`x_pen = x_paper`, `y_pen = -y_paper`, `z_pen = -z_paper`); the
//! rotation about `k` leans the back of the pen by `pi/2 - OE` towards the azimuth, so the tip
//! direction makes the angle `pi/2 - OE` with `-z_paper`. Because the tablet's x and y map onto
//! the paper's x and y one to one, the same azimuth direction on the tablet and on the paper are
//! the same vector: position and lean stay consistent. It equals DESIGN's literal rotation (with
//! the azimuth mirrored, `OA -> pi - OA`, and `Rx(pi/2)` appended to bring its y axis onto -z) up
//! to a roll about the pen axis, which DESIGN ties to the azimuth: near an upright pen the azimuth
//! is ill-defined (it jumps with the last unit of tilt), and a roll that follows it would spin
//! the robot's wrist. Here the roll stays continuous through the upright pose (at `OE = pi/2` the
//! rotation is `Rx(pi)` whatever the azimuth).

use avatar_core::config::Config;
use nalgebra::{Isometry3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use shm_types::TabletSample;

use crate::sample::{IN_RANGE, TOUCH};

/// The rotation of the pen frame in the paper frame for altitude `altitude_rad` (`OE`, pi/2 =
/// upright) and azimuth `azimuth_rad` (`OA`, in the tablet's = the paper's x-y plane, from +x
/// towards +y, the direction the back of the pen leans to). See the module doc.
pub fn r_paper_pen(altitude_rad: f64, azimuth_rad: f64) -> UnitQuaternion<f64> {
    let lean_rad = core::f64::consts::FRAC_PI_2 - altitude_rad;
    let k = Unit::new_unchecked(Vector3::new(-azimuth_rad.sin(), azimuth_rad.cos(), 0.0));
    UnitQuaternion::from_axis_angle(&k, lean_rad) * upright()
}

/// The upright pen: `Rx(pi)` (`x_pen = x_paper`, `y_pen = -y_paper`, `z_pen = -z_paper`).
fn upright() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI)
}

/// DESIGN.md's `Rz(pi/2 - OA) Rx(OE)` exactly as written, for comparison (its pen axis is y, out
/// of the paper; see the module doc). Not used to build targets.
pub fn r_paper_pen_design_literal(altitude_rad: f64, azimuth_rad: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), core::f64::consts::FRAC_PI_2 - azimuth_rad)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), altitude_rad)
}

/// The tablet-to-paper map and the pressure-to-force map, from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpaceMap {
    /// Paper size `[W, H]`: long edge (paper x), short edge (paper y), m. Tablet x in `[0, 1]`
    /// spans W, tablet y spans H.
    pub paper_size_m: [f64; 2],
    /// Force at zero pressure while the pen is down, N (`F_min`).
    pub force_min_n: f64,
    /// Force at full pressure, N (`F_max`).
    pub force_max_n: f64,
    /// Height of the tip above the paper along the paper normal while the pen is up, m.
    pub pen_up_height_m: f64,
}

impl SpaceMap {
    /// From `scene.paper.size_m` and `[tablet]`.
    pub fn from_config(cfg: &Config) -> Self {
        Self {
            paper_size_m: cfg.scene.paper.size_m,
            force_min_n: cfg.tablet.force_min_n,
            force_max_n: cfg.tablet.force_max_n,
            pen_up_height_m: cfg.tablet.pen_up_height_m,
        }
    }

    /// `F = F_min + P (F_max - F_min)`, N, with the pressure `P` clamped into `[0, 1]`.
    pub fn force_n(&self, pressure: f64) -> f64 {
        self.force_min_n + pressure.clamp(0.0, 1.0) * (self.force_max_n - self.force_min_n)
    }

    /// `T_paper_pen` for a (validated) sample: the tip at `(x W, y H, 0)` while `pen_down`, or
    /// raised to `(x W, y H, pen_up_height_m)` along the paper normal while not; the rotation
    /// [`r_paper_pen`].
    pub fn t_paper_pen(&self, s: &TabletSample, pen_down: bool) -> Isometry3<f64> {
        let z = if pen_down { 0.0 } else { self.pen_up_height_m };
        Isometry3::from_parts(
            Translation3::new(s.x * self.paper_size_m[0], s.y * self.paper_size_m[1], z),
            r_paper_pen(s.altitude_rad, s.azimuth_rad),
        )
    }
}

/// Whether a sample asks for the pen on the paper: tip touching and the tool in range.
pub fn is_pen_down(s: &TabletSample) -> bool {
    s.buttons & TOUCH != 0 && s.buttons & IN_RANGE != 0
}

/// The wire format of every pose (moved to avatar-core, where every process finds it).
pub use avatar_core::row_major::{PoseError, from_row_major, to_row_major};

#[cfg(test)]
mod tests {
    use core::f64::consts::{FRAC_PI_2, PI};

    use super::*;
    use crate::sample::{IN_RANGE, TOUCH};

    const Z_PAPER: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

    fn map() -> SpaceMap {
        SpaceMap { paper_size_m: [0.42, 0.297], force_min_n: 1.0, force_max_n: 5.0, pen_up_height_m: 0.015 }
    }

    fn sample(x: f64, y: f64, altitude_rad: f64, azimuth_rad: f64) -> TabletSample {
        TabletSample { x, y, pressure: 0.5, altitude_rad, azimuth_rad, buttons: TOUCH | IN_RANGE, ..Default::default() }
    }

    fn z_axis(r: &UnitQuaternion<f64>) -> Vector3<f64> {
        r * Vector3::z()
    }

    #[test]
    fn an_upright_pen_points_into_the_paper_whatever_the_azimuth() {
        for az in [0.0, 0.3, 2.0, 4.5, 6.2] {
            let r = r_paper_pen(FRAC_PI_2, az);
            assert!((z_axis(&r) + Z_PAPER).norm() < 1e-12, "az {az}: z_pen = {}", z_axis(&r));
            // No roll with the (ill-defined) azimuth of an upright pen.
            assert!((r * Vector3::x() - Vector3::x()).norm() < 1e-12);
        }
    }

    #[test]
    fn a_tilted_pen_leans_by_the_complement_of_its_altitude_towards_the_azimuth() {
        for (alt, az) in [(1.2, 0.0), (1.0, 0.7), (0.6, 2.5), (1.4, 4.0), (0.9, 5.9)] {
            let z = z_axis(&r_paper_pen(alt, az));
            let angle = z.angle(&(-Z_PAPER));
            assert!((angle - (FRAC_PI_2 - alt)).abs() < 1e-12, "alt {alt}: angle {angle}");
            // The back of the pen (-z) leans towards (cos az, sin az) in the paper plane.
            let back = -z;
            let h = Vector3::new(back.x, back.y, 0.0).normalize();
            assert!((h - Vector3::new(az.cos(), az.sin(), 0.0)).norm() < 1e-12, "az {az}: {h}");
            assert!(back.z > 0.0);
        }
    }

    #[test]
    fn design_literal_formula_has_the_pen_axis_on_y_and_mirrors_the_azimuth() {
        // What DESIGN.md's Rz(pi/2 - OA) Rx(OE) gives, checked so that the module doc stays true.
        let r = r_paper_pen_design_literal(FRAC_PI_2, 0.8);
        assert!((r * Vector3::y() - Z_PAPER).norm() < 1e-12);
        assert!((r * Vector3::z()).z.abs() < 1e-12, "z lies in the paper");
        // Our tip direction is DESIGN's -y with the azimuth mirrored, for any pen.
        for (alt, az) in [(1.1, 0.4), (0.7, 2.0), (1.3, 5.0)] {
            let ours = z_axis(&r_paper_pen(alt, az));
            let design_y = r_paper_pen_design_literal(alt, PI - az) * Vector3::y();
            assert!((ours + design_y).norm() < 1e-12, "alt {alt} az {az}");
        }
    }

    #[test]
    fn tablet_corners_map_to_paper_corners() {
        let m = map();
        for (x, y, px, py) in
            [(0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.42, 0.0), (0.0, 1.0, 0.0, 0.297), (1.0, 1.0, 0.42, 0.297)]
        {
            let t = m.t_paper_pen(&sample(x, y, FRAC_PI_2, 0.0), true);
            assert!((t.translation.vector - Vector3::new(px, py, 0.0)).norm() < 1e-15);
        }
    }

    #[test]
    fn pen_up_raises_the_tip_along_the_paper_normal() {
        let m = map();
        let s = sample(0.25, 0.5, 1.1, 0.3);
        let down = m.t_paper_pen(&s, true);
        let up = m.t_paper_pen(&s, false);
        assert!((up.translation.vector - down.translation.vector - 0.015 * Z_PAPER).norm() < 1e-15);
        assert_eq!(up.rotation, down.rotation);
        assert!(!is_pen_down(&TabletSample { buttons: TOUCH, ..s }));
        assert!(!is_pen_down(&TabletSample { buttons: IN_RANGE, ..s }));
        assert!(is_pen_down(&s));
    }

    #[test]
    fn force_map_endpoints_and_clamping() {
        let m = map();
        assert_eq!(m.force_n(0.0), 1.0);
        assert_eq!(m.force_n(1.0), 5.0);
        assert_eq!(m.force_n(0.25), 2.0);
        assert_eq!(m.force_n(-0.5), 1.0);
        assert_eq!(m.force_n(3.0), 5.0);
    }

    #[test]
    fn nominal_paper_of_the_shipped_config() {
        let cfg = Config::load(&Config::default_path()).unwrap();
        let t = cfg.nominal_t_br_paper();
        // Independently, with general 4x4 matrices: T_w_bR^-1 (LU inverse) * T_w_paper.
        let w_br = cfg.scene.drawing_arm.base.to_isometry().to_homogeneous();
        let w_paper = cfg.scene.paper.nominal.to_isometry().to_homogeneous();
        let expect = w_br.try_inverse().unwrap() * w_paper;
        assert!((t.to_homogeneous() - expect).abs().max() < 1e-12);
        // The shipped scene: the paper lies flat, z up in the base frame.
        assert!((t.rotation * Z_PAPER - Z_PAPER).norm() < 1e-9);
    }
}
