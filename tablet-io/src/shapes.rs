//! The four reference shapes, drawn as a person would on the tablet: a short hover at the start
//! point, one stroke at a human pace with the pressure and the tilt varying smoothly, a short
//! hover at the end point, then the pen leaves the tablet.
//!
//! Shapes are laid out in paper metres inside `shape_margin_m` of the paper's edges and reported
//! in the tablet's normalised coordinates (x in `[0, 1]` along the paper's long edge W, y along
//! the short edge H, the same one-to-one map as [`crate::transform::SpaceMap`]). Everything is a
//! closed-form function of time: no state, no randomness, the same sample for the same `t`.
//!
//! Timeline (s): `[0, LEAD_IN_S)` hover (in range, pressure 0); `[LEAD_IN_S, LEAD_IN_S + T)` the
//! stroke (touching), `T = L / v + ramp` with the speed rising and falling over `SPEED_RAMP_S`
//! (raised cosine) at both ends; then `LEAD_OUT_S` of hover; after [`ShapeSource::duration_s`]
//! the pen is out of range at the end point.

use core::f64::consts::{FRAC_PI_2, PI, TAU};

use avatar_core::config::Config;
use shm_types::TabletSample;

use crate::sample::{IN_RANGE, TOUCH};

/// Hover before the stroke, s.
pub const LEAD_IN_S: f64 = 0.5;
/// Hover after the stroke, s.
pub const LEAD_OUT_S: f64 = 0.5;
/// Time over which the drawing speed rises from 0 (and falls back to 0 at the end), s.
pub const SPEED_RAMP_S: f64 = 0.3;
/// Time over which the pressure envelope rises after touch-down (and falls before lift-off), s.
pub const PRESSURE_RAMP_S: f64 = 0.2;
/// Pressure in the middle of the stroke: `0.6 + 0.2 sin(2 pi t / 3 s)`, so 0.4..0.8.
const PRESSURE_MEAN: f64 = 0.6;
const PRESSURE_SWING: f64 = 0.2;
const PRESSURE_PERIOD_S: f64 = 3.0;
/// Lean of the pen from upright: `10 deg + 3 deg sin(2 pi t / 5 s)`. A person leans a pen more
/// (30-40 deg); a small lean keeps the arm's wrist near its upright pose while still exercising
/// the orientation path.
const LEAN_MEAN_RAD: f64 = 10.0 * PI / 180.0;
const LEAN_SWING_RAD: f64 = 3.0 * PI / 180.0;
const LEAN_PERIOD_S: f64 = 5.0;
/// Azimuth: `0.7 rad + 0.15 rad sin(2 pi t / 7 s)`: the back of the pen towards +x and +y of the
/// tablet (to the right and towards the person, as a right-hander holds it).
const AZIMUTH_MEAN_RAD: f64 = 0.7;
const AZIMUTH_SWING_RAD: f64 = 0.15;
const AZIMUTH_PERIOD_S: f64 = 7.0;

/// A reference shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReferenceShape {
    /// A straight line across the paper's long edge, through its middle.
    Line,
    /// A square centred on the paper, as large as the margins allow, counter-clockwise in paper x-y.
    Square,
    /// An equilateral triangle centred on the paper, base along paper x.
    Triangle,
    /// A circle centred on the paper, starting on its +x side, counter-clockwise in paper x-y.
    Circle,
    /// A five-pointed star ({5/2}: the five strokes of one unbroken line), centred, one point
    /// toward +y. (The seed's future work: complex shapes.)
    Star,
    /// An Archimedean spiral of two and a half turns from the centre outward.
    Spiral,
    /// A signature-like stroke: four loops of a prolate trochoid along the paper's long edge.
    Signature,
}

impl ReferenceShape {
    /// The name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Line => "line",
            Self::Square => "square",
            Self::Triangle => "triangle",
            Self::Circle => "circle",
            Self::Star => "star",
            Self::Spiral => "spiral",
            Self::Signature => "signature",
        }
    }

    /// The seed's four shapes.
    pub const SEED: [Self; 4] = [Self::Line, Self::Square, Self::Triangle, Self::Circle];
    /// The complex shapes the seed left as future work.
    pub const COMPLEX: [Self; 3] = [Self::Star, Self::Spiral, Self::Signature];
}

/// A shape name that is not one of `line`, `square`, `triangle`, `circle`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseShapeError {
    /// What was given.
    pub name: String,
}

impl core::fmt::Display for ParseShapeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "'{}' is not a shape (line, square, triangle, circle, star, spiral or signature)", self.name)
    }
}

impl std::error::Error for ParseShapeError {}

impl core::str::FromStr for ReferenceShape {
    type Err = ParseShapeError;
    fn from_str(s: &str) -> Result<Self, ParseShapeError> {
        match s {
            "line" => Ok(Self::Line),
            "square" => Ok(Self::Square),
            "triangle" => Ok(Self::Triangle),
            "circle" => Ok(Self::Circle),
            "star" => Ok(Self::Star),
            "spiral" => Ok(Self::Spiral),
            "signature" => Ok(Self::Signature),
            _ => Err(ParseShapeError { name: s.to_string() }),
        }
    }
}

/// Why a shape could not be laid out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShapeError {
    /// The margins leave no room on the paper.
    NoRoom {
        /// Paper size, m.
        paper_size_m: [f64; 2],
        /// Margin, m.
        margin_m: f64,
    },
    /// The drawing speed is not a positive number, m/s.
    BadSpeed {
        /// The speed given.
        speed_m_s: f64,
    },
}

impl core::fmt::Display for ShapeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::NoRoom { paper_size_m, margin_m } => write!(
                f,
                "a margin of {margin_m} m leaves no room on a {} x {} m paper",
                paper_size_m[0], paper_size_m[1]
            ),
            Self::BadSpeed { speed_m_s } => write!(f, "drawing speed {speed_m_s} m/s is not a positive number"),
        }
    }
}

impl std::error::Error for ShapeError {}

/// Points a curved path (spiral, signature) is sampled at.
const CURVE_POINTS: usize = 720;

/// The samples a person drawing a [`ReferenceShape`] would produce.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeSource {
    shape: ReferenceShape,
    paper_size_m: [f64; 2],
    speed_m_s: f64,
    /// The path as a polyline (the polygons' corners, the curves densely sampled; unused for the
    /// circle), paper m, and the arc length at each point, m.
    points: Vec<[f64; 2]>,
    arc_m: Vec<f64>,
    /// Arc lengths where one stroke ends and the next begins, the ends included, m.
    breaks_m: Vec<f64>,
    /// Circle centre, paper m, and radius, m.
    centre_m: [f64; 2],
    radius_m: f64,
    length_m: f64,
    ramp_s: f64,
    stroke_s: f64,
}

impl ShapeSource {
    /// Lays `shape` out on a paper of `paper_size_m` (`[W, H]`, m), `margin_m` from its edges,
    /// drawn at `speed_m_s` along the path.
    pub fn new(
        shape: ReferenceShape,
        paper_size_m: [f64; 2],
        margin_m: f64,
        speed_m_s: f64,
    ) -> Result<Self, ShapeError> {
        let [w, h] = paper_size_m;
        let (bw, bh) = (w - 2.0 * margin_m, h - 2.0 * margin_m);
        if !(bw > 0.0 && bh > 0.0 && margin_m >= 0.0) {
            return Err(ShapeError::NoRoom { paper_size_m, margin_m });
        }
        if !(speed_m_s.is_finite() && speed_m_s > 0.0) {
            return Err(ShapeError::BadSpeed { speed_m_s });
        }
        let (cx, cy) = (w / 2.0, h / 2.0);
        let r = bw.min(bh) / 2.0;
        let mut radius_m = 0.0;
        // The polyline, and the indices of its points where strokes meet.
        let (points, stroke_points): (Vec<[f64; 2]>, Vec<usize>) = match shape {
            ReferenceShape::Line => (vec![[margin_m, cy], [w - margin_m, cy]], vec![0, 1]),
            ReferenceShape::Square => {
                let p = [[-r, -r], [r, -r], [r, r], [-r, r], [-r, -r]].map(|p| [cx + p[0], cy + p[1]]);
                (p.to_vec(), (0..5).collect())
            }
            ReferenceShape::Triangle => {
                let height = bh.min(bw * 3f64.sqrt() / 2.0);
                let half_side = height / 3f64.sqrt();
                let (bottom, top) = (cy - height / 2.0, cy + height / 2.0);
                let p = [[cx - half_side, bottom], [cx + half_side, bottom], [cx, top], [cx - half_side, bottom]];
                (p.to_vec(), (0..4).collect())
            }
            ReferenceShape::Circle => {
                radius_m = r;
                (vec![], vec![])
            }
            ReferenceShape::Star => {
                let p = (0..=5)
                    .map(|k| {
                        let a = FRAC_PI_2 + k as f64 * 4.0 * PI / 5.0;
                        [cx + r * a.cos(), cy + r * a.sin()]
                    })
                    .collect();
                (p, (0..=5).collect())
            }
            ReferenceShape::Spiral => {
                // r(theta) = R theta / theta_end over 2.5 turns; a stroke a half turn.
                let theta_end = 5.0 * PI;
                let p = (0..=CURVE_POINTS)
                    .map(|i| {
                        let th = theta_end * i as f64 / CURVE_POINTS as f64;
                        let rr = r * th / theta_end;
                        [cx + rr * th.cos(), cy + rr * th.sin()]
                    })
                    .collect();
                (p, (0..=5).map(|k| k * CURVE_POINTS / 5).collect())
            }
            ReferenceShape::Signature => {
                // A prolate trochoid x = c t - d sin t, y = -1.4 d cos t (d > c: loops) over four
                // turns, across 80 % of the room's width; a stroke a loop.
                let (turns, length) = (4.0, 0.8 * bw);
                let t_end = TAU * turns;
                let c = length / t_end;
                let d = 1.6 * c;
                let p = (0..=CURVE_POINTS)
                    .map(|i| {
                        let t = t_end * i as f64 / CURVE_POINTS as f64;
                        [cx - length / 2.0 + c * t - d * t.sin(), cy - 1.4 * d * t.cos()]
                    })
                    .collect();
                (p, (0..=4).map(|k| k * CURVE_POINTS / 4).collect())
            }
        };
        let mut arc_m: Vec<f64> = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            arc_m.push(if i == 0 { 0.0 } else { arc_m[i - 1] + dist(points[i - 1], *p) });
        }
        let length_m = if shape == ReferenceShape::Circle { TAU * radius_m } else { arc_m[arc_m.len() - 1] };
        let breaks_m = if shape == ReferenceShape::Circle {
            (0..=4).map(|i| length_m * i as f64 / 4.0).collect()
        } else {
            stroke_points.iter().map(|&i| arc_m[i]).collect()
        };
        let ramp_s = SPEED_RAMP_S.min(length_m / speed_m_s);
        let stroke_s = length_m / speed_m_s + ramp_s;
        Ok(Self {
            shape,
            paper_size_m,
            speed_m_s,
            points,
            arc_m,
            breaks_m,
            centre_m: [cx, cy],
            radius_m,
            length_m,
            ramp_s,
            stroke_s,
        })
    }

    /// From `scene.paper.size_m`, `tablet.shape_margin_m` and `tablet.shape_speed_m_s`.
    pub fn from_config(shape: ReferenceShape, cfg: &Config) -> Result<Self, ShapeError> {
        Self::new(shape, cfg.scene.paper.size_m, cfg.tablet.shape_margin_m, cfg.tablet.shape_speed_m_s)
    }

    /// The shape.
    pub fn shape(&self) -> ReferenceShape {
        self.shape
    }

    /// Hover, stroke and hover, s; after it the pen is out of range.
    pub fn duration_s(&self) -> f64 {
        LEAD_IN_S + self.stroke_s + LEAD_OUT_S
    }

    /// When the tip touches down and lifts off, s.
    pub fn stroke_interval_s(&self) -> (f64, f64) {
        (LEAD_IN_S, LEAD_IN_S + self.stroke_s)
    }

    /// Length of the ideal path, m.
    pub fn path_length_m(&self) -> f64 {
        self.length_m
    }

    /// The ideal path's point at arc length `s_m` (clamped into `[0, length]`), paper frame, m.
    pub fn path_point_m(&self, s_m: f64) -> [f64; 2] {
        let s_m = s_m.clamp(0.0, self.length_m);
        if self.shape == ReferenceShape::Circle {
            let phi = s_m / self.radius_m;
            return [self.centre_m[0] + self.radius_m * phi.cos(), self.centre_m[1] + self.radius_m * phi.sin()];
        }
        // The segment [i - 1, i] that holds s_m.
        let i = self.arc_m.partition_point(|a| *a < s_m).clamp(1, self.points.len() - 1);
        let (a, b) = (self.points[i - 1], self.points[i]);
        let l = self.arc_m[i] - self.arc_m[i - 1];
        let u = if l > 0.0 { ((s_m - self.arc_m[i - 1]) / l).clamp(0.0, 1.0) } else { 0.0 };
        [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]
    }

    /// Arc lengths where one stroke of a person drawing the shape ends and the next begins, the
    /// start and the end included, m: the polygons' corners, the circle's quarters, the spiral's
    /// half turns, the signature's loops.
    pub fn stroke_breaks_m(&self) -> Vec<f64> {
        self.breaks_m.clone()
    }

    /// The middle of the paper, where the shapes are centred, paper m.
    pub fn centre_m(&self) -> [f64; 2] {
        self.centre_m
    }

    /// `n >= 2` points evenly spaced along the ideal path, first and last included, paper m
    /// (for a tracking-error metric).
    pub fn polyline_m(&self, n: usize) -> Vec<[f64; 2]> {
        let n = n.max(2);
        (0..n).map(|i| self.path_point_m(self.length_m * i as f64 / (n - 1) as f64)).collect()
    }

    /// Arc length drawn by time `t_s` (0 before the stroke, the whole length after it), m.
    pub fn arc_length_at(&self, t_s: f64) -> f64 {
        let tau = (t_s - LEAD_IN_S).clamp(0.0, self.stroke_s);
        let (v, tr, l) = (self.speed_m_s, self.ramp_s, self.length_m);
        // Raised-cosine speed ramp: v(tau) = v (1 - cos(pi tau / tr)) / 2 over [0, tr].
        let ramp = |u: f64| if tr > 0.0 { v / 2.0 * (u - tr / PI * (PI * u / tr).sin()) } else { 0.0 };
        if tau < tr {
            ramp(tau)
        } else if tau <= self.stroke_s - tr {
            v * tr / 2.0 + v * (tau - tr)
        } else {
            l - ramp(self.stroke_s - tau)
        }
    }

    /// The tablet sample at time `t_s` since the source started (`time_ns` = `t_s` in ns, or 0
    /// for negative times).
    pub fn sample_at(&self, t_s: f64) -> TabletSample {
        let p = self.path_point_m(self.arc_length_at(t_s));
        let (t0, t1) = self.stroke_interval_s();
        let touching = (t0..t1).contains(&t_s);
        let in_range = (0.0..self.duration_s()).contains(&t_s) || t_s < 0.0;
        pen_sample(t_s, touching.then_some((t_s - t0, self.stroke_s)), in_range, p, self.paper_size_m)
    }
}

/// A person's pen at `p_m` (paper m) at source time `t_s`: in range or not; touching within a
/// stroke at `tau_s` of its `stroke_s` (`Some((tau_s, stroke_s))`), the pressure rising after
/// touch-down and falling before lift-off around `0.6 + 0.2 sin(2 pi tau / 3 s)`; a lean and an
/// azimuth that vary slowly with `t_s`. (The reference shapes and the simulated operator alike.)
pub fn pen_sample(
    t_s: f64,
    stroke: Option<(f64, f64)>,
    in_range: bool,
    p_m: [f64; 2],
    paper_size_m: [f64; 2],
) -> TabletSample {
    let pressure = match stroke {
        Some((tau, stroke_s)) => {
            let envelope = smoothstep(tau / PRESSURE_RAMP_S).min(smoothstep((stroke_s - tau) / PRESSURE_RAMP_S));
            envelope * (PRESSURE_MEAN + PRESSURE_SWING * (TAU * tau / PRESSURE_PERIOD_S).sin())
        }
        None => 0.0,
    };
    let lean = LEAN_MEAN_RAD + LEAN_SWING_RAD * (TAU * t_s / LEAN_PERIOD_S).sin();
    let azimuth = AZIMUTH_MEAN_RAD + AZIMUTH_SWING_RAD * (TAU * t_s / AZIMUTH_PERIOD_S).sin();
    TabletSample {
        time_ns: if t_s > 0.0 { (t_s * 1e9).round() as u64 } else { 0 },
        x: (p_m[0] / paper_size_m[0]).clamp(0.0, 1.0),
        y: (p_m[1] / paper_size_m[1]).clamp(0.0, 1.0),
        pressure,
        altitude_rad: FRAC_PI_2 - lean,
        azimuth_rad: azimuth,
        buttons: if stroke.is_some() {
            TOUCH | IN_RANGE
        } else if in_range {
            IN_RANGE
        } else {
            0
        },
        _pad: 0,
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

/// `3u^2 - 2u^3` on `[0, 1]`, 0 below, 1 above.
fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::validate;

    const PAPER: [f64; 2] = [0.42, 0.297];
    const MARGIN: f64 = 0.04;
    const SPEED: f64 = 0.03;

    fn all() -> [ShapeSource; 4] {
        ReferenceShape::SEED.map(|s| ShapeSource::new(s, PAPER, MARGIN, SPEED).unwrap())
    }

    fn complex() -> [ShapeSource; 3] {
        ReferenceShape::COMPLEX.map(|s| ShapeSource::new(s, PAPER, MARGIN, SPEED).unwrap())
    }

    #[test]
    fn the_complex_shapes_are_inside_the_margins_closed_where_they_should_be_and_in_strokes() {
        let [star, spiral, signature] = complex();
        for s in complex() {
            assert_eq!(s.shape().as_str().parse::<ReferenceShape>().unwrap(), s.shape());
            for p in s.polyline_m(5000) {
                assert!((MARGIN - 1e-12..=PAPER[0] - MARGIN + 1e-12).contains(&p[0]), "{:?} {p:?}", s.shape());
                assert!((MARGIN - 1e-12..=PAPER[1] - MARGIN + 1e-12).contains(&p[1]), "{:?} {p:?}", s.shape());
            }
            let b = s.stroke_breaks_m();
            assert_eq!((b[0], *b.last().unwrap()), (0.0, s.path_length_m()), "{:?}", s.shape());
            assert!(b.windows(2).all(|w| w[1] > w[0]));
        }
        // The star closes at its first point after five equal strokes; each is a chord of 144 deg.
        let r = (PAPER[1] - 2.0 * MARGIN) / 2.0;
        assert!(dist(star.path_point_m(0.0), star.path_point_m(star.path_length_m())) < 1e-12);
        assert!((star.path_length_m() - 5.0 * 2.0 * r * (72f64.to_radians()).sin()).abs() < 1e-12);
        // The spiral starts at the centre and ends on the circle of the room's radius.
        let c = spiral.centre_m();
        assert!(dist(spiral.path_point_m(0.0), c) < 1e-12);
        assert!((dist(spiral.path_point_m(spiral.path_length_m()), c) - r).abs() < 1e-9);
        assert_eq!(spiral.stroke_breaks_m().len(), 6);
        // The signature loops: it goes back along x four times.
        let pts = signature.polyline_m(4000);
        let reversals = pts.windows(3).filter(|w| (w[1][0] - w[0][0]) * (w[2][0] - w[1][0]) < 0.0).count();
        assert_eq!(reversals, 8, "two x-reversals a loop");
    }

    #[test]
    fn names_parse_and_unknown_ones_are_named() {
        for s in all() {
            assert_eq!(s.shape().as_str().parse::<ReferenceShape>().unwrap(), s.shape());
        }
        assert!("hexagon".parse::<ReferenceShape>().unwrap_err().to_string().contains("'hexagon'"));
    }

    #[test]
    fn path_lengths_match_the_geometry() {
        let [line, square, triangle, circle] = all();
        let box_h = PAPER[1] - 2.0 * MARGIN;
        assert!((line.path_length_m() - (PAPER[0] - 2.0 * MARGIN)).abs() < 1e-12);
        assert!((square.path_length_m() - 4.0 * box_h).abs() < 1e-12);
        assert!((triangle.path_length_m() - 3.0 * 2.0 * box_h / 3f64.sqrt()).abs() < 1e-12);
        assert!((circle.path_length_m() - PI * box_h).abs() < 1e-12);
        // And against the polyline: a fine sampling is no longer, and shorter only by the corners
        // it cuts (less than one spacing per corner).
        for s in all() {
            let n = 20_001;
            let pts = s.polyline_m(n);
            let l: f64 = pts.windows(2).map(|p| dist(p[0], p[1])).sum();
            let spacing = s.path_length_m() / (n - 1) as f64;
            assert!(l <= s.path_length_m() + 1e-12, "{:?}", s.shape());
            assert!(s.path_length_m() - l < 4.0 * spacing, "{:?}: {l} vs {}", s.shape(), s.path_length_m());
        }
        // The triangle is equilateral and closes: its corners at 0, 1/3, 2/3 and all of its length.
        let side = triangle.path_length_m() / 3.0;
        let c: Vec<[f64; 2]> = (0..4).map(|k| triangle.path_point_m(k as f64 * side)).collect();
        for k in 0..3 {
            assert!((dist(c[k], c[k + 1]) - side).abs() < 1e-12);
        }
        assert!(dist(c[0], c[3]) < 1e-12);
        assert!((c[2][1] - c[0][1] - box_h).abs() < 1e-12, "as tall as the margins allow");
    }

    #[test]
    fn every_sample_is_valid_and_inside_the_margins() {
        for s in all() {
            let n = (s.duration_s() * 200.0) as usize + 400;
            for i in 0..n {
                let t = i as f64 / 200.0 - 0.5;
                let x = s.sample_at(t);
                assert_eq!(validate(&x).unwrap(), x, "{:?} at {t}", s.shape());
                let (px, py) = (x.x * PAPER[0], x.y * PAPER[1]);
                assert!((MARGIN - 1e-12..=PAPER[0] - MARGIN + 1e-12).contains(&px), "{:?} x {px} at {t}", s.shape());
                assert!((MARGIN - 1e-12..=PAPER[1] - MARGIN + 1e-12).contains(&py), "{:?} y {py} at {t}", s.shape());
            }
        }
    }

    #[test]
    fn the_stroke_runs_at_the_configured_speed_and_covers_the_path() {
        for s in all() {
            let (t0, t1) = s.stroke_interval_s();
            assert_eq!(s.arc_length_at(t0), 0.0);
            assert!((s.arc_length_at(t1) - s.path_length_m()).abs() < 1e-12);
            // Mid-stroke, by finite differences of the arc length.
            let tm = (t0 + t1) / 2.0;
            let v = (s.arc_length_at(tm + 1e-3) - s.arc_length_at(tm - 1e-3)) / 2e-3;
            assert!((v - SPEED).abs() < 1e-9, "{:?}: {v} m/s", s.shape());
            // The speed never exceeds the configured one and starts from rest.
            let mut prev = 0.0;
            let mut vmax = 0.0f64;
            for i in 1..=((t1 - t0) * 1000.0) as usize {
                let a = s.arc_length_at(t0 + i as f64 * 1e-3);
                vmax = vmax.max((a - prev) / 1e-3);
                assert!(a >= prev);
                prev = a;
            }
            assert!(vmax <= SPEED * (1.0 + 1e-9), "{:?}: {vmax}", s.shape());
            assert!((s.arc_length_at(t0 + 1e-3) / 1e-3) < 0.01 * SPEED);
        }
    }

    #[test]
    fn buttons_follow_the_timeline_and_pressure_is_human() {
        let line = ShapeSource::new(ReferenceShape::Line, PAPER, MARGIN, SPEED).unwrap();
        let (t0, t1) = line.stroke_interval_s();
        assert_eq!(line.sample_at(0.1).buttons, IN_RANGE);
        assert_eq!(line.sample_at(0.1).pressure, 0.0);
        assert_eq!(line.sample_at(t0 + 0.01).buttons, TOUCH | IN_RANGE);
        assert_eq!(line.sample_at(t1 + 0.1).buttons, IN_RANGE);
        assert_eq!(line.sample_at(line.duration_s() + 0.1).buttons, 0);
        // Pressure within 0.4..0.8 away from the ends, ramping from 0 at touch-down, smooth.
        let mut prev = line.sample_at(t0).pressure;
        assert_eq!(prev, 0.0);
        for i in 1..((t1 - t0) * 1000.0) as usize {
            let t = t0 + i as f64 * 1e-3;
            let p = line.sample_at(t).pressure;
            assert!((p - prev).abs() < 0.01, "pressure jumps at {t}");
            if t > t0 + PRESSURE_RAMP_S && t < t1 - PRESSURE_RAMP_S {
                assert!((0.4 - 1e-12..=0.8 + 1e-12).contains(&p), "{p} at {t}");
            }
            prev = p;
        }
        // Tilt: a lean of 7..13 degrees.
        for i in 0..200 {
            let lean = FRAC_PI_2 - line.sample_at(i as f64 * 0.1).altitude_rad;
            assert!((7.0..=13.0).contains(&lean.to_degrees()), "{}", lean.to_degrees());
        }
    }

    #[test]
    fn the_line_starts_and_ends_at_the_margins() {
        let line = ShapeSource::new(ReferenceShape::Line, PAPER, MARGIN, SPEED).unwrap();
        let a = line.sample_at(0.0);
        let b = line.sample_at(line.duration_s() + 1.0);
        assert!((a.x * PAPER[0] - MARGIN).abs() < 1e-12 && (a.y - 0.5).abs() < 1e-12);
        assert!((b.x * PAPER[0] - (PAPER[0] - MARGIN)).abs() < 1e-12 && (b.y - 0.5).abs() < 1e-12);
        // The same time gives the same sample (a pure function of t).
        assert_eq!(line.sample_at(3.21), line.sample_at(3.21));
    }

    #[test]
    fn a_margin_without_room_or_a_bad_speed_is_refused() {
        assert!(matches!(ShapeSource::new(ReferenceShape::Circle, PAPER, 0.2, SPEED), Err(ShapeError::NoRoom { .. })));
        assert!(matches!(
            ShapeSource::new(ReferenceShape::Circle, PAPER, MARGIN, 0.0),
            Err(ShapeError::BadSpeed { .. })
        ));
    }
}
