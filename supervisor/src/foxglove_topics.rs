//! The run log's Foxglove topics: what Foxglove (or its open-source fork Lichtblick) shows with no
//! plugin, derived from the raw records as the supervisor logs them (never in a real-time
//! process). The raw channels stay the lossless record; these are for looking.
//!
//! | topic | schema | rate |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransforms`: every link of both arms (`drawing/<link>`, `camera/<link>`, from forward kinematics of the measured joints), `drawing/pen_tip`, `camera/camera`, `paper` (the true sheet) and `paper_nominal` under `world`; `paper_calibrated` once calibrated | 100 Hz |
//! | `/pen/measured`, `/pen/desired` | `foxglove.PoseInFrame` in `drawing/panda_link0` (the arm's base, bR) | 100 Hz |
//! | `/camera/pose` | `foxglove.PoseInFrame` in `world` | 100 Hz |
//! | `/pen/control` | `pencontrol.PenControl`: phase, contact, forces, tank energy, lag | 100 Hz |
//! | `/pen/wrench` | `penwrench.PenWrench`: the drawing arm's estimated external wrench | 100 Hz |
//! | `/tablet` | `tabletinput.TabletInput`: each tablet sample and the target made of it | 200 Hz |
//! | `/viewpoint` | `viewpoint.Viewpoint`: the planner's report of each camera frame | 30 Hz |
//! | `/sim/contact` | `simcontact.SimContact`: the simulator's true force, contact and ink | 100 Hz |
//! | `/camera/video` | `foxglove.CompressedVideo`: the camera process's H.264 (Annex B, one frame a message, an IDR with SPS and PPS every 2 s) in frame `camera/camera` | 30 Hz |
//! | `/camera/view` | `cameraview.CameraView`: the visible ink, render and encode times, frame size | 30 Hz |
//!
//! Times: each message's log time and its `timestamp` are the robot's simulated time from the
//! run's start (tick x period), as on the raw channels.

use foxglove::Encode;
use foxglove::messages::{
    CompressedVideo, FrameTransform, FrameTransforms, Pose, PoseInFrame, Quaternion, Timestamp, Vector3,
};
use nalgebra::{Isometry3, UnitQuaternion};
use robot_model::{Data, Model};
use shm_types::{
    CameraReport, ControllerFeedback, PaperCalibration, PenTarget, Phase, RobotState, SimTruth, VideoHeader,
    ViewpointReport, buttons,
};

use avatar_core::config::Config;

use crate::run_log::RunLog;

/// The Foxglove topics are written every this many ticks (100 Hz at 1 kHz).
const EVERY_TICKS: u64 = 10;

/// The camera process's report of a frame, for plots.
#[derive(Debug, Clone, Encode)]
pub(crate) struct CameraView {
    /// Share of the inked sheet the frame shows unoccluded, 0..1.
    pub visible_ink_fraction: f64,
    pub render_ms: f64,
    pub encode_ms: f64,
    /// The frame's H.264 access unit, bytes.
    pub video_bytes: u64,
    pub keyframe: bool,
}

/// rt-control's state of the pen, for plots.
#[derive(Debug, Clone, Encode)]
pub(crate) struct PenControl {
    /// rt-control's phase, as a number (`shm_types::Phase`) and by name.
    pub phase: u32,
    pub phase_name: String,
    /// rt-control's contact decision.
    pub contact: bool,
    /// Measured normal force (rt-control's estimate), N.
    pub force_n: f64,
    /// Desired normal force, N.
    pub force_d_n: f64,
    /// Energy left in the passivity tank, J.
    pub tank_energy_j: f64,
    /// How far rt-control's clock is behind the operator's, ms (0 outside teleoperation).
    pub lag_ms: f64,
    /// Desired minus measured tip position in bR, mm.
    pub error_mm: [f64; 3],
}

/// The simulator's ground truth at the pen tip.
#[derive(Debug, Clone, Encode)]
pub(crate) struct SimContact {
    /// Normal force of the paper on the pen, N.
    pub normal_force_n: f64,
    pub in_contact: bool,
    pub inking: bool,
    /// How far the pen's spring is compressed, mm.
    pub pen_compression_mm: f64,
    /// The tip in the paper's frame, mm.
    pub tip_on_paper_mm: [f64; 3],
}

/// The drawing arm's estimated external wrench at the pen tip, in its base frame: the wrench the
/// robot applies to the paper (libfranka's `O_F_ext_hat_K`).
#[derive(Debug, Clone, Encode)]
pub(crate) struct PenWrench {
    pub force_n: [f64; 3],
    pub torque_nm: [f64; 3],
    /// Force along the paper's normal (the calibrated one once known), N.
    pub normal_force_n: f64,
}

/// One tablet sample and the pen target made of it.
#[derive(Debug, Clone, Encode)]
pub(crate) struct TabletInput {
    /// Normalised tablet position, 0..1.
    pub x: f64,
    pub y: f64,
    /// Normalised pressure, 0..1.
    pub pressure: f64,
    pub altitude_rad: f64,
    pub azimuth_rad: f64,
    pub touch: bool,
    pub in_range: bool,
    /// The target: pen down, and its force, N.
    pub pen_down: bool,
    pub force_n: f64,
}

/// The planner's report of one camera frame.
#[derive(Debug, Clone, Encode)]
pub(crate) struct Viewpoint {
    /// Normalised viewpoint quality of the measured camera pose, and of the planner's target.
    pub quality: f64,
    pub quality_target: f64,
    pub pen_tip_visible: bool,
    pub reachable: bool,
    /// Camera arm to drawing arm, m.
    pub clearance_arm_m: f64,
    /// The planner's step, ms.
    pub step_ms: f64,
    pub drawn_points: u32,
}

/// The channels, in the order they are added.
#[derive(Clone, Copy)]
enum Topic {
    Tf,
    PenMeasured,
    PenDesired,
    Camera,
    Control,
    Wrench,
    Tablet,
    Viewpoint,
    Sim,
    Video,
    View,
}

pub(crate) struct FoxgloveTopics {
    channels: [u16; 11],
    model: Model,
    data: Data,
    /// Each arm's base in the world.
    t_w_base: [Isometry3<f64>; 2],
    t_w_paper: Isometry3<f64>,
    t_w_paper_nominal: Isometry3<f64>,
    /// Flange to pen tip, flange to camera.
    t_flange_tip: Isometry3<f64>,
    t_flange_cam: Isometry3<f64>,
    flange: usize,
    /// `<arm>/<link>` for each body of each arm.
    frames: [Vec<String>; 2],
    /// The paper's normal in bR (nominal until calibrated).
    paper_normal_br: nalgebra::Vector3<f64>,
    /// The calibrated paper in bR, once rt-control has published it.
    t_br_paper_calibrated: Option<Isometry3<f64>>,
    period_ns: u64,
    /// A message's bytes, reused.
    buf: Vec<u8>,
}

fn timestamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn pose(t: &Isometry3<f64>) -> Pose {
    let (p, q) = (t.translation.vector, t.rotation);
    Pose {
        position: Some(Vector3 { x: p.x, y: p.y, z: p.z }),
        orientation: Some(Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }),
    }
}

fn transform(ns: u64, parent: &str, child: &str, t: &Isometry3<f64>) -> FrameTransform {
    let Pose { position, orientation } = pose(t);
    FrameTransform {
        timestamp: Some(timestamp(ns)),
        parent_frame_id: parent.to_string(),
        child_frame_id: child.to_string(),
        translation: position,
        rotation: orientation,
    }
}

impl FoxgloveTopics {
    /// Declares the channels in `log`; the model and the scene come from the run's config.
    pub(crate) fn new(log: &mut RunLog, cfg: &Config) -> Result<Self, String> {
        let model = Model::from_urdf(&cfg.robot.urdf).map_err(|e| format!("{}: {e}", cfg.robot.urdf.display()))?;
        let flange = model
            .frame_id(&cfg.robot.flange_frame)
            .ok_or_else(|| format!("robot.flange_frame {:?} is not a link of the URDF", cfg.robot.flange_frame))?;
        let frames = ["drawing", "camera"].map(|arm| model.frame_names().map(|n| format!("{arm}/{n}")).collect());
        let channels = [
            log.add_channel::<FrameTransforms>("/tf")?,
            log.add_channel::<PoseInFrame>("/pen/measured")?,
            log.add_channel::<PoseInFrame>("/pen/desired")?,
            log.add_channel::<PoseInFrame>("/camera/pose")?,
            log.add_channel::<PenControl>("/pen/control")?,
            log.add_channel::<PenWrench>("/pen/wrench")?,
            log.add_channel::<TabletInput>("/tablet")?,
            log.add_channel::<Viewpoint>("/viewpoint")?,
            log.add_channel::<SimContact>("/sim/contact")?,
            log.add_channel::<CompressedVideo>("/camera/video")?,
            log.add_channel::<CameraView>("/camera/view")?,
        ];
        let t_w_paper_nominal = cfg.scene.paper.nominal.to_isometry();
        let nominal_br = cfg.nominal_t_br_paper();
        Ok(Self {
            channels,
            data: Data::new(&model),
            model,
            t_w_base: [cfg.scene.drawing_arm.base.to_isometry(), cfg.scene.camera_arm.base.to_isometry()],
            t_w_paper: t_w_paper_nominal * cfg.sim.paper_error.to_isometry(),
            t_w_paper_nominal,
            t_flange_tip: Isometry3::translation(0.0, 0.0, cfg.scene.pen.length_m),
            t_flange_cam: cfg.scene.camera.mount.to_isometry(),
            flange,
            frames,
            paper_normal_br: nominal_br.rotation * nalgebra::Vector3::z(),
            t_br_paper_calibrated: None,
            period_ns: cfg.run.period_us * 1000,
            buf: Vec::with_capacity(4096),
        })
    }

    fn write<T: Encode>(&mut self, log: &mut RunLog, topic: Topic, ns: u64, msg: &T) -> Result<(), String> {
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(|e| format!("encoding a Foxglove message: {e}"))?;
        log.message(self.channels[topic as usize], ns, &self.buf)
    }

    /// Every [`EVERY_TICKS`]th state: both arms' frames, the measured pen and camera poses, the
    /// wrench.
    pub(crate) fn state(&mut self, log: &mut RunLog, s: &RobotState) -> Result<(), String> {
        if !s.tick.is_multiple_of(EVERY_TICKS) {
            return Ok(());
        }
        let ns = s.tick * self.period_ns;
        let mut transforms = Vec::with_capacity(2 * self.model.bodies.len() + 6);
        transforms.push(transform(ns, "world", "paper", &self.t_w_paper));
        transforms.push(transform(ns, "world", "paper_nominal", &self.t_w_paper_nominal));
        let mut t_base_flange = [Isometry3::identity(); 2];
        for arm in 0..2 {
            robot_model::fk(&self.model, &mut self.data, &s.arms[arm].q);
            let frames = &self.frames[arm];
            transforms.push(transform(ns, "world", &frames[0], &self.t_w_base[arm]));
            for (i, body) in self.model.bodies.iter().enumerate() {
                if let Some(p) = body.parent {
                    transforms.push(transform(ns, &frames[p], &frames[i], &self.data.parent_m_i[i].to_isometry()));
                }
            }
            t_base_flange[arm] = self.data.o_m_i[self.flange].to_isometry();
        }
        let flange = |arm: usize| &self.frames[arm][self.flange];
        transforms.push(transform(ns, flange(0), "drawing/pen_tip", &self.t_flange_tip));
        transforms.push(transform(ns, flange(1), "camera/camera", &self.t_flange_cam));
        if let Some(t) = &self.t_br_paper_calibrated {
            transforms.push(transform(ns, &self.frames[0][0], "paper_calibrated", t));
        }
        self.write(log, Topic::Tf, ns, &FrameTransforms { transforms })?;

        let tip_br = t_base_flange[0] * self.t_flange_tip;
        let base = self.frames[0][0].clone();
        let measured = PoseInFrame { timestamp: Some(timestamp(ns)), frame_id: base, pose: Some(pose(&tip_br)) };
        self.write(log, Topic::PenMeasured, ns, &measured)?;
        let cam_w = self.t_w_base[1] * t_base_flange[1] * self.t_flange_cam;
        let camera = PoseInFrame { timestamp: Some(timestamp(ns)), frame_id: "world".into(), pose: Some(pose(&cam_w)) };
        self.write(log, Topic::Camera, ns, &camera)?;
        let w = &s.arms[0].o_f_ext_hat_k;
        let force = nalgebra::Vector3::new(w[0], w[1], w[2]);
        let wrench = PenWrench {
            force_n: [w[0], w[1], w[2]],
            torque_nm: [w[3], w[4], w[5]],
            normal_force_n: -force.dot(&self.paper_normal_br),
        };
        self.write(log, Topic::Wrench, ns, &wrench)
    }

    /// Every [`EVERY_TICKS`]th feedback: the desired pen pose and the controller's plot fields.
    pub(crate) fn feedback(&mut self, log: &mut RunLog, f: &ControllerFeedback) -> Result<(), String> {
        if !f.tick.is_multiple_of(EVERY_TICKS) {
            return Ok(());
        }
        let ns = f.tick * self.period_ns;
        let phase = Phase::from_u32(f.phase);
        let p = nalgebra::Vector3::from(f.p_br_pen_d);
        // rt-control's last word (phase stopped) carries no pose.
        if phase != Some(Phase::Stopped) {
            let [i, j, k, w] = f.q_br_pen_d;
            let rotation = UnitQuaternion::new_normalize(nalgebra::Quaternion::new(w, i, j, k));
            let desired = PoseInFrame {
                timestamp: Some(timestamp(ns)),
                frame_id: self.frames[0][0].clone(),
                pose: Some(pose(&Isometry3::from_parts(p.into(), rotation))),
            };
            self.write(log, Topic::PenDesired, ns, &desired)?;
        }
        let error = (p - nalgebra::Vector3::from(f.p_br_pen)) * 1e3;
        let control = PenControl {
            phase: f.phase,
            phase_name: phase.map_or("unknown", |p| p.as_str()).to_string(),
            contact: f.contact == 1,
            force_n: f.force_n,
            force_d_n: f.force_d_n,
            tank_energy_j: f.tank_energy_j,
            // `followed_tick` is 0 outside teleoperation: no lag then.
            lag_ms: if f.followed_tick == 0 {
                0.0
            } else {
                f.tick.saturating_sub(f.followed_tick) as f64 * self.period_ns as f64 * 1e-6
            },
            error_mm: [error.x, error.y, error.z],
        };
        self.write(log, Topic::Control, ns, &control)
    }

    /// Every [`EVERY_TICKS`]th truth of the simulator.
    pub(crate) fn truth(&mut self, log: &mut RunLog, t: &SimTruth) -> Result<(), String> {
        if !t.tick.is_multiple_of(EVERY_TICKS) {
            return Ok(());
        }
        let contact = SimContact {
            normal_force_n: t.normal_force_n,
            in_contact: t.in_contact == 1,
            inking: t.inking == 1,
            pen_compression_mm: t.pen_compression_m * 1e3,
            tip_on_paper_mm: t.p_paper_pen.map(|v| v * 1e3),
        };
        self.write(log, Topic::Sim, t.tick * self.period_ns, &contact)
    }

    /// Each pen target and its tablet sample.
    pub(crate) fn target(&mut self, log: &mut RunLog, p: &PenTarget) -> Result<(), String> {
        let s = &p.sample;
        let input = TabletInput {
            x: s.x,
            y: s.y,
            pressure: s.pressure,
            altitude_rad: s.altitude_rad,
            azimuth_rad: s.azimuth_rad,
            touch: s.buttons & buttons::TOUCH != 0,
            in_range: s.buttons & buttons::IN_RANGE != 0,
            pen_down: p.pen_down == 1,
            force_n: p.force_n,
        };
        self.write(log, Topic::Tablet, p.tick * self.period_ns, &input)
    }

    /// The planner's report of a camera frame.
    pub(crate) fn viewpoint(&mut self, log: &mut RunLog, v: &ViewpointReport) -> Result<(), String> {
        let report = Viewpoint {
            quality: v.quality,
            quality_target: v.quality_target,
            pen_tip_visible: v.pen_tip_visible == 1,
            reachable: v.reachable == 1,
            clearance_arm_m: v.clearance_arm_m,
            step_ms: v.step_ns as f64 * 1e-6,
            drawn_points: v.drawn_points,
        };
        self.write(log, Topic::Viewpoint, v.tick * self.period_ns, &report)
    }

    /// One H.264 access unit of the camera process, as `foxglove.CompressedVideo`.
    pub(crate) fn video(&mut self, log: &mut RunLog, h: &VideoHeader, annex_b: &[u8]) -> Result<(), String> {
        let ns = h.tick * self.period_ns;
        let msg = CompressedVideo {
            timestamp: Some(timestamp(ns)),
            frame_id: "camera/camera".into(),
            data: foxglove::bytes::Bytes::copy_from_slice(annex_b),
            format: "h264".into(),
        };
        self.write(log, Topic::Video, ns, &msg)
    }

    /// The camera process's report of a frame.
    pub(crate) fn camera_view(&mut self, log: &mut RunLog, r: &CameraReport) -> Result<(), String> {
        let view = CameraView {
            visible_ink_fraction: r.visible_ink_fraction,
            render_ms: r.render_ns as f64 * 1e-6,
            encode_ms: r.encode_ns as f64 * 1e-6,
            video_bytes: r.video_bytes,
            keyframe: r.keyframe == 1,
        };
        self.write(log, Topic::View, r.tick * self.period_ns, &view)
    }

    /// The paper rt-control calibrated: a frame `paper_calibrated` under the drawing arm's base
    /// from then on, and the normal the wrench plot projects on.
    pub(crate) fn calibration(&mut self, c: &PaperCalibration) {
        if let Ok(t) = avatar_core::row_major::from_row_major(&c.t_br_paper)
            && c.valid == 1
        {
            self.paper_normal_br = t.rotation * nalgebra::Vector3::z();
            self.t_br_paper_calibrated = Some(t);
        }
    }
}
