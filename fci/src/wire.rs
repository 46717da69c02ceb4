//! Wire format of FCI server version 10: TCP header and request/response payloads, the UDP
//! `RobotState` (1377 B, f32 on the wire) and `RobotCommand` (371 B, f64), the mode and status
//! enums and the 41 error names. Everything is packed little-endian; encoding writes straight
//! into fixed `[u8; N]` buffers and decoding reads byte slices, without allocating.
#![allow(non_snake_case)]

use crate::FciError;

/// The FCI protocol version this crate speaks (libfranka 0.18 .. 0.21.2).
pub const VERSION: u16 = 10;
/// TCP port of the command channel.
pub const COMMAND_PORT: u16 = 1337;
/// Size of a TCP message header in bytes.
pub const HEADER_SIZE: usize = 12;
/// Size of a `RobotState` datagram in bytes.
pub const ROBOT_STATE_SIZE: usize = 1377;
/// Size of a `RobotCommand` datagram in bytes.
pub const ROBOT_COMMAND_SIZE: usize = 371;
/// Size of the Move request payload in bytes.
pub const MOVE_REQUEST_SIZE: usize = 113;
/// Size of the SetCollisionBehavior request payload in bytes.
pub const COLLISION_BEHAVIOR_SIZE: usize = 416;
/// Number of error / reflex flags.
pub const ERROR_COUNT: usize = 41;

/// Names of the `errors` / `reflex_reason` bits, in wire order (libfranka's names).
pub const ERROR_NAMES: [&str; ERROR_COUNT] = [
    "joint_position_limits_violation",
    "cartesian_position_limits_violation",
    "self_collision_avoidance_violation",
    "joint_velocity_violation",
    "cartesian_velocity_violation",
    "force_control_safety_violation",
    "joint_reflex",
    "cartesian_reflex",
    "max_goal_pose_deviation_violation",
    "max_path_pose_deviation_violation",
    "cartesian_velocity_profile_safety_violation",
    "joint_position_motion_generator_start_pose_invalid",
    "joint_motion_generator_position_limits_violation",
    "joint_motion_generator_velocity_limits_violation",
    "joint_motion_generator_velocity_discontinuity",
    "joint_motion_generator_acceleration_discontinuity",
    "cartesian_position_motion_generator_start_pose_invalid",
    "cartesian_motion_generator_elbow_limit_violation",
    "cartesian_motion_generator_velocity_limits_violation",
    "cartesian_motion_generator_velocity_discontinuity",
    "cartesian_motion_generator_acceleration_discontinuity",
    "cartesian_motion_generator_elbow_sign_inconsistent",
    "cartesian_motion_generator_start_elbow_invalid",
    "force_controller_desired_force_tolerance_violation",
    "start_elbow_sign_inconsistent",
    "communication_constraints_violation",
    "power_limit_violation",
    "cartesian_motion_generator_joint_position_limits_violation",
    "cartesian_motion_generator_joint_velocity_limits_violation",
    "cartesian_motion_generator_joint_velocity_discontinuity",
    "cartesian_motion_generator_joint_acceleration_discontinuity",
    "cartesian_position_motion_generator_invalid_frame_flag",
    "controller_torque_discontinuity",
    "joint_p2p_insufficient_torque_for_planning",
    "tau_J_range_violation",
    "instability_detected",
    "joint_move_in_wrong_direction",
    "cartesian_spline_motion_generator_violation",
    "joint_via_motion_generator_planning_joint_limit_violation",
    "base_acceleration_initialization_timeout",
    "base_acceleration_invalid_reading",
];
/// Index of `joint_velocity_violation`.
pub const JOINT_VELOCITY_VIOLATION: usize = 3;
/// Index of `joint_reflex` (a joint torque above the collision threshold).
pub const JOINT_REFLEX: usize = 6;
/// Index of `cartesian_reflex` (a contact force above the collision threshold).
pub const CARTESIAN_REFLEX: usize = 7;
/// Index of `tau_J_range_violation`.
pub const TAU_J_RANGE_VIOLATION: usize = 34;
/// Index of `instability_detected`.
pub const INSTABILITY_DETECTED: usize = 35;
/// Index of `communication_constraints_violation` (20 lost commands in a row).
pub const COMMUNICATION_CONSTRAINTS_VIOLATION: usize = 25;

/// Sequential little-endian writer over a fixed buffer (writes past the end are dropped; the
/// sizes are pinned by tests so that never happens).
struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl Writer<'_> {
    fn put(&mut self, bytes: &[u8]) {
        if let Some(dst) = self.buf.get_mut(self.pos..self.pos + bytes.len()) {
            dst.copy_from_slice(bytes);
        }
        self.pos += bytes.len();
    }
}

/// Sequential little-endian reader (reads past the end yield zeros; callers check the length).
struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        if let Some(src) = self.buf.get(self.pos..self.pos + N) {
            out.copy_from_slice(src);
        }
        self.pos += N;
        out
    }
}

/// A value that has a wire form. `wide` selects f64 (commands, requests) or f32 (RobotState).
trait Field: Sized + Copy {
    fn put(&self, w: &mut Writer, wide: bool);
    fn get(r: &mut Reader, wide: bool) -> Result<Self, FciError>;
    fn zero() -> Self;
}

impl Field for u64 {
    fn put(&self, w: &mut Writer, _: bool) {
        w.put(&self.to_le_bytes());
    }
    fn get(r: &mut Reader, _: bool) -> Result<Self, FciError> {
        Ok(u64::from_le_bytes(r.take()))
    }
    fn zero() -> Self {
        0
    }
}

impl Field for f64 {
    fn put(&self, w: &mut Writer, wide: bool) {
        if wide { w.put(&self.to_le_bytes()) } else { w.put(&(*self as f32).to_le_bytes()) }
    }
    fn get(r: &mut Reader, wide: bool) -> Result<Self, FciError> {
        Ok(if wide { f64::from_le_bytes(r.take()) } else { f32::from_le_bytes(r.take()) as f64 })
    }
    fn zero() -> Self {
        0.0
    }
}

impl Field for bool {
    fn put(&self, w: &mut Writer, _: bool) {
        w.put(&[*self as u8]);
    }
    fn get(r: &mut Reader, _: bool) -> Result<Self, FciError> {
        Ok(r.take::<1>()[0] != 0)
    }
    fn zero() -> Self {
        false
    }
}

impl<T: Field, const N: usize> Field for [T; N] {
    fn put(&self, w: &mut Writer, wide: bool) {
        self.iter().for_each(|x| x.put(w, wide));
    }
    fn get(r: &mut Reader, wide: bool) -> Result<Self, FciError> {
        let mut out = [T::zero(); N];
        for x in &mut out {
            *x = T::get(r, wide)?;
        }
        Ok(out)
    }
    fn zero() -> Self {
        [T::zero(); N]
    }
}

/// Declares a wire enum with a fixed repr, `from_raw`, `name` and a `Field` impl.
macro_rules! wire_enum {
    ($(#[$m:meta])* $name:ident : $repr:ident, default $dflt:ident { $($(#[$vm:meta])* $v:ident = $n:expr),* $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        #[repr($repr)]
        pub enum $name { $($(#[$vm])* $v = $n),* }
        impl $name {
            /// Decodes a raw wire value; `None` if it is not defined in version 10.
            pub fn from_raw(v: $repr) -> Option<Self> {
                match v { $($n => Some(Self::$v),)* _ => None }
            }
            /// The variant's name as used in error messages.
            pub fn name(self) -> &'static str {
                match self { $(Self::$v => stringify!($v),)* }
            }
        }
        impl Field for $name {
            fn put(&self, w: &mut Writer, _: bool) {
                w.put(&(*self as $repr).to_le_bytes());
            }
            fn get(r: &mut Reader, _: bool) -> Result<Self, FciError> {
                let raw = $repr::from_le_bytes(r.take());
                Self::from_raw(raw).ok_or_else(|| {
                    FciError::Protocol(format!("{} value {raw} is not defined in FCI version 10", stringify!($name)))
                })
            }
            fn zero() -> Self {
                Self::$dflt
            }
        }
    };
}

wire_enum!(
    /// TCP command ids (version 10 numbering).
    Command: u32, default Connect {
        /// Version handshake.
        Connect = 0, /// Start a motion (two responses).
        Move = 1, /// Stop the running motion.
        StopMove = 2, /// Set contact/collision thresholds.
        SetCollisionBehavior = 3, /// Set the joint impedance K_theta.
        SetJointImpedance = 4, /// Set the Cartesian impedance K_x.
        SetCartesianImpedance = 5, /// Set guiding mode axes.
        SetGuidingMode = 6, /// Set EE_T_K.
        SetEEToK = 7, /// Set NE_T_EE.
        SetNEToEE = 8, /// Set the payload.
        SetLoad = 9, /// Clear a reflex.
        AutomaticErrorRecovery = 10, /// Fetch the URDF.
        GetRobotModel = 11,
    }
);

wire_enum!(
    /// `RobotState.robot_mode`.
    RobotMode: u8, default Other {
        /// Other.
        Other = 0, /// Idle, ready for a motion.
        Idle = 1, /// A motion is running.
        Move = 2, /// Hand guiding.
        Guiding = 3, /// Stopped by a reflex; needs automatic error recovery.
        Reflex = 4, /// User stop pressed.
        UserStopped = 5, /// Recovering.
        AutomaticErrorRecovery = 6,
    }
);

wire_enum!(
    /// `RobotState.motion_generator_mode` (note: numbered from `Idle = 0`, unlike Move's).
    MotionGeneratorMode: u8, default Idle {
        /// No motion.
        Idle = 0, /// Joint position generator.
        JointPosition = 1, /// Joint velocity generator.
        JointVelocity = 2, /// Cartesian pose generator.
        CartesianPosition = 3, /// Cartesian velocity generator.
        CartesianVelocity = 4, /// Pure torque control, no generator.
        None = 5,
    }
);

wire_enum!(
    /// `RobotState.controller_mode`.
    ControllerMode: u8, default JointImpedance {
        /// Internal joint impedance controller.
        JointImpedance = 0, /// Internal Cartesian impedance controller.
        CartesianImpedance = 1, /// The client sends torques.
        ExternalController = 2, /// Other.
        Other = 3,
    }
);

wire_enum!(
    /// `Move.controller_mode` (u32; same numbers as the state's `ControllerMode`).
    MoveControllerMode: u32, default JointImpedance {
        /// Internal joint impedance controller.
        JointImpedance = 0, /// Internal Cartesian impedance controller.
        CartesianImpedance = 1, /// The client sends torques.
        ExternalController = 2,
    }
);

wire_enum!(
    /// `Move.motion_generator_mode` (u32; the state shows this value + 1).
    MoveMotionGeneratorMode: u32, default None {
        /// Joint position generator.
        JointPosition = 0, /// Joint velocity generator.
        JointVelocity = 1, /// Cartesian pose generator.
        CartesianPosition = 2, /// Cartesian velocity generator.
        CartesianVelocity = 3, /// Pure torque control.
        None = 4,
    }
);

wire_enum!(
    /// Status of a Move response (first: `MotionStarted` or a rejection; final: the outcome).
    MoveStatus: u8, default Success {
        /// Finished normally.
        Success = 0, /// Accepted and running.
        MotionStarted = 1, /// Ended by StopMove or a newer Move.
        Preempted = 2, /// Ended by a safety function.
        PreemptedDueToActivatedSafetyFunctions = 3, /// Rejected: safety function active.
        CommandRejectedDueToActivatedSafetyFunctions = 4, /// Rejected in the current mode.
        CommandNotPossibleRejected = 5, /// Rejected: singular start pose.
        StartAtSingularPoseRejected = 6, /// Rejected: bad arguments.
        InvalidArgumentRejected = 7, /// Ended by a reflex.
        ReflexAborted = 8, /// Ended by the user stop.
        EmergencyAborted = 9, /// Ended by bad input.
        InputErrorAborted = 10, /// Ended otherwise.
        Aborted = 11,
    }
);

impl MoveMotionGeneratorMode {
    /// The value the state shows while this generator runs.
    pub fn state_mode(self) -> MotionGeneratorMode {
        match self {
            Self::JointPosition => MotionGeneratorMode::JointPosition,
            Self::JointVelocity => MotionGeneratorMode::JointVelocity,
            Self::CartesianPosition => MotionGeneratorMode::CartesianPosition,
            Self::CartesianVelocity => MotionGeneratorMode::CartesianVelocity,
            Self::None => MotionGeneratorMode::None,
        }
    }
}

impl MoveControllerMode {
    /// The value the state shows while this controller runs.
    pub fn state_mode(self) -> ControllerMode {
        match self {
            Self::JointImpedance => ControllerMode::JointImpedance,
            Self::CartesianImpedance => ControllerMode::CartesianImpedance,
            Self::ExternalController => ControllerMode::ExternalController,
        }
    }
}

/// The status names for a non-Move command's status byte (Connect uses its own table).
pub fn status_name(command: Command, status: u8) -> &'static str {
    const BASE: [&str; 3] = ["Success", "CommandNotPossibleRejected", "CommandRejectedDueToActivatedSafetyFunctions"];
    const SETTER: [&str; 4] = [
        "Success",
        "CommandNotPossibleRejected",
        "InvalidArgumentRejected",
        "CommandRejectedDueToActivatedSafetyFunctions",
    ];
    const STOP: [&str; 6] = [
        "Success",
        "CommandNotPossibleRejected",
        "CommandRejectedDueToActivatedSafetyFunctions",
        "EmergencyAborted",
        "ReflexAborted",
        "Aborted",
    ];
    const RECOVERY: [&str; 7] = [
        "Success",
        "CommandNotPossibleRejected",
        "CommandRejectedDueToActivatedSafetyFunctions",
        "ManualErrorRecoveryRequiredRejected",
        "ReflexAborted",
        "EmergencyAborted",
        "Aborted",
    ];
    let table: &[&'static str] = match command {
        Command::Connect => &["Success", "IncompatibleLibraryVersion"],
        Command::Move => return MoveStatus::from_raw(status).map_or("(undefined status)", MoveStatus::name),
        Command::StopMove => &STOP,
        Command::AutomaticErrorRecovery => &RECOVERY,
        Command::GetRobotModel => &BASE,
        _ => &SETTER,
    };
    table.get(status as usize).copied().unwrap_or("(undefined status)")
}

/// Declares a packed wire struct with `SIZE`, `encode`, `decode` and `Default`.
macro_rules! wire_struct {
    ($(#[$m:meta])* $name:ident, $size:expr, wide = $wide:expr, { $($(#[$fm:meta])* $f:ident : $t:ty,)* }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct $name { $($(#[$fm])* pub $f: $t,)* }
        impl $name {
            /// Size on the wire in bytes.
            pub const SIZE: usize = $size;
            /// Writes the packed little-endian form into `out`.
            pub fn encode(&self, out: &mut [u8; $size]) {
                let mut w = Writer { buf: out, pos: 0 };
                $(Field::put(&self.$f, &mut w, $wide);)*
            }
            /// Reads the packed form; `buf` must be exactly `SIZE` bytes.
            pub fn decode(buf: &[u8]) -> Result<Self, FciError> {
                if buf.len() != $size {
                    return Err(FciError::WrongSize { what: stringify!($name), expected: $size, got: buf.len() });
                }
                let mut r = Reader { buf, pos: 0 };
                Ok(Self { $($f: Field::get(&mut r, $wide)?,)* })
            }
        }
        impl Default for $name {
            fn default() -> Self {
                Self { $($f: Field::zero(),)* }
            }
        }
    };
}

wire_struct!(
    /// The robot's 1 kHz state datagram (robot → client). Sent as f32; held here as f64.
    /// Matrices are 4×4 column-major homogeneous transforms (m), inertias 3×3 column-major (kg·m²).
    RobotState, ROBOT_STATE_SIZE, wide = false, {
        /// Cycle counter, +1 per 1 ms; the client's time in ms.
        message_id: u64,
        /// Measured end-effector pose in the base frame.
        O_T_EE: [f64; 16],
        /// Last desired end-effector pose.
        O_T_EE_d: [f64; 16],
        /// Flange to end effector.
        F_T_EE: [f64; 16],
        /// End effector to stiffness frame.
        EE_T_K: [f64; 16],
        /// Flange to nominal end effector.
        F_T_NE: [f64; 16],
        /// Nominal end effector to end effector.
        NE_T_EE: [f64; 16],
        /// End-effector mass (kg).
        m_ee: f64,
        /// End-effector inertia (kg·m²).
        I_ee: [f64; 9],
        /// End-effector centre of mass in the flange frame (m).
        F_x_Cee: [f64; 3],
        /// Payload mass (kg).
        m_load: f64,
        /// Payload inertia (kg·m²).
        I_load: [f64; 9],
        /// Payload centre of mass in the flange frame (m).
        F_x_Cload: [f64; 3],
        /// Elbow configuration (rad, sign).
        elbow: [f64; 2],
        /// Desired elbow configuration.
        elbow_d: [f64; 2],
        /// Measured link-side joint torques (Nm).
        tau_J: [f64; 7],
        /// Desired joint torques without gravity: the last commanded `tau_J_d` (Nm).
        tau_J_d: [f64; 7],
        /// Derivative of measured torques (Nm/s).
        dtau_J: [f64; 7],
        /// Measured joint positions (rad).
        q: [f64; 7],
        /// Desired joint positions: the last commanded `q_c` (rad).
        q_d: [f64; 7],
        /// Measured joint velocities (rad/s).
        dq: [f64; 7],
        /// Desired joint velocities (rad/s).
        dq_d: [f64; 7],
        /// Desired joint accelerations (rad/s²).
        ddq_d: [f64; 7],
        /// Joints in contact (0/1).
        joint_contact: [f64; 7],
        /// Cartesian axes in contact (0/1).
        cartesian_contact: [f64; 6],
        /// Joints in collision (0/1).
        joint_collision: [f64; 7],
        /// Cartesian axes in collision (0/1).
        cartesian_collision: [f64; 6],
        /// Filtered external torque estimate (Nm).
        tau_ext_hat_filtered: [f64; 7],
        /// External wrench in the base frame (N, Nm).
        O_F_ext_hat_K: [f64; 6],
        /// External wrench in the stiffness frame (N, Nm).
        K_F_ext_hat_K: [f64; 6],
        /// Desired end-effector twist (m/s, rad/s).
        O_dP_EE_d: [f64; 6],
        /// Base linear acceleration (m/s²).
        O_ddP_O: [f64; 3],
        /// Commanded elbow.
        elbow_c: [f64; 2],
        /// Commanded elbow velocity.
        delbow_c: [f64; 2],
        /// Commanded elbow acceleration.
        ddelbow_c: [f64; 2],
        /// Last commanded end-effector pose.
        O_T_EE_c: [f64; 16],
        /// Last commanded end-effector twist (m/s, rad/s).
        O_dP_EE_c: [f64; 6],
        /// Last commanded end-effector acceleration (m/s², rad/s²).
        O_ddP_EE_c: [f64; 6],
        /// Motor-side joint positions (rad).
        theta: [f64; 7],
        /// Motor-side joint velocities (rad/s).
        dtheta: [f64; 7],
        /// Accelerometers at the top of joints 1..6, xyz each (m/s²).
        accelerometer_top: [f64; 18],
        /// Accelerometers at the bottom of joints 1..6, xyz each (m/s²).
        accelerometer_bottom: [f64; 18],
        /// Running motion generator.
        motion_generator_mode: MotionGeneratorMode,
        /// Running controller.
        controller_mode: ControllerMode,
        /// Current error flags (`ERROR_NAMES` order).
        errors: [bool; ERROR_COUNT],
        /// Errors that caused the last reflex.
        reflex_reason: [bool; ERROR_COUNT],
        /// Robot mode.
        robot_mode: RobotMode,
        /// Fraction of recent cycles with a valid command (0..1).
        control_command_success_rate: f64,
    }
);

wire_struct!(
    /// The client's answer to one state (client → robot), all f64.
    RobotCommand, ROBOT_COMMAND_SIZE, wide = true, {
        /// `message_id` of the state this answers.
        message_id: u64,
        /// Joint position command (rad).
        q_c: [f64; 7],
        /// Joint velocity command (rad/s).
        dq_c: [f64; 7],
        /// Cartesian pose command (column-major).
        O_T_EE_c: [f64; 16],
        /// Cartesian velocity command (m/s, rad/s).
        O_dP_EE_c: [f64; 6],
        /// Elbow command.
        elbow_c: [f64; 2],
        /// Whether `elbow_c` is used.
        valid_elbow: bool,
        /// Ends a motion-generator motion.
        motion_generation_finished: bool,
        /// Desired joint torques without gravity (Nm).
        tau_J_d: [f64; 7],
        /// Ends a pure torque motion.
        torque_command_finished: bool,
    }
);

wire_struct!(
    /// Move request payload (113 B).
    MoveRequest, MOVE_REQUEST_SIZE, wide = true, {
        /// Controller to run.
        controller_mode: MoveControllerMode,
        /// Motion generator to run.
        motion_generator_mode: MoveMotionGeneratorMode,
        /// Maximum path deviation: translation (m), rotation (rad), elbow (rad).
        maximum_path_deviation: [f64; 3],
        /// Maximum goal deviation: translation (m), rotation (rad), elbow (rad).
        maximum_goal_pose_deviation: [f64; 3],
        /// Asynchronous joint position generator.
        use_async_motion_generator: bool,
        /// Per-joint velocity limits for the async generator (rad/s).
        maximum_velocity: [f64; 7],
    }
);

impl MoveRequest {
    /// A Move with libfranka's default deviations {10, 3.12, 2π}.
    pub fn new(controller_mode: MoveControllerMode, motion_generator_mode: MoveMotionGeneratorMode) -> Self {
        let dev = [10.0, 3.12, 2.0 * std::f64::consts::PI];
        MoveRequest {
            controller_mode,
            motion_generator_mode,
            maximum_path_deviation: dev,
            maximum_goal_pose_deviation: dev,
            ..Default::default()
        }
    }
}

wire_struct!(
    /// SetCollisionBehavior payload: torque thresholds (Nm) and force thresholds (N, Nm).
    CollisionBehavior, COLLISION_BEHAVIOR_SIZE, wide = true, {
        /// Lower torque thresholds during acceleration (Nm).
        lower_torque_acceleration: [f64; 7],
        /// Upper torque thresholds during acceleration (Nm).
        upper_torque_acceleration: [f64; 7],
        /// Lower torque thresholds, nominal (Nm).
        lower_torque_nominal: [f64; 7],
        /// Upper torque thresholds, nominal (Nm).
        upper_torque_nominal: [f64; 7],
        /// Lower force thresholds during acceleration (N, Nm).
        lower_force_acceleration: [f64; 6],
        /// Upper force thresholds during acceleration (N, Nm).
        upper_force_acceleration: [f64; 6],
        /// Lower force thresholds, nominal (N, Nm).
        lower_force_nominal: [f64; 6],
        /// Upper force thresholds, nominal (N, Nm).
        upper_force_nominal: [f64; 6],
    }
);

/// Reads the `message_id` of a raw state datagram without decoding the rest.
pub fn state_message_id(buf: &[u8]) -> Option<u64> {
    Some(u64::from_le_bytes(buf.get(..8)?.try_into().ok()?))
}

/// 4×4 column-major identity.
pub const IDENTITY: [f64; 16] = [1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.];

/// TCP message header: command id, request id, total size including the header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Raw `Command` value.
    pub command: u32,
    /// Request id, echoed in the response(s).
    pub command_id: u32,
    /// Total message size in bytes, header included.
    pub size: u32,
}

impl Header {
    /// Packed form.
    pub fn encode(&self) -> [u8; HEADER_SIZE] {
        let mut out = [0u8; HEADER_SIZE];
        out[0..4].copy_from_slice(&self.command.to_le_bytes());
        out[4..8].copy_from_slice(&self.command_id.to_le_bytes());
        out[8..12].copy_from_slice(&self.size.to_le_bytes());
        out
    }
    /// Reads the first 12 bytes of `buf`; `None` if shorter.
    pub fn decode(buf: &[u8]) -> Option<Header> {
        let u = |i: usize| Some(u32::from_le_bytes(buf.get(i..i + 4)?.try_into().ok()?));
        Some(Header { command: u(0)?, command_id: u(4)?, size: u(8)? })
    }
}

/// Connect request payload: the client's version and its UDP port.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConnectRequest {
    /// Client protocol version.
    pub version: u16,
    /// Client UDP port for states.
    pub udp_port: u16,
}

impl ConnectRequest {
    /// Packed form (4 B).
    pub fn encode(&self) -> [u8; 4] {
        let [a, b] = self.version.to_le_bytes();
        let [c, d] = self.udp_port.to_le_bytes();
        [a, b, c, d]
    }
    /// Reads 4 bytes; `None` if shorter.
    pub fn decode(buf: &[u8]) -> Option<Self> {
        let b = buf.get(..4)?;
        Some(ConnectRequest { version: u16::from_le_bytes([b[0], b[1]]), udp_port: u16::from_le_bytes([b[2], b[3]]) })
    }
}

/// Connect response payload: status (0 success, 1 incompatible version) and the server's version.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConnectResponse {
    /// 0 `kSuccess`, 1 `kIncompatibleLibraryVersion`.
    pub status: u8,
    /// The server's protocol version.
    pub version: u16,
}

impl ConnectResponse {
    /// Packed form (3 B).
    pub fn encode(&self) -> [u8; 3] {
        let [a, b] = self.version.to_le_bytes();
        [self.status, a, b]
    }
    /// Reads 3 bytes; `None` if shorter.
    pub fn decode(buf: &[u8]) -> Option<Self> {
        let b = buf.get(..3)?;
        Some(ConnectResponse { status: b[0], version: u16::from_le_bytes([b[1], b[2]]) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f32_at(buf: &[u8], off: usize) -> f32 {
        f32::from_le_bytes(buf[off..off + 4].try_into().unwrap())
    }
    fn f64_at(buf: &[u8], off: usize) -> f64 {
        f64::from_le_bytes(buf[off..off + 8].try_into().unwrap())
    }

    #[test]
    fn state_offsets_and_round_trip() {
        let mut s = RobotState { message_id: 0x0102_0304_0506_0708, ..Default::default() };
        s.O_T_EE = IDENTITY;
        s.O_T_EE[12] = 0.25;
        s.q[0] = 1.5;
        s.q[6] = -0.75;
        s.tau_J_d[2] = 3.0;
        s.theta[1] = 0.5;
        s.accelerometer_bottom[17] = 9.75;
        s.motion_generator_mode = MotionGeneratorMode::None;
        s.controller_mode = ControllerMode::ExternalController;
        s.errors[0] = true;
        s.reflex_reason[COMMUNICATION_CONSTRAINTS_VIOLATION] = true;
        s.robot_mode = RobotMode::Reflex;
        s.control_command_success_rate = 0.5;
        let mut buf = [0u8; ROBOT_STATE_SIZE];
        s.encode(&mut buf);
        assert_eq!(&buf[..8], &0x0102_0304_0506_0708u64.to_le_bytes());
        assert_eq!(f32_at(&buf, 8 + 12 * 4), 0.25);
        assert_eq!(f32_at(&buf, 540 + 8), 3.0);
        assert_eq!(f32_at(&buf, 596), 1.5);
        assert_eq!(f32_at(&buf, 596 + 24), -0.75);
        assert_eq!(f32_at(&buf, 1088 + 4), 0.5);
        assert_eq!(f32_at(&buf, 1216 + 68), 9.75);
        assert_eq!(buf[1288], 5);
        assert_eq!(buf[1289], 2);
        assert_eq!(buf[1290], 1);
        assert_eq!(buf[1331 + 25], 1);
        assert_eq!(buf[1372], 4);
        assert_eq!(f32_at(&buf, 1373), 0.5);
        assert_eq!(RobotState::decode(&buf).unwrap(), s);
        assert_eq!(state_message_id(&buf), Some(s.message_id));
        assert!(matches!(RobotState::decode(&buf[..1376]), Err(FciError::WrongSize { got: 1376, .. })));
        buf[1372] = 9;
        assert!(RobotState::decode(&buf).is_err());
    }

    #[test]
    fn command_offsets_and_round_trip() {
        let mut c = RobotCommand { message_id: 42, ..Default::default() };
        c.q_c[0] = 0.1;
        c.dq_c[6] = -0.2;
        c.O_T_EE_c = IDENTITY;
        c.elbow_c[1] = -1.0;
        c.valid_elbow = true;
        c.motion_generation_finished = true;
        c.tau_J_d[0] = 1.25;
        c.tau_J_d[6] = -2.5;
        c.torque_command_finished = true;
        let mut buf = [0u8; ROBOT_COMMAND_SIZE];
        c.encode(&mut buf);
        assert_eq!(f64_at(&buf, 8), 0.1);
        assert_eq!(f64_at(&buf, 64 + 48), -0.2);
        assert_eq!(f64_at(&buf, 120 + 120), 1.0);
        assert_eq!(f64_at(&buf, 296 + 8), -1.0);
        assert_eq!((buf[312], buf[313]), (1, 1));
        assert_eq!(f64_at(&buf, 314), 1.25);
        assert_eq!(f64_at(&buf, 314 + 48), -2.5);
        assert_eq!(buf[370], 1);
        assert_eq!(RobotCommand::decode(&buf).unwrap(), c);
    }

    #[test]
    fn request_layouts() {
        let m = MoveRequest::new(MoveControllerMode::ExternalController, MoveMotionGeneratorMode::None);
        let mut buf = [0u8; MOVE_REQUEST_SIZE];
        m.encode(&mut buf);
        assert_eq!(&buf[..8], &[2, 0, 0, 0, 4, 0, 0, 0]);
        assert_eq!(f64_at(&buf, 16), 3.12);
        assert_eq!(f64_at(&buf, 40), 3.12);
        assert_eq!(buf[56], 0);
        assert_eq!(MoveRequest::decode(&buf).unwrap(), m);
        let mut cb = CollisionBehavior::default();
        cb.upper_force_nominal[5] = 7.0;
        cb.lower_force_acceleration[0] = 1.0;
        let mut buf = [0u8; COLLISION_BEHAVIOR_SIZE];
        cb.encode(&mut buf);
        assert_eq!(f64_at(&buf, 368 + 40), 7.0);
        assert_eq!(f64_at(&buf, 224), 1.0);
        let h = Header { command: 11, command_id: 3, size: 12 };
        assert_eq!(Header::decode(&h.encode()), Some(h));
        assert_eq!(ConnectRequest { version: 10, udp_port: 0x1234 }.encode(), [10, 0, 0x34, 0x12]);
        assert_eq!(ConnectResponse::decode(&[1, 10, 0]), Some(ConnectResponse { status: 1, version: 10 }));
        assert_eq!(ERROR_NAMES[COMMUNICATION_CONSTRAINTS_VIOLATION], "communication_constraints_violation");
        assert_eq!(ERROR_NAMES[JOINT_VELOCITY_VIOLATION], "joint_velocity_violation");
        assert_eq!(ERROR_NAMES[JOINT_REFLEX], "joint_reflex");
        assert_eq!(ERROR_NAMES[CARTESIAN_REFLEX], "cartesian_reflex");
        assert_eq!(ERROR_NAMES[TAU_J_RANGE_VIOLATION], "tau_J_range_violation");
        assert_eq!(ERROR_NAMES[INSTABILITY_DETECTED], "instability_detected");
        assert_eq!(status_name(Command::Move, 8), "ReflexAborted");
    }
}
