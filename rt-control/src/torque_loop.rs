//! The torque loop's sequence: calibration, handshake, teleoperation and pen-up hold for the
//! drawing arm, inertia-scaled joint control of the camera arm, one call per 1 ms tick.
//!
//! During teleoperation the operator's targets pass, in this order, through the guard
//! ([`TargetGuard`]), the retimer ([`Retimer`]: the operator's path, followed point for point at
//! the pace the bounds allow, at least `lookahead_ticks` behind the newest target) and the
//! jerk-limited shaper ([`PenShaper`]) before they reach the impedance law. The lookahead lets
//! the pen start descending as soon as a stroke's first pen-down target arrives, so that the pen
//! is at the paper (`TOUCH_HEIGHT_M`) when the clock reaches the stroke (the time the shaper needs
//! to bring the pen down from the hover height, computed at start-up). A stroke's clock then
//! waits until the pen presses on the paper (force above `CONTACT_FORCE_N`, at most
//! `retiming::MAX_HOLD_TICKS`), so every stroke is inked from its start and a tap is pressed as
//! long as the person pressed; at a stroke's end it waits until the pen has left the paper
//! (force under [`LIFTED_FORCE_N`]) before moving on.
//!
//! A plain struct over the laws of this crate; the process (`src/main.rs`) feeds it the robot's
//! state and the pen targets and sends what it returns. `step` allocates nothing (the calibration
//! points are preallocated; the plane fit runs once, between two ticks of the calibration phase).

use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3};
use robot_model::{FrameId, Friction, Model};
pub use shm_types::Phase;

use crate::calibration::{PlaneFit, fit_plane, paper_frame, surface_point_from_touch};
use crate::camera::CameraFollower;
use crate::drawing::{ArmMeasurement, CONTACT_FORCE_N, DrawingConfig, DrawingController, DrawingError, PenGoal};
use crate::guard::{GuardConfig, PenTargetIn, Rejection, TargetGuard, TargetStatus};
use crate::joint_inverse_dynamics::JointInverseDynamics;
use crate::limits::TorqueLimiter;
use crate::retiming::{MAX_RATE, Retimer};
use crate::shaping::{PANDA_DDDQ_MAX, PANDA_DDQ_MAX, PenShaper, ShapedGoal, ShapingLimits};
use crate::trajectory::MinJerk;
use crate::{DOF, Vec6, Vec7};

/// Height above the paper below which a descending pen-down goal switches to force control, m.
pub const TOUCH_HEIGHT_M: f64 = 0.001;

/// A stroke starts pressing only once the shaped tip is this close, along the paper, to the
/// stroke's first point, m: a pen that lags behind the operator at a stroke's start touches down
/// late rather than in the wrong place. Once pressing, it stays down to the stroke's end, however
/// far it lags (that lag is measured, not hidden).
pub const TOUCH_LAG_M: f64 = 0.0005;

/// ... or once it has waited this long at the touch height over the paper, ticks (should the tip
/// never come within [`TOUCH_LAG_M`]; it travels there at the shaper's bounds from wherever the
/// air between strokes left it, up to about a second across the sheet).
pub const TOUCH_WAIT_TICKS: u64 = 800;

/// Below this estimated force a lifting pen has left the paper, N.
pub const LIFTED_FORCE_N: f64 = 0.1;

/// What the sequence needs besides the laws' gains.
#[derive(Debug, Clone)]
pub struct LoopConfig {
    /// Control period, s.
    pub dt: f64,
    /// Ticks between two pen targets (5 at 200 Hz and 1 kHz).
    pub target_period_ticks: u32,
    /// `T_bR_paper` as configured (the start of the calibration).
    pub t_br_paper_nominal: Isometry3<f64>,
    /// Paper size (long x, short y), m.
    pub paper_size_m: [f64; 2],
    /// Touch points in the nominal paper frame, m (paper x, y).
    pub calibration_points: Vec<[f64; 2]>,
    /// Force of each touch, N.
    pub calibration_force_n: f64,
    /// Ticks each touch presses.
    pub calibration_press_ticks: u64,
    /// Hover height above the paper for moves, m.
    pub hover_height_m: f64,
    /// Speed limit of minimum-jerk moves, m/s.
    pub move_speed_m_s: f64,
    /// Pen spring stiffness, N/m (to find the surface under a pressed tip).
    pub pen_spring_n_per_m: f64,
    /// The camera arm's stationary joint target, rad.
    pub camera_q_hold: [f64; DOF],
    /// One camera frame in ticks: camera targets arrive this often (`planner.frame_ticks`); the
    /// camera arm holds after three frames without one.
    pub camera_frame_ticks: u64,
    /// The drawing controller's gains.
    pub drawing: DrawingConfig,
    /// Target validation.
    pub guard: GuardConfig,
    /// Bounds of the shaped pen goal.
    pub shaping: ShapingLimits,
    /// Height of the operator's pen-up targets above the paper (`tablet.pen_up_height_m`), m: the
    /// lookahead is sized for the descent from it.
    pub pen_up_height_m: f64,
}

impl LoopConfig {
    /// `n` touch points spread over the paper inside a margin: the four corners of the inner
    /// rectangle, the centre, then further points on a grid.
    pub fn spread_points(size_m: [f64; 2], n: usize) -> Vec<[f64; 2]> {
        let (w, h) = (size_m[0], size_m[1]);
        let (x0, x1, y0, y1) = (0.2 * w, 0.8 * w, 0.25 * h, 0.75 * h);
        let mut pts = vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1], [0.5 * w, 0.5 * h]];
        let extra = [[0.5 * w, y0], [x1, 0.5 * h], [0.5 * w, y1], [x0, 0.5 * h]];
        pts.extend(extra.iter().copied().cycle().take(n.saturating_sub(5)));
        pts.truncate(n.max(5));
        pts
    }
}

/// One tick's input.
#[derive(Debug, Clone, Copy)]
pub struct LoopInput {
    /// The robot's tick.
    pub tick: u64,
    /// The drawing arm.
    pub drawing: ArmMeasurement,
    /// The camera arm's joint positions, rad.
    pub camera_q: [f64; DOF],
    /// The camera arm's joint velocities, rad/s.
    pub camera_dq: [f64; DOF],
    /// A pen target that arrived for this tick, if any.
    pub target: Option<PenTargetIn>,
    /// A camera-arm joint target that arrived for this tick, if any (30 Hz from the planner).
    pub camera_target: Option<[f64; DOF]>,
}

/// The paper as calibrated.
#[derive(Debug, Clone, Copy)]
pub struct Calibrated {
    /// `T_bR_paper`.
    pub t_br_paper: Isometry3<f64>,
    /// The plane fit.
    pub fit: PlaneFit,
    /// Points touched.
    pub points: usize,
}

/// One tick's output.
#[derive(Debug, Clone, Copy)]
pub struct LoopOutput {
    /// Drawing arm torque without gravity, Nm.
    pub tau_drawing: [f64; DOF],
    /// Camera arm torque without gravity, Nm.
    pub tau_camera: [f64; DOF],
    /// The phase after this tick.
    pub phase: Phase,
    /// Set on the one tick the calibration finished.
    pub calibrated: Option<Calibrated>,
    /// The goal the drawing arm followed this tick.
    pub goal: PenGoal,
    /// The pen pose, base frame.
    pub pen: Isometry3<f64>,
    /// Estimated normal force on the paper, N.
    pub force_n: f64,
    /// Energy in the tank, J.
    pub tank_energy_j: f64,
    /// Why this tick's target was rejected, if it was.
    pub rejected: Option<Rejection>,
    /// Targets rejected so far (pen and camera).
    pub rejected_total: u64,
    /// The tick teleoperation began (the tablet's time origin), once it has.
    pub teleoperation_since: Option<u64>,
}

/// Steps of the path parameter at which a move's joint path is found
/// ([`TorqueLoop::start_move`]): 16 over a move of at most the sheet's diagonal (0.5 m), so a step
/// of at most 3 cm, along which the Jacobian barely turns.
const MOVE_PATH_STEPS: usize = 16;
/// The damping of that differential IK, on metres and radians: far under the pen Jacobian's
/// least singular value over the sheet, so it only guards the solve.
const MOVE_IK_DAMPING: f64 = 1e-3;

#[derive(Debug, Clone, Copy)]
struct Move {
    traj: MinJerk,
    start_tick: u64,
    hold_ticks: u64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum CalStage {
    Above,
    Press { since: u64 },
    Lift,
}

/// The sequence.
pub struct TorqueLoop {
    cfg: LoopConfig,
    ctl: DrawingController,
    camera: JointInverseDynamics,
    camera_friction: Friction,
    camera_follower: CameraFollower,
    camera_limiter: TorqueLimiter,
    guard: TargetGuard,
    phase: Phase,
    t_br_paper: Isometry3<f64>,
    r_br_pen: UnitQuaternion<f64>,
    motion: Option<Move>,
    goal: PenGoal,
    cal_index: usize,
    cal_stage: CalStage,
    cal_sum: Vector3<f64>,
    cal_samples: u32,
    cal_points: Vec<Vector3<f64>>,
    teleoperation_since: Option<u64>,
    started: bool,
    shaper: PenShaper,
    /// The drawing arm's joint velocity limits (the model's), rad/s.
    dq_max: [f64; DOF],
    /// The operator's path, followed at the pace the bounds allow, `lookahead_ticks` behind at
    /// the least.
    retimer: Retimer,
    lookahead_ticks: u64,
    /// Last tick's goal was pen-down but the pen has not touched the paper in this stroke yet:
    /// the clock waits for the touch-down.
    waiting_to_press: bool,
    /// This tick's followed goal is pen-down.
    goal_down: bool,
    /// The pen has pressed on the paper (force above `CONTACT_FORCE_N`) since the stroke began.
    stroke_touched: bool,
    /// How far the shaped goal was from the retimed target last tick, m.
    shaper_lag_m: f64,
    /// Where the pen-up hold lifts the pen to.
    hold_pose: Isometry3<f64>,
    /// The shaped goal presses (a stroke has touched down and not ended).
    pressing: bool,
    /// The tick the tip of a stroke waiting to press got down to the touch height over the paper,
    /// if it has.
    touch_height_since: Option<u64>,
}

/// Ticks the shaper needs to bring the pen from `height_m` above the paper to
/// [`TOUCH_HEIGHT_M`] at rest, with the normal bounds scaled by `scale` (the joint-limit factor
/// may slow it down): the retimer's lookahead, rounded up to whole target periods.
fn lookahead_ticks(limits: &ShapingLimits, dt: f64, height_m: f64, period_ticks: u32, scale: f64) -> u64 {
    use rsruckig::prelude::{IgnoreErrorHandler, InputParameter, OutputParameter, Ruckig, RuckigResult};
    let mut otg = Ruckig::<1, IgnoreErrorHandler>::new(None, dt);
    let mut input = InputParameter::new(None);
    let mut output = OutputParameter::new(None);
    input.current_position[0] = height_m.max(TOUCH_HEIGHT_M);
    input.target_position[0] = TOUCH_HEIGHT_M;
    input.max_velocity[0] = limits.v_normal_m_s * scale;
    input.max_acceleration[0] = limits.a_normal_m_s2 * scale;
    input.max_jerk[0] = limits.j_normal_m_s3;
    let mut ticks = 0u64;
    while ticks < 100_000 && matches!(otg.update(&input, &mut output), Ok(RuckigResult::Working)) {
        output.pass_to_input(&mut input);
        ticks += 1;
    }
    let p = period_ticks.max(1) as u64;
    ticks.div_ceil(p) * p
}

impl TorqueLoop {
    /// Builds the loop for `model` (the flange frame `flange`).
    pub fn new(model: Model, flange: FrameId, cfg: LoopConfig) -> Result<Self, DrawingError> {
        let n = cfg.calibration_points.len();
        let mut dq_max = [f64::INFINITY; DOF];
        for (limit, l) in dq_max.iter_mut().zip(model.joint_limits()) {
            *limit = l.velocity;
        }
        // The joint-limit factor rarely drops below one half over the sheet: size for that.
        let lookahead = lookahead_ticks(&cfg.shaping, cfg.dt, cfg.pen_up_height_m, cfg.target_period_ticks, 0.5);
        // Both arms are the same Panda: the camera arm's law uses the same model.
        let camera = JointInverseDynamics::new(model.clone());
        let ctl = DrawingController::new(model, flange, cfg.drawing)?;
        Ok(Self {
            shaper: PenShaper::new(cfg.shaping, cfg.dt, dq_max, PANDA_DDQ_MAX),
            dq_max,
            retimer: Retimer::new(cfg.dt, lookahead, cfg.target_period_ticks),
            lookahead_ticks: lookahead,
            waiting_to_press: false,
            goal_down: false,
            stroke_touched: false,
            shaper_lag_m: 0.0,
            hold_pose: Isometry3::identity(),
            pressing: false,
            touch_height_since: None,
            camera,
            // The same identified friction as the drawing arm's feedforward (both are Pandas).
            camera_friction: if cfg.drawing.joint_friction_feedforward {
                Friction::panda()
            } else {
                Friction::none(DOF)
            },
            camera_follower: CameraFollower::new(
                cfg.camera_q_hold,
                cfg.camera_frame_ticks,
                3 * cfg.camera_frame_ticks + 1,
            ),
            camera_limiter: TorqueLimiter::new(cfg.drawing.tau_max, cfg.drawing.rate_max_nm),
            guard: TargetGuard::new(cfg.guard),
            phase: Phase::Calibration,
            t_br_paper: cfg.t_br_paper_nominal,
            r_br_pen: UnitQuaternion::identity(),
            motion: None,
            goal: PenGoal::at_rest(Isometry3::identity(), false, 0.0),
            cal_index: 0,
            cal_stage: CalStage::Above,
            cal_sum: Vector3::zeros(),
            cal_samples: 0,
            cal_points: Vec::with_capacity(n),
            teleoperation_since: None,
            started: false,
            cfg,
            ctl,
        })
    }

    /// The paper in use (nominal until calibrated).
    pub fn t_br_paper(&self) -> &Isometry3<f64> {
        &self.t_br_paper
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// How far the followed targets lag behind the operator's, ticks (see the module doc).
    pub fn lookahead_ticks(&self) -> u64 {
        self.lookahead_ticks
    }

    /// The retimer (its lag, skips and expired holds).
    pub fn retimer(&self) -> &Retimer {
        &self.retimer
    }

    /// How far the shaped goal was from the retimed target in the last teleoperation tick, m:
    /// what the shaper's bounds did not let it follow (the plan's own margin of error).
    pub fn shaper_lag_m(&self) -> f64 {
        self.shaper_lag_m
    }

    /// The shaper (its bounds, its failure count).
    pub fn shaper(&self) -> &PenShaper {
        &self.shaper
    }

    /// The target guard (rejection counts).
    pub fn guard(&self) -> &TargetGuard {
        &self.guard
    }

    fn normal(&self) -> Vector3<f64> {
        self.t_br_paper.rotation * Vector3::z()
    }

    /// The pen pose at paper (x, y), height `h` above it, perpendicular to the paper in use.
    fn pose_on_paper(&self, x: f64, y: f64, h: f64) -> Isometry3<f64> {
        let p = self.t_br_paper.transform_point(&Vector3::new(x, y, h).into()).coords;
        Isometry3::from_parts(Translation3::from(p), self.r_br_pen)
    }

    /// A minimum-jerk move of the pen from `from` (its pose at the measured joints `q`) to `to`,
    /// held `hold_ticks` at the end: as fast as the Cartesian move limits allow, then stretched so
    /// that its joint path keeps the drawing's joint bounds (`joint_velocity_fraction` of each
    /// joint's velocity limit, `joint_acceleration_fraction` of its acceleration limit) and the
    /// Panda's jerk limits ([`MinJerk::within_joint_limits`]). The handshake's and the
    /// calibration's moves are planned here, as the drawing is by the shaper.
    fn start_move(&mut self, tick: u64, q: &[f64; DOF], from: Isometry3<f64>, to: Isometry3<f64>, hold_ticks: u64) {
        let v = self.cfg.move_speed_m_s;
        let traj = MinJerk::with_limits(from, to, v, 4.0 * v, 2.0, 8.0, 0.2);
        let (dq_ds, d2q_ds2) = self.joint_path_bounds(&traj, q);
        let l = &self.cfg.shaping;
        let v_max = core::array::from_fn(|i| l.joint_velocity_fraction * self.dq_max[i]);
        let a_max = core::array::from_fn(|i| l.joint_acceleration_fraction * PANDA_DDQ_MAX[i]);
        let traj = traj.within_joint_limits(&dq_ds, &d2q_ds2, &v_max, &a_max, &PANDA_DDDQ_MAX);
        self.motion = Some(Move { traj, start_tick: tick, hold_ticks });
    }

    /// The largest `|dq/ds|` and `|d2q/ds2|` of each joint along `traj`'s path (`s` from 0 to 1)
    /// from joints `q`: the path followed by damped least squares on the pen Jacobian
    /// ([`MOVE_PATH_STEPS`] steps, two Gauss-Newton iterations each), the derivatives by finite
    /// differences of that joint path. The least-norm joint motion: the impedance law's null
    /// space adds its pull towards `q_null` on top, which the joint bounds' margin
    /// (`joint_velocity_fraction`) covers as it does in the drawing. Allocates nothing.
    fn joint_path_bounds(&mut self, traj: &MinJerk, q: &[f64; DOF]) -> ([f64; DOF], [f64; DOF]) {
        let ds = 1.0 / MOVE_PATH_STEPS as f64;
        let mut q = Vec7::from(*q);
        let (mut q_prev, mut dq_prev) = (q, None::<Vec7>);
        let (mut d1, mut d2) = ([0.0f64; DOF], [0.0f64; DOF]);
        for k in 1..=MOVE_PATH_STEPS {
            let target = traj.pose_at(k as f64 * ds);
            for _ in 0..2 {
                let (pose, j) = self.ctl.pen_kinematics(&q.into());
                let dp = target.translation.vector - pose.translation.vector;
                let dr = (target.rotation * pose.rotation.inverse()).scaled_axis();
                let e = Vec6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
                let jjt = j * j.transpose() + Matrix6::identity() * (MOVE_IK_DAMPING * MOVE_IK_DAMPING);
                let Some(ch) = jjt.cholesky() else { break };
                q += j.transpose() * ch.solve(&e);
            }
            let dq = (q - q_prev) / ds;
            for i in 0..DOF {
                d1[i] = d1[i].max(dq[i].abs());
                if let Some(p) = dq_prev {
                    d2[i] = d2[i].max(((dq[i] - p[i]) / ds).abs());
                }
            }
            (q_prev, dq_prev) = (q, Some(dq));
        }
        (d1, d2)
    }

    /// The goal of the running move and whether it (and its hold) is over.
    fn follow_move(&mut self, tick: u64, pen_down: bool, force_n: f64) -> bool {
        let Some(m) = self.motion else { return true };
        let t = (tick - m.start_tick) as f64 * self.cfg.dt;
        let pt = m.traj.sample(t);
        self.goal = PenGoal { pose: pt.pose, twist: pt.twist, accel: pt.accel, pen_down, force_n };
        let done = t >= m.traj.duration_s() + m.hold_ticks as f64 * self.cfg.dt;
        if done {
            self.motion = None;
        }
        done
    }

    /// `g` moved along the paper normal to `h` above the paper, at rest along the normal (the
    /// pre-approach of a coming stroke, the wait before a stroke presses).
    fn with_height(&self, mut g: PenGoal, h: f64) -> PenGoal {
        let n = self.normal();
        let h_g = n.dot(&(g.pose.translation.vector - self.t_br_paper.translation.vector));
        if h_g != h {
            g.pose.translation.vector += n * (h - h_g);
            let v_n = n.dot(&g.twist.fixed_rows::<3>(0).into_owned());
            for i in 0..3 {
                g.twist[i] -= n[i] * v_n;
            }
        }
        g
    }

    /// Whether a stroke that is waiting to press may now: the shaped tip is down at the touch height
    /// and over the stroke's point `g` (where its clock waits), or has waited [`TOUCH_WAIT_TICKS`]
    /// there.
    fn may_press(&mut self, tick: u64, g: &PenGoal, sh: &ShapedGoal) -> bool {
        if sh.height_m > TOUCH_HEIGHT_M + 1e-4 {
            return false;
        }
        let since = *self.touch_height_since.get_or_insert(tick);
        let n = self.t_br_paper.rotation * Vector3::z();
        let d = g.pose.translation.vector - sh.goal.pose.translation.vector;
        (d - n * n.dot(&d)).norm() <= TOUCH_LAG_M || tick - since >= TOUCH_WAIT_TICKS
    }

    fn lifted(&self, pose: &Isometry3<f64>) -> Isometry3<f64> {
        let up = self.normal() * self.cfg.hover_height_m;
        Isometry3::from_parts(Translation3::from(pose.translation.vector + up), pose.rotation)
    }

    /// One tick.
    pub fn step(&mut self, input: &LoopInput) -> LoopOutput {
        let tick = input.tick;
        let (pen_now, j_pen) = self.ctl.pen_kinematics(&input.drawing.q);
        if !self.started {
            // Keep the start's yaw; tilt the pen axis onto the paper's inward normal.
            let z0 = pen_now.rotation * Vector3::z();
            let into = -self.normal();
            self.r_br_pen = UnitQuaternion::rotation_between(&z0, &into).unwrap_or_default() * pen_now.rotation;
            self.goal = PenGoal::at_rest(pen_now, false, 0.0);
            self.started = true;
        }
        let mut rejected = None;
        let mut accepted = None;
        if let Some(t) = &input.target {
            if t.hold {
                // The operator's stream is lost: no target, now (the stale rule below lifts and
                // holds), not a pen-up point at the end of the path still to be drawn.
                self.guard.expire();
            } else {
                match self.guard.submit(tick, t) {
                    Ok(a) => accepted = Some(a),
                    Err(r) => rejected = Some(r),
                }
            }
        }
        let mut calibrated = None;
        match self.phase {
            // The loop is never idle or stopped: that is the robot's state, not the sequence's.
            Phase::Idle | Phase::Stopped => {}
            Phase::Calibration => calibrated = self.calibration_tick(tick, &pen_now, &input.drawing),
            Phase::Handshake => {
                if self.motion.is_none() {
                    // Wait for a fresh target, then move to it with the pen up.
                    if let (TargetStatus::Fresh, Some(last)) = (self.guard.status(tick), self.guard.last_good()) {
                        let to = if last.pen_down { self.lifted(&last.pose) } else { last.pose };
                        self.start_move(tick, &input.drawing.q, pen_now, to, 100);
                    } else {
                        self.goal = PenGoal::at_rest(self.goal.pose, false, 0.0);
                    }
                }
                if self.motion.is_some() && self.follow_move(tick, false, 0.0) {
                    let last = *self.guard.last_good().expect("a move starts only from a good target");
                    let start = PenGoal { pen_down: false, force_n: 0.0, ..last };
                    self.retimer.start_at(tick, start, &self.t_br_paper);
                    self.shaper.reset(&self.t_br_paper, &self.r_br_pen, &self.goal.pose, &self.goal.twist);
                    self.phase = Phase::Teleoperation;
                    self.teleoperation_since.get_or_insert(tick);
                }
            }
            Phase::Teleoperation | Phase::PenUpHold => {
                if let Some(a) = accepted {
                    if a.restart {
                        // Targets came back after a pause: reach them again smoothly.
                        self.phase = Phase::Handshake;
                        self.retimer.reset();
                    } else {
                        self.phase = Phase::Teleoperation;
                        let skipped = self.retimer.skipped();
                        let drawn = input.target.map_or(0, |t| t.sample_ns);
                        self.retimer.push(tick, drawn, a.goal);
                        if self.retimer.skipped() > skipped && self.pressing {
                            // The clock fell MAX_LAG_S behind and jumped over path it could not
                            // draw: lift rather than drag a line across it, and touch down again
                            // where the clock is (it waits for that).
                            self.pressing = false;
                            self.touch_height_since = None;
                            self.stroke_touched = false;
                        }
                    }
                }
                if self.phase == Phase::Teleoperation && self.guard.status(tick) == TargetStatus::Stale {
                    // The stream has been silent for the stale time: drop what waits, brake and
                    // lift within the shaper's bounds, hold.
                    self.phase = Phase::PenUpHold;
                    self.pressing = false;
                    self.touch_height_since = None;
                    self.waiting_to_press = false;
                    self.goal_down = false;
                    self.stroke_touched = false;
                    self.retimer.reset();
                    self.hold_pose = self.lifted(&self.goal.pose);
                }
                match self.phase {
                    Phase::Teleoperation => {
                        // Plan with the bounds the shaper applies now; look for a coming stroke as
                        // far ahead as the clock may run in the lookahead.
                        self.retimer.set_bounds(self.shaper.plan_bounds());
                        let coming = self.retimer.pen_down_within(self.lookahead_ticks as f64 * MAX_RATE);
                        if let Some(mut g) = self.retimer.step(tick, self.waiting_to_press) {
                            if !g.pen_down && coming {
                                g = self.with_height(g, TOUCH_HEIGHT_M);
                            }
                            // Press only once the shaped tip is at the paper and over the stroke:
                            // until then the shaper is sent to the touch height above the target.
                            let press_now = g.pen_down && self.pressing;
                            let to = if g.pen_down && !press_now {
                                PenGoal { pen_down: false, force_n: 0.0, ..self.with_height(g, TOUCH_HEIGHT_M) }
                            } else {
                                g
                            };
                            let sh = self.shaper.step(&to, &j_pen);
                            self.shaper_lag_m = sh.lag_m;
                            self.pressing = g.pen_down && (press_now || self.may_press(tick, &g, &sh));
                            self.goal_down = g.pen_down;
                            if !g.pen_down {
                                self.touch_height_since = None;
                                self.stroke_touched = false;
                            }
                            self.goal = sh.goal;
                        }
                    }
                    Phase::PenUpHold => {
                        let sh = self.shaper.step(&PenGoal::at_rest(self.hold_pose, false, 0.0), &j_pen);
                        self.goal = sh.goal;
                    }
                    _ => self.goal = PenGoal::at_rest(self.goal.pose, false, 0.0),
                }
            }
        }
        let n = self.normal();
        let out = self.ctl.torque(&input.drawing, &self.goal, &n);
        if self.phase == Phase::Teleoperation {
            // A stroke goes on once its pen has touched the paper: until then its clock waits
            // (so a stroke is inked from its first point, a tap for as long as it was pressed).
            self.stroke_touched |= self.pressing && out.force_n > CONTACT_FORCE_N;
            // ... and once it has ended, waits until the pen has left the paper (so that the pen
            // does not drag a line to the next stroke while its spring relaxes).
            let on_paper = out.force_n > LIFTED_FORCE_N;
            self.waiting_to_press = (self.goal_down && !self.stroke_touched) || (!self.goal_down && on_paper);
        }
        let (q, dq) = (Vec7::from(input.camera_q), Vec7::from(input.camera_dq));
        if let Some(q_d) = &input.camera_target {
            self.camera_follower.push(tick, q_d);
        }
        let (q_cam_d, dq_cam_d, ddq_cam_d) = self.camera_follower.goal(tick, self.cfg.dt);
        // The camera arm's joint friction, fed forward at the reference's velocity (not the
        // measured one: that would be positive velocity feedback, undoing the light damping).
        let tau_cam = self.camera.torque(&q_cam_d, &dq_cam_d, &ddq_cam_d, &q, &dq)
            + Vec7::from_fn(|i, _| self.camera_friction.torque(i, dq_cam_d[i]));
        let (tau_cam, _) = self.camera_limiter.apply(&tau_cam);
        LoopOutput {
            tau_drawing: out.tau,
            tau_camera: tau_cam.into(),
            phase: self.phase,
            calibrated,
            goal: self.goal,
            pen: out.pose,
            force_n: out.force_n,
            tank_energy_j: out.tank_energy_j,
            rejected,
            rejected_total: self.guard.total_rejections() + self.camera_follower.rejected(),
            teleoperation_since: self.teleoperation_since,
        }
    }

    fn calibration_tick(&mut self, tick: u64, pen_now: &Isometry3<f64>, arm: &ArmMeasurement) -> Option<Calibrated> {
        let [x, y] = self.cfg.calibration_points[self.cal_index];
        let h = self.cfg.hover_height_m;
        match self.cal_stage {
            CalStage::Above => {
                if self.motion.is_none() {
                    let to = self.pose_on_paper(x, y, h);
                    self.start_move(tick, &arm.q, *pen_now, to, 50);
                }
                if self.follow_move(tick, false, 0.0) {
                    self.cal_stage = CalStage::Press { since: tick };
                    self.cal_sum = Vector3::zeros();
                    self.cal_samples = 0;
                }
            }
            CalStage::Press { since } => {
                // Press on the nominal surface point; the true one is a few mm off, which the low
                // normal stiffness and the force branch absorb.
                self.goal = PenGoal::at_rest(self.pose_on_paper(x, y, 0.0), true, self.cfg.calibration_force_n);
                let elapsed = tick - since;
                let press = self.cfg.calibration_press_ticks;
                if elapsed >= press - press / 5 {
                    let axis = pen_now.rotation * Vector3::z();
                    let f = Vector3::new(arm.f_ext_hat[0], arm.f_ext_hat[1], arm.f_ext_hat[2]);
                    self.cal_sum +=
                        surface_point_from_touch(&pen_now.translation.vector, &axis, &f, self.cfg.pen_spring_n_per_m);
                    self.cal_samples += 1;
                }
                if elapsed >= press {
                    self.cal_points.push(self.cal_sum / self.cal_samples.max(1) as f64);
                    self.cal_stage = CalStage::Lift;
                    let up = self.pose_on_paper(x, y, h);
                    self.start_move(tick, &arm.q, *pen_now, up, 0);
                }
            }
            CalStage::Lift => {
                if self.follow_move(tick, false, 0.0) {
                    self.cal_index += 1;
                    self.cal_stage = CalStage::Above;
                    if self.cal_index == self.cfg.calibration_points.len() {
                        return self.finish_calibration();
                    }
                }
            }
        }
        None
    }

    fn finish_calibration(&mut self) -> Option<Calibrated> {
        let towards = self.cfg.t_br_paper_nominal.rotation * Vector3::z();
        self.phase = Phase::Handshake;
        match fit_plane(&self.cal_points, &towards) {
            Ok(fit) => {
                self.t_br_paper = paper_frame(&self.cfg.t_br_paper_nominal, &fit);
                // Re-aim the pen at the calibrated normal for everything that follows.
                let z = self.r_br_pen * Vector3::z();
                self.r_br_pen = UnitQuaternion::rotation_between(&z, &-(self.t_br_paper.rotation * Vector3::z()))
                    .unwrap_or_default()
                    * self.r_br_pen;
                Some(Calibrated { t_br_paper: self.t_br_paper, fit, points: self.cal_points.len() })
            }
            // Keep the nominal paper; the process reports the failure.
            Err(_) => None,
        }
    }
}

impl LoopConfig {
    /// From the configuration file, for a drawing arm whose base is `T_w_bR` there.
    pub fn from_config(cfg: &avatar_core::config::Config) -> Self {
        let dt = cfg.run.period_us as f64 * 1e-6;
        let drawing = DrawingConfig {
            pen_length_m: cfg.scene.pen.length_m,
            k_env_normal: cfg.scene.pen.spring.stiffness_n_per_m,
            q_null: cfg.scene.drawing_arm.q_start,
            dt,
            ..DrawingConfig::default()
        };
        let guard = GuardConfig {
            force_min_n: cfg.tablet.force_min_n,
            force_max_n: cfg.tablet.force_max_n,
            stale_ticks: cfg.control.stale_target_ms * 1000 / cfg.run.period_us,
            ..GuardConfig::default()
        };
        let c = &cfg.control;
        Self {
            dt,
            target_period_ticks: cfg.ticks_per_pen_target() as u32,
            t_br_paper_nominal: cfg.nominal_t_br_paper(),
            paper_size_m: cfg.scene.paper.size_m,
            calibration_points: Self::spread_points(cfg.scene.paper.size_m, c.calibration_points),
            calibration_force_n: c.calibration_force_n,
            calibration_press_ticks: (c.calibration_press_s / dt).round() as u64,
            hover_height_m: c.hover_height_m,
            move_speed_m_s: c.move_speed_m_s,
            pen_spring_n_per_m: cfg.scene.pen.spring.stiffness_n_per_m,
            camera_q_hold: cfg.scene.camera_arm.q_start,
            camera_frame_ticks: cfg.planner.frame_ticks,
            drawing,
            guard,
            shaping: ShapingLimits {
                v_tangential_m_s: c.shaping.tangential_speed_m_s,
                a_tangential_m_s2: c.shaping.tangential_acceleration_m_s2,
                j_tangential_m_s3: c.shaping.tangential_jerk_m_s3,
                v_normal_m_s: c.shaping.normal_speed_m_s,
                a_normal_m_s2: c.shaping.normal_acceleration_m_s2,
                j_normal_m_s3: c.shaping.normal_jerk_m_s3,
                w_rad_s: c.shaping.angular_speed_rad_s,
                dw_rad_s2: c.shaping.angular_acceleration_rad_s2,
                ddw_rad_s3: c.shaping.angular_jerk_rad_s3,
                joint_velocity_fraction: c.shaping.joint_velocity_fraction,
                joint_acceleration_fraction: c.shaping.joint_acceleration_fraction,
            },
            pen_up_height_m: cfg.tablet.pen_up_height_m,
        }
    }
}
