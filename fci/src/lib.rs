//! Franka Control Interface (FCI) protocol, robot server version 10 (libfranka 0.18 – 0.21.2,
//! franky-control 2.0.0), both sides: [`ArmServer`] pretends to be an arm, [`FciRobot`] drives
//! one by torque at 1 kHz. std only; the per-tick paths work on preallocated fixed buffers.

pub mod client;
mod error;
pub mod server;
pub mod toy;
mod urdf;
pub mod wire;

pub use client::{ClientCounters, FciRobot, TorqueConditioning};
pub use error::{ErrorNames, FciError};
pub use server::{ArmEvent, ArmServer, ArmStatus, Measured, Setpoint};
pub use urdf::{VELOCITY_LIMIT_CONSTANTS, libfranka_urdf};
pub use wire::{COMMAND_PORT, ERROR_NAMES, RobotCommand, RobotState, VERSION};
