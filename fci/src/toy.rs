//! A trivial arm for examples and tests: joint position setpoints are followed exactly, torques
//! drive a unit-inertia damped double integrator (ddq = tau − 2·dq), idle and reflex hold still.

use crate::server::{DT, Measured, Setpoint};

/// A Panda-like start pose inside the joint limits (rad).
pub const PANDA_READY: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

/// A fixed end-effector pose: gripper pointing down, 0.307 m ahead, 0.487 m up (column-major).
pub const TOY_O_T_EE: [f64; 16] = [1., 0., 0., 0., 0., -1., 0., 0., 0., 0., -1., 0., 0.307, 0., 0.487, 1.];

/// Joint state of the toy arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToyArm {
    /// Joint positions (rad).
    pub q: [f64; 7],
    /// Joint velocities (rad/s).
    pub dq: [f64; 7],
    /// Last applied torque (Nm).
    pub tau: [f64; 7],
}

impl ToyArm {
    /// An arm at rest at `q` (rad).
    pub fn new(q: [f64; 7]) -> Self {
        ToyArm { q, dq: [0.0; 7], tau: [0.0; 7] }
    }

    /// Advances one tick of `DT` seconds under `sp`.
    pub fn step(&mut self, sp: Setpoint) {
        self.tau = [0.0; 7];
        match sp {
            Setpoint::Idle | Setpoint::Reflex => self.dq = [0.0; 7],
            Setpoint::JointPosition { q } => {
                self.dq = std::array::from_fn(|i| (q[i] - self.q[i]) / DT);
                self.q = q;
            }
            Setpoint::JointVelocity { dq } => {
                self.dq = dq;
                self.q = std::array::from_fn(|i| self.q[i] + dq[i] * DT);
            }
            Setpoint::Torque { tau } => {
                self.tau = tau;
                for ((q, dq), t) in self.q.iter_mut().zip(&mut self.dq).zip(tau) {
                    *dq += (t - 2.0 * *dq) * DT;
                    *q += *dq * DT;
                }
            }
        }
    }

    /// The measurement to publish.
    pub fn measured(&self) -> Measured {
        Measured { q: self.q, dq: self.dq, tau_J: self.tau, O_T_EE: TOY_O_T_EE, ..Default::default() }
    }
}
