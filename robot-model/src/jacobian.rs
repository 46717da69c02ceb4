//! The geometric Jacobian of a frame (Siciliano et al., *Robotics*, sec. 3.1).

use nalgebra::DMatrix;

use crate::data::Data;
use crate::fk::fk;
use crate::model::{FrameId, JointKind, Model};

/// The geometric Jacobian of `frame` at configuration `q`, expressed in the base frame at the
/// frame's origin (Pinocchio's `LOCAL_WORLD_ALIGNED`): `(v; w) = J qdot` with `v` the velocity of
/// the frame's origin and `w` its angular velocity, both in base coordinates. Rows are
/// (vx vy vz wx wy wz); columns follow `q`. Also runs [`fk`], so `data.o_m_i` is current.
pub fn jacobian<'d>(model: &Model, data: &'d mut Data, q: &[f64], frame: FrameId) -> &'d DMatrix<f64> {
    fk(model, data, q);
    data.j.fill(0.0);
    let p_frame = data.o_m_i[frame].translation;
    let mut b = Some(frame);
    while let Some(i) = b {
        let body = &model.bodies[i];
        if let Some(k) = body.dof {
            let o = &data.o_m_i[i];
            match &body.kind {
                JointKind::Revolute { axis } => {
                    let z = o.rotation * axis;
                    let v = z.cross(&(p_frame - o.translation));
                    data.j.fixed_view_mut::<3, 1>(0, k).copy_from(&v);
                    data.j.fixed_view_mut::<3, 1>(3, k).copy_from(&z);
                }
                JointKind::Prismatic { axis } => {
                    let z = o.rotation * axis;
                    data.j.fixed_view_mut::<3, 1>(0, k).copy_from(&z);
                }
                JointKind::Fixed => {}
            }
        }
        b = body.parent;
    }
    &data.j
}
