//! One camera frame of the planner process, whatever the camera condition: what the planner
//! process does every 33 ms, without its shared memory and clocks (so tests can drive it).
//!
//! Every frame, in every condition, the camera's **measured** pose (forward kinematics of the
//! camera arm's joint state) is scored with the same formula: its viewpoint quality, whether it
//! sees the pen tip, and the canvas points it sees, which reset their memory weights. Then the
//! condition chooses the joint target:
//!
//! - [`CameraCondition::Stationary`] (`st`): the configured pose.
//! - [`CameraCondition::Teleoperated`] (`te`): the pose the keys stepped to ([`CameraPlanner::press`]).
//! - [`CameraCondition::Autonomous`] (`au`): the planner's best reachable candidate
//!   ([`Planner::step`]); none reachable keeps the last target; a stale drawing-arm state holds it
//!   without planning.
//!
//! # The clearance, all the time
//!
//! Every frame, in every condition, the clearance of the camera arm's measured pose and of the
//! target about to be sent is checked against the drawing arm's current pose. The decisions
//! demand `planner.clearance_arm_m` plus a guard ([`clearance_guard_m`]: how far the drawing arm
//! can come within a frame, [`DRAWING_ARM_SPEED_M_S`] x the frame, plus [`FOLLOWER_LAG_M`] for
//! rt-control's slew-limited follower), so that the measured clearance keeps the minimum itself.
//! Inside that band the camera backs away ([`CameraPlanner::frame`]): `au` takes only candidates
//! that increase the margin, and backs off by itself when none does; `te` refuses keys that
//! reduce it and backs off by itself; `st` leaves the stationary pose to back off and returns to
//! it, a bounded joint step a frame, only once that pose is [`STATIONARY_RETURN_M`] clear of the
//! band. A back-off step moves every joint at most its velocity bound over the frame along the
//! gradient of the margin (finite differences), within the joint-limit margin. A frame whose
//! measured clearance is below the minimum itself is a violation: counted, with the smallest
//! clearance measured ([`CameraPlanner::clearance_violations`], [`CameraPlanner::clearance_min_m`]).
//!
//! Drawn points come from the pen's contact history ([`CameraPlanner::note_contact`]); the canvas
//! lies on the calibrated paper once rt-control has published it ([`CameraPlanner::set_paper`]).

use std::sync::Arc;

use avatar_core::config::Config;
use nalgebra::{Isometry3, Point3, Vector3};
use robot_model::ik::PandaIk;
use robot_model::{Data, FrameId, Model, PackagePaths, fk};

use crate::CandidateParams;
use crate::clearance::{Clearance, ClearanceConfig, Violation};
use crate::occlusion::ArmOcclusion;
use crate::plan::{CameraArm, Planner, PlannerConfig};
use crate::score::{Assessment, CanvasGrid, Fov, Scorer, Weights};
use crate::teleop::{self, Step};
use crate::view::{Objective, ViewModel};
use shm_types::{CameraCondition, FrameStatus};

/// The fastest the drawing arm is taken to close in on the camera arm, m/s (about the pen's
/// fastest teleoperated speed).
pub const DRAWING_ARM_SPEED_M_S: f64 = 0.5;

/// Allowance for rt-control's slew-limited follower: the measured camera arm lags its target, m.
pub const FOLLOWER_LAG_M: f64 = 0.005;

/// `st` returns to the stationary pose only once that pose is this much beyond the guarded
/// clearance (hysteresis, so the camera does not oscillate), m.
pub const STATIONARY_RETURN_M: f64 = 0.02;

/// The guard the planner adds to `planner.clearance_arm_m` for its decisions, m:
/// [`DRAWING_ARM_SPEED_M_S`] x one frame + [`FOLLOWER_LAG_M`] (21.5 mm at 33 ms frames).
pub fn clearance_guard_m(cfg: &Config) -> f64 {
    let frame_s = cfg.planner.frame_ticks as f64 * cfg.run.period_us as f64 * 1e-6;
    DRAWING_ARM_SPEED_M_S * frame_s + FOLLOWER_LAG_M
}

/// The inputs of one frame.
#[derive(Debug, Clone, Copy)]
pub struct FrameInput {
    /// Time of the frame (the robot tick's simulated or real time), s.
    pub now_s: f64,
    /// The drawing arm's latest joint positions, rad.
    pub drawing_q: [f64; 7],
    /// `false` when that state is older than the staleness limit.
    pub drawing_fresh: bool,
    /// The camera arm's measured joint positions, rad.
    pub camera_q: [f64; 7],
}

/// The result of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameOutput {
    /// The camera arm's joint target, rad.
    pub q_target: [f64; 7],
    /// `T_w_cam` of the target.
    pub t_w_cam_target: Isometry3<f64>,
    /// The seed's viewpoint quality of the measured pose, 0..=1.
    pub quality: f64,
    /// The seed's viewpoint quality of the target pose, 0..=1.
    pub quality_target: f64,
    /// What the measured pose and the target show ([`Scorer::assess`]): both objectives'
    /// qualities and the predicted resolution of the drawing.
    pub actual: Assessment,
    pub target: Assessment,
    /// The measured pose sees the pen tip.
    pub pen_tip_visible: bool,
    /// What the frame did.
    pub status: FrameStatus,
    /// Candidates reachable (`au`), else 0.
    pub reachable: usize,
    /// Candidates refused for clearance (`au`), else 0.
    pub too_close: usize,
    /// Distance from the measured camera arm to the drawing arm, m (capped at 0.5).
    pub clearance_arm_m: f64,
    /// Distance from the camera arm at the target sent to the drawing arm, m (capped at 0.5).
    pub clearance_target_m: f64,
    /// The measured clearance is below the minimum (`planner.clearance_arm_m`): a violation.
    pub violation: bool,
    /// The target was moved to back the camera away from the drawing arm this frame.
    pub backed_off: bool,
}

/// Why a key press was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KeyRefused {
    /// Not one of the twelve keys.
    NotAKey,
    /// The stepped pose has no IK solution within the joint limits near the current joints.
    Unreachable,
    /// The stepped pose needs a joint to move faster than the velocity bound within one frame
    /// (near a singularity).
    TooFast,
    /// The stepped pose brings a joint closer than the planner's margin to its limit.
    NearLimit,
    /// The stepped pose breaks a clearance.
    TooClose(Violation),
}

impl std::fmt::Display for KeyRefused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            KeyRefused::NotAKey => write!(f, "not a camera key"),
            KeyRefused::Unreachable => write!(f, "the camera arm cannot reach that pose"),
            KeyRefused::TooFast => write!(f, "the camera arm would have to move a joint too fast"),
            KeyRefused::NearLimit => write!(f, "a joint of the camera arm would come too close to its limit"),
            KeyRefused::TooClose(Violation::Arm { distance_m }) => {
                write!(
                    f,
                    "the camera arm would come within {:.0} mm of the drawing arm (the minimum with its guard)",
                    distance_m * 1e3
                )
            }
            KeyRefused::TooClose(Violation::Table { distance_m }) => {
                write!(f, "the camera arm would come within {:.0} mm of the table", distance_m * 1e3)
            }
        }
    }
}

/// The planner configuration from the config file's `[planner]` table.
pub fn planner_config(cfg: &Config) -> PlannerConfig {
    let p = &cfg.planner;
    let fov = cfg.scene.camera.fov_deg;
    PlannerConfig {
        candidates: CandidateParams {
            n: p.samples_per_half_axis,
            a_max_m_s2: p.max_acceleration_m_s2,
            dt_s: p.frame_ticks as f64 * cfg.run.period_us as f64 * 1e-6,
            alpha_max_rad_s2: p.max_angular_acceleration_rad_s2,
            omega_max_rad_s: p.max_angular_velocity_rad_s,
            v_max_m_s: p.max_speed_m_s,
        },
        fov: Fov { horizontal_rad: fov[0].to_radians(), vertical_rad: fov[1].to_radians(), near_m: 0.05 },
        weights: Weights { c_m_per_s: p.memory_rate_per_s, undrawn: p.undrawn_weight },
        grid_nx: p.grid[0],
        grid_ny: p.grid[1],
        view: view_model(cfg),
        clearance_preferred_m: p.clearance_preferred_m,
        // The config's check admits only the two names.
        objective: Objective::parse(&p.objective).unwrap_or(Objective::Readable),
        ..PlannerConfig::default()
    }
}

/// The camera as the planner models it (`scene.camera`) with the readability rule of
/// `[planner]` and the legibility threshold of `[camera]`.
pub fn view_model(cfg: &Config) -> ViewModel {
    let p = &cfg.planner;
    ViewModel {
        saturation_px_per_mm: p.saturation_px_per_mm,
        grazing_floor_sin: p.grazing_floor_deg.to_radians().sin(),
        frame_margin: p.frame_margin,
        legible_px_per_mm: cfg.camera.legible_px_per_mm,
        pen_tip_share: p.pen_tip_weight,
        ..ViewModel::from_fov(cfg.scene.camera.resolution, cfg.scene.camera.fov_deg)
    }
}

/// The clearance configuration from the config file.
pub fn clearance_config(cfg: &Config) -> ClearanceConfig {
    ClearanceConfig {
        min_arm_m: cfg.planner.clearance_arm_m,
        min_table_m: cfg.planner.clearance_table_m,
        table_z_m: cfg.scene.table_height_m,
        pen_length_m: cfg.scene.pen.length_m,
        guard_arm_m: clearance_guard_m(cfg),
        ..ClearanceConfig::default()
    }
}

/// The planner process's state: scene, canvas memory, the condition's target.
pub struct CameraPlanner {
    condition: CameraCondition,
    model: Model,
    data: Data,
    flange: FrameId,
    t_w_br: Isometry3<f64>,
    pen_length_m: f64,
    pen_width_m: f64,
    paper_size_m: [f64; 2],
    step_m: f64,
    step_rad: f64,
    arm: CameraArm,
    ik: PandaIk,
    occlusion: ArmOcclusion,
    grid: CanvasGrid,
    planner: Planner,
    scorer: Scorer,
    q_stationary: [f64; 7],
    q_target: [f64; 7],
    t_target: Isometry3<f64>,
    pen_w: Vector3<f64>,
    /// Frames held because the drawing arm's state was stale.
    pub stale_frames: u64,
    /// Frames in which no candidate was reachable.
    pub unreachable_frames: u64,
    /// Key presses refused.
    pub refused_keys: u64,
    /// `te`: key presses that stepped the target.
    pub pressed_keys: u64,
    /// Frames whose measured clearance from the drawing arm was below the minimum.
    pub clearance_violations: u64,
    /// Smallest measured clearance from the drawing arm so far, m (capped at 0.5).
    pub clearance_min_m: f64,
    /// Frames in which the target backed away from the drawing arm.
    pub backoff_frames: u64,
    /// The closest (camera arm, drawing arm) body pair of the last measured pose.
    measured_pair: (usize, usize),
    /// `st`: away from the stationary pose, backing off or on the way back.
    st_away: bool,
}

impl CameraPlanner {
    /// Loads the scene of `cfg` (URDF, collision meshes) for `condition`, the camera arm at
    /// `scene.camera_arm.q_start`. Allocates; call once.
    ///
    /// # Errors
    ///
    /// A message naming what failed to load.
    pub fn new(cfg: &Config, condition: CameraCondition) -> Result<Self, String> {
        let model = Model::from_urdf(&cfg.robot.urdf).map_err(|e| e.to_string())?;
        cfg.check_start_within(&model.position_limits()).map_err(|e| e.to_string())?;
        let paths = PackagePaths(cfg.robot.package_paths.clone());
        let geometry = model.collision_geometry(&cfg.robot.urdf, &paths).map_err(|e| e.to_string())?;
        let flange = model
            .frame_id(&cfg.robot.flange_frame)
            .ok_or_else(|| format!("robot.flange_frame '{}' is not in the URDF", cfg.robot.flange_frame))?;
        let t_w_br = cfg.scene.drawing_arm.base.to_isometry();
        // The rays meet the pen's barrel too, as the rendered view shows it.
        let occluders: Vec<_> = geometry.iter().cloned().chain([crate::occlusion::pen_barrel(cfg, flange)]).collect();
        let occlusion = ArmOcclusion::new(&model, &occluders, t_w_br).map_err(|e| e.to_string())?;
        let arm = CameraArm::from_config(cfg);
        let clearance =
            Clearance::new(clearance_config(cfg), &model, &geometry, flange, t_w_br, arm.t_w_base, arm.t_flange_cam)
                .map_err(|e| e.to_string())?;
        let pc = PlannerConfig { mark_target_seen: false, ..planner_config(cfg) };
        let paper = &cfg.scene.paper;
        let grid = CanvasGrid::new(paper.nominal.to_isometry(), paper.size_m, pc.grid_nx, pc.grid_ny);
        let q0 = cfg.scene.camera_arm.q_start;
        let ik = PandaIk::from_model(&model)
            .ok_or_else(|| format!("{}: not a 7-joint arm with finite joint limits", cfg.robot.urdf.display()))?;
        let planner = Planner::new(pc, arm, q0, &grid, &occlusion).with_clearance(clearance).with_ik(ik);
        let scorer = Scorer::new(pc.weights, pc.fov, &grid, &occlusion).with_view(pc.view, pc.objective);
        let t_target = arm.t_w_base * ik.fk_flange(&q0) * arm.t_flange_cam;
        let data = Data::new(&model);
        Ok(CameraPlanner {
            condition,
            model,
            data,
            flange,
            t_w_br,
            pen_length_m: cfg.scene.pen.length_m,
            pen_width_m: cfg.scene.pen.width_m,
            paper_size_m: cfg.scene.paper.size_m,
            step_m: cfg.planner.teleop_step_m,
            step_rad: cfg.planner.teleop_step_deg.to_radians(),
            arm,
            ik,
            occlusion,
            grid,
            planner,
            scorer,
            q_stationary: q0,
            q_target: q0,
            t_target,
            pen_w: Vector3::zeros(),
            stale_frames: 0,
            unreachable_frames: 0,
            refused_keys: 0,
            pressed_keys: 0,
            clearance_violations: 0,
            clearance_min_m: 0.5,
            backoff_frames: 0,
            measured_pair: (0, 0),
            st_away: false,
        })
    }

    /// The condition.
    pub fn condition(&self) -> CameraCondition {
        self.condition
    }

    /// The canvas grid (drawn points, last-seen times).
    pub fn grid(&self) -> &CanvasGrid {
        &self.grid
    }

    /// The canvas grid, mutable (to restore a saved memory).
    pub fn grid_mut(&mut self) -> &mut CanvasGrid {
        &mut self.grid
    }

    /// The last joint target, rad.
    pub fn q_target(&self) -> &[f64; 7] {
        &self.q_target
    }

    /// `T_w_cam` of camera-arm joint positions `q`.
    pub fn camera_pose(&self, q: &[f64; 7]) -> Isometry3<f64> {
        self.arm.t_w_base * self.ik.fk_flange(q) * self.arm.t_flange_cam
    }

    /// Starts from the camera arm's measured joints `q` (rad) and velocities `dq` (rad/s): the
    /// first frame of a process, or a restart while the arm moves.
    pub fn start_from(&mut self, q: [f64; 7], dq: [f64; 7]) {
        // The camera's twist by a 1 ms forward difference of its pose.
        let h = 1e-3;
        let (t0, t1) = (self.camera_pose(&q), self.camera_pose(&std::array::from_fn(|j| q[j] + dq[j] * h)));
        let v_w = (t1.translation.vector - t0.translation.vector) / h;
        let omega_w = (t1.rotation * t0.rotation.inverse()).scaled_axis() / h;
        self.planner.reset_moving(q, v_w, omega_w);
        self.q_target = q;
        self.t_target = t0;
    }

    /// Joints that put the camera at `t_w_cam`, case-consistent with `q_near` (its q7 kept),
    /// within the joint limits less the planner's margin (no deeper into it than the stationary
    /// pose is); no speed bound (for a search offline, [`crate::hindsight`]).
    pub fn solve_pose(&self, t_w_cam: &Isometry3<f64>, q_near: &[f64; 7]) -> Option<[f64; 7]> {
        let t_base_cam = self.arm.t_w_base.inverse() * t_w_cam;
        let q = self.ik.solve_tool_case_consistent(&t_base_cam, &self.arm.t_flange_cam, q_near[6], q_near).ok()?;
        self.planner.keeps_joint_margin(&q, &self.q_stationary).then_some(q)
    }

    /// Whether camera-arm joints `q` keep the table clearance, and the camera arm's distance to
    /// the drawing arm's last pose, m; `None` without a clearance model.
    pub fn clearances(&mut self, q: &[f64; 7]) -> Option<(bool, f64)> {
        let cl = self.planner.clearance_mut()?;
        let (arm, table) = cl.distances(q);
        Some((table >= cl.config().min_table_m, arm))
    }

    /// The distance to the drawing arm below which the planner's decisions back the camera off:
    /// `planner.clearance_arm_m` plus the guard, m.
    pub fn arm_band_m(&self) -> f64 {
        self.planner.clearance().map_or(0.0, |c| c.config().min_arm_m + c.config().guard_arm_m)
    }

    /// The calibrated paper (`T_bR_paper`): the canvas moves onto it, keeping its memory.
    pub fn set_paper(&mut self, t_br_paper: &Isometry3<f64>) {
        self.grid.set_paper_pose(self.t_w_br * t_br_paper);
    }

    /// A pen contact at `p_br_pen` (drawing arm base frame, m) at `now_s`: the grid points under
    /// it become drawn. Returns how many did.
    pub fn note_contact(&mut self, p_br_pen: &[f64; 3], now_s: f64) -> usize {
        let p_w = self.t_w_br * Point3::from(Vector3::from(*p_br_pen));
        self.grid.mark_drawn_w(&p_w.coords, self.pen_width_m, now_s)
    }

    /// `te`: one key press steps the target pose, if the camera arm can reach the stepped pose
    /// within a frame as the planner's candidates must (case-consistent IK from the current
    /// target, joint speed, the joint-limit margin, clearances).
    ///
    /// # Errors
    ///
    /// Why the key was refused (the target stays).
    pub fn press(&mut self, key: u8) -> Result<Step, KeyRefused> {
        let refuse = |s: &mut Self, r| {
            s.refused_keys += 1;
            Err(r)
        };
        let Some(step) = teleop::step_of(key) else {
            return refuse(self, KeyRefused::NotAKey);
        };
        let t = teleop::apply(&self.t_target, step, self.step_m, self.step_rad);
        let t_base_cam = self.arm.t_w_base.inverse() * t;
        let Ok(q) =
            self.ik.solve_tool_case_consistent(&t_base_cam, &self.arm.t_flange_cam, self.q_target[6], &self.q_target)
        else {
            return refuse(self, KeyRefused::Unreachable);
        };
        // One step per frame: no joint may move faster than the planner's velocity bound.
        let (dq_max, dt) = (self.planner.config().dq_max_rad_s, self.planner.config().candidates.dt_s);
        if (0..7).any(|j| (q[j] - self.q_target[j]).abs() > dq_max[j] * dt) {
            return refuse(self, KeyRefused::TooFast);
        }
        if !self.planner.keeps_joint_margin(&q, &self.q_target) {
            return refuse(self, KeyRefused::NearLimit);
        }
        let q_now = self.q_target;
        if let Some(cl) = self.planner.clearance_mut() {
            let margin_now = cl.margin(&q_now);
            if !cl.allows(&q, margin_now) {
                let v = cl.check(&q).err().unwrap_or(Violation::Arm { distance_m: 0.0 });
                return refuse(self, KeyRefused::TooClose(v));
            }
        }
        self.q_target = q;
        self.t_target = t;
        self.pressed_keys += 1;
        Ok(step)
    }

    /// The closest (camera arm, drawing arm) bodies at the last frame's measured pose: a link's
    /// name, `pen` or `camera`; `None` without a clearance model.
    pub fn measured_pair(&self) -> Option<(Arc<str>, Arc<str>)> {
        self.planner.clearance().map(|cl| cl.pair_names(self.measured_pair))
    }

    /// `st` is away from its stationary pose (backing off from the drawing arm or returning).
    pub fn away_from_stationary(&self) -> bool {
        self.st_away
    }

    /// One back-off step from `q_from`: every joint moves at most its velocity bound over the
    /// frame, along the gradient of the clearance margin (finite differences), within the
    /// joint-limit margin; the first of a full, half and quarter step that increases the margin.
    /// `None` when none does. Allocation-free.
    fn back_off(&mut self, q_from: &[f64; 7]) -> Option<[f64; 7]> {
        let (dq_max, dt) = (self.planner.config().dq_max_rad_s, self.planner.config().candidates.dt_s);
        let cl = self.planner.clearance_mut()?;
        let m0 = cl.margin(q_from);
        let h = 1e-3;
        let mut g = [0.0; 7];
        for j in 0..7 {
            let mut q = *q_from;
            q[j] += h;
            g[j] = (cl.margin(&q) - m0) / h;
        }
        let g_max = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if g_max < 1e-9 {
            return None;
        }
        for scale in [1.0, 0.5, 0.25] {
            let q: [f64; 7] = std::array::from_fn(|j| q_from[j] + scale * dq_max[j] * dt * g[j] / g_max);
            if !self.planner.keeps_joint_margin(&q, q_from) {
                continue;
            }
            let cl = self.planner.clearance_mut()?;
            if cl.margin(&q) > m0 {
                return Some(q);
            }
        }
        None
    }

    /// The guarded margin at `q` ([`Clearance::margin`]); +inf without a clearance.
    fn margin_at(&mut self, q: &[f64; 7]) -> f64 {
        self.planner.clearance_mut().map_or(f64::INFINITY, |c| c.margin(q))
    }

    /// Backs the target off if it, or the measured pose (margin `measured`), is inside the guard
    /// band. Returns whether it moved.
    fn keep_target_clear(&mut self, measured: f64) -> bool {
        let q = self.q_target;
        if measured >= 0.0 && self.margin_at(&q) >= 0.0 {
            return false;
        }
        match self.back_off(&q) {
            Some(q_new) => {
                self.q_target = q_new;
                self.t_target = self.camera_pose(&q_new);
                true
            }
            None => false,
        }
    }

    /// `au`: [`Self::keep_target_clear`], and the planner's next candidates start from the pose
    /// backed off to. Returns whether it backed off.
    fn back_off_and_replan(&mut self, measured: f64) -> bool {
        let backed_off = self.keep_target_clear(measured);
        if backed_off {
            let q = self.q_target;
            self.planner.reset(q);
        }
        backed_off
    }

    /// `st`: the stationary pose while it is clear of the drawing arm; otherwise away from it,
    /// backing off, and back (a bounded joint step a frame, each step clear) once it is clear by
    /// [`STATIONARY_RETURN_M`] more. Returns whether it backed off.
    fn stationary(&mut self, measured: f64) -> bool {
        let qs = self.q_stationary;
        let m_st = self.margin_at(&qs);
        if !self.st_away {
            if m_st >= 0.0 && measured >= 0.0 {
                self.q_target = qs;
                self.t_target = self.camera_pose(&qs);
                return false;
            }
            self.st_away = true;
        }
        if m_st >= STATIONARY_RETURN_M {
            let (dq_max, dt) = (self.planner.config().dq_max_rad_s, self.planner.config().candidates.dt_s);
            let q = self.q_target;
            let next: [f64; 7] = std::array::from_fn(|j| q[j] + (qs[j] - q[j]).clamp(-dq_max[j] * dt, dq_max[j] * dt));
            if self.margin_at(&next) >= 0.0 {
                self.q_target = next;
                self.t_target = self.camera_pose(&next);
                if next == qs {
                    self.st_away = false;
                }
                return false;
            }
        }
        self.keep_target_clear(measured)
    }

    /// The stationary pose's joints (`scene.camera_arm.q_start`), rad.
    pub fn q_stationary(&self) -> &[f64; 7] {
        &self.q_stationary
    }

    /// The sheet's size (paper x, y), m.
    pub fn paper_size_m(&self) -> [f64; 2] {
        self.paper_size_m
    }

    /// The camera arm's base in the world, m.
    pub fn camera_base_w(&self) -> Vector3<f64> {
        self.arm.t_w_base.translation.vector
    }

    /// The camera's model and the readability rule.
    pub fn view_model(&self) -> &ViewModel {
        self.scorer.view()
    }

    /// The objective the planner scores candidates under (`[planner] objective`).
    pub fn objective(&self) -> crate::view::Objective {
        self.scorer.objective()
    }

    /// The camera's field of view.
    pub fn fov(&self) -> &Fov {
        self.scorer.fov()
    }

    /// The drawing arm's link meshes as last placed.
    pub fn occlusion(&self) -> &ArmOcclusion {
        &self.occlusion
    }

    /// Places the drawing arm at `q` (rad) for the occlusion and the clearance (as a frame does).
    pub fn set_drawing_arm(&mut self, q: &[f64; 7]) {
        fk(&self.model, &mut self.data, q);
        self.occlusion.update_from_data(&self.data);
        if let Some(cl) = self.planner.clearance_mut() {
            cl.update_drawing_arm(q);
        }
    }

    /// Joints that put the camera at `t_w_cam` (every IK branch, q7 swept over its range), every
    /// joint the planner's margin inside its limits, the nearest to `q_near` (the configured start:
    /// the branch an operator would keep); `None` if none does.
    pub fn reach_fixed(&self, t_w_cam: &Isometry3<f64>, q_near: &[f64; 7]) -> Option<[f64; 7]> {
        let t_base_flange = self.arm.t_w_base.inverse() * t_w_cam * self.arm.t_flange_cam.inverse();
        let m = self.planner.config().joint_margin_rad;
        let (lo, hi) = (self.ik.q_min(), self.ik.q_max());
        let within = |q: &[f64; 7]| (0..7).all(|j| q[j] >= lo[j] + m && q[j] <= hi[j] - m);
        let distance = |q: &[f64; 7]| (0..7).map(|j| (q[j] - q_near[j]).powi(2)).sum::<f64>();
        (0..=24)
            .map(|i| lo[6] + m + (hi[6] - lo[6] - 2.0 * m) * i as f64 / 24.0)
            .filter_map(|q7| self.ik.solve_all(&t_base_flange, q7).ok())
            .flat_map(|sols| sols.iter().copied().filter(within).collect::<Vec<_>>())
            .min_by(|a, b| distance(a).total_cmp(&distance(b)))
    }

    /// The drawing arm's joints with the pen upright on the sheet at paper points `points` (m),
    /// by IK from `q_start` (q7 from pi/4 outwards, as a person turns the wrist); the points it
    /// cannot reach are left out. For the survey's clearance and occlusion.
    pub fn drawing_poses_at(&self, points: &[[f64; 2]], q_start: &[f64; 7]) -> Vec<[f64; 7]> {
        let t_br_w = self.t_w_br.inverse();
        let t_w_paper = *self.grid.t_w_paper();
        points
            .iter()
            .filter_map(|&[x, y]| {
                let tip_br = (t_br_w * (t_w_paper * Point3::new(x, y, 0.0))).coords;
                self.ik.solve_pen_upright(&tip_br, self.pen_length_m, q_start)
            })
            .collect()
    }

    /// The pen tip in the world as of the last frame, m.
    pub fn pen_tip_w(&self) -> Vector3<f64> {
        self.pen_w
    }

    /// One camera frame. Allocation-free.
    pub fn frame(&mut self, input: &FrameInput) -> FrameOutput {
        let now = input.now_s;
        if input.drawing_fresh {
            fk(&self.model, &mut self.data, &input.drawing_q);
            self.occlusion.update_from_data(&self.data);
            let t_w_flange = self.t_w_br * self.data.o_m_i[self.flange].to_isometry();
            self.pen_w = (t_w_flange * Point3::new(0.0, 0.0, self.pen_length_m)).coords;
            if let Some(cl) = self.planner.clearance_mut() {
                cl.update_drawing_arm(&input.drawing_q);
            }
        }
        // The measured pose, scored the same way in every condition, then its view resets the
        // memory of what it sees.
        let t_actual = self.camera_pose(&input.camera_q);
        self.scorer.prepare(&self.grid, now);
        self.scorer.set_pen_tip(&self.pen_w);
        let actual = self.scorer.assess(&t_actual, &self.occlusion, &self.grid);
        let pen_tip_visible = self.scorer.sees(&t_actual, &self.occlusion, &self.pen_w);
        let (clearance_arm_m, measured, violation) = match self.planner.clearance_mut() {
            Some(c) => {
                let (arm, table) = c.distances(&input.camera_q);
                self.measured_pair = c.closest_index();
                (arm, c.margin_of(arm, table), arm < c.config().min_arm_m)
            }
            None => (f64::INFINITY, f64::INFINITY, false),
        };
        self.clearance_violations += violation as u64;
        self.clearance_min_m = self.clearance_min_m.min(clearance_arm_m);
        self.scorer.mark_seen(&t_actual, &self.occlusion, &mut self.grid, now);
        let (mut reachable, mut too_close) = (0, 0);
        let mut backed_off = false;
        let status = match self.condition {
            CameraCondition::Stationary => {
                backed_off = self.stationary(measured);
                FrameStatus::Stationary
            }
            CameraCondition::Teleoperated => {
                backed_off = self.keep_target_clear(measured);
                FrameStatus::Teleoperated
            }
            CameraCondition::Autonomous if !input.drawing_fresh => {
                self.stale_frames += 1;
                // Held on a stale state: still never towards a drawing arm last seen close.
                backed_off = self.back_off_and_replan(measured);
                FrameStatus::StaleState
            }
            CameraCondition::Autonomous => {
                let out = self.planner.step(&self.occlusion, &mut self.grid, &self.pen_w, now);
                reachable = out.reachable;
                too_close = out.too_close;
                self.q_target = out.q_target;
                self.t_target = out.t_w_cam;
                if out.candidate.is_some() {
                    FrameStatus::Planned
                } else {
                    self.unreachable_frames += 1;
                    // No candidate keeps (or improves) the clearance: back off by itself.
                    backed_off = self.back_off_and_replan(measured);
                    FrameStatus::NoneReachable
                }
            }
        };
        self.backoff_frames += backed_off as u64;
        let q_sent = self.q_target;
        let clearance_target_m = self.planner.clearance_mut().map_or(f64::INFINITY, |c| c.distances(&q_sent).0);
        // The target's quality with this frame's weights (after the measured view was marked).
        self.scorer.prepare(&self.grid, now);
        self.scorer.set_pen_tip(&self.pen_w);
        let target = self.scorer.assess(&self.t_target, &self.occlusion, &self.grid);
        FrameOutput {
            q_target: self.q_target,
            t_w_cam_target: self.t_target,
            quality: actual.seed_quality,
            quality_target: target.seed_quality,
            actual,
            target,
            pen_tip_visible,
            status,
            reachable,
            too_close,
            clearance_arm_m: clearance_arm_m.min(0.5),
            clearance_target_m: clearance_target_m.min(0.5),
            violation,
            backed_off,
        }
    }
}
