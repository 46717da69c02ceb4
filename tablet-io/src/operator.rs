//! A simulated operator (`--source operator:SHAPE:SEED`): a model of a person drawing a reference
//! shape on the tablet while watching the camera's view, for `avatar study sim`. It is a model of
//! an operator, not a user study: what it shows is how the camera conditions change the input a
//! person of this model would give, within the model's assumptions.
//!
//! **Movement.** Each side of the shape (the circle: each quarter) is one stroke of the
//! sigma-lognormal model of handwriting (Plamondon, "A kinematic theory of rapid human movements",
//! Biological Cybernetics 72, 1995; Plamondon and Djioua, Human Movement Science 25, 2006): the
//! speed along the stroke is a lognormal function of time, `v(t) = D / (sigma sqrt(2 pi) (t - t0))
//! exp(-(ln(t - t0) - mu)^2 / (2 sigma^2))`, so it rises fast and falls slowly; consecutive strokes
//! overlap (`stroke_overlap`) or pause (`stroke_pause_sd_s`). The progress along the path is the
//! sum of the strokes' lognormal distribution functions, each taken over `mu +- 3 sigma` and scaled
//! to its length. Per trial (the seed) the size, the centre, the speed and every stroke's `sigma`
//! and pause are drawn from the distributions of `[operator]`.
//!
//! **Tremor.** Physiological tremor, 8-12 Hz (Elble and Koller, "Tremor", Johns Hopkins, 1990;
//! McAuley and Marsden, Brain 123, 2000): three sinusoids a paper axis of random frequency in
//! `tremor_band_hz` and random phase, `tremor_rms_m` RMS per axis.
//!
//! **Visual feedback.** The operator acts on the frame `visual_delay_ms` old (about 150 ms before
//! visual feedback corrects a moving hand: Saunders and Knill, Experimental Brain Research 152,
//! 2003). While the frame shows the pen tip, the hand's error from the reference decays at
//! `correction_rate_per_s` times the share of the drawn ink the operator resolves in the frame
//! (the ink is what the stroke is placed against); while it does not, the hand drifts at `drift_speed_m_s` in a
//! direction drawn each time the view is lost (unseen hands drift: Wann and Ibrahim, Experimental
//! Brain Research 91, 1992), and a random walk of `drift_noise_m_sqrt_s` acts always. The error
//! moves with a velocity that relaxes toward its aim, so the hand's path stays smooth.
//!
//! **Acuity.** What the frame shows is seen only as far as the operator can resolve it
//! (`acuity_px`, about one display pixel): the drawn ink counts in proportion to the stroke's
//! width in the picture (the pen's width times the resolution at the ink, px/mm) up to
//! `acuity_px`, so a 0.8 mm line at 0.27 px/mm (a fifth of a pixel) is a fifth seen; and an error
//! of the hand smaller than `acuity_px` pixels at the pen tip is not seen at all (the correction
//! acts on the error less that dead zone), so a sheet shown at a few tenths of a pixel per
//! millimetre leaves millimetres of error uncorrected.
//!
//! **Steering (`te`).** When the frame hides the tip or shows less than `view_ok_ink_fraction` of
//! the ink (as resolved), the operator notices after `reaction_time_ms` (a simple visual reaction, about 0.2-0.3
//! s), stops drawing (the hand holds, the pen down), and presses a camera key every
//! `key_interval_ms` (Card, Moran and Newell's Keystroke-Level Model, CACM 23, 1980: 0.28 s a key
//! for an average typist) until the view is good again or `max_keys_per_episode` keys are in;
//! it resumes after another reaction time and does not steer again for `steering_refractory_ms`.
//! The key: a tip out of view or far off the image's centre is turned toward (yaw `j`/`l`, pitch
//! `i`/`k`); a tip in view but hidden, or hidden ink, is looked around: the camera moves the way
//! the tip lies from the arm's pixels around it (the arm, nearer the camera, then slides off the
//! tip), the six moves ranked by how well they go that way; a key whose frames show the camera
//! where it was (the planner refused it) is given up for the next. This is a heuristic of the
//! model, not a measured strategy.
//!
//! Everything is a function of the seed and the views, so a lockstep run with the same seed (and
//! so the same frames) repeats exactly. The step allocates nothing.

use core::f64::consts::TAU;

use avatar_core::config::{Config, OperatorSection};
use avatar_core::rng::SplitMix64;
use nalgebra::Vector3;
use shm_types::{PenTipView, TabletSample};

use crate::shapes::{LEAD_IN_S, LEAD_OUT_S, ReferenceShape, ShapeError, ShapeSource, pen_sample};

/// The most strokes a shape has (the square's four sides, the circle's quarters, a margin).
const MAX_STROKES: usize = 16;
/// Each stroke's lognormal is taken over `mu +- STROKE_SPAN_SIGMAS sigma`.
const STROKE_SPAN_SIGMAS: f64 = 3.0;
/// The hand's error velocity follows its aim with this time constant, s.
const HAND_TIME_CONSTANT_S: f64 = 0.3;
/// A key moved the camera when its frames show it this far (m) or turned this much (rad).
const MOVED_M: f64 = 0.003;
const MOVED_RAD: f64 = 0.005;
/// A tip further off the image's centre than this share of the half-size is turned toward.
const OFF_CENTRE: f64 = 0.6;

/// What the operator sees of one rendered frame (from the camera's report).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// The frame's robot tick.
    pub tick: u64,
    /// What it shows of the pen tip, and where the tip projects (pixels).
    pub tip: PenTipView,
    pub tip_px: [f64; 2],
    /// Share of the drawn ink the frame shows (1 before any).
    pub ink_fraction: f64,
    /// The resolution on the paper at the pen tip and over the visible ink (0 when none is
    /// visible), px/mm.
    pub px_per_mm_tip: f64,
    pub px_per_mm_ink: f64,
    /// Where the camera was and where it looked (its optical axis), world: what a person sees
    /// of the camera's own motion in the picture.
    pub cam_position_m: Vector3<f64>,
    pub cam_axis: Vector3<f64>,
    /// The image's right and down directions in the world.
    pub cam_right: Vector3<f64>,
    pub cam_down: Vector3<f64>,
    /// Where the arm's pixels around the tip are centred (0 when none is near), pixels.
    pub arm_px: [f64; 2],
}

/// The six translation keys and their world directions (`planner::teleop`).
const MOVES: [(u8, Vector3<f64>); 6] = [
    (b'w', Vector3::new(1.0, 0.0, 0.0)),
    (b's', Vector3::new(-1.0, 0.0, 0.0)),
    (b'a', Vector3::new(0.0, 1.0, 0.0)),
    (b'd', Vector3::new(0.0, -1.0, 0.0)),
    (b'r', Vector3::new(0.0, 0.0, 1.0)),
    (b'f', Vector3::new(0.0, 0.0, -1.0)),
];

/// The bit of a camera key in [`OperatorSource`]'s failed set.
fn key_bit(key: u8) -> u16 {
    b"wsadrfqeikjl".iter().position(|k| *k == key).map_or(0, |i| 1 << i)
}

/// One sigma-lognormal stroke along the path: `length_m` of arc from where the previous ended.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Stroke {
    length_m: f64,
    /// Time origin, log-time delay and log-response time of the lognormal (s, ln s, -).
    t0_s: f64,
    mu: f64,
    sigma: f64,
}

impl Stroke {
    /// The stroke's progress at stroke time `t_s`, 0..=1.
    fn progress(&self, t_s: f64) -> f64 {
        let dt = t_s - self.t0_s;
        if dt <= 0.0 {
            return 0.0;
        }
        let z = (dt.ln() - self.mu) / self.sigma;
        let (lo, hi) = (normal_cdf(-STROKE_SPAN_SIGMAS), normal_cdf(STROKE_SPAN_SIGMAS));
        ((normal_cdf(z) - lo) / (hi - lo)).clamp(0.0, 1.0)
    }

    /// When the stroke's span starts and ends, stroke time, s.
    fn span_s(&self) -> (f64, f64) {
        let at = |k: f64| self.t0_s + (self.mu + k * self.sigma).exp();
        (at(-STROKE_SPAN_SIGMAS), at(STROKE_SPAN_SIGMAS))
    }
}

/// What the operator is doing about the view (`te`).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Attention {
    /// Drawing; the view is good (or not steerable).
    Drawing,
    /// The view went bad at this time (s); steering starts after the reaction time.
    Noticed(f64),
    /// Steering: the next key at this time (s), keys pressed in this episode.
    Steering { next_key_s: f64, keys: u32 },
    /// Done steering; drawing resumes at this time (s).
    Resuming(f64),
}

/// What the operator did, for the run's summary.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OperatorCounts {
    /// Keys pressed, steering episodes, and the time spent not drawing because of them, s.
    pub keys: u64,
    pub episodes: u64,
    pub steering_s: f64,
    /// Time the stroke went on without the frame showing the pen tip, s.
    pub unseen_s: f64,
    /// The largest distance of the hand from its reference, m.
    pub max_error_m: f64,
    /// This trial's draws: speed along the path, m/s, and size against the reference.
    pub speed_m_s: f64,
    pub scale: f64,
}

/// The simulated operator. See the module's documentation.
#[derive(Debug, Clone)]
pub struct OperatorSource {
    p: OperatorSection,
    shape: ShapeSource,
    paper_size_m: [f64; 2],
    /// The pen's stroke width, m (what the acuity is held against).
    pub(crate) pen_width_m: f64,
    scale: f64,
    offset_m: [f64; 2],
    strokes: [Stroke; MAX_STROKES],
    stroke_count: usize,
    /// When the last stroke's span ends, stroke time, s.
    stroke_end_s: f64,
    /// Tremor components per paper axis: (amplitude m, angular frequency rad/s, phase rad).
    tremor: [[(f64, f64, f64); 3]; 2],
    rng: SplitMix64,
    steer: bool,
    image_size_px: [f64; 2],
    /// The source time of the last call, s.
    last_t_s: f64,
    /// The motor clock, s: the source's time less the pauses for steering.
    motor_s: f64,
    error_m: [f64; 2],
    /// The error's velocity, m/s.
    error_v: [f64; 2],
    drift_dir: [f64; 2],
    seen_before: bool,
    view: Option<View>,
    attention: Attention,
    last_episode_end_s: f64,
    /// Keys that did nothing in this steering episode (bit per key, [`key_bit`]), and the last key
    /// pressed with the view it was pressed on.
    failed_keys: u16,
    last_press: Option<(u8, View)>,
    key: Option<u8>,
    counts: OperatorCounts,
}

impl OperatorSource {
    /// The operator drawing `shape` (laid out as the reference shape from the config), its trial
    /// drawn from `seed`; `steer`: it steers the camera (`te`).
    pub fn new(shape: ReferenceShape, seed: u64, steer: bool, cfg: &Config) -> Result<Self, ShapeError> {
        let reference = ShapeSource::from_config(shape, cfg)?;
        let p = cfg.operator.clone();
        let mut rng = SplitMix64(seed ^ 0x6F70_6572_6174_6F72);
        let scale = (1.0 + p.size_sd * gaussian(&mut rng)).clamp(0.7, 1.15);
        let offset_m = [p.position_sd_m * gaussian(&mut rng), p.position_sd_m * gaussian(&mut rng)];
        let speed_m_s = p.speed_m_s * (p.speed_log_sd * gaussian(&mut rng)).exp();
        let breaks = reference.stroke_breaks_m();
        let mut strokes = [Stroke::default(); MAX_STROKES];
        let mut stroke_count = 0;
        let mut span_start_s = 0.0;
        let mut stroke_end_s = 0.0;
        for w in breaks.windows(2).take(MAX_STROKES) {
            let length_m = (w[1] - w[0]) * scale;
            let sigma = rng.uniform(p.stroke_sigma[0], p.stroke_sigma[1].max(p.stroke_sigma[0] + 1e-9));
            // The span (mu +- 3 sigma) lasts as long as the trial's mean speed takes over the stroke.
            let span_s = length_m / speed_m_s;
            let mu = (span_s / (2.0 * (STROKE_SPAN_SIGMAS * sigma).sinh())).ln();
            let t0_s = span_start_s - (mu - STROKE_SPAN_SIGMAS * sigma).exp();
            let s = Stroke { length_m, t0_s, mu, sigma };
            stroke_end_s = s.span_s().1;
            strokes[stroke_count] = s;
            stroke_count += 1;
            span_start_s += span_s * (1.0 - p.stroke_overlap) + (p.stroke_pause_sd_s * gaussian(&mut rng)).abs();
        }
        let amplitude = p.tremor_rms_m * (2.0f64 / 3.0).sqrt();
        let mut tremor = [[(0.0, 0.0, 0.0); 3]; 2];
        for axis in &mut tremor {
            for c in axis.iter_mut() {
                *c = (amplitude, TAU * rng.uniform(p.tremor_band_hz[0], p.tremor_band_hz[1]), rng.uniform(0.0, TAU));
            }
        }
        let [w, h] = cfg.scene.camera.resolution;
        Ok(Self {
            p,
            paper_size_m: cfg.scene.paper.size_m,
            pen_width_m: cfg.scene.pen.width_m,
            shape: reference,
            scale,
            offset_m,
            strokes,
            stroke_count,
            stroke_end_s,
            tremor,
            rng,
            steer,
            image_size_px: [w as f64, h as f64],
            last_t_s: 0.0,
            motor_s: 0.0,
            error_m: [0.0; 2],
            error_v: [0.0; 2],
            drift_dir: [1.0, 0.0],
            seen_before: true,
            view: None,
            attention: Attention::Drawing,
            last_episode_end_s: f64::NEG_INFINITY,
            failed_keys: 0,
            last_press: None,
            key: None,
            counts: OperatorCounts { speed_m_s, scale, ..Default::default() },
        })
    }

    /// The shape drawn.
    pub fn shape(&self) -> ReferenceShape {
        self.shape.shape()
    }

    /// Whether it steers the camera.
    pub fn steers(&self) -> bool {
        self.steer
    }

    /// Makes it steer the camera (`te`) or not.
    pub fn set_steering(&mut self, steer: bool) {
        self.steer = steer;
    }

    /// The drawing's length without pauses for steering (hover, strokes, hover), s.
    pub fn nominal_duration_s(&self) -> f64 {
        LEAD_IN_S + self.stroke_end_s + LEAD_OUT_S
    }

    /// Whether the operator is done by motor time: the pen has left the tablet.
    pub fn finished(&self) -> bool {
        self.motor_s > self.nominal_duration_s()
    }

    /// The newest frame the operator may act on (already `visual_delay_ms` old).
    pub fn see(&mut self, view: View) {
        self.view = Some(view);
    }

    /// The camera key pressed at the last sample, if any.
    pub fn take_key(&mut self) -> Option<u8> {
        self.key.take()
    }

    /// What it did so far.
    pub fn counts(&self) -> OperatorCounts {
        self.counts
    }

    /// The length of this trial's path (the reference's, scaled), m.
    pub fn path_length_m(&self) -> f64 {
        self.shape.path_length_m() * self.scale
    }

    /// The reference path's point at arc length `s_m` of this trial (scaled and moved), paper m.
    pub fn reference_point_m(&self, s_m: f64) -> [f64; 2] {
        let c = self.shape.centre_m();
        let p = self.shape.path_point_m(s_m / self.scale);
        [c[0] + self.offset_m[0] + self.scale * (p[0] - c[0]), c[1] + self.offset_m[1] + self.scale * (p[1] - c[1])]
    }

    /// Arc length along this trial's path at stroke time `t_s`, m.
    fn arc_length_m(&self, t_s: f64) -> f64 {
        if t_s >= self.stroke_end_s {
            return self.strokes[..self.stroke_count].iter().map(|s| s.length_m).sum();
        }
        self.strokes[..self.stroke_count].iter().map(|s| s.length_m * s.progress(t_s)).sum()
    }

    fn in_stroke(&self) -> bool {
        (LEAD_IN_S..LEAD_IN_S + self.stroke_end_s).contains(&self.motor_s)
    }

    /// The view is bad for steering: the tip not visible, or too little of the ink resolved.
    fn bad_view(&self) -> bool {
        self.view.is_some_and(|v| v.tip != PenTipView::Visible || self.resolved_ink(&v) < self.p.view_ok_ink_fraction)
    }

    /// The share of the drawn ink the operator resolves in `v`: what the frame shows, times the
    /// stroke's width in the picture over the acuity (at most 1). Before any ink is visible the
    /// resolution at the tip stands in for the ink's.
    fn resolved_ink(&self, v: &View) -> f64 {
        let px_per_mm = if v.px_per_mm_ink > 0.0 { v.px_per_mm_ink } else { v.px_per_mm_tip };
        let stroke_px = self.pen_width_m * 1e3 * px_per_mm;
        v.ink_fraction * (stroke_px / self.p.acuity_px).clamp(0.0, 1.0)
    }

    /// The least error of the hand the operator sees in `v`: `acuity_px` pixels at the pen tip, m
    /// (unbounded when the resolution is unknown or zero).
    fn unresolved_m(&self, v: &View) -> f64 {
        if v.px_per_mm_tip > 0.0 { self.p.acuity_px / v.px_per_mm_tip * 1e-3 } else { f64::INFINITY }
    }

    /// The next key of a steering episode, from the newest view; `None` when every key that
    /// could help has failed in this episode. A key fails when the frames after it show the
    /// camera where it was (the planner refused it: out of reach, too fast, too close): the
    /// operator sees that nothing moved and tries the next one.
    fn choose_key(&mut self) -> Option<u8> {
        let v = self.view?;
        if let Some((key, before)) = self.last_press.take()
            && (v.cam_position_m - before.cam_position_m).norm() < MOVED_M
            && v.cam_axis.angle(&before.cam_axis) < MOVED_RAD
        {
            self.failed_keys |= key_bit(key);
        }
        let [w, h] = self.image_size_px;
        let (dx, dy) = ((v.tip_px[0] - 0.5 * w) / (0.5 * w), (v.tip_px[1] - 0.5 * h) / (0.5 * h));
        let behind = v.tip == PenTipView::OutOfView && v.tip_px == [0.0, 0.0];
        let turn_x = if dx > 0.0 { b'j' } else { b'l' };
        let turn_y = if dy > 0.0 || behind { b'k' } else { b'i' };
        // Hidden: move the camera the way the tip lies from the arm's pixels around it (the arm,
        // nearer the camera, then slides off the tip the other way); the six moves ranked by how
        // well they go that way in the world. Up first without an arm in sight.
        let away = if v.arm_px == [0.0, 0.0] {
            Vector3::z()
        } else {
            v.cam_right * (v.tip_px[0] - v.arm_px[0]) + v.cam_down * (v.tip_px[1] - v.arm_px[1])
        };
        let mut moves = MOVES;
        moves.sort_by(|a, b| b.1.dot(&away).total_cmp(&a.1.dot(&away)));
        let mut order = [0u8; 8];
        // Off the centre or out of view: turn toward the tip first (the larger offset first).
        if behind || v.tip == PenTipView::OutOfView || dx.abs() > OFF_CENTRE || dy.abs() > OFF_CENTRE {
            let (first, second) = if dx.abs() >= dy.abs() && !behind { (turn_x, turn_y) } else { (turn_y, turn_x) };
            order[..2].copy_from_slice(&[first, second]);
            for (o, m) in order[2..].iter_mut().zip(&moves) {
                *o = m.0;
            }
        } else {
            for (o, m) in order.iter_mut().zip(&moves) {
                *o = m.0;
            }
        }
        let key = order.into_iter().find(|k| *k != 0 && self.failed_keys & key_bit(*k) == 0)?;
        self.last_press = Some((key, v));
        Some(key)
    }

    /// Advances attention (`te`) to `t_s`; whether the hand moves now.
    fn attend(&mut self, t_s: f64) -> bool {
        if !self.steer {
            return true;
        }
        let p = &self.p;
        let (reaction_s, interval_s) = (p.reaction_time_ms * 1e-3, p.key_interval_ms * 1e-3);
        let (refractory_s, max_keys) = (p.steering_refractory_ms * 1e-3, p.max_keys_per_episode);
        let bad = self.bad_view();
        self.attention = match self.attention {
            Attention::Drawing if bad && self.in_stroke() && t_s >= self.last_episode_end_s + refractory_s => {
                Attention::Noticed(t_s)
            }
            Attention::Noticed(_) if !bad => Attention::Drawing,
            Attention::Noticed(at) if t_s >= at + reaction_s => {
                self.counts.episodes += 1;
                Attention::Steering { next_key_s: t_s, keys: 0 }
            }
            Attention::Steering { .. } if !bad => {
                self.failed_keys = 0;
                self.last_press = None;
                Attention::Resuming(t_s + reaction_s)
            }
            Attention::Steering { next_key_s, keys } if t_s >= next_key_s => {
                self.key = self.choose_key();
                self.counts.keys += self.key.is_some() as u64;
                if self.key.is_none() || keys + 1 >= max_keys {
                    self.failed_keys = 0;
                    self.last_press = None;
                    Attention::Resuming(t_s + reaction_s)
                } else {
                    Attention::Steering { next_key_s: next_key_s + interval_s, keys: keys + 1 }
                }
            }
            Attention::Resuming(at) if t_s >= at => {
                self.last_episode_end_s = t_s;
                Attention::Drawing
            }
            a => a,
        };
        matches!(self.attention, Attention::Drawing | Attention::Noticed(_))
    }

    /// The hand's error from the reference over `dt_s` of drawing, from what the view shows. The
    /// error moves with a velocity that relaxes (time constant [`HAND_TIME_CONSTANT_S`]) toward
    /// the correction (seen) or the drift (unseen), plus noise: the hand's path stays smooth, as a
    /// person's does (a random walk of the position itself would zig-zag at every sample).
    fn feedback(&mut self, dt_s: f64) {
        let p = &self.p;
        let seen = self.view.is_none_or(|v| v.tip == PenTipView::Visible);
        let aim = if seen {
            // Before the first frame: the operator's own eyes on the tablet, everything seen.
            let (w, dead_m) = self.view.map_or((1.0, 0.0), |v| (self.resolved_ink(&v), self.unresolved_m(&v)));
            let e = self.error_m[0].hypot(self.error_m[1]);
            let seen_share = if e > dead_m { 1.0 - dead_m / e } else { 0.0 };
            self.error_m.map(|x| -p.correction_rate_per_s * w * seen_share * x)
        } else {
            if self.seen_before {
                let a = self.rng.uniform(0.0, TAU);
                self.drift_dir = [a.cos(), a.sin()];
            }
            self.counts.unseen_s += dt_s;
            [p.drift_speed_m_s * self.drift_dir[0], p.drift_speed_m_s * self.drift_dir[1]]
        };
        self.seen_before = seen;
        // An Ornstein-Uhlenbeck velocity: its integral diffuses as `drift_noise_m_sqrt_s`.
        let tc = HAND_TIME_CONSTANT_S;
        let kick = p.drift_noise_m_sqrt_s / tc * dt_s.sqrt();
        let relax = 1.0 - (-dt_s / tc).exp();
        for i in 0..2 {
            self.error_v[i] += (aim[i] - self.error_v[i]) * relax + kick * gaussian(&mut self.rng);
            self.error_m[i] += self.error_v[i] * dt_s;
        }
        self.counts.max_error_m = self.counts.max_error_m.max(self.error_m[0].hypot(self.error_m[1]));
    }

    /// The sample at source time `t_s` (calls come in time order; negative before the start).
    pub fn sample_at(&mut self, t_s: f64) -> TabletSample {
        let dt_s = (t_s - self.last_t_s).max(0.0);
        self.last_t_s = self.last_t_s.max(t_s);
        if t_s > 0.0 && dt_s > 0.0 {
            if self.attend(t_s) {
                if self.in_stroke() {
                    self.feedback(dt_s);
                }
                self.motor_s += dt_s;
            } else {
                self.counts.steering_s += dt_s;
            }
        }
        let tau = self.motor_s - LEAD_IN_S;
        let touching = self.in_stroke();
        let in_range = !self.finished();
        let r = self.reference_point_m(self.arc_length_m(tau.max(0.0)));
        let mut pos = [r[0] + self.error_m[0], r[1] + self.error_m[1]];
        for (axis, p) in pos.iter_mut().enumerate() {
            *p += self.tremor[axis].iter().map(|(a, w, phi)| a * (w * t_s.max(0.0) + phi).sin()).sum::<f64>();
        }
        pen_sample(t_s, touching.then_some((tau, self.stroke_end_s)), in_range, pos, self.paper_size_m)
    }
}

/// A standard normal draw (Box-Muller).
fn gaussian(rng: &mut SplitMix64) -> f64 {
    let u1 = rng.unit().max(f64::MIN_POSITIVE);
    let u2 = rng.unit();
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

/// The standard normal distribution function, through `erfc` (W. J. Cody's rational
/// approximations are what libm uses; this one is Numerical Recipes' `erfcc`, relative error
/// below 1.2e-7, about 0.1 um on a 1 m stroke).
fn normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z / core::f64::consts::SQRT_2)
}

fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::TOUCH;

    fn cfg() -> Config {
        Config::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/avatar.toml")).unwrap()
    }

    fn seen(tick: u64) -> View {
        View {
            tick,
            tip: PenTipView::Visible,
            tip_px: [640.0, 360.0],
            ink_fraction: 1.0,
            px_per_mm_tip: 2.0,
            px_per_mm_ink: 2.0,
            cam_position_m: Vector3::zeros(),
            cam_axis: Vector3::z(),
            cam_right: Vector3::x(),
            cam_down: -Vector3::y(),
            arm_px: [0.0, 0.0],
        }
    }

    /// Runs the operator at 200 Hz with a view from `view(t)`; (samples, seconds until done).
    fn run(op: &mut OperatorSource, view: impl Fn(f64) -> View) -> (Vec<TabletSample>, f64) {
        let mut out = vec![];
        let mut t = 0.0;
        while !op.finished() && t < 600.0 {
            op.see(view(t));
            out.push(op.sample_at(t));
            t += 0.005;
        }
        (out, t)
    }

    #[test]
    fn the_normal_cdf_is_right() {
        for (z, p) in
            [(0.0, 0.5), (1.0, 0.841_344_746_068_543), (-2.0, 0.022_750_131_948_179), (3.0, 0.998_650_101_968_37)]
        {
            assert!((normal_cdf(z) - p).abs() < 2e-7, "{z}: {} vs {p}", normal_cdf(z));
        }
    }

    #[test]
    fn a_seen_trial_follows_the_path_end_to_end_and_repeats_with_its_seed() {
        let c = cfg();
        for shape in [ReferenceShape::Line, ReferenceShape::Square, ReferenceShape::Triangle, ReferenceShape::Circle] {
            let mut a = OperatorSource::new(shape, 7, false, &c).unwrap();
            let (sa, _) = run(&mut a, |t| seen((t * 1000.0) as u64));
            let mut b = OperatorSource::new(shape, 7, false, &c).unwrap();
            let (sb, _) = run(&mut b, |t| seen((t * 1000.0) as u64));
            assert_eq!(sa, sb, "{shape:?}: the same seed, the same samples");
            let mut other = OperatorSource::new(shape, 8, false, &c).unwrap();
            let (so, _) = run(&mut other, |t| seen((t * 1000.0) as u64));
            assert_ne!(sa, so, "{shape:?}: another seed, another trial");
            // Seen throughout, the hand stays within a few millimetres of its reference and the
            // arc length reaches the whole path.
            assert!(a.counts().max_error_m < 0.005, "{shape:?}: {:?}", a.counts());
            let total: f64 = a.strokes[..a.stroke_count].iter().map(|s| s.length_m).sum();
            assert!((a.arc_length_m(a.stroke_end_s) - total).abs() < 1e-12);
            assert!(sa.iter().any(|s| s.buttons & TOUCH != 0) && sa.last().unwrap().buttons == 0);
        }
    }

    #[test]
    fn speed_is_lognormal_per_stroke_and_human() {
        let c = cfg();
        let mut op = OperatorSource::new(ReferenceShape::Square, 3, false, &c).unwrap();
        let (s, _) = run(&mut op, |t| seen((t * 1000.0) as u64));
        let [w, h] = c.scene.paper.size_m;
        let speeds: Vec<f64> =
            s.windows(2).map(|p| ((p[1].x - p[0].x) * w).hypot((p[1].y - p[0].y) * h) / 0.005).collect();
        let peak = speeds.iter().copied().fold(0.0, f64::max);
        // A careful person: peaks of a few to a few tens of cm/s (REFERENCE.md section 13).
        assert!(peak > op.counts().speed_m_s && peak < 0.5, "peak {peak} m/s for {:?}", op.counts());
    }

    #[test]
    fn an_unseen_hand_drifts_and_a_seen_one_comes_back() {
        let c = cfg();
        let hidden = |t: f64| View { tip: PenTipView::Hidden, ..seen((t * 1000.0) as u64) };
        let mut blind = OperatorSource::new(ReferenceShape::Circle, 1, false, &c).unwrap();
        run(&mut blind, hidden);
        let mut sighted = OperatorSource::new(ReferenceShape::Circle, 1, false, &c).unwrap();
        run(&mut sighted, |t| seen((t * 1000.0) as u64));
        assert!(
            blind.counts().max_error_m > 3.0 * sighted.counts().max_error_m,
            "blind {:?} vs sighted {:?}",
            blind.counts(),
            sighted.counts()
        );
        assert!(blind.counts().unseen_s > 5.0 && sighted.counts().unseen_s == 0.0);
    }

    #[test]
    fn a_sheet_seen_at_a_few_tenths_of_a_pixel_per_millimetre_leaves_the_hand_uncorrected() {
        let c = cfg();
        // The seed's sliver (0.27 px/mm: the 0.8 mm stroke a fifth of a pixel, the tip's dead zone
        // 3.7 mm) against a readable view (1.5 px/mm), the same trial.
        let at = |px_per_mm: f64| {
            move |t: f64| View { px_per_mm_tip: px_per_mm, px_per_mm_ink: px_per_mm, ..seen((t * 1000.0) as u64) }
        };
        let mut sliver = OperatorSource::new(ReferenceShape::Circle, 4, false, &c).unwrap();
        run(&mut sliver, at(0.27));
        let mut readable = OperatorSource::new(ReferenceShape::Circle, 4, false, &c).unwrap();
        run(&mut readable, at(1.5));
        let (a, b) = (sliver.counts().max_error_m, readable.counts().max_error_m);
        assert!(a > 1.5 * b && a > 0.003, "sliver {a} m against readable {b} m");
        // What the operator resolves of the ink: the stroke's share of a pixel, at most all of it.
        let v = at(0.27)(0.0);
        assert!((sliver.resolved_ink(&v) - 0.8 * 0.27).abs() < 1e-9);
        assert_eq!(sliver.resolved_ink(&at(1.5)(0.0)), 1.0);
        assert!((sliver.unresolved_m(&v) - 1e-3 / 0.27).abs() < 1e-12);
    }

    #[test]
    fn a_steering_operator_stops_drawing_presses_keys_and_goes_on() {
        let c = cfg();
        // The tip hidden for the stroke's first 3 s (motor time unknown here: by wall time).
        let view = |t: f64| {
            let tip = if (1.0..4.0).contains(&t) { PenTipView::Hidden } else { PenTipView::Visible };
            View { tip, ..seen((t * 1000.0) as u64) }
        };
        let mut te = OperatorSource::new(ReferenceShape::Line, 2, true, &c).unwrap();
        let (_, t_te) = run(&mut te, view);
        let mut au = OperatorSource::new(ReferenceShape::Line, 2, false, &c).unwrap();
        let (_, t_au) = run(&mut au, view);
        let k = te.counts();
        assert!(k.episodes == 1 && k.keys >= 5, "{k:?}");
        // It stopped for the keys: the drawing took longer by about the steering time.
        assert!((t_te - t_au - k.steering_s).abs() < 0.02, "{t_te} vs {t_au}, {k:?}");
        assert_eq!(au.counts().keys, 0);
        // Hidden tip, centred: look over the arm, up while the camera moves; a key whose frames
        // show the camera where it was is given up for the next.
        let mut op = OperatorSource::new(ReferenceShape::Line, 2, true, &c).unwrap();
        let hidden = View { tip: PenTipView::Hidden, ..seen(0) };
        let moved = |v: View, dz: f64| View { cam_position_m: v.cam_position_m + Vector3::new(0.0, 0.0, dz), ..v };
        op.see(hidden);
        assert_eq!(op.choose_key(), Some(b'r'));
        op.see(moved(hidden, 0.01));
        assert_eq!(op.choose_key(), Some(b'r'), "it moved: up again");
        op.see(moved(hidden, 0.01));
        assert_eq!(op.choose_key(), Some(b'w'), "it did not move: 'r' is given up");
        op.see(moved(hidden, 0.01));
        assert_eq!(op.choose_key(), Some(b's'), "'w' did nothing either");
        // The arm's pixels to the left of the tip (the image's right is the world's +x here): move
        // the camera right, +x.
        let mut op = OperatorSource::new(ReferenceShape::Line, 2, true, &c).unwrap();
        op.see(View { arm_px: [600.0, 360.0], ..hidden });
        assert_eq!(op.choose_key(), Some(b'w'));
        // Below it (the image's down is the world's -y): move +y.
        let mut op = OperatorSource::new(ReferenceShape::Line, 2, true, &c).unwrap();
        op.see(View { arm_px: [640.0, 400.0], ..hidden });
        assert_eq!(op.choose_key(), Some(b'a'));
        // A tip at the right edge: yaw toward it; below the centre: pitch down.
        let mut op = OperatorSource::new(ReferenceShape::Line, 2, true, &c).unwrap();
        op.see(View { tip: PenTipView::OutOfView, tip_px: [1270.0, 360.0], ..seen(0) });
        assert_eq!(op.choose_key(), Some(b'j'));
        op.see(View { tip: PenTipView::Visible, tip_px: [640.0, 700.0], ..moved(seen(0), 0.01) });
        assert_eq!(op.choose_key(), Some(b'k'));
        // Every key failed: the episode is given up.
        op.failed_keys = u16::MAX;
        assert_eq!(op.choose_key(), None);
    }
}
