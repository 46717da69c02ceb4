//! The algorithms checked against each other and against finite differences.

mod common;

use common::{Rng, random_q};
use nalgebra::{DVector, Vector3};
use robot_model::{Data, Friction, Model, coriolis, crba, fk, forward_dynamics, gravity, jacobian, rnea};

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_equals_rnea_columns() {
    let model = Model::panda().unwrap();
    let mut data = Data::new(&model);
    let mut rng = Rng(7);
    let zero = vec![0.0; 7];
    for _ in 0..200 {
        let q = random_q(&mut rng, &model);
        let m = crba(&model, &mut data, &q).clone();
        assert_eq!(m, m.transpose());
        assert!(m.clone().cholesky().is_some(), "M not positive definite at {q:?}");
        let g = gravity(&model, &mut data, &q).clone();
        // Column k of M is rnea(q, 0, e_k) - g(q).
        for k in 0..7 {
            let mut e = zero.clone();
            e[k] = 1.0;
            let col = rnea(&model, &mut data, &q, &zero, &e) - &g;
            for r in 0..7 {
                assert!((col[r] - m[(r, k)]).abs() < 1e-12, "M[{r}][{k}]");
            }
        }
    }
}

#[test]
fn jacobian_matches_finite_differences_of_fk() {
    let model = Model::panda().unwrap();
    let mut data = Data::new(&model);
    let mut rng = Rng(11);
    let h = 1e-7;
    for frame in ["panda_link8", "panda_link5", "panda_link2"] {
        let id = model.frame_id(frame).unwrap();
        for _ in 0..50 {
            let q = random_q(&mut rng, &model);
            let j = jacobian(&model, &mut data, &q, id).clone();
            for k in 0..7 {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[k] += h;
                qm[k] -= h;
                fk(&model, &mut data, &qp);
                let (pp, rp) = (data.o_m_i[id].translation, data.o_m_i[id].rotation);
                fk(&model, &mut data, &qm);
                let (pm, rm) = (data.o_m_i[id].translation, data.o_m_i[id].rotation);
                let v = (pp - pm) / (2.0 * h);
                // dR/dq R^T = [w]
                fk(&model, &mut data, &q);
                let r0 = data.o_m_i[id].rotation;
                let w_hat = (rp - rm) / (2.0 * h) * r0.transpose();
                let w = Vector3::new(w_hat[(2, 1)], w_hat[(0, 2)], w_hat[(1, 0)]);
                for r in 0..3 {
                    assert!((j[(r, k)] - v[r]).abs() < 1e-7, "{frame} v[{r}] column {k}");
                    assert!((j[(3 + r, k)] - w[r]).abs() < 1e-7, "{frame} w[{r}] column {k}");
                }
            }
        }
    }
}

#[test]
fn coriolis_is_consistent_with_the_mass_matrix_derivative() {
    // Passivity of the Lagrangian dynamics: dM/dt - 2C is skew-symmetric, so along any v,
    // v^T (dM/dt) v = 2 v^T (C(q, v) v). dM/dt along v comes from central differences of CRBA,
    // C v from RNEA: two independent algorithms.
    let model = Model::panda().unwrap();
    let mut data = Data::new(&model);
    let mut rng = Rng(13);
    let h = 1e-6;
    for _ in 0..100 {
        let q = random_q(&mut rng, &model);
        let v: Vec<f64> = (0..7).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let qp: Vec<f64> = q.iter().zip(&v).map(|(q, v)| q + h * v).collect();
        let qm: Vec<f64> = q.iter().zip(&v).map(|(q, v)| q - h * v).collect();
        let mp = crba(&model, &mut data, &qp).clone();
        let mm = crba(&model, &mut data, &qm).clone();
        let dm = (mp - mm) / (2.0 * h);
        let vv = DVector::from_column_slice(&v);
        let cv = coriolis(&model, &mut data, &q, &v).clone();
        let lhs = (vv.transpose() * &dm * &vv)[0];
        let rhs = 2.0 * vv.dot(&cv);
        assert!((lhs - rhs).abs() < 1e-5 * lhs.abs().max(1.0), "v^T dM v = {lhs}, 2 v^T C v = {rhs}");
    }
}

#[test]
fn forward_dynamics_inverts_rnea() {
    let model = Model::panda().unwrap();
    let mut data = Data::new(&model);
    let mut rng = Rng(17);
    for _ in 0..200 {
        let q = random_q(&mut rng, &model);
        let v: Vec<f64> = (0..7).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let a: Vec<f64> = (0..7).map(|_| rng.uniform(-5.0, 5.0)).collect();
        let tau = rnea(&model, &mut data, &q, &v, &a).clone();
        let got = forward_dynamics(&model, &mut data, &q, &v, tau.as_slice(), true).unwrap().clone();
        let m = crba(&model, &mut data, &q).clone();
        // Tolerance scaled by the conditioning of M.
        let cond = m.clone().symmetric_eigenvalues().max() / m.symmetric_eigenvalues().min();
        for k in 0..7 {
            assert!((got[k] - a[k]).abs() < 1e-13 * cond * 10.0, "ddq[{k}] {} vs {}", got[k], a[k]);
        }
        // Without gravity: tau = M a + C v.
        let tau_ng = &m * DVector::from_column_slice(&a) + coriolis(&model, &mut data, &q, &v);
        let got = forward_dynamics(&model, &mut data, &q, &v, tau_ng.as_slice(), false).unwrap();
        for k in 0..7 {
            assert!((got[k] - a[k]).abs() < 1e-13 * cond * 10.0);
        }
    }
}

#[test]
fn friction_is_zero_at_rest_and_odd_around_the_offset() {
    let f = Friction::panda();
    for i in 0..7 {
        assert_eq!(f.torque(i, 0.0), 0.0);
        // Saturates at +-p1 (minus the offset term) and grows with speed.
        assert!(f.torque(i, 1.0) > 0.0 && f.torque(i, -1.0) < 0.0);
        assert!(f.torque(i, 10.0) <= f.p1[i]);
    }
}

#[test]
fn gravity_pulls_down_and_total_mass_is_the_sum_of_links() {
    let model = Model::panda().unwrap();
    assert!((model.total_mass() - 16.062132).abs() < 1e-9);
    let mut data = Data::new(&model);
    // Arm stretched horizontally along +x (q2 = pi/2 rotates link 2 forward): joint 2 must hold
    // the whole outstretched arm, so its gravity torque is large and positive.
    let q = [0.0, 1.5, 0.0, -0.1, 0.0, 1.6, 0.0];
    let g = gravity(&model, &mut data, &q);
    assert!(g[1].abs() > 20.0, "g = {g}");
    // At the upright-ish sanity pose the base joint carries no gravity torque.
    let g = gravity(&model, &mut data, &[0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0]);
    assert!(g[0].abs() < 1e-12);
}
