//! Forward kinematics of every frame (Craig, *Introduction to Robotics*, ch. 3).

use crate::data::{Data, Placement};
use crate::model::{JointKind, Model};
use crate::spatial::axis_angle;

/// Updates `data.parent_m_i` for configuration `q` (length `model.nv`).
#[inline]
pub(crate) fn update_local(model: &Model, data: &mut Data, q: &[f64]) {
    debug_assert_eq!(q.len(), model.nv);
    for (i, body) in model.bodies.iter().enumerate() {
        data.parent_m_i[i] = match (&body.kind, body.dof) {
            (JointKind::Revolute { axis }, Some(k)) => Placement {
                rotation: body.origin_rotation * axis_angle(axis, q[k]),
                translation: body.origin_translation,
            },
            (JointKind::Prismatic { axis }, Some(k)) => Placement {
                rotation: body.origin_rotation,
                translation: body.origin_translation + body.origin_rotation * (axis * q[k]),
            },
            _ => Placement { rotation: body.origin_rotation, translation: body.origin_translation },
        };
    }
}

/// Places every frame in the base frame for configuration `q`: fills `data.o_m_i` (and
/// `data.parent_m_i`). `q` must have `model.nv` elements.
pub fn fk(model: &Model, data: &mut Data, q: &[f64]) {
    update_local(model, data, q);
    for (i, body) in model.bodies.iter().enumerate() {
        data.o_m_i[i] = match body.parent {
            Some(p) => data.o_m_i[p].compose(&data.parent_m_i[i]),
            None => data.parent_m_i[i],
        };
    }
}
