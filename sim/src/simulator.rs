//! Both arms, the pen on the drawing arm, the paper and its ink, advanced one tick at a time.

use avatar_core::config::Config;
use nalgebra::Vector3;
use robot_model::{Model, UrdfError};
use shm_types::{ARM_COUNT, CAMERA_ARM, DRAWING_ARM, RobotState, SimTruth, TorqueCommand};

use crate::arm::{ArmOptions, ArmSim};
use crate::canvas::Canvas;
use crate::pen::{Contact, PenContact};

/// Why a simulator could not be built.
#[derive(Debug)]
pub enum SimError {
    /// The robot description did not load.
    Urdf(UrdfError),
    /// The configured flange frame is not in the URDF.
    UnknownFrame {
        /// The frame name.
        frame: String,
    },
    /// The URDF's arm does not have 7 joints.
    WrongDof {
        /// What it has.
        nv: usize,
    },
    /// A start configuration is outside the URDF's joint limits.
    Config(avatar_core::config::ConfigError),
}

impl core::fmt::Display for SimError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Urdf(e) => write!(f, "{e}"),
            Self::UnknownFrame { frame } => write!(f, "robot.flange_frame '{frame}' is not a link of the URDF"),
            Self::WrongDof { nv } => write!(f, "the simulator needs a 7-joint arm; the URDF has {nv} moving joints"),
            Self::Config(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for SimError {}

/// One arm's input for a tick.
#[derive(Debug, Clone, Copy)]
pub enum ArmInput<'a> {
    /// This tick's torque command (without gravity), Nm; the first starts a control session.
    Torque(&'a [f64; shm_types::ARM_DOF]),
    /// No command arrived in time: in a session the last is re-used and the loss counted.
    Lost,
    /// No command arrived in time, and the robot's own controller computed this torque towards
    /// the last setpoint (a joint motion): applied, and the loss counted.
    Held(&'a [f64; shm_types::ARM_DOF]),
    /// The controller ended the session: the arm brakes and goes idle.
    End,
}

impl<'a> ArmInput<'a> {
    /// Both arms' inputs from a shared-memory command (`None`: none arrived in time): an arm
    /// with `enabled = 0` ends its session.
    pub fn from_command(command: Option<&'a TorqueCommand>) -> [ArmInput<'a>; ARM_COUNT] {
        core::array::from_fn(|i| match command {
            Some(cmd) if cmd.enabled[i] == 1 => ArmInput::Torque(&cmd.tau_d[i]),
            Some(_) => ArmInput::End,
            None => ArmInput::Lost,
        })
    }
}

/// The whole simulated cell.
#[derive(Debug, Clone)]
pub struct Simulator {
    arms: [ArmSim; ARM_COUNT],
    pen: PenContact,
    canvas: Canvas,
    ink_radius_m: f64,
    contact: Contact,
    tick: u64,
    period_ns: u64,
    dt: f64,
}

impl Simulator {
    /// Builds the cell from the configuration: both arms braked at their start configurations,
    /// the paper at its true pose (`nominal * paper_error`), a blank canvas.
    pub fn from_config(cfg: &Config) -> Result<Self, SimError> {
        let model = Model::from_urdf(&cfg.robot.urdf).map_err(SimError::Urdf)?;
        let dt = cfg.run.period_us as f64 * 1e-6;
        let opts = ArmOptions::from_config(&cfg.sim, cfg.run.max_lost_in_a_row, dt);
        Self::new(model, cfg, opts)
    }

    /// Builds the cell with explicit arm options (tests switch friction, gravity compensation
    /// and limits independently of the file).
    pub fn new(model: Model, cfg: &Config, opts: ArmOptions) -> Result<Self, SimError> {
        if model.nv != 7 {
            return Err(SimError::WrongDof { nv: model.nv });
        }
        cfg.check_start_within(&model.position_limits()).map_err(SimError::Config)?;
        let flange = model
            .frame_id(&cfg.robot.flange_frame)
            .ok_or_else(|| SimError::UnknownFrame { frame: cfg.robot.flange_frame.clone() })?;
        let scene = &cfg.scene;
        let p_flange_pen = Vector3::new(0.0, 0.0, scene.pen.length_m);
        let p_flange_cam = Vector3::from(scene.camera.mount.xyz);
        let drawing = ArmSim::new(
            model.clone(),
            flange,
            scene.drawing_arm.base.to_isometry(),
            p_flange_pen,
            scene.drawing_arm.q_start,
            opts.clone(),
        );
        let camera = ArmSim::new(
            model,
            flange,
            scene.camera_arm.base.to_isometry(),
            p_flange_cam,
            scene.camera_arm.q_start,
            opts,
        );
        let t_w_paper = scene.paper.nominal.to_isometry() * cfg.sim.paper_error.to_isometry();
        let period_ns = cfg.run.period_us * 1000;
        Ok(Self {
            arms: [drawing, camera],
            pen: PenContact { spring: cfg.scene.pen.spring, t_w_paper, size_m: scene.paper.size_m },
            canvas: Canvas::new(scene.paper.size_m, cfg.sim.canvas_pixel_m),
            ink_radius_m: scene.pen.width_m / 2.0,
            contact: Contact::default(),
            tick: 0,
            period_ns,
            dt: period_ns as f64 * 1e-9,
        })
    }

    /// Advances one tick under `command` (`None`: none arrived in time, so arms in a control
    /// session re-use their last command and count the loss). A command for an arm with
    /// `enabled = 0` ends that arm's session. Allocates nothing.
    pub fn step(&mut self, command: Option<&TorqueCommand>) {
        self.step_each(ArmInput::from_command(command));
    }

    /// Advances one tick with each arm's own input (an arm served over FCI takes its command from
    /// its own connection). Allocates nothing.
    pub fn step_each(&mut self, inputs: [ArmInput<'_>; ARM_COUNT]) {
        let c = self.pen.evaluate(
            &self.arms[DRAWING_ARM].p_w_tool(),
            &self.arms[DRAWING_ARM].v_w_tool(),
            &self.arms[DRAWING_ARM].z_w_flange(),
        );
        self.contact = c;
        let f_b_pen = self.arms[DRAWING_ARM].t_w_b.rotation.inverse_transform_vector(&c.f_w);
        for (i, f) in [(DRAWING_ARM, f_b_pen), (CAMERA_ARM, Vector3::zeros())] {
            let (cmd, on_time, end) = match inputs[i] {
                ArmInput::Torque(tau) => (Some(tau), true, false),
                ArmInput::Held(tau) => (Some(tau), false, false),
                ArmInput::End => (None, false, true),
                ArmInput::Lost => (None, false, false),
            };
            self.arms[i].step_counted(cmd, on_time, end, &f, self.dt);
        }
        if c.inking {
            self.canvas.stamp(c.p_paper_tip.x, c.p_paper_tip.y, self.ink_radius_m);
        }
        self.tick += 1;
    }

    /// The current tick (0 before the first step).
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The state message for the current tick (header left for the writer).
    pub fn robot_state(&self) -> RobotState {
        RobotState {
            header: Default::default(),
            tick: self.tick,
            time_ns: self.tick * self.period_ns,
            arms: [self.arms[0].state(), self.arms[1].state()],
        }
    }

    /// The contact ground truth as of the last step.
    pub fn truth(&self) -> SimTruth {
        let c = &self.contact;
        SimTruth {
            header: Default::default(),
            tick: self.tick,
            p_w_pen: self.arms[DRAWING_ARM].p_w_tool().into(),
            p_paper_pen: c.p_paper_tip.into(),
            pen_compression_m: c.compression_m,
            f_w_contact: c.f_w.into(),
            normal_force_n: c.normal_force_n,
            inking: c.inking as u32,
            in_contact: c.in_contact as u32,
            inked_pixels: self.canvas.inked_pixels(),
        }
    }

    /// The arms, indexed by [`shm_types::DRAWING_ARM`] and [`shm_types::CAMERA_ARM`].
    pub fn arms(&self) -> &[ArmSim; ARM_COUNT] {
        &self.arms
    }

    /// Mutable access to the arms (tests).
    pub fn arms_mut(&mut self) -> &mut [ArmSim; ARM_COUNT] {
        &mut self.arms
    }

    /// The ink so far.
    pub fn canvas(&self) -> &Canvas {
        &self.canvas
    }

    /// The ink, to take its fresh pixels ([`Canvas::take_fresh`]).
    pub fn canvas_mut(&mut self) -> &mut Canvas {
        &mut self.canvas
    }

    /// The paper's true pose and the pen spring.
    pub fn pen(&self) -> &PenContact {
        &self.pen
    }

    /// The contact as of the last step.
    pub fn contact(&self) -> &Contact {
        &self.contact
    }

    /// Control period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }
}
