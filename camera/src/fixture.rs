//! The drawing scene the benchmarks, the example and the tests render: the drawing arm's pen on a
//! circle of 8 cm round the sheet's centre (by IK, pen vertical), a drawn circle on the canvas.

use avatar_core::config::Config;
use nalgebra::{Isometry3, Point3};
use robot_model::Model;
use robot_model::ik::PandaIk;

use crate::raster::Mipmap;

/// Radius of the circle the pen follows and that is inked, m.
pub const CIRCLE_M: f64 = 0.08;

/// A sheet with a drawn circle and the drawing arm's joints along it.
#[derive(Debug, Clone)]
pub struct DrawingScene {
    /// The sheet, at its nominal pose.
    pub t_w_paper: Isometry3<f64>,
    /// Canvas size, pixels, and its pixels (0 ink, 255 paper).
    pub canvas_size: (usize, usize),
    pub canvas: Mipmap,
    /// The drawing arm's joints with the pen at `poses.len()` points round the circle.
    pub poses: Vec<[f64; 7]>,
}

impl DrawingScene {
    /// The scene of `cfg` with `n` poses round the circle.
    pub fn new(cfg: &Config, n: usize) -> Result<Self, String> {
        let model = Model::from_urdf(&cfg.robot.urdf).map_err(|e| e.to_string())?;
        let ik = PandaIk::from_model(&model).ok_or("the URDF is not a 7-joint arm")?;
        let paper = &cfg.scene.paper;
        let t_w_paper = paper.nominal.to_isometry();
        let t_w_br = cfg.scene.drawing_arm.base.to_isometry();
        let px = cfg.sim.canvas_pixel_m;
        let (cw, ch) = ((paper.size_m[0] / px).round() as usize, (paper.size_m[1] / px).round() as usize);
        let centre = [0.5 * paper.size_m[0], 0.5 * paper.size_m[1]];
        let on_circle = |a: f64| [centre[0] + CIRCLE_M * a.cos(), centre[1] + CIRCLE_M * a.sin()];
        let mut canvas = Mipmap::new(cw, ch, 255);
        for k in 0..8000 {
            let [x, y] = on_circle(k as f64 / 8000.0 * std::f64::consts::TAU);
            let (c, r) = ((x / px) as usize, (y / px) as usize);
            for (dc, dr) in [(0, 0), (1, 0), (0, 1), (1, 1), (2, 1), (1, 2)] {
                canvas.set(c + dc, r + dr, 0);
            }
        }
        let mut q = cfg.scene.drawing_arm.q_start;
        let mut poses = Vec::with_capacity(n);
        for k in 0..n {
            let [x, y] = on_circle(k as f64 / n as f64 * std::f64::consts::TAU);
            let tip_br = t_w_br.inverse_transform_point(&(t_w_paper * Point3::new(x, y, 0.0))).coords;
            q = ik
                .solve_pen_upright(&tip_br, cfg.scene.pen.length_m, &q)
                .ok_or_else(|| format!("no IK solution for the pen at ({x:.3}, {y:.3}) on the paper"))?;
            poses.push(q);
        }
        Ok(Self { t_w_paper, canvas_size: (cw, ch), canvas, poses })
    }
}
