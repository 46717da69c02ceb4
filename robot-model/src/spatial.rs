//! Small 3D helpers used by the recursive algorithms.

use nalgebra::{Matrix3, Vector3};

/// The skew-symmetric matrix `[v]` with `[v] w = v x w`.
#[inline]
pub(crate) fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation by `angle` about the unit vector `axis` (Rodrigues), with a fast path for the z axis,
/// which every Panda joint uses.
#[inline]
pub(crate) fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    if axis.x == 0.0 && axis.y == 0.0 && axis.z == 1.0 {
        return Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    }
    let k = skew(axis);
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}
