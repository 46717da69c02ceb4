//! rt-control's Franka Control Interface backend: an arm with `robot = "fci"` is driven over its
//! own FCI connection ([`fci::FciRobot`], robot server version 10) instead of shared memory.
//!
//! The drawing arm's connection paces the loop, as libfranka's control callback is paced: the
//! loop sleeps in [`FciArms::next_drawing`] until the robot's next state and answers it at once.
//! The camera arm's connection has its own thread, pinned and SCHED_FIFO like the loop: it
//! answers each of its robot's states with the newest torque the loop posted ([`Mailbox`]), and
//! posts the state back, so neither arm's 1 kHz exchange waits on the other's.
//!
//! Before the real-time phase each connection is opened (retried while the robot boots), the
//! robot's model checked against `robot.urdf`, a reflex left from before cleared when
//! `[control] fci_error_recovery` asks for it, and the collision thresholds set; the torque
//! motion starts with the loop ([`FciArms::start`]) and ends with it ([`FciArms::finish`]).

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use avatar_core::rt::{self, RtRequest};
use fci::{FciError, FciRobot};
use robot_model::Model;
use shm_types::{ARM_DOF, ArmState, RobotMode, StopReason};

use crate::mailbox::Mailbox;

/// How long to keep trying to reach a robot that is booting (or a simulator that is starting).
const CONNECT_FOR: Duration = Duration::from_secs(10);
/// How long a robot may stay silent during the motion.
const STATE_TIMEOUT: Duration = Duration::from_secs(3);
/// A joint limit of the robot's model and of `robot.urdf` may differ this much, rad.
const LIMIT_TOLERANCE_RAD: f64 = 1e-3;

/// What opening an arm's connection needs.
#[derive(Debug, Clone)]
pub struct ArmLinkConfig {
    /// "drawing" or "camera".
    pub name: &'static str,
    /// The robot's command address (port 1337).
    pub address: SocketAddr,
    /// Clear a reflex the robot is in with AutomaticErrorRecovery before starting.
    pub error_recovery: bool,
    /// What is done to each torque before it is sent (libfranka's low-pass and rate limit).
    pub conditioning: fci::TorqueConditioning,
}

/// The shm `ArmState` of an FCI state: the same fields rt-control reads from the simulator.
pub fn arm_state(s: &fci::RobotState) -> ArmState {
    use fci::wire::RobotMode as Fm;
    let reflex = s.robot_mode == Fm::Reflex || s.robot_mode == Fm::UserStopped;
    let mode = match s.robot_mode {
        Fm::Move => RobotMode::Move,
        _ if reflex => RobotMode::Stopped,
        _ => RobotMode::Idle,
    };
    let first = s.reflex_reason.iter().position(|b| *b);
    let stop_reason = match first {
        _ if !reflex => StopReason::None,
        Some(fci::wire::COMMUNICATION_CONSTRAINTS_VIOLATION) => StopReason::CommunicationConstraintsViolation,
        Some(fci::wire::JOINT_VELOCITY_VIOLATION) => StopReason::JointVelocityViolation,
        Some(fci::wire::CARTESIAN_REFLEX | fci::wire::JOINT_REFLEX) => StopReason::CollisionReflex,
        _ => StopReason::SimulationFault,
    };
    ArmState {
        q: s.q,
        dq: s.dq,
        tau_j: s.tau_J,
        tau_c: s.tau_J_d,
        tau_ext_hat: s.tau_ext_hat_filtered,
        o_f_ext_hat_k: s.O_F_ext_hat_K,
        control_command_success_rate: s.control_command_success_rate,
        // The robot does not report its lost commands (only their success rate).
        lost_commands: 0,
        consecutive_lost: 0,
        mode: mode as u32,
        stop_reason: stop_reason as u32,
        stop_joint: 0,
        stop_tick: 0,
        stop_value: 0.0,
    }
}

/// Opens one arm's connection and readies it for a torque motion (not yet started).
pub fn open(cfg: &ArmLinkConfig, model: &Model) -> Result<FciRobot, String> {
    let (name, addr) = (cfg.name, cfg.address);
    let t0 = Instant::now();
    let mut robot = loop {
        match FciRobot::connect(addr, Duration::from_secs(1)) {
            Ok(r) => break r,
            Err(e @ FciError::IncompatibleVersion { .. }) => {
                return Err(format!("the {name} arm at {addr}: {e}"));
            }
            Err(e) if t0.elapsed() >= CONNECT_FOR => {
                return Err(format!(
                    "cannot reach the {name} arm's FCI at {addr} within {} s: {e} (robot = \"fci\" in [arms.{name}]: is the robot on with FCI enabled in Desk, or the simulator serving it with [sim] fci = true?)",
                    CONNECT_FOR.as_secs()
                ));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    };
    let urdf = robot.robot_model().map_err(|e| format!("the {name} arm at {addr}: fetching its robot model: {e}"))?;
    check_model(&urdf, model).map_err(|e| format!("the {name} arm at {addr}: {e}"))?;
    if robot.state().robot_mode == fci::wire::RobotMode::Reflex {
        let why = fci::ErrorNames(&robot.state().reflex_reason).to_string();
        if !cfg.error_recovery {
            return Err(format!(
                "the {name} arm at {addr} is stopped by a reflex ({why}); clear it in Desk, or set [control] fci_error_recovery = true to run automatic error recovery"
            ));
        }
        robot.automatic_error_recovery().map_err(|e| format!("the {name} arm at {addr}: error recovery: {e}"))?;
        eprintln!("rt-control: the {name} arm at {addr}: reflex ({why}) cleared by automatic error recovery");
    }
    robot.set_conditioning(cfg.conditioning);
    // Thresholds well above what drawing and the camera arm's moves produce: a contact of the pen
    // (a few N) is the task, not a collision.
    robot
        .set_collision_behavior([40.0; 7], [80.0; 7], [40.0; 6], [80.0; 6])
        .map_err(|e| format!("the {name} arm at {addr}: setting the collision behaviour: {e}"))?;
    Ok(robot)
}

/// The robot's model against `robot.urdf`: seven joints, the same limits.
fn check_model(urdf: &str, ours: &Model) -> Result<(), String> {
    let theirs = Model::from_urdf_str(urdf).map_err(|e| format!("its robot model does not load: {e}"))?;
    if theirs.nv != ARM_DOF {
        return Err(format!("its robot model has {} moving joints, not {ARM_DOF}", theirs.nv));
    }
    for (j, (a, b)) in theirs.position_limits().iter().zip(ours.position_limits()).enumerate() {
        if (a.0 - b.0).abs() > LIMIT_TOLERANCE_RAD || (a.1 - b.1).abs() > LIMIT_TOLERANCE_RAD {
            return Err(format!(
                "joint {} limits [{:.4}, {:.4}] rad in its robot model, [{:.4}, {:.4}] in robot.urdf: robot.urdf is not this robot",
                j + 1,
                a.0,
                a.1,
                b.0,
                b.1
            ));
        }
    }
    Ok(())
}

/// The camera arm's connection on its own thread.
struct CameraThread {
    /// The newest state, posted by the thread.
    state: Arc<Mailbox<ArmState>>,
    seen: u64,
    last: Option<ArmState>,
    /// The newest torque, posted by the loop.
    torque: Arc<Mailbox<[f64; ARM_DOF]>>,
    /// 0 wait, 1 run, 2 finish.
    run: Arc<AtomicU8>,
    failed: Arc<AtomicBool>,
    handle: Option<JoinHandle<Result<fci::ClientCounters, String>>>,
}

impl CameraThread {
    fn spawn(mut robot: FciRobot, name: &'static str, rt_req: RtRequest) -> Result<Self, String> {
        let state = Arc::new(Mailbox::new(ArmState::default()));
        let torque = Arc::new(Mailbox::new([0.0; ARM_DOF]));
        let run = Arc::new(AtomicU8::new(0));
        let failed = Arc::new(AtomicBool::new(false));
        let (s, t, r, f) = (state.clone(), torque.clone(), run.clone(), failed.clone());
        let handle = std::thread::Builder::new()
            .name(format!("fci-{name}"))
            .spawn(move || {
                let report = rt::apply(&RtRequest { lock_memory: false, dma_latency_zero: false, ..rt_req });
                for refused in &report.refused {
                    eprintln!("rt-control: the {name} arm's thread: {refused}");
                }
                let result = serve(&mut robot, &s, &t, &r);
                if result.is_err() {
                    f.store(true, Ordering::Release);
                }
                result.map(|()| robot.counters())
            })
            .map_err(|e| format!("cannot start the {name} arm's thread: {e}"))?;
        Ok(Self { state, seen: 0, last: None, torque, run, failed, handle: Some(handle) })
    }
}

/// The camera arm's thread: waits for the start, then answers every state with the newest torque
/// until told to finish.
fn serve(
    robot: &mut FciRobot,
    state: &Mailbox<ArmState>,
    torque: &Mailbox<[f64; ARM_DOF]>,
    run: &AtomicU8,
) -> Result<(), String> {
    while run.load(Ordering::Acquire) == 0 {
        std::thread::sleep(Duration::from_millis(1));
    }
    if run.load(Ordering::Acquire) == 2 {
        return Ok(());
    }
    robot.start_torque_control().map_err(|e| format!("starting torque control: {e}"))?;
    let (mut tau, mut seen) = ([0.0; ARM_DOF], 0);
    loop {
        if run.load(Ordering::Acquire) == 2 {
            return robot.finish(&tau).map_err(|e| format!("finishing the motion: {e}"));
        }
        match robot.next_state(STATE_TIMEOUT) {
            Ok(s) => state.post(arm_state(s)),
            Err(e) => {
                // The arm stopped (a reflex): post its stopped state for the loop, then end.
                state.post(arm_state(robot.state()));
                return Err(e.to_string());
            }
        }
        if let Some((t, s)) = torque.take_newer(seen) {
            (tau, seen) = (t, s);
        }
        robot.send_torque(&tau).map_err(|e| format!("sending: {e}"))?;
    }
}

/// Why the drawing arm's state did not come.
#[derive(Debug, Clone, Copy)]
pub enum LinkError {
    /// A reflex stopped the motion; its reasons.
    Reflex([bool; fci::wire::ERROR_COUNT]),
    /// The robot went silent or the connection failed.
    Lost,
}

/// The arms rt-control drives over FCI.
pub struct FciArms {
    drawing: Option<(FciRobot, SocketAddr)>,
    camera: Option<CameraThread>,
    /// The drawing arm's last torque sent, to finish with.
    last_tau: [f64; ARM_DOF],
    /// The first error of the drawing arm's exchange, for the summary.
    error: Option<String>,
}

impl FciArms {
    /// Opens the connections of the arms given (either may be absent: that arm stays on shared
    /// memory). `rt_req` is the loop's own pinning and priority, for the camera arm's thread.
    pub fn open(
        drawing: Option<ArmLinkConfig>,
        camera: Option<ArmLinkConfig>,
        model: &Model,
        rt_req: RtRequest,
    ) -> Result<Self, String> {
        let drawing = match drawing {
            Some(c) => Some((open(&c, model)?, c.address)),
            None => None,
        };
        let camera = match camera {
            Some(c) => Some(CameraThread::spawn(open(&c, model)?, c.name, rt_req)?),
            None => None,
        };
        Ok(Self { drawing, camera, last_tau: [0.0; ARM_DOF], error: None })
    }

    /// Whether the drawing arm is on FCI (then it paces the loop).
    pub fn drives_drawing(&self) -> bool {
        self.drawing.is_some()
    }

    /// Starts the torque motions (the loop's first cycle follows).
    pub fn start(&mut self) -> Result<(), String> {
        if let Some(c) = &self.camera {
            c.run.store(1, Ordering::Release);
        }
        if let Some((r, addr)) = &mut self.drawing {
            r.start_torque_control().map_err(|e| format!("the drawing arm at {addr}: starting torque control: {e}"))?;
        }
        Ok(())
    }

    /// Sleeps until the drawing arm's next state; returns it with its robot tick (`message_id`,
    /// the robot's clock in ms). Allocates nothing on success.
    pub fn next_drawing(&mut self) -> Result<(ArmState, u64), LinkError> {
        let Some((r, _)) = &mut self.drawing else { return Err(LinkError::Lost) };
        match r.next_state(STATE_TIMEOUT) {
            Ok(s) => Ok((arm_state(s), s.message_id)),
            Err(e) => {
                let reasons = r.state().reflex_reason;
                let reflex = matches!(e, FciError::Reflex { .. });
                if self.error.is_none() {
                    self.error = Some(format!("the drawing arm: {e}"));
                }
                Err(if reflex { LinkError::Reflex(reasons) } else { LinkError::Lost })
            }
        }
    }

    /// The camera arm's newest state, if it is on FCI and has sent one.
    pub fn camera_state(&mut self) -> Option<ArmState> {
        let c = self.camera.as_mut()?;
        if let Some((s, seq)) = c.state.take_newer(c.seen) {
            c.seen = seq;
            c.last = Some(s);
        }
        c.last
    }

    /// Whether the camera arm's thread ended with an error.
    pub fn camera_failed(&self) -> bool {
        self.camera.as_ref().is_some_and(|c| c.failed.load(Ordering::Acquire))
    }

    /// Sends the drawing arm's torque (answering its last state) and posts the camera arm's.
    pub fn send(&mut self, tau_drawing: &[f64; ARM_DOF], tau_camera: &[f64; ARM_DOF]) {
        if let Some((r, _)) = &mut self.drawing {
            match r.send_torque(tau_drawing) {
                Ok(()) => self.last_tau = *tau_drawing,
                Err(e) if self.error.is_none() => self.error = Some(format!("the drawing arm: {e}")),
                Err(_) => {}
            }
        }
        if let Some(c) = &self.camera {
            c.torque.post(*tau_camera);
        }
    }

    /// Ends the motions as libfranka does when a control loop returns (the last torque with
    /// `torque_command_finished`), the camera arm's thread too; returns what went wrong, if
    /// anything did.
    pub fn finish(&mut self) -> Vec<String> {
        let mut problems: Vec<String> = self.error.take().into_iter().collect();
        if let Some((r, addr)) = &mut self.drawing {
            match r.finish(&self.last_tau) {
                Ok(()) | Err(FciError::InvalidState(_)) => {}
                Err(e) => problems.push(format!("the drawing arm at {addr}: finishing the motion: {e}")),
            }
        }
        if let Some(c) = &mut self.camera {
            c.run.store(2, Ordering::Release);
            match c.handle.take().map(JoinHandle::join) {
                Some(Ok(Ok(_))) | None => {}
                Some(Ok(Err(e))) => problems.push(format!("the camera arm: {e}")),
                Some(Err(_)) => problems.push("the camera arm's thread panicked".into()),
            }
        }
        problems
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robots_model_must_be_robot_urdf() {
        let text = std::fs::read_to_string(robot_model::panda_urdf_path()).unwrap();
        let ours = Model::from_urdf_str(&text).unwrap();
        // What the robot (or the simulator's endpoint) serves: libfranka's additions are fine.
        check_model(&fci::libfranka_urdf(&text), &ours).unwrap();
        let other = text.replacen("lower=\"-1.7628\" upper=\"1.7628\"", "lower=\"-1.7628\" upper=\"1.5\"", 1);
        let e = check_model(&other, &ours).unwrap_err();
        assert!(e.contains("joint 2 limits") && e.contains("robot.urdf is not this robot"), "{e}");
        assert!(check_model("<robot name=\"x\">", &ours).unwrap_err().contains("does not load"));
    }

    #[test]
    fn a_reflex_is_a_stopped_arm_with_its_reason() {
        let mut s = fci::RobotState { robot_mode: fci::wire::RobotMode::Reflex, ..Default::default() };
        s.reflex_reason[fci::wire::JOINT_VELOCITY_VIOLATION] = true;
        let a = arm_state(&s);
        assert_eq!(a.mode, RobotMode::Stopped as u32);
        assert_eq!(a.stop_reason, StopReason::JointVelocityViolation as u32);
        assert_eq!(fci::ErrorNames(&s.reflex_reason).to_string(), "joint_velocity_violation");
        s.robot_mode = fci::wire::RobotMode::Move;
        assert_eq!(arm_state(&s).mode, RobotMode::Move as u32);
        assert_eq!(arm_state(&s).stop_reason, StopReason::None as u32);
    }
}
