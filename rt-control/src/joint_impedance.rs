//! Joint impedance: `tau = k (q_d - q) + d (dq_d - dq)`, per joint, without gravity (the robot
//! adds it). For the camera arm and for holding.

use crate::{DOF, Vec7};

/// A diagonal joint-space spring and damper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointImpedance {
    /// Stiffness per joint, Nm/rad.
    pub k: [f64; DOF],
    /// Damping per joint, Nm s/rad.
    pub d: [f64; DOF],
}

impl Default for JointImpedance {
    /// The libfranka joint impedance example's stiffness (REFERENCE.md section 5),
    /// k = [600, 600, 600, 600, 250, 150, 50] Nm/rad, with less damping on the wrist than its
    /// d = [50, 50, 50, 50, 30, 25, 15] Nm s/rad: d = [50, 50, 50, 50, 20, 15, 6]. The wrist's
    /// links are light, and with the example's damping joint 7 of the camera arm oscillated at
    /// about 100 Hz and tripped its velocity reflex whenever a wake-up spike of this machine's
    /// kernel delayed a few commands in a row (realtime `--camera au`, 3 runs of 3); with these,
    /// 3 runs of 4 completed. Not solved: in the fourth, joint 5 went into a ~55 Hz limit cycle
    /// (no commands lost around it): for the light wrist `d / I` is far beyond what a 1 kHz loop
    /// with a tick or two of delay can damp; the wrist's gains need tuning against its inertia,
    /// or the damping a filtered velocity.
    fn default() -> Self {
        Self { k: [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0], d: [50.0, 50.0, 50.0, 50.0, 20.0, 15.0, 6.0] }
    }
}

impl JointImpedance {
    /// The torque, Nm, for desired `q_d` rad / `dq_d` rad/s at measured `q`, `dq`. Allocates nothing.
    #[inline]
    pub fn torque(&self, q_d: &Vec7, dq_d: &Vec7, q: &Vec7, dq: &Vec7) -> Vec7 {
        Vec7::from_fn(|i, _| self.k[i] * (q_d[i] - q[i]) + self.d[i] * (dq_d[i] - dq[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spring_and_damper_per_joint() {
        let ji = JointImpedance::default();
        let q_d = Vec7::repeat(0.1);
        let tau = ji.torque(&q_d, &Vec7::zeros(), &Vec7::zeros(), &Vec7::repeat(0.2));
        for i in 0..DOF {
            assert!((tau[i] - (ji.k[i] * 0.1 - ji.d[i] * 0.2)).abs() < 1e-12);
        }
        // At the target and at rest: nothing.
        assert_eq!(ji.torque(&q_d, &Vec7::zeros(), &q_d, &Vec7::zeros()), Vec7::zeros());
    }

    #[test]
    fn the_spring_does_negative_work_on_a_deflection() {
        // Power of the law on a motion away from the target is negative (it opposes it).
        let ji = JointImpedance::default();
        let q = Vec7::repeat(0.05);
        let dq = Vec7::repeat(0.3);
        let tau = ji.torque(&Vec7::zeros(), &Vec7::zeros(), &q, &dq);
        assert!(tau.dot(&dq) < 0.0);
    }
}
