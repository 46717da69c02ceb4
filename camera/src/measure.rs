//! What a rendered frame shows a person of the drawing: how much of the frame the sheet fills, at
//! what resolution the paper appears under the pen tip and over the visible ink, and how much of
//! the ink is shown unhidden at a legible resolution (issue 25).
//!
//! Visibility is read from the picture (the frame's per-pixel surface buffer: an inked canvas
//! pixel counts where its centre lands on a sheet pixel); the resolution is measured by projecting
//! a millimetre step along each of the paper's axes through the camera's pose and intrinsics and
//! taking the square root of the parallelogram's area in pixels (px/mm: the geometric mean of the
//! two directions' resolutions, so a grazing angle counts against it). The planner predicts the
//! same quantity in closed form (`planner::view`); the two are computed apart, so one checks the
//! other.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::raster::{Image, Intrinsics, Surface};

/// One frame's image measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMeasure {
    /// Share of the frame's pixels that show the sheet, 0..=1.
    pub sheet_share: f64,
    /// Share of the inked canvas pixels (sampled) shown on the sheet, in view and unhidden; 1
    /// while nothing is inked.
    pub visible_ink_fraction: f64,
    /// ... and shown at `legible_px_per_mm` or better; 1 while nothing is inked.
    pub legible_ink_fraction: f64,
    /// Mean and smallest resolution over the visible ink samples, px/mm (0 when none shows).
    pub px_per_mm_ink: f64,
    pub px_per_mm_ink_min: f64,
    /// The resolution at the pen tip's foot on the sheet, px/mm (0 when it projects out of view).
    pub px_per_mm_tip: f64,
}

/// The resolution on the paper at paper point `(x, y)` (m), seen from `t_cam_paper` through `k`:
/// the square root of the image area (pixels) of a square millimetre there, px/mm; 0 when the
/// point or its neighbours are behind the near plane.
pub fn px_per_mm_at(k: &Intrinsics, t_cam_paper: &Isometry3<f64>, x: f64, y: f64) -> f64 {
    let h = 1e-3;
    let at = |dx: f64, dy: f64| k.project(&(t_cam_paper * Point3::new(x + dx, y + dy, 0.0)).coords);
    let (Some(o), Some(a), Some(b)) = (at(-0.5 * h, -0.5 * h), at(0.5 * h, -0.5 * h), at(-0.5 * h, 0.5 * h)) else {
        return 0.0;
    };
    let (ux, uy, vx, vy) = (a.0 - o.0, a.1 - o.1, b.0 - o.0, b.1 - o.1);
    // The sheet seen from behind shows nothing of the ink.
    let seen_from_front = (t_cam_paper.rotation * Vector3::z()).dot(&t_cam_paper.translation.vector) < 0.0;
    if !seen_from_front {
        return 0.0;
    }
    (ux * vy - uy * vx).abs().sqrt()
}

/// Share of `img`'s pixels that show the sheet.
pub fn sheet_share(img: &Image) -> f64 {
    let n = img.surface.iter().filter(|&&s| s == Surface::Sheet as u8).count();
    n as f64 / (img.width * img.height).max(1) as f64
}

/// The measures of `img`, just rendered from the camera with intrinsics `k` at `t_cam_paper`
/// (the paper in the optical frame), with the ink `inked` (canvas pixels `row * cols + col`, of
/// `pixel_m` on a side), at most `max_samples` of them sampled evenly, and the pen tip at
/// `tip_paper` (in the paper frame, m). Allocation-free.
#[allow(clippy::too_many_arguments)]
pub fn measure(
    img: &Image,
    k: &Intrinsics,
    t_cam_paper: &Isometry3<f64>,
    inked: &[u32],
    cols: usize,
    pixel_m: f64,
    max_samples: usize,
    tip_paper: &Point3<f64>,
    legible_px_per_mm: f64,
) -> FrameMeasure {
    let in_frame = |x: f64, y: f64| x >= 0.0 && y >= 0.0 && (x as usize) < img.width && (y as usize) < img.height;
    let tip = k.project(&(t_cam_paper * Point3::new(tip_paper.x, tip_paper.y, 0.0)).coords);
    let px_per_mm_tip = match tip {
        Some((x, y)) if in_frame(x, y) => px_per_mm_at(k, t_cam_paper, tip_paper.x, tip_paper.y),
        _ => 0.0,
    };
    let sheet_share = sheet_share(img);
    if inked.is_empty() {
        return FrameMeasure {
            sheet_share,
            visible_ink_fraction: 1.0,
            legible_ink_fraction: 1.0,
            px_per_mm_ink: 0.0,
            px_per_mm_ink_min: 0.0,
            px_per_mm_tip,
        };
    }
    let step = inked.len().div_ceil(max_samples.max(1));
    let (mut total, mut seen, mut legible, mut sum, mut min) = (0usize, 0usize, 0usize, 0.0, f64::INFINITY);
    for &p in inked.iter().step_by(step) {
        let (col, row) = (p as usize % cols, p as usize / cols);
        let (x_m, y_m) = ((col as f64 + 0.5) * pixel_m, (row as f64 + 0.5) * pixel_m);
        total += 1;
        let q = t_cam_paper * Point3::new(x_m, y_m, 0.0);
        let Some((x, y)) = k.project(&q.coords) else { continue };
        if !in_frame(x, y) || img.surface_at(x as usize, y as usize) != Surface::Sheet as u8 {
            continue;
        }
        let r = px_per_mm_at(k, t_cam_paper, x_m, y_m);
        seen += 1;
        sum += r;
        min = min.min(r);
        legible += (r >= legible_px_per_mm) as usize;
    }
    FrameMeasure {
        sheet_share,
        visible_ink_fraction: seen as f64 / total as f64,
        legible_ink_fraction: legible as f64 / total as f64,
        px_per_mm_ink: if seen > 0 { sum / seen as f64 } else { 0.0 },
        px_per_mm_ink_min: if seen > 0 { min } else { 0.0 },
        px_per_mm_tip,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// A camera `h` above the paper point (x, y), looking straight down at it.
    fn above(x: f64, y: f64, h: f64) -> Isometry3<f64> {
        let t_paper_cam = Isometry3::from_parts(
            Translation3::new(x, y, h),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        t_paper_cam.inverse()
    }

    #[test]
    fn face_on_the_resolution_is_the_focal_length_over_the_distance() {
        let k = Intrinsics::from_fov(1280, 720, [69.0, 42.0]);
        let r = px_per_mm_at(&k, &above(0.2, 0.1, 0.5), 0.2, 0.1);
        assert!((r - (k.fx * k.fy).sqrt() / 500.0).abs() < 1e-6, "{r}");
    }

    #[test]
    fn a_tilted_view_loses_the_square_root_of_its_cosine() {
        let k = Intrinsics::from_fov(1280, 720, [69.0, 42.0]);
        // 60 deg from the normal, the same distance along the axis: the area halves.
        let d = 0.5;
        let tilt = 60f64.to_radians();
        let eye = Point3::new(0.2 + d * tilt.sin(), 0.1, d * tilt.cos());
        let t_paper_cam = Isometry3::face_towards(&eye, &Point3::new(0.2, 0.1, 0.0), &Vector3::z());
        let r = px_per_mm_at(&k, &t_paper_cam.inverse(), 0.2, 0.1);
        let face_on = px_per_mm_at(&k, &above(0.2, 0.1, d), 0.2, 0.1);
        // The millimetre step is a finite difference: at 60 deg perspective bends it by 0.04 %.
        assert!((r / face_on - tilt.cos().sqrt()).abs() < 1e-3, "{r} vs {face_on}");
    }

    #[test]
    fn the_sheet_seen_from_below_has_no_resolution() {
        let k = Intrinsics::from_fov(1280, 720, [69.0, 42.0]);
        let t_paper_cam =
            Isometry3::face_towards(&Point3::new(0.2, 0.1, -0.5), &Point3::new(0.2, 0.1, 0.0), &Vector3::x());
        assert_eq!(px_per_mm_at(&k, &t_paper_cam.inverse(), 0.2, 0.1), 0.0);
    }
}
