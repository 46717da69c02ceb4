//! `FciRobot`: drives one arm (a real FR3 on server version 10, or an [`crate::ArmServer`]) with
//! joint torques at 1 kHz, following the same algorithm as libfranka: each received state is
//! answered by exactly one command carrying its `message_id`; the client is paced by the robot.

use std::io::{self, ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::time::{Duration, Instant};

use crate::FciError;
use crate::wire::*;

/// The UDP timeout libfranka uses for states during start and finish (s).
const STATE_TIMEOUT: Duration = Duration::from_secs(1);

/// What libfranka does to a torque before it sends it (`franka::Robot::control`'s
/// `cutoff_frequency` and `limit_rate`), in its order: a first-order low-pass against the last
/// commanded torque the robot reports (`tau_J_d`), then the torque rate limited to 1000 Nm/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorqueConditioning {
    /// Low-pass cut-off, Hz; 1000 or more: off (libfranka: `kMaxCutoffFrequency`). libfranka's
    /// default: 100.
    pub cutoff_hz: f64,
    /// Limit the torque's rate of change to 1000 Nm/s (libfranka: `kMaxTorqueRate`).
    pub limit_rate: bool,
}

impl TorqueConditioning {
    /// Neither: the torque is sent as given.
    pub const OFF: TorqueConditioning = TorqueConditioning { cutoff_hz: 1000.0, limit_rate: false };

    /// `tau` conditioned against the last commanded torque `last`, for a 1 ms tick.
    pub fn apply(&self, tau: &[f64; 7], last: &[f64; 7]) -> [f64; 7] {
        const DT: f64 = 1e-3;
        const MAX_TORQUE_RATE: f64 = 1000.0;
        let mut out = *tau;
        if self.cutoff_hz < 1000.0 {
            let gain = DT / (DT + 1.0 / (2.0 * std::f64::consts::PI * self.cutoff_hz));
            for (o, l) in out.iter_mut().zip(last) {
                *o = gain * *o + (1.0 - gain) * l;
            }
        }
        if self.limit_rate {
            for (o, l) in out.iter_mut().zip(last) {
                *o = o.clamp(l - MAX_TORQUE_RATE * DT, l + MAX_TORQUE_RATE * DT);
            }
        }
        out
    }
}

/// Real-time channel counters of one connection.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClientCounters {
    /// RobotCommand datagrams sent.
    pub commands_sent: u64,
    /// RobotState datagrams accepted (each newer than the one before).
    pub states_received: u64,
    /// States never processed: gaps in `message_id` between accepted states.
    pub states_skipped: u64,
}

/// A connection to one arm's FCI endpoint.
pub struct FciRobot {
    peer: SocketAddr,
    tcp: TcpStream,
    tcp_timeout: Duration,
    udp: UdpSocket,
    robot_udp: SocketAddr,
    next_id: u32,
    server_version: u16,
    state: RobotState,
    rx: [u8; 2048],
    best: [u8; ROBOT_STATE_SIZE],
    tx: [u8; ROBOT_COMMAND_SIZE],
    motion: Option<u32>,
    move_final: Option<(u32, u8)>,
    counters: ClientCounters,
    conditioning: TorqueConditioning,
}

impl FciRobot {
    /// Connects to the arm's command port `addr` (usually `ip:1337`): TCP connect within
    /// `timeout`, UDP bind on the local IP toward the robot, Connect (version 10), and waits up
    /// to 1 s for the first state. `timeout` also bounds each TCP response.
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<FciRobot, FciError> {
        let io = |what: &'static str| move |source| FciError::Io { what, peer: addr, source };
        let tcp = TcpStream::connect_timeout(&addr, timeout).map_err(io("TCP connect"))?;
        tcp.set_nodelay(true).map_err(io("TCP setup"))?;
        tcp.set_read_timeout(Some(timeout)).map_err(io("TCP setup"))?;
        let local_ip = tcp.local_addr().map_err(io("TCP setup"))?.ip();
        let udp = UdpSocket::bind(SocketAddr::new(local_ip, 0)).map_err(io("UDP bind"))?;
        udp.set_nonblocking(true).map_err(io("UDP setup"))?;
        let udp_port = udp.local_addr().map_err(io("UDP setup"))?.port();
        let mut robot = FciRobot {
            peer: addr,
            tcp,
            tcp_timeout: timeout,
            udp,
            robot_udp: addr,
            next_id: 0,
            server_version: 0,
            state: RobotState::default(),
            rx: [0; 2048],
            best: [0; ROBOT_STATE_SIZE],
            tx: [0; ROBOT_COMMAND_SIZE],
            motion: None,
            move_final: None,
            counters: ClientCounters::default(),
            conditioning: TorqueConditioning::OFF,
        };
        let p = robot.request(Command::Connect, &ConnectRequest { version: VERSION, udp_port }.encode())?;
        let resp = ConnectResponse::decode(&p).ok_or(FciError::WrongSize {
            what: "Connect response payload",
            expected: 3,
            got: p.len(),
        })?;
        match resp.status {
            0 => robot.server_version = resp.version,
            1 => return Err(FciError::IncompatibleVersion { peer: addr, server: resp.version, client: VERSION }),
            s => return Err(FciError::Protocol(format!("Connect response has undefined status {s}"))),
        }
        robot.wait_state(STATE_TIMEOUT)?;
        Ok(robot)
    }

    /// The protocol version the robot reported in its Connect response.
    pub fn server_version(&self) -> u16 {
        self.server_version
    }

    /// The last accepted state.
    pub fn state(&self) -> &RobotState {
        &self.state
    }

    /// Sets what is done to each torque before it is sent (default: nothing; libfranka's
    /// default is a 100 Hz low-pass without the rate limit).
    pub fn set_conditioning(&mut self, c: TorqueConditioning) {
        self.conditioning = c;
    }

    /// Real-time counters.
    pub fn counters(&self) -> ClientCounters {
        self.counters
    }

    /// The client's UDP socket (for its address, raw fd, socket options).
    pub fn udp_socket(&self) -> &UdpSocket {
        &self.udp
    }

    /// The client's UDP address.
    pub fn udp_local_addr(&self) -> io::Result<SocketAddr> {
        self.udp.local_addr()
    }

    fn io_err(&self, what: &'static str) -> impl Fn(io::Error) -> FciError + use<> {
        let peer = self.peer;
        let after = self.tcp_timeout;
        move |source| match source.kind() {
            ErrorKind::WouldBlock | ErrorKind::TimedOut => FciError::Timeout { what, peer, after },
            ErrorKind::UnexpectedEof => FciError::ConnectionClosed { peer },
            _ => FciError::Io { what, peer, source },
        }
    }

    /// Sends one request and returns its response payload.
    fn request(&mut self, command: Command, payload: &[u8]) -> Result<Vec<u8>, FciError> {
        let id = self.send_request(command, payload)?;
        self.await_response(id)
    }

    fn send_request(&mut self, command: Command, payload: &[u8]) -> Result<u32, FciError> {
        let id = self.next_id;
        self.next_id += 1;
        let size = (HEADER_SIZE + payload.len()) as u32;
        let mut msg = Vec::with_capacity(size as usize);
        msg.extend_from_slice(&Header { command: command as u32, command_id: id, size }.encode());
        msg.extend_from_slice(payload);
        self.tcp.write_all(&msg).map_err(self.io_err("TCP send"))?;
        Ok(id)
    }

    fn read_message(&mut self) -> Result<(Header, Vec<u8>), FciError> {
        let mut head = [0u8; HEADER_SIZE];
        self.tcp.read_exact(&mut head).map_err(self.io_err("TCP response"))?;
        let h = Header::decode(&head).ok_or_else(|| FciError::Protocol("short TCP header".into()))?;
        if (h.size as usize) < HEADER_SIZE || h.size > 1 << 24 {
            return Err(FciError::Protocol(format!("TCP message with impossible size {}", h.size)));
        }
        let mut payload = vec![0u8; h.size as usize - HEADER_SIZE];
        self.tcp.read_exact(&mut payload).map_err(self.io_err("TCP response"))?;
        Ok((h, payload))
    }

    /// Reads responses until the one for `id`; a Move response for another id is kept.
    fn await_response(&mut self, id: u32) -> Result<Vec<u8>, FciError> {
        loop {
            let (h, p) = self.read_message()?;
            if h.command_id == id {
                return Ok(p);
            }
            if h.command == Command::Move as u32 {
                self.move_final = Some((h.command_id, p.first().copied().unwrap_or(u8::MAX)));
            }
        }
    }

    /// Sends a command whose response is a single status byte; non-zero becomes `Rejected`.
    fn simple(&mut self, command: Command, payload: &[u8], name: &'static str) -> Result<u8, FciError> {
        let p = self.request(command, payload)?;
        match p.first() {
            Some(0) => Ok(0),
            Some(&s) => Err(FciError::Rejected { command: name, status: status_name(command, s) }),
            None => Err(FciError::WrongSize { what: "status response payload", expected: 1, got: 0 }),
        }
    }

    /// GetRobotModel: the robot's URDF.
    pub fn robot_model(&mut self) -> Result<String, FciError> {
        let mut p = self.request(Command::GetRobotModel, &[])?;
        match p.first() {
            Some(0) => String::from_utf8(p.split_off(1))
                .map_err(|_| FciError::Protocol("GetRobotModel returned a URDF that is not UTF-8".into())),
            Some(&s) => {
                Err(FciError::Rejected { command: "Get Robot Model", status: status_name(Command::GetRobotModel, s) })
            }
            None => Err(FciError::WrongSize { what: "Get Robot Model response payload", expected: 1, got: 0 }),
        }
    }

    /// SetCollisionBehavior with the same thresholds for acceleration and nominal phases:
    /// torques per joint (Nm), forces/torques per Cartesian axis (N, Nm).
    pub fn set_collision_behavior(
        &mut self,
        lower_torque: [f64; 7],
        upper_torque: [f64; 7],
        lower_force: [f64; 6],
        upper_force: [f64; 6],
    ) -> Result<(), FciError> {
        let c = CollisionBehavior {
            lower_torque_acceleration: lower_torque,
            upper_torque_acceleration: upper_torque,
            lower_torque_nominal: lower_torque,
            upper_torque_nominal: upper_torque,
            lower_force_acceleration: lower_force,
            upper_force_acceleration: upper_force,
            lower_force_nominal: lower_force,
            upper_force_nominal: upper_force,
        };
        let mut buf = [0u8; COLLISION_BEHAVIOR_SIZE];
        c.encode(&mut buf);
        self.simple(Command::SetCollisionBehavior, &buf, "Set Collision Behavior").map(drop)
    }

    /// SetJointImpedance: stiffness of the internal joint controller (Nm/rad).
    pub fn set_joint_impedance(&mut self, k_theta: [f64; 7]) -> Result<(), FciError> {
        let mut buf = [0u8; 56];
        for (dst, k) in buf.chunks_exact_mut(8).zip(k_theta) {
            dst.copy_from_slice(&k.to_le_bytes());
        }
        self.simple(Command::SetJointImpedance, &buf, "Set Joint Impedance").map(drop)
    }

    /// AutomaticErrorRecovery: clears a reflex.
    pub fn automatic_error_recovery(&mut self) -> Result<(), FciError> {
        self.simple(Command::AutomaticErrorRecovery, &[], "Automatic Error Recovery").map(drop)
    }

    /// Waits for a state newer than the current one: drains the socket keeping the newest, then
    /// blocks up to `timeout`. Does not allocate.
    fn wait_state(&mut self, timeout: Duration) -> Result<(), FciError> {
        let deadline = Instant::now() + timeout;
        let last = self.state.message_id;
        let mut best = last;
        loop {
            loop {
                match self.udp.recv_from(&mut self.rx) {
                    Ok((n, from)) => {
                        if n != ROBOT_STATE_SIZE {
                            return Err(FciError::WrongSize {
                                what: "RobotState datagram",
                                expected: ROBOT_STATE_SIZE,
                                got: n,
                            });
                        }
                        let id = state_message_id(&self.rx).unwrap_or(0);
                        if id > best {
                            best = id;
                            self.best.copy_from_slice(&self.rx[..n]);
                            self.robot_udp = from;
                        }
                    }
                    Err(e) if e.kind() == ErrorKind::Interrupted => {}
                    Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                    Err(e) => return Err((self.io_err("UDP receive"))(e)),
                }
            }
            if best > last {
                break;
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(FciError::Timeout { what: "robot state", peer: self.peer, after: timeout });
            }
            let r = self
                .udp
                .set_nonblocking(false)
                .and_then(|_| self.udp.set_read_timeout(Some(deadline - now)))
                .and_then(|_| self.udp.peek_from(&mut self.rx[..1]));
            let _ = self.udp.set_nonblocking(true);
            match r {
                Err(e) if !matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {
                    return Err((self.io_err("UDP receive"))(e));
                }
                _ => {}
            }
        }
        self.state = RobotState::decode(&self.best)?;
        self.counters.states_received += 1;
        if last != 0 {
            self.counters.states_skipped += best - last - 1;
        }
        Ok(())
    }

    fn torque_modes(&self) -> bool {
        let s = &self.state;
        s.robot_mode == RobotMode::Move
            && s.controller_mode == ControllerMode::ExternalController
            && s.motion_generator_mode == MotionGeneratorMode::None
    }

    /// The final Move status for `id` (blocks on TCP up to the TCP timeout).
    fn final_move_status(&mut self, id: u32) -> Result<u8, FciError> {
        if let Some((mid, status)) = self.move_final
            && mid == id
        {
            self.move_final = None;
            return Ok(status);
        }
        let p = self.await_response(id)?;
        Ok(p.first().copied().unwrap_or(u8::MAX))
    }

    /// Turns a final Move status into the error the motion ended with.
    fn motion_error(&self, status: u8) -> FciError {
        if status == MoveStatus::ReflexAborted as u8 || self.state.robot_mode == RobotMode::Reflex {
            FciError::Reflex {
                reasons: self.state.reflex_reason,
                success_rate: self.state.control_command_success_rate,
            }
        } else {
            FciError::MotionEnded { status: status_name(Command::Move, status) }
        }
    }

    /// Move{ExternalController, None}: waits for `MotionStarted`, then for a state showing the
    /// torque modes (1 s). From then on answer every `next_state` with one `send_torque`.
    pub fn start_torque_control(&mut self) -> Result<(), FciError> {
        let s = &self.state;
        if self.motion.is_some()
            || s.controller_mode == ControllerMode::ExternalController
            || !matches!(s.motion_generator_mode, MotionGeneratorMode::Idle | MotionGeneratorMode::None)
        {
            return Err(FciError::InvalidState("cannot start torque control: a motion is already running"));
        }
        let mut buf = [0u8; MOVE_REQUEST_SIZE];
        MoveRequest::new(MoveControllerMode::ExternalController, MoveMotionGeneratorMode::None).encode(&mut buf);
        let id = self.send_request(Command::Move, &buf)?;
        let first = self.await_response(id)?.first().copied().unwrap_or(u8::MAX);
        if first != MoveStatus::MotionStarted as u8 && first != MoveStatus::Success as u8 {
            return Err(FciError::Rejected { command: "Move", status: status_name(Command::Move, first) });
        }
        self.motion = Some(id);
        let deadline = Instant::now() + STATE_TIMEOUT;
        while !self.torque_modes() {
            self.wait_state(deadline.saturating_duration_since(Instant::now()))?;
            if let Some(status) = self.poll_move_final(id)? {
                self.motion = None;
                return Err(self.motion_error(status));
            }
        }
        Ok(())
    }

    /// A final Move response for `id` if one is already waiting on TCP (non-blocking check).
    fn poll_move_final(&mut self, id: u32) -> Result<Option<u8>, FciError> {
        if let Some((mid, status)) = self.move_final
            && mid == id
        {
            self.move_final = None;
            return Ok(Some(status));
        }
        let _ = self.tcp.set_nonblocking(true);
        let r = self.tcp.peek(&mut [0u8; 1]);
        let _ = self.tcp.set_nonblocking(false);
        match r {
            Ok(0) => Err(FciError::ConnectionClosed { peer: self.peer }),
            Ok(_) => self.final_move_status(id).map(Some),
            Err(_) => Ok(None),
        }
    }

    /// Waits up to `timeout` for the next newer state (skipping any older queued ones). During
    /// a torque motion, a state that left the torque modes ends the motion: the final Move
    /// response is read and `FciError::Reflex` (naming the `reflex_reason` bits) or
    /// `FciError::MotionEnded` is returned.
    pub fn next_state(&mut self, timeout: Duration) -> Result<&RobotState, FciError> {
        self.wait_state(timeout)?;
        if let Some(id) = self.motion
            && !self.torque_modes()
        {
            self.motion = None;
            let status = self.final_move_status(id)?;
            return Err(self.motion_error(status));
        }
        Ok(&self.state)
    }

    fn send_command(&mut self, tau: &[f64; 7], finished: bool) -> Result<(), FciError> {
        let cmd = RobotCommand {
            message_id: self.state.message_id,
            tau_J_d: *tau,
            torque_command_finished: finished,
            ..Default::default()
        };
        cmd.encode(&mut self.tx);
        self.udp.send_to(&self.tx, self.robot_udp).map_err(self.io_err("UDP send"))?;
        self.counters.commands_sent += 1;
        Ok(())
    }

    /// Answers the current state with joint torques (Nm, without gravity), conditioned as
    /// [`FciRobot::set_conditioning`] says. Refuses a NaN or infinite value, naming the joint.
    /// Does not allocate.
    pub fn send_torque(&mut self, tau: &[f64; 7]) -> Result<(), FciError> {
        if self.motion.is_none() {
            return Err(FciError::InvalidState("send_torque needs a running torque motion (start_torque_control)"));
        }
        if let Some((i, &value)) = tau.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(FciError::NonFinite { joint: i + 1, value });
        }
        let tau = self.conditioning.apply(tau, &self.state.tau_J_d);
        self.send_command(&tau, false)
    }

    /// Ends the torque motion: sends `tau_last` with `torque_command_finished` on each new state
    /// until the controller leaves External (1 s), then requires the final Move `Success`.
    pub fn finish(&mut self, tau_last: &[f64; 7]) -> Result<(), FciError> {
        let Some(id) = self.motion else {
            return Err(FciError::InvalidState("finish needs a running torque motion"));
        };
        let tau = if tau_last.iter().all(|v| v.is_finite()) { *tau_last } else { [0.0; 7] };
        let tau = self.conditioning.apply(&tau, &self.state.tau_J_d);
        let deadline = Instant::now() + STATE_TIMEOUT;
        while self.state.controller_mode == ControllerMode::ExternalController {
            self.send_command(&tau, true)?;
            self.wait_state(deadline.saturating_duration_since(Instant::now()))?;
        }
        self.motion = None;
        match self.final_move_status(id)? {
            0 => Ok(()),
            s => Err(self.motion_error(s)),
        }
    }

    /// StopMove, best effort: ends a running motion and drops its final Move response.
    pub fn stop(&mut self) {
        if let Ok(id) = self.send_request(Command::StopMove, &[]) {
            let _ = self.await_response(id);
        }
        if let Some(id) = self.motion.take() {
            let _ = self.final_move_status(id);
        }
    }
}

impl Drop for FciRobot {
    fn drop(&mut self) {
        if self.motion.is_some() {
            self.stop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::TorqueConditioning;

    #[test]
    fn conditioning_is_libfrankas_low_pass_then_rate_limit() {
        let last = [0.0; 7];
        assert_eq!(TorqueConditioning::OFF.apply(&[5.0; 7], &last), [5.0; 7]);
        let lp = TorqueConditioning { cutoff_hz: 100.0, limit_rate: false };
        let gain = 1e-3 / (1e-3 + 1.0 / (2.0 * std::f64::consts::PI * 100.0));
        assert!((lp.apply(&[5.0; 7], &last)[0] - 5.0 * gain).abs() < 1e-12);
        let both = TorqueConditioning { cutoff_hz: 100.0, limit_rate: true };
        assert_eq!(both.apply(&[5.0; 7], &last)[3], 1.0, "1000 Nm/s over 1 ms");
        assert_eq!(both.apply(&[-5.0; 7], &[2.0; 7])[6], 1.0);
    }
}
