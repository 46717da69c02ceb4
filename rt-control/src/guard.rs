//! Input safety for pen targets (DESIGN.md "Safety in rt-control"); what follows them per tick is
//! the retimer (`retiming`).
//!
//! [`TargetGuard`] checks every incoming target before use, in this order, and rejects it with
//! the first reason that applies (counted per [`Rejection`]):
//! 1. any non-finite element (pose, force) -> [`Rejection::NonFinite`];
//! 2. a pose that is not rigid (`shm_types::check_rigid`: last row not `0 0 0 1`,
//!    rotation not orthonormal with det +1 to 1e-6) -> [`Rejection::NotRigid`];
//! 3. the pen tip outside the workspace (the box *and* the sphere around the arm's shoulder, both
//!    in the base frame `bR`) -> [`Rejection::OutsideWorkspace`];
//! 4. a step from the last good target larger than `max_step_m` in position or `max_step_rad` in
//!    orientation -> [`Rejection::Jump`].
//!
//! The force of an accepted pen-down target is clamped to `[force_min_n, force_max_n]` (pen up: 0).
//! The guard keeps the last good target; with no good one for `stale_ticks` ticks (100 = 100 ms at
//! 1 kHz), or at once when a target says the operator's stream is lost ([`TargetGuard::expire`],
//! `PenTarget::hold`: the page's connection dropped), [`TargetGuard::status`] reports
//! [`TargetStatus::Stale`] and the caller lifts the pen and holds. The jump check compares with the last good target only while that one is fresh: the
//! first target, and the first one after staleness, are accepted as a new start
//! ([`Accepted::restart`]) and the caller reaches them with a handshake move, not a step.

use nalgebra::Vector3;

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
    /// When the person drew it (the tablet sample's time: simulated in lockstep, CLOCK_MONOTONIC
    /// in realtime, the device's for a tablet), ns: where it sits in the person's timing.
    pub sample_ns: u64,
    /// The operator's stream is lost (`shm_types::PenTarget::hold`): no target, at once.
    pub hold: bool,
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
    /// The stream was marked lost since the last good target ([`TargetGuard::expire`]).
    expired: bool,
    rejections: [u64; Rejection::COUNT],
}

impl TargetGuard {
    /// A guard with no target yet.
    pub fn new(config: GuardConfig) -> Self {
        Self { config, last_good: None, last_good_tick: 0, expired: false, rejections: [0; Rejection::COUNT] }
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
            Some(_) if self.expired || tick.saturating_sub(self.last_good_tick) >= self.config.stale_ticks => {
                TargetStatus::Stale
            }
            Some(_) => TargetStatus::Fresh,
        }
    }

    /// The operator's stream is lost: it is stale from now on (as if no target had come for the
    /// stale time), until a good target comes.
    pub fn expire(&mut self) {
        self.expired = true;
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
        let pose = avatar_core::row_major::from_row_major(&t.t_br_pen).map_err(|_| Rejection::NotRigid)?;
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
        self.expired = false;
        Ok(Accepted { goal, restart })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(p: [f64; 3], down: bool, f: f64) -> PenTargetIn {
        // Pen pointing down (z along -z of the base): Rx(pi).
        let m = [1.0, 0.0, 0.0, p[0], 0.0, -1.0, 0.0, p[1], 0.0, 0.0, -1.0, p[2], 0.0, 0.0, 0.0, 1.0];
        PenTargetIn { t_br_pen: m, force_n: f, pen_down: down, sample_ns: 0, hold: false }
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
        // A stream marked lost is stale at once, until a good target comes (a new start).
        let mut lost = TargetGuard::new(GuardConfig::default());
        lost.submit(10, &target([0.45, 0.0, 0.0], false, 0.0)).unwrap();
        assert_eq!(lost.status(11), TargetStatus::Fresh);
        lost.expire();
        assert_eq!(lost.status(12), TargetStatus::Stale);
        assert!(lost.submit(13, &target([0.45, 0.0, 0.0], false, 0.0)).unwrap().restart);
        assert_eq!(lost.status(14), TargetStatus::Fresh);
        let a = g.submit(200, &target([0.6, 0.1, 0.0], false, 0.0)).unwrap();
        assert!(a.restart);
        assert_eq!(g.status(201), TargetStatus::Fresh);
    }
}
