//! Input safety for pen targets (DESIGN.md "Safety in rt-control") and their per-tick
//! interpolation.
//!
//! [`TargetGuard`] checks every incoming target before use, in this order, and rejects it with
//! the first reason that applies (counted per [`Rejection`]):
//! 1. any non-finite element (pose, force) -> [`Rejection::NonFinite`];
//! 2. a pose that is not rigid (last row not `0 0 0 1`, rotation not orthonormal with det +1 to
//!    1e-6) -> [`Rejection::NotRigid`];
//! 3. the pen tip outside the workspace (the box *and* the sphere around the arm's shoulder, both
//!    in the base frame `bR`) -> [`Rejection::OutsideWorkspace`];
//! 4. a step from the last good target larger than `max_step_m` in position or `max_step_rad` in
//!    orientation -> [`Rejection::Jump`].
//!
//! The force of an accepted pen-down target is clamped to `[force_min_n, force_max_n]` (pen up: 0).
//! The guard keeps the last good target; with no good one for `stale_ticks` ticks (100 = 100 ms at
//! 1 kHz) [`TargetGuard::status`] reports [`TargetStatus::Stale`] and the caller lifts the pen and
//! holds. The jump check compares with the last good target only while that one is fresh: the
//! first target, and the first one after staleness, are accepted as a new start
//! ([`Accepted::restart`]) and the caller reaches them with a handshake move, not a step.
//!
//! [`TargetInterpolator`] turns targets arriving every `N` ticks (5 at 200 Hz, 33 at 30 Hz) into a
//! smooth per-tick target: on each new target it starts a segment from where its output is now to
//! the new target and crosses it in `N` ticks, linear in position and force, slerp in orientation,
//! with the segment's constant twist as velocity feedforward and the change of twist from the
//! previous segment (per period) as acceleration feedforward. Targets arriving on time therefore
//! cost exactly one sample of delay (N ticks) and the output interpolates between two known
//! targets; a late target leaves the output resting at the last one; an early one starts the next
//! segment from the current output, so the output never jumps.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::Vec6;
use crate::drawing::PenGoal;

/// A pen target as it arrives (the fields of `shm_types::PenTarget` that rt-control uses).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PenTargetIn {
    /// `T_bR_pen`, 4x4 row-major; the pen frame's z is the pen axis pointing into the paper.
    pub t_br_pen: [f64; 16],
    /// Desired normal force while the pen is down, N.
    pub force_n: f64,
    /// The pen should touch the paper.
    pub pen_down: bool,
}

/// Why a target was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Rejection {
    /// An element was NaN or infinite.
    NonFinite = 0,
    /// The pose is not a rigid transform.
    NotRigid = 1,
    /// The pen tip would leave the workspace.
    OutsideWorkspace = 2,
    /// Too far from the last good target.
    Jump = 3,
}

impl Rejection {
    /// Number of reasons.
    pub const COUNT: usize = 4;

    /// A short, stable name for logs.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::NonFinite => "non_finite",
            Self::NotRigid => "not_rigid",
            Self::OutsideWorkspace => "outside_workspace",
            Self::Jump => "jump",
        }
    }
}

/// The guard's view of the target stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TargetStatus {
    /// No good target yet.
    None,
    /// A good target arrived within `stale_ticks`.
    Fresh,
    /// None for `stale_ticks` or more: lift the pen and hold.
    Stale,
}

/// Limits of the guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardConfig {
    /// Workspace box, pen tip, base frame, m. Default (0.15, -0.45, -0.10).
    pub box_min: [f64; 3],
    /// Default (0.85, 0.45, 0.60).
    pub box_max: [f64; 3],
    /// Centre of the reach sphere (the shoulder), base frame, m. Default (0, 0, 0.333).
    pub sphere_center: [f64; 3],
    /// Reach sphere radius for the pen tip, m. Default 0.95 (flange reach 0.855 m plus the pen,
    /// less a margin).
    pub sphere_radius_m: f64,
    /// Largest position step between consecutive good targets, m. Default 0.02 (4 m/s at 200 Hz).
    pub max_step_m: f64,
    /// Largest orientation step between consecutive good targets, rad. Default 0.2.
    pub max_step_rad: f64,
    /// `F_min`, N. Default 1.
    pub force_min_n: f64,
    /// `F_max`, N. Default 5.
    pub force_max_n: f64,
    /// Ticks without a good target before the stream is stale. Default 100 (100 ms at 1 kHz).
    pub stale_ticks: u64,
}

impl Default for GuardConfig {
    fn default() -> Self {
        Self {
            box_min: [0.15, -0.45, -0.10],
            box_max: [0.85, 0.45, 0.60],
            sphere_center: [0.0, 0.0, 0.333],
            sphere_radius_m: 0.95,
            max_step_m: 0.02,
            max_step_rad: 0.2,
            force_min_n: 1.0,
            force_max_n: 5.0,
            stale_ticks: 100,
        }
    }
}

/// An accepted target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accepted {
    /// The validated goal (force clamped, zero twist and acceleration).
    pub goal: PenGoal,
    /// The first target, or the first after staleness: reach it with a handshake move.
    pub restart: bool,
}

/// The target guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetGuard {
    /// Limits.
    pub config: GuardConfig,
    last_good: Option<PenGoal>,
    last_good_tick: u64,
    rejections: [u64; Rejection::COUNT],
}

impl TargetGuard {
    /// A guard with no target yet.
    pub fn new(config: GuardConfig) -> Self {
        Self { config, last_good: None, last_good_tick: 0, rejections: [0; Rejection::COUNT] }
    }

    /// The last good target.
    pub fn last_good(&self) -> Option<&PenGoal> {
        self.last_good.as_ref()
    }

    /// Rejections so far for `reason`.
    pub fn rejections(&self, reason: Rejection) -> u64 {
        self.rejections[reason as usize]
    }

    /// Rejections so far, all reasons.
    pub fn total_rejections(&self) -> u64 {
        self.rejections.iter().sum()
    }

    /// The stream's state at `tick`.
    pub fn status(&self, tick: u64) -> TargetStatus {
        match self.last_good {
            None => TargetStatus::None,
            Some(_) if tick.saturating_sub(self.last_good_tick) >= self.config.stale_ticks => TargetStatus::Stale,
            Some(_) => TargetStatus::Fresh,
        }
    }

    /// Checks `target` arriving at `tick`; on success it becomes the last good target.
    pub fn submit(&mut self, tick: u64, target: &PenTargetIn) -> Result<Accepted, Rejection> {
        let r = self.check(tick, target);
        if let Err(reason) = r {
            self.rejections[reason as usize] += 1;
        }
        r
    }

    fn check(&mut self, tick: u64, t: &PenTargetIn) -> Result<Accepted, Rejection> {
        let c = &self.config;
        if t.t_br_pen.iter().any(|v| !v.is_finite()) || !t.force_n.is_finite() {
            return Err(Rejection::NonFinite);
        }
        let pose = rigid_from_row_major(&t.t_br_pen).ok_or(Rejection::NotRigid)?;
        let p = pose.translation.vector;
        let in_box = (0..3).all(|i| (c.box_min[i]..=c.box_max[i]).contains(&p[i]));
        let in_sphere = (p - Vector3::from(c.sphere_center)).norm() <= c.sphere_radius_m;
        if !(in_box && in_sphere) {
            return Err(Rejection::OutsideWorkspace);
        }
        let restart = self.status(tick) != TargetStatus::Fresh;
        if let (false, Some(last)) = (restart, &self.last_good) {
            let dp = (p - last.pose.translation.vector).norm();
            let dr = pose.rotation.angle_to(&last.pose.rotation);
            if dp > c.max_step_m || dr > c.max_step_rad {
                return Err(Rejection::Jump);
            }
        }
        let force_n = if t.pen_down { t.force_n.clamp(c.force_min_n, c.force_max_n) } else { 0.0 };
        let goal = PenGoal { pose, twist: Vec6::zeros(), accel: Vec6::zeros(), pen_down: t.pen_down, force_n };
        self.last_good = Some(goal);
        self.last_good_tick = tick;
        Ok(Accepted { goal, restart })
    }
}

/// A rigid transform from a 4x4 row-major matrix, or `None` when it is not one (to 1e-6).
pub fn rigid_from_row_major(m: &[f64; 16]) -> Option<Isometry3<f64>> {
    if m[12].abs() > 1e-9 || m[13].abs() > 1e-9 || m[14].abs() > 1e-9 || (m[15] - 1.0).abs() > 1e-9 {
        return None;
    }
    let r = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    if (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-6 || (r.determinant() - 1.0).abs() > 1e-6 {
        return None;
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Some(Isometry3::from_parts(Translation3::new(m[3], m[7], m[11]), q))
}

/// Per-tick interpolation of targets arriving every `period_ticks` ticks (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetInterpolator {
    period_ticks: u32,
    dt: f64,
    from: Option<PenGoal>,
    to: Option<PenGoal>,
    k: u32,
    /// The current segment's constant twist, and its change from the previous segment's over
    /// one period (the acceleration feedforward of a curving stream).
    seg_twist: Vec6,
    seg_accel: Vec6,
}

impl TargetInterpolator {
    /// For targets every `period_ticks` (>= 1) ticks of `dt` s.
    pub fn new(period_ticks: u32, dt: f64) -> Self {
        Self {
            period_ticks: period_ticks.max(1),
            dt,
            from: None,
            to: None,
            k: 0,
            seg_twist: Vec6::zeros(),
            seg_accel: Vec6::zeros(),
        }
    }

    /// Forgets everything (e.g. after a restart the handshake takes over).
    pub fn reset(&mut self) {
        self.from = None;
        self.to = None;
        self.k = 0;
        self.seg_twist = Vec6::zeros();
        self.seg_accel = Vec6::zeros();
    }

    /// Starts from `goal` at rest (end of a handshake).
    pub fn start_at(&mut self, goal: PenGoal) {
        self.from = Some(goal);
        self.to = Some(goal);
        self.k = self.period_ticks + 1;
    }

    /// A new target arrived.
    pub fn push(&mut self, goal: PenGoal) {
        // Whether the segment just ended was still moving on schedule (the stream is continuous).
        let continuous = self.from.is_some() && self.k <= self.period_ticks;
        let from = match self.current() {
            Some(c) => c,
            None => goal,
        };
        let period_s = self.period_ticks as f64 * self.dt;
        let v = (goal.pose.translation.vector - from.pose.translation.vector) / period_s;
        let w = (goal.pose.rotation * from.pose.rotation.inverse()).scaled_axis() / period_s;
        let twist = Vec6::new(v.x, v.y, v.z, w.x, w.y, w.z);
        self.seg_accel = if continuous { (twist - self.seg_twist) / period_s } else { Vec6::zeros() };
        self.seg_twist = twist;
        self.from = Some(from);
        self.to = Some(goal);
        self.k = 0;
    }

    /// Advances one tick and returns the target for it (`None` before the first push).
    pub fn tick(&mut self) -> Option<PenGoal> {
        // k runs to N + 1: at k = N the output is at the segment's end but still moving on
        // schedule (the next target is due now); one tick later without a new target it rests.
        if self.k <= self.period_ticks {
            self.k += 1;
        }
        self.current()
    }

    fn current(&self) -> Option<PenGoal> {
        let (a, b) = (self.from?, self.to?);
        let n = self.period_ticks as f64;
        let s = self.k.min(self.period_ticks) as f64 / n;
        let p = a.pose.translation.vector.lerp(&b.pose.translation.vector, s);
        let r = a.pose.rotation.slerp(&b.pose.rotation, s);
        let moving = self.k <= self.period_ticks && self.k > 0;
        let twist = if moving {
            let v = (b.pose.translation.vector - a.pose.translation.vector) / (n * self.dt);
            let w = (b.pose.rotation * a.pose.rotation.inverse()).scaled_axis() / (n * self.dt);
            Vec6::new(v.x, v.y, v.z, w.x, w.y, w.z)
        } else {
            Vec6::zeros()
        };
        Some(PenGoal {
            pose: Isometry3::from_parts(Translation3::from(p), r),
            twist,
            accel: if moving { self.seg_accel } else { Vec6::zeros() },
            pen_down: b.pen_down,
            force_n: a.force_n + (b.force_n - a.force_n) * s,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(p: [f64; 3], down: bool, f: f64) -> PenTargetIn {
        // Pen pointing down (z along -z of the base): Rx(pi).
        let m = [1.0, 0.0, 0.0, p[0], 0.0, -1.0, 0.0, p[1], 0.0, 0.0, -1.0, p[2], 0.0, 0.0, 0.0, 1.0];
        PenTargetIn { t_br_pen: m, force_n: f, pen_down: down }
    }

    #[test]
    fn rejects_each_reason_and_keeps_the_last_good() {
        let mut g = TargetGuard::new(GuardConfig::default());
        assert_eq!(g.status(0), TargetStatus::None);
        let a = g.submit(0, &target([0.45, 0.0, -0.04], true, 3.0)).unwrap();
        assert!(a.restart);
        let mut nan = target([0.45, 0.0, -0.04], true, 3.0);
        nan.t_br_pen[3] = f64::NAN;
        assert_eq!(g.submit(1, &nan), Err(Rejection::NonFinite));
        let mut skew = target([0.45, 0.0, -0.04], true, 3.0);
        skew.t_br_pen[1] = 0.1;
        assert_eq!(g.submit(2, &skew), Err(Rejection::NotRigid));
        assert_eq!(g.submit(3, &target([0.45, 0.0, -0.5], true, 3.0)), Err(Rejection::OutsideWorkspace));
        assert_eq!(g.submit(4, &target([1.2, 0.0, 0.3], true, 3.0)), Err(Rejection::OutsideWorkspace));
        assert_eq!(g.submit(5, &target([0.55, 0.0, -0.04], true, 3.0)), Err(Rejection::Jump));
        let ok = g.submit(6, &target([0.455, 0.0, -0.04], true, 30.0)).unwrap();
        assert!(!ok.restart);
        assert_eq!(ok.goal.force_n, 5.0);
        assert_eq!(g.submit(7, &target([0.46, 0.0, -0.04], true, 0.0)).unwrap().goal.force_n, 1.0);
        assert_eq!(g.submit(8, &target([0.46, 0.0, -0.03], false, 3.0)).unwrap().goal.force_n, 0.0);
        for r in [Rejection::NonFinite, Rejection::NotRigid, Rejection::Jump] {
            assert_eq!(g.rejections(r), 1, "{}", r.as_str());
        }
        assert_eq!(g.rejections(Rejection::OutsideWorkspace), 2);
        assert_eq!(g.total_rejections(), 5);
        assert!((g.last_good().unwrap().pose.translation.z + 0.03).abs() < 1e-12);
    }

    #[test]
    fn stale_after_100_ticks_and_a_restart_accepts_a_far_target() {
        let mut g = TargetGuard::new(GuardConfig::default());
        g.submit(10, &target([0.45, 0.0, 0.0], false, 0.0)).unwrap();
        assert_eq!(g.status(109), TargetStatus::Fresh);
        // Rejections do not refresh.
        let mut nan = target([0.45, 0.0, 0.0], false, 0.0);
        nan.force_n = f64::INFINITY;
        assert!(g.submit(105, &nan).is_err());
        assert_eq!(g.status(110), TargetStatus::Stale);
        let a = g.submit(200, &target([0.6, 0.1, 0.0], false, 0.0)).unwrap();
        assert!(a.restart);
        assert_eq!(g.status(201), TargetStatus::Fresh);
    }

    #[test]
    fn interpolation_is_linear_delayed_by_one_sample_and_never_jumps() {
        let mut g = TargetGuard::new(GuardConfig::default());
        let mut it = TargetInterpolator::new(5, 1e-3);
        assert!(it.tick().is_none());
        let mut last: Option<PenGoal> = None;
        let mut max_step = 0.0f64;
        for tick in 0..200u64 {
            if tick % 5 == 0 {
                // 3 cm/s along y: 0.15 mm per 5 ms sample.
                let y = 0.03 * tick as f64 * 1e-3;
                it.push(g.submit(tick, &target([0.45, y, 0.0], true, 3.0)).unwrap().goal);
            }
            let out = it.tick().unwrap();
            if let Some(l) = last {
                max_step = max_step.max((out.pose.translation.vector - l.pose.translation.vector).norm());
            }
            if tick >= 5 {
                // One sample (5 ticks) behind the stream, exactly on the line.
                let y_expected = 0.03 * (tick as f64 + 1.0 - 5.0) * 1e-3;
                assert!((out.pose.translation.y - y_expected).abs() < 1e-12, "tick {tick}");
                assert!((out.twist[1] - 0.03).abs() < 1e-9);
            }
            last = Some(out);
        }
        assert!(max_step <= 0.03e-3 + 1e-12);
        // A late sample: the output rests at the last target.
        for _ in 0..20 {
            let out = it.tick().unwrap();
            assert_eq!(out.twist, Vec6::zeros());
        }
    }

    #[test]
    fn orientation_is_slerped() {
        let mut it = TargetInterpolator::new(4, 1e-3);
        let a = Isometry3::new(Vector3::new(0.4, 0.0, 0.1), Vector3::zeros());
        let b = Isometry3::new(Vector3::new(0.4, 0.0, 0.1), Vector3::new(0.0, 0.0, 0.08));
        let g = |pose| PenGoal { pose, twist: Vec6::zeros(), accel: Vec6::zeros(), pen_down: false, force_n: 0.0 };
        it.push(g(a));
        it.push(g(b));
        let angles: Vec<f64> = (0..4).map(|_| it.tick().unwrap().pose.rotation.angle()).collect();
        for (k, ang) in angles.iter().enumerate() {
            assert!((ang - 0.02 * (k + 1) as f64).abs() < 1e-12);
        }
    }
}
