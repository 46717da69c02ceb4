//! Candidate next camera poses (the seed's Algorithm 2).
//!
//! Translational accelerations are sampled on the grid `{0, +-S_r, ..., +-n S_r}` per world axis
//! with `S_r = a_max / n`, giving `(2n + 1)^3` candidates (125 for n = 2, 343 for n = 3). Each
//! gives the next camera position `p + v dt + a dt^2 / 2` and velocity `v + a dt` (world frame,
//! m, m/s, dt = 33 ms by default).
//!
//! Orientation (the same rule for every candidate, evaluated at its own next position): the goal
//! is the smallest rotation that turns the current optical axis z onto the direction from the next
//! position to the pen tip (no roll is added about the axis). Its rotation vector `phi` (world
//! frame, rad) gives a desired angular velocity along `phi` of magnitude
//! `min(|phi| / dt, sqrt(2 alpha_max |phi|), omega_max)`: dead-beat when close, the braking curve
//! of a constant deceleration `alpha_max` farther away (so the axis does not overshoot), capped at
//! `omega_max`. The change of angular velocity over the step is then clipped to `alpha_max dt`,
//! and the new orientation is `exp(omega dt) R`. Angular acceleration therefore never exceeds
//! `alpha_max`; translational acceleration per axis never exceeds `a_max` (the per-axis grid; the
//! norm reaches `sqrt(3) a_max` on the diagonals, as in the seed).

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

/// Sampling and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CandidateParams {
    /// Samples per half axis, `n >= 1`. Default 2 (125 candidates).
    pub n: usize,
    /// Largest translational acceleration per axis, m/s^2. Default 3.0 (Panda: 13 m/s^2).
    pub a_max_m_s2: f64,
    /// Planning period, s. Default 0.033.
    pub dt_s: f64,
    /// Largest angular acceleration, rad/s^2. Default 10.0 (Panda: 25 rad/s^2).
    pub alpha_max_rad_s2: f64,
    /// Largest angular velocity, rad/s. Default 2.0 (Panda: 2.5 rad/s).
    pub omega_max_rad_s: f64,
    /// Largest translational speed, m/s; a candidate exceeding it is marked infeasible. Default 1.0.
    pub v_max_m_s: f64,
}

impl Default for CandidateParams {
    fn default() -> Self {
        CandidateParams {
            n: 2,
            a_max_m_s2: 3.0,
            dt_s: 0.033,
            alpha_max_rad_s2: 10.0,
            omega_max_rad_s: 2.0,
            v_max_m_s: 1.0,
        }
    }
}

impl CandidateParams {
    /// Number of candidates, `(2n + 1)^3`.
    pub fn count(&self) -> usize {
        (2 * self.n + 1).pow(3)
    }

    /// Acceleration step `S_r = a_max / n`, m/s^2.
    pub fn step_m_s2(&self) -> f64 {
        self.a_max_m_s2 / self.n as f64
    }
}

/// The camera's motion state (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraState {
    /// `T_w_cam`: optical frame (z forward) in the world.
    pub t_w_cam: Isometry3<f64>,
    /// Linear velocity of the optical centre, m/s.
    pub v_w: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub omega_w: Vector3<f64>,
}

impl CameraState {
    /// At rest at `t_w_cam`.
    pub fn at_rest(t_w_cam: Isometry3<f64>) -> Self {
        CameraState { t_w_cam, v_w: Vector3::zeros(), omega_w: Vector3::zeros() }
    }
}

/// One candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Sampled translational acceleration, m/s^2.
    pub a_w: Vector3<f64>,
    /// Angular acceleration used, rad/s^2.
    pub alpha_w: Vector3<f64>,
    /// The state after dt.
    pub next: CameraState,
    /// `false` if the next speed exceeds `v_max` (kept in the buffer so the count is fixed).
    pub feasible: bool,
}

/// A preallocated buffer of candidates.
#[derive(Debug, Clone)]
pub struct CandidateSet {
    params: CandidateParams,
    items: Vec<Candidate>,
}

impl CandidateSet {
    /// A buffer for `params.count()` candidates. Allocates; call once.
    pub fn new(params: CandidateParams) -> Self {
        assert!(params.n >= 1, "candidate sampling needs n >= 1");
        let zero = Candidate {
            a_w: Vector3::zeros(),
            alpha_w: Vector3::zeros(),
            next: CameraState::at_rest(Isometry3::identity()),
            feasible: false,
        };
        CandidateSet { params, items: vec![zero; params.count()] }
    }

    /// The parameters.
    pub fn params(&self) -> &CandidateParams {
        &self.params
    }

    /// The candidates of the last [`CandidateSet::generate`].
    pub fn as_slice(&self) -> &[Candidate] {
        &self.items
    }

    /// Fills the buffer with the candidates from `state` aiming at the pen tip `p_w_pen` (world,
    /// m). Allocation-free.
    pub fn generate(&mut self, state: &CameraState, p_w_pen: &Vector3<f64>) {
        let p = self.params;
        let m = 2 * p.n + 1;
        let sr = p.step_m_s2();
        let dt = p.dt_s;
        let level = |k: usize| (k as f64 - p.n as f64) * sr;
        let mut idx = 0;
        for ix in 0..m {
            for iy in 0..m {
                for iz in 0..m {
                    let a = Vector3::new(level(ix), level(iy), level(iz));
                    let p_next = state.t_w_cam.translation.vector + state.v_w * dt + a * (0.5 * dt * dt);
                    let v_next = state.v_w + a * dt;
                    let (rot, omega, alpha) = orient(&p, state, &p_next, p_w_pen);
                    self.items[idx] = Candidate {
                        a_w: a,
                        alpha_w: alpha,
                        next: CameraState {
                            t_w_cam: Isometry3::from_parts(Translation3::from(p_next), rot),
                            v_w: v_next,
                            omega_w: omega,
                        },
                        feasible: v_next.norm() <= p.v_max_m_s,
                    };
                    idx += 1;
                }
            }
        }
    }
}

/// The orientation rule of the module docs: returns (new rotation, new angular velocity, angular
/// acceleration used).
fn orient(
    p: &CandidateParams,
    state: &CameraState,
    p_next: &Vector3<f64>,
    p_w_pen: &Vector3<f64>,
) -> (UnitQuaternion<f64>, Vector3<f64>, Vector3<f64>) {
    let dt = p.dt_s;
    let r = state.t_w_cam.rotation;
    let z_now = r * Vector3::z();
    let to_pen = p_w_pen - p_next;
    let phi = match Unit::try_new(to_pen, 1e-9) {
        Some(dir) => match UnitQuaternion::rotation_between(&z_now, &dir) {
            Some(q) => q.scaled_axis(),
            // Antiparallel: turn about the camera's x by pi.
            None => (r * Vector3::x()) * std::f64::consts::PI,
        },
        None => Vector3::zeros(),
    };
    let angle = phi.norm();
    let omega_d = if angle > 0.0 {
        let speed = (angle / dt).min((2.0 * p.alpha_max_rad_s2 * angle).sqrt()).min(p.omega_max_rad_s);
        phi * (speed / angle)
    } else {
        Vector3::zeros()
    };
    let mut dw = omega_d - state.omega_w;
    let dw_max = p.alpha_max_rad_s2 * dt;
    let n = dw.norm();
    if n > dw_max {
        dw *= dw_max / n;
    }
    let omega = state.omega_w + dw;
    let rot = UnitQuaternion::from_scaled_axis(omega * dt) * r;
    (rot, omega, dw / dt)
}
