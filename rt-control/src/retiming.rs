//! Time scaling of the operator's path: the drawing arm follows the path a person drew, point for
//! point, at the speed the arm's limits allow there, instead of following the person's timing and
//! cutting the corners it cannot turn in time.
//!
//! The accepted targets are knots of a path in the operator's time `tau`, in ticks: each target's
//! sample time (when the person drew it) on the loop's clock, through an offset that is the least
//! delay seen from drawing to arrival ([`Retimer::push`]), so that a target delivered late (a
//! writer woken late, a transport hiccup) keeps its place in the person's timing instead of
//! compressing the segment before it, which would read as a jerk the arm cannot follow. In
//! lockstep the two are the same tick. A virtual clock runs through them at a rate `r = dtau/dt`
//! in `[0, MAX_RATE]`:
//! - `r = 1` is the operator's own speed, `lookahead` ticks behind the newest target (the time the
//!   pen needs to come down for a stroke, see `torque_loop`);
//! - where the path is too fast or too sharply curved for the bounds, `r < 1`: the pen slows
//!   down and stays on the path, and falls further behind;
//! - in the air (segments not between two pen-down knots: nothing is drawn, the path is not kept,
//!   the shaper cuts its corners) it catches up with `r` up to [`MAX_RATE`], back to `lookahead`
//!   behind, never nearer (`r <= (tick - tau) / lookahead`); on paper `r <= 1`, so that a tap or
//!   a hold presses as long as the person's did. The lag is bounded below by the lookahead and
//!   above by the buffer ([`MAX_LAG_S`]; beyond it the clock skips the oldest knots, counted, and
//!   the loop lifts the pen over what was skipped).
//!
//! This is the feed-rate look-ahead of CNC interpolators, and a cautious form of time-optimal path
//! parametrisation (Bobrow, Dubowsky and Gibson 1985; Pham, "TOPP-RA", 2018): between two knots
//! the path is a cubic Hermite spline through the targets in the paper's plane (Catmull-Rom
//! tangents, so the curve passes through every target and a reversal has zero speed at its
//! corner), linear along the normal, slerp in orientation. For each segment, once it is known:
//! the largest rate that keeps the speed (`|p'| r`), the turning acceleration (`|p''| r^2`, at
//! most [`CENTRIPETAL_SHARE`] of the acceleration bound) and the jerk (`|p'''| r^3`,
//! [`JERK_SHARE`] of its bound) within the shaper's bounds. A backward pass from the newest knot,
//! where the rate must be able to reach zero (the path beyond it is unknown), limits each knot's
//! rate to what can still be braked for with what turning leaves of [`BRAKE_SHARE`] of the
//! acceleration bound (`r_i^2 <= r_{i+1}^2 + 2 h_i (a - |p''| r_i^2) / |p'|`). Each tick the
//! clock moves towards the largest rate allowed (braking judged a jerk ramp ahead), its change of
//! rate jerk-limited and settling onto a bound with time constant [`SETTLE_S`].
//!
//! The retimed goal is not trusted: it feeds the jerk-limited shaper (`shaping`), which enforces
//! every bound whatever comes in; when the plan's bounds (the shaper's, scaled by the joint
//! limits when the knot arrived, times [`PLAN_MARGIN`]) hold, the shaper follows it without
//! deviation. The pen's height (hover, touch-down) and its orientation (the tablet's tilt, which
//! leaves no ink) are left to the shaper, which lags them where it must: only the paper-plane path
//! is planned.
//!
//! The loop holds the clock ([`Retimer::step`] with `hold`) while a stroke's pen has not touched
//! the paper yet and, at its end, until the pen has left it, so that a stroke starts where it
//! starts and a quick tap is pressed for as long as the person pressed. [`Retimer::step`] and
//! [`Retimer::push`] allocate nothing.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Translation3, Vector2, Vector3};

use crate::Vec6;
use crate::drawing::PenGoal;

/// The fastest the clock runs when catching up, in operator seconds per second.
pub const MAX_RATE: f64 = 2.0;

/// Most of the acceleration bound the plan gives to turning (`|p''| r^2`); speeding up and
/// slowing down along the path take what turning leaves.
pub const CENTRIPETAL_SHARE: f64 = 0.8;

/// Share of the acceleration bound the braking curve is planned with (the rate, easing in at
/// the jerk bound, may use the whole of it to keep to the curve).
pub const BRAKE_SHARE: f64 = 0.7;

/// Share of the jerk bound the plan uses (the rest absorbs the changes of rate).
pub const JERK_SHARE: f64 = 0.5;

/// The plan uses this share of the shaper's current bounds (they change with the arm's posture
/// between planning and following).
pub const PLAN_MARGIN: f64 = 0.85;

/// Time constant of the rate settling onto its bound, s.
pub const SETTLE_S: f64 = 0.02;

/// The most the clock falls behind the newest target, s: the buffer holds this much of the path.
pub const MAX_LAG_S: f64 = 8.0;

/// The longest the clock holds for a pen to touch down or lift, ticks (the pen may have to travel
/// across the sheet first).
pub const MAX_HOLD_TICKS: u64 = 1000;

/// How fast the offset from sample time to arrival may grow, ticks per tick: a sample clock that
/// runs faster than the loop's (a tablet's own clock) is followed at up to this drift, whereas a
/// single late delivery moves it by at most this share of the time since the last target.
pub const CLOCK_DRIFT: f64 = 1e-3;

/// Bounds of the planned path, per paper axis (x, y alike), as the shaper applies them now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanBounds {
    /// Speed per paper axis, m/s.
    pub v: f64,
    /// Acceleration per paper axis, m/s^2.
    pub a: f64,
    /// Jerk per paper axis, m/s^3.
    pub j: f64,
}

#[derive(Debug, Clone, Copy)]
struct Knot {
    /// Operator time, ticks.
    tick: f64,
    /// The sample's own time, ns (0 for the start).
    sample_ns: u64,
    goal: PenGoal,
    /// The tip in the paper's plane and its height, m.
    xy: Vector2<f64>,
    z: f64,
    /// `d xy / d tau` at the knot, m/s (zero at the newest knot and at the first).
    tangent: Vector2<f64>,
    /// Largest rate on the segment from this knot to the next.
    seg_rate: f64,
    /// `max |p'|` (m/s per unit rate) and `max |p''|` (m/s^2 per unit rate squared) there,
    /// per paper axis: the acceleration along the path at rate `r` changing by `rdot` is at most
    /// `seg_acc r^2 + seg_vel |rdot|`.
    seg_vel: f64,
    seg_acc: f64,
    /// Largest rate at this knot from the backward pass.
    bound: f64,
}

/// The virtual clock over the buffered path (see the module doc).
pub struct Retimer {
    dt: f64,
    lookahead_ticks: f64,
    knots: VecDeque<Knot>,
    capacity: usize,
    t_br_paper: Isometry3<f64>,
    bounds: PlanBounds,
    tau: f64,
    rate: f64,
    rate_dot: f64,
    /// The rate's change as the jerk limit sees it (reset after a clamp).
    rd_state: f64,
    held: u64,
    skipped: u64,
    holds_expired: u64,
    /// Sample time to knot tick since the last reset (see [`Retimer::push`]).
    clock: Option<SampleClock>,
}

/// The knot tick of sample time `t` is `offset + (t - base_ns) / dt`.
#[derive(Debug, Clone, Copy)]
struct SampleClock {
    base_ns: u64,
    offset: f64,
    last_arrival: f64,
    /// The sample time of the newest knot.
    last_sample_ns: u64,
}

impl core::fmt::Debug for Retimer {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Retimer")
            .field("tau", &self.tau)
            .field("rate", &self.rate)
            .field("knots", &self.knots.len())
            .field("skipped", &self.skipped)
            .finish()
    }
}

/// Hermite basis and its first two derivatives at `s` in [0, 1]: (p0, m0, p1, m1) weights.
fn hermite(s: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let (s2, s3) = (s * s, s * s * s);
    (
        [2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2],
        [6.0 * s2 - 6.0 * s, 3.0 * s2 - 4.0 * s + 1.0, -6.0 * s2 + 6.0 * s, 3.0 * s2 - 2.0 * s],
        [12.0 * s - 6.0, 6.0 * s - 4.0, -12.0 * s + 6.0, 6.0 * s - 2.0],
    )
}

fn inf_norm(v: &Vector2<f64>) -> f64 {
    v.x.abs().max(v.y.abs())
}

impl Retimer {
    /// A clock for control period `dt` s, following `lookahead_ticks` behind the newest target,
    /// for targets every `period_ticks` ticks. Allocates its buffer.
    pub fn new(dt: f64, lookahead_ticks: u64, period_ticks: u32) -> Self {
        let capacity = (MAX_LAG_S / (dt * period_ticks.max(1) as f64)).ceil() as usize + 4;
        Self {
            dt,
            lookahead_ticks: lookahead_ticks.max(1) as f64,
            knots: VecDeque::with_capacity(capacity),
            capacity,
            t_br_paper: Isometry3::identity(),
            bounds: PlanBounds { v: 0.5, a: 1.0, j: 100.0 },
            tau: 0.0,
            rate: 0.0,
            rate_dot: 0.0,
            rd_state: 0.0,
            held: 0,
            skipped: 0,
            holds_expired: 0,
            clock: None,
        }
    }

    /// Forgets the path (a pause, a restart).
    pub fn reset(&mut self) {
        self.knots.clear();
        self.rate = 0.0;
        self.rate_dot = 0.0;
        self.rd_state = 0.0;
        self.held = 0;
        self.clock = None;
    }

    /// Starts at `goal` at rest at `tick`, on the paper `t_br_paper`.
    pub fn start_at(&mut self, tick: u64, goal: PenGoal, t_br_paper: &Isometry3<f64>) {
        self.reset();
        self.t_br_paper = *t_br_paper;
        self.tau = tick as f64;
        self.append(tick as f64, 0, goal);
    }

    /// The bounds the next segments are planned with (the shaper's, as scaled now).
    pub fn set_bounds(&mut self, b: PlanBounds) {
        self.bounds = PlanBounds { v: b.v * PLAN_MARGIN, a: b.a * PLAN_MARGIN, j: b.j * PLAN_MARGIN };
    }

    /// How far the clock is behind `tick`, ticks.
    pub fn lag_ticks(&self, tick: u64) -> f64 {
        (tick as f64 - self.tau).max(0.0)
    }

    /// The operator's tick the clock is at.
    pub fn followed_tick(&self) -> u64 {
        self.tau.max(0.0) as u64
    }

    /// The sample time the clock is at, ns (between the two knots around it; 0 before the first
    /// sample): the operator's time followed on the samples' own clock, for a log to compare with
    /// the targets' sample times.
    pub fn followed_sample_ns(&self) -> u64 {
        let Some(a) = self.knots.front() else { return 0 };
        let Some(b) = self.knots.get(1) else { return a.sample_ns };
        if a.sample_ns == 0 || b.tick <= a.tick {
            return b.sample_ns;
        }
        let s = ((self.tau - a.tick) / (b.tick - a.tick)).clamp(0.0, 1.0);
        (a.sample_ns as f64 + s * (b.sample_ns as f64 - a.sample_ns as f64)).round() as u64
    }

    /// The clock's rate now (1: the operator's speed).
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// Knots dropped unfollowed because the clock fell [`MAX_LAG_S`] behind.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Holds (for a touch-down or a lift) that ended after [`MAX_HOLD_TICKS`] without it.
    pub fn holds_expired(&self) -> u64 {
        self.holds_expired
    }

    /// Whether a pen-down knot lies ahead of the clock within `ticks` of operator time.
    pub fn pen_down_within(&self, ticks: f64) -> bool {
        self.knots.iter().skip(1).take_while(|k| k.tick <= self.tau + ticks).any(|k| k.goal.pen_down)
    }

    /// A target drawn at `sample_ns` (the sample's time, on any clock that runs at the loop's
    /// rate) arrived at `tick`. Its knot is at `offset + (sample_ns - base) / dt`, the offset being
    /// the least `arrival - sample` seen since the last reset (growing by at most
    /// [`CLOCK_DRIFT`]): never after the arrival, and late deliveries do not move it. A sample
    /// time that goes back re-anchors the offset, the knot as far after the newest as it arrived
    /// after the last one. Allocates nothing: when the buffer is full the oldest knot is dropped
    /// and the clock skips past it.
    pub fn push(&mut self, tick: u64, sample_ns: u64, goal: PenGoal) {
        let arrival = tick as f64;
        let dt = self.dt;
        if let (Some(c), Some(back)) = (&self.clock, self.knots.back())
            && c.last_sample_ns == sample_ns
        {
            // The same sample again (a live tablet or the page repeat their newest sample until the
            // next one comes): nothing new about the person's time. It replaces the newest knot
            // where that is (a pen lifted because its stream went stale, say), rather than adding
            // one a drift's breadth later, whose near-zero segment would read as a huge jerk and
            // slow the clock to a crawl.
            let t = back.tick;
            self.knots.pop_back();
            if self.knots.is_empty() {
                self.tau = t;
            }
            self.append(t, sample_ns, goal);
            return;
        }
        let c = self.clock.get_or_insert(SampleClock {
            base_ns: sample_ns,
            offset: arrival,
            last_arrival: arrival,
            last_sample_ns: sample_ns,
        });
        c.last_sample_ns = sample_ns;
        let sample = (sample_ns as i128 - c.base_ns as i128) as f64 * 1e-9 / dt;
        let since_last = arrival - c.last_arrival;
        c.offset = (c.offset + CLOCK_DRIFT * since_last.max(0.0)).min(arrival - sample);
        c.last_arrival = arrival;
        let mut t = c.offset + sample;
        if let Some(back) = self.knots.back()
            && t < back.tick
        {
            // The sample clock stepped back (a device's clock was set): re-anchor it, this knot
            // as far after the newest as it arrived after the last one (never after its arrival).
            t = (back.tick + since_last.max(1.0)).min(arrival);
            c.offset = t - sample;
        }
        if self.knots.back().is_some_and(|k| t <= k.tick) {
            // Two targets for one tick: the newer replaces the older.
            self.knots.pop_back();
        }
        if self.knots.is_empty() {
            self.tau = t;
        }
        if self.knots.len() == self.capacity {
            self.knots.pop_front();
            self.skipped += 1;
            if let Some(front) = self.knots.front() {
                self.tau = self.tau.max(front.tick);
            }
        }
        self.append(t, sample_ns, goal);
    }

    fn append(&mut self, t: f64, sample_ns: u64, goal: PenGoal) {
        let p = self.t_br_paper.inverse_transform_point(&goal.pose.translation.vector.into()).coords;
        self.knots.push_back(Knot {
            tick: t,
            sample_ns,
            goal,
            xy: p.xy(),
            z: p.z,
            tangent: Vector2::zeros(),
            seg_rate: 0.0,
            seg_vel: 0.0,
            seg_acc: 0.0,
            bound: 0.0,
        });
        let n = self.knots.len();
        // The knot before the newest now has both neighbours: its Catmull-Rom tangent. (The first
        // knot keeps zero: the path starts at rest.)
        if n >= 3 {
            let (a, b) = (self.knots[n - 3], self.knots[n - 1]);
            let span = (b.tick - a.tick) * self.dt;
            self.knots[n - 2].tangent = (b.xy - a.xy) / span;
        }
        // The two segments touching the knot before the newest changed.
        for i in n.saturating_sub(3)..n.saturating_sub(1) {
            self.plan_segment(i);
        }
        // Backward pass: the newest knot must be able to stop; propagate until nothing changes.
        self.knots[n - 1].bound = 0.0;
        for i in (0..n - 1).rev() {
            let (k, next) = (self.knots[i], self.knots[i + 1]);
            let h = (next.tick - k.tick) * self.dt;
            let mut b = self.braking(&k, next.bound, h);
            if i > 0 {
                b = b.min(self.knots[i - 1].seg_rate);
            }
            let unchanged = (b - k.bound).abs() < 1e-12;
            self.knots[i].bound = b;
            if unchanged && i + 3 < n {
                break;
            }
        }
    }

    /// The largest rate and change of rate on the segment from knot `i` to `i + 1`.
    fn plan_segment(&mut self, i: usize) {
        let (a, b) = (self.knots[i], self.knots[i + 1]);
        let h = ((b.tick - a.tick) * self.dt).max(self.dt);
        let (p0, p1, m0, m1) = (a.xy, b.xy, a.tangent * h, b.tangent * h);
        let d = p1 - p0;
        // p' is quadratic in s (ends and middle), p'' linear (ends), p''' constant.
        let vel = [m0, d * 1.5 - (m0 + m1) * 0.25, m1].iter().map(inf_norm).fold(0.0, f64::max) / h;
        let acc =
            [d * 6.0 - m0 * 4.0 - m1 * 2.0, -d * 6.0 + m0 * 2.0 + m1 * 4.0].iter().map(inf_norm).fold(0.0, f64::max)
                / (h * h);
        let jerk = inf_norm(&(-d * 12.0 + (m0 + m1) * 6.0)) / (h * h * h);
        if !(a.goal.pen_down && b.goal.pen_down) {
            // In the air (lifting, hovering): nothing is drawn, so the path need not be kept; the
            // shaper cuts its corners at its bounds, and the clock catches up here. A stroke
            // after it waits for the pen (the loop holds the clock until the touch-down).
            let k = &mut self.knots[i];
            (k.seg_rate, k.seg_vel, k.seg_acc) = (MAX_RATE, 0.0, 0.0);
            return;
        }
        let bd = &self.bounds;
        let lim = |need: f64, bound: f64, root: fn(f64) -> f64| {
            if need > 1e-12 { root(bound / need) } else { f64::INFINITY }
        };
        // On paper never faster than the person drew: pen-down time (a tap, a hold) is kept.
        let rate = 1.0f64.min(lim(vel, bd.v, |x| x)).min(lim(acc, CENTRIPETAL_SHARE * bd.a, f64::sqrt)).min(lim(
            jerk,
            JERK_SHARE * bd.j,
            f64::cbrt,
        ));
        let k = &mut self.knots[i];
        (k.seg_rate, k.seg_vel, k.seg_acc) = (rate, vel, acc);
    }

    /// The largest rate at a distance of `h` operator seconds before a point where the rate must
    /// be at most `r_next`, on the segment of `k`: `r^2 <= r_next^2 + 2 h rdot` with the change of
    /// rate taking what turning leaves of the acceleration bound, `rdot <= (a - acc r^2) / vel`
    /// (taken at the larger rate `r`, which is conservative when braking).
    fn braking(&self, k: &Knot, r_next: f64, h: f64) -> f64 {
        // Planned with a share of the bound, so that the jerk-limited rate can keep to the curve.
        let a = BRAKE_SHARE * self.bounds.a;
        let num = k.seg_vel * r_next * r_next + 2.0 * h * a;
        let den = k.seg_vel + 2.0 * h * k.seg_acc;
        if den <= 1e-12 { k.seg_rate } else { (num / den).sqrt().min(k.seg_rate) }
    }

    /// Advances the clock by one tick (`tick` now) and returns the goal at it; `hold` stops the
    /// clock (a pen waiting to touch down, or to leave the paper). `None` before the first target.
    pub fn step(&mut self, tick: u64, hold: bool) -> Option<PenGoal> {
        if self.knots.is_empty() {
            return None;
        }
        // A hold lasts at most MAX_HOLD_TICKS in a row (a pen that never touches down, or never
        // leaves the paper, must not stop the drawing for good).
        let hold = if hold {
            self.held += 1;
            if self.held == MAX_HOLD_TICKS + 1 {
                self.holds_expired += 1;
            }
            self.held <= MAX_HOLD_TICKS
        } else {
            self.held = 0;
            false
        };
        let front = self.knots.front().copied();
        let vel = front.map_or(0.0, |k| k.seg_vel);
        // The rate's own acceleration changes within what the plan left of the jerk bound.
        let rddot = if vel > 1e-12 { (1.0 - JERK_SHARE) * self.bounds.j / vel } else { f64::INFINITY };
        let allowed = if self.knots.len() < 2 || hold {
            0.0
        } else {
            // Braking is judged a jerk ramp ahead (the time the rate needs to build its
            // deceleration), against every knot within that reach.
            let ramp =
                if self.bounds.j > 0.0 { 2.0 * self.bounds.a / ((1.0 - JERK_SHARE) * self.bounds.j) } else { 0.0 };
            let reach = self.rate * ramp;
            let mut brake = self.knots[0].seg_rate;
            for j in 1..self.knots.len() {
                let (seg, kj) = (&self.knots[j - 1], &self.knots[j]);
                let to = (kj.tick - self.tau) * self.dt;
                brake = brake.min(self.braking(seg, kj.bound, (to - reach).max(0.0)));
                if to > reach {
                    break;
                }
            }
            let live = (tick as f64 - self.tau) / self.lookahead_ticks;
            brake.min(live).max(0.0)
        };
        // Speeding up takes what turning leaves of the acceleration bound; the change of rate is
        // jerk-limited and eases into the allowed rate.
        let rise = front.map_or(0.0, |k| {
            let left = (self.bounds.a - k.seg_acc * self.rate * self.rate).max(0.0);
            if k.seg_vel > 1e-12 { left / k.seg_vel } else { f64::INFINITY }
        });
        let gap = allowed - self.rate;
        let brake_max = if vel > 1e-12 { self.bounds.a / vel } else { f64::INFINITY };
        // Towards the allowed rate: as fast as the jerk bound lets it stop there, and linear (time
        // constant SETTLE_S) near it, so that a rate on its bound does not chatter.
        let approach = |g: f64| (2.0 * rddot * g).sqrt().min(g / SETTLE_S);
        let want = if gap >= 0.0 { approach(gap).min(rise) } else { -approach(-gap).min(brake_max) };
        let rd = if want.is_finite() {
            want.clamp(self.rd_state - rddot * self.dt, self.rd_state + rddot * self.dt)
        } else {
            gap / self.dt
        };
        // The allowed rate moves a little at each knot (each segment's own bounds): the rate may
        // overshoot it by a few per cent while it eases down, never more (a hold stops at once).
        let ceiling = if hold { 0.0 } else { allowed * 1.05 + 0.005 };
        let r = (self.rate + rd * self.dt).clamp(0.0, ceiling);
        self.rate_dot = (r - self.rate) / self.dt;
        // A clamped rate starts its next change from rest rather than from the jump.
        self.rd_state = if r < self.rate + rd * self.dt { 0.0 } else { rd };
        self.rate = r;
        let end = self.knots.back().map_or(self.tau, |k| k.tick);
        self.tau = (self.tau + r).min(end);
        while self.knots.len() >= 2 && self.knots[1].tick <= self.tau {
            self.knots.pop_front();
        }
        Some(self.sample())
    }

    /// The goal at the clock: position, twist and acceleration of the retimed path.
    fn sample(&self) -> PenGoal {
        let a = self.knots[0];
        let Some(&b) = self.knots.get(1) else {
            return PenGoal { twist: Vec6::zeros(), accel: Vec6::zeros(), ..a.goal };
        };
        let h = ((b.tick - a.tick) * self.dt).max(self.dt);
        let s = ((self.tau - a.tick) / (b.tick - a.tick)).clamp(0.0, 1.0);
        let (w0, w1, w2) = hermite(s);
        let (m0, m1) = (a.tangent * h, b.tangent * h);
        let comb = |w: &[f64; 4]| a.xy * w[0] + m0 * w[1] + b.xy * w[2] + m1 * w[3];
        let (xy, dxy, ddxy) = (comb(&w0), comb(&w1) / h, comb(&w2) / (h * h));
        let dz = (b.z - a.z) / h;
        let (r, rd) = (self.rate, self.rate_dot);
        let p = Vector3::new(xy.x, xy.y, a.z + (b.z - a.z) * s);
        let v = Vector3::new(dxy.x * r, dxy.y * r, dz * r);
        let acc = Vector3::new(ddxy.x * r * r + dxy.x * rd, ddxy.y * r * r + dxy.y * rd, dz * rd);
        let rot = self.t_br_paper.rotation;
        let (p, v, acc) = (self.t_br_paper.transform_point(&p.into()).coords, rot * v, rot * acc);
        let q = a.goal.pose.rotation.slerp(&b.goal.pose.rotation, s);
        let w = (b.goal.pose.rotation * a.goal.pose.rotation.inverse()).scaled_axis() / h;
        PenGoal {
            pose: Isometry3::from_parts(Translation3::from(p), q),
            twist: Vec6::new(v.x, v.y, v.z, w.x * r, w.y * r, w.z * r),
            accel: Vec6::new(acc.x, acc.y, acc.z, w.x * rd, w.y * rd, w.z * rd),
            // On paper only between two pen-down knots: the descent to a stroke's first point
            // and the lift from its last are in the air.
            pen_down: a.goal.pen_down && b.goal.pen_down,
            force_n: a.goal.force_n + (b.goal.force_n - a.goal.force_n) * s,
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::UnitQuaternion;

    use super::*;
    use crate::shaping::{PANDA_DDQ_MAX, PenShaper, ShapingLimits};
    use crate::{DOF, Jac};

    fn at(x: f64, y: f64, down: bool) -> PenGoal {
        PenGoal::at_rest(Isometry3::translation(x, y, 0.0), down, 2.0)
    }

    /// A zig-zag of 6 cm legs at a constant 0.3 m/s with instant reversals, drifting 1 cm/s.
    fn zigzag(t: f64) -> (f64, f64) {
        let leg = 0.06 / 0.3;
        let phase = (t / leg).floor();
        let f = t / leg - phase;
        let x = if phase as i64 % 2 == 0 { f } else { 1.0 - f } * 0.06;
        (x, 0.01 * t)
    }

    /// Feeds `path(t)` at 200 Hz for `seconds`, steps the clock every tick, returns the goals.
    fn run(path: impl Fn(f64) -> (f64, f64), seconds: f64, bounds: PlanBounds) -> (Vec<PenGoal>, Retimer) {
        let dt = 1e-3;
        let mut rt = Retimer::new(dt, 200, 5);
        rt.set_bounds(bounds);
        let (x0, y0) = path(0.0);
        rt.start_at(0, at(x0, y0, true), &Isometry3::identity());
        let mut out = Vec::new();
        let n = (seconds / dt) as u64;
        for k in 1..n + 6000 {
            if k % 5 == 0 && k <= n {
                let (x, y) = path(k as f64 * dt);
                rt.push(k, k * 1_000_000, at(x, y, true));
            }
            out.push(rt.step(k, false).unwrap());
        }
        (out, rt)
    }

    /// [`run`] with each target drawn at tick `k` delivered `delay(k)` ticks later (in order).
    fn run_delivered(
        path: impl Fn(f64) -> (f64, f64),
        seconds: f64,
        bounds: PlanBounds,
        delay: impl Fn(u64) -> u64,
    ) -> (Vec<(u64, PenGoal)>, Retimer) {
        let dt = 1e-3;
        let mut rt = Retimer::new(dt, 200, 5);
        rt.set_bounds(bounds);
        let (x0, y0) = path(0.0);
        rt.start_at(0, at(x0, y0, true), &Isometry3::identity());
        let n = (seconds / dt) as u64;
        let mut pending = std::collections::VecDeque::new();
        let mut last_arrival = 0;
        let mut out = Vec::new();
        for k in 1..n + 6000 {
            if k % 5 == 0 && k <= n {
                last_arrival = (k + delay(k)).max(last_arrival);
                pending.push_back((last_arrival, k));
            }
            while pending.front().is_some_and(|&(a, _)| a <= k) {
                let (_, drawn) = pending.pop_front().unwrap();
                let (x, y) = path(drawn as f64 * dt);
                rt.push(k, drawn * 1_000_000, at(x, y, true));
            }
            out.push((rt.followed_tick(), rt.step(k, false).unwrap()));
        }
        (out, rt)
    }

    /// Targets delivered late by up to 4 ticks at random (a writer woken late: the realtime
    /// stack's tablet-io beside the torque loop) keep their place in the person's timing: the arm
    /// follows the path as if they had come on time. Placed at their arrival instead, a segment
    /// of 5 ms drawn in 1 ms read as a jerk five times the real one and the clock slowed to a
    /// third of the person's speed on a slow line (6 s behind after 12 s).
    #[test]
    fn late_deliveries_keep_the_persons_timing() {
        let line = |t: f64| (0.03 * t, 0.005 * t);
        let bounds = PlanBounds { v: 0.7, a: 2.0, j: 200.0 };
        let on_time = run_delivered(line, 6.0, bounds, |_| 0).0;
        let late = run_delivered(line, 6.0, bounds, |k| (k * 7919 + k / 3) % 5).0;
        // At the end of the stream (tick 6000): as far along, within a delivery's lateness.
        let (a, b) = (on_time[5999].0 as i64, late[5999].0 as i64);
        assert!((a - b).abs() <= 5, "followed tick {a} on time, {b} delivered late");
        let a_max =
            |g: &[(u64, PenGoal)]| g.iter().map(|(_, g)| g.accel[0].abs().max(g.accel[1].abs())).fold(0.0, f64::max);
        assert!(
            a_max(&late) < 2.0 * a_max(&on_time) + 0.05,
            "acceleration {} against {}",
            a_max(&late),
            a_max(&on_time)
        );
    }

    /// A live source repeats its newest sample at every target until the next one comes (the page
    /// sends a pen's samples every 10 ms, tablet-io targets every 5 ms): the repeats add no knot,
    /// and the clock keeps the person's pace. (Each repeat used to add a knot a drift's breadth
    /// after the last: a segment of 0.005 ticks read as a jerk thousands of times the real one,
    /// and on a 9 cm/s circle the clock ran at a seventh of the person's speed.)
    #[test]
    fn a_repeated_sample_adds_no_knot_and_keeps_the_pace() {
        let dt = 1e-3;
        let run = |repeat: bool| {
            let mut rt = Retimer::new(dt, 200, 5);
            rt.set_bounds(PlanBounds { v: 0.7, a: 2.0, j: 200.0 });
            rt.start_at(0, at(0.0, 0.0, true), &Isometry3::identity());
            let circle = |t: f64| (0.07 * (t / 0.8).cos() - 0.07, 0.07 * (t / 0.8).sin());
            let mut drawn = 0;
            for k in 1..6000u64 {
                // Samples every 10 ticks; targets every 5 (the odd ones repeat the last sample).
                if k % 5 == 0 && k <= 5000 {
                    if k % 10 == 0 {
                        drawn = k;
                    } else if !repeat {
                        continue;
                    }
                    let (x, y) = circle(drawn as f64 * dt);
                    rt.push(k, drawn * 1_000_000, at(x, y, true));
                }
                rt.step(k, false).unwrap();
            }
            rt.followed_tick()
        };
        let (once, repeated) = (run(false), run(true));
        assert!(once > 4_900, "the clock reached {once} of 5000");
        assert!((once as i64 - repeated as i64).abs() <= 10, "{repeated} with repeats against {once} without");
    }

    /// A sample time that goes back (a tablet's clock stepped) neither sends the clock back nor
    /// stalls it: the knots' ticks never decrease, and the goal stays finite. (Placed at their own
    /// time, such knots went behind the newest and the clock stopped at the step.)
    #[test]
    fn a_sample_time_that_goes_back_does_not_move_the_clock_back() {
        let mut rt = Retimer::new(1e-3, 20, 5);
        rt.set_bounds(PlanBounds { v: 0.7, a: 2.0, j: 200.0 });
        rt.start_at(0, at(0.0, 0.0, true), &Isometry3::identity());
        let mut last = 0;
        for k in 1..400u64 {
            if k % 5 == 0 {
                // From tick 100 on, the samples' clock is 80 ms behind where it was.
                let drawn_ms = if k < 100 { k } else { k - 80 };
                rt.push(k, drawn_ms * 1_000_000, at(1e-4 * k as f64, 0.0, true));
            }
            let g = rt.step(k, false).unwrap();
            assert!(g.pose.translation.vector.iter().all(|v| v.is_finite()), "tick {k}");
            assert!(rt.knots.iter().zip(rt.knots.iter().skip(1)).all(|(a, b)| a.tick <= b.tick), "tick {k}");
            assert!(rt.followed_tick() >= last, "tick {k}: the clock went back to {}", rt.followed_tick());
            last = rt.followed_tick();
        }
        // Once the samples' clock has caught up with where it was, the clock goes on with them.
        assert!(last > 250, "the clock is stuck at {last}");
    }

    fn dist_to_polyline(p: &Vector2<f64>, pts: &[Vector2<f64>]) -> f64 {
        pts.windows(2)
            .map(|w| {
                let ab = w[1] - w[0];
                let s = if ab.norm_squared() > 0.0 {
                    ((p - w[0]).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (w[0] + ab * s - p).norm()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// A zig-zag with instant reversals at 0.3 m/s, far too sharp for 2 m/s^2: the retimed goal
    /// stays on the drawn path (within 0.1 mm of the polyline through the targets), slows down at
    /// each corner within the bounds, and reaches the end.
    #[test]
    fn sharp_reversals_are_followed_on_the_path_within_the_bounds() {
        let zig = zigzag;
        let bounds = PlanBounds { v: 0.7, a: 2.0, j: 200.0 };
        let (goals, rt) = run(zig, 2.0, bounds);
        let pts: Vec<Vector2<f64>> = (0..=400).map(|i| zig(i as f64 * 5e-3)).map(|(x, y)| Vector2::new(x, y)).collect();
        let mut worst = 0.0f64;
        let (mut v_max, mut a_max) = (0.0f64, 0.0f64);
        for g in &goals {
            let p = g.pose.translation.vector.xy();
            worst = worst.max(dist_to_polyline(&p, &pts));
            v_max = v_max.max(g.twist[0].abs().max(g.twist[1].abs()));
            a_max = a_max.max(g.accel[0].abs().max(g.accel[1].abs()));
        }
        assert!(worst < 1e-4, "off the path by {worst} m");
        assert!(v_max <= 0.7 * PLAN_MARGIN * 1.05, "speed {v_max}");
        // The planned acceleration, with the rate's own changes (the shaper bounds the rest).
        assert!(a_max <= 2.0 * PLAN_MARGIN * 1.3, "acceleration {a_max}");
        let end = goals.last().unwrap().pose.translation.vector.xy();
        assert!((end - pts[400]).norm() < 1e-6, "did not reach the end: {end:?}");
        assert_eq!(rt.skipped(), 0);
    }

    /// A slow path is followed at the operator's speed, exactly `lookahead` behind.
    #[test]
    fn a_slow_path_runs_at_the_operators_speed_lookahead_behind() {
        let line = |t: f64| (0.05 * t, 0.0);
        let bounds = PlanBounds { v: 0.7, a: 2.0, j: 200.0 };
        let dt = 1e-3;
        let mut rt = Retimer::new(dt, 200, 5);
        rt.set_bounds(bounds);
        rt.start_at(0, at(0.0, 0.0, true), &Isometry3::identity());
        for k in 1..4000u64 {
            if k % 5 == 0 {
                let (x, y) = line(k as f64 * dt);
                rt.push(k, k * 1_000_000, at(x, y, true));
            }
            let g = rt.step(k, false).unwrap();
            if k > 2500 {
                assert!((rt.rate() - 1.0).abs() < 1e-3, "tick {k}: rate {}", rt.rate());
                assert!((rt.lag_ticks(k) - 199.5).abs() < 1.0, "tick {k}: lag {}", rt.lag_ticks(k));
                assert!((g.twist[0] - 0.05).abs() < 1e-3, "tick {k}: speed {}", g.twist[0]);
            }
        }
    }

    /// Holding stops the clock where it is; releasing resumes the path.
    #[test]
    fn a_hold_stops_the_clock() {
        let dt = 1e-3;
        let mut rt = Retimer::new(dt, 50, 5);
        rt.set_bounds(PlanBounds { v: 0.7, a: 2.0, j: 200.0 });
        rt.start_at(0, at(0.0, 0.0, false), &Isometry3::identity());
        let mut held_at = None;
        for k in 1..1000u64 {
            if k % 5 == 0 {
                // On paper until the hold ends, then in the air (where the clock catches up).
                rt.push(k, k * 1_000_000, at(0.0, 0.0, k < 450));
            }
            let hold = (300..400).contains(&k);
            rt.step(k, hold);
            if k == 320 {
                held_at = Some(rt.tau);
            }
            if k == 399 {
                assert_eq!(Some(rt.tau), held_at, "the clock moved while held");
            }
        }
        assert!(rt.lag_ticks(999) < 60.0, "did not catch up: {}", rt.lag_ticks(999));
    }

    /// A clock that falls more than MAX_LAG_S behind skips knots instead of growing its buffer.
    #[test]
    fn the_buffer_never_grows() {
        let dt = 1e-3;
        let mut rt = Retimer::new(dt, 50, 5);
        rt.set_bounds(PlanBounds { v: 0.01, a: 0.1, j: 10.0 });
        rt.start_at(0, at(0.0, 0.0, true), &Isometry3::identity());
        let cap = rt.knots.capacity();
        for k in 1..20_000u64 {
            if k % 5 == 0 {
                rt.push(k, k * 1_000_000, at(0.2 * (k as f64 * dt).sin(), 0.0, true));
            }
            rt.step(k, false);
        }
        assert!(rt.skipped() > 0);
        assert_eq!(rt.knots.capacity(), cap);
        assert!(rt.lag_ticks(20_000) <= MAX_LAG_S / dt + 50.0);
    }

    /// The retimer and the shaper together: a zig-zag with instant reversals, through the shaper at
    /// the Panda's ready pose (whose joint limits scale the bounds down to about 1.9 m/s^2), is
    /// followed by the shaped goal within 0.3 mm of the retimed path: the plan is within what the
    /// shaper allows, so the shaper does not cut it.
    #[test]
    fn the_shaper_follows_the_retimed_path() {
        let model = robot_model::Model::panda().unwrap();
        let mut data = robot_model::Data::new(&model);
        let f = model.frame_id("panda_link8").unwrap();
        let jf = robot_model::jacobian(&model, &mut data, &robot_model::ik::PANDA_Q_READY, f);
        let j = Jac::from_fn(|r, c| jf[(r, c)]);
        let mut sh = PenShaper::new(ShapingLimits::default(), 1e-3, [2.175; DOF], PANDA_DDQ_MAX);
        let dt = 1e-3;
        let mut rt = Retimer::new(dt, 200, 5);
        let start = at(0.0, 0.0, true);
        rt.start_at(0, start, &Isometry3::identity());
        sh.reset(&Isometry3::identity(), &UnitQuaternion::identity(), &start.pose, &Vec6::zeros());
        let mut worst = 0.0f64;
        for k in 1..8000u64 {
            if k % 5 == 0 && k <= 2000 {
                let (x, y) = zigzag(k as f64 * dt);
                rt.push(k, k * 1_000_000, at(x, y, true));
            }
            let g = rt.step(k, false).unwrap();
            let out = sh.step(&g, &j);
            rt.set_bounds(sh.plan_bounds());
            worst = worst.max(out.lag_m);
        }
        assert!(worst < 3e-4, "the shaped goal left the retimed path by {worst} m");
        assert_eq!(rt.skipped(), 0);
    }
}
