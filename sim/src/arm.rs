//! One simulated Panda: the torque pipeline of the robot interface, rigid-body dynamics, joint
//! limits, reflexes and the external-force estimate.

use avatar_core::config::SimConfig;
use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Vector3};
use robot_model::{Data, FrameId, Friction, Model, forward_dynamics, gravity, jacobian};
use shm_types::{ARM_DOF, ArmState, RobotMode, StopReason};

use crate::contract::CommandContract;

type Vec7 = SVector<f64, ARM_DOF>;
type Jac = SMatrix<f64, 6, ARM_DOF>;

/// What the simulated robot does besides integrating the dynamics.
#[derive(Debug, Clone)]
pub struct ArmOptions {
    /// The robot adds gravity to the commanded torque (a Panda does).
    pub gravity_compensation: bool,
    /// Joint friction; `None` for none.
    pub friction: Option<Friction>,
    /// Joints stop inelastically at their position limits.
    pub joint_limit_stops: bool,
    /// Velocity-limit and collision reflexes stop the arm.
    pub reflexes: bool,
    /// External force at the tool above which the collision reflex fires, N.
    pub collision_force_n: f64,
    /// Torque-command low-pass filter gain per tick, `dt / (dt + 1 / (2 pi fc))`.
    pub filter_alpha: f64,
    /// External-torque estimate filter gain per tick.
    pub estimator_alpha: f64,
    /// Largest change of the applied torque per tick, Nm (1 Nm per 1 ms: 1000 Nm/s).
    pub rate_limit_nm: f64,
    /// Lost commands in a row tolerated; one more stops the arm.
    pub max_lost_in_a_row: u32,
}

impl ArmOptions {
    /// From the `[sim]` section, for control period `dt` s.
    pub fn from_config(sim: &SimConfig, max_lost_in_a_row: u32, dt: f64) -> Self {
        let gain = |fc: f64| dt / (dt + 1.0 / (2.0 * core::f64::consts::PI * fc));
        Self {
            gravity_compensation: sim.gravity_compensation,
            friction: sim.joint_friction.then(Friction::panda),
            joint_limit_stops: sim.joint_limit_stops,
            reflexes: sim.reflexes,
            collision_force_n: sim.collision_force_n,
            filter_alpha: gain(sim.torque_filter_cutoff_hz),
            estimator_alpha: gain(sim.estimator_cutoff_hz),
            rate_limit_nm: 1000.0 * dt,
            max_lost_in_a_row,
        }
    }
}

/// One arm.
#[derive(Debug, Clone)]
pub struct ArmSim {
    model: Model,
    data: Data,
    flange: FrameId,
    opts: ArmOptions,
    /// `T_w_b`: the base in the world.
    pub t_w_b: Isometry3<f64>,
    /// Tool point (pen tip or camera) in the flange frame, m.
    p_flange_tool: Vector3<f64>,
    q_min: Vec7,
    q_max: Vec7,
    dq_max: Vec7,
    tau_max: Vec7,
    q: Vec7,
    dq: Vec7,
    /// Last command received (what a lost tick re-uses), Nm.
    tau_d: Vec7,
    /// Applied after saturation, filter and rate limit, Nm.
    tau_c: Vec7,
    tau_j: Vec7,
    tau_ext_hat: Vec7,
    f_ext_hat: [f64; 6],
    mode: RobotMode,
    stop_reason: StopReason,
    stop_joint: u32,
    stop_value: f64,
    /// Ticks stepped, to stamp a stop.
    ticks: u64,
    stop_tick: u64,
    contract: CommandContract,
    /// Tool Jacobian at the current q, base frame, at the tool point.
    j_tool: Jac,
    /// Flange pose in the base frame at the current q.
    r_b_flange: Matrix3<f64>,
    p_b_tool: Vector3<f64>,
}

impl ArmSim {
    /// An arm of `model` (7 DoF) at `t_w_b`, starting braked at `q_start`.
    pub fn new(
        model: Model,
        flange: FrameId,
        t_w_b: Isometry3<f64>,
        p_flange_tool: Vector3<f64>,
        q_start: [f64; 7],
        opts: ArmOptions,
    ) -> Self {
        assert_eq!(model.nv, ARM_DOF, "the simulator's arms have 7 joints");
        let lim: Vec<_> = model.joint_limits().copied().collect();
        let data = Data::new(&model);
        let mut arm = Self {
            q_min: Vec7::from_fn(|i, _| lim[i].lower),
            q_max: Vec7::from_fn(|i, _| lim[i].upper),
            dq_max: Vec7::from_fn(|i, _| lim[i].velocity),
            tau_max: Vec7::from_fn(|i, _| lim[i].effort),
            model,
            data,
            flange,
            opts,
            t_w_b,
            p_flange_tool,
            q: Vec7::from(q_start),
            dq: Vec7::zeros(),
            tau_d: Vec7::zeros(),
            tau_c: Vec7::zeros(),
            tau_j: Vec7::zeros(),
            tau_ext_hat: Vec7::zeros(),
            f_ext_hat: [0.0; 6],
            mode: RobotMode::Idle,
            stop_reason: StopReason::None,
            stop_joint: 0,
            stop_value: 0.0,
            ticks: 0,
            stop_tick: 0,
            contract: CommandContract::default(),
            j_tool: Jac::zeros(),
            r_b_flange: Matrix3::identity(),
            p_b_tool: Vector3::zeros(),
        };
        arm.update_kinematics();
        arm.update_measured_torque();
        arm
    }

    fn update_kinematics(&mut self) {
        let j = jacobian(&self.model, &mut self.data, self.q.as_slice(), self.flange);
        let mut jt = Jac::zeros();
        jt.copy_from(&j.fixed_view::<6, ARM_DOF>(0, 0));
        let o = self.data.o_m_i[self.flange];
        self.r_b_flange = o.rotation;
        let r = o.rotation * self.p_flange_tool;
        self.p_b_tool = o.translation + r;
        // Shift the linear rows from the flange origin to the tool point: v_tool = v - r x w.
        for k in 0..ARM_DOF {
            let w = Vector3::new(jt[(3, k)], jt[(4, k)], jt[(5, k)]);
            let dv = w.cross(&r);
            for a in 0..3 {
                jt[(a, k)] += dv[a];
            }
        }
        self.j_tool = jt;
    }

    fn update_measured_torque(&mut self) {
        let g = gravity(&self.model, &mut self.data, self.q.as_slice());
        let g7 = Vec7::from_fn(|i, _| g[i]);
        let friction = self.friction(&self.dq);
        // Link-side torque: motor torque (command plus the robot's gravity compensation) less friction.
        self.tau_j = self.tau_c + if self.opts.gravity_compensation { g7 } else { Vec7::zeros() } - friction;
    }

    fn friction(&self, dq: &Vec7) -> Vec7 {
        match &self.opts.friction {
            Some(f) => Vec7::from_fn(|i, _| f.torque(i, dq[i])),
            None => Vec7::zeros(),
        }
    }

    fn stop(&mut self, reason: StopReason) {
        self.stop_with(reason, 0, 0.0);
    }

    /// Stops the arm for `reason`, naming the joint (1..=7, 0 for none) and the value at fault.
    fn stop_with(&mut self, reason: StopReason, joint: u32, value: f64) {
        self.mode = RobotMode::Stopped;
        self.stop_reason = reason;
        self.stop_joint = joint;
        self.stop_value = value;
        self.stop_tick = self.ticks;
        self.dq = Vec7::zeros();
        self.tau_c = Vec7::zeros();
    }

    fn acceleration(&mut self, q: &Vec7, dq: &Vec7, tau: &Vec7) -> Option<Vec7> {
        let t = tau - self.friction(dq);
        let a = forward_dynamics(
            &self.model,
            &mut self.data,
            q.as_slice(),
            dq.as_slice(),
            t.as_slice(),
            !self.opts.gravity_compensation,
        )
        .ok()?;
        Some(Vec7::from_fn(|i, _| a[i]))
    }

    /// Advances one tick of `dt` s. `command` is this tick's torque (without gravity) if one
    /// arrived in time; `f_b_tool` the force of the environment on the tool point, base frame, N.
    /// A first command starts a control session from Idle; `end_session` returns to Idle.
    pub fn step(&mut self, command: Option<&[f64; ARM_DOF]>, end_session: bool, f_b_tool: &Vector3<f64>, dt: f64) {
        self.step_counted(command, command.is_some(), end_session, f_b_tool, dt);
    }

    /// [`ArmSim::step`], with whether this tick's command arrived in time given apart from the
    /// torque: a robot's own joint impedance controller keeps applying torque towards the last
    /// joint setpoint when a command is lost, and the loss still counts.
    pub fn step_counted(
        &mut self,
        command: Option<&[f64; ARM_DOF]>,
        on_time: bool,
        end_session: bool,
        f_b_tool: &Vector3<f64>,
        dt: f64,
    ) {
        // The state after this step is that of the next tick.
        self.ticks += 1;
        if end_session && self.mode == RobotMode::Move {
            self.mode = RobotMode::Idle;
            self.tau_c = Vec7::zeros();
        }
        match (self.mode, command) {
            (RobotMode::Stopped, _) | (RobotMode::Idle, None) => {
                // Brakes hold the arm.
                self.dq = Vec7::zeros();
                self.estimate(f_b_tool);
                self.update_measured_torque();
                return;
            }
            (RobotMode::Idle, Some(_)) => {
                self.mode = RobotMode::Move;
                self.contract = CommandContract::default();
                self.tau_c = Vec7::zeros();
            }
            (RobotMode::Move, _) => {}
        }
        self.contract.record(on_time);
        if !on_time && self.contract.consecutive > self.opts.max_lost_in_a_row {
            let n = self.contract.consecutive as f64;
            self.stop_with(StopReason::CommunicationConstraintsViolation, 0, n);
            return;
        }
        if let Some(c) = command {
            self.tau_d = Vec7::from(*c);
        }
        if self.tau_d.iter().any(|t| !t.is_finite()) {
            self.stop(StopReason::NonFiniteCommand);
            return;
        }
        // Saturate, low-pass, then rate-limit (libfranka's order): the applied torque never
        // changes by more than rate_limit_nm per tick.
        let sat = self.tau_d.zip_map(&self.tau_max, |t, m| t.clamp(-m, m));
        let filtered = self.tau_c + (sat - self.tau_c) * self.opts.filter_alpha;
        let r = self.opts.rate_limit_nm;
        self.tau_c += (filtered - self.tau_c).map(|d| d.clamp(-r, r));

        let tau_ext = self.j_tool.fixed_rows::<3>(0).transpose() * f_b_tool;
        let tau = self.tau_c + tau_ext;
        // Classical RK4 on (q, dq) with the torques held over the tick.
        let (q0, v0) = (self.q, self.dq);
        let Some(a1) = self.acceleration(&q0, &v0, &tau) else { return self.stop(StopReason::SimulationFault) };
        let (q2, v2) = (q0 + v0 * (dt / 2.0), v0 + a1 * (dt / 2.0));
        let Some(a2) = self.acceleration(&q2, &v2, &tau) else { return self.stop(StopReason::SimulationFault) };
        let (q3, v3) = (q0 + v2 * (dt / 2.0), v0 + a2 * (dt / 2.0));
        let Some(a3) = self.acceleration(&q3, &v3, &tau) else { return self.stop(StopReason::SimulationFault) };
        let (q4, v4) = (q0 + v3 * dt, v0 + a3 * dt);
        let Some(a4) = self.acceleration(&q4, &v4, &tau) else { return self.stop(StopReason::SimulationFault) };
        self.q = q0 + (v0 + v2 * 2.0 + v3 * 2.0 + v4) * (dt / 6.0);
        self.dq = v0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (dt / 6.0);
        if self.opts.joint_limit_stops {
            for i in 0..ARM_DOF {
                if self.q[i] < self.q_min[i] {
                    self.q[i] = self.q_min[i];
                    self.dq[i] = self.dq[i].max(0.0);
                } else if self.q[i] > self.q_max[i] {
                    self.q[i] = self.q_max[i];
                    self.dq[i] = self.dq[i].min(0.0);
                }
            }
        }
        if self.opts.reflexes {
            if let Some(i) = (0..ARM_DOF).find(|&i| self.dq[i].abs() > self.dq_max[i]) {
                let v = self.dq[i];
                return self.stop_with(StopReason::JointVelocityViolation, i as u32 + 1, v);
            }
            if f_b_tool.norm() > self.opts.collision_force_n {
                let f = f_b_tool.norm();
                return self.stop_with(StopReason::CollisionReflex, 0, f);
            }
        }
        self.update_kinematics();
        self.estimate(f_b_tool);
        self.update_measured_torque();
    }

    /// The robot's estimate of what it exerts on the environment (robot sign convention), low-pass
    /// filtered; the wrench from the torques through the pseudo-inverse of `J^T`.
    fn estimate(&mut self, f_b_tool: &Vector3<f64>) {
        let exerted = -(self.j_tool.fixed_rows::<3>(0).transpose() * f_b_tool);
        self.tau_ext_hat += (exerted - self.tau_ext_hat) * self.opts.estimator_alpha;
        let jjt = self.j_tool * self.j_tool.transpose();
        self.f_ext_hat = match jjt.try_inverse() {
            Some(inv) => (inv * self.j_tool * self.tau_ext_hat).into(),
            None => [0.0; 6],
        };
    }

    /// The tool point in the world, m.
    pub fn p_w_tool(&self) -> Vector3<f64> {
        self.t_w_b.transform_point(&self.p_b_tool.into()).coords
    }

    /// The tool point's velocity in the world, m/s.
    pub fn v_w_tool(&self) -> Vector3<f64> {
        self.t_w_b.rotation * (self.j_tool.fixed_rows::<3>(0) * self.dq)
    }

    /// The flange's z axis in the world (the pen axis, flange towards tip).
    pub fn z_w_flange(&self) -> Vector3<f64> {
        self.t_w_b.rotation * self.r_b_flange.column(2)
    }

    /// Joint positions, rad.
    pub fn q(&self) -> &Vec7 {
        &self.q
    }

    /// Joint velocities, rad/s.
    pub fn dq(&self) -> &Vec7 {
        &self.dq
    }

    /// The applied torque command (after saturation, filter and rate limit), Nm.
    pub fn tau_c(&self) -> &Vec7 {
        &self.tau_c
    }

    /// The arm's mode.
    pub fn mode(&self) -> RobotMode {
        self.mode
    }

    /// Why it stopped.
    pub fn stop_reason(&self) -> StopReason {
        self.stop_reason
    }

    /// The command book-keeping.
    pub fn contract(&self) -> &CommandContract {
        &self.contract
    }

    /// Kinetic plus potential energy (potential zero at the base), J. For tests of the integrator.
    pub fn energy(&mut self) -> f64 {
        let m = robot_model::crba(&self.model, &mut self.data, self.q.as_slice()).clone();
        let dq = nalgebra::DVector::from_column_slice(self.dq.as_slice());
        let kinetic = 0.5 * (dq.transpose() * m * &dq)[0];
        robot_model::fk(&self.model, &mut self.data, self.q.as_slice());
        let potential: f64 = self
            .model
            .bodies
            .iter()
            .zip(&self.data.o_m_i)
            .map(|(b, o)| -b.inertial.mass * self.model.gravity.dot(&o.transform_point(&b.inertial.com)))
            .sum();
        kinetic + potential
    }

    /// The torque pipeline without the low-pass and the rate limit, which a client over FCI
    /// applies before sending (libfranka's `cutoff_frequency` and `limit_rate`): the robot only
    /// saturates.
    pub fn without_client_conditioning(&mut self) {
        self.opts.filter_alpha = 1.0;
        self.opts.rate_limit_nm = f64::INFINITY;
    }

    /// Clears a stop (the robot's automatic error recovery): the arm is braked and idle, its
    /// command book-keeping starts over with the next session.
    pub fn recover(&mut self) {
        if self.mode == RobotMode::Stopped {
            self.mode = RobotMode::Idle;
            self.stop_reason = StopReason::None;
            self.stop_joint = 0;
            self.stop_value = 0.0;
            self.tau_d = Vec7::zeros();
            self.tau_c = Vec7::zeros();
            self.contract = CommandContract::default();
        }
    }

    /// The flange pose in the base frame, 4 x 4 column-major (libfranka's `O_T_EE` with no
    /// end effector configured).
    #[rustfmt::skip]
    pub fn o_t_flange(&self) -> [f64; 16] {
        let p = self.p_b_tool - self.r_b_flange * self.p_flange_tool;
        let r = &self.r_b_flange;
        [
            r[(0, 0)], r[(1, 0)], r[(2, 0)], 0.0,
            r[(0, 1)], r[(1, 1)], r[(2, 1)], 0.0,
            r[(0, 2)], r[(1, 2)], r[(2, 2)], 0.0,
            p.x, p.y, p.z, 1.0,
        ]
    }

    /// The torque of the robot's internal joint impedance controller (what a Panda runs for a
    /// joint position or velocity motion), without gravity: `K (q_d - q) + D (dq_d - dq)` with
    /// the commanded stiffness `k` (Nm/rad), capped per joint at the stiffness whose closed loop
    /// the simulator's 1 kHz step and torque filter keep well damped (20 Hz on the joint's own
    /// inertia; the real controller runs faster than 1 kHz), critically damped.
    pub fn joint_impedance_torque(
        &mut self,
        q_d: &[f64; ARM_DOF],
        dq_d: &[f64; ARM_DOF],
        k: &[f64; ARM_DOF],
    ) -> [f64; ARM_DOF] {
        const BANDWIDTH_RAD_S: f64 = 2.0 * core::f64::consts::PI * 20.0;
        let m = robot_model::crba(&self.model, &mut self.data, self.q.as_slice());
        core::array::from_fn(|i| {
            let inertia = m[(i, i)].max(1e-3);
            let stiffness = k[i].clamp(0.0, inertia * BANDWIDTH_RAD_S * BANDWIDTH_RAD_S);
            let damping = 2.0 * (stiffness * inertia).sqrt();
            stiffness * (q_d[i] - self.q[i]) + damping * (dq_d[i] - self.dq[i])
        })
    }

    /// The state message for this arm.
    pub fn state(&self) -> ArmState {
        ArmState {
            q: self.q.into(),
            dq: self.dq.into(),
            tau_j: self.tau_j.into(),
            tau_c: self.tau_c.into(),
            tau_ext_hat: self.tau_ext_hat.into(),
            o_f_ext_hat_k: self.f_ext_hat,
            control_command_success_rate: self.contract.success_rate(),
            lost_commands: self.contract.lost_total,
            consecutive_lost: self.contract.consecutive,
            mode: self.mode as u32,
            stop_reason: self.stop_reason as u32,
            stop_joint: self.stop_joint,
            stop_tick: self.stop_tick,
            stop_value: self.stop_value,
        }
    }
}
