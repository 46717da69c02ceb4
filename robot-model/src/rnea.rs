//! Recursive Newton-Euler inverse dynamics (Featherstone, *Rigid Body Dynamics Algorithms*,
//! sec. 5.3), in the body-frame 3D-vector form of Craig, ch. 6.

use nalgebra::{DVector, Vector3};

use crate::data::Data;
use crate::fk::update_local;
use crate::model::{JointKind, Model};

/// The core pass: `tau = M(q) a + C(q, v) v + g(q)`, with `a = None` meaning zero acceleration and
/// `with_gravity` selecting whether `g` is included.
fn pass(model: &Model, data: &mut Data, q: &[f64], v: Option<&[f64]>, a: Option<&[f64]>, with_gravity: bool) {
    update_local(model, data, q);
    let g0 = if with_gravity { -model.gravity } else { Vector3::zeros() };
    for (i, body) in model.bodies.iter().enumerate() {
        let x = &data.parent_m_i[i];
        let (mut w, mut dw, mut dv) = match body.parent {
            None => (Vector3::zeros(), Vector3::zeros(), x.rotation.transpose() * g0),
            Some(p) => {
                let rt = x.rotation.transpose();
                let (wp, dwp, dvp) = (data.omega[p], data.domega[p], data.dv[p]);
                let t = x.translation;
                (rt * wp, rt * dwp, rt * (dvp + dwp.cross(&t) + wp.cross(&wp.cross(&t))))
            }
        };
        if let Some(k) = body.dof {
            let qd = v.map_or(0.0, |v| v[k]);
            let qdd = a.map_or(0.0, |a| a[k]);
            match &body.kind {
                JointKind::Revolute { axis } => {
                    // w is still the parent's angular velocity in this frame here.
                    dw += w.cross(&(axis * qd)) + axis * qdd;
                    w += axis * qd;
                }
                JointKind::Prismatic { axis } => {
                    dv += w.cross(&(axis * qd)) * 2.0 + axis * qdd;
                }
                JointKind::Fixed => {}
            }
        }
        data.omega[i] = w;
        data.domega[i] = dw;
        data.dv[i] = dv;
        let inert = &body.inertial;
        let c = inert.com;
        let dvc = dv + dw.cross(&c) + w.cross(&w.cross(&c));
        let f = dvc * inert.mass;
        let n_c = inert.inertia_com * dw + w.cross(&(inert.inertia_com * w));
        data.f[i] = f;
        data.n[i] = n_c + c.cross(&f);
    }
    for i in (0..model.bodies.len()).rev() {
        let body = &model.bodies[i];
        if let Some(k) = body.dof {
            data.tau[k] = match &body.kind {
                JointKind::Revolute { axis } => data.n[i].dot(axis),
                JointKind::Prismatic { axis } => data.f[i].dot(axis),
                JointKind::Fixed => 0.0,
            };
        }
        if let Some(p) = body.parent {
            let x = &data.parent_m_i[i];
            let f = x.rotation * data.f[i];
            let n = x.rotation * data.n[i] + x.translation.cross(&f);
            data.f[p] += f;
            data.n[p] += n;
        }
    }
}

/// Inverse dynamics: the generalised forces `tau = M(q) a + C(q, v) v + g(q)` that produce
/// acceleration `a` at state (`q`, `v`), gravity included. Slices of length `model.nv`.
pub fn rnea<'d>(model: &Model, data: &'d mut Data, q: &[f64], v: &[f64], a: &[f64]) -> &'d DVector<f64> {
    pass(model, data, q, Some(v), Some(a), true);
    &data.tau
}

/// Coriolis, centrifugal and gravity torques `C(q, v) v + g(q)` (Pinocchio's `nonLinearEffects`).
pub fn nonlinear_effects<'d>(model: &Model, data: &'d mut Data, q: &[f64], v: &[f64]) -> &'d DVector<f64> {
    pass(model, data, q, Some(v), None, true);
    &data.tau
}

/// Gravity torques `g(q)`: what holds the robot still.
pub fn gravity<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d DVector<f64> {
    pass(model, data, q, None, None, true);
    &data.tau
}

/// The Coriolis and centrifugal torques `C(q, v) v`, without gravity.
pub fn coriolis<'d>(model: &Model, data: &'d mut Data, q: &[f64], v: &[f64]) -> &'d DVector<f64> {
    pass(model, data, q, Some(v), None, false);
    &data.tau
}
