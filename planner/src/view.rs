//! How well a camera pose would show a point of the sheet: the projected resolution of the paper
//! there, in pixels per millimetre, and the readability weight the planner's objective gives it.
//!
//! For a pinhole camera with focal lengths `fx`, `fy` (pixels) at centre `c`, optical axis `a`
//! (unit), a point `p` of a plane with unit normal `n` (towards the camera's side) images an
//! element of area `dA` onto
//!
//! ```text
//! dA_img = fx fy cos(theta) r / z^3 dA,   r = |p - c|,  z = (p - c) . a,  cos(theta) = -(p - c) . n / r
//! ```
//!
//! pixels (the solid angle `dA cos(theta) / r^2`, times `f^2 / cos^3(phi)` pixels per steradian at
//! the angle `phi` off the axis, `cos(phi) = z / r`). The resolution is its square root, the
//! geometric mean of the resolutions along the paper's two directions: a grazing angle counts
//! against it as the square root of the cosine, a distance as its inverse. The camera process
//! measures the same quantity in its rendered frame by projecting millimetre steps on the paper
//! ([`camera::measure`](../../camera/measure/index.html)), a separate computation the planner's
//! prediction is checked against.

use nalgebra::{Isometry3, Vector3};

/// The planner's objective (`[planner] objective`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// The seed paper's (Alg. 3): every unhidden point in the field of view counts fully, however
    /// small or oblique it appears.
    Seed,
    /// Each point's term weighted by how readable the pose shows it ([`ViewModel::readability`]).
    Readable,
}

impl Objective {
    /// `"seed"` or `"readable"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "seed" => Some(Objective::Seed),
            "readable" => Some(Objective::Readable),
            _ => None,
        }
    }

    /// The config's name of it.
    pub fn as_str(&self) -> &'static str {
        match self {
            Objective::Seed => "seed",
            Objective::Readable => "readable",
        }
    }
}

/// The camera as the planner models it, and the readability rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewModel {
    /// Focal lengths, pixels (from the field of view and the image size).
    pub fx: f64,
    pub fy: f64,
    /// The image's size, pixels.
    pub width_px: f64,
    pub height_px: f64,
    /// Resolution past which more does not help, px/mm: a point seen at least this well weighs
    /// fully. Default 2.0.
    pub saturation_px_per_mm: f64,
    /// `sin` of the grazing-angle floor: a point seen at a smaller angle to the sheet's plane
    /// weighs nothing. Default sin 20 deg.
    pub grazing_floor_sin: f64,
    /// Share of each half of the image (from the edge inwards) over which a point's weight falls
    /// to 0 at the edge, so the pen tip and the ink stay well inside the frame. Default 0.15.
    pub frame_margin: f64,
    /// A point seen at least this well counts as legible, px/mm. Default 1.0.
    pub legible_px_per_mm: f64,
    /// The pen tip's term: this share of the canvas's total weight, counted when the tip is in
    /// view and unhidden (times the frame-margin factor). Default 0.5.
    pub pen_tip_share: f64,
}

impl Default for ViewModel {
    fn default() -> Self {
        ViewModel::from_fov([1280, 720], [69.0, 42.0])
    }
}

impl ViewModel {
    /// A camera of `resolution` pixels spanning `fov_deg` (horizontal, vertical), with the
    /// default readability rule.
    pub fn from_fov(resolution: [usize; 2], fov_deg: [f64; 2]) -> Self {
        let [fx, fy] = avatar_core::config::CameraConfig::focal_px(resolution, fov_deg);
        ViewModel {
            fx,
            fy,
            width_px: resolution[0] as f64,
            height_px: resolution[1] as f64,
            saturation_px_per_mm: 2.0,
            grazing_floor_sin: 20f64.to_radians().sin(),
            frame_margin: 0.15,
            legible_px_per_mm: 1.0,
            pen_tip_share: 0.5,
        }
    }

    /// The projected resolution of the plane with unit normal `n_w` at `p_w` seen from a camera
    /// at `c_w` with optical axis `a_w` (unit), px/mm; 0 when the point is behind the camera or
    /// the plane is seen from behind. Allocation-free.
    #[inline]
    pub fn px_per_mm(&self, c_w: &Vector3<f64>, a_w: &Vector3<f64>, n_w: &Vector3<f64>, p_w: &Vector3<f64>) -> f64 {
        let d = p_w - c_w;
        let r = d.norm();
        let z = d.dot(a_w);
        let cos = -d.dot(n_w) / r;
        if z <= 0.0 || cos <= 0.0 {
            return 0.0;
        }
        (self.fx * self.fy * cos * r / (z * z * z)).sqrt() * 1e-3
    }

    /// [`ViewModel::readability`] of a point at `p_cam` (optical frame, in view) on a plane whose
    /// normal in the optical frame is `n_cam`, from optical-frame quantities only (the planner's
    /// inner loop). The same value as `readability(p_cam, px_per_mm(..), elevation_sin(..), ..)`.
    ///
    /// No square root: `cos(theta) r` is `-p_cam . n_cam`, and the grazing floor is compared
    /// squared against `|p_cam|^2`; one division, `1 / z`.
    #[inline]
    pub fn readability_cam(&self, p_cam: &Vector3<f64>, n_cam: &Vector3<f64>, tan_h: f64, tan_v: f64) -> f64 {
        let z = p_cam.z;
        // r cos(theta): positive on the side of the sheet the camera sees.
        let r_cos = -p_cam.dot(n_cam);
        let floor = self.grazing_floor_sin;
        if z <= 0.0 || r_cos <= 0.0 || r_cos * r_cos < floor * floor * p_cam.norm_squared() {
            return 0.0;
        }
        let inv_z = 1.0 / z;
        let sat_m = self.saturation_px_per_mm * 1e3;
        let area = (self.fx * self.fy / (sat_m * sat_m) * r_cos * inv_z * inv_z * inv_z).min(1.0);
        area * self.edge_factor_inv_z(p_cam, inv_z, tan_h, tan_v)
    }

    /// 1 inside the frame's margin, falling linearly to 0 at the image's edge.
    #[inline]
    pub fn edge_factor(&self, p_cam: &Vector3<f64>, tan_h: f64, tan_v: f64) -> f64 {
        self.edge_factor_inv_z(p_cam, 1.0 / p_cam.z, tan_h, tan_v)
    }

    /// [`ViewModel::edge_factor`] given `1 / p_cam.z` (`p_cam.z > 0`).
    #[inline]
    fn edge_factor_inv_z(&self, p_cam: &Vector3<f64>, inv_z: f64, tan_h: f64, tan_v: f64) -> f64 {
        if self.frame_margin <= 0.0 {
            return 1.0;
        }
        let e = (p_cam.x.abs() / tan_h).max(p_cam.y.abs() / tan_v) * inv_z;
        ((1.0 - e) / self.frame_margin).clamp(0.0, 1.0)
    }

    /// The sine of the angle between the ray to `p_w` and the plane of unit normal `n_w`.
    #[inline]
    pub fn elevation_sin(c_w: &Vector3<f64>, n_w: &Vector3<f64>, p_w: &Vector3<f64>) -> f64 {
        let d = p_w - c_w;
        -d.dot(n_w) / d.norm()
    }

    /// How readable a point in the optical frame `p_cam` (z forward; inside the field of view)
    /// of resolution `px_per_mm` and elevation sine `elev_sin` is, in [0, 1]: the projected area
    /// against the saturation's (`(r / r_sat)^2`, at most 1), 0 below the grazing floor, falling
    /// linearly to 0 over the frame's margin. `tan_h`, `tan_v`: the half field of view's tangents.
    #[inline]
    pub fn readability(&self, p_cam: &Vector3<f64>, px_per_mm: f64, elev_sin: f64, tan_h: f64, tan_v: f64) -> f64 {
        if elev_sin < self.grazing_floor_sin || p_cam.z <= 0.0 {
            return 0.0;
        }
        let area = (px_per_mm / self.saturation_px_per_mm).powi(2).min(1.0);
        area * self.edge_factor(p_cam, tan_h, tan_v)
    }
}

/// The camera's centre and optical axis in the world, from `T_w_cam`.
#[inline]
pub fn centre_and_axis(t_w_cam: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (t_w_cam.translation.vector, t_w_cam.rotation * Vector3::z())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Translation3, UnitQuaternion};

    fn looking_down(height_m: f64) -> Isometry3<f64> {
        // Optical z along world -z.
        Isometry3::from_parts(
            Translation3::new(0.0, 0.0, height_m),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        )
    }

    /// The closed form against projecting millimetre steps with the pinhole model.
    fn projected_px_per_mm(m: &ViewModel, t_w_cam: &Isometry3<f64>, p_w: &Vector3<f64>, n_w: &Vector3<f64>) -> f64 {
        let e1 = n_w.cross(&Vector3::x()).try_normalize(1e-9).unwrap_or_else(|| n_w.cross(&Vector3::y()).normalize());
        let e2 = n_w.cross(&e1);
        let proj = |q: Vector3<f64>| {
            let p = t_w_cam.inverse_transform_point(&Point3::from(q));
            Vector3::new(m.fx * p.x / p.z, m.fy * p.y / p.z, 0.0)
        };
        let h = 1e-4;
        let (o, a, b) = (proj(*p_w), proj(p_w + e1 * h), proj(p_w + e2 * h));
        ((a - o).cross(&(b - o)).norm()).sqrt() / (h * 1e3)
    }

    #[test]
    fn face_on_resolution_is_the_focal_length_over_the_distance() {
        let m = ViewModel::default();
        let t = looking_down(0.5);
        let (c, a) = centre_and_axis(&t);
        let r = m.px_per_mm(&c, &a, &Vector3::z(), &Vector3::zeros());
        assert!((r - (m.fx * m.fy).sqrt() / 500.0).abs() < 1e-9, "{r}");
    }

    #[test]
    fn the_closed_form_matches_projected_steps_off_axis_and_oblique() {
        let m = ViewModel::default();
        // A camera 0.3 m to the side, 0.5 m up, turned towards a point off its axis.
        let eye = Point3::new(0.3, -0.2, 0.5);
        let t = Isometry3::face_towards(&eye, &Point3::new(-0.05, 0.1, 0.0), &Vector3::z());
        let (c, a) = centre_and_axis(&t);
        let n = Vector3::new(0.05, -0.03, 1.0).normalize();
        for p in [Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.1, 0.05, 0.0), Vector3::new(-0.12, 0.08, 0.01)] {
            let closed = m.px_per_mm(&c, &a, &n, &p);
            let steps = projected_px_per_mm(&m, &t, &p, &n);
            assert!((closed / steps - 1.0).abs() < 1e-3, "{closed} vs {steps} at {p:?}");
        }
    }

    #[test]
    fn the_optical_frame_form_equals_the_world_form() {
        let m = ViewModel { saturation_px_per_mm: 3.0, ..ViewModel::default() };
        let (tan_h, tan_v) = ((34.5f64).to_radians().tan(), (21f64).to_radians().tan());
        let t = Isometry3::face_towards(&Point3::new(0.25, -0.3, 0.45), &Point3::new(0.0, 0.05, 0.0), &Vector3::z());
        let (c, a) = centre_and_axis(&t);
        let n = Vector3::new(0.02, 0.01, 1.0).normalize();
        let n_cam = t.rotation.inverse() * n;
        for p in [Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.08, 0.1, 0.0), Vector3::new(-0.1, -0.05, 0.0)] {
            let p_cam = t.inverse_transform_point(&Point3::from(p)).coords;
            let world =
                m.readability(&p_cam, m.px_per_mm(&c, &a, &n, &p), ViewModel::elevation_sin(&c, &n, &p), tan_h, tan_v);
            let cam = m.readability_cam(&p_cam, &n_cam, tan_h, tan_v);
            assert!((world - cam).abs() < 1e-12 && world > 0.0, "{world} vs {cam}");
        }
    }

    #[test]
    fn a_grazing_view_is_not_readable_and_a_close_one_saturates() {
        let m = ViewModel::default();
        let (tan_h, tan_v) = ((34.5f64).to_radians().tan(), (21f64).to_radians().tan());
        let on_axis = Vector3::new(0.0, 0.0, 0.5);
        assert_eq!(m.readability(&on_axis, 5.0, 1.0, tan_h, tan_v), 1.0);
        assert_eq!(m.readability(&on_axis, 5.0, 0.1, tan_h, tan_v), 0.0, "10 deg to the sheet");
        let half = m.readability(&on_axis, m.saturation_px_per_mm * 0.5f64.sqrt(), 1.0, tan_h, tan_v);
        assert!((half - 0.5).abs() < 1e-12, "half the area weighs half: {half}");
        // At the image's edge nothing; a point 95 % of the way there, a third.
        let edge = Vector3::new(tan_h * 0.5, 0.0, 0.5);
        assert_eq!(m.readability(&edge, 5.0, 1.0, tan_h, tan_v), 0.0);
        let near_edge = Vector3::new(tan_h * 0.5 * 0.95, 0.0, 0.5);
        assert!((m.readability(&near_edge, 5.0, 1.0, tan_h, tan_v) - 1.0 / 3.0).abs() < 1e-9);
    }
}
