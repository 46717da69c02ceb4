//! Input shaping of the drawing arm's pen goal: an online, jerk-limited trajectory generator
//! (Ruckig's tracking interface, `rsruckig`) between the operator's targets and the impedance law,
//! so that no input, at any speed, asks the arm for more than its limits allow.
//!
//! Six coordinates are shaped, each by its own time-optimal third-order profile towards the moving
//! target (position, velocity) every tick (Berscheid and Kroeger, "Jerk-limited Real-time
//! Trajectory Generation with Arbitrary Target States", RSS 2021):
//! - the pen tip's position in the paper frame: `x`, `y` along the sheet, `z` along its normal;
//! - the pen's orientation as the rotation vector `theta` of `R * R_ref^-1` (base frame), with
//!   `R_ref` the pen perpendicular to the paper. The pen leans at most a few tens of degrees from
//!   it, far from the chart's singularity at pi.
//!
//! Bounds (every one holds for the shaped goal at every tick, tested):
//! - tangential: each paper axis within `v_t / sqrt 2`, `a_t / sqrt 2`, `j_t / sqrt 2`, so the
//!   speed along the sheet is at most `v_t` (and so on);
//! - normal: `v_n`, `a_n`, `j_n`;
//! - rotation: each component of `theta_dot` within `w / sqrt 3` (likewise `dw`, `ddw`);
//! - joints: every tick the velocity and acceleration bounds are scaled by factors `s <= 1` chosen
//!   from the pen Jacobian's pseudo-inverse `J^+` at the measured `q` (`P`: `J^+` with its linear
//!   columns turned into the paper frame), so that the joint velocity the goal asks for,
//!   `|J^+ xdot|_i <= sum_k |P_ik| v_k` over the box of per-coordinate bounds `v_k`, stays within
//!   `joint_velocity_fraction * dq_max_i` on every joint, and the joint acceleration
//!   (`J^+ xddot`, without the small `Jdot qdot` term) within `joint_acceleration_fraction *
//!   ddq_max_i`; the translation gets `TRANSLATION_SHARE` of each joint's budget, the rotation the
//!   rest, each scaled by its own factor. A shrinking bound makes Ruckig brake within the
//!   acceleration and jerk bounds.
//!
//! A target faster than the bounds allow is followed at the bounds: the goal lags and cuts or
//! overshoots corners; the lag is reported ([`ShapedGoal::lag_m`]) and measured by the run's
//! metrics. [`PenShaper::step`] allocates nothing (`tests/no_alloc.rs`).

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3};
use rsruckig::prelude::{
    IgnoreErrorHandler, InputParameter, OutputParameter, RuckigResult, Synchronization, TargetState, Trackig,
};

use crate::drawing::PenGoal;
use crate::retiming::PlanBounds;
use crate::{DOF, Jac, Vec6};

/// Share of each joint's velocity and acceleration budget given to the pen's translation; the rest
/// is for its rotation.
pub const TRANSLATION_SHARE: f64 = 0.9;

/// Panda joint acceleration limits, rad/s^2 (REFERENCE.md section 2; a URDF has none).
pub const PANDA_DDQ_MAX: [f64; DOF] = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0];

/// Panda joint jerk limits, rad/s^3 (REFERENCE.md section 2).
pub const PANDA_DDDQ_MAX: [f64; DOF] = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0];

/// Bounds of the shaped pen goal. Speeds are norms over the coordinates they name (see the
/// module doc for how they split over the axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapingLimits {
    /// Speed along the sheet, m/s. Default 1.0 (the Panda allows 1.7 in all).
    pub v_tangential_m_s: f64,
    /// Acceleration along the sheet, m/s^2. Default 8 (the Panda allows 13).
    pub a_tangential_m_s2: f64,
    /// Jerk along the sheet, m/s^3. Default 300 (the Panda allows 6500).
    pub j_tangential_m_s3: f64,
    /// Speed along the paper normal, m/s. Default 0.25.
    pub v_normal_m_s: f64,
    /// Acceleration along the paper normal, m/s^2. Default 3.
    pub a_normal_m_s2: f64,
    /// Jerk along the paper normal, m/s^3. Default 300.
    pub j_normal_m_s3: f64,
    /// Angular speed, rad/s. Default 1.5 (the Panda allows 2.5).
    pub w_rad_s: f64,
    /// Angular acceleration, rad/s^2. Default 15 (the Panda allows 25).
    pub dw_rad_s2: f64,
    /// Angular jerk, rad/s^3. Default 500.
    pub ddw_rad_s3: f64,
    /// Share of each joint's velocity limit the goal may ask for, 0..1. Default 0.8 (the rest is
    /// for tracking errors and the null-space motion; the robot's velocity reflex is at 1).
    pub joint_velocity_fraction: f64,
    /// Share of each joint's acceleration limit the goal may ask for, 0..1. Default 1.
    pub joint_acceleration_fraction: f64,
}

impl Default for ShapingLimits {
    fn default() -> Self {
        Self {
            v_tangential_m_s: 1.0,
            a_tangential_m_s2: 8.0,
            j_tangential_m_s3: 300.0,
            v_normal_m_s: 0.25,
            a_normal_m_s2: 3.0,
            j_normal_m_s3: 300.0,
            w_rad_s: 1.5,
            dw_rad_s2: 15.0,
            ddw_rad_s3: 500.0,
            joint_velocity_fraction: 0.8,
            joint_acceleration_fraction: 1.0,
        }
    }
}

impl ShapingLimits {
    /// Per-coordinate bounds `(v, a, j)` of (paper x, y, z, theta x, y, z), before joint scaling.
    fn per_axis(&self) -> ([f64; 6], [f64; 6], [f64; 6]) {
        let (s2, s3) = (std::f64::consts::SQRT_2, 3f64.sqrt());
        let t = |v: f64| v / s2;
        let r = |v: f64| v / s3;
        (
            [
                t(self.v_tangential_m_s),
                t(self.v_tangential_m_s),
                self.v_normal_m_s,
                r(self.w_rad_s),
                r(self.w_rad_s),
                r(self.w_rad_s),
            ],
            [
                t(self.a_tangential_m_s2),
                t(self.a_tangential_m_s2),
                self.a_normal_m_s2,
                r(self.dw_rad_s2),
                r(self.dw_rad_s2),
                r(self.dw_rad_s2),
            ],
            [
                t(self.j_tangential_m_s3),
                t(self.j_tangential_m_s3),
                self.j_normal_m_s3,
                r(self.ddw_rad_s3),
                r(self.ddw_rad_s3),
                r(self.ddw_rad_s3),
            ],
        )
    }
}

/// One tick of the shaper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapedGoal {
    /// The shaped goal (pose, twist and acceleration; `pen_down` and `force_n` as given).
    pub goal: PenGoal,
    /// Distance from the shaped goal's tip to the target's, m.
    pub lag_m: f64,
    /// Height of the shaped tip above the paper, m.
    pub height_m: f64,
}

/// The shaper: Ruckig's tracker over the six coordinates, with its buffers sized once.
pub struct PenShaper {
    limits: ShapingLimits,
    otg: Trackig<6, IgnoreErrorHandler>,
    input: InputParameter<6>,
    output: OutputParameter<6>,
    target: TargetState<6>,
    t_br_paper: Isometry3<f64>,
    r_ref: UnitQuaternion<f64>,
    dq_max: [f64; DOF],
    ddq_max: [f64; DOF],
    base: ([f64; 6], [f64; 6], [f64; 6]),
    failures: u64,
    /// The error tracker: shaped minus target, driven to zero within what the target leaves of
    /// the bounds (see [`PenShaper::step`]).
    err_otg: Trackig<6, IgnoreErrorHandler>,
    err_input: InputParameter<6>,
    err_output: OutputParameter<6>,
    zero: TargetState<6>,
    /// The last target's coordinates (position, velocity, acceleration), once there is one.
    last_target: Option<([f64; 6], [f64; 6], [f64; 6])>,
    /// Ticks in which some coordinate pursued the target (it was outside the bounds).
    pursuit_ticks: u64,
}

impl core::fmt::Debug for PenShaper {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PenShaper").field("limits", &self.limits).field("failures", &self.failures).finish()
    }
}

/// `J_l(theta)`: maps `theta_dot` to the angular velocity, `w = J_l(theta) theta_dot`.
fn left_jacobian(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t = theta.norm();
    let k = theta.cross_matrix();
    if t < 1e-6 {
        return Matrix3::identity() + k * 0.5;
    }
    Matrix3::identity() + k * ((1.0 - t.cos()) / (t * t)) + k * k * ((t - t.sin()) / (t * t * t))
}

impl PenShaper {
    /// A shaper for control period `dt` s with `limits`, for an arm with joint velocity limits
    /// `dq_max` (rad/s) and acceleration limits `ddq_max` (rad/s^2). Allocates its buffers.
    pub fn new(limits: ShapingLimits, dt: f64, dq_max: [f64; DOF], ddq_max: [f64; DOF]) -> Self {
        let mut input = InputParameter::new(None);
        input.synchronization = Synchronization::None;
        let base = limits.per_axis();
        for k in 0..6 {
            (input.max_velocity[k], input.max_acceleration[k], input.max_jerk[k]) = (base.0[k], base.1[k], base.2[k]);
        }
        Self {
            base,
            limits,
            otg: Trackig::new(None, dt),
            input,
            output: OutputParameter::new(None),
            target: TargetState::new(None),
            t_br_paper: Isometry3::identity(),
            r_ref: UnitQuaternion::identity(),
            dq_max,
            ddq_max,
            failures: 0,
            err_otg: Trackig::new(None, dt),
            err_input: {
                let mut e = InputParameter::new(None);
                e.synchronization = Synchronization::None;
                e
            },
            err_output: OutputParameter::new(None),
            zero: TargetState::new(None),
            last_target: None,
            pursuit_ticks: 0,
        }
    }

    /// The bounds.
    pub fn limits(&self) -> &ShapingLimits {
        &self.limits
    }

    /// The bounds applied at the last step, per paper axis, for the retimer's plan.
    pub fn plan_bounds(&self) -> PlanBounds {
        let i = &self.input;
        PlanBounds { v: i.max_velocity[0], a: i.max_acceleration[0], j: i.max_jerk[0] }
    }

    /// Ticks in which a coordinate's target was outside the bounds and was pursued (see
    /// [`PenShaper::step`]).
    pub fn pursuit_ticks(&self) -> u64 {
        self.pursuit_ticks
    }

    /// Cycles in which Ruckig found no profile within the bounds from the state (it then tries
    /// with bounds widened to the state's own, and failing that brakes at the acceleration bound).
    pub fn failures(&self) -> u64 {
        self.failures
    }

    /// Coordinates of `pose` (and of `twist`, `accel` when given): paper-frame tip, rotation vector.
    fn coordinates(&self, pose: &Isometry3<f64>, twist: &Vec6, accel: &Vec6) -> ([f64; 6], [f64; 6], [f64; 6]) {
        let p = self.t_br_paper.inverse_transform_point(&pose.translation.vector.into()).coords;
        let theta = (pose.rotation * self.r_ref.inverse()).scaled_axis();
        let r_t = self.t_br_paper.rotation.inverse();
        let v = r_t * Vector3::new(twist[0], twist[1], twist[2]);
        let a = r_t * Vector3::new(accel[0], accel[1], accel[2]);
        let jl_inv = left_jacobian(&theta).try_inverse().unwrap_or_else(Matrix3::identity);
        let th_dot = jl_inv * Vector3::new(twist[3], twist[4], twist[5]);
        let th_ddot = jl_inv * Vector3::new(accel[3], accel[4], accel[5]);
        (
            [p.x, p.y, p.z, theta.x, theta.y, theta.z],
            [v.x, v.y, v.z, th_dot.x, th_dot.y, th_dot.z],
            [a.x, a.y, a.z, th_ddot.x, th_ddot.y, th_ddot.z],
        )
    }

    /// Starts at `pose` moving with `twist` (zero acceleration) on the paper `t_br_paper`, with
    /// `r_ref` the pen perpendicular to it (the chart's origin for orientations).
    pub fn reset(
        &mut self,
        t_br_paper: &Isometry3<f64>,
        r_ref: &UnitQuaternion<f64>,
        pose: &Isometry3<f64>,
        twist: &Vec6,
    ) {
        self.t_br_paper = *t_br_paper;
        self.r_ref = *r_ref;
        let (x, v, _) = self.coordinates(pose, twist, &Vec6::zeros());
        for k in 0..6 {
            self.input.current_position[k] = x[k];
            self.input.current_velocity[k] = v[k];
            self.input.current_acceleration[k] = 0.0;
        }
        self.otg.reset();
        self.err_otg.reset();
        self.last_target = None;
    }

    /// The joint-limit factors at the pen Jacobian `j` (base frame, at the tip): `[velocity,
    /// acceleration]` for the translation (`[0]`) and the rotation (`[1]`). Each joint's share of
    /// its limits is split: `TRANSLATION_SHARE` of it for the translation, the rest for the
    /// rotation, so that the pen's slow tilting never throttles the drawing.
    fn joint_scales(&self, j: &Jac) -> [[f64; 2]; 2] {
        // J^+ = J^T (J J^T)^-1, then the map from the shaped coordinates' rates to joint rates.
        let jjt: Matrix6<f64> = j * j.transpose();
        let Some(inv) = jjt.try_inverse() else { return [[0.0; 2]; 2] };
        let mut pinv = j.transpose() * inv;
        let r = self.t_br_paper.rotation.to_rotation_matrix().into_inner();
        let lin = pinv.fixed_view::<DOF, 3>(0, 0) * r;
        pinv.fixed_view_mut::<DOF, 3>(0, 0).copy_from(&lin);
        let (v, a, _) = &self.base;
        let l = &self.limits;
        let mut s = [[1.0f64; 2]; 2];
        for i in 0..DOF {
            // Translation: the largest |dq_i| over the box of paper-axis rates, |P_ix| v_x + |P_iy| v_y
            // + |P_iz| v_z; rotation: likewise over its three coordinates.
            let p_xy = pinv[(i, 0)].abs() + pinv[(i, 1)].abs();
            let p_n = pinv[(i, 2)].abs();
            let need_t = [p_xy * v[0] + p_n * v[2], p_xy * a[0] + p_n * a[2]];
            let need_r = [
                (3..6).map(|k| pinv[(i, k)].abs() * v[k]).sum::<f64>(),
                (3..6).map(|k| pinv[(i, k)].abs() * a[k]).sum(),
            ];
            let budget = [l.joint_velocity_fraction * self.dq_max[i], l.joint_acceleration_fraction * self.ddq_max[i]];
            for d in 0..2 {
                if need_t[d] > 0.0 {
                    s[0][d] = s[0][d].min(TRANSLATION_SHARE * budget[d] / need_t[d]);
                }
                if need_r[d] > 0.0 {
                    s[1][d] = s[1][d].min((1.0 - TRANSLATION_SHARE) * budget[d] / need_r[d]);
                }
            }
        }
        s.map(|p| p.map(|x| x.clamp(0.0, 1.0)))
    }

    /// One tick towards `target` (its pose, twist and acceleration), with the pen
    /// Jacobian `j_pen` at the measured joint positions. Allocates nothing.
    pub fn step(&mut self, target: &PenGoal, j_pen: &Jac) -> ShapedGoal {
        let scales = self.joint_scales(j_pen);
        let (v, a, jk) = self.base;
        for k in 0..6 {
            let [s_v, s_a] = scales[k / 3];
            // A zero bound would stall Ruckig; a tiny one brakes to rest.
            self.input.max_velocity[k] = (v[k] * s_v).max(1e-6);
            self.input.max_acceleration[k] = (a[k] * s_a).max(1e-4);
            self.input.max_jerk[k] = jk[k];
        }
        let (x, xd, xdd) = self.coordinates(&target.pose, &target.twist, &target.accel);
        let dt = self.otg.delta_time;
        // Each coordinate whose target is within the bounds (speed, acceleration, and jerk from
        // the last target) follows it exactly but for an error `e = shaped - target` that a
        // second Ruckig drives to zero within what the target leaves of each bound, so that
        // `|shaped| <= |target| + |e| <= bound` (superposition). A coordinate whose target is not
        // within them pursues it with the whole bounds (Ruckig towards the target's state; it
        // lags). A target that moves within the bounds is thus followed without lag.
        let mut within = [false; 6];
        if let Some((px, pv, pa)) = self.last_target {
            let s = &self.input;
            for k in 0..6 {
                let jerk = (xdd[k] - pa[k]).abs() / dt;
                let left =
                    [s.max_velocity[k] - xd[k].abs(), s.max_acceleration[k] - xdd[k].abs(), s.max_jerk[k] - jerk];
                // ... and it moves as its own velocity and acceleration say (no jump).
                let moved = (x[k] - px[k] - 0.5 * (xd[k] + pv[k]) * dt).abs();
                let sped = (xd[k] - pv[k] - 0.5 * (xdd[k] + pa[k]) * dt).abs();
                within[k] = left[0] > 0.02 * s.max_velocity[k]
                    && left[1] > 0.02 * s.max_acceleration[k]
                    && left[2] > 0.02 * s.max_jerk[k]
                    && moved <= 1e-7 + 0.01 * s.max_velocity[k] * dt
                    && sped <= 0.2 * s.max_acceleration[k] * dt;
                let err =
                    [s.current_position[k] - px[k], s.current_velocity[k] - pv[k], s.current_acceleration[k] - pa[k]];
                let e = &mut self.err_input;
                if within[k] {
                    (e.current_position[k], e.current_velocity[k], e.current_acceleration[k]) =
                        (err[0], err[1], err[2]);
                    (e.max_velocity[k], e.max_acceleration[k], e.max_jerk[k]) = (left[0], left[1], left[2]);
                } else {
                    // Not this coordinate's tracker this tick: a trivial problem (and disabled).
                    (e.current_position[k], e.current_velocity[k], e.current_acceleration[k]) = (0.0, 0.0, 0.0);
                    (e.max_velocity[k], e.max_acceleration[k], e.max_jerk[k]) =
                        (s.max_velocity[k], s.max_acceleration[k], s.max_jerk[k]);
                }
            }
        }
        // Each tracker computes only the coordinates it serves this tick.
        for k in 0..6 {
            self.err_input.enabled[k] = within[k];
        }
        // Both trackers start each tick from the state given (no fallback onto an old plan: the
        // state is overwritten between ticks).
        self.err_otg.reset();
        let tracked = within.iter().any(|w| *w);
        // Following exactly (no error on any tracked coordinate): nothing to plan.
        let e = &self.err_input;
        let exact = (0..6).all(|k| {
            !within[k]
                || (e.current_position[k] == 0.0 && e.current_velocity[k] == 0.0 && e.current_acceleration[k] == 0.0)
        });
        if exact {
            for k in 0..6 {
                self.err_output.new_position[k] = 0.0;
                self.err_output.new_velocity[k] = 0.0;
                self.err_output.new_acceleration[k] = 0.0;
            }
        }
        let error_ok = tracked
            && (exact
                || matches!(
                    self.err_otg.update(&self.zero, &self.err_input, &mut self.err_output),
                    Ok(RuckigResult::Working | RuckigResult::Finished)
                ));
        if tracked && !error_ok {
            self.failures += 1;
        }
        if !error_ok {
            within = [false; 6];
        }
        let pursue = within.iter().any(|w| !*w);
        let mut ok = true;
        if pursue {
            self.pursuit_ticks += 1;
            for k in 0..6 {
                self.input.enabled[k] = !within[k];
            }
            // A target state strictly inside the bounds: Ruckig finds no profile to some states
            // on them (the velocity bound with an acceleration away from it).
            for k in 0..6 {
                let (v, a) = (0.95 * self.input.max_velocity[k], 0.95 * self.input.max_acceleration[k]);
                self.target.position[k] = x[k];
                self.target.velocity[k] = xd[k].clamp(-v, v);
                self.target.acceleration[k] = xdd[k].clamp(-a, a);
            }
            self.otg.reset();
            ok = matches!(
                self.otg.update(&self.target, &self.input, &mut self.output),
                Ok(RuckigResult::Working | RuckigResult::Finished)
            );
            if !ok {
                // A state outside the bounds (they shrink with the posture): brake from it with
                // bounds widened to the state's own speed and acceleration, once.
                self.failures += 1;
                for k in 0..6 {
                    let i = &mut self.input;
                    i.max_velocity[k] = i.max_velocity[k].max(1.05 * i.current_velocity[k].abs());
                    i.max_acceleration[k] = i.max_acceleration[k].max(1.05 * i.current_acceleration[k].abs());
                }
                self.otg.reset();
                ok = matches!(
                    self.otg.update(&self.target, &self.input, &mut self.output),
                    Ok(RuckigResult::Working | RuckigResult::Finished)
                );
            }
        }
        let (p, pv, pa) = (&self.output.new_position, &self.output.new_velocity, &self.output.new_acceleration);
        let (ep, ev, ea) =
            (&self.err_output.new_position, &self.err_output.new_velocity, &self.err_output.new_acceleration);
        let mut next = ([0.0; 6], [0.0; 6], [0.0; 6]);
        for k in 0..6 {
            if within[k] {
                next.0[k] = x[k] + ep[k];
                next.1[k] = xd[k] + ev[k];
                next.2[k] = xdd[k] + ea[k];
            } else if ok {
                (next.0[k], next.1[k], next.2[k]) = (p[k], pv[k], pa[k]);
            } else {
                // Nothing usable: brake to rest at the acceleration bound (no jump in velocity).
                let (v, a) = (self.input.current_velocity[k], self.input.max_acceleration[k]);
                let v_next = v - v.signum() * v.abs().min(a * dt);
                next.0[k] = self.input.current_position[k] + 0.5 * (v + v_next) * dt;
                next.1[k] = v_next;
                next.2[k] = (v_next - v) / dt;
            }
        }
        let finite = (0..6).all(|k| next.0[k].is_finite() && next.1[k].is_finite() && next.2[k].is_finite());
        for k in 0..6 {
            if finite {
                self.input.current_position[k] = next.0[k];
                self.input.current_velocity[k] = next.1[k];
                self.input.current_acceleration[k] = next.2[k];
            } else {
                self.input.current_velocity[k] = 0.0;
                self.input.current_acceleration[k] = 0.0;
            }
        }
        self.last_target = Some((x, xd, xdd));
        let s = &self.input;
        let p_paper = Vector3::new(s.current_position[0], s.current_position[1], s.current_position[2]);
        let theta = Vector3::new(s.current_position[3], s.current_position[4], s.current_position[5]);
        let rot = self.t_br_paper.rotation;
        let v_br = rot * Vector3::new(s.current_velocity[0], s.current_velocity[1], s.current_velocity[2]);
        let a_br = rot * Vector3::new(s.current_acceleration[0], s.current_acceleration[1], s.current_acceleration[2]);
        let jl = left_jacobian(&theta);
        let w = jl * Vector3::new(s.current_velocity[3], s.current_velocity[4], s.current_velocity[5]);
        let dw = jl * Vector3::new(s.current_acceleration[3], s.current_acceleration[4], s.current_acceleration[5]);
        let p_br = self.t_br_paper.transform_point(&p_paper.into()).coords;
        let pose =
            Isometry3::from_parts(Translation3::from(p_br), UnitQuaternion::from_scaled_axis(theta) * self.r_ref);
        let goal = PenGoal {
            pose,
            twist: Vec6::new(v_br.x, v_br.y, v_br.z, w.x, w.y, w.z),
            accel: Vec6::new(a_br.x, a_br.y, a_br.z, dw.x, dw.y, dw.z),
            pen_down: target.pen_down,
            force_n: target.force_n,
        };
        ShapedGoal { lag_m: (target.pose.translation.vector - p_br).norm(), height_m: p_paper.z, goal }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robot_model::{Data, Model, jacobian};

    fn jac_at(q: &[f64; DOF]) -> Jac {
        let model = Model::panda().unwrap();
        let mut data = Data::new(&model);
        let f = model.frame_id("panda_link8").unwrap();
        let jf = jacobian(&model, &mut data, q, f);
        Jac::from_fn(|r, c| jf[(r, c)])
    }

    fn goal_at(x: f64, y: f64, z: f64) -> PenGoal {
        PenGoal::at_rest(Isometry3::translation(x, y, z), false, 0.0)
    }

    /// Steps a zig-zag target far faster than the bounds (1 m/s, reversals every 60 ms) and
    /// checks every bound on the shaped goal, by finite differences of what came out.
    #[test]
    fn a_target_far_too_fast_is_followed_within_every_bound() {
        let lim = ShapingLimits::default();
        let dt = 1e-3;
        let mut sh = PenShaper::new(lim, dt, [2.175; DOF], PANDA_DDQ_MAX);
        let j = jac_at(&robot_model::ik::PANDA_Q_READY);
        let start = goal_at(0.1, 0.1, 0.0);
        sh.reset(&Isometry3::identity(), &UnitQuaternion::identity(), &start.pose, &Vec6::zeros());
        let mut prev: Option<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> = None;
        let (mut v_t, mut a_t, mut j_t, mut v_n) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut rng = avatar_core::rng::SplitMix64(7);
        for k in 0..3000 {
            let t = k as f64 * dt;
            let phase = (t / 0.06).floor() as i64;
            let x = 0.1 + 0.06 * if phase % 2 == 0 { 1.0 } else { -1.0 };
            let y = 0.1 + 0.5 * t;
            let z = if phase % 3 == 0 { 0.015 } else { 0.0 };
            let mut g = goal_at(x, y, z);
            g.pose.rotation = UnitQuaternion::from_scaled_axis(Vector3::new(rng.uniform(0.0, 0.3), 0.0, 0.0));
            let out = sh.step(&g, &j);
            let p = out.goal.pose.translation.vector;
            let v = Vector3::new(out.goal.twist[0], out.goal.twist[1], out.goal.twist[2]);
            let a = Vector3::new(out.goal.accel[0], out.goal.accel[1], out.goal.accel[2]);
            if let Some((pp, pv, pa)) = prev {
                // The reported velocity and acceleration are those of the positions.
                assert!(((p - pp) / dt - (v + pv) / 2.0).norm() < 1e-3, "tick {k}");
                assert!(((v - pv) / dt - (a + pa) / 2.0).norm() < 0.05 * lim.a_tangential_m_s2, "tick {k}");
                j_t = j_t.max(((a - pa) / dt).xy().norm());
            }
            v_t = v_t.max(v.xy().norm());
            v_n = v_n.max(v.z.abs());
            a_t = a_t.max(a.xy().norm());
            prev = Some((p, v, a));
        }
        assert!(v_t <= lim.v_tangential_m_s * (1.0 + 1e-9), "speed {v_t}");
        assert!(v_n <= lim.v_normal_m_s * (1.0 + 1e-9), "normal speed {v_n}");
        assert!(a_t <= lim.a_tangential_m_s2 * (1.0 + 1e-6), "acceleration {a_t}");
        assert!(j_t <= lim.j_tangential_m_s3 * (1.0 + 1e-3), "jerk {j_t}");
        // And it did move at the bounds (the target is too fast).
        let [s_v, s_a] = sh.joint_scales(&j)[0];
        assert!(v_t > 0.5 * lim.v_tangential_m_s * s_v && a_t > 0.9 * lim.a_tangential_m_s2 * s_a);
        assert_eq!(sh.failures(), 0);
    }

    #[test]
    fn a_slow_target_is_tracked_without_lag() {
        let mut sh = PenShaper::new(ShapingLimits::default(), 1e-3, [2.175; DOF], PANDA_DDQ_MAX);
        let j = jac_at(&robot_model::ik::PANDA_Q_READY);
        let start = goal_at(0.0, 0.0, 0.0);
        sh.reset(&Isometry3::identity(), &UnitQuaternion::identity(), &start.pose, &Vec6::zeros());
        let mut lag = 0.0f64;
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            // 3 cm/s along x with its velocity.
            let mut g = goal_at(0.03 * t, 0.0, 0.0);
            g.twist[0] = 0.03;
            let out = sh.step(&g, &j);
            if k > 1000 {
                lag = lag.max(out.lag_m);
            }
        }
        // It converges onto the moving target (Ruckig re-plans every tick): within 0.02 mm after 1 s.
        assert!(lag < 2e-5, "lag {lag} m");
    }

    #[test]
    fn joint_limits_scale_the_bounds_down_near_a_singularity() {
        let sh = PenShaper::new(ShapingLimits::default(), 1e-3, [2.175; DOF], PANDA_DDQ_MAX);
        let [s_ready, _] = sh.joint_scales(&jac_at(&robot_model::ik::PANDA_Q_READY))[0];
        // Nearly stretched elbow: the tip cannot move outwards, joint speeds blow up.
        let [s_stretched, a_stretched] = sh.joint_scales(&jac_at(&[0.0, 0.5, 0.0, -0.08, 0.0, 1.0, 0.0]))[0];
        assert!(s_stretched < 0.5 * s_ready, "{s_stretched} vs {s_ready}");
        assert!(a_stretched < 1.0);
        // Every joint within its share: the bound on J^+ v holds for the scaled box.
        let j = jac_at(&[0.0, 0.5, 0.0, -0.08, 0.0, 1.0, 0.0]);
        let pinv = j.transpose() * (j * j.transpose()).try_inverse().unwrap();
        for i in 0..DOF {
            let (v, _, _) = sh.base;
            let need: f64 = (0..3).map(|k| pinv[(i, k)].abs() * v[k]).sum::<f64>() * s_stretched;
            assert!(need <= TRANSLATION_SHARE * 0.8 * 2.175 * (1.0 + 1e-9), "joint {i}: {need}");
        }
    }
}
