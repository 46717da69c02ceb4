//! Shared by the robot-model tests: a small fixed-seed generator and tolerance helpers.
#![allow(dead_code)]

/// SplitMix64: a fixed-seed source of test configurations (no crate needed).
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// `|a - b| <= tol * max(1, |b|)`: relative for large values, absolute near zero (reference
/// values that are float noise around 0 cannot be compared relatively).
pub fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

pub fn random_q(rng: &mut Rng, model: &robot_model::Model) -> Vec<f64> {
    model.joint_limits().map(|l| rng.uniform(l.lower, l.upper)).collect()
}
