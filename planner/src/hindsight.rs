//! The best fixed camera pose in hindsight (the study's ST-best): `planner --hindsight RUN_DIR`.
//!
//! A run's log gives what the planner saw live: the drawing arm's joints at every camera frame,
//! the pen's contacts (the drawn points) and the calibrated paper. A fixed camera pose is scored
//! over the whole drawing with the live planner's own formula ([`CameraPlanner::frame`] in the
//! stationary condition: the same grid, memory weights, occlusion and field of view), its mean
//! quality under the planner's objective (`[planner] objective`, so the readable view's by
//! default, and the seed's viewpoint quality in the ablation) over the frames of the drawing
//! (`teleoperation_start_s` to its end, from the run's `metrics.json`) is its value. A pose is admissible when, at every frame, the camera arm keeps
//! the planner's clearance band from the drawing arm (so a stationary camera there never backs
//! off) and the table clearance, within the joint limits less the planner's margin.
//!
//! The search is the planner's, run offline: from the configured stationary pose (and from a
//! pose above the drawing, if one is admissible), pattern search over the camera's position
//! (steps of 8, 4, 2 and 1 cm along the world axes), each step re-aiming the optical axis at the
//! drawing's centroid, as the live candidates turn toward the pen tip; every stroke of the search
//! scores every `stride`-th frame, and the winner is scored again on every frame. Deterministic:
//! the same run gives the same pose.

use std::path::Path;

use avatar_core::config::Config;
use avatar_core::record_batch;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use shm_types::{
    CAMERA_ARM, CameraCondition, ControllerFeedback, DRAWING_ARM, PaperCalibration, RobotState, WireBytes,
};

use crate::frame::{CameraPlanner, FrameInput};
use crate::score::CanvasGrid;

/// What the log holds for the search.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// The drawing arm's joints at each camera frame of the drawing: (time s, q rad).
    pub frames: Vec<(f64, [f64; 7])>,
    /// Pen contacts, in time order: (time s, tip in the drawing arm's base frame, m).
    pub contacts: Vec<(f64, [f64; 3])>,
    /// The calibrated paper, `T_bR_paper`, if the run calibrated it.
    pub t_br_paper: Option<Isometry3<f64>>,
    /// The camera arm's joints at the first frame of the drawing (the run's camera), rad.
    pub camera_q0: [f64; 7],
}

/// A fixed pose's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// Mean quality under the planner's objective (`[planner] objective`: the readable view's by
    /// default, the seed's viewpoint quality for the ablation) over the frames scored, 0..=1.
    pub quality: f64,
    /// The least distance to the drawing arm over them, m.
    pub clearance_min_m: f64,
    /// Frames scored.
    pub frames: usize,
}

/// The search's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Best {
    /// The pose's camera-arm joints, rad, and `T_w_cam`.
    pub q: [f64; 7],
    pub t_w_cam: Isometry3<f64>,
    /// Its value over every frame of the drawing.
    pub value: Evaluation,
    /// The configured stationary pose's value over the same frames (the ST condition).
    pub stationary: Evaluation,
    /// Poses scored during the search.
    pub evaluated: usize,
}

/// Reads `run/log.mcap` and `run/metrics.json` of a finished run.
///
/// # Errors
///
/// A message naming the file and what is missing or malformed.
pub fn read_run(cfg: &Config, run: &Path) -> Result<Recorded, String> {
    let metrics_path = run.join("metrics.json");
    let metrics: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&metrics_path).map_err(|e| format!("{}: {e}", metrics_path.display()))?,
    )
    .map_err(|e| format!("{}: {e}", metrics_path.display()))?;
    let field = |k: &str| {
        metrics[k].as_f64().ok_or_else(|| format!("{}: no {k} (a run that did not finish?)", metrics_path.display()))
    };
    let (t0, t1) = (field("teleoperation_start_s")?, field("teleoperation_start_s")? + field("completion_time_s")?);
    let log = run.join("log.mcap");
    let bytes = std::fs::read(&log).map_err(|e| format!("{}: {e}", log.display()))?;
    let dt = cfg.run.period_us as f64 * 1e-6;
    let frame_ticks = cfg.planner.frame_ticks;
    let mut rec = Recorded { frames: vec![], contacts: vec![], t_br_paper: None, camera_q0: [0.0; 7] };
    let mut have_q0 = false;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| format!("{}: {e}", log.display()))?;
    for msg in stream {
        let msg = msg.map_err(|e| format!("{}: {e}", log.display()))?;
        let topic = msg.channel.topic.as_str();
        let each = |size: usize, f: &mut dyn FnMut(&[u8])| {
            record_batch::decode(&msg.data, size, f).map_err(|e| format!("{}: {topic}: {e}", log.display()))
        };
        match topic {
            "robot/state" => each(size_of::<RobotState>(), &mut |r| {
                if let Some(s) = RobotState::from_wire_bytes(r)
                    && s.tick % frame_ticks == 0
                {
                    let t = s.tick as f64 * dt;
                    if (t0..t1).contains(&t) {
                        rec.frames.push((t, s.arms[DRAWING_ARM].q));
                        if !have_q0 {
                            rec.camera_q0 = s.arms[CAMERA_ARM].q;
                            have_q0 = true;
                        }
                    }
                }
            })?,
            "control/feedback" => each(size_of::<ControllerFeedback>(), &mut |r| {
                if let Some(f) = ControllerFeedback::from_wire_bytes(r)
                    && f.contact == 1
                {
                    rec.contacts.push((f.tick as f64 * dt, f.p_br_pen));
                }
            })?,
            "control/paper_calibration" => each(size_of::<PaperCalibration>(), &mut |r| {
                if let Some(c) = PaperCalibration::from_wire_bytes(r)
                    && c.valid == 1
                    && let Ok(t) = avatar_core::row_major::from_row_major(&c.t_br_paper)
                {
                    rec.t_br_paper = Some(t);
                }
            })?,
            _ => {}
        }
    }
    if rec.frames.is_empty() {
        return Err(format!("{}: no robot state in the drawing's window {t0:.3}..{t1:.3} s", log.display()));
    }
    rec.frames.sort_by(|a, b| a.0.total_cmp(&b.0));
    rec.contacts.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(rec)
}

/// Scores fixed poses over a recorded drawing.
pub struct Hindsight<'a> {
    cfg: &'a Config,
    rec: &'a Recorded,
    cp: CameraPlanner,
    /// The drawing's centroid in the world, m.
    centroid_w: Vector3<f64>,
    evaluated: usize,
}

impl<'a> Hindsight<'a> {
    /// Loads the planner's scene for `cfg` over `rec`.
    ///
    /// # Errors
    ///
    /// What failed to load.
    pub fn new(cfg: &'a Config, rec: &'a Recorded) -> Result<Self, String> {
        let cp = CameraPlanner::new(cfg, CameraCondition::Stationary)?;
        let t_w_br = cfg.scene.drawing_arm.base.to_isometry();
        let t0 = rec.frames[0].0;
        let drawn: Vec<Vector3<f64>> = rec
            .contacts
            .iter()
            .filter(|c| c.0 >= t0)
            .map(|c| (t_w_br * Point3::from(Vector3::from(c.1))).coords)
            .collect();
        let centroid_w = if drawn.is_empty() {
            let paper = cfg.scene.paper.nominal.to_isometry();
            let [w, h] = cfg.scene.paper.size_m;
            (paper * Point3::new(w / 2.0, h / 2.0, 0.0)).coords
        } else {
            drawn.iter().sum::<Vector3<f64>>() / drawn.len() as f64
        };
        Ok(Self { cfg, rec, cp, centroid_w, evaluated: 0 })
    }

    /// The mean quality of the fixed camera-arm joints `q` over every `stride`-th frame, and the
    /// least distance to the drawing arm; `None` if the pose breaks a clearance at a frame.
    pub fn evaluate(&mut self, q: &[f64; 7], stride: usize) -> Option<Evaluation> {
        self.evaluated += 1;
        let (table_ok, _) = self.cp.clearances(q).unwrap_or((true, f64::INFINITY));
        if !table_ok {
            return None;
        }
        let paper = &self.cfg.scene.paper;
        let (nx, ny) = (self.cfg.planner.grid[0], self.cfg.planner.grid[1]);
        *self.cp.grid_mut() = CanvasGrid::new(paper.nominal.to_isometry(), paper.size_m, nx, ny);
        if let Some(t) = self.rec.t_br_paper {
            self.cp.set_paper(&t);
        }
        self.cp.start_from(*q, [0.0; 7]);
        let band = self.cp.arm_band_m();
        let (mut next_contact, mut sum, mut n, mut clearance_min_m) = (0, 0.0, 0usize, f64::INFINITY);
        for (i, &(now_s, drawing_q)) in self.rec.frames.iter().enumerate() {
            while next_contact < self.rec.contacts.len() && self.rec.contacts[next_contact].0 <= now_s {
                let (t, p) = self.rec.contacts[next_contact];
                self.cp.note_contact(&p, t);
                next_contact += 1;
            }
            if i % stride.max(1) != 0 && i + 1 != self.rec.frames.len() {
                continue;
            }
            let out = self.cp.frame(&FrameInput { now_s, drawing_q, drawing_fresh: true, camera_q: *q });
            if out.clearance_arm_m < band {
                return None;
            }
            clearance_min_m = clearance_min_m.min(out.clearance_arm_m);
            sum += out.actual.quality(self.cp.objective());
            n += 1;
        }
        Some(Evaluation { quality: sum / n.max(1) as f64, clearance_min_m, frames: n })
    }

    /// `t_w_cam` turned (the least rotation) so that its optical axis points at the drawing.
    fn aimed(&self, t_w_cam: &Isometry3<f64>) -> Isometry3<f64> {
        let z = t_w_cam.rotation * Vector3::z();
        let to = (self.centroid_w - t_w_cam.translation.vector).normalize();
        let turn = UnitQuaternion::rotation_between(&z, &to).unwrap_or_else(UnitQuaternion::identity);
        Isometry3::from_parts(t_w_cam.translation, turn * t_w_cam.rotation)
    }

    /// The pattern search from `q0`; `None` if `q0` itself is not admissible.
    fn search_from(&mut self, q0: [f64; 7], stride: usize) -> Option<([f64; 7], Evaluation)> {
        let mut best = (q0, self.evaluate(&q0, stride)?);
        for step_m in [0.08, 0.04, 0.02, 0.01] {
            for _ in 0..8 {
                let t_best = self.cp.camera_pose(&best.0);
                let mut improved = None;
                for axis in 0..3 {
                    for sign in [1.0, -1.0] {
                        let mut d = Vector3::zeros();
                        d[axis] = sign * step_m;
                        let t = self.aimed(&(Translation3::from(d) * t_best));
                        let Some(q) = self.cp.solve_pose(&t, &best.0) else { continue };
                        if let Some(e) = self.evaluate(&q, stride)
                            && e.quality > improved.map_or(best.1.quality, |(_, b): ([f64; 7], Evaluation)| b.quality)
                        {
                            improved = Some((q, e));
                        }
                    }
                }
                match improved {
                    Some(b) if b.1.quality > best.1.quality + 1e-6 => best = b,
                    _ => break,
                }
            }
        }
        Some(best)
    }

    /// The best admissible fixed pose (see the module's documentation).
    ///
    /// # Errors
    ///
    /// When no start pose is admissible (the stationary pose itself breaks a clearance).
    pub fn best(&mut self, stride: usize) -> Result<Best, String> {
        match self.best_at(stride) {
            // The winner broke a clearance at a frame the search skipped: search on every frame.
            Err(e) if stride > 1 && e.contains("between those searched") => self.best_at(1),
            r => r,
        }
    }

    fn best_at(&mut self, stride: usize) -> Result<Best, String> {
        let q_st = self.cfg.scene.camera_arm.q_start;
        let mut starts = vec![q_st];
        // Above the drawing, looking down at it from 0.6 m, if the arm reaches it from its start.
        let above = self.aimed(&Isometry3::from_parts(
            Translation3::from(self.centroid_w + Vector3::new(0.0, 0.0, 0.6)),
            self.cp.camera_pose(&q_st).rotation,
        ));
        if let Some(q) = self.cp.solve_pose(&above, &q_st) {
            starts.push(q);
        }
        let mut found: Option<([f64; 7], Evaluation)> = None;
        for q0 in starts {
            if let Some(b) = self.search_from(q0, stride)
                && found.is_none_or(|f| b.1.quality > f.1.quality)
            {
                found = Some(b);
            }
        }
        let (q, _) =
            found.ok_or("no admissible fixed pose: the stationary pose breaks a clearance over the drawing")?;
        let value = self.evaluate(&q, 1).ok_or("the best pose breaks a clearance at a frame between those searched")?;
        let stationary =
            self.evaluate(&q_st, 1).unwrap_or(Evaluation { quality: 0.0, clearance_min_m: 0.0, frames: 0 });
        Ok(Best { q, t_w_cam: self.cp.camera_pose(&q), value, stationary, evaluated: self.evaluated })
    }
}
