//! Composite rigid body algorithm for the joint-space inertia matrix (Featherstone, *Rigid Body
//! Dynamics Algorithms*, sec. 6.2). Composite inertias are kept as (mass, first moment `h = m c`,
//! rotational inertia about the body origin), which transform between frames with 3x3 algebra.

use nalgebra::DMatrix;

use crate::data::Data;
use crate::fk::update_local;
use crate::model::{JointKind, Model};
use crate::spatial::skew;

/// The joint-space inertia matrix `M(q)` (full and symmetric, nv x nv) into `data.m`.
pub fn crba<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d DMatrix<f64> {
    update_local(model, data, q);
    let nb = model.bodies.len();
    for (i, body) in model.bodies.iter().enumerate() {
        let m = body.inertial.mass;
        let c = body.inertial.com;
        let sc = skew(&c);
        data.comp_mass[i] = m;
        data.comp_h[i] = c * m;
        data.comp_i[i] = body.inertial.inertia_com - sc * sc * m;
    }
    // Accumulate each composite into its parent, leaves first.
    for i in (0..nb).rev() {
        let Some(p) = model.bodies[i].parent else { continue };
        let x = &data.parent_m_i[i];
        let m = data.comp_mass[i];
        let rh = x.rotation * data.comp_h[i];
        let st = skew(&x.translation);
        let srh = skew(&rh);
        let i_p = x.rotation * data.comp_i[i] * x.rotation.transpose() - st * srh - srh * st - st * st * m;
        data.comp_mass[p] += m;
        data.comp_h[p] += rh + x.translation * m;
        data.comp_i[p] += i_p;
    }
    data.m.fill(0.0);
    for i in 0..nb {
        let body = &model.bodies[i];
        let Some(ki) = body.dof else { continue };
        // The spatial force (moment about the origin n, force f) the composite needs for a unit
        // rate of joint i, in body i's frame.
        let (mut n, mut f) = match &body.kind {
            JointKind::Revolute { axis } => (data.comp_i[i] * axis, axis.cross(&data.comp_h[i])),
            JointKind::Prismatic { axis } => (data.comp_h[i].cross(axis), axis * data.comp_mass[i]),
            JointKind::Fixed => unreachable!("a body with a dof has a moving joint"),
        };
        let mut j = i;
        loop {
            let bj = &model.bodies[j];
            if let Some(kj) = bj.dof {
                let mij = match &bj.kind {
                    JointKind::Revolute { axis } => n.dot(axis),
                    JointKind::Prismatic { axis } => f.dot(axis),
                    JointKind::Fixed => 0.0,
                };
                data.m[(ki, kj)] = mij;
                data.m[(kj, ki)] = mij;
            }
            let Some(p) = bj.parent else { break };
            let x = &data.parent_m_i[j];
            f = x.rotation * f;
            n = x.rotation * n + x.translation.cross(&f);
            j = p;
        }
    }
    &data.m
}
