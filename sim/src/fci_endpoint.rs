//! The simulator's FCI endpoint (`sim --fci`): an arm served over the Franka Control Interface
//! as the robot serves it, so that libfranka (or rt-control's FCI backend) drives the simulated
//! arm through the same TCP and UDP exchange as a real one.
//!
//! Per tick, for each such arm: [`FciArm::poll`] (the TCP requests), [`FciArm::receive_until`]
//! (the command answering the last state, due by the tick boundary), [`FciArm::input`] (what the
//! arm does with it), the physics, then [`FciArm::after_step`] (a stop of the arm becomes the
//! robot's reflex) and [`FciArm::publish`] (the next state, `message_id` = the simulator's tick,
//! so that the client's clock is the simulation's).

use std::net::SocketAddr;
use std::time::Instant;

use avatar_core::histogram::Histogram;
use fci::server::{ArmEvent, ArmServer, Measured, Setpoint};
use fci::wire::{
    CARTESIAN_REFLEX, COMMUNICATION_CONSTRAINTS_VIOLATION, INSTABILITY_DETECTED, JOINT_VELOCITY_VIOLATION,
};
use shm_types::{ARM_DOF, RobotMode, StopReason};

use crate::ArmSim;
use crate::simulator::ArmInput;

/// What the endpoint says while it runs (a client's connection, a motion, a reflex).
#[derive(Debug, Clone, Copy)]
pub struct Event {
    /// The arm's name.
    pub arm: &'static str,
    /// What happened.
    pub event: ArmEvent,
    /// The tick it was noticed on.
    pub tick: u64,
}

impl std::fmt::Display for Event {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (arm, tick) = (self.arm, self.tick);
        match self.event {
            ArmEvent::Connected(a) => write!(f, "tick {tick}: {arm} arm: FCI client {a} connected"),
            ArmEvent::Refused(a, Some(v)) => {
                write!(
                    f,
                    "tick {tick}: {arm} arm: FCI client {a} refused: it speaks version {v}, the robot {}",
                    fci::VERSION
                )
            }
            ArmEvent::Refused(a, None) => {
                write!(f, "tick {tick}: {arm} arm: FCI client {a} refused: another client holds the arm")
            }
            ArmEvent::Disconnected(a) => write!(f, "tick {tick}: {arm} arm: FCI client {a} disconnected"),
            ArmEvent::MoveStarted(c, g) => write!(f, "tick {tick}: {arm} arm: motion started ({c:?}, {g:?})"),
            ArmEvent::MoveRejected(s) => write!(f, "tick {tick}: {arm} arm: motion rejected ({s:?})"),
            ArmEvent::MotionEnded(s) => write!(f, "tick {tick}: {arm} arm: motion ended ({s:?})"),
            ArmEvent::StopMove => write!(f, "tick {tick}: {arm} arm: StopMove"),
            ArmEvent::Reflex(e) => {
                write!(f, "tick {tick}: {arm} arm: reflex {}", fci::ERROR_NAMES.get(e).copied().unwrap_or("unknown"))
            }
            ArmEvent::Recovered => write!(f, "tick {tick}: {arm} arm: automatic error recovery"),
        }
    }
}

/// The reflex a stop of the simulated arm is on FCI (libfranka's error names).
fn reflex_of(reason: StopReason) -> usize {
    match reason {
        StopReason::CommunicationConstraintsViolation => COMMUNICATION_CONSTRAINTS_VIOLATION,
        StopReason::JointVelocityViolation => JOINT_VELOCITY_VIOLATION,
        StopReason::CollisionReflex => CARTESIAN_REFLEX,
        StopReason::None | StopReason::NonFiniteCommand | StopReason::Shutdown | StopReason::SimulationFault => {
            INSTABILITY_DETECTED
        }
    }
}

/// One arm served over FCI.
pub struct FciArm {
    /// Which arm ([`shm_types::DRAWING_ARM`] or [`shm_types::CAMERA_ARM`]).
    pub index: usize,
    /// Its name, for messages.
    pub name: &'static str,
    server: ArmServer,
    /// The command answering the last state arrived this tick.
    fresh: Option<Setpoint>,
    /// The torque this tick's input points at.
    tau: [f64; ARM_DOF],
    was_moving: bool,
    /// The running motion's first command arrived (before it, the arm stays as it was: libfranka
    /// answers the first time a few states after the motion starts).
    armed: bool,
    /// State sent to command arrived, us recorded as ns.
    round_trip: Histogram,
}

impl FciArm {
    /// Serves arm `index` at `addr` (TCP; the UDP socket on the same IP), handing out `urdf` as
    /// the robot model (libfranka's additions made by [`fci::libfranka_urdf`]).
    pub fn bind(index: usize, name: &'static str, addr: SocketAddr, urdf: &str) -> Result<Self, String> {
        let mut server = ArmServer::bind(addr, fci::libfranka_urdf(urdf))
            .map_err(|e| format!("cannot serve the {name} arm over FCI at {addr}: {e}"))?;
        // The simulated arm counts lost commands itself (`[run] max_lost_in_a_row`, as for
        // shared memory) and its stop becomes the robot's reflex here.
        server.set_max_lost_commands(u32::MAX);
        Ok(Self {
            index,
            name,
            server,
            fresh: None,
            tau: [0.0; ARM_DOF],
            was_moving: false,
            armed: false,
            round_trip: Histogram::new(100_000),
        })
    }

    /// The TCP address served.
    pub fn local_addr(&self) -> SocketAddr {
        self.server.local_addr()
    }

    /// The TCP side (connects, requests); the events since the last call go to `note`. A
    /// recovery clears the arm's stop.
    pub fn poll(&mut self, arm: &mut ArmSim, tick: u64, mut note: impl FnMut(Event)) {
        self.server.poll();
        while let Some(event) = self.server.take_event() {
            match event {
                ArmEvent::Recovered => arm.recover(),
                ArmEvent::MoveStarted(..) => self.armed = false,
                _ => {}
            }
            note(Event { arm: self.name, event, tick });
        }
    }

    /// Waits for the command answering the last state until `deadline`.
    pub fn receive_until(&mut self, deadline: Instant) {
        if let Some(sp) = self.server.receive_until(deadline) {
            self.fresh = Some(sp);
        }
        if let Some(rt) = self.server.take_round_trip() {
            self.round_trip.record_ns(rt.as_nanos() as u64);
        }
    }

    /// This tick's input of the arm: a torque motion's fresh command as is (lost: lost, the last
    /// re-used), a joint motion's setpoint through the robot's joint impedance controller (lost:
    /// the last setpoint held, the loss counted), no motion as the end of the session (brakes).
    pub fn input(&mut self, arm: &mut ArmSim) -> ArmInput<'_> {
        let fresh = self.fresh.take().is_some();
        self.armed |= fresh;
        let q: [f64; ARM_DOF] = (*arm.q()).into();
        let k = self.server.joint_impedance();
        match self.server.setpoint() {
            Setpoint::Idle | Setpoint::Reflex => return ArmInput::End,
            _ if !self.armed => return ArmInput::Lost,
            Setpoint::Torque { .. } if !fresh => return ArmInput::Lost,
            Setpoint::Torque { tau } => self.tau = tau,
            Setpoint::JointPosition { q: q_d } => self.tau = arm.joint_impedance_torque(&q_d, &[0.0; ARM_DOF], &k),
            Setpoint::JointVelocity { dq: dq_d } => {
                // Velocity tracking: the position reference is where the velocity takes the arm.
                let q_d: [f64; ARM_DOF] = core::array::from_fn(|i| q[i] + dq_d[i] * fci::server::DT);
                self.tau = arm.joint_impedance_torque(&q_d, &dq_d, &k);
            }
        }
        if fresh { ArmInput::Torque(&self.tau) } else { ArmInput::Held(&self.tau) }
    }

    /// After the physics: an arm that stopped during a motion stops the motion with the reflex.
    pub fn after_step(&mut self, arm: &ArmSim) {
        let moving = arm.mode() == RobotMode::Move;
        if self.was_moving && arm.mode() == RobotMode::Stopped {
            self.server.trigger_reflex(reflex_of(arm.stop_reason()));
        }
        self.was_moving = moving;
    }

    /// Sends the arm's state for `tick` to the client, if one is connected.
    pub fn publish(&mut self, arm: &ArmSim, tick: u64) {
        let s = arm.state();
        let m = Measured {
            q: s.q,
            dq: s.dq,
            tau_J: s.tau_j,
            O_T_EE: arm.o_t_flange(),
            O_F_ext_hat_K: s.o_f_ext_hat_k,
            tau_ext_hat_filtered: s.tau_ext_hat,
            ..Default::default()
        };
        // A send that fails (the client's port gone) is the client's loss; it reconnects.
        let _ = self.server.publish_at(tick, &m);
    }

    /// Whether a motion runs and the answer to the last state is still due.
    pub fn awaiting(&self) -> bool {
        self.server.awaiting_command()
    }

    /// The channel's counters.
    pub fn status(&self) -> fci::ArmStatus {
        self.server.status()
    }

    /// State sent to command arrived, us percentiles.
    pub fn round_trip(&self) -> &Histogram {
        &self.round_trip
    }
}
