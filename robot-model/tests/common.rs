//! Shared by the robot-model tests: a small fixed-seed generator and tolerance helpers.
#![allow(dead_code)]

/// The fixed-seed source of test configurations.
pub use avatar_core::rng::SplitMix64 as Rng;

/// `|a - b| <= tol * max(1, |b|)`: relative for large values, absolute near zero (reference
/// values that are float noise around 0 cannot be compared relatively).
pub fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

pub fn random_q(rng: &mut Rng, model: &robot_model::Model) -> Vec<f64> {
    model.joint_limits().map(|l| rng.uniform(l.lower, l.upper)).collect()
}
