//! The paper's plane from touched points (runs once, before drawing; allocation allowed).
//!
//! - [`surface_point_from_touch`]: the pen tip is held against the paper under force control; the
//!   relaxed tip (the kinematic tip as if the spring were relaxed) is then below the surface by the
//!   spring's compression `F_ext . a / k_spring` along the pen axis `a` (flange towards tip), so
//!   the surface point is `p_relaxed - a (F_ext . a) / k_spring`.
//! - [`fit_plane`]: least squares over >= 5 points: the centroid and the eigenvector of the
//!   scatter matrix with the smallest eigenvalue (total least squares: perpendicular distances).
//!   The normal is oriented out of the paper, towards the arm (`normal . towards > 0`); the plane
//!   is `{x : normal . x = offset_m}`.
//! - [`paper_frame`]: touching a plane observes its normal and its offset along the normal, but
//!   not where the sheet lies within the plane nor its yaw about the normal. The calibrated frame
//!   keeps the nominal corner projected onto the fitted plane (along the fitted normal) and the
//!   nominal x axis projected onto the plane; z is the fitted normal and y = z x x.

use nalgebra::{Isometry3, Matrix3, Rotation3, SymmetricEigen, Translation3, UnitQuaternion, Vector3};

/// Least squares fit of a plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneFit {
    /// Unit normal, out of the paper (towards the arm), base frame.
    pub normal: Vector3<f64>,
    /// `normal . x` for points x on the plane, m.
    pub offset_m: f64,
    /// Centroid of the points, base frame, m.
    pub centroid: Vector3<f64>,
    /// RMS perpendicular distance of the points from the plane, m.
    pub rms_residual_m: f64,
    /// Points used.
    pub points: usize,
}

/// Why a plane could not be fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CalibrationError {
    /// Fewer than 5 points.
    TooFewPoints {
        /// How many there were.
        got: usize,
    },
    /// A point was not finite.
    NonFinite,
    /// The points are (nearly) collinear: the plane is not determined.
    Degenerate,
    /// The orientation hint is perpendicular to the fitted normal.
    AmbiguousOrientation,
}

impl core::fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::TooFewPoints { got } => write!(f, "plane fit needs at least 5 touched points, got {got}"),
            Self::NonFinite => write!(f, "a touched point is not finite"),
            Self::Degenerate => write!(f, "the touched points are collinear"),
            Self::AmbiguousOrientation => write!(f, "the normal's orientation hint is parallel to the plane"),
        }
    }
}

impl std::error::Error for CalibrationError {}

/// The plane through `points` (base frame, m), normal oriented so that `normal . towards > 0`.
pub fn fit_plane(points: &[Vector3<f64>], towards: &Vector3<f64>) -> Result<PlaneFit, CalibrationError> {
    if points.len() < 5 {
        return Err(CalibrationError::TooFewPoints { got: points.len() });
    }
    if points.iter().any(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(CalibrationError::NonFinite);
    }
    let centroid = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let scatter = points.iter().fold(Matrix3::zeros(), |s, p| {
        let d = p - centroid;
        s + d * d.transpose()
    });
    let eig = SymmetricEigen::new(scatter);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let (l0, l1) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
    // The in-plane spread must dominate the out-of-plane one in two directions.
    if l1 <= 1e-12 || l1 <= 100.0 * l0.max(0.0) && l1 < 1e-8 {
        return Err(CalibrationError::Degenerate);
    }
    let mut normal: Vector3<f64> = eig.eigenvectors.column(order[0]).into_owned().normalize();
    let side = normal.dot(towards);
    if side.abs() < 1e-9 {
        return Err(CalibrationError::AmbiguousOrientation);
    }
    if side < 0.0 {
        normal = -normal;
    }
    let offset_m = normal.dot(&centroid);
    let ss: f64 = points.iter().map(|p| (normal.dot(p) - offset_m).powi(2)).sum();
    Ok(PlaneFit { normal, offset_m, centroid, rms_residual_m: (ss / points.len() as f64).sqrt(), points: points.len() })
}

/// `T_bR_paper` calibrated: the nominal frame moved onto the fitted plane (see the module doc).
pub fn paper_frame(t_br_paper_nominal: &Isometry3<f64>, fit: &PlaneFit) -> Isometry3<f64> {
    let n = fit.normal;
    let o = t_br_paper_nominal.translation.vector;
    let o_fit = o - n * (n.dot(&o) - fit.offset_m);
    let x_nom = t_br_paper_nominal.rotation * Vector3::x();
    let mut x = x_nom - n * x_nom.dot(&n);
    if x.norm() < 1e-9 {
        // The nominal x is along the fitted normal (impossible for a sane nominal): use y instead.
        let y_nom = t_br_paper_nominal.rotation * Vector3::y();
        x = n.cross(&(y_nom - n * y_nom.dot(&n)));
    }
    let x = x.normalize();
    let y = n.cross(&x);
    let r = Matrix3::from_columns(&[x, y, n]);
    isometry(&r, &o_fit)
}

/// The surface point touched: relaxed tip `p_tip_relaxed` (base frame, m), pen axis `axis`
/// (unit, flange towards tip, base frame), estimated force the pen applies `f_ext_hat` (N, robot's
/// sign, base frame), pen spring `k_spring` N/m. A pulling (negative) axial force counts as 0.
pub fn surface_point_from_touch(
    p_tip_relaxed: &Vector3<f64>,
    axis: &Vector3<f64>,
    f_ext_hat: &Vector3<f64>,
    k_spring: f64,
) -> Vector3<f64> {
    let a = axis.normalize();
    let compression = (f_ext_hat.dot(&a) / k_spring).max(0.0);
    p_tip_relaxed - a * compression
}

/// An isometry from a rotation matrix (orthonormal) and a translation.
pub(crate) fn isometry(r: &Matrix3<f64>, p: &Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*p),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform noise in [-a, a] from a fixed-seed LCG.
    struct Noise(u64);
    impl Noise {
        fn next(&mut self, a: f64) -> f64 {
            self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * a
        }
    }

    fn tilted() -> Isometry3<f64> {
        Isometry3::new(Vector3::new(0.6, -0.21, -0.048), Vector3::new(0.0021, -0.0016, 1.5743))
    }

    #[test]
    fn noisy_points_on_a_tilted_plane_give_its_normal_and_offset() {
        let t = tilted();
        let mut noise = Noise(7);
        let mut pts = Vec::new();
        for i in 0..3 {
            for j in 0..3 {
                let p_paper = Vector3::new(0.06 + 0.15 * i as f64, 0.05 + 0.1 * j as f64, noise.next(2e-5));
                pts.push(t.transform_point(&p_paper.into()).coords);
            }
        }
        let fit = fit_plane(&pts, &Vector3::z()).unwrap();
        let n_true = t.rotation * Vector3::z();
        let ang = fit.normal.angle(&n_true).to_degrees();
        let off = fit.offset_m - n_true.dot(&t.translation.vector);
        assert!(ang < 0.01, "normal off by {ang} deg");
        assert!(off.abs() < 5e-5, "offset off by {off} m");
        assert!(fit.rms_residual_m < 2e-5 && fit.rms_residual_m > 0.0);
        eprintln!(
            "plane fit: normal {ang:.2e} deg, offset {:.2e} mm, rms {:.2e} mm",
            off * 1e3,
            fit.rms_residual_m * 1e3
        );
    }

    #[test]
    fn too_few_collinear_and_orientation() {
        let p = |x: f64, y: f64| Vector3::new(x, y, 0.1);
        assert_eq!(fit_plane(&[p(0.0, 0.0); 4], &Vector3::z()), Err(CalibrationError::TooFewPoints { got: 4 }));
        let line: Vec<_> = (0..6).map(|k| p(k as f64 * 0.1, 0.0)).collect();
        assert_eq!(fit_plane(&line, &Vector3::z()), Err(CalibrationError::Degenerate));
        let square: Vec<_> = (0..6).map(|k| p((k % 3) as f64 * 0.1, (k / 3) as f64 * 0.1)).collect();
        let up = fit_plane(&square, &Vector3::new(0.0, 0.0, 5.0)).unwrap();
        let down = fit_plane(&square, &-Vector3::z()).unwrap();
        assert!((up.normal - Vector3::z()).norm() < 1e-12 && (up.offset_m - 0.1).abs() < 1e-12);
        assert!((down.normal + Vector3::z()).norm() < 1e-12 && (down.offset_m + 0.1).abs() < 1e-12);
    }

    #[test]
    fn paper_frame_keeps_the_nominal_corner_and_x_on_the_fitted_plane() {
        let nominal =
            Isometry3::new(Vector3::new(0.6, -0.21, -0.05), Vector3::new(0.0, 0.0, core::f64::consts::FRAC_PI_2));
        let truth = tilted();
        let pts: Vec<_> = (0..9)
            .map(|k| {
                truth.transform_point(&Vector3::new((k % 3) as f64 * 0.1, (k / 3) as f64 * 0.1, 0.0).into()).coords
            })
            .collect();
        let fit = fit_plane(&pts, &Vector3::z()).unwrap();
        let cal = paper_frame(&nominal, &fit);
        let z = cal.rotation * Vector3::z();
        assert!((z - fit.normal).norm() < 1e-12);
        // The origin lies on the fitted plane, straight "below" the nominal corner.
        let o = cal.translation.vector;
        assert!((fit.normal.dot(&o) - fit.offset_m).abs() < 1e-12);
        let d = o - nominal.translation.vector;
        assert!((d - fit.normal * d.dot(&fit.normal)).norm() < 1e-12);
        // x is the nominal x projected: no yaw introduced.
        let x = cal.rotation * Vector3::x();
        let x_nom = nominal.rotation * Vector3::x();
        assert!(x.dot(&fit.normal).abs() < 1e-12 && x.cross(&x_nom).dot(&fit.normal).abs() < 1e-12);
    }

    #[test]
    fn the_surface_point_is_the_relaxed_tip_less_the_compression() {
        let axis = Vector3::new(0.0, 0.0, -1.0);
        // Pressing down with 3 N on a 2000 N/m spring: 1.5 mm of compression.
        let p =
            surface_point_from_touch(&Vector3::new(0.4, 0.0, -0.0515), &axis, &Vector3::new(0.0, 0.0, -3.0), 2000.0);
        assert!((p - Vector3::new(0.4, 0.0, -0.05)).norm() < 1e-12);
    }
}
