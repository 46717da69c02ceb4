//! The camera arm's joint-space law: per joint a spring, a damper that keeps the joint critically
//! damped (`CAMERA_DAMPING_RATIO`) at the inertia it feels in the present pose, and feedforward of
//! the reference's acceleration, of Coriolis and (in `torque_loop`) of friction:
//! `tau_j = k_j e_j + 2 zeta sqrt(k_j I_j(q)) e'_j + I_j(q) ddq_d,j + (C(q, dq) dq)_j`, with
//! `e = q_d - q`, `I_j = 1 / (M(q)^-1)_jj` (the inertia of joint `j` with the others free), and
//! without gravity (the robot adds it).
//!
//! Why not the libfranka example's fixed joint impedance (`k = [600, 600, 600, 600, 250, 150,
//! 50]`, `d = [50, 50, 50, 50, 30, 25, 15]`, REFERENCE.md section 5): those gains are tuned for a
//! real Panda, whose motors add reflected inertia to every joint. On the link inertias alone (this
//! URDF, what the simulator integrates) the wrist's effective inertias are 0.004-0.03 kg m^2 and
//! joint 3's varies from 0.04 to 0.7 across the poses the planner visits. A fixed damper is then
//! too strong for the light joints, with no margin for a command that arrives a tick late (the
//! camera arm went into a growing 37 Hz oscillation on the robot's 1 Nm-per-tick rate limit and the
//! velocity reflex stopped it, in realtime `--camera au` after 7 commands lost in a row), and one
//! weak enough for them leaves the heavy poses under-damped (softened fixed gains overshot a 5 cm
//! teleoperation step by 1 cm). Here each joint's own frequency `sqrt(k_j / I_j)` stays at or
//! below about 80 rad/s and its damping per tick `2 zeta sqrt(k_j / I_j) dt` at or below 0.2,
//! stable with commands several ticks late (`tests/camera_arm.rs` runs zero to four) and without
//! overshoot in any pose. Two alternatives failed in the simulator: the same error dynamics on
//! every joint (`k_j = I_j w^2`) left joint 3 too soft where it is light, and the other joints'
//! accelerations drove it past its velocity limit; full computed torque (`M (ddq_d + ...)`) asked
//! for decoupling torques that the robot's per-joint rate limit cut short, and the wrist then
//! oscillated. On a real Panda the motors' inertia, which the URDF does not hold, makes the
//! response slower, never less stable; the camera's own mass belongs in the model there.

use nalgebra::SMatrix;
use robot_model::{Data, Model, coriolis, crba};

use crate::{DOF, Vec7};

/// The effective inertias are recomputed every this many calls (10 ms at 1 kHz: the camera arm
/// moves at most 13 mrad meanwhile, and its inertias change by a per cent or two), which keeps
/// the mass matrix and its inverse out of most cycles.
pub const INERTIA_EVERY_CALLS: u64 = 10;

/// Stiffness per joint, Nm/rad: each at most `I_min w^2` with `I_min` the least effective inertia
/// of the joint over the poses the planner visits (0.125, 0.44, 0.042, 0.106, 0.015, 0.018,
/// 0.004 kg m^2) and `w` = 80 rad/s, so that no joint's own frequency is beyond what commands a
/// few ticks late can follow.
pub const CAMERA_STIFFNESS: [f64; DOF] = [600.0, 600.0, 250.0, 600.0, 90.0, 100.0, 25.0];

/// Damping ratio of each joint at its present inertia.
pub const CAMERA_DAMPING_RATIO: f64 = 1.2;

/// The camera arm's joint law (see the module doc).
#[derive(Debug, Clone)]
pub struct JointInverseDynamics {
    model: Model,
    data: Data,
    inertia: Vec7,
    calls: u64,
}

impl JointInverseDynamics {
    /// The law for `model`. Allocates its scratch.
    pub fn new(model: Model) -> Self {
        let data = Data::new(&model);
        Self { model, data, inertia: Vec7::zeros(), calls: 0 }
    }

    /// Each joint's effective inertia at `q`, kg m^2: `1 / (M^-1)_jj`. Allocates nothing.
    pub fn effective_inertia(&mut self, q: &Vec7) -> Vec7 {
        let m = crba(&self.model, &mut self.data, q.as_slice());
        let m7 = SMatrix::<f64, DOF, DOF>::from_fn(|i, j| m[(i, j)]);
        match m7.cholesky() {
            Some(c) => {
                let inv = c.inverse();
                Vec7::from_fn(|j, _| 1.0 / inv[(j, j)])
            }
            // M is positive definite for any pose of a real arm; should the model make it
            // singular, the diagonal is the safe side's guess.
            None => Vec7::from_fn(|j, _| m7[(j, j)]),
        }
    }

    /// The torque, Nm, for the reference `q_d` rad, `dq_d` rad/s, `ddq_d` rad/s^2 at measured `q`,
    /// `dq`. Allocates nothing.
    pub fn torque(&mut self, q_d: &Vec7, dq_d: &Vec7, ddq_d: &Vec7, q: &Vec7, dq: &Vec7) -> Vec7 {
        if self.calls.is_multiple_of(INERTIA_EVERY_CALLS) {
            self.inertia = self.effective_inertia(q);
        }
        self.calls += 1;
        let inertia = self.inertia;
        let c = coriolis(&self.model, &mut self.data, q.as_slice(), dq.as_slice());
        Vec7::from_fn(|i, _| {
            let k = CAMERA_STIFFNESS[i];
            let d = 2.0 * CAMERA_DAMPING_RATIO * (k * inertia[i]).sqrt();
            k * (q_d[i] - q[i]) + d * (dq_d[i] - dq[i]) + inertia[i] * ddq_d[i] + c[i]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robot_model::rnea;

    fn law() -> JointInverseDynamics {
        JointInverseDynamics::new(Model::panda().unwrap())
    }

    #[test]
    fn at_rest_on_the_reference_it_asks_nothing_and_in_motion_it_cancels_coriolis() {
        let mut l = law();
        let q = Vec7::from([0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.7]);
        let zero = Vec7::zeros();
        assert!(l.torque(&q, &zero, &zero, &q, &zero).amax() < 1e-12);
        let dq = Vec7::from([0.3, -0.2, 0.1, 0.4, -0.5, 0.2, 0.6]);
        let tau = l.torque(&q, &dq, &zero, &q, &dq);
        // rnea at zero acceleration, less gravity alone: C dq.
        let mut d = Data::new(&l.model);
        let full = rnea(&l.model, &mut d, q.as_slice(), dq.as_slice(), &[0.0; 7]).clone();
        let g = rnea(&l.model, &mut d, q.as_slice(), &[0.0; 7], &[0.0; 7]).clone();
        for i in 0..DOF {
            assert!((tau[i] - (full[i] - g[i])).abs() < 1e-9, "joint {i}");
        }
    }

    #[test]
    fn the_damping_follows_the_inertia_each_joint_feels() {
        // A position error of 0.01 rad on one joint: k_j * 0.01 on it, nothing elsewhere. A
        // velocity error of 0.1 rad/s: the critical damper at I_j = 1 / (M^-1)_jj, the inertia
        // the joint feels with the others free.
        let q = Vec7::from([0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8]);
        let zero = Vec7::zeros();
        let mut d = Data::new(&Model::panda().unwrap());
        let m_inv = crba(&Model::panda().unwrap(), &mut d, q.as_slice()).clone().try_inverse().unwrap();
        for j in 0..DOF {
            let (k, inertia) = (CAMERA_STIFFNESS[j], 1.0 / m_inv[(j, j)]);
            let mut q_d = q;
            q_d[j] += 0.01;
            let tau = law().torque(&q_d, &zero, &zero, &q, &zero);
            let mut dq_d = zero;
            dq_d[j] = 0.1;
            let tau_v = law().torque(&q, &dq_d, &zero, &q, &zero);
            for i in 0..DOF {
                let (want, want_v) = if i == j {
                    (k * 0.01, 2.0 * CAMERA_DAMPING_RATIO * (k * inertia).sqrt() * 0.1)
                } else {
                    (0.0, 0.0)
                };
                assert!((tau[i] - want).abs() < 1e-9, "position error on {j}: torque {i} = {}", tau[i]);
                assert!((tau_v[i] - want_v).abs() < 1e-9, "velocity error on {j}: torque {i} = {}", tau_v[i]);
            }
            // Each joint's own frequency stays within what late commands can follow.
            assert!((k / inertia).sqrt() < 90.0, "joint {j}: {} rad/s", (k / inertia).sqrt());
        }
        // The wrist is far lighter than the shoulder.
        let i = law().effective_inertia(&q);
        assert!(i[6] < 0.05 * i[0], "{i:?}");
    }
}
