//! One planning step: candidates -> reachability (case-consistent analytical IK of the camera
//! arm, joint limits, joint-velocity bound) -> score -> the best candidate's joint target.
//!
//! Branch and bound: every reachable candidate's field-of-view weight (an upper bound of its
//! score, no rays) is computed first; candidates are then scored in decreasing order of that
//! bound, each evaluation stopping once it cannot beat the best so far, and the loop stops when
//! the next bound cannot. The argmax is the same as scoring everything
//! ([`PlannerConfig::bound_pruning`] = `false` does that; a test checks both agree).

use std::cell::Cell;

use crate::candidates::{CameraState, CandidateParams, CandidateSet};
use crate::clearance::Clearance;
use crate::occlusion::ArmOcclusion;
use crate::score::{Bounded, CanvasGrid, Fov, Score, Scorer, Weights};
use crate::view::{Objective, ViewModel};
use nalgebra::{Isometry3, Matrix6, SMatrix, Vector3, Vector6};
use robot_model::ik::PandaIk;

/// How far beyond [`PlannerConfig::clearance_preferred_m`] the current margin must be for the
/// step to skip the keep-away factor, m: more than a step's candidates can move the camera arm's
/// links (`planner.max_speed_m_s`, 1 m/s, over a 30 Hz frame: 3.3 cm).
const KEEP_AWAY_SLACK_M: f64 = 0.05;

/// The differential IK's ([`Planner::reach_differential`]) Gauss-Newton steps (with the
/// Jacobian of the step's start), ...
const DLS_ITERATIONS: usize = 3;
/// ... its damping (on the pose error's metres and scaled radians) ...
const DLS_DAMPING: f64 = 0.01;
/// ... the length a radian of the camera's rotation counts as (its optical axis 10 cm out) ...
const DLS_LENGTH_M: f64 = 0.1;
/// ... the joint step of its forward-difference Jacobian ...
const DLS_DIFF_RAD: f64 = 1e-6;
/// ... and how near the candidate's pose it must land to count as reaching it: far under what a
/// frame's score can tell (a grid point is 1 cm apart, a pixel at 0.5 m under 1 mm).
const DLS_TOLERANCE_M: f64 = 5e-4;
const DLS_TOLERANCE_RAD: f64 = 1e-3;

/// The pose error of `a` from `b` for the differential IK: position, m, and rotation (the
/// axis-angle vector of `a b^-1`) times [`DLS_LENGTH_M`], in their common frame.
fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> Vector6<f64> {
    let dp = a.translation.vector - b.translation.vector;
    let dr = (a.rotation * b.rotation.inverse()).scaled_axis() * DLS_LENGTH_M;
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Planner settings (the config file has no `[planner]` table yet; these are the defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerConfig {
    /// Candidate sampling.
    pub candidates: CandidateParams,
    /// Camera field of view.
    pub fov: Fov,
    /// Memory weights.
    pub weights: Weights,
    /// Canvas grid points along paper x (long edge). Default 32.
    pub grid_nx: usize,
    /// Canvas grid points along paper y. Default 32.
    pub grid_ny: usize,
    /// Joint velocity bound per joint of the camera arm, rad/s; a candidate whose IK solution
    /// moves any joint faster over `dt` is unreachable. Default 1.0 for all: under half the
    /// Panda's 2.175 (joints 1-4). With 1.5 the camera arm's joint impedance, moving several joints
    /// at once, overshot past 2.175 rad/s and the robot's velocity reflex stopped the arm.
    pub dq_max_rad_s: [f64; 7],
    /// Score candidates in order of their field-of-view bound and stop early (same argmax).
    /// Default `true`.
    pub bound_pruning: bool,
    /// After choosing, mark the grid points the chosen pose sees as seen now (the camera will be
    /// there within the frame). Default `true`; the planner process marks what the *measured*
    /// camera pose sees instead, the same in every camera condition, and sets this `false`.
    pub mark_target_seen: bool,
    /// Classify every grid point once per step for all candidate positions (they lie within
    /// millimetres of each other; [`Scorer::prepare_region`]) and cast rays per candidate only
    /// for the undecided ones. The same scores exactly. Default `true`.
    pub shared_visibility: bool,
    /// A candidate's joints must stay this far inside the joint limits, rad. Default 0.2: the
    /// planner otherwise drives the camera arm out to a stretched arm with the shoulder at its
    /// limit (it sees more from farther away), where small camera steps need fast joint motion
    /// and, in a realtime run, the arm's joints 3 and 5 rang until the velocity reflex stopped it.
    pub joint_margin_rad: f64,
    /// The camera's model and the readability rule. Default: 1280 x 720 over the field of view.
    pub view: ViewModel,
    /// What a candidate is scored by. Default [`Objective::Seed`] (the config file chooses).
    pub objective: Objective,
    /// Readable: a candidate whose clearance margin (beyond the guarded band) is under this has
    /// its score scaled down linearly, to half at the band, so the camera keeps out of the
    /// drawing arm's way rather than skimming its band, m. Default 0.1. (The seed's objective
    /// has no such term.)
    pub clearance_preferred_m: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            candidates: CandidateParams::default(),
            fov: Fov::default(),
            weights: Weights::default(),
            grid_nx: 32,
            grid_ny: 32,
            dq_max_rad_s: [1.0; 7],
            bound_pruning: true,
            mark_target_seen: true,
            shared_visibility: true,
            joint_margin_rad: 0.2,
            view: ViewModel::default(),
            objective: Objective::Seed,
            clearance_preferred_m: 0.1,
        }
    }
}

/// The camera arm's placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraArm {
    /// `T_w_bL`: the camera arm's base in the world.
    pub t_w_base: Isometry3<f64>,
    /// `T_flange_cam`: the optical frame on the flange (`panda_link8`).
    pub t_flange_cam: Isometry3<f64>,
}

impl CameraArm {
    /// From the scene config (`scene.camera_arm.base`, `scene.camera.mount`).
    pub fn from_config(config: &avatar_core::config::Config) -> Self {
        CameraArm {
            t_w_base: config.scene.camera_arm.base.to_isometry(),
            t_flange_cam: config.scene.camera.mount.to_isometry(),
        }
    }
}

/// What a step chose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOutput {
    /// Camera arm joint target, rad.
    pub q_target: [f64; 7],
    /// `T_w_cam` of the target.
    pub t_w_cam: Isometry3<f64>,
    /// Score and quality of the target pose.
    pub score: Score,
    /// Score and quality of the current pose (before the step).
    pub current: Score,
    /// Index of the chosen candidate, or `None` if none was reachable (the current pose is kept).
    pub candidate: Option<usize>,
    /// Number of reachable candidates.
    pub reachable: usize,
    /// Candidates whose rays were cast (the others were pruned by their bound).
    pub evaluated: usize,
    /// Candidates the IK reached but the clearance check refused.
    pub too_close: usize,
}

/// The camera planner: a plain struct; all buffers are sized in [`Planner::new`].
pub struct Planner {
    config: PlannerConfig,
    arm: CameraArm,
    t_base_w: Isometry3<f64>,
    ik: PandaIk,
    state: CameraState,
    q: [f64; 7],
    candidates: CandidateSet,
    scorer: Scorer,
    /// Per candidate: IK solution (valid where `bound[i]` is finite).
    q_sol: Vec<[f64; 7]>,
    /// Per candidate: field-of-view bound, `-inf` if unreachable.
    bound: Vec<f64>,
    /// Per candidate: the clearance preference's factor of its score (1 without one).
    keep_away: Vec<f64>,
    order: Vec<u32>,
    clearance: Option<Clearance>,
    /// (clear, blocked, undecided) grid points of the last step's shared classification.
    region: (usize, usize, usize),
    /// The differential IK's inverse and the joints it is for ([`Planner::dls_inverse`]).
    dls: Cell<Option<([f64; 7], SMatrix<f64, 7, 6>)>>,
}

impl Planner {
    /// A planner for the camera arm at joint positions `q_start` (rad), at rest, scoring on `grid`
    /// against `occlusion`. Allocates; call once.
    pub fn new(
        config: PlannerConfig,
        arm: CameraArm,
        q_start: [f64; 7],
        grid: &CanvasGrid,
        occlusion: &ArmOcclusion,
    ) -> Self {
        let ik = PandaIk::default();
        let n = config.candidates.count();
        let t_w_cam = arm.t_w_base * ik.fk_flange(&q_start) * arm.t_flange_cam;
        Planner {
            config,
            arm,
            t_base_w: arm.t_w_base.inverse(),
            ik,
            state: CameraState::at_rest(t_w_cam),
            q: q_start,
            candidates: CandidateSet::new(config.candidates),
            scorer: Scorer::new(config.weights, config.fov, grid, occlusion).with_view(config.view, config.objective),
            q_sol: vec![[0.0; 7]; n],
            bound: vec![f64::NEG_INFINITY; n],
            keep_away: vec![1.0; n],
            order: (0..n as u32).collect(),
            clearance: None,
            region: (0, 0, 0),
            dls: Cell::new(None),
        }
    }

    /// (clear, blocked, undecided) grid points of the last step's shared visibility
    /// classification ([`PlannerConfig::shared_visibility`]).
    pub fn shared_visibility_counts(&self) -> (usize, usize, usize) {
        self.region
    }

    /// Adds the clearance check: from now on a candidate is reachable only if the camera arm keeps
    /// its clearances there. Keep its drawing arm current with [`Planner::clearance_mut`].
    pub fn with_clearance(mut self, clearance: Clearance) -> Self {
        self.clearance = Some(clearance);
        self
    }

    /// The same planner with the joint limits of `ik` (the robot model's, `PandaIk::from_model`)
    /// instead of the datasheet's.
    pub fn with_ik(mut self, ik: PandaIk) -> Self {
        self.ik = ik;
        self
    }

    /// The clearance check, if any.
    pub fn clearance(&self) -> Option<&Clearance> {
        self.clearance.as_ref()
    }

    /// The clearance check, if any (to update the drawing arm's pose each frame).
    pub fn clearance_mut(&mut self) -> Option<&mut Clearance> {
        self.clearance.as_mut()
    }

    /// The current camera state (the last target, or the start).
    pub fn state(&self) -> &CameraState {
        &self.state
    }

    /// The current joint positions (the last target, or the start), rad.
    pub fn q(&self) -> &[f64; 7] {
        &self.q
    }

    /// The candidates of the last step.
    pub fn candidates(&self) -> &CandidateSet {
        &self.candidates
    }

    /// The scorer (its weights are those of the last step).
    pub fn scorer(&self) -> &Scorer {
        &self.scorer
    }

    /// The scorer, mutable (its weights are those of the last step).
    pub fn scorer_mut(&mut self) -> &mut Scorer {
        &mut self.scorer
    }

    /// The configuration.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// Replaces the camera arm's measured joint positions (rad), at rest; the camera pose follows
    /// by forward kinematics.
    pub fn reset(&mut self, q: [f64; 7]) {
        self.q = q;
        let t_w_cam = self.arm.t_w_base * self.ik.fk_flange(&q) * self.arm.t_flange_cam;
        self.state = CameraState::at_rest(t_w_cam);
    }

    /// As [`Planner::reset`], with the camera moving at `v_w` (m/s) and `omega_w` (rad/s, world
    /// frame): a planner taking over a moving arm (a restart) plans on from its motion instead of
    /// asking it to stop within a frame.
    pub fn reset_moving(&mut self, q: [f64; 7], v_w: Vector3<f64>, omega_w: Vector3<f64>) {
        self.reset(q);
        self.state.v_w = v_w;
        self.state.omega_w = omega_w;
    }

    /// Whether joints `q` (rad) keep [`PlannerConfig::joint_margin_rad`] inside the joint limits,
    /// or, when `q_from` is already inside that band next to a limit, go no deeper into it.
    pub fn keeps_joint_margin(&self, q: &[f64; 7], q_from: &[f64; 7]) -> bool {
        let m = self.config.joint_margin_rad;
        // How far a configuration is inside the band next to a limit (0 when clear of it).
        let intrusion = |q: &[f64; 7]| {
            let (lo, hi) = (self.ik.q_min(), self.ik.q_max());
            (0..7).map(|j| (lo[j] + m - q[j]).max(q[j] - (hi[j] - m)).max(0.0)).fold(0.0, f64::max)
        };
        intrusion(q) <= intrusion(q_from)
    }

    /// Reachability of a camera pose from joint positions `q_from`: case-consistent IK with q7
    /// tried at the current value and then moved by +-1/2 and +-1 of its velocity bound; the
    /// solution must respect the joint limits (the solver's) and `|q - q_from| <= dq_max dt`.
    /// Where that fails, the differential IK of the whole arm ([`Planner::reach_differential`]).
    pub fn reach(&self, t_w_cam: &Isometry3<f64>, q_from: &[f64; 7]) -> Option<[f64; 7]> {
        let dt = self.config.candidates.dt_s;
        let t_base_cam = self.t_base_w * t_w_cam;
        let dq7 = self.config.dq_max_rad_s[6] * dt;
        for k in [0.0, 0.5, -0.5, 1.0, -1.0] {
            let q7 = q_from[6] + k * dq7;
            if let Ok(q) = self.ik.solve_tool_case_consistent(&t_base_cam, &self.arm.t_flange_cam, q7, q_from)
                && (0..7).all(|j| (q[j] - q_from[j]).abs() <= self.config.dq_max_rad_s[j] * dt)
                && self.keeps_joint_margin(&q, q_from)
            {
                return Some(q);
            }
        }
        self.reach_differential(&t_base_cam, q_from)
    }

    /// The camera pose `t_base_cam` (camera arm's base frame) by damped least squares on the
    /// whole arm's Jacobian at `q_from`: a few Gauss-Newton steps on that Jacobian (a chord
    /// method, [`Planner::dls_inverse`]), the joint step held within
    /// `dq_max dt` (scaled as a whole, so its direction stays) and the joint margin. Some if it
    /// lands within [`DLS_TOLERANCE_M`] and [`DLS_TOLERANCE_RAD`] of the pose.
    ///
    /// The analytic IK fixes q7 and solves the other six joints; where that six-joint arm is near
    /// singular (measured: the camera arm with joint 2 at -0.23 rad and joint 4 folded to -2.87,
    /// where a 1 mm move needs joints 1 and 3 to turn 0.1-0.5 rad against each other, or has no
    /// solution for that q7) no q7 of the five tried gives a step within a frame's joint speed,
    /// and the camera froze for 15 s of a drawing. The seven-joint arm is not singular there: its
    /// redundancy carries the move. Everything is fixed-size; nothing allocates.
    fn reach_differential(&self, t_base_cam: &Isometry3<f64>, q_from: &[f64; 7]) -> Option<[f64; 7]> {
        let dt = self.config.candidates.dt_s;
        let p = self.dls_inverse(q_from)?;
        let mut q = *q_from;
        for _ in 0..DLS_ITERATIONS {
            let dq = p * pose_error(t_base_cam, &self.camera_in_base(&q));
            for j in 0..7 {
                q[j] += dq[j];
            }
            // The whole step from `q_from` within a frame's joint speed, its direction kept.
            let over =
                (0..7).map(|j| (q[j] - q_from[j]).abs() / (self.config.dq_max_rad_s[j] * dt)).fold(0.0, f64::max);
            if over > 1.0 {
                for j in 0..7 {
                    q[j] = q_from[j] + (q[j] - q_from[j]) / over;
                }
            }
        }
        let t = self.camera_in_base(&q);
        let (dp, dr) =
            ((t_base_cam.translation.vector - t.translation.vector).norm(), t_base_cam.rotation.angle_to(&t.rotation));
        let (lo, hi) = (self.ik.q_min(), self.ik.q_max());
        (dp <= DLS_TOLERANCE_M
            && dr <= DLS_TOLERANCE_RAD
            && (0..7).all(|j| q[j] >= lo[j] && q[j] <= hi[j])
            && self.keeps_joint_margin(&q, q_from))
        .then_some(q)
    }

    /// The camera's pose in the camera arm's base frame at joints `q`.
    fn camera_in_base(&self, q: &[f64; 7]) -> Isometry3<f64> {
        self.ik.fk_flange(q) * self.arm.t_flange_cam
    }

    /// The damped least-squares inverse `J^T (J J^T + lambda^2 I)^-1` of the camera's Jacobian at
    /// `q` (by forward differences of the forward kinematics), kept for the step: every
    /// candidate of a step starts from the same joints, so it is computed once a step and each
    /// candidate's Gauss-Newton steps reuse it (a chord method: the candidates lie within a
    /// frame's motion, where the Jacobian barely changes). `None` if the damped matrix is not
    /// positive definite (not for a finite `q`).
    fn dls_inverse(&self, q: &[f64; 7]) -> Option<SMatrix<f64, 7, 6>> {
        if let Some((at, p)) = self.dls.get()
            && at == *q
        {
            return Some(p);
        }
        let t = self.camera_in_base(q);
        let mut jac = SMatrix::<f64, 6, 7>::zeros();
        for j in 0..7 {
            let mut qh = *q;
            qh[j] += DLS_DIFF_RAD;
            jac.set_column(j, &(pose_error(&self.camera_in_base(&qh), &t) / DLS_DIFF_RAD));
        }
        let jjt = jac * jac.transpose() + Matrix6::identity() * (DLS_DAMPING * DLS_DAMPING);
        let p = jjt.cholesky()?.solve(&jac).transpose();
        self.dls.set(Some((*q, p)));
        Some(p)
    }

    /// One planning step at time `now_s` (s): `occlusion` must hold the drawing arm's current
    /// pose ([`ArmOcclusion::update`]), `grid` the drawing so far, `p_w_pen` is the pen tip in the
    /// world (m). Chooses the best reachable candidate, moves the planner's state to it, and
    /// marks the grid points it sees as seen at `now_s`. If none is reachable the current pose is
    /// kept and the camera stops (velocities zeroed). Allocation-free.
    pub fn step(
        &mut self,
        occlusion: &ArmOcclusion,
        grid: &mut CanvasGrid,
        p_w_pen: &Vector3<f64>,
        now_s: f64,
    ) -> PlanOutput {
        self.scorer.prepare(grid, now_s);
        self.scorer.set_pen_tip(p_w_pen);
        let current = self.scorer.score(&self.state.t_w_cam, occlusion, grid);
        self.candidates.generate(&self.state, p_w_pen);
        let n = self.candidates.as_slice().len();
        if self.config.shared_visibility {
            // The zero-acceleration candidate is the middle one; every feasible candidate lies
            // within `delta` of it (plus a margin for f32 rounding).
            let c0 = self.candidates.as_slice()[n / 2].next.t_w_cam.translation.vector;
            let delta = self
                .candidates
                .as_slice()
                .iter()
                .filter(|c| c.feasible)
                .map(|c| (c.next.t_w_cam.translation.vector - c0).norm())
                .fold(0.0, f64::max)
                + 1e-5;
            self.region = self.scorer.prepare_region(occlusion, grid, &c0, delta);
        }
        let (mut reachable, mut too_close) = (0, 0);
        let q_now = self.q;
        let margin_now = self.clearance.as_mut().map_or(0.0, |cl| cl.margin(&q_now));
        // Far beyond the preferred margin no candidate of this step can come under it (they lie
        // within a step's motion of the current joints): the factor is 1 for all and the
        // gradient is not needed.
        let prefer = self.config.objective == Objective::Readable
            && self.config.clearance_preferred_m > 0.0
            && self.clearance.is_some()
            && margin_now < self.config.clearance_preferred_m + KEEP_AWAY_SLACK_M;
        // The margin's gradient in the joints by forward differences (7 distance queries a step).
        let mut margin_grad = [0.0; 7];
        if prefer && let Some(cl) = self.clearance.as_mut() {
            let h = 1e-3;
            for (j, g) in margin_grad.iter_mut().enumerate() {
                let mut q = q_now;
                q[j] += h;
                *g = (cl.margin(&q) - margin_now) / h;
            }
        }
        for i in 0..n {
            let c = self.candidates.as_slice()[i];
            self.bound[i] = f64::NEG_INFINITY;
            if !c.feasible {
                continue;
            }
            if let Some(q) = self.reach(&c.next.t_w_cam, &self.q) {
                if let Some(cl) = self.clearance.as_mut()
                    && !cl.allows(&q, margin_now)
                {
                    too_close += 1;
                    continue;
                }
                // The margin at the candidate, linear about the current joints (the candidates
                // lie within millimetres of them).
                let m: f64 = margin_now + (0..7).map(|j| margin_grad[j] * (q[j] - q_now[j])).sum::<f64>();
                self.keep_away[i] =
                    if prefer { 0.5 + 0.5 * (m / self.config.clearance_preferred_m).clamp(0.0, 1.0) } else { 1.0 };
                self.q_sol[i] = q;
                self.bound[i] = if self.config.bound_pruning {
                    self.scorer.fov_bound(&c.next.t_w_cam, grid) * self.keep_away[i]
                } else {
                    f64::INFINITY
                };
                reachable += 1;
            }
        }
        for (k, o) in self.order.iter_mut().enumerate() {
            *o = k as u32;
        }
        if self.config.bound_pruning {
            let bound = &self.bound;
            // Decreasing bound; ties by index so the result is deterministic.
            self.order.sort_unstable_by(|&a, &b| bound[b as usize].total_cmp(&bound[a as usize]).then(a.cmp(&b)));
        }
        let mut best: Option<(usize, f64)> = None;
        let mut evaluated = 0;
        for k in 0..n {
            let i = self.order[k] as usize;
            if self.bound[i] == f64::NEG_INFINITY {
                if self.config.bound_pruning {
                    break;
                }
                continue;
            }
            let best_s = best.map_or(f64::NEG_INFINITY, |b| b.1);
            if self.bound[i] <= best_s {
                break; // sorted: no later candidate can win
            }
            evaluated += 1;
            let t = self.candidates.as_slice()[i].next.t_w_cam;
            let k = self.keep_away[i];
            let s = if self.config.bound_pruning {
                match self.scorer.score_bounded(&t, occlusion, grid, best_s / k) {
                    Bounded::Exact(s) => Bounded::Exact(s * k),
                    Bounded::AtMost(s) => Bounded::AtMost(s * k),
                }
            } else {
                Bounded::Exact(self.scorer.score(&t, occlusion, grid).score * k)
            };
            if let Bounded::Exact(s) = s
                && s > best_s
            {
                best = Some((i, s));
            }
        }
        let total = self.scorer.objective_total_weight();
        let quality = |s: f64| if total > 0.0 { s / total } else { 0.0 };
        let out = match best {
            Some((i, s)) => {
                self.state = self.candidates.as_slice()[i].next;
                self.q = self.q_sol[i];
                PlanOutput {
                    q_target: self.q,
                    t_w_cam: self.state.t_w_cam,
                    score: Score { score: s, quality: quality(s) },
                    current,
                    candidate: Some(i),
                    reachable,
                    evaluated,
                    too_close,
                }
            }
            None => {
                self.state.v_w = Vector3::zeros();
                self.state.omega_w = Vector3::zeros();
                PlanOutput {
                    q_target: self.q,
                    t_w_cam: self.state.t_w_cam,
                    score: current,
                    current,
                    candidate: None,
                    reachable,
                    evaluated,
                    too_close,
                }
            }
        };
        self.scorer.clear_region();
        if self.config.mark_target_seen {
            let t = self.state.t_w_cam;
            self.scorer.mark_seen(&t, occlusion, grid, now_s);
        }
        out
    }
}
