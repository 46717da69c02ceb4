//! The simulator: two Panda arms and a sheet of paper, under the same contract as the robot's
//! interface (REFERENCE.md section 4, DESIGN.md "Timing contract").
//!
//! [`Simulator`] is a plain struct: `step(command)` advances one tick. [`process`] wraps it with
//! iceoryx2 (state out each tick, the tick's command in), in lockstep or realtime mode, as the
//! `sim` process.

mod arm;
mod canvas;
mod contract;
pub mod fci_endpoint;
mod pen;
pub mod process;
mod simulator;

pub use arm::{ArmOptions, ArmSim};
pub use canvas::Canvas;
pub use contract::CommandContract;
pub use pen::{Contact, PenContact};
pub use simulator::{ArmInput, SimError, Simulator};
