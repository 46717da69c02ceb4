//! Joint friction after Gaz, Cognetti, Oliva, Robuffo Giordano and De Luca, "Dynamic
//! Identification of the Franka Emika Panda Robot With Retrieval of Feasible Parameters Using
//! Penalty-Based Optimization", RA-L 2019:
//! `tau_f = p1 / (1 + exp(-p2 (dq + p3))) - p1 / (1 + exp(-p2 p3))`, zero at rest.

/// Per-joint friction parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Friction {
    /// Amplitude, Nm.
    pub p1: Vec<f64>,
    /// Steepness, s/rad.
    pub p2: Vec<f64>,
    /// Offset, rad/s.
    pub p3: Vec<f64>,
}

impl Friction {
    /// The identified Panda values (REFERENCE.md section 3).
    pub fn panda() -> Self {
        Self {
            p1: vec![0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489],
            p2: vec![5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336],
            p3: vec![0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526],
        }
    }

    /// No friction on `n` joints.
    pub fn none(n: usize) -> Self {
        Self { p1: vec![0.0; n], p2: vec![1.0; n], p3: vec![0.0; n] }
    }

    /// Number of joints described.
    pub fn len(&self) -> usize {
        self.p1.len()
    }

    /// True when no joints are described.
    pub fn is_empty(&self) -> bool {
        self.p1.is_empty()
    }

    /// Friction torque of joint `i` at velocity `dq` rad/s, Nm. It opposes the motion's direction
    /// in the identified model's sign: the robot must add `+tau_f` to move at `dq`.
    #[inline]
    pub fn torque(&self, i: usize, dq: f64) -> f64 {
        let (p1, p2, p3) = (self.p1[i], self.p2[i], self.p3[i]);
        p1 / (1.0 + (-p2 * (dq + p3)).exp()) - p1 / (1.0 + (-p2 * p3).exp())
    }

    /// Friction torques for all joints into `out`.
    pub fn torques(&self, dq: &[f64], out: &mut [f64]) {
        for (i, (o, d)) in out.iter_mut().zip(dq).enumerate() {
            *o = self.torque(i, *d);
        }
    }
}
