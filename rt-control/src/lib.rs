//! The control laws and the pure logic of the drawing robot's 1 kHz torque loop.
//!
//! Every law is a plain struct with its own unit tests (STYLE.md rule 5); the iceoryx2 wiring and
//! the waits live in [`process`] alone, the clock and the life cycle in `avatar_core::runtime`. Nothing in a per-cycle
//! call allocates (`tests/no_alloc.rs` proves it for [`DrawingController::torque`]).
//!
//! | module | what |
//! |---|---|
//! | [`camera`] | the camera arm's 30 Hz joint targets, interpolated per tick, held when stale |
//! | [`joint_inverse_dynamics`] | `tau = M (ddq_d + w^2 e + 2 w e') + C dq` (camera arm) |
//! | [`impedance`] | Cartesian impedance at the pen tip, normal/tangential split, null space |
//! | [`force`] | force PI along the paper normal with anti-windup |
//! | [`tank`] | the energy tank that keeps the force branch passive (REFERENCE.md section 6) |
//! | [`contact`] | the contact shaping `rho` |
//! | [`guard`] | target validation and staleness |
//! | [`retiming`] | the operator's path followed point for point at the pace the bounds allow (a virtual clock over the targets) |
//! | [`limits`] | torque saturation, rate limit, NaN safety |
//! | [`shaping`] | jerk-limited online shaping of the pen goal within the Cartesian and joint limits (Ruckig) |
//! | [`trajectory`] | minimum-jerk Cartesian moves (handshake, calibration) |
//! | [`calibration`] | the paper plane from touched points |
//! | [`drawing`] | the drawing arm's unified force/impedance controller |
//! | [`torque_loop`] | the sequence: calibration, handshake, teleoperation, pen-up hold; the camera arm |
//! | [`process`] | the `rt-control` process: its ports and waits, as a task of the runtime |
//! | [`fci_link`] | the FCI backend: an arm driven over the Franka Control Interface (its own connection; the camera arm's on its own thread) |
//! | [`mailbox`] | the one-slot seqlock between the loop and the camera arm's FCI thread |
//!
//! Conventions: SI units; the drawing arm's base frame `bR` unless a name says otherwise;
//! 6-vectors are (linear, angular) = (force, torque) or (v, w); `T_a_b` is frame b in frame a.
//! Forces are "what the robot applies to the environment" (the robot's sign, REFERENCE.md
//! section 4) unless documented otherwise.

pub mod calibration;
pub mod camera;
pub mod contact;
pub mod drawing;
pub mod fci_link;
pub mod force;
pub mod guard;
pub mod impedance;
pub mod joint_inverse_dynamics;
pub mod limits;
pub mod mailbox;
pub mod process;
pub mod retiming;
pub mod shaping;
pub mod tank;
pub mod torque_loop;
pub mod trajectory;

pub use calibration::{CalibrationError, PlaneFit, fit_plane, paper_frame, surface_point_from_touch};
pub use contact::ContactShaping;
pub use drawing::{ArmMeasurement, DrawingConfig, DrawingController, DrawingOutput, PenGoal};
pub use force::{ForceGains, ForcePi};
pub use guard::{GuardConfig, PenTargetIn, Rejection, TargetGuard, TargetStatus};
pub use impedance::{CartesianImpedance, ImpedanceGains};
pub use joint_inverse_dynamics::JointInverseDynamics;
pub use limits::{LimitReport, TorqueLimiter};
pub use retiming::{PlanBounds, Retimer};
pub use shaping::{PenShaper, ShapedGoal, ShapingLimits};
pub use tank::{EnergyTank, TankConfig};
pub use torque_loop::{Calibrated, LoopConfig, LoopInput, LoopOutput, Phase, TorqueLoop};
pub use trajectory::MinJerk;

/// Joints of a Panda.
pub const DOF: usize = 7;
/// A joint-space vector (rad, rad/s, Nm...).
pub type Vec7 = nalgebra::SVector<f64, DOF>;
/// A 6 x 7 Jacobian, rows (vx vy vz wx wy wz).
pub type Jac = nalgebra::SMatrix<f64, 6, DOF>;
/// A 7 x 7 joint-space matrix.
pub type Mat7 = nalgebra::SMatrix<f64, DOF, DOF>;
/// A 6-vector (force, torque) or (v, w).
pub type Vec6 = nalgebra::Vector6<f64>;
