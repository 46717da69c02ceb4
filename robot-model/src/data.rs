//! The workspace the algorithms write into, sized once from a [`Model`].

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::model::Model;

/// A rigid placement: `p_a = rotation * p_b + translation` for a frame b placed in a frame a.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Rotation of b in a.
    pub rotation: Matrix3<f64>,
    /// Origin of b in a, m.
    pub translation: Vector3<f64>,
}

impl Placement {
    /// No motion.
    pub fn identity() -> Self {
        Self { rotation: Matrix3::identity(), translation: Vector3::zeros() }
    }

    /// As an isometry (the rotation is re-orthonormalised through a quaternion).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rotation));
        Isometry3::from_parts(Translation3::from(self.translation), r)
    }

    /// As a 4x4 homogeneous matrix.
    pub fn to_homogeneous(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// `self * other` (placements compose like transforms).
    #[inline]
    pub fn compose(&self, other: &Placement) -> Placement {
        Placement {
            rotation: self.rotation * other.rotation,
            translation: self.translation + self.rotation * other.translation,
        }
    }

    /// A point of frame b expressed in frame a.
    #[inline]
    pub fn transform_point(&self, p_b: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p_b + self.translation
    }
}

/// Per-body and per-joint scratch and results. Fields are public for reading results; only the
/// algorithms write them.
#[derive(Debug, Clone)]
pub struct Data {
    /// Each body's frame in its parent's frame, at the last `q` an algorithm was called with.
    pub parent_m_i: Vec<Placement>,
    /// Each body's frame in the base (root) frame, after [`crate::fk`] (and [`crate::jacobian`]).
    pub o_m_i: Vec<Placement>,
    /// Result of the last [`crate::jacobian`], 6 x nv, rows (vx vy vz wx wy wz).
    pub j: DMatrix<f64>,
    /// Result of the last [`crate::rnea`] family call, nv.
    pub tau: DVector<f64>,
    /// Result of the last [`crate::crba`] (full, symmetric), nv x nv.
    pub m: DMatrix<f64>,
    /// Result of the last [`crate::forward_dynamics`], nv.
    pub ddq: DVector<f64>,
    pub(crate) omega: Vec<Vector3<f64>>,
    pub(crate) domega: Vec<Vector3<f64>>,
    pub(crate) dv: Vec<Vector3<f64>>,
    pub(crate) f: Vec<Vector3<f64>>,
    pub(crate) n: Vec<Vector3<f64>>,
    pub(crate) comp_mass: Vec<f64>,
    pub(crate) comp_h: Vec<Vector3<f64>>,
    pub(crate) comp_i: Vec<Matrix3<f64>>,
    pub(crate) chol: DMatrix<f64>,
    pub(crate) rhs: DVector<f64>,
}

impl Data {
    /// Allocates everything the algorithms need for `model`.
    pub fn new(model: &Model) -> Self {
        let nb = model.bodies.len();
        let nv = model.nv;
        Self {
            parent_m_i: vec![Placement::identity(); nb],
            o_m_i: vec![Placement::identity(); nb],
            j: DMatrix::zeros(6, nv),
            tau: DVector::zeros(nv),
            m: DMatrix::zeros(nv, nv),
            ddq: DVector::zeros(nv),
            omega: vec![Vector3::zeros(); nb],
            domega: vec![Vector3::zeros(); nb],
            dv: vec![Vector3::zeros(); nb],
            f: vec![Vector3::zeros(); nb],
            n: vec![Vector3::zeros(); nb],
            comp_mass: vec![0.0; nb],
            comp_h: vec![Vector3::zeros(); nb],
            comp_i: vec![Matrix3::zeros(); nb],
            chol: DMatrix::zeros(nv, nv),
            rhs: DVector::zeros(nv),
        }
    }
}
