//! The drawing arm's unified force/impedance controller (REFERENCE.md section 6):
//!
//! `tau = J^T (F_imp + s alpha rho F_f d_f + F_mu) + tau_null + C(q, dq) dq [+ tau_friction(dq)]`,
//!
//! then saturated and rate-limited ([`TorqueLimiter`]). Gravity is not included (the robot adds
//! it). All vectors in the drawing arm's base frame `bR`, at the pen tip:
//!
//! - `J`: the flange Jacobian shifted to the pen tip, `pen_length_m` along the flange's z
//!   (`v_tip = v_flange + w x r`, i.e. the linear rows gain `-[r]x J_w`);
//! - `F_imp`: [`CartesianImpedance`] towards the goal pose `T_bR_pen` (the pen frame's z is the pen
//!   axis pointing into the paper, its orientation is the flange's), with velocity and acceleration
//!   feedforward from the goal;
//! - `n`: the unit paper normal out of the paper (towards the arm), `d_f = -n` the force direction;
//! - `s` in [0, 1]: the pen-down blend, ramped over `pen_down_ramp_s` when the goal's `pen_down`
//!   changes, so that neither the normal stiffness nor the force branch steps. Pen down (`s = 1`):
//!   normal stiffness `k_normal_down` (low) and the force branch drives the normal force to `F_d`;
//!   pen up (`s = 0`): `k_trans` in every direction, no force branch, integrator reset;
//! - `F_f`: [`ForcePi`] on the estimated pressing force `F_ext = f_ext_hat . d_f` (the robot's sign:
//!   positive while the pen pushes on the paper); `alpha` from the [`EnergyTank`] and `rho` from
//!   [`ContactShaping`] on the tip's overshoot `(p - p_d) . d_f`;
//! - `F_mu` (optional, `paper_friction_mu > 0`): feedforward of the paper's sliding friction,
//!   `mu F_ext` along the goal's tangential velocity (regularised below 5 mm/s);
//! - `tau_friction`: the identified joint friction (Gaz et al.) at the measured `dq`, when
//!   `joint_friction_feedforward` is set.
//!
//! [`DrawingController::torque`] allocates nothing.

use nalgebra::{Isometry3, Matrix3, Vector3};
use robot_model::{Data, FrameId, Friction, Model, coriolis, crba, jacobian};

use crate::contact::ContactShaping;

/// Measured normal force at which the force integrator runs at its full rate, N (it is gated
/// proportionally below, and stopped without contact).
pub const CONTACT_FORCE_N: f64 = 0.5;
use crate::force::{ForceGains, ForcePi};
use crate::impedance::{CartesianImpedance, ImpedanceGains, pose_error, task_inertia};
use crate::limits::{LimitReport, TAU_MAX_NM, TorqueLimiter};
use crate::tank::{EnergyTank, TankConfig};
use crate::{DOF, Jac, Mat7, Vec6, Vec7};

/// What the controller reads of the drawing arm's state each tick (the fields of
/// `shm_types::ArmState` it uses).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmMeasurement {
    /// Joint positions, rad.
    pub q: [f64; DOF],
    /// Joint velocities, rad/s.
    pub dq: [f64; DOF],
    /// Estimated external wrench at the pen tip, base frame, (N, Nm), with the robot's sign: what
    /// the robot applies to the environment (`ArmState::o_f_ext_hat_k`).
    pub f_ext_hat: [f64; 6],
}

/// A pen goal for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PenGoal {
    /// `T_bR_pen`: pen-tip pose in the base frame; z is the pen axis into the paper.
    pub pose: Isometry3<f64>,
    /// Desired twist `(v, w)` of the pen tip, m/s and rad/s, base frame.
    pub twist: Vec6,
    /// Desired acceleration `(a, dw)`, m/s^2 and rad/s^2, base frame.
    pub accel: Vec6,
    /// The pen should press on the paper.
    pub pen_down: bool,
    /// Desired normal force while pen down, N (>= 0).
    pub force_n: f64,
}

impl PenGoal {
    /// A goal at rest at `pose`.
    pub fn at_rest(pose: Isometry3<f64>, pen_down: bool, force_n: f64) -> Self {
        Self { pose, twist: Vec6::zeros(), accel: Vec6::zeros(), pen_down, force_n }
    }
}

/// Everything the drawing controller is tuned with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawingConfig {
    /// Relaxed pen tip beyond the flange along its z, m. Default 0.2.
    pub pen_length_m: f64,
    /// Impedance gains (tangential / pen-up stiffness, rotation, damping ratio, null space).
    pub impedance: ImpedanceGains,
    /// Normal stiffness while the pen is down, N/m. Default 100.
    pub k_normal_down: f64,
    /// Stiffness the pen tip meets along the normal when pressing (the pen spring), N/m, used only
    /// to size the normal damping. Default 2000.
    pub k_env_normal: f64,
    /// Force PI gains.
    pub force: ForceGains,
    /// Energy tank.
    pub tank: TankConfig,
    /// Contact shaping.
    pub contact: ContactShaping,
    /// Null-space posture, rad. Default the configured start `(0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4)`.
    pub q_null: [f64; DOF],
    /// Add the identified joint friction at the measured velocity. Default true.
    pub joint_friction_feedforward: bool,
    /// Estimated paper friction coefficient for the sliding feedforward; 0 disables. Default 0.2.
    pub paper_friction_mu: f64,
    /// Pen-down/up blend time, s. Default 0.05.
    pub pen_down_ramp_s: f64,
    /// Time over which the force branch and the low normal stiffness blend out when the pen
    /// lifts, s (default 0.01: a lift must leave the paper within 50 ms of being asked to).
    pub pen_up_ramp_s: f64,
    /// Control period, s. Default 0.001.
    pub dt: f64,
    /// Torque limits per joint, Nm. Default Panda (87/87/87/87/12/12/12).
    pub tau_max: [f64; DOF],
    /// Torque rate limit per tick, Nm. Default 1.
    pub rate_max_nm: f64,
}

impl Default for DrawingConfig {
    fn default() -> Self {
        Self {
            pen_length_m: 0.2,
            impedance: ImpedanceGains::default(),
            k_normal_down: 100.0,
            k_env_normal: 2000.0,
            force: ForceGains::default(),
            tank: TankConfig::default(),
            contact: ContactShaping::default(),
            q_null: robot_model::ik::PANDA_Q_READY,
            joint_friction_feedforward: true,
            paper_friction_mu: 0.2,
            pen_down_ramp_s: 0.05,
            pen_up_ramp_s: 0.01,
            dt: 1e-3,
            tau_max: TAU_MAX_NM,
            rate_max_nm: 1.0,
        }
    }
}

/// What one cycle produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawingOutput {
    /// The command to send, without gravity, Nm (saturated, rate-limited, finite).
    pub tau: [f64; DOF],
    /// What the limiter did.
    pub limits: LimitReport,
    /// The model could not be evaluated (mass matrix not positive definite or a non-finite
    /// state); the last good command went out.
    pub model_fault: bool,
    /// `T_bR_pen` now (relaxed tip), from the measured `q`.
    pub pose: Isometry3<f64>,
    /// Pen-tip twist `J dq`, base frame.
    pub twist: Vec6,
    /// Estimated pressing force along `-n`, N.
    pub force_n: f64,
    /// Force the force branch applied along `-n` (`s alpha rho F_f`), N.
    pub force_branch_n: f64,
    /// Tank energy after this cycle, J.
    pub tank_energy_j: f64,
    /// The tank gate used.
    pub alpha: f64,
    /// The contact shaping used.
    pub rho: f64,
    /// The pen-down blend `s`.
    pub pen_down_blend: f64,
}

/// The controller: model, workspace and the laws' state, sized once in [`DrawingController::new`].
#[derive(Debug, Clone)]
pub struct DrawingController {
    model: Model,
    data: Data,
    flange: FrameId,
    config: DrawingConfig,
    impedance: CartesianImpedance,
    force: ForcePi,
    tank: EnergyTank,
    limiter: TorqueLimiter,
    friction: Friction,
    blend: f64,
    q_null: Vec7,
}

/// Why a controller could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DrawingError {
    /// The model does not have 7 joints.
    WrongDof,
}

impl DrawingController {
    /// A controller for `model` (7 joints) with the pen on `flange`. Allocates its workspace.
    pub fn new(model: Model, flange: FrameId, config: DrawingConfig) -> Result<Self, DrawingError> {
        if model.nv != DOF {
            return Err(DrawingError::WrongDof);
        }
        let data = Data::new(&model);
        Ok(Self {
            model,
            data,
            flange,
            impedance: CartesianImpedance::new(config.impedance),
            force: ForcePi::new(config.force),
            tank: EnergyTank::new(config.tank),
            limiter: TorqueLimiter::new(config.tau_max, config.rate_max_nm),
            friction: if config.joint_friction_feedforward { Friction::panda() } else { Friction::none(DOF) },
            blend: 0.0,
            q_null: Vec7::from(config.q_null),
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DrawingConfig {
        &self.config
    }

    /// The energy tank.
    pub fn tank(&self) -> &EnergyTank {
        &self.tank
    }

    /// The force PI.
    pub fn force_pi(&self) -> &ForcePi {
        &self.force
    }

    /// A new session: the rate limit starts from `tau_c` (Nm, the robot's applied command), the
    /// tank is refilled, the integrator emptied, the pen up.
    pub fn reset(&mut self, tau_c: &[f64; DOF]) {
        self.limiter.reset(&Vec7::from(*tau_c));
        self.tank.reset();
        self.force.reset();
        self.blend = 0.0;
    }

    /// `T_bR_pen` at `q` (the relaxed tip), and the pen-tip Jacobian into `j`.
    fn kinematics(&mut self, q: &[f64; DOF], j: &mut Jac) -> Isometry3<f64> {
        let jf = jacobian(&self.model, &mut self.data, q, self.flange);
        j.copy_from(&jf.fixed_view::<6, DOF>(0, 0));
        let o = self.data.o_m_i[self.flange];
        let r = o.rotation * Vector3::new(0.0, 0.0, self.config.pen_length_m);
        for k in 0..DOF {
            let w = Vector3::new(j[(3, k)], j[(4, k)], j[(5, k)]);
            let dv = w.cross(&r);
            for a in 0..3 {
                j[(a, k)] += dv[a];
            }
        }
        let p = o.translation + r;
        crate::calibration::isometry(&o.rotation, &p)
    }

    /// `T_bR_pen` at `q` (the relaxed tip) and the pen-tip Jacobian (base frame, rows v then w).
    pub fn pen_kinematics(&mut self, q: &[f64; DOF]) -> (Isometry3<f64>, Jac) {
        let mut j = Jac::zeros();
        let pose = self.kinematics(q, &mut j);
        (pose, j)
    }

    /// `T_bR_pen` at `q` (relaxed tip).
    pub fn pen_pose(&mut self, q: &[f64; DOF]) -> Isometry3<f64> {
        let mut j = Jac::zeros();
        self.kinematics(q, &mut j)
    }

    /// One cycle: the command for `arm`'s state, towards `goal`, with the paper normal `n_br_paper`
    /// (unit, base frame, out of the paper). Allocates nothing.
    pub fn torque(&mut self, arm: &ArmMeasurement, goal: &PenGoal, n_br_paper: &Vector3<f64>) -> DrawingOutput {
        let dt = self.config.dt;
        let q = Vec7::from(arm.q);
        let dq = Vec7::from(arm.dq);
        let mut j = Jac::zeros();
        let finite_in = q.iter().chain(dq.iter()).all(|v| v.is_finite());
        let pose = if finite_in { self.kinematics(&arm.q, &mut j) } else { Isometry3::identity() };
        let inertia = if finite_in {
            let m_dyn = crba(&self.model, &mut self.data, &arm.q);
            let m = Mat7::from_fn(|r, c| m_dyn[(r, c)]);
            task_inertia(&j, &m)
        } else {
            None
        };
        let Some((lambda, m_inv)) = inertia else {
            let (tau, limits) = self.limiter.apply(&Vec7::repeat(f64::NAN));
            return DrawingOutput {
                tau: tau.into(),
                limits,
                model_fault: true,
                pose,
                twist: Vec6::zeros(),
                force_n: 0.0,
                force_branch_n: 0.0,
                tank_energy_j: self.tank.energy_j(),
                alpha: self.tank.alpha(),
                rho: 0.0,
                pen_down_blend: self.blend,
            };
        };
        let c_dq = {
            let c = coriolis(&self.model, &mut self.data, &arm.q, &arm.dq);
            Vec7::from_fn(|i, _| c[i])
        };
        let n = {
            let nn = n_br_paper.norm();
            if nn.is_finite() && nn > 1e-9 { n_br_paper / nn } else { Vector3::z() }
        };
        let d_f = -n;

        // Pen-down blend.
        let target = if goal.pen_down { 1.0 } else { 0.0 };
        let ramp = |t: f64| if t > 0.0 { dt / t } else { 1.0 };
        let (up, down) = (ramp(self.config.pen_down_ramp_s), ramp(self.config.pen_up_ramp_s));
        self.blend += (target - self.blend).clamp(-down, up);
        let s = self.blend;

        // Impedance.
        let xdot = j * dq;
        let r_d: Matrix3<f64> = goal.pose.rotation.to_rotation_matrix().into_inner();
        let r: Matrix3<f64> = pose.rotation.to_rotation_matrix().into_inner();
        let p = pose.translation.vector;
        let p_d = goal.pose.translation.vector;
        let e = pose_error(&p_d, &r_d, &p, &r);
        let e_dot = goal.twist - xdot;
        let k_t = self.config.impedance.k_trans;
        let k_n = k_t + s * (self.config.k_normal_down - k_t);
        let imp = self.impedance.wrench(&e, &e_dot, &goal.accel, &n, k_n, s * self.config.k_env_normal, &lambda);

        // Force branch.
        let f_ext = Vector3::new(arm.f_ext_hat[0], arm.f_ext_hat[1], arm.f_ext_hat[2]);
        let force_meas = if f_ext.iter().all(|v| v.is_finite()) { f_ext.dot(&d_f) } else { f64::NAN };
        let rho = self.config.contact.rho((p - p_d).dot(&d_f));
        let alpha = self.tank.alpha();
        let v = Vector3::new(xdot[0], xdot[1], xdot[2]);
        let (f_branch, p_f) = if s > 0.0 {
            // Integrate only in contact: before the tip touches, the error is the whole desired
            // force, and a wound-up integrator overshoots on touchdown.
            let in_contact = (force_meas / CONTACT_FORCE_N).clamp(0.0, 1.0);
            let f_f = self.force.update(goal.force_n, force_meas, dt, s * alpha * rho * in_contact);
            let shaped = s * rho * f_f;
            (alpha * shaped, v.dot(&d_f) * shaped)
        } else {
            self.force.reset();
            (0.0, 0.0)
        };
        let p_d_power = e_dot.dot(&(imp.damping * e_dot));
        self.tank.update(p_d_power, p_f, dt);

        // Paper friction feedforward along the goal's tangential velocity.
        let mut f_mu = Vector3::zeros();
        if self.config.paper_friction_mu > 0.0 && s > 0.0 && force_meas.is_finite() {
            let v_d = Vector3::new(goal.twist[0], goal.twist[1], goal.twist[2]);
            let v_t = v_d - n * v_d.dot(&n);
            let eps = 0.005;
            f_mu = v_t
                * (s * rho * self.config.paper_friction_mu * force_meas.max(0.0)
                    / (v_t.norm_squared() + eps * eps).sqrt());
        }

        let f_lin = d_f * f_branch + f_mu;
        let wrench = imp.wrench + Vec6::new(f_lin.x, f_lin.y, f_lin.z, 0.0, 0.0, 0.0);
        let tau_null = self.impedance.null_space(&j, &lambda, &m_inv, &self.q_null, &q, &dq);
        let tau_fric = Vec7::from_fn(|i, _| self.friction.torque(i, dq[i]));
        let tau = j.transpose() * wrench + tau_null + c_dq + tau_fric;
        let (tau, limits) = self.limiter.apply(&tau);
        DrawingOutput {
            tau: tau.into(),
            limits,
            model_fault: false,
            pose,
            twist: xdot,
            force_n: force_meas,
            force_branch_n: f_branch,
            tank_energy_j: self.tank.energy_j(),
            alpha,
            rho,
            pen_down_blend: s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn controller() -> DrawingController {
        let model = Model::panda().unwrap();
        let f = model.frame_id("panda_link8").unwrap();
        DrawingController::new(model, f, DrawingConfig::default()).unwrap()
    }

    #[test]
    fn at_the_goal_at_rest_it_commands_nothing() {
        let mut c = controller();
        let arm = ArmMeasurement { q: c.config().q_null, ..Default::default() };
        let pose = c.pen_pose(&arm.q);
        for _ in 0..10 {
            let out = c.torque(&arm, &PenGoal::at_rest(pose, false, 0.0), &Vector3::z());
            assert!(Vec7::from(out.tau).norm() < 1e-9, "{:?}", out.tau);
        }
    }

    #[test]
    fn the_tip_jacobian_matches_finite_differences_of_the_tip() {
        let mut c = controller();
        let q = [0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.7];
        let mut j = Jac::zeros();
        c.kinematics(&q, &mut j);
        let h = 1e-7;
        for k in 0..DOF {
            let (mut qp, mut qm) = (q, q);
            qp[k] += h;
            qm[k] -= h;
            let dp = (c.pen_pose(&qp).translation.vector - c.pen_pose(&qm).translation.vector) / (2.0 * h);
            for a in 0..3 {
                assert!((dp[a] - j[(a, k)]).abs() < 1e-6, "J[{a},{k}]");
            }
        }
    }

    #[test]
    fn a_pose_error_pulls_towards_the_goal_and_pen_down_softens_the_normal() {
        let mut c = controller();
        let arm = ArmMeasurement { q: c.config().q_null, ..Default::default() };
        let pose = c.pen_pose(&arm.q);
        let mut goal = pose;
        goal.translation.vector.z -= 0.01;
        // Pen up: the tip is pulled down with ~k_trans * 1 cm = 20 N (after the rate limit ramps).
        let mut out = c.torque(&arm, &PenGoal::at_rest(goal, false, 0.0), &Vector3::z());
        for _ in 0..200 {
            out = c.torque(&arm, &PenGoal::at_rest(goal, false, 0.0), &Vector3::z());
        }
        let mut j = Jac::zeros();
        c.kinematics(&arm.q, &mut j);
        let tau_up = Vec7::from(out.tau);
        // Pen down with no contact (F_ext = 0): normal stiffness 100 N/m plus the force branch.
        for _ in 0..200 {
            out = c.torque(&arm, &PenGoal::at_rest(goal, true, 3.0), &Vector3::z());
        }
        assert_eq!(out.pen_down_blend, 1.0);
        assert!(out.force_branch_n > 3.0 && out.rho == 1.0);
        let tau_down = Vec7::from(out.tau);
        assert!(tau_down.norm() < tau_up.norm());
        assert!(tau_up.iter().all(|t| t.is_finite()) && tau_down.iter().all(|t| t.is_finite()));
    }

    #[test]
    fn a_non_finite_state_sends_the_last_good_command() {
        let mut c = controller();
        let mut arm = ArmMeasurement { q: c.config().q_null, ..Default::default() };
        let mut goal = c.pen_pose(&arm.q);
        goal.translation.vector.x += 0.01;
        let good = c.torque(&arm, &PenGoal::at_rest(goal, false, 0.0), &Vector3::z());
        arm.dq[2] = f64::NAN;
        let bad = c.torque(&arm, &PenGoal::at_rest(goal, false, 0.0), &Vector3::z());
        assert!(bad.model_fault && bad.limits.non_finite);
        assert_eq!(bad.tau, good.tau);
    }
}
