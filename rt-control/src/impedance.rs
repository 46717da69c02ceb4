//! Cartesian impedance at the pen tip, with the translational stiffness split into a part
//! tangential to the paper and a part along the paper normal (so that the force branch can own the
//! normal), the task-space inertia `Lambda = (J M^-1 J^T)^-1` with the feedforward `Lambda a_d`, and a
//! dynamically consistent null-space posture term.
//!
//! All quantities in the drawing arm's base frame `bR`, at the pen tip:
//!
//! - pose error `e = (p_d - p, e_R)`, m and rad, where `e_R` is the **axis-angle vector of
//!   `R_d R^T`** (the rotation that takes the current orientation to the desired one, expressed in
//!   the base frame, angle in [0, pi]);
//! - stiffness `K = blockdiag(k_t (I - n n^T) + k_n n n^T, k_r I)`, with `n` the unit paper normal
//!   (base frame) and `k_n` chosen by the caller (low while the pen presses, `k_t` otherwise);
//! - damping `D = 2 zeta sqrt(K Lambda_diag)`, i.e. per direction `d = 2 zeta sqrt(k m)` with `m` the
//!   effective mass `Lambda` shows along that direction: `m_n = n^T Lambda_tt n` along the normal,
//!   `m_t = (tr Lambda_tt - m_n) / 2` tangentially, `m_r = tr Lambda_rr / 3` in rotation. Along the
//!   normal the damping is designed for `k_n + k_env` (the pen spring the arm presses against, N/m)
//!   so that the contact is damped even while `k_n` is small;
//! - the impedance wrench `F = K e + D (xdot_d - xdot) + Lambda a_d` (N, Nm). Damping acts on the
//!   velocity error so that a moving target is tracked without a velocity lag;
//! - null space `tau_null = (I - J^T Lambda J M^-1) (k_null (q_null - q) - d_null dq)`, Nm, which
//!   produces no acceleration of the pen tip (dynamically consistent projection, Khatib 1987).
//!
//! Everything here is fixed-size and allocates nothing.

use nalgebra::{Matrix3, Matrix6, Rotation3, UnitQuaternion, Vector3};

use crate::{DOF, Jac, Mat7, Vec6, Vec7};

/// Gains of the Cartesian impedance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpedanceGains {
    /// Translational stiffness (tangential; also normal while the pen is up), N/m. Default 2000.
    pub k_trans: f64,
    /// Rotational stiffness, Nm/rad. Default 40.
    pub k_rot: f64,
    /// Damping ratio of every direction, 1. Default 1.0 (critical).
    pub zeta: f64,
    /// Null-space posture stiffness per joint, Nm/rad. Default 10.
    pub k_null: [f64; DOF],
    /// Null-space damping per joint, Nm s/rad. Default 2 sqrt(k_null) ~ 6.3.
    pub d_null: [f64; DOF],
}

impl Default for ImpedanceGains {
    fn default() -> Self {
        Self { k_trans: 2000.0, k_rot: 40.0, zeta: 1.0, k_null: [10.0; DOF], d_null: [2.0 * 10f64.sqrt(); DOF] }
    }
}

/// The impedance law; holds its gains only (the state is the robot's).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CartesianImpedance {
    /// Gains.
    pub gains: ImpedanceGains,
}

/// What one evaluation of the impedance produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpedanceWrench {
    /// `K e + D (xdot_d - xdot) + Lambda a_d`, (N, Nm), base frame, at the pen tip.
    pub wrench: Vec6,
    /// The damping matrix used, (N s/m, Nm s/rad) blocks; for the tank's `P_d`.
    pub damping: Matrix6<f64>,
}

/// The pose error `(p_d - p, axis-angle(R_d R^T))`, m and rad, base frame.
#[inline]
pub fn pose_error(p_d: &Vector3<f64>, r_d: &Matrix3<f64>, p: &Vector3<f64>, r: &Matrix3<f64>) -> Vec6 {
    let e_p = p_d - p;
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r_d * r.transpose()));
    let e_r = q.scaled_axis();
    Vec6::new(e_p.x, e_p.y, e_p.z, e_r.x, e_r.y, e_r.z)
}

/// `M^-1` and `Lambda = (J M^-1 J^T)^-1` for Jacobian `j` (6 x 7, at the pen tip, base frame) and
/// mass matrix `m` (kg m^2). `None` when `M` is not positive definite. Near a singularity of `J`
/// a small damping (1e-6) is added before inverting, so `Lambda` stays finite and bounded.
pub fn task_inertia(j: &Jac, m: &Mat7) -> Option<(Matrix6<f64>, Mat7)> {
    let m_inv = m.cholesky()?.inverse();
    let a = j * m_inv * j.transpose();
    let lambda = match a.cholesky() {
        Some(c) if a.determinant() > 1e-18 => c.inverse(),
        _ => (a + Matrix6::identity() * 1e-6).cholesky()?.inverse(),
    };
    Some((lambda, m_inv))
}

impl CartesianImpedance {
    /// A law with `gains`.
    pub fn new(gains: ImpedanceGains) -> Self {
        Self { gains }
    }

    /// The impedance wrench for pose error `e` (see [`pose_error`]), velocity error
    /// `xdot_d - xdot` (m/s, rad/s), desired acceleration `a_d` (m/s^2, rad/s^2), unit paper normal
    /// `n` (base frame), normal stiffness `k_n` N/m, environment stiffness along the normal for the
    /// damping design `k_env` N/m, and task inertia `lambda`.
    #[allow(clippy::too_many_arguments)] // the law's inputs, each documented; a struct would only rename them
    pub fn wrench(
        &self,
        e: &Vec6,
        e_dot: &Vec6,
        a_d: &Vec6,
        n: &Vector3<f64>,
        k_n: f64,
        k_env: f64,
        lambda: &Matrix6<f64>,
    ) -> ImpedanceWrench {
        let g = &self.gains;
        let nn = n * n.transpose();
        let pt = Matrix3::identity() - nn;
        let l_tt = lambda.fixed_view::<3, 3>(0, 0);
        let l_rr = lambda.fixed_view::<3, 3>(3, 3);
        let m_n = (n.transpose() * l_tt * n)[0].max(0.0);
        let m_t = ((l_tt.trace() - m_n) / 2.0).max(0.0);
        let m_r = (l_rr.trace() / 3.0).max(0.0);
        let d_t = 2.0 * g.zeta * (g.k_trans * m_t).sqrt();
        let d_n = 2.0 * g.zeta * ((k_n + k_env).max(0.0) * m_n).sqrt();
        let d_r = 2.0 * g.zeta * (g.k_rot * m_r).sqrt();
        let k_tt = pt * g.k_trans + nn * k_n;
        let d_tt = pt * d_t + nn * d_n;
        let mut damping = Matrix6::zeros();
        damping.fixed_view_mut::<3, 3>(0, 0).copy_from(&d_tt);
        damping.fixed_view_mut::<3, 3>(3, 3).copy_from(&(Matrix3::identity() * d_r));
        let e_p = Vector3::new(e[0], e[1], e[2]);
        let e_r = Vector3::new(e[3], e[4], e[5]);
        let f = k_tt * e_p;
        let t = e_r * g.k_rot;
        let wrench = Vec6::new(f.x, f.y, f.z, t.x, t.y, t.z) + damping * e_dot + lambda * a_d;
        ImpedanceWrench { wrench, damping }
    }

    /// The null-space posture torque `(I - J^T Lambda J M^-1) (k_null (q_null - q) - d_null dq)`, Nm.
    pub fn null_space(&self, j: &Jac, lambda: &Matrix6<f64>, m_inv: &Mat7, q_null: &Vec7, q: &Vec7, dq: &Vec7) -> Vec7 {
        let g = &self.gains;
        let tau0 = Vec7::from_fn(|i, _| g.k_null[i] * (q_null[i] - q[i]) - g.d_null[i] * dq[i]);
        let proj = Mat7::identity() - j.transpose() * lambda * j * m_inv;
        proj * tau0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robot_model::{Data, Model, crba, jacobian};

    fn arm() -> (Jac, Mat7) {
        let model = Model::panda().unwrap();
        let mut data = Data::new(&model);
        let q = [0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.7];
        let f = model.frame_id("panda_link8").unwrap();
        let j = Jac::from_fn(|r, c| jacobian(&model, &mut data, &q, f)[(r, c)]);
        let m = Mat7::from_fn(|r, c| crba(&model, &mut data, &q)[(r, c)]);
        (j, m)
    }

    #[test]
    fn pose_error_is_the_rotation_from_current_to_desired() {
        let r = Matrix3::identity();
        let r_d = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3).into_inner();
        let e = pose_error(&Vector3::new(1.0, 2.0, 3.0), &r_d, &Vector3::new(1.0, 1.0, 1.0), &r);
        assert!((e - Vec6::new(0.0, 1.0, 2.0, 0.0, 0.0, 0.3)).norm() < 1e-12);
    }

    #[test]
    fn stiffness_splits_along_the_normal() {
        let imp = CartesianImpedance::default();
        let lambda = Matrix6::identity() * 3.0;
        let n = Vector3::new(0.0, 0.6, 0.8);
        let e = Vec6::new(0.001, 0.0006, 0.0008, 0.0, 0.0, 0.0); // 1 mm along x + 1 mm along n
        let w = imp.wrench(&e, &Vec6::zeros(), &Vec6::zeros(), &n, 100.0, 0.0, &lambda).wrench;
        let f = Vector3::new(w[0], w[1], w[2]);
        assert!((f.dot(&n) - 0.1).abs() < 1e-9, "normal {}", f.dot(&n));
        assert!((f.x - 2.0).abs() < 1e-9);
        // Critical damping along x for m = 3 kg: 2 sqrt(2000 * 3).
        let w = imp.wrench(
            &Vec6::zeros(),
            &Vec6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            &Vec6::zeros(),
            &n,
            100.0,
            0.0,
            &lambda,
        );
        assert!((w.wrench[0] - 2.0 * (6000f64).sqrt()).abs() < 1e-9);
        assert!(w.damping.symmetric_eigenvalues().iter().all(|&l| l >= -1e-12));
    }

    #[test]
    fn task_inertia_inverts_the_operational_space_mobility() {
        let (j, m) = arm();
        let (lambda, m_inv) = task_inertia(&j, &m).unwrap();
        let a = j * m_inv * j.transpose();
        assert!((a * lambda - Matrix6::identity()).norm() < 1e-8);
        assert!((m * m_inv - Mat7::identity()).norm() < 1e-9);
    }

    #[test]
    fn null_space_torque_does_not_accelerate_the_tip() {
        let (j, m) = arm();
        let (lambda, m_inv) = task_inertia(&j, &m).unwrap();
        let imp = CartesianImpedance::default();
        let q = Vec7::from([0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.7]);
        let tau = imp.null_space(&j, &lambda, &m_inv, &Vec7::zeros(), &q, &Vec7::repeat(0.1));
        assert!(tau.norm() > 0.1);
        // Tip acceleration from tau alone (at rest, no gravity): J M^-1 tau = 0.
        assert!((j * m_inv * tau).norm() < 1e-9 * tau.norm().max(1.0));
    }

    #[test]
    fn feedforward_is_lambda_times_acceleration() {
        let imp = CartesianImpedance::default();
        let lambda = Matrix6::from_diagonal(&Vec6::new(1.0, 2.0, 3.0, 0.1, 0.2, 0.3));
        let a = Vec6::new(1.0, 1.0, 1.0, 1.0, 1.0, 1.0);
        let w = imp.wrench(&Vec6::zeros(), &Vec6::zeros(), &a, &Vector3::z(), 2000.0, 0.0, &lambda).wrench;
        assert!((w - Vec6::new(1.0, 2.0, 3.0, 0.1, 0.2, 0.3)).norm() < 1e-12);
    }
}
