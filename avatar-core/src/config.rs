//! The typed form of `config/avatar.toml`: one struct per section, every key required, unknown
//! keys rejected, values range-checked. An error names the file and the key.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::Deserialize;

/// Why the configuration was rejected.
#[derive(Debug)]
pub enum ConfigError {
    /// The file could not be read.
    Read {
        /// The file.
        file: PathBuf,
        /// The OS error.
        reason: String,
    },
    /// Not valid TOML, a key missing or unknown, or a value of the wrong type. The message is the
    /// parser's and names the key and line.
    Parse {
        /// The file.
        file: PathBuf,
        /// The parser's message.
        reason: String,
    },
    /// A value is well-formed but not acceptable.
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted key, e.g. `scene.pen.spring.stiffness_n_per_m`.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Read { file, reason } => write!(f, "cannot read config {}: {reason}", file.display()),
            Self::Parse { file, reason } => write!(f, "config {}: {}", file.display(), reason.trim_end()),
            Self::Invalid { file, key, reason } => write!(f, "config {}: key '{key}': {reason}", file.display()),
        }
    }
}

impl std::error::Error for ConfigError {}

/// How the robot side keeps time (DESIGN.md "Timing contract").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The simulator advances only when the tick's command arrived: reproducible.
    Lockstep,
    /// The simulator ticks on its own absolute clock, as hardware does.
    Realtime,
}

impl core::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "lockstep" => Ok(Self::Lockstep),
            "realtime" => Ok(Self::Realtime),
            _ => Err(format!("'{s}' is not a mode (lockstep or realtime)")),
        }
    }
}

/// A pose as written in the file: translation (m) and roll-pitch-yaw (rad, URDF convention
/// `Rz(yaw) Ry(pitch) Rx(roll)`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// Translation, m.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy: [f64; 3],
}

impl Pose {
    /// As an isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.xyz[0], self.xyz[1], self.xyz[2]),
            UnitQuaternion::from_euler_angles(self.rpy[0], self.rpy[1], self.rpy[2]),
        )
    }
}

/// `[run]`: timing for the whole stack.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// `lockstep` or `realtime`.
    pub mode: Mode,
    /// The robot's control period, us (the Panda's is 1000).
    pub period_us: u64,
    /// Lockstep: how long the simulator waits for a tick's command before counting it lost, ms.
    pub lockstep_timeout_ms: u64,
    /// Consecutive lost commands tolerated; one more stops the arm (the Panda's is 20).
    pub max_lost_in_a_row: u32,
}

/// `[robot]`: the arm description both arms share.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// URDF file; relative paths are relative to the config file's folder.
    pub urdf: PathBuf,
    /// Folders in which `package://P` is `DIR/P`; relative to the config file's folder.
    pub package_paths: Vec<PathBuf>,
    /// The flange frame's link name.
    pub flange_frame: String,
}

/// Where one arm stands and how it starts.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmPlacement {
    /// `T_w_b`: the arm's base in the world.
    pub base: Pose,
    /// Joint positions at start-up, rad.
    pub q_start: [f64; 7],
}

/// The paper on the table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperConfig {
    /// Long edge (paper x) and short edge (paper y), m. A3 is 0.42 x 0.297.
    pub size_m: [f64; 2],
    /// `T_w_paper` as nominally placed: origin at a corner, x along the long edge, z up out of
    /// the paper. The controller calibrates the real one.
    pub nominal: Pose,
}

/// The spring-loaded pen on the drawing arm's flange.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PenConfig {
    /// Distance from the flange to the relaxed tip along the flange's z, m.
    pub length_m: f64,
    /// Width of the inked line, m.
    pub width_m: f64,
    /// The pen's body as a camera sees it (and the planner's rays meet it): a barrel of this
    /// radius from the flange to `tip_length_m` short of the tip, then a cone to the tip, m.
    pub barrel_radius_m: f64,
    pub tip_length_m: f64,
    /// The pen's spring and its contact with the paper.
    pub spring: PenSpringConfig,
}

/// The camera on the camera arm's flange.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// `T_flange_cam`: the optical frame (z forward) on the flange.
    pub mount: Pose,
    /// Field of view, horizontal and vertical, degrees (the planner's and the rendered view's).
    pub fov_deg: [f64; 2],
    /// Width and height of the rendered view and its video, pixels (even).
    pub resolution: [usize; 2],
}

impl CameraConfig {
    /// The pinhole focal lengths, pixels, of an image `resolution` pixels wide and high spanning
    /// `fov_deg` (horizontal, vertical): `f = (n / 2) / tan(fov / 2)`. The one formula the
    /// renderer's intrinsics and the planner's view model both take.
    pub fn focal_px(resolution: [usize; 2], fov_deg: [f64; 2]) -> [f64; 2] {
        let f = |px: usize, deg: f64| 0.5 * px as f64 / (0.5 * deg.to_radians()).tan();
        [f(resolution[0], fov_deg[0]), f(resolution[1], fov_deg[1])]
    }
}

/// `[scene]`: geometry of the work cell.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneConfig {
    /// The drawing arm (right).
    pub drawing_arm: ArmPlacement,
    /// The camera arm (left).
    pub camera_arm: ArmPlacement,
    /// Height of the table top in the world, m.
    pub table_height_m: f64,
    /// The paper.
    pub paper: PaperConfig,
    /// The pen.
    pub pen: PenConfig,
    /// The camera.
    pub camera: CameraConfig,
}

/// Core and priority of one process.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessConfig {
    /// Core to pin to (`-1`: no pinning).
    pub core: i64,
    /// SCHED_FIFO priority 1..=99 (`0`: SCHED_OTHER).
    pub priority: i32,
}

impl ProcessConfig {
    /// As a real-time request in `mode` (memory locked and DMA latency held for FIFO processes).
    /// Lockstep runs never use SCHED_FIFO: there the processes wait on each other, and FIFO
    /// threads polling for each other's messages would starve everything else on two cores
    /// (the recorder, the tablet) without making the run any more reproducible.
    pub fn rt_request(&self, mode: Mode) -> crate::rt::RtRequest {
        let fifo = self.priority > 0 && mode == Mode::Realtime;
        crate::rt::RtRequest {
            core: usize::try_from(self.core).ok(),
            fifo_priority: fifo.then_some(self.priority),
            lock_memory: fifo,
            dma_latency_zero: fifo,
        }
    }
}

/// The pen holder's spring and the paper contact.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PenSpringConfig {
    /// Spring stiffness along the pen axis, N/m.
    pub stiffness_n_per_m: f64,
    /// Spring travel before the holder bottoms out, m.
    pub travel_m: f64,
    /// Contact damping along the paper normal, N s/m.
    pub damping_n_s_per_m: f64,
    /// Stiffness of the holder's end stop beyond the travel, N/m.
    pub hard_stop_stiffness_n_per_m: f64,
    /// Coulomb friction coefficient of the tip on paper.
    pub friction_coefficient: f64,
    /// Sliding speed below which friction is regularised (viscous), m/s.
    pub friction_velocity_m_s: f64,
    /// Normal force above which the pen leaves ink, N.
    pub ink_threshold_n: f64,
}

/// `[sim]`: the simulator standing in for both arms and the paper.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Its core and priority.
    pub process: ProcessConfig,
    /// How the real paper differs from `scene.paper.nominal`: `T_w_paper = nominal * error`.
    pub paper_error: Pose,
    /// Canvas resolution, m per pixel.
    pub canvas_pixel_m: f64,
    /// Cut-off of the torque command's first-order low-pass filter, Hz (libfranka: 100).
    pub torque_filter_cutoff_hz: f64,
    /// Cut-off of the external-torque estimate's low-pass filter, Hz.
    pub estimator_cutoff_hz: f64,
    /// The robot adds gravity to the commanded torques (as a Panda does).
    pub gravity_compensation: bool,
    /// Joint friction after Gaz et al. 2019.
    pub joint_friction: bool,
    /// Joints stop inelastically at their position limits.
    pub joint_limit_stops: bool,
    /// The arm stops on joint velocity limit violations and collisions.
    pub reflexes: bool,
    /// External force at the tool above which the collision reflex stops the arm, N.
    pub collision_force_n: f64,
    /// Serve the arms that `[arms]` puts on FCI (`robot = "fci"`) over the Franka Control
    /// Interface at their addresses, as the robots would (realtime only); `sim --fci` too.
    #[serde(default)]
    pub fci: bool,
}

/// `[tablet]`: the tablet process and the pressure-to-force map.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TabletConfig {
    /// Its core and priority.
    pub process: ProcessConfig,
    /// Samples per second (the tablet reports at about 200 Hz).
    pub rate_hz: f64,
    /// Force at zero pressure while the pen is down, N (`F_min`).
    pub force_min_n: f64,
    /// Force at full pressure, N (`F_max`).
    pub force_max_n: f64,
    /// Height of the pen tip above the paper while the pen is up, m.
    pub pen_up_height_m: f64,
    /// Reference shapes keep this far from the paper's edges, m.
    pub shape_margin_m: f64,
    /// Drawing speed of the reference shapes along the stroke, m/s (a person: a few cm/s).
    pub shape_speed_m_s: f64,
}

/// `[control]`: the torque loop's sequence (the gains are rt-control's documented defaults).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Its core and priority.
    pub process: ProcessConfig,
    /// Points touched to calibrate the paper (at least 5).
    pub calibration_points: usize,
    /// Force of each calibration touch, N.
    pub calibration_force_n: f64,
    /// How long each touch presses, s (the surface point is averaged over its last fifth).
    pub calibration_press_s: f64,
    /// Height above the paper for moves between touches and before the first stroke, m.
    pub hover_height_m: f64,
    /// A pen target older than this lifts the pen and holds, ms.
    pub stale_target_ms: u64,
    /// Largest speed of handshake and calibration moves, m/s.
    pub move_speed_m_s: f64,
    /// Bounds of the jerk-limited shaping of the operator's pen targets.
    pub shaping: ShapingConfig,
    /// An arm on FCI found stopped by a reflex at the start is cleared with the robot's automatic
    /// error recovery (libfranka's `automaticErrorRecovery`) instead of refusing to start.
    #[serde(default)]
    pub fci_error_recovery: bool,
}

/// `[control.shaping]`: bounds of the shaped pen goal (rt-control's `ShapingLimits`). Speeds,
/// accelerations and jerks are norms along the sheet (tangential), along its normal, and of the
/// rotation; each must stay within the Panda's Cartesian limits (REFERENCE.md section 13).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapingConfig {
    /// Speed along the sheet, m/s.
    pub tangential_speed_m_s: f64,
    /// Acceleration along the sheet, m/s^2.
    pub tangential_acceleration_m_s2: f64,
    /// Jerk along the sheet, m/s^3.
    pub tangential_jerk_m_s3: f64,
    /// Speed along the paper normal, m/s.
    pub normal_speed_m_s: f64,
    /// Acceleration along the paper normal, m/s^2.
    pub normal_acceleration_m_s2: f64,
    /// Jerk along the paper normal, m/s^3.
    pub normal_jerk_m_s3: f64,
    /// Angular speed of the pen, rad/s.
    pub angular_speed_rad_s: f64,
    /// Angular acceleration of the pen, rad/s^2.
    pub angular_acceleration_rad_s2: f64,
    /// Angular jerk of the pen, rad/s^3.
    pub angular_jerk_rad_s3: f64,
    /// Share of each joint's velocity limit the shaped goal may ask for, (0, 1].
    pub joint_velocity_fraction: f64,
    /// Share of each joint's acceleration limit the shaped goal may ask for, (0, 1].
    pub joint_acceleration_fraction: f64,
}

/// `[planner]`: the camera planner and the camera conditions.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSection {
    /// Its core and priority.
    pub process: ProcessConfig,
    /// One camera frame in robot ticks (33 at 1 kHz: 30 Hz).
    pub frame_ticks: u64,
    /// Accelerations sampled per half axis, `n` (`(2n + 1)^3` candidates).
    pub samples_per_half_axis: usize,
    /// Largest translational acceleration of the camera per axis, m/s^2.
    pub max_acceleration_m_s2: f64,
    /// Largest angular acceleration of the camera, rad/s^2.
    pub max_angular_acceleration_rad_s2: f64,
    /// Largest angular velocity of the camera, rad/s.
    pub max_angular_velocity_rad_s: f64,
    /// Largest translational speed of the camera, m/s.
    pub max_speed_m_s: f64,
    /// Canvas grid points along the paper's x and y.
    pub grid: [usize; 2],
    /// Memory rate `c_m` of the weight `2 - exp(-c_m t)` of a drawn point unseen for `t`, 1/s.
    pub memory_rate_per_s: f64,
    /// Weight of an undrawn grid point.
    pub undrawn_weight: f64,
    /// Smallest distance allowed between the camera arm and the drawing arm, m.
    pub clearance_arm_m: f64,
    /// Smallest distance allowed between the camera arm (above its shoulder) and the table, m.
    pub clearance_table_m: f64,
    /// A drawing-arm state older than this holds the camera, ms (realtime).
    pub stale_state_ms: u64,
    /// Lockstep: how long rt-control waits for a frame's camera target before it goes on without
    /// the planner (and stops waiting until the planner is back), ms.
    pub lockstep_wait_ms: u64,
    /// Teleoperation: one key press moves the camera this far, m.
    pub teleop_step_m: f64,
    /// Teleoperation: one key press turns the camera this much, degrees.
    pub teleop_step_deg: f64,
    /// What `au` scores a candidate by: `"readable"` (each point's term weighted by how readable
    /// the pose shows it) or `"seed"` (the seed paper's count of unhidden points, for the study's
    /// ablation).
    pub objective: String,
    /// `readable`: a point seen at this resolution or better weighs fully, px/mm.
    pub saturation_px_per_mm: f64,
    /// `readable`: a point seen at a smaller angle to the sheet's plane weighs nothing, degrees.
    pub grazing_floor_deg: f64,
    /// `readable`: over this share of each half of the image, from its edge in, a point's weight
    /// falls to 0 at the edge (keeps the pen tip and the ink well inside the frame).
    pub frame_margin: f64,
    /// `readable`: a candidate less than this beyond the guarded clearance band scores less,
    /// down to half at the band (keeps the camera out of the drawing arm's way), m.
    pub clearance_preferred_m: f64,
    /// `readable`: the pen tip in view and unhidden weighs this share of the canvas's total
    /// weight (the person follows the tip).
    pub pen_tip_weight: f64,
}

/// `[camera]`: the camera process (the rendered view and its video).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// Its core and priority.
    pub process: ProcessConfig,
    /// Target bit rate of the H.264 encoder, kbit/s.
    pub video_bitrate_kbps: u32,
    /// An IDR at least this often, s.
    pub idr_interval_s: f64,
    /// Lockstep: the stack runs at most this many camera frames ahead of the camera.
    pub lockstep_lead_frames: u64,
    /// Lockstep: how long rt-control waits for the camera before it goes on without it (and stops
    /// waiting until the camera is back), ms.
    pub lockstep_wait_ms: u64,
    /// Stamp each frame's number into its top-left corner as a row of black and white cells (the
    /// glass-to-glass latency bench reads it back in the browser); off for a person.
    #[serde(default)]
    pub stamp_frame_number: bool,
    /// Ink seen at this resolution on the paper or better counts as legible, px/mm (the image
    /// measures, and the planner's prediction of them).
    pub legible_px_per_mm: f64,
}

/// `[console]`: the operator's web page (issue 11).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsoleSection {
    /// Its core and priority.
    pub process: ProcessConfig,
    /// Address and port the page is served on (`avatar console --listen` overrides it). Anything
    /// but a loopback address needs the session token for every connection.
    pub listen: String,
    /// The page's state updates (plots, the drawing input display), per second.
    pub state_rate_hz: f64,
    /// Live drawing: a pen sample from the page this old lifts the pen over its last position
    /// (a stalled or lost connection), ms.
    pub pen_stale_ms: u64,
    /// UDP port of the video's ICE candidate (0: any free port).
    pub udp_port: u16,
    /// FlexFEC-03 repair packets with the video.
    pub fec: bool,
    /// Media packets each repair block protects ...
    pub fec_media_packets: u32,
    /// ... and repair packets per block.
    pub fec_repair_packets: u32,
    /// `[min, max]` ms: the playout-delay RTP header extension on every video packet, the range
    /// the browser may hold a frame for between its arrival and showing it (10 ms steps, at most
    /// 40 950). `[0, 0]` shows each frame as soon as it is decoded, without a jitter buffer;
    /// `[]` leaves the delay to the browser.
    pub playout_delay_ms: Vec<u32>,
}

impl ConsoleSection {
    /// `playout_delay_ms` in the extension's 10 ms units, if set.
    pub fn playout_delay_10ms(&self) -> Option<(u16, u16)> {
        match self.playout_delay_ms[..] {
            [min, max] => Some(((min / 10) as u16, (max / 10) as u16)),
            _ => None,
        }
    }
}

/// `[operator]`: the simulated operator of `avatar study sim` (tablet-io's `operator:SHAPE:SEED`
/// source): a model of a person drawing a reference shape while watching the camera's view. Its
/// sources are cited in `tablet-io/src/operator.rs`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorSection {
    /// Median speed along the path over a trial, m/s; each trial's speed is this times
    /// `exp(N(0, speed_log_sd))`.
    pub speed_m_s: f64,
    pub speed_log_sd: f64,
    /// Each trial's size is the reference's times `N(1, size_sd)` (clamped to 0.7..1.15) ...
    pub size_sd: f64,
    /// ... and its centre is off the paper's by `N(0, position_sd_m)` per axis, m.
    pub position_sd_m: f64,
    /// Each stroke's log-time spread `sigma` of the sigma-lognormal model, drawn uniformly in
    /// this range (Plamondon's strokes: 0.1-0.45).
    pub stroke_sigma: [f64; 2],
    /// Consecutive strokes overlap by this share of a stroke's duration (0: the pen stops at
    /// every corner) ...
    pub stroke_overlap: f64,
    /// ... with a pause of `|N(0, stroke_pause_sd_s)|` between them, s.
    pub stroke_pause_sd_s: f64,
    /// Physiological tremor: amplitude (RMS per axis along the paper), m, and its band, Hz.
    pub tremor_rms_m: f64,
    pub tremor_band_hz: [f64; 2],
    /// While the frame does not show the pen tip: the hand drifts at this speed (a direction
    /// drawn for each time the view is lost), m/s ...
    pub drift_speed_m_s: f64,
    /// ... plus a random walk of this intensity, m/sqrt(s) (always, seen or not) ...
    pub drift_noise_m_sqrt_s: f64,
    /// ... and while it shows the tip, the error decays at this rate times the visible ink
    /// fraction, 1/s.
    pub correction_rate_per_s: f64,
    /// The visual feedback delay: the operator acts on the frame this old, ms.
    pub visual_delay_ms: f64,
    /// Visual acuity on the video, in the camera's pixels: the least detail the operator
    /// resolves. A stroke thinner than this is seen in proportion to its width, and an error of
    /// the hand smaller than this many pixels at the pen tip is not seen. About one pixel: 20/20
    /// vision resolves 1 arcminute (Snellen), and a pixel of a 24-inch 1080p screen at 60 cm
    /// subtends 1.6, so the display, not the eye, is the limit.
    pub acuity_px: f64,
    /// `te`: the view counts as bad when the tip is not visible or less than this share of the
    /// ink is; the operator then stops drawing and steers the camera.
    pub view_ok_ink_fraction: f64,
    /// `te`: reaction time before steering starts (and before drawing resumes), ms ...
    pub reaction_time_ms: f64,
    /// ... the time between two key presses, ms ...
    pub key_interval_ms: f64,
    /// ... at most this many keys per steering episode (then the operator draws on) ...
    pub max_keys_per_episode: u32,
    /// ... and at least this long between two episodes, ms.
    pub steering_refractory_ms: f64,
}

/// Which robot an arm is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RobotBackend {
    /// The simulator, over shared memory (the default everywhere).
    #[default]
    Sim,
    /// A Franka arm (or the simulator's FCI endpoint, `sim --fci`) over the Franka Control
    /// Interface: TCP and UDP at `address`.
    Fci,
}

/// `[arms.drawing]`, `[arms.camera]`: which robot the arm is, and where.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmRobotConfig {
    /// `"sim"` or `"fci"`.
    pub robot: RobotBackend,
    /// The arm's FCI address, `IP` (port 1337, the robot's) or `IP:PORT`; used when
    /// `robot = "fci"`, and where `sim --fci` serves the arm.
    #[serde(deserialize_with = "fci_address")]
    pub address: std::net::SocketAddr,
    /// Over FCI: the low-pass cut-off rt-control applies to the arm's torque before sending it,
    /// Hz (libfranka's `cutoff_frequency`; 1000: off). The simulator applies the same filter to
    /// its shared-memory arms itself (`[sim] torque_filter_cutoff_hz`).
    #[serde(default = "default_cutoff_hz")]
    pub cutoff_hz: f64,
    /// Over FCI: limit the torque's rate to 1000 Nm/s before sending (libfranka's `limit_rate`).
    #[serde(default = "yes")]
    pub limit_rate: bool,
}

fn default_cutoff_hz() -> f64 {
    100.0
}

fn yes() -> bool {
    true
}

fn fci_address<'de, D: serde::Deserializer<'de>>(d: D) -> Result<std::net::SocketAddr, D::Error> {
    let s = String::deserialize(d)?;
    parse_fci_address(&s).map_err(serde::de::Error::custom)
}

/// `IP` (port 1337) or `IP:PORT` as a socket address.
pub fn parse_fci_address(s: &str) -> Result<std::net::SocketAddr, String> {
    if let Ok(ip) = s.parse::<std::net::IpAddr>() {
        return Ok(std::net::SocketAddr::new(ip, 1337));
    }
    s.parse().map_err(|_| format!("'{s}' is not an IP address or IP:PORT"))
}

/// `[arms]`: the robot behind each arm. Absent: both simulated.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmsSection {
    /// The arm that draws.
    pub drawing: ArmRobotConfig,
    /// The arm that carries the camera.
    pub camera: ArmRobotConfig,
}

impl Default for ArmsSection {
    fn default() -> Self {
        let at = |ip: [u8; 4]| std::net::SocketAddr::from((ip, 1337));
        Self {
            drawing: ArmRobotConfig {
                robot: RobotBackend::Sim,
                address: at([127, 0, 0, 1]),
                cutoff_hz: default_cutoff_hz(),
                limit_rate: true,
            },
            camera: ArmRobotConfig {
                robot: RobotBackend::Sim,
                address: at([127, 0, 0, 2]),
                cutoff_hz: default_cutoff_hz(),
                limit_rate: true,
            },
        }
    }
}

impl ArmsSection {
    /// Whether any arm is driven over FCI.
    pub fn any_fci(&self) -> bool {
        self.drawing.robot == RobotBackend::Fci || self.camera.robot == RobotBackend::Fci
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// `[run]`.
    pub run: RunConfig,
    /// `[robot]`.
    pub robot: RobotConfig,
    /// `[scene]`.
    pub scene: SceneConfig,
    /// `[sim]`.
    pub sim: SimConfig,
    /// `[tablet]`.
    pub tablet: TabletConfig,
    /// `[control]`.
    pub control: ControlConfig,
    /// `[planner]`.
    pub planner: PlannerSection,
    /// `[camera]`.
    pub camera: CameraSection,
    /// `[console]`.
    pub console: ConsoleSection,
    /// `[operator]`.
    pub operator: OperatorSection,
    /// `[arms]`: the robot behind each arm.
    #[serde(default)]
    pub arms: ArmsSection,
    /// The file it was read from (not in the file).
    #[serde(skip)]
    pub source: PathBuf,
}

/// Panda Cartesian limits (REFERENCE.md sections 2 and 13): translation m/s, m/s^2, m/s^3;
/// rotation rad/s, rad/s^2.
const CART_V: f64 = 1.7;
const CART_A: f64 = 13.0;
const CART_J: f64 = 6500.0;
const CART_W: f64 = 2.5;
const CART_DW: f64 = 25.0;

impl Config {
    /// Reads, parses and checks `path`; relative paths inside are resolved against its folder.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::Read { file: path.to_path_buf(), reason: e.to_string() })?;
        Self::parse(&text, path)
    }

    /// Parses and checks `text` as if read from `path`.
    pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
        let mut c: Config =
            toml::from_str(text).map_err(|e| ConfigError::Parse { file: path.to_path_buf(), reason: e.to_string() })?;
        c.source = path.to_path_buf();
        let dir = path.parent().unwrap_or(Path::new("."));
        c.robot.urdf = dir.join(&c.robot.urdf);
        for p in &mut c.robot.package_paths {
            *p = dir.join(&*p);
        }
        c.check()?;
        Ok(c)
    }

    fn check(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: String| {
            Err(ConfigError::Invalid { file: self.source.clone(), key: key.to_string(), reason })
        };
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { bad(key, format!("must be a positive number, is {v}")) }
        };
        let finite = |key: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) { Ok(()) } else { bad(key, "must be finite".into()) }
        };
        if !(100..=100_000).contains(&self.run.period_us) {
            return bad("run.period_us", format!("{} is outside 100..=100000", self.run.period_us));
        }
        if self.run.lockstep_timeout_ms == 0 {
            return bad("run.lockstep_timeout_ms", "must be at least 1".into());
        }
        if !self.robot.urdf.is_file() {
            return bad("robot.urdf", format!("{} is not a file", self.robot.urdf.display()));
        }
        for (name, arm) in
            [("scene.drawing_arm", &self.scene.drawing_arm), ("scene.camera_arm", &self.scene.camera_arm)]
        {
            finite(&format!("{name}.base.xyz"), &arm.base.xyz)?;
            finite(&format!("{name}.base.rpy"), &arm.base.rpy)?;
            finite(&format!("{name}.q_start"), &arm.q_start)?;
        }
        finite("scene.table_height_m", &[self.scene.table_height_m])?;
        positive("scene.paper.size_m[0]", self.scene.paper.size_m[0])?;
        positive("scene.paper.size_m[1]", self.scene.paper.size_m[1])?;
        finite("scene.paper.nominal.xyz", &self.scene.paper.nominal.xyz)?;
        finite("scene.paper.nominal.rpy", &self.scene.paper.nominal.rpy)?;
        positive("scene.pen.length_m", self.scene.pen.length_m)?;
        positive("scene.pen.width_m", self.scene.pen.width_m)?;
        finite("scene.camera.mount.xyz", &self.scene.camera.mount.xyz)?;
        finite("scene.camera.mount.rpy", &self.scene.camera.mount.rpy)?;
        let s = &self.sim;
        if s.process.priority < 0 || s.process.priority > 99 {
            return bad("sim.process.priority", format!("{} is outside 0..=99", s.process.priority));
        }
        finite("sim.paper_error.xyz", &s.paper_error.xyz)?;
        finite("sim.paper_error.rpy", &s.paper_error.rpy)?;
        let p = &self.scene.pen.spring;
        positive("scene.pen.spring.stiffness_n_per_m", p.stiffness_n_per_m)?;
        positive("scene.pen.spring.travel_m", p.travel_m)?;
        positive("scene.pen.spring.hard_stop_stiffness_n_per_m", p.hard_stop_stiffness_n_per_m)?;
        positive("scene.pen.spring.friction_velocity_m_s", p.friction_velocity_m_s)?;
        positive("scene.pen.spring.ink_threshold_n", p.ink_threshold_n)?;
        if !(p.damping_n_s_per_m.is_finite() && p.damping_n_s_per_m >= 0.0) {
            return bad("scene.pen.spring.damping_n_s_per_m", "must be >= 0".into());
        }
        if !(p.friction_coefficient.is_finite() && (0.0..=2.0).contains(&p.friction_coefficient)) {
            return bad(
                "scene.pen.spring.friction_coefficient",
                format!("{} is outside [0, 2]", p.friction_coefficient),
            );
        }
        positive("sim.canvas_pixel_m", s.canvas_pixel_m)?;
        if self.scene.paper.size_m.iter().any(|l| l / s.canvas_pixel_m > 20_000.0) {
            return bad("sim.canvas_pixel_m", "gives a canvas over 20000 pixels on a side".into());
        }
        positive("sim.torque_filter_cutoff_hz", s.torque_filter_cutoff_hz)?;
        positive("sim.estimator_cutoff_hz", s.estimator_cutoff_hz)?;
        positive("sim.collision_force_n", s.collision_force_n)?;
        let t = &self.tablet;
        if t.process.priority < 0 || t.process.priority > 99 {
            return bad("tablet.process.priority", format!("{} is outside 0..=99", t.process.priority));
        }
        positive("tablet.rate_hz", t.rate_hz)?;
        positive("tablet.force_max_n", t.force_max_n)?;
        if !(t.force_min_n.is_finite() && t.force_min_n >= 0.0 && t.force_min_n <= t.force_max_n) {
            return bad("tablet.force_min_n", format!("{} must be within [0, tablet.force_max_n]", t.force_min_n));
        }
        positive("tablet.pen_up_height_m", t.pen_up_height_m)?;
        positive("tablet.shape_speed_m_s", t.shape_speed_m_s)?;
        let c = &self.control;
        if c.process.priority < 0 || c.process.priority > 99 {
            return bad("control.process.priority", format!("{} is outside 0..=99", c.process.priority));
        }
        if !(5..=25).contains(&c.calibration_points) {
            return bad("control.calibration_points", format!("{} is outside 5..=25", c.calibration_points));
        }
        positive("control.calibration_force_n", c.calibration_force_n)?;
        positive("control.calibration_press_s", c.calibration_press_s)?;
        positive("control.hover_height_m", c.hover_height_m)?;
        positive("control.move_speed_m_s", c.move_speed_m_s)?;
        if c.stale_target_ms == 0 {
            return bad("control.stale_target_ms", "must be at least 1".into());
        }
        if !(t.shape_margin_m.is_finite()
            && t.shape_margin_m >= 0.0
            && 2.0 * t.shape_margin_m < self.scene.paper.size_m[1])
        {
            return bad("tablet.shape_margin_m", "must be >= 0 and leave room on the paper".into());
        }
        let p = &self.planner;
        if p.process.priority < 0 || p.process.priority > 99 {
            return bad("planner.process.priority", format!("{} is outside 0..=99", p.process.priority));
        }
        if !(1..=1000).contains(&p.frame_ticks) {
            return bad("planner.frame_ticks", format!("{} is outside 1..=1000", p.frame_ticks));
        }
        if !(1..=5).contains(&p.samples_per_half_axis) {
            return bad("planner.samples_per_half_axis", format!("{} is outside 1..=5", p.samples_per_half_axis));
        }
        positive("planner.max_acceleration_m_s2", p.max_acceleration_m_s2)?;
        positive("planner.max_angular_acceleration_rad_s2", p.max_angular_acceleration_rad_s2)?;
        positive("planner.max_angular_velocity_rad_s", p.max_angular_velocity_rad_s)?;
        positive("planner.max_speed_m_s", p.max_speed_m_s)?;
        if p.grid.iter().any(|n| !(2..=256).contains(n)) {
            return bad("planner.grid", format!("{:?}: each must be within 2..=256", p.grid));
        }
        // 0: no memory (every drawn point weighs 1 however long unseen; the study's ablation).
        if !(p.memory_rate_per_s.is_finite() && p.memory_rate_per_s >= 0.0) {
            return bad("planner.memory_rate_per_s", format!("must be >= 0, is {}", p.memory_rate_per_s));
        }
        if !(p.undrawn_weight.is_finite() && p.undrawn_weight >= 0.0) {
            return bad("planner.undrawn_weight", "must be >= 0".into());
        }
        for (key, v) in
            [("planner.clearance_arm_m", p.clearance_arm_m), ("planner.clearance_table_m", p.clearance_table_m)]
        {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, format!("must be >= 0, is {v}"));
            }
        }
        if p.stale_state_ms == 0 {
            return bad("planner.stale_state_ms", "must be at least 1".into());
        }
        if p.lockstep_wait_ms == 0 || p.lockstep_wait_ms >= self.run.lockstep_timeout_ms {
            return bad(
                "planner.lockstep_wait_ms",
                format!("{} must be at least 1 and below run.lockstep_timeout_ms", p.lockstep_wait_ms),
            );
        }
        positive("planner.teleop_step_m", p.teleop_step_m)?;
        positive("planner.teleop_step_deg", p.teleop_step_deg)?;
        if p.objective != "readable" && p.objective != "seed" {
            return bad("planner.objective", format!("\"{}\" is neither \"readable\" nor \"seed\"", p.objective));
        }
        positive("planner.saturation_px_per_mm", p.saturation_px_per_mm)?;
        if !(p.grazing_floor_deg.is_finite() && (0.0..90.0).contains(&p.grazing_floor_deg)) {
            return bad("planner.grazing_floor_deg", format!("{} is outside [0, 90)", p.grazing_floor_deg));
        }
        if !(p.clearance_preferred_m.is_finite() && p.clearance_preferred_m >= 0.0) {
            return bad("planner.clearance_preferred_m", format!("must be >= 0, is {}", p.clearance_preferred_m));
        }
        if !(p.pen_tip_weight.is_finite() && p.pen_tip_weight >= 0.0) {
            return bad("planner.pen_tip_weight", format!("must be >= 0, is {}", p.pen_tip_weight));
        }
        if !(p.frame_margin.is_finite() && (0.0..=1.0).contains(&p.frame_margin)) {
            return bad("planner.frame_margin", format!("{} is outside [0, 1]", p.frame_margin));
        }
        let cam = &self.scene.camera;
        if cam.fov_deg.iter().any(|a| !(a.is_finite() && *a > 0.0 && *a < 180.0)) {
            return bad("scene.camera.fov_deg", format!("{:?}: each must be within (0, 180)", cam.fov_deg));
        }
        let [w, h] = cam.resolution;
        if !(16..=3840).contains(&w) || !(16..=2160).contains(&h) || w % 2 != 0 || h % 2 != 0 {
            return bad(
                "scene.camera.resolution",
                format!("{:?}: width and height must be even, 16..=3840 by 16..=2160", cam.resolution),
            );
        }
        let c = &self.camera;
        if !(50..=50_000).contains(&c.video_bitrate_kbps) {
            return bad("camera.video_bitrate_kbps", format!("{} is outside 50..=50000", c.video_bitrate_kbps));
        }
        positive("camera.idr_interval_s", c.idr_interval_s)?;
        positive("camera.legible_px_per_mm", c.legible_px_per_mm)?;
        if c.lockstep_lead_frames == 0 {
            return bad("camera.lockstep_lead_frames", "must be at least 1".into());
        }
        if c.lockstep_wait_ms == 0 || c.lockstep_wait_ms >= self.run.lockstep_timeout_ms {
            return bad(
                "camera.lockstep_wait_ms",
                format!("{} must be at least 1 and below run.lockstep_timeout_ms", c.lockstep_wait_ms),
            );
        }
        self.check_console()?;
        self.check_operator()?;
        self.check_physical()
    }

    fn check_operator(&self) -> Result<(), ConfigError> {
        let o = &self.operator;
        let within = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(ConfigError::Invalid {
                    file: self.source.clone(),
                    key: format!("operator.{key}"),
                    reason: format!("{v} is outside [{lo}, {hi}]"),
                })
            }
        };
        within("speed_m_s", o.speed_m_s, 0.005, 1.0)?;
        within("speed_log_sd", o.speed_log_sd, 0.0, 1.0)?;
        within("size_sd", o.size_sd, 0.0, 0.3)?;
        within("position_sd_m", o.position_sd_m, 0.0, 0.05)?;
        within("stroke_sigma[0]", o.stroke_sigma[0], 0.05, 1.0)?;
        within("stroke_sigma[1]", o.stroke_sigma[1], o.stroke_sigma[0], 1.0)?;
        within("stroke_overlap", o.stroke_overlap, 0.0, 0.9)?;
        within("stroke_pause_sd_s", o.stroke_pause_sd_s, 0.0, 2.0)?;
        within("tremor_rms_m", o.tremor_rms_m, 0.0, 0.005)?;
        within("tremor_band_hz[0]", o.tremor_band_hz[0], 0.5, 40.0)?;
        within("tremor_band_hz[1]", o.tremor_band_hz[1], o.tremor_band_hz[0], 40.0)?;
        within("drift_speed_m_s", o.drift_speed_m_s, 0.0, 0.1)?;
        within("drift_noise_m_sqrt_s", o.drift_noise_m_sqrt_s, 0.0, 0.05)?;
        within("correction_rate_per_s", o.correction_rate_per_s, 0.0, 100.0)?;
        within("visual_delay_ms", o.visual_delay_ms, 0.0, 1000.0)?;
        within("view_ok_ink_fraction", o.view_ok_ink_fraction, 0.0, 1.0)?;
        within("acuity_px", o.acuity_px, 0.1, 20.0)?;
        within("reaction_time_ms", o.reaction_time_ms, 0.0, 2000.0)?;
        within("key_interval_ms", o.key_interval_ms, 33.0, 5000.0)?;
        within("max_keys_per_episode", o.max_keys_per_episode as f64, 1.0, 1000.0)?;
        within("steering_refractory_ms", o.steering_refractory_ms, 0.0, 60_000.0)
    }

    fn check_console(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: String| {
            Err(ConfigError::Invalid { file: self.source.clone(), key: key.to_string(), reason })
        };
        let c = &self.console;
        if c.process.priority < 0 || c.process.priority > 99 {
            return bad("console.process.priority", format!("{} is outside 0..=99", c.process.priority));
        }
        if let Err(e) = c.listen.parse::<std::net::SocketAddr>() {
            return bad(
                "console.listen",
                format!("'{}' is not an address and port such as 127.0.0.1:8080 ({e})", c.listen),
            );
        }
        if !(c.state_rate_hz.is_finite() && (10.0..=240.0).contains(&c.state_rate_hz)) {
            return bad("console.state_rate_hz", format!("{} is outside 10..=240", c.state_rate_hz));
        }
        // The pen must be up within 150 ms of a lost connection (issue 11): the stale age plus one
        // tablet period plus rt-control's lift.
        if !(20..=120).contains(&c.pen_stale_ms) {
            return bad(
                "console.pen_stale_ms",
                format!(
                    "{} is outside 20..=120 (the pen must lift within 150 ms of a lost connection)",
                    c.pen_stale_ms
                ),
            );
        }
        if !(2..=48).contains(&c.fec_media_packets) {
            return bad("console.fec_media_packets", format!("{} is outside 2..=48", c.fec_media_packets));
        }
        if c.fec_repair_packets == 0 || c.fec_repair_packets > c.fec_media_packets {
            return bad(
                "console.fec_repair_packets",
                format!("{} must be at least 1 and at most fec_media_packets", c.fec_repair_packets),
            );
        }
        match c.playout_delay_ms[..] {
            [] => {}
            [min, max] if min <= max && max <= 40_950 && min % 10 == 0 && max % 10 == 0 => {}
            ref d => {
                return bad(
                    "console.playout_delay_ms",
                    format!(
                        "{d:?} is not [] or [min, max] with min <= max <= 40950 in steps of 10 ms (the extension's units)"
                    ),
                );
            }
        }
        Ok(())
    }

    /// Values that parse and are positive but no Panda, pen or tablet could have: each is refused
    /// naming the key, the value and the bound with where the bound comes from.
    fn check_physical(&self) -> Result<(), ConfigError> {
        let within = |key: &str, v: f64, lo: f64, hi: f64, why: &str| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(ConfigError::Invalid {
                    file: self.source.clone(),
                    key: key.to_string(),
                    reason: format!("{v} is outside [{lo}, {hi}] ({why})"),
                })
            }
        };
        let (s, t, c, p) = (&self.sim, &self.tablet, &self.control, &self.planner);
        let pen = "a spring-loaded pen";
        within("scene.pen.spring.stiffness_n_per_m", self.scene.pen.spring.stiffness_n_per_m, 100.0, 1e5, pen)?;
        within("scene.pen.spring.travel_m", self.scene.pen.spring.travel_m, 1e-3, 0.05, pen)?;
        within(
            "scene.pen.spring.hard_stop_stiffness_n_per_m",
            self.scene.pen.spring.hard_stop_stiffness_n_per_m,
            1e3,
            1e6,
            pen,
        )?;
        within("scene.pen.spring.damping_n_s_per_m", self.scene.pen.spring.damping_n_s_per_m, 0.0, 1000.0, pen)?;
        within("sim.collision_force_n", s.collision_force_n, 5.0, 150.0, "the Panda's collision thresholds")?;
        within(
            "sim.torque_filter_cutoff_hz",
            s.torque_filter_cutoff_hz,
            1.0,
            1000.0,
            "libfranka's low-pass, below the 1 kHz rate",
        )?;
        within("sim.estimator_cutoff_hz", s.estimator_cutoff_hz, 1.0, 500.0, "below the Nyquist rate of 1 kHz")?;
        // A pen force the collision reflex would not stop at once, and a person's pressure.
        let f_hi = (0.5 * s.collision_force_n).min(30.0);
        within("tablet.force_max_n", t.force_max_n, 0.1, f_hi, "at most half of sim.collision_force_n and 30 N")?;
        within(
            "control.calibration_force_n",
            c.calibration_force_n,
            0.1,
            f_hi,
            "at most half of sim.collision_force_n and 30 N",
        )?;
        within("tablet.rate_hz", t.rate_hz, 10.0, 1000.0, "a tablet reports at 100-200 Hz, at most once a tick")?;
        let k = 1e6 / (t.rate_hz * self.run.period_us as f64);
        if (k - k.round()).abs() > 1e-9 * k.round() {
            return Err(ConfigError::Invalid {
                file: self.source.clone(),
                key: "tablet.rate_hz".into(),
                reason: format!(
                    "{} with run.period_us = {}: a sample must span a whole number of robot ticks",
                    t.rate_hz, self.run.period_us
                ),
            });
        }
        within("tablet.pen_up_height_m", t.pen_up_height_m, 1e-3, 0.1, "the hover above the paper")?;
        within("tablet.shape_speed_m_s", t.shape_speed_m_s, 1e-3, CART_V, "the Panda's 1.7 m/s")?;
        within("control.hover_height_m", c.hover_height_m, 1e-3, 0.1, "the hover above the paper")?;
        within("control.move_speed_m_s", c.move_speed_m_s, 1e-3, CART_V, "the Panda's 1.7 m/s")?;
        within("control.calibration_press_s", c.calibration_press_s, 0.05, 10.0, "a touch")?;
        within(
            "control.stale_target_ms",
            c.stale_target_ms as f64,
            1.0,
            1000.0,
            "a lost stream must lift the pen within a second",
        )?;
        within("run.max_lost_in_a_row", self.run.max_lost_in_a_row as f64, 0.0, 20.0, "libfranka stops after 20")?;
        within("scene.pen.length_m", self.scene.pen.length_m, 0.01, 0.5, "a pen on the flange")?;
        within("scene.pen.width_m", self.scene.pen.width_m, 1e-4, 0.01, "a pen's line")?;
        within("scene.pen.barrel_radius_m", self.scene.pen.barrel_radius_m, 1e-3, 0.05, "a pen's barrel")?;
        within(
            "scene.pen.tip_length_m",
            self.scene.pen.tip_length_m,
            1e-3,
            0.5 * self.scene.pen.length_m,
            "a pen's tip, at most half the pen",
        )?;
        let sh = &c.shaping;
        let k = |name: &str| format!("control.shaping.{name}");
        within(&k("tangential_speed_m_s"), sh.tangential_speed_m_s, 1e-3, CART_V, "the Panda's 1.7 m/s")?;
        within(&k("normal_speed_m_s"), sh.normal_speed_m_s, 1e-3, CART_V, "the Panda's 1.7 m/s")?;
        within(
            &k("tangential_acceleration_m_s2"),
            sh.tangential_acceleration_m_s2,
            1e-2,
            CART_A,
            "the Panda's 13 m/s^2",
        )?;
        within(&k("normal_acceleration_m_s2"), sh.normal_acceleration_m_s2, 1e-2, CART_A, "the Panda's 13 m/s^2")?;
        within(&k("tangential_jerk_m_s3"), sh.tangential_jerk_m_s3, 1.0, CART_J, "the Panda's 6500 m/s^3")?;
        within(&k("normal_jerk_m_s3"), sh.normal_jerk_m_s3, 1.0, CART_J, "the Panda's 6500 m/s^3")?;
        within(&k("angular_speed_rad_s"), sh.angular_speed_rad_s, 1e-3, CART_W, "the Panda's 2.5 rad/s")?;
        within(
            &k("angular_acceleration_rad_s2"),
            sh.angular_acceleration_rad_s2,
            1e-2,
            CART_DW,
            "the Panda's 25 rad/s^2",
        )?;
        within(&k("angular_jerk_rad_s3"), sh.angular_jerk_rad_s3, 1.0, 1e5, "a finite angular jerk")?;
        within(&k("joint_velocity_fraction"), sh.joint_velocity_fraction, 0.05, 1.0, "a share of the joint limit")?;
        within(
            &k("joint_acceleration_fraction"),
            sh.joint_acceleration_fraction,
            0.05,
            1.0,
            "a share of the joint limit",
        )?;
        // The tangential and normal bounds hold separately: their combination must be a Panda's.
        let v = sh.tangential_speed_m_s.hypot(sh.normal_speed_m_s);
        within(&k("tangential_speed_m_s and normal_speed_m_s together"), v, 0.0, CART_V, "the Panda's 1.7 m/s")?;
        let a = sh.tangential_acceleration_m_s2.hypot(sh.normal_acceleration_m_s2);
        within(
            &k("tangential_acceleration_m_s2 and normal_acceleration_m_s2 together"),
            a,
            0.0,
            CART_A,
            "the Panda's 13 m/s^2",
        )?;
        within("planner.max_speed_m_s", p.max_speed_m_s, 1e-3, CART_V, "the Panda's 1.7 m/s")?;
        within("planner.max_acceleration_m_s2", p.max_acceleration_m_s2, 1e-2, CART_A, "the Panda's 13 m/s^2")?;
        within(
            "planner.max_angular_velocity_rad_s",
            p.max_angular_velocity_rad_s,
            1e-3,
            CART_W,
            "the Panda's 2.5 rad/s",
        )?;
        within(
            "planner.max_angular_acceleration_rad_s2",
            p.max_angular_acceleration_rad_s2,
            1e-2,
            CART_DW,
            "the Panda's 25 rad/s^2",
        )?;
        Ok(())
    }

    /// The nominal paper in the drawing arm's base frame, `T_bR_paper = T_w_bR^-1 T_w_paper`,
    /// from `scene.drawing_arm.base` and `scene.paper.nominal`: where rt-control starts its
    /// calibration and what tablet-io maps samples onto until the calibration arrives.
    pub fn nominal_t_br_paper(&self) -> Isometry3<f64> {
        self.scene.drawing_arm.base.to_isometry().inverse() * self.scene.paper.nominal.to_isometry()
    }

    /// Checks both arms' start configurations against the joint limits, `(lower, upper)` per
    /// joint in `q` order: the robot model's (`robot_model::Model::joint_limits`, from the URDF),
    /// the one source of them. Every process that loads the model calls it before it starts.
    pub fn check_start_within(&self, limits: &[(f64, f64)]) -> Result<(), ConfigError> {
        for (name, arm) in
            [("scene.drawing_arm", &self.scene.drawing_arm), ("scene.camera_arm", &self.scene.camera_arm)]
        {
            if limits.len() != arm.q_start.len() {
                return Err(ConfigError::Invalid {
                    file: self.source.clone(),
                    key: format!("{name}.q_start"),
                    reason: format!("{} joints, but the robot model has {}", arm.q_start.len(), limits.len()),
                });
            }
            for (i, (q, (lo, hi))) in arm.q_start.iter().zip(limits).enumerate() {
                if !(*q >= *lo && *q <= *hi) {
                    return Err(ConfigError::Invalid {
                        file: self.source.clone(),
                        key: format!("{name}.q_start"),
                        reason: format!("joint {} = {q} is outside the URDF's limits [{lo}, {hi}]", i + 1),
                    });
                }
            }
        }
        Ok(())
    }

    /// Robot ticks per tablet sample (a pen target): `1 / (tablet.rate_hz * run.period)`, 5 for
    /// 200 Hz at 1 ms; a whole number of at least 1 in any loaded config.
    pub fn ticks_per_pen_target(&self) -> u64 {
        ((1e6 / self.tablet.rate_hz) / self.run.period_us as f64).round().max(1.0) as u64
    }

    /// The default file of this repository (`config/avatar.toml`).
    pub fn default_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/avatar.toml")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_text() -> String {
        std::fs::read_to_string(Config::default_path()).unwrap()
    }

    fn parse(text: &str) -> Result<Config, ConfigError> {
        Config::parse(text, &Config::default_path())
    }

    #[test]
    fn a_tablet_rate_that_splits_a_tick_is_refused() {
        let c = parse(&default_text()).unwrap();
        assert_eq!(c.ticks_per_pen_target(), 5);
        let t = default_text().replace("rate_hz = 200.0", "rate_hz = 300.0");
        assert_ne!(t, default_text());
        let e = parse(&t).unwrap_err().to_string();
        assert!(e.contains("tablet.rate_hz") && e.contains("whole number"), "{e}");
    }

    #[test]
    fn the_shipped_config_loads() {
        let c = Config::load(&Config::default_path()).unwrap();
        assert_eq!(c.run.mode, Mode::Lockstep);
        assert_eq!(c.run.period_us, 1000);
        assert!(c.robot.urdf.is_file());
    }

    #[test]
    fn a_missing_key_is_named() {
        let text = default_text().replace("stiffness_n_per_m = 2000.0\n", "");
        let e = parse(&text).unwrap_err().to_string();
        assert!(e.contains("stiffness_n_per_m") && e.contains("avatar.toml"), "{e}");
    }

    #[test]
    fn an_unknown_key_is_named() {
        let text = default_text().replace("[sim]\n", "[sim]\nstifness = 3\n");
        let e = parse(&text).unwrap_err().to_string();
        assert!(e.contains("stifness"), "{e}");
    }

    #[test]
    fn a_bad_value_is_named_with_its_full_key() {
        let text = default_text().replace("travel_m = 0.008", "travel_m = -0.008");
        let e = parse(&text).unwrap_err().to_string();
        assert!(e.contains("scene.pen.spring.travel_m"), "{e}");
        let text = default_text().replace("mode = \"lockstep\"", "mode = \"fast\"");
        let e = parse(&text).unwrap_err().to_string();
        assert!(e.contains("fast"), "{e}");
    }

    #[test]
    fn the_playout_delay_is_a_range_in_the_extensions_steps_or_nothing() {
        let line = "playout_delay_ms = [0, 0]";
        assert!(default_text().contains(line));
        assert_eq!(parse(&default_text()).unwrap().console.playout_delay_10ms(), Some((0, 0)));
        let with = |v: &str| parse(&default_text().replace(line, &format!("playout_delay_ms = {v}")));
        assert_eq!(with("[]").unwrap().console.playout_delay_10ms(), None);
        assert_eq!(with("[20, 100]").unwrap().console.playout_delay_10ms(), Some((2, 10)));
        for bad in ["[100, 20]", "[0, 41000]", "[5, 10]", "[0]", "[0, 10, 20]"] {
            let e = with(bad).unwrap_err().to_string();
            assert!(e.contains("console.playout_delay_ms") && e.contains("steps of 10 ms"), "{bad}: {e}");
        }
    }

    #[test]
    fn values_no_pen_or_panda_could_have_are_refused_naming_the_key_and_the_bound() {
        for (from, to, key) in [
            ("stiffness_n_per_m = 2000.0", "stiffness_n_per_m = 1e12", "scene.pen.spring.stiffness_n_per_m"),
            ("force_max_n = 5.0", "force_max_n = 10000.0", "tablet.force_max_n"),
            ("tangential_speed_m_s = 1.0", "tangential_speed_m_s = 5.0", "control.shaping.tangential_speed_m_s"),
            ("stale_target_ms = 100", "stale_target_ms = 600000", "control.stale_target_ms"),
        ] {
            let text = default_text().replace(from, to);
            assert_ne!(text, default_text(), "{from}");
            let e = parse(&text).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains("outside ["), "{e}");
        }
    }

    #[test]
    fn a_start_outside_the_joint_limits_is_rejected() {
        // The Panda's limits (REFERENCE.md section 2), as the URDF gives them.
        let limits: Vec<(f64, f64)> = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
            .into_iter()
            .zip([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
            .collect();
        let line = "q_start = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]";
        assert!(default_text().contains(line));
        parse(&default_text()).unwrap().check_start_within(&limits).unwrap();
        let text = default_text().replacen(line, "q_start = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]", 1);
        let e = parse(&text).unwrap().check_start_within(&limits).unwrap_err().to_string();
        assert!(e.contains("scene.drawing_arm.q_start") && e.contains("joint 4") && e.contains("URDF"), "{e}");
        let e = parse(&default_text()).unwrap().check_start_within(&limits[..6]).unwrap_err().to_string();
        assert!(e.contains("7 joints, but the robot model has 6"), "{e}");
    }
}
