//! Which views of the sheet the camera arm can reach at all: a survey of fixed camera poses
//! looking at the sheet, each scored by what a person would see (issue 25).
//!
//! Positions on a 5 cm grid over the cell, each looking at the sheet's centre with the image's
//! right along the paper's x (as the person's tablet is), are reached by the camera arm's IK (q7
//! swept; every joint [`PlannerConfig::joint_margin_rad`](crate::PlannerConfig) inside its limits)
//! and kept if the camera arm keeps the planner's guarded clearance from the drawing arm at each
//! of the given drawing poses and from the table. A kept view is scored from the planner's view
//! model over the canvas grid: the smallest and mean projected resolution over the whole sheet,
//! the share of the sheet in the field of view, the sheet's share of the frame, and the share of
//! the sheet the drawing arm hides at the given poses.
//!
//! `planner --survey` prints the best views; `planner --check` (run by `avatar draw` before
//! anything starts) refuses a cell in which no view shows the whole sheet at a legible resolution,
//! naming the best one found. How the stationary pose `st` was chosen from it is in the README.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::frame::CameraPlanner;
use crate::view::centre_and_axis;

/// One reachable fixed view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyedView {
    /// `T_w_cam`.
    pub t_w_cam: Isometry3<f64>,
    /// The camera arm's joints, rad.
    pub q: [f64; 7],
    /// Smallest and mean projected resolution over the sheet's grid points, px/mm (0 for a
    /// point out of view).
    pub px_per_mm_min: f64,
    pub px_per_mm_mean: f64,
    /// Share of the sheet's grid points in the field of view.
    pub sheet_in_view: f64,
    /// The sheet's share of the frame (the image area of the grid cells in view).
    pub sheet_share: f64,
    /// Share of the sheet's grid points the drawing arm hides, mean over the drawing poses.
    pub hidden: f64,
    /// Smallest distance from the camera arm to the drawing arm over the drawing poses, m.
    pub clearance_m: f64,
    /// Height of the camera above the sheet's centre, m.
    pub height_m: f64,
}

impl SurveyedView {
    /// The readability of the view as one number for ranking: the sheet's whole area at its
    /// smallest resolution, less what the drawing arm hides.
    pub fn rank(&self) -> f64 {
        self.sheet_in_view * self.px_per_mm_min.min(3.0) * (1.0 - self.hidden)
    }
}

impl CameraPlanner {
    /// Surveys the fixed views of the sheet the camera arm reaches, with the drawing arm at each
    /// of `drawing_poses` (rad) for the clearance and the occlusion; the views sorted best first
    /// ([`SurveyedView::rank`]). Allocates; for the check before a run and for tools.
    pub fn survey(&mut self, drawing_poses: &[[f64; 7]]) -> Vec<SurveyedView> {
        let t_w_paper = *self.grid().t_w_paper();
        let size = self.paper_size_m();
        let centre_w = t_w_paper * Point3::new(0.5 * size[0], 0.5 * size[1], 0.0);
        let x_w = t_w_paper.rotation * Vector3::x();
        let n_w = t_w_paper.rotation * Vector3::z();
        let band = self.arm_band_m();
        let base_w = self.camera_base_w();
        let q_near = *self.q_stationary();
        let mut out = Vec::new();
        let step = 0.05;
        for ix in -8..=8 {
            for iy in -8..=16 {
                for iz in 4..=16 {
                    let eye = Point3::new(
                        centre_w.x + ix as f64 * step,
                        centre_w.y + iy as f64 * step,
                        centre_w.z + iz as f64 * step,
                    );
                    if (eye.coords - base_w).norm() > 1.2 {
                        continue;
                    }
                    let z = (centre_w - eye).normalize();
                    // Image right along the paper's x, projected off the axis; image down = z x right.
                    let right = (x_w - z * x_w.dot(&z)).try_normalize(1e-6);
                    let Some(right) = right else { continue };
                    let down = z.cross(&right);
                    let rot = nalgebra::Rotation3::from_basis_unchecked(&[right, down, z]);
                    let t_w_cam = Isometry3::from_parts(
                        nalgebra::Translation3::from(eye.coords),
                        nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
                    );
                    let Some(q) = self.reach_fixed(&t_w_cam, &q_near) else { continue };
                    let mut clearance = f64::INFINITY;
                    let mut table_ok = true;
                    for qd in drawing_poses {
                        self.set_drawing_arm(qd);
                        if let Some((table, arm)) = self.clearances(&q) {
                            clearance = clearance.min(arm);
                            table_ok &= table;
                        }
                    }
                    if !table_ok || clearance < band {
                        continue;
                    }
                    let mut v = self.view_of(&t_w_cam, drawing_poses);
                    v.q = q;
                    v.clearance_m = clearance;
                    v.height_m = (eye - centre_w).dot(&n_w);
                    out.push(v);
                }
            }
        }
        out.sort_by(|a, b| b.rank().total_cmp(&a.rank()));
        out
    }

    /// What the fixed view `t_w_cam` shows of the sheet with the drawing arm at each of
    /// `drawing_poses` ([`SurveyedView`]; its `q`, `clearance_m` and `height_m` left 0).
    pub fn view_of(&mut self, t_w_cam: &Isometry3<f64>, drawing_poses: &[[f64; 7]]) -> SurveyedView {
        let view = *self.view_model();
        let (c, a) = centre_and_axis(t_w_cam);
        let n_w = self.grid().t_w_paper().rotation * Vector3::z();
        let spacing = self.grid().spacing_m();
        let cell_mm2 = spacing[0] * spacing[1] * 1e6;
        let fov = *self.fov();
        let points: Vec<Vector3<f64>> = self.grid().points_w().to_vec();
        let (mut min, mut sum, mut in_view, mut area) = (f64::INFINITY, 0.0, 0usize, 0.0);
        for p in &points {
            let p_cam = t_w_cam.inverse_transform_point(&Point3::from(*p)).coords;
            let r = if fov.contains(&p_cam) { view.px_per_mm(&c, &a, &n_w, p) } else { 0.0 };
            if r > 0.0 {
                in_view += 1;
                area += r * r * cell_mm2;
            }
            min = min.min(r);
            sum += r;
        }
        let mut hidden = 0.0;
        for qd in drawing_poses {
            self.set_drawing_arm(qd);
            let blocked = points.iter().filter(|p| self.occlusion().segment_blocked(&c, p)).count();
            hidden += blocked as f64 / points.len() as f64;
        }
        let n = points.len() as f64;
        SurveyedView {
            t_w_cam: *t_w_cam,
            q: [0.0; 7],
            px_per_mm_min: min,
            px_per_mm_mean: sum / n,
            sheet_in_view: in_view as f64 / n,
            sheet_share: area / (view.width_px * view.height_px),
            hidden: if drawing_poses.is_empty() { 0.0 } else { hidden / drawing_poses.len() as f64 },
            clearance_m: 0.0,
            height_m: 0.0,
        }
    }
}
