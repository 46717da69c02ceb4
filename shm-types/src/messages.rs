//! Payload types. Each derives `ZeroCopySend` with a stable `type_name`, so a layout change is a
//! type mismatch at connection time rather than silent garbage; `tests/layout.rs` pins the sizes.

use iceoryx2::prelude::ZeroCopySend;

use crate::{ARM_COUNT, ARM_DOF};

/// Common to every message.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("avatar::Header")]
#[repr(C)]
pub struct Header {
    /// Per-publisher sequence number, starting at 0 and increasing by one per message.
    pub seq: u64,
    /// When the message was written, CLOCK_MONOTONIC, ns. Never used for control in lockstep mode
    /// (simulated time is carried by the tick); it exists for latency measurements and logs.
    pub stamp_ns: u64,
}

/// What an arm is doing, as its robot reports it (after libfranka's `RobotMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum RobotMode {
    /// Brakes hold the arm; no control session is running. Commands start one.
    Idle = 0,
    /// A control session is running: the arm follows the torque commands.
    Move = 1,
    /// The arm stopped with a reason ([`StopReason`]); brakes hold it. Only a restart clears it.
    Stopped = 2,
}

impl RobotMode {
    /// A short, stable name for logs and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Move => "move",
            Self::Stopped => "stopped",
        }
    }

    /// Decodes the wire value; `None` for anything else.
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::Idle),
            1 => Some(Self::Move),
            2 => Some(Self::Stopped),
            _ => None,
        }
    }
}

/// Why an arm stopped (after libfranka's reflex and communication errors).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum StopReason {
    /// Not stopped.
    None = 0,
    /// More than the allowed number of consecutive commands were late or missing
    /// ("communication_constraints_violation").
    CommunicationConstraintsViolation = 1,
    /// A command held a NaN or an infinity.
    NonFiniteCommand = 2,
    /// A joint moved faster than its velocity limit (REFERENCE.md section 2).
    JointVelocityViolation = 3,
    /// The external force at the tool exceeded the collision threshold.
    CollisionReflex = 4,
    /// The simulator was told to stop (end of run or shutdown).
    Shutdown = 5,
    /// The simulated dynamics failed (a mass matrix that is not positive definite).
    SimulationFault = 6,
}

impl StopReason {
    /// Decodes the wire value; `None` for anything else.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::None,
            1 => Self::CommunicationConstraintsViolation,
            2 => Self::NonFiniteCommand,
            3 => Self::JointVelocityViolation,
            4 => Self::CollisionReflex,
            5 => Self::Shutdown,
            6 => Self::SimulationFault,
            _ => return None,
        })
    }

    /// A short, stable name for logs and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::CommunicationConstraintsViolation => "communication_constraints_violation",
            Self::NonFiniteCommand => "non_finite_command",
            Self::JointVelocityViolation => "joint_velocity_violation",
            Self::CollisionReflex => "collision_reflex",
            Self::Shutdown => "shutdown",
            Self::SimulationFault => "simulation_fault",
        }
    }
}

/// One arm's state for one tick, as the robot interface reports it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("avatar::ArmState")]
#[repr(C)]
pub struct ArmState {
    /// Measured joint positions, rad.
    pub q: [f64; ARM_DOF],
    /// Measured joint velocities, rad/s.
    pub dq: [f64; ARM_DOF],
    /// Measured link-side joint torques, Nm: motor torque (command after rate limit and filter,
    /// plus the robot's own gravity compensation) minus joint friction.
    pub tau_j: [f64; ARM_DOF],
    /// The last torque command the robot applied (after saturation, rate limit and low-pass
    /// filter), without gravity, Nm.
    pub tau_c: [f64; ARM_DOF],
    /// Estimated external joint torques, Nm, with the robot's sign: the torque the robot exerts on
    /// the environment (`tau_ext_hat = J^T o_f_ext_hat_k`). Low-pass filtered.
    pub tau_ext_hat: [f64; ARM_DOF],
    /// Estimated external wrench at the tool frame (pen tip or camera), expressed in the arm's
    /// base frame, (fx fy fz N, tx ty tz Nm): the wrench the robot applies to the environment.
    pub o_f_ext_hat_k: [f64; 6],
    /// Share of the last 100 commands that arrived in time, 0..=1.
    pub control_command_success_rate: f64,
    /// Late or missing commands since the control session started.
    pub lost_commands: u64,
    /// Late or missing commands in a row, up to now.
    pub consecutive_lost: u32,
    /// [`RobotMode`] as `u32`.
    pub mode: u32,
    /// [`StopReason`] as `u32`.
    pub stop_reason: u32,
    /// The joint whose limit stopped the arm, 1..=7 (joint 1 first); 0 when the reason has none.
    pub stop_joint: u32,
    /// The tick at which the arm stopped (0 while it has not).
    pub stop_tick: u64,
    /// The value that stopped it: the joint velocity (rad/s) for a velocity violation, the
    /// contact force (N) for a collision, the commands lost in a row for a communication
    /// violation; 0 otherwise.
    pub stop_value: f64,
}

impl Default for ArmState {
    fn default() -> Self {
        Self {
            q: [0.0; ARM_DOF],
            dq: [0.0; ARM_DOF],
            tau_j: [0.0; ARM_DOF],
            tau_c: [0.0; ARM_DOF],
            tau_ext_hat: [0.0; ARM_DOF],
            o_f_ext_hat_k: [0.0; 6],
            control_command_success_rate: 1.0,
            lost_commands: 0,
            consecutive_lost: 0,
            mode: RobotMode::Idle as u32,
            stop_reason: StopReason::None as u32,
            stop_joint: 0,
            stop_tick: 0,
            stop_value: 0.0,
        }
    }
}

impl ArmState {
    /// Decoded mode; an unknown value reads as `Stopped` (fail safe).
    pub fn robot_mode(&self) -> RobotMode {
        RobotMode::from_u32(self.mode).unwrap_or(RobotMode::Stopped)
    }
}

/// Both arms' state for one 1 ms tick, published by the robot side (the simulator or the
/// hardware bridge) at the start of the tick.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::RobotState")]
#[repr(C)]
pub struct RobotState {
    /// Message header.
    pub header: Header,
    /// The tick this state belongs to; the command answering it carries the same tick.
    pub tick: u64,
    /// Simulated (or robot) time of this state, ns: `tick * period_ns`.
    pub time_ns: u64,
    /// Per arm, indexed by [`crate::DRAWING_ARM`] and [`crate::CAMERA_ARM`].
    pub arms: [ArmState; ARM_COUNT],
}

/// The torque command answering one tick (after libfranka's `Torques`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::TorqueCommand")]
#[repr(C)]
pub struct TorqueCommand {
    /// Message header.
    pub header: Header,
    /// The [`RobotState::tick`] this command answers.
    pub tick: u64,
    /// Desired joint torques per arm without gravity (the robot adds it), Nm.
    pub tau_d: [[f64; ARM_DOF]; ARM_COUNT],
    /// Per arm, 1 if this command drives it (starts or continues its control session), 0 if the
    /// arm is left to its brakes.
    pub enabled: [u32; ARM_COUNT],
}

/// What only a simulator knows: the pen/paper contact as it really is. For tests and the
/// recorder; a controller must not read it (the hardware has no such topic).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::SimTruth")]
#[repr(C)]
pub struct SimTruth {
    /// Message header.
    pub header: Header,
    /// The tick of the matching [`RobotState`].
    pub tick: u64,
    /// Pen tip (the tip as if the spring were relaxed) in the world frame, m.
    pub p_w_pen: [f64; 3],
    /// Pen tip in the paper frame, m (z > 0 above the paper).
    pub p_paper_pen: [f64; 3],
    /// Spring compression along the pen axis, m (0 when not touching).
    pub pen_compression_m: f64,
    /// Force of the paper on the pen in the world frame, N.
    pub f_w_contact: [f64; 3],
    /// Normal contact force, N (>= 0).
    pub normal_force_n: f64,
    /// 1 while the pen leaves ink (normal force above the ink threshold).
    pub inking: u32,
    /// 1 while the tip touches the paper at all.
    pub in_contact: u32,
    /// Canvas pixels inked so far.
    pub inked_pixels: u64,
}

/// Message types whose bytes can be written to a log as they are: `repr(C)`, `Copy`, and without
/// implicit padding (every gap is an explicit `_pad` field; `tests/layout.rs` pins the sizes).
///
/// # Safety
/// Only for types whose every byte is initialised.
pub unsafe trait WireBytes: Copy {
    /// The value's bytes, in this machine's byte order.
    fn wire_bytes(&self) -> &[u8] {
        // SAFETY: implementors have no uninitialised (padding) bytes.
        unsafe { core::slice::from_raw_parts((self as *const Self).cast::<u8>(), size_of::<Self>()) }
    }

    /// Reads a value back from exactly `size_of::<Self>()` bytes.
    fn from_wire_bytes(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != size_of::<Self>() {
            return None;
        }
        // SAFETY: the length matches and every bit pattern of these plain f64/u64/u32 structs is
        // a valid value (enums travel as u32 and are decoded by the reader).
        Some(unsafe { core::ptr::read_unaligned(bytes.as_ptr().cast::<Self>()) })
    }
}

// SAFETY: sizes pinned in tests/layout.rs equal the sum of the fields (no implicit padding).
unsafe impl WireBytes for RobotState {}
// SAFETY: as above.
unsafe impl WireBytes for TorqueCommand {}
// SAFETY: as above.
unsafe impl WireBytes for SimTruth {}

/// One tablet sample as the person drew it (REFERENCE.md section 8, normalised).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::TabletSample")]
#[repr(C)]
pub struct TabletSample {
    /// When the sample was taken: simulated time in lockstep, CLOCK_MONOTONIC otherwise, ns.
    pub time_ns: u64,
    /// Position across the tablet's active width, 0..=1 (left to right).
    pub x: f64,
    /// Position across the tablet's active height, 0..=1 (top to bottom).
    pub y: f64,
    /// Pen pressure, 0..=1.
    pub pressure: f64,
    /// Pen altitude above the tablet surface, rad (pi/2 = upright).
    pub altitude_rad: f64,
    /// Pen azimuth in the tablet plane, rad in [0, 2 pi).
    pub azimuth_rad: f64,
    /// Bits [`buttons::TOUCH`], [`buttons::IN_RANGE`], [`buttons::STYLUS`],
    /// [`buttons::STYLUS2`], [`buttons::ERASER`]; no others.
    pub buttons: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
}

/// The bits of [`TabletSample::buttons`], defined once for every reader and writer of samples.
pub mod buttons {
    /// Bit 0: the tip touches the surface (evdev `BTN_TOUCH`).
    pub const TOUCH: u32 = 1 << 0;
    /// Bit 1: a tool is in range of the tablet (evdev `BTN_TOOL_PEN` or `BTN_TOOL_RUBBER`).
    pub const IN_RANGE: u32 = 1 << 1;
    /// Bit 2: the stylus's first side button (evdev `BTN_STYLUS`).
    pub const STYLUS: u32 = 1 << 2;
    /// Bit 3: the stylus's second side button (evdev `BTN_STYLUS2`).
    pub const STYLUS2: u32 = 1 << 3;
    /// Bit 4: the eraser end is the tool in range (evdev `BTN_TOOL_RUBBER`).
    pub const ERASER: u32 = 1 << 4;
    /// Every bit that has a meaning.
    pub const KNOWN: u32 = TOUCH | IN_RANGE | STYLUS | STYLUS2 | ERASER;
}

/// What the drawing arm should do with its pen, from tablet-io (200 Hz).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::PenTarget")]
#[repr(C)]
pub struct PenTarget {
    /// Message header.
    pub header: Header,
    /// The robot tick this target is for (lockstep: produced for simulated time `tick * period`).
    pub tick: u64,
    /// `T_bR_pen`: desired pen-tip pose in the drawing arm's base frame, 4x4 row-major.
    pub t_br_pen: [f64; 16],
    /// Desired normal force on the paper while the pen is down, N (>= 0).
    pub force_n: f64,
    /// 1 while the pen should touch the paper.
    pub pen_down: u32,
    /// Where the sample came from: 0 reference shape, 1 recording, 2 tablet device, 3 the
    /// operator's web page, 4 the simulated operator (`avatar study`).
    pub source: u32,
    /// 1: the operator's stream is lost (the page's connection dropped or stalled): rt-control
    /// takes it as no target at all, at once (its stale rule: the pen lifts and holds), rather
    /// than as a pen-up point at the end of the path it still has to follow.
    pub hold: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
    /// The raw sample it was made from.
    pub sample: TabletSample,
}

/// The paper as calibrated by rt-control, for tablet-io's space transformation.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::PaperCalibration")]
#[repr(C)]
pub struct PaperCalibration {
    /// Message header.
    pub header: Header,
    /// `T_bR_paper`: the paper frame (corner origin, x along the long edge, z out of the paper)
    /// in the drawing arm's base frame, 4x4 row-major.
    pub t_br_paper: [f64; 16],
    /// RMS distance of the touched points from the fitted plane, m.
    pub rms_residual_m: f64,
    /// Points touched.
    pub points: u32,
    /// 1 when the fit is usable.
    pub valid: u32,
}

/// rt-control's phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Phase {
    /// Not commanding.
    Idle = 0,
    /// Touching the paper to find its plane.
    Calibration = 1,
    /// Moving smoothly to the first target before streaming.
    Handshake = 2,
    /// Following the tablet.
    Teleoperation = 3,
    /// Pen lifted and held (stale or missing target).
    PenUpHold = 4,
    /// Stopped (end of run, fault).
    Stopped = 5,
}

impl Phase {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Idle,
            1 => Self::Calibration,
            2 => Self::Handshake,
            3 => Self::Teleoperation,
            4 => Self::PenUpHold,
            5 => Self::Stopped,
            _ => return None,
        })
    }

    /// A short, stable name for logs and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Calibration => "calibration",
            Self::Handshake => "handshake",
            Self::Teleoperation => "teleoperation",
            Self::PenUpHold => "pen_up_hold",
            Self::Stopped => "stopped",
        }
    }
}

/// rt-control's feedback each tick (consumers take the latest).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::ControllerFeedback")]
#[repr(C)]
pub struct ControllerFeedback {
    /// Message header.
    pub header: Header,
    /// The tick answered.
    pub tick: u64,
    /// [`Phase`] as u32.
    pub phase: u32,
    /// 1 while the pen is judged in contact (force above a threshold).
    pub contact: u32,
    /// Pen-tip position in the drawing arm's base frame, m.
    pub p_br_pen: [f64; 3],
    /// Desired pen-tip position, base frame, m.
    pub p_br_pen_d: [f64; 3],
    /// Pen orientation in the base frame, unit quaternion (x, y, z, w).
    pub q_br_pen: [f64; 4],
    /// Desired pen orientation, base frame, unit quaternion (x, y, z, w).
    pub q_br_pen_d: [f64; 4],
    /// Estimated force the pen applies to the paper along the paper normal, N.
    pub force_n: f64,
    /// Desired normal force, N.
    pub force_d_n: f64,
    /// Energy in the force branch's tank, J.
    pub tank_energy_j: f64,
    /// Compute time of this cycle, ns.
    pub cycle_compute_ns: u64,
    /// Wake-up latency of this cycle (realtime mode), ns.
    pub wakeup_latency_ns: u64,
    /// Inputs rejected so far (non-finite, out of workspace, jumps).
    pub rejected_inputs: u64,
    /// The operator's time the goal follows, ticks (the retimer's clock: the goal is where the
    /// operator's pen was then); 0 outside teleoperation.
    pub followed_tick: u64,
    /// The same on the samples' own clock, ns (`TabletSample::time_ns` of the targets; for a
    /// live tablet or the page, their event time): 0 outside teleoperation.
    pub followed_sample_ns: u64,
}

/// The camera arm's next target, from the planner (30 Hz).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::CameraTarget")]
#[repr(C)]
pub struct CameraTarget {
    /// Message header.
    pub header: Header,
    /// The robot tick this target is for.
    pub tick: u64,
    /// Joint target of the camera arm (from IK), rad.
    pub q_d: [f64; 7],
    /// `T_w_cam` chosen, 4x4 row-major.
    pub t_w_cam: [f64; 16],
    /// Normalised viewpoint quality of the chosen pose, 0..=1.
    pub quality: f64,
    /// 1 when usable.
    pub valid: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
}

/// Which camera condition a run uses (the study's three conditions).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CameraCondition {
    /// `st`: the stationary pose from the config.
    Stationary = 0,
    /// `te`: the person steers the camera with keys.
    Teleoperated = 1,
    /// `au`: the planner chooses the viewpoint.
    Autonomous = 2,
}

impl CameraCondition {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Stationary,
            1 => Self::Teleoperated,
            2 => Self::Autonomous,
            _ => return None,
        })
    }

    /// The short name used on the command line and in metrics: `st`, `te`, `au`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Stationary => "st",
            Self::Teleoperated => "te",
            Self::Autonomous => "au",
        }
    }

    /// Parses `st`, `te` or `au`.
    pub fn parse(s: &str) -> Option<Self> {
        [Self::Stationary, Self::Teleoperated, Self::Autonomous].into_iter().find(|c| c.as_str() == s)
    }
}

/// What the planner did in a camera frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum FrameStatus {
    /// `au`: a reachable candidate was chosen and sent.
    Planned = 0,
    /// `au`: no candidate was reachable (IK, limits, velocity or clearance): the pose is held.
    NoneReachable = 1,
    /// The drawing arm's state is stale: the camera holds, nothing is planned.
    StaleState = 2,
    /// `st`: the stationary pose was sent.
    Stationary = 3,
    /// `te`: the teleoperated pose was sent.
    Teleoperated = 4,
}

impl FrameStatus {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Planned,
            1 => Self::NoneReachable,
            2 => Self::StaleState,
            3 => Self::Stationary,
            4 => Self::Teleoperated,
            _ => return None,
        })
    }

    /// A short, stable name for logs and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Planned => "planned",
            Self::NoneReachable => "none_reachable",
            Self::StaleState => "stale_state",
            Self::Stationary => "stationary",
            Self::Teleoperated => "teleoperated",
        }
    }
}

/// The planner's report of one camera frame (30 Hz), in every camera condition: the viewpoint
/// quality of the camera's actual pose, computed with the same formula whichever condition runs,
/// so that the conditions can be compared.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::ViewpointReport")]
#[repr(C)]
pub struct ViewpointReport {
    /// Message header.
    pub header: Header,
    /// The robot tick of the frame.
    pub tick: u64,
    /// Normalised viewpoint quality of the camera's measured pose (forward kinematics of the camera
    /// arm's joint state), 0..=1.
    pub quality: f64,
    /// Normalised viewpoint quality of the target sent this frame, 0..=1.
    pub quality_target: f64,
    /// Smallest distance from the camera arm (at its measured pose) to the drawing arm, m.
    pub clearance_arm_m: f64,
    /// Compute time of this frame's step, ns.
    pub step_ns: u64,
    /// Frames whose step overran the frame period so far (each one skips the frames it overlapped).
    pub overruns: u64,
    /// Frames held so far because the drawing arm's state was stale.
    pub stale_frames: u64,
    /// Frames held so far because no candidate was reachable.
    pub unreachable_frames: u64,
    /// Frames so far whose measured clearance from the drawing arm (`clearance_arm_m`) was below
    /// the configured minimum (`planner.clearance_arm_m`).
    pub clearance_violations: u64,
    /// Frames so far in which the planner moved the target to back the camera away from the
    /// drawing arm.
    pub clearance_backoffs: u64,
    /// Smallest measured clearance from the drawing arm so far (this planner process), m.
    pub clearance_min_m: f64,
    /// The readable objective's quality of the measured pose and of the target, 0..=1 (the
    /// drawn points weighted by how readable the pose shows them; `quality` is the seed's).
    pub readable_quality: f64,
    pub readable_quality_target: f64,
    /// The planner's prediction of the mean resolution on the paper at the drawn grid points the
    /// measured pose and the target see, px/mm (0 when they see none).
    pub drawn_px_per_mm: f64,
    pub drawn_px_per_mm_target: f64,
    /// Share of the drawn grid points the measured pose shows at `camera.legible_px_per_mm` or
    /// better, 0..=1 (1 while nothing is drawn).
    pub drawn_legible_share: f64,
    /// [`CameraCondition`] as u32.
    pub condition: u32,
    /// [`FrameStatus`] as u32.
    pub status: u32,
    /// 1 if the pen tip is in view and unoccluded from the measured pose.
    pub pen_tip_visible: u32,
    /// Candidates reachable this frame (`au`).
    pub reachable: u32,
    /// Canvas grid points marked drawn so far.
    pub drawn_points: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
}

// SAFETY: sizes pinned in tests/layout.rs equal the sum of the fields (no implicit padding).
unsafe impl WireBytes for PenTarget {}
// SAFETY: as above.
unsafe impl WireBytes for PaperCalibration {}
// SAFETY: as above.
unsafe impl WireBytes for ControllerFeedback {}
// SAFETY: as above.
unsafe impl WireBytes for CameraTarget {}
// SAFETY: as above.
unsafe impl WireBytes for ConsolePen {}
// SAFETY: as above.
unsafe impl WireBytes for CameraKey {}
// SAFETY: as above.
unsafe impl WireBytes for ViewpointReport {}
// SAFETY: as above.
unsafe impl WireBytes for CameraReport {}

/// Most canvas pixels one [`InkDelta`] carries.
pub const INK_DELTA_MAX: usize = 2048;

/// The simulator's ink since the last camera frame: the canvas pixels inked (ink only ever goes
/// from paper to ink), in the order they were inked, as `row * width + col`. Sent at every camera
/// frame tick, empty or not; more than [`INK_DELTA_MAX`] pixels go in several messages of the
/// same tick, all but the last with `more = 1`. A reader that keeps a copy of the canvas applies
/// them in order and knows from `first` whether it missed one.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("avatar::InkDelta")]
#[repr(C)]
pub struct InkDelta {
    /// Message header.
    pub header: Header,
    /// The robot tick the ink is complete up to.
    pub tick: u64,
    /// Pixels inked before `pixels[0]` in this run (a running count).
    pub first: u64,
    /// The canvas size, pixels.
    pub width: u32,
    pub height: u32,
    /// Pixels in `pixels`.
    pub count: u32,
    /// 1 if another message of the same tick follows.
    pub more: u32,
    /// `row * width + col` of each pixel inked; only the first `count` are meaningful.
    pub pixels: [u32; INK_DELTA_MAX],
}

impl Default for InkDelta {
    fn default() -> Self {
        Self {
            header: Header::default(),
            tick: 0,
            first: 0,
            width: 0,
            height: 0,
            count: 0,
            more: 0,
            pixels: [0; INK_DELTA_MAX],
        }
    }
}

/// The camera process's report of one camera frame: what it rendered and how long it took.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::CameraReport")]
#[repr(C)]
pub struct CameraReport {
    /// Message header.
    pub header: Header,
    /// The robot tick of the frame.
    pub tick: u64,
    /// `T_w_cam` of the measured camera pose the frame was rendered from, row-major 4 x 4.
    pub t_w_cam: [f64; 16],
    /// Share of the inked canvas pixels the frame shows unoccluded (in view, not hidden by the
    /// drawing arm or the pen), 0..=1; 1 while nothing is inked.
    pub visible_ink_fraction: f64,
    /// Share of the frame's pixels that show the sheet, 0..=1.
    pub sheet_share: f64,
    /// Resolution on the paper under the pen tip (the tip's foot on the sheet), px/mm: the square
    /// root of the image area of a square millimetre there, so a grazing angle counts against it;
    /// 0 when the foot is out of view.
    pub px_per_mm_tip: f64,
    /// Mean and smallest resolution over the inked pixels the frame shows, px/mm (0 when it
    /// shows none).
    pub px_per_mm_ink: f64,
    pub px_per_mm_ink_min: f64,
    /// Share of the inked canvas pixels shown unoccluded at `camera.legible_px_per_mm` or better,
    /// 0..=1; 1 while nothing is inked.
    pub legible_ink_fraction: f64,
    /// Render and encode time of the frame, ns.
    pub render_ns: u64,
    pub encode_ns: u64,
    /// Size of the frame's H.264 access unit, bytes.
    pub video_bytes: u64,
    /// Frames rendered so far, and (realtime) camera frames skipped because a frame overran.
    pub frames: u64,
    pub skipped_frames: u64,
    /// Ink messages missed so far (the canvas copy lacks their pixels).
    pub ink_gaps: u64,
    /// Where the pen tip projects in the frame, pixels (x right, y down, from the top-left
    /// corner); 0 when it is behind the camera.
    pub pen_tip_px: [f64; 2],
    /// The centroid of the drawing arm's and the barrel's pixels within a tenth of the image's
    /// width around the tip, pixels: which way the arm covers the tip (0 when none is near).
    pub arm_px: [f64; 2],
    /// 1 if the access unit is an IDR.
    pub keyframe: u32,
    /// [`PenTipView`] as u32: what the frame shows of the pen tip.
    pub pen_tip: u32,
}

/// What a rendered frame shows of the pen tip ([`CameraReport::pen_tip`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum PenTipView {
    /// Outside the field of view, or behind the camera.
    OutOfView = 0,
    /// In the field of view, hidden by the drawing arm or the pen's own barrel.
    Hidden = 1,
    /// In view and unhidden.
    Visible = 2,
}

impl PenTipView {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::OutOfView,
            1 => Self::Hidden,
            2 => Self::Visible,
            _ => return None,
        })
    }
}

/// The header of one H.264 access unit on `camera/video` (the bytes follow as the blob).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::VideoHeader")]
#[repr(C)]
pub struct VideoHeader {
    /// Message header.
    pub header: Header,
    /// The robot tick of the frame.
    pub tick: u64,
    /// When the camera began rendering the frame (the moment it "took" the picture), ns: the
    /// start of the glass-to-glass latency.
    pub rendered_ns: u64,
    /// The frame's size, pixels.
    pub width: u32,
    pub height: u32,
    /// 1 if the access unit is an IDR (SPS and PPS in front).
    pub keyframe: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
}

/// One pen sample from the operator's web page (console -> tablet-io), as the page's Pointer
/// Events gave it: the position on the page's drawing surface (the tablet's aspect ratio) as
/// fractions, the pressure, the pen's altitude and azimuth. tablet-io checks and transforms it as
/// any other sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::ConsolePen")]
#[repr(C)]
pub struct ConsolePen {
    /// Message header.
    pub header: Header,
    /// The sample. `time_ns` is when the pointer event happened on this host's CLOCK_MONOTONIC,
    /// as the console reckons it from any browser: the page's event time through the least delay
    /// its messages took (so another host's clock does not matter, and the transport's jitter
    /// does not enter the spacing of the events).
    pub sample: TabletSample,
    /// The page's own count of its samples (a gap means samples the console dropped).
    pub seq: u64,
    /// The pointer event's time as the page's clock read it (`performance.timeOrigin +
    /// event.timeStamp`), mapped onto CLOCK_MONOTONIC through this host's wall clock, ns: exact
    /// when the browser runs on this host (the latency bench), only as good as the clocks'
    /// agreement otherwise.
    pub page_event_ns: u64,
    /// 1 once the operator has said the drawing is finished (the run ends as a drawing does).
    pub finished: u32,
    /// The console's number of the connection that drew it.
    pub client: u32,
    /// 1: the driving page's connection closed (the sample is its last, the pen lifted).
    pub left: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
}

/// One camera key from the operator's page (console -> planner, condition `te`): the same keys as
/// the terminal's (`w s a d r f q e i k j l`, see the planner's `teleop`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::CameraKey")]
#[repr(C)]
pub struct CameraKey {
    /// Message header.
    pub header: Header,
    /// The key, an ASCII byte.
    pub key: u32,
    /// The console's number of the connection that pressed it.
    pub client: u32,
    /// The robot tick the key was pressed at, or 0: take it as soon as it arrives (a person on the
    /// page). A simulated operator in lockstep stamps its keys, and the planner takes a key only
    /// on a frame at least a frame after it (then every key of that time is in, and the run
    /// repeats exactly).
    pub tick: u64,
}

/// A viewer lost video and asks for a keyframe (console -> camera, on an RTCP PLI or FIR): the
/// camera's next access unit is an IDR.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::KeyframeRequest")]
#[repr(C)]
pub struct KeyframeRequest {
    /// Message header.
    pub header: Header,
    /// Requests the console has made so far.
    pub count: u64,
}

/// The header of one rendered image on `camera/image` (RGB8, row-major, the bytes follow as the
/// blob).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::ImageHeader")]
#[repr(C)]
pub struct ImageHeader {
    /// Message header.
    pub header: Header,
    /// The robot tick of the frame.
    pub tick: u64,
    /// `T_w_cam` it was rendered from, row-major 4 x 4.
    pub t_w_cam: [f64; 16],
    /// Pixels.
    pub width: u32,
    pub height: u32,
}

/// The header of the simulator's whole canvas on `sim/canvas` (0 ink, 255 paper, row-major, the
/// bytes follow as the blob), published about once a second: what a camera that starts late (a
/// restart) begins from before it applies the [`InkDelta`]s.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("avatar::CanvasHeader")]
#[repr(C)]
pub struct CanvasHeader {
    /// Message header.
    pub header: Header,
    /// The robot tick the canvas is complete up to.
    pub tick: u64,
    /// Pixels inked in it (the running count of [`InkDelta::first`]).
    pub inked: u64,
    /// Its size, pixels.
    pub width: u32,
    pub height: u32,
}
