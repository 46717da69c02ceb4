//! `FciError`: every way talking FCI can fail, with messages that name what went wrong.

use std::fmt;
use std::io;
use std::net::SocketAddr;
use std::time::Duration;

use crate::wire::{ERROR_COUNT, ERROR_NAMES};

/// An error from the FCI client or from decoding wire data.
#[derive(Debug)]
pub enum FciError {
    /// A socket operation failed; `what` says which one, `peer` is the robot.
    Io {
        /// The operation, e.g. "TCP connect".
        what: &'static str,
        /// The robot's command address.
        peer: SocketAddr,
        /// The OS error.
        source: io::Error,
    },
    /// The robot refused the client's protocol version.
    IncompatibleVersion {
        /// The robot's command address.
        peer: SocketAddr,
        /// The version the robot speaks.
        server: u16,
        /// The version this client speaks.
        client: u16,
    },
    /// Nothing arrived within the allowed time.
    Timeout {
        /// What was awaited, e.g. "robot state".
        what: &'static str,
        /// The robot's command address.
        peer: SocketAddr,
        /// How long was waited.
        after: Duration,
    },
    /// A message did not have the size the protocol requires.
    WrongSize {
        /// The message, e.g. "RobotState datagram".
        what: &'static str,
        /// Required size in bytes.
        expected: usize,
        /// Size received in bytes.
        got: usize,
    },
    /// A message violated the protocol in some other way.
    Protocol(String),
    /// The robot answered a command with a non-success status.
    Rejected {
        /// The command, e.g. "Move".
        command: &'static str,
        /// The status name, e.g. "CommandNotPossibleRejected".
        status: &'static str,
    },
    /// The running motion was aborted by a reflex; `reasons` are the robot's `reflex_reason` bits.
    Reflex {
        /// `reflex_reason` bits in `ERROR_NAMES` order.
        reasons: [bool; ERROR_COUNT],
        /// The robot's `control_command_success_rate` (0..1) at the abort.
        success_rate: f64,
    },
    /// The motion ended for a reason other than a reflex (preempted, aborted, ...).
    MotionEnded {
        /// The final Move status name.
        status: &'static str,
    },
    /// A commanded torque was NaN or infinite and was not sent.
    NonFinite {
        /// Joint number, 1..=7.
        joint: usize,
        /// The offending value (Nm).
        value: f64,
    },
    /// The call does not fit the current state, e.g. `send_torque` with no motion running.
    InvalidState(&'static str),
    /// The robot closed the TCP connection.
    ConnectionClosed {
        /// The robot's command address.
        peer: SocketAddr,
    },
}

/// The names of the set bits of an `errors` or `reflex_reason` field, comma separated, for a
/// message (`format!("{}", ErrorNames(&state.reflex_reason))`; no allocation of its own).
pub struct ErrorNames<'a>(pub &'a [bool; ERROR_COUNT]);

impl fmt::Display for ErrorNames<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_error_names(f, self.0)
    }
}

/// Writes the names of the set bits of `bits`, comma separated.
fn write_error_names(f: &mut fmt::Formatter<'_>, bits: &[bool; ERROR_COUNT]) -> fmt::Result {
    let mut first = true;
    for (name, _) in ERROR_NAMES.iter().zip(bits).filter(|(_, set)| **set) {
        write!(f, "{}{name}", if first { "" } else { ", " })?;
        first = false;
    }
    if first {
        write!(f, "(no reflex_reason bit set)")?;
    }
    Ok(())
}

impl fmt::Display for FciError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FciError::Io { what, peer, source } => write!(f, "{what} with the robot at {peer} failed: {source}"),
            FciError::IncompatibleVersion { peer, server, client } => {
                write!(f, "the robot at {peer} speaks FCI version {server}; this client speaks {client}")
            }
            FciError::Timeout { what, peer, after } => {
                write!(f, "no {what} within {} s from {}", after.as_secs_f64(), peer.ip())
            }
            FciError::WrongSize { what, expected, got } => {
                write!(f, "{what} has {got} bytes; FCI version 10 requires {expected}")
            }
            FciError::Protocol(msg) => write!(f, "FCI protocol error: {msg}"),
            FciError::Rejected { command, status } => write!(f, "{command} command rejected by the robot: {status}"),
            FciError::Reflex { reasons, success_rate } => {
                write!(f, "motion aborted by reflex: ")?;
                write_error_names(f, reasons)?;
                write!(f, " (control_command_success_rate {success_rate:.2})")
            }
            FciError::MotionEnded { status } => write!(f, "the robot ended the motion: {status}"),
            FciError::NonFinite { joint, value } => {
                write!(f, "torque for joint {joint} is {value}; refusing to send a non-finite command")
            }
            FciError::InvalidState(msg) => write!(f, "{msg}"),
            FciError::ConnectionClosed { peer } => write!(f, "the robot at {peer} closed the TCP connection"),
        }
    }
}

impl std::error::Error for FciError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            FciError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}
