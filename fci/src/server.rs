//! `ArmServer`: the robot side of FCI v10 for one simulated arm. The caller owns the clock and the
//! physics: each 1 ms tick it calls `poll` (TCP), `publish` (send the measured state), then
//! `receive`/`receive_until` (the command answering it), and applies `setpoint()`.
//!
//! Supported motions: torque (`Move{ExternalController, None}`), and joint position / joint
//! velocity under the internal joint impedance controller (what franky's `JointMotion` uses).
//! Cartesian motions and torque plus motion generator are rejected with
//! `CommandNotPossibleRejected`. A reflex survives a reconnect until `AutomaticErrorRecovery`.
#![allow(non_snake_case)] // field names follow libfranka (tau_J, O_T_EE, ...)

use std::collections::VecDeque;
use std::io::{self, ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::time::Instant;

use crate::wire::*;

/// Consecutive lost commands that trigger `communication_constraints_violation`.
pub const MAX_LOST_COMMANDS: u32 = 20;
/// States at the start of a motion during which a missing command is not counted, unless the
/// client already sent one (libfranka's first command comes 2–3 states after the mode switch).
pub const START_GRACE_TICKS: u32 = 100;
/// The tick length assumed for derived rates (s).
pub const DT: f64 = 0.001;
const MAX_TCP_MESSAGE: usize = 64 * 1024;

/// The caller's physics for one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// Joint positions (rad).
    pub q: [f64; 7],
    /// Joint velocities (rad/s).
    pub dq: [f64; 7],
    /// Measured joint torques (Nm).
    pub tau_J: [f64; 7],
    /// Torque derivative (Nm/s).
    pub dtau_J: [f64; 7],
    /// End-effector pose in the base frame, 4×4 column-major (m).
    pub O_T_EE: [f64; 16],
    /// Elbow configuration.
    pub elbow: [f64; 2],
    /// External wrench in the base frame (N, Nm).
    pub O_F_ext_hat_K: [f64; 6],
    /// External wrench in the stiffness frame (N, Nm).
    pub K_F_ext_hat_K: [f64; 6],
    /// External torque estimate (Nm).
    pub tau_ext_hat_filtered: [f64; 7],
    /// Motor-side positions (rad); `None` means equal to `q`.
    pub theta: Option<[f64; 7]>,
    /// Motor-side velocities (rad/s); `None` means equal to `dq`.
    pub dtheta: Option<[f64; 7]>,
}

impl Default for Measured {
    fn default() -> Self {
        Measured {
            q: [0.0; 7],
            dq: [0.0; 7],
            tau_J: [0.0; 7],
            dtau_J: [0.0; 7],
            O_T_EE: IDENTITY,
            elbow: [0.0; 2],
            O_F_ext_hat_K: [0.0; 6],
            K_F_ext_hat_K: [0.0; 6],
            tau_ext_hat_filtered: [0.0; 7],
            theta: None,
            dtheta: None,
        }
    }
}

/// What the arm should do now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Setpoint {
    /// No motion: hold position (brakes).
    Idle,
    /// Apply these joint torques on top of gravity compensation (Nm).
    Torque {
        /// Torques (Nm).
        tau: [f64; 7],
    },
    /// Track these joint positions with the joint impedance controller (rad).
    JointPosition {
        /// Positions (rad).
        q: [f64; 7],
    },
    /// Track these joint velocities (rad/s).
    JointVelocity {
        /// Velocities (rad/s).
        dq: [f64; 7],
    },
    /// Stopped by a reflex: hold (brakes) until error recovery.
    Reflex,
}

/// Something that happened on the command channel, for logging.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArmEvent {
    /// A client completed Connect.
    Connected(SocketAddr),
    /// A client was turned away (second client, or wrong version `u16`).
    Refused(SocketAddr, Option<u16>),
    /// The client's TCP connection closed.
    Disconnected(SocketAddr),
    /// A Move was accepted.
    MoveStarted(MoveControllerMode, MoveMotionGeneratorMode),
    /// A Move was rejected with this status.
    MoveRejected(MoveStatus),
    /// A motion ended; this is its final Move status.
    MotionEnded(MoveStatus),
    /// StopMove received.
    StopMove,
    /// A reflex was triggered; index into `ERROR_NAMES`.
    Reflex(usize),
    /// AutomaticErrorRecovery cleared the errors.
    Recovered,
}

/// Counters and modes, for monitoring.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmStatus {
    /// Whether a client completed Connect.
    pub connected: bool,
    /// Robot mode shown in the state.
    pub robot_mode: RobotMode,
    /// Motion generator mode shown in the state.
    pub motion_generator_mode: MotionGeneratorMode,
    /// Controller mode shown in the state.
    pub controller_mode: ControllerMode,
    /// `message_id` of the last published state.
    pub message_id: u64,
    /// States sent on this connection.
    pub states_sent: u64,
    /// On-time commands applied on this connection.
    pub commands_received: u64,
    /// Commands that arrived after a newer state was published (dropped).
    pub commands_late: u64,
    /// States during a motion with no on-time command, in a row.
    pub lost_in_a_row: u32,
    /// States during a motion with no on-time command, total.
    pub lost_total: u64,
    /// Fraction of the last 100 motion ticks with an on-time command.
    pub success_rate: f64,
    /// Errors that caused the last reflex.
    pub reflex_reason: [bool; ERROR_COUNT],
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Torque,
    JointPosition,
    JointVelocity,
}

struct Motion {
    move_id: u32,
    kind: Kind,
    armed: bool,
    ticks: u32,
}

struct Client {
    stream: TcpStream,
    peer: SocketAddr,
    udp_to: Option<SocketAddr>,
    inbuf: Vec<u8>,
    outbuf: Vec<u8>,
    closing: bool,
}

/// One simulated arm's FCI endpoint: a TCP listener and one UDP socket for states and commands.
pub struct ArmServer {
    listener: TcpListener,
    udp: UdpSocket,
    urdf: String,
    client: Option<Client>,
    state: RobotState,
    tx: [u8; ROBOT_STATE_SIZE],
    rx: [u8; 512],
    answered: bool,
    ignore_upto: u64,
    motion: Option<Motion>,
    setpoint: Setpoint,
    cmd_tau: [f64; 7],
    cmd_q: [f64; 7],
    cmd_dq: [f64; 7],
    cmd_ddq: [f64; 7],
    history: u128,
    history_len: u32,
    status: ArmStatus,
    max_lost: u32,
    collision: CollisionBehavior,
    joint_impedance: [f64; 7],
    cartesian_impedance: [f64; 6],
    events: VecDeque<ArmEvent>,
    /// When the last state went out, and how long its answer took to arrive.
    published_at: Instant,
    round_trip: Option<std::time::Duration>,
}

impl ArmServer {
    /// Listens on `addr` (TCP, non-blocking) and binds one UDP socket on `addr`'s IP, port 0.
    /// `urdf` is served by GetRobotModel; pass it through [`crate::libfranka_urdf`] first.
    pub fn bind(addr: SocketAddr, urdf: String) -> io::Result<ArmServer> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let udp = UdpSocket::bind(SocketAddr::new(addr.ip(), 0))?;
        udp.set_nonblocking(true)?;
        let mut state = RobotState { robot_mode: RobotMode::Idle, ..Default::default() };
        for m in [&mut state.O_T_EE, &mut state.F_T_EE, &mut state.EE_T_K, &mut state.F_T_NE, &mut state.NE_T_EE] {
            *m = IDENTITY;
        }
        Ok(ArmServer {
            listener,
            udp,
            urdf,
            client: None,
            state,
            tx: [0; ROBOT_STATE_SIZE],
            rx: [0; 512],
            answered: false,
            ignore_upto: 0,
            motion: None,
            setpoint: Setpoint::Idle,
            cmd_tau: [0.0; 7],
            cmd_q: [0.0; 7],
            cmd_dq: [0.0; 7],
            cmd_ddq: [0.0; 7],
            history: 0,
            history_len: 0,
            status: ArmStatus {
                connected: false,
                robot_mode: RobotMode::Idle,
                motion_generator_mode: MotionGeneratorMode::Idle,
                controller_mode: ControllerMode::JointImpedance,
                message_id: 0,
                states_sent: 0,
                commands_received: 0,
                commands_late: 0,
                lost_in_a_row: 0,
                lost_total: 0,
                success_rate: 1.0,
                reflex_reason: [false; ERROR_COUNT],
            },
            max_lost: MAX_LOST_COMMANDS,
            collision: CollisionBehavior::default(),
            joint_impedance: [3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0],
            cartesian_impedance: [3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0],
            events: VecDeque::with_capacity(32),
            published_at: Instant::now(),
            round_trip: None,
        })
    }

    /// The TCP listening address.
    pub fn local_addr(&self) -> SocketAddr {
        self.listener.local_addr().unwrap_or_else(|_| SocketAddr::from(([0, 0, 0, 0], 0)))
    }

    /// The UDP socket's address (states are sent from it, commands read on it).
    pub fn udp_local_addr(&self) -> io::Result<SocketAddr> {
        self.udp.local_addr()
    }

    /// Whether a client completed Connect and states are streaming.
    pub fn connected(&self) -> bool {
        self.client.as_ref().is_some_and(|c| c.udp_to.is_some() && !c.closing)
    }

    /// What the arm should do now (the last applied command is held when a packet is lost).
    pub fn setpoint(&self) -> Setpoint {
        self.setpoint
    }

    /// Whether a motion is running and the answer to the last state has not arrived yet.
    pub fn awaiting_command(&self) -> bool {
        self.motion.is_some() && !self.answered && self.connected()
    }

    /// Modes and counters.
    pub fn status(&self) -> ArmStatus {
        let mut s = self.status;
        s.connected = self.connected();
        s.robot_mode = self.state.robot_mode;
        s.motion_generator_mode = self.state.motion_generator_mode;
        s.controller_mode = self.state.controller_mode;
        s.reflex_reason = self.state.reflex_reason;
        s
    }

    /// Changes how many lost commands in a row trigger the communication reflex (default
    /// `MAX_LOST_COMMANDS` = 20, the real robot's rule; a simulator running slower than real
    /// time may want more).
    pub fn set_max_lost_commands(&mut self, n: u32) {
        self.max_lost = n.max(1);
    }

    /// The last SetCollisionBehavior thresholds (zeros until set).
    pub fn collision_thresholds(&self) -> &CollisionBehavior {
        &self.collision
    }

    /// The joint impedance K_theta (Nm/rad) for the caller's joint-position controller.
    pub fn joint_impedance(&self) -> [f64; 7] {
        self.joint_impedance
    }

    /// The Cartesian impedance K_x (N/m, Nm/rad) last set.
    pub fn cartesian_impedance(&self) -> [f64; 6] {
        self.cartesian_impedance
    }

    /// The next command-channel event, if any (at most 32 are kept).
    pub fn take_event(&mut self) -> Option<ArmEvent> {
        self.events.pop_front()
    }

    fn event(&mut self, e: ArmEvent) {
        if self.events.len() == self.events.capacity() {
            self.events.pop_front();
        }
        self.events.push_back(e);
    }

    /// Non-blocking TCP work: accept, read and answer requests, notice a closed connection.
    pub fn poll(&mut self) {
        while let Ok((stream, peer)) = self.listener.accept() {
            if self.client.is_some() {
                let _ = stream.shutdown(std::net::Shutdown::Both);
                self.event(ArmEvent::Refused(peer, None));
                continue;
            }
            if stream.set_nonblocking(true).is_err() {
                continue;
            }
            let _ = stream.set_nodelay(true);
            let (inbuf, outbuf) = (Vec::with_capacity(4096), Vec::with_capacity(16 * 1024));
            self.client = Some(Client { stream, peer, udp_to: None, inbuf, outbuf, closing: false });
        }
        let Some(c) = self.client.as_mut() else { return };
        let mut chunk = [0u8; 2048];
        let mut alive = !c.closing;
        while alive {
            match c.stream.read(&mut chunk) {
                Ok(0) => alive = false,
                Ok(n) => c.inbuf.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => alive = false,
            }
        }
        let mut inbuf = std::mem::take(&mut c.inbuf);
        let mut used = 0;
        while alive {
            let Some(h) = Header::decode(&inbuf[used..]) else { break };
            let size = h.size as usize;
            if !(HEADER_SIZE..=MAX_TCP_MESSAGE).contains(&size) {
                alive = false;
                break;
            }
            if inbuf.len() - used < size {
                break;
            }
            alive = self.handle(h, &inbuf[used + HEADER_SIZE..used + size]);
            used += size;
        }
        inbuf.drain(..used);
        if let Some(c) = self.client.as_mut() {
            c.inbuf = inbuf;
            while alive && !c.outbuf.is_empty() {
                match c.stream.write(&c.outbuf) {
                    Ok(0) => alive = false,
                    Ok(n) => drop(c.outbuf.drain(..n)),
                    Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                    Err(e) if e.kind() == ErrorKind::Interrupted => {}
                    Err(_) => alive = false,
                }
            }
            if !alive || (c.closing && c.outbuf.is_empty()) {
                self.disconnect();
            }
        }
    }

    fn disconnect(&mut self) {
        if let Some(c) = self.client.take()
            && c.udp_to.is_some()
        {
            self.event(ArmEvent::Disconnected(c.peer));
        }
        self.motion = None;
        self.state.motion_generator_mode = MotionGeneratorMode::Idle;
        self.state.controller_mode = ControllerMode::JointImpedance;
        if self.state.robot_mode != RobotMode::Reflex {
            self.state.robot_mode = RobotMode::Idle;
            self.setpoint = Setpoint::Idle;
        }
    }

    fn reply(&mut self, command: Command, id: u32, payload: &[u8]) {
        if let Some(c) = self.client.as_mut() {
            let size = (HEADER_SIZE + payload.len()) as u32;
            c.outbuf.extend_from_slice(&Header { command: command as u32, command_id: id, size }.encode());
            c.outbuf.extend_from_slice(payload);
        }
    }

    /// Handles one request; returns false if the connection must be closed.
    fn handle(&mut self, h: Header, payload: &[u8]) -> bool {
        let Some(cmd) = Command::from_raw(h.command) else { return false };
        let connected = self.client.as_ref().is_some_and(|c| c.udp_to.is_some());
        let moving = self.motion.is_some();
        let id = h.command_id;
        match cmd {
            Command::Connect => {
                let (Some(req), Some(c)) = (ConnectRequest::decode(payload), self.client.as_mut()) else {
                    return false;
                };
                if connected {
                    return false;
                }
                let peer = c.peer;
                if req.version != VERSION {
                    c.closing = true;
                    self.reply(cmd, id, &ConnectResponse { status: 1, version: VERSION }.encode());
                    self.event(ArmEvent::Refused(peer, Some(req.version)));
                    return true;
                }
                c.udp_to = Some(SocketAddr::new(peer.ip(), req.udp_port));
                self.reset_connection();
                self.reply(cmd, id, &ConnectResponse { status: 0, version: VERSION }.encode());
                self.event(ArmEvent::Connected(peer));
            }
            _ if !connected => return false,
            Command::Move => self.start_motion(id, payload),
            Command::StopMove => {
                self.reply(cmd, id, &[0]);
                self.event(ArmEvent::StopMove);
                self.end_motion(MoveStatus::Preempted);
            }
            Command::AutomaticErrorRecovery => {
                if moving {
                    return self.reply_status(cmd, id, 1);
                }
                self.state.errors = [false; ERROR_COUNT];
                self.state.robot_mode = RobotMode::Idle;
                self.setpoint = Setpoint::Idle;
                self.reply(cmd, id, &[0]);
                self.event(ArmEvent::Recovered);
            }
            Command::GetRobotModel => {
                let mut msg = Vec::with_capacity(1 + self.urdf.len());
                msg.push(0);
                msg.extend_from_slice(self.urdf.as_bytes());
                self.reply(cmd, id, &msg);
            }
            _ if moving => return self.reply_status(cmd, id, 1),
            _ => {
                let status = if self.set(cmd, payload) { 0 } else { 2 };
                self.reply(cmd, id, &[status]);
            }
        }
        true
    }

    fn reply_status(&mut self, cmd: Command, id: u32, status: u8) -> bool {
        self.reply(cmd, id, &[status]);
        true
    }

    /// Stores a setter's values; false if the payload has the wrong size.
    fn set(&mut self, cmd: Command, p: &[u8]) -> bool {
        let f = |i: usize| p.get(i * 8..i * 8 + 8).map_or(0.0, |b| f64::from_le_bytes(b.try_into().unwrap_or([0; 8])));
        let expected = match cmd {
            Command::SetCollisionBehavior => COLLISION_BEHAVIOR_SIZE,
            Command::SetJointImpedance => 56,
            Command::SetCartesianImpedance => 48,
            Command::SetGuidingMode => 7,
            Command::SetEEToK | Command::SetNEToEE => 128,
            Command::SetLoad => 104,
            _ => return false,
        };
        if p.len() != expected {
            return false;
        }
        let s = &mut self.state;
        match cmd {
            Command::SetCollisionBehavior => match CollisionBehavior::decode(p) {
                Ok(c) => self.collision = c,
                Err(_) => return false,
            },
            Command::SetJointImpedance => self.joint_impedance = std::array::from_fn(f),
            Command::SetCartesianImpedance => self.cartesian_impedance = std::array::from_fn(f),
            Command::SetEEToK => s.EE_T_K = std::array::from_fn(f),
            Command::SetNEToEE => {
                s.NE_T_EE = std::array::from_fn(f);
                s.F_T_EE = s.NE_T_EE; // F_T_NE is the identity: no hand attached.
            }
            Command::SetLoad => {
                s.m_load = f(0);
                s.F_x_Cload = std::array::from_fn(|i| f(1 + i));
                s.I_load = std::array::from_fn(|i| f(4 + i));
            }
            _ => {}
        }
        true
    }

    fn reset_connection(&mut self) {
        self.state.message_id = 0;
        self.answered = false;
        self.ignore_upto = 0;
        self.motion = None;
        self.history = 0;
        self.history_len = 0;
        let s = &mut self.status;
        (s.states_sent, s.commands_received, s.commands_late, s.lost_in_a_row, s.lost_total) = (0, 0, 0, 0, 0);
    }

    fn start_motion(&mut self, id: u32, payload: &[u8]) {
        use MoveControllerMode as C;
        use MoveMotionGeneratorMode as G;
        let (status, kind) = match MoveRequest::decode(payload) {
            Err(_) => (MoveStatus::InvalidArgumentRejected, None),
            Ok(_) if self.state.robot_mode == RobotMode::Reflex => (MoveStatus::CommandNotPossibleRejected, None),
            Ok(r) => match (r.controller_mode, r.motion_generator_mode) {
                (C::ExternalController, G::None) => (MoveStatus::MotionStarted, Some((r, Kind::Torque))),
                (C::ExternalController, _) => (MoveStatus::CommandNotPossibleRejected, None),
                (_, G::JointPosition) => (MoveStatus::MotionStarted, Some((r, Kind::JointPosition))),
                (_, G::JointVelocity) => (MoveStatus::MotionStarted, Some((r, Kind::JointVelocity))),
                (_, G::None) => (MoveStatus::InvalidArgumentRejected, None),
                _ => (MoveStatus::CommandNotPossibleRejected, None),
            },
        };
        let Some((req, kind)) = kind else {
            self.reply(Command::Move, id, &[status as u8]);
            return self.event(ArmEvent::MoveRejected(status));
        };
        self.end_motion(MoveStatus::Preempted);
        self.reply(Command::Move, id, &[status as u8]);
        self.motion = Some(Motion { move_id: id, kind, armed: false, ticks: 0 });
        self.state.robot_mode = RobotMode::Move;
        self.state.motion_generator_mode = req.motion_generator_mode.state_mode();
        self.state.controller_mode = req.controller_mode.state_mode();
        self.state.reflex_reason = [false; ERROR_COUNT];
        self.cmd_tau = [0.0; 7];
        self.cmd_q = self.state.q;
        self.cmd_dq = [0.0; 7];
        self.cmd_ddq = [0.0; 7];
        self.setpoint = match kind {
            Kind::Torque => Setpoint::Torque { tau: [0.0; 7] },
            Kind::JointPosition => Setpoint::JointPosition { q: self.cmd_q },
            Kind::JointVelocity => Setpoint::JointVelocity { dq: [0.0; 7] },
        };
        self.history = 0;
        self.history_len = 0;
        self.status.lost_in_a_row = 0;
        self.event(ArmEvent::MoveStarted(req.controller_mode, req.motion_generator_mode));
    }

    /// Ends the running motion (if any) and sends its final Move response.
    fn end_motion(&mut self, status: MoveStatus) {
        let Some(m) = self.motion.take() else { return };
        self.reply(Command::Move, m.move_id, &[status as u8]);
        self.ignore_upto = self.state.message_id;
        self.status.lost_in_a_row = 0;
        self.state.motion_generator_mode = MotionGeneratorMode::Idle;
        self.state.controller_mode = ControllerMode::JointImpedance;
        self.cmd_tau = [0.0; 7];
        self.cmd_dq = [0.0; 7];
        self.cmd_ddq = [0.0; 7];
        if self.state.robot_mode == RobotMode::Reflex {
            self.setpoint = Setpoint::Reflex;
        } else {
            self.state.robot_mode = RobotMode::Idle;
            self.setpoint = Setpoint::Idle;
        }
        self.event(ArmEvent::MotionEnded(status));
    }

    /// Stops the running motion with a reflex the caller's physics detected (a velocity limit, a
    /// collision): `error` indexes [`ERROR_NAMES`]; out of range means `instability_detected`.
    /// The client's final Move response says `ReflexAborted` and the state names the reason
    /// until AutomaticErrorRecovery.
    pub fn trigger_reflex(&mut self, error: usize) {
        self.reflex(if error < ERROR_COUNT { error } else { INSTABILITY_DETECTED });
    }

    /// How long the answer to the last state took from its send to its arrival; taken once.
    pub fn take_round_trip(&mut self) -> Option<std::time::Duration> {
        self.round_trip.take()
    }

    /// Like [`ArmServer::publish`], with the state's `message_id` (the robot's clock, ms) set to
    /// `message_id` when that is ahead of the last one sent: a simulator publishes its own tick,
    /// so that the client's time is the simulation's. A `message_id` not ahead is ignored (the
    /// next one follows the last).
    pub fn publish_at(&mut self, message_id: u64, m: &Measured) -> io::Result<u64> {
        if message_id > self.state.message_id + 1 && self.connected() {
            self.state.message_id = message_id - 1;
        }
        self.publish(m)
    }

    fn reflex(&mut self, error: usize) {
        self.state.errors[error] = true;
        self.state.robot_mode = RobotMode::Reflex;
        self.end_motion(MoveStatus::ReflexAborted);
        self.state.reflex_reason[error] = true;
        self.event(ArmEvent::Reflex(error));
    }

    /// Sends this tick's state (built from `m` plus the server's modes, echo fields and counters)
    /// and returns its `message_id`; returns 0 and sends nothing when no client is connected.
    /// First accounts the previous state: no on-time command during a motion counts as lost, and
    /// `MAX_LOST_COMMANDS` in a row trigger the `communication_constraints_violation` reflex.
    pub fn publish(&mut self, m: &Measured) -> io::Result<u64> {
        self.poll_motion_accounting();
        let Some(to) = self.client.as_ref().and_then(|c| if c.closing { None } else { c.udp_to }) else {
            self.state.q = m.q;
            return Ok(0);
        };
        let s = &mut self.state;
        s.message_id += 1;
        (s.q, s.dq, s.tau_J, s.dtau_J, s.O_T_EE, s.elbow) = (m.q, m.dq, m.tau_J, m.dtau_J, m.O_T_EE, m.elbow);
        (s.O_F_ext_hat_K, s.K_F_ext_hat_K, s.tau_ext_hat_filtered) =
            (m.O_F_ext_hat_K, m.K_F_ext_hat_K, m.tau_ext_hat_filtered);
        s.theta = m.theta.unwrap_or(m.q);
        s.dtheta = m.dtheta.unwrap_or(m.dq);
        let joint_generator = matches!(self.motion, Some(Motion { kind: Kind::JointPosition, .. }));
        s.q_d = if joint_generator { self.cmd_q } else { m.q };
        (s.tau_J_d, s.dq_d, s.ddq_d) = (self.cmd_tau, self.cmd_dq, self.cmd_ddq);
        (s.O_T_EE_d, s.O_T_EE_c) = (m.O_T_EE, m.O_T_EE);
        (s.elbow_d, s.elbow_c) = (m.elbow, m.elbow);
        s.control_command_success_rate = if self.history_len == 0 {
            1.0
        } else {
            (self.history & ((1u128 << self.history_len) - 1)).count_ones() as f64 / self.history_len as f64
        };
        self.status.success_rate = s.control_command_success_rate;
        self.status.message_id = s.message_id;
        s.encode(&mut self.tx);
        self.answered = false;
        self.udp.send_to(&self.tx, to)?;
        self.published_at = Instant::now();
        self.round_trip = None;
        self.status.states_sent += 1;
        Ok(self.state.message_id)
    }

    fn poll_motion_accounting(&mut self) {
        let Some(m) = self.motion.as_mut() else { return };
        if self.state.message_id == 0 {
            return;
        }
        m.ticks += 1;
        let counting = m.armed || m.ticks > START_GRACE_TICKS;
        if counting {
            self.history = (self.history << 1) | self.answered as u128;
            self.history_len = (self.history_len + 1).min(100);
        }
        if self.answered {
            self.status.lost_in_a_row = 0;
        } else if counting {
            self.status.lost_in_a_row += 1;
            self.status.lost_total += 1;
            if self.status.lost_in_a_row >= self.max_lost {
                self.reflex(COMMUNICATION_CONSTRAINTS_VIOLATION);
            }
        }
    }

    /// Drains the UDP socket without blocking; returns the new setpoint if the command answering
    /// the last published state arrived in this call. Older commands are counted late and dropped.
    pub fn receive(&mut self) -> Option<Setpoint> {
        let mut result = None;
        for _ in 0..64 {
            match self.udp.recv_from(&mut self.rx) {
                Ok((n, from)) => {
                    if let Some(sp) = self.on_datagram(n, from) {
                        result = Some(sp);
                    }
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(_) => {} // e.g. a stray ICMP error; keep draining
            }
        }
        result
    }

    /// Like `receive`, but waits until the answer to the last state arrives or `deadline` passes
    /// (not at all while no motion runs: no answer is due).
    pub fn receive_until(&mut self, deadline: Instant) -> Option<Setpoint> {
        loop {
            if let Some(sp) = self.receive() {
                return Some(sp);
            }
            let now = Instant::now();
            if !self.awaiting_command() || now >= deadline {
                return None;
            }
            let waited = self.udp.set_nonblocking(false).is_ok()
                && self.udp.set_read_timeout(Some(deadline - now)).is_ok()
                && self.udp.peek_from(&mut self.rx[..1]).is_ok();
            let _ = self.udp.set_nonblocking(true);
            if !waited && Instant::now() < deadline {
                std::thread::sleep(deadline - Instant::now());
            }
        }
    }

    fn on_datagram(&mut self, n: usize, from: SocketAddr) -> Option<Setpoint> {
        let peer = self.client.as_ref()?.peer.ip();
        if n != ROBOT_COMMAND_SIZE || from.ip() != peer {
            return None;
        }
        let cmd = RobotCommand::decode(&self.rx[..n]).ok()?;
        let kind = self.motion.as_ref()?.kind;
        if cmd.message_id <= self.ignore_upto {
            return None;
        }
        if cmd.message_id != self.state.message_id || self.answered {
            self.status.commands_late += (cmd.message_id < self.state.message_id) as u64;
            return None;
        }
        self.answered = true;
        self.round_trip = Some(self.published_at.elapsed());
        self.status.commands_received += 1;
        if let Some(m) = self.motion.as_mut() {
            m.armed = true;
        }
        let (values, finished) = match kind {
            Kind::Torque => (&cmd.tau_J_d, cmd.torque_command_finished),
            Kind::JointPosition => (&cmd.q_c, cmd.motion_generation_finished),
            Kind::JointVelocity => (&cmd.dq_c, cmd.motion_generation_finished),
        };
        if values.iter().any(|v| !v.is_finite()) {
            self.end_motion(MoveStatus::InputErrorAborted);
            return Some(self.setpoint);
        }
        match kind {
            Kind::Torque => {
                self.cmd_tau = cmd.tau_J_d;
                self.setpoint = Setpoint::Torque { tau: cmd.tau_J_d };
            }
            Kind::JointPosition => {
                let dq: [f64; 7] = std::array::from_fn(|i| (cmd.q_c[i] - self.cmd_q[i]) / DT);
                self.cmd_ddq = std::array::from_fn(|i| (dq[i] - self.cmd_dq[i]) / DT);
                (self.cmd_q, self.cmd_dq) = (cmd.q_c, dq);
                self.setpoint = Setpoint::JointPosition { q: cmd.q_c };
            }
            Kind::JointVelocity => {
                self.cmd_ddq = std::array::from_fn(|i| (cmd.dq_c[i] - self.cmd_dq[i]) / DT);
                self.cmd_dq = cmd.dq_c;
                self.setpoint = Setpoint::JointVelocity { dq: cmd.dq_c };
            }
        }
        if finished {
            // The last command applies to this tick; the arm then holds where it is.
            let last = self.setpoint;
            self.end_motion(MoveStatus::Success);
            return Some(last);
        }
        Some(self.setpoint)
    }
}
