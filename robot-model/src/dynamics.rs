//! Forward dynamics `a = M(q)^-1 (tau - C(q, v) v - g(q))` through CRBA, RNEA and an in-place
//! Cholesky factorisation of the workspace (no allocation).

use nalgebra::DVector;

use crate::crba::crba;
use crate::data::Data;
use crate::model::Model;
use crate::rnea::{coriolis, nonlinear_effects};

/// Why forward dynamics failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ForwardDynamicsError {
    /// The mass matrix is not positive definite at this configuration (a body without mass on a
    /// joint that needs it, or a non-finite input). Carries the failing pivot's index.
    NotPositiveDefinite {
        /// Row where the factorisation failed.
        row: usize,
    },
}

impl core::fmt::Display for ForwardDynamicsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NotPositiveDefinite { row } => write!(f, "mass matrix is not positive definite (pivot {row})"),
        }
    }
}

impl std::error::Error for ForwardDynamicsError {}

/// The accelerations produced by `tau` at state (`q`, `v`) into `data.ddq`. With
/// `with_gravity = false` the model is treated as gravity-compensated (what a Panda does with
/// its commanded torques). Also leaves `M` in `data.m`.
pub fn forward_dynamics<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
    with_gravity: bool,
) -> Result<&'d DVector<f64>, ForwardDynamicsError> {
    let n = model.nv;
    if with_gravity {
        nonlinear_effects(model, data, q, v);
    } else {
        coriolis(model, data, q, v);
    }
    for ((r, t), h) in data.rhs.iter_mut().zip(tau).zip(data.tau.iter()) {
        *r = t - h;
    }
    crba(model, data, q);
    // Cholesky M = L L^T into the lower triangle of data.chol.
    let (m, l) = (&data.m, &mut data.chol);
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        // Also catches NaN: a non-finite input must not produce a "solution".
        if d.is_nan() || d <= 0.0 {
            return Err(ForwardDynamicsError::NotPositiveDefinite { row: j });
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        for i in (j + 1)..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / d;
        }
    }
    // Solve L y = rhs, then L^T x = y, in place.
    let x = &mut data.rhs;
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= l[(i, k)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in (i + 1)..n {
            s -= l[(k, i)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
    data.ddq.copy_from(x);
    Ok(&data.ddq)
}
