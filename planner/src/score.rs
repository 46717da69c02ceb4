//! The viewpoint score: a grid of canvas points on the paper, memory weights, and the weighted
//! count of points a camera pose sees (DESIGN.md, "One stroke sample", step 3).
//!
//! A point counts when it lies in the camera's field of view (optical frame `cam`, z forward,
//! x right, y down; REFERENCE.md section 9: about 69 x 42 degrees) and the segment camera->point
//! misses every link mesh of the drawing arm ([`ArmOcclusion`]). A drawn point unseen for `t_l`
//! seconds weighs `2 - exp(-c_m t_l)`; an undrawn point weighs `w_undrawn`.
//!
//! Under [`Objective::Readable`] each point's term is further weighted by how readable the pose
//! shows it ([`ViewModel::readability`]: its projected area up to a saturation, nothing below a
//! grazing floor, less near the frame's edge); under [`Objective::Seed`] it is not (the seed's
//! Alg. 3). [`Scorer::assess`] reports both, and the resolution the pose gives the drawn points.

use crate::occlusion::{ArmOcclusion, OriginScratch, Robust};
use crate::view::{Objective, ViewModel};
use nalgebra::{Isometry3, Point3, Vector3};

/// The camera's field of view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fov {
    /// Full horizontal angle (about the camera's y), rad. Default 69 deg (D435 colour).
    pub horizontal_rad: f64,
    /// Full vertical angle (about the camera's x), rad. Default 42 deg.
    pub vertical_rad: f64,
    /// Nearest depth counted (along the optical axis z), m. Default 0.05.
    pub near_m: f64,
}

impl Default for Fov {
    fn default() -> Self {
        Fov { horizontal_rad: 69f64.to_radians(), vertical_rad: 42f64.to_radians(), near_m: 0.05 }
    }
}

impl Fov {
    /// `true` if `p_cam` (a point in the camera optical frame, m) is inside the view frustum.
    #[inline]
    pub fn contains(&self, p_cam: &Vector3<f64>) -> bool {
        let (th, tv) = ((0.5 * self.horizontal_rad).tan(), (0.5 * self.vertical_rad).tan());
        contains_tan(p_cam, th, tv, self.near_m)
    }
}

#[inline]
fn contains_tan(p_cam: &Vector3<f64>, tan_h: f64, tan_v: f64, near: f64) -> bool {
    p_cam.z > near && p_cam.x.abs() <= tan_h * p_cam.z && p_cam.y.abs() <= tan_v * p_cam.z
}

/// The memory weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// Memory rate `c_m`, 1/s. Default 0.18 (seed paper).
    pub c_m_per_s: f64,
    /// Weight of an undrawn point (dimensionless). Default 0.1.
    pub undrawn: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights { c_m_per_s: 0.18, undrawn: 0.1 }
    }
}

impl Weights {
    /// Weight of a point: `2 - exp(-c_m t_l)` if drawn (`t_l` = seconds since it was last seen,
    /// clamped at 0), else `undrawn`.
    #[inline]
    pub fn of(&self, drawn: bool, unseen_s: f64) -> f64 {
        if drawn { 2.0 - (-self.c_m_per_s * unseen_s.max(0.0)).exp() } else { self.undrawn }
    }
}

/// The canvas grid: `nx x ny` points at the cell centres of the paper, paper frame x along the
/// long edge (width `size_m[0]`), y along the short edge, z out of the paper.
#[derive(Debug, Clone)]
pub struct CanvasGrid {
    nx: usize,
    ny: usize,
    size_m: [f64; 2],
    t_w_paper: Isometry3<f64>,
    /// Point `i = iy * nx + ix` in the world, m.
    points_w: Vec<Vector3<f64>>,
    /// Whether ink was laid at the point.
    drawn: Vec<bool>,
    /// Time the point was last seen (or drawn, if not seen since), s on the planner's clock.
    last_seen_s: Vec<f64>,
}

impl CanvasGrid {
    /// A grid of `nx x ny` points (both >= 1) on a sheet of `size_m` (m) at `t_w_paper`. No point
    /// is drawn; every last-seen time is 0. Allocates; call once.
    pub fn new(t_w_paper: Isometry3<f64>, size_m: [f64; 2], nx: usize, ny: usize) -> Self {
        assert!(nx >= 1 && ny >= 1, "grid needs at least one point per axis");
        let n = nx * ny;
        let mut g = CanvasGrid {
            nx,
            ny,
            size_m,
            t_w_paper,
            points_w: vec![Vector3::zeros(); n],
            drawn: vec![false; n],
            last_seen_s: vec![0.0; n],
        };
        g.set_paper_pose(t_w_paper);
        g
    }

    /// Moves the grid with the (calibrated) paper pose `t_w_paper`; keeps drawn flags and times.
    /// Allocation-free.
    pub fn set_paper_pose(&mut self, t_w_paper: Isometry3<f64>) {
        self.t_w_paper = t_w_paper;
        for iy in 0..self.ny {
            for ix in 0..self.nx {
                let p = self.point_paper(ix, iy);
                self.points_w[iy * self.nx + ix] = (t_w_paper * Point3::new(p[0], p[1], 0.0)).coords;
            }
        }
    }

    /// Grid spacing along paper x and y, m.
    pub fn spacing_m(&self) -> [f64; 2] {
        [self.size_m[0] / self.nx as f64, self.size_m[1] / self.ny as f64]
    }

    /// Paper-frame (x, y) of grid point (ix, iy), m.
    pub fn point_paper(&self, ix: usize, iy: usize) -> [f64; 2] {
        let s = self.spacing_m();
        [(ix as f64 + 0.5) * s[0], (iy as f64 + 0.5) * s[1]]
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points_w.len()
    }

    /// Number of points drawn on.
    pub fn drawn_count(&self) -> usize {
        self.drawn.iter().filter(|d| **d).count()
    }

    /// `true` if there are no points (never: the constructor requires one).
    pub fn is_empty(&self) -> bool {
        self.points_w.is_empty()
    }

    /// The points in the world, m, row-major (`iy * nx + ix`).
    pub fn points_w(&self) -> &[Vector3<f64>] {
        &self.points_w
    }

    /// Drawn flags.
    pub fn drawn(&self) -> &[bool] {
        &self.drawn
    }

    /// Last-seen times, s.
    pub fn last_seen_s(&self) -> &[f64] {
        &self.last_seen_s
    }

    /// `T_w_paper`.
    pub fn t_w_paper(&self) -> &Isometry3<f64> {
        &self.t_w_paper
    }

    /// Marks ink at paper position `p_paper` (x, y, m) at time `now_s`: the nearest grid point
    /// (if the position is on the sheet) and every point within `pen_width_m / 2`. A point newly
    /// drawn starts its unseen time at `now_s`. Returns how many points became drawn.
    pub fn mark_drawn(&mut self, p_paper: [f64; 2], pen_width_m: f64, now_s: f64) -> usize {
        let s = self.spacing_m();
        let mut newly = 0;
        let mut mark = |g: &mut CanvasGrid, i: usize| {
            if !g.drawn[i] {
                g.drawn[i] = true;
                g.last_seen_s[i] = now_s;
                newly += 1;
            }
        };
        let (fx, fy) = (p_paper[0] / s[0], p_paper[1] / s[1]);
        if fx >= 0.0 && fy >= 0.0 && fx < self.nx as f64 && fy < self.ny as f64 {
            mark(self, fy as usize * self.nx + fx as usize);
        }
        let r = 0.5 * pen_width_m;
        if r > 0.0 {
            let ix0 = ((p_paper[0] - r) / s[0] - 0.5).ceil().max(0.0) as usize;
            let iy0 = ((p_paper[1] - r) / s[1] - 0.5).ceil().max(0.0) as usize;
            let ix1 = (((p_paper[0] + r) / s[0] - 0.5).floor()).min(self.nx as f64 - 1.0);
            let iy1 = (((p_paper[1] + r) / s[1] - 0.5).floor()).min(self.ny as f64 - 1.0);
            if ix1 >= 0.0 && iy1 >= 0.0 {
                for iy in iy0..=iy1 as usize {
                    for ix in ix0..=ix1 as usize {
                        let p = self.point_paper(ix, iy);
                        if (p[0] - p_paper[0]).powi(2) + (p[1] - p_paper[1]).powi(2) <= r * r {
                            mark(self, iy * self.nx + ix);
                        }
                    }
                }
            }
        }
        newly
    }

    /// Marks ink at a world position (a pen contact), projected onto the paper plane. Returns the
    /// number of points newly drawn.
    pub fn mark_drawn_w(&mut self, p_w: &Vector3<f64>, pen_width_m: f64, now_s: f64) -> usize {
        let p_paper = self.t_w_paper.inverse_transform_point(&Point3::from(*p_w));
        self.mark_drawn([p_paper.x, p_paper.y], pen_width_m, now_s)
    }

    /// Sets the flags and times directly (tests, replays). Panics if `i` is out of range.
    pub fn set_point(&mut self, i: usize, drawn: bool, last_seen_s: f64) {
        self.drawn[i] = drawn;
        self.last_seen_s[i] = last_seen_s;
    }
}

/// A viewpoint's score and quality under the scorer's objective.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// Sum of the (objective-weighted) weights of the points seen (dimensionless).
    pub score: f64,
    /// `score / sum of all weights`, in [0, 1].
    pub quality: f64,
}

/// What a pose shows, for reports ([`Scorer::assess`]): both objectives' qualities and what the
/// planner predicts of the drawing's resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Assessment {
    /// Under the scorer's objective.
    pub score: Score,
    /// The seed's viewpoint quality (every unhidden point in view counts fully), in [0, 1].
    pub seed_quality: f64,
    /// The readable objective's quality, in [0, 1].
    pub readable_quality: f64,
    /// Drawn points in view and unhidden.
    pub drawn_seen: usize,
    /// Drawn points.
    pub drawn: usize,
    /// Mean projected resolution over the drawn points seen, px/mm (0 when none is seen).
    pub drawn_px_per_mm: f64,
    /// Drawn points seen at [`ViewModel::legible_px_per_mm`] or better.
    pub drawn_legible: usize,
}

impl Assessment {
    /// The quality under `objective`, in [0, 1].
    pub fn quality(&self, objective: Objective) -> f64 {
        match objective {
            Objective::Seed => self.seed_quality,
            Objective::Readable => self.readable_quality,
        }
    }
}

/// Scoring workspace: per-point weights for the current time and the ray-origin scratch. Sized
/// once for a grid and an arm; nothing allocates afterwards.
pub struct Scorer {
    weights: Weights,
    fov: Fov,
    view: ViewModel,
    objective: Objective,
    /// The pen tip in the world (the readable objective's tip term), m.
    pen_w: Vector3<f64>,
    /// The paper's normal in the world (out of the paper), from the grid's pose.
    n_w: Vector3<f64>,
    /// Per point, the objective's factor of the pose being scored (for the points in view).
    factor: Vec<f64>,
    tan_h: f64,
    tan_v: f64,
    w: Vec<f64>,
    total: f64,
    /// Indices of the points in the field of view of the pose being scored.
    in_view: Vec<u32>,
    origin: OriginScratch,
    /// Per point, for the origins of one planning step ([`Scorer::prepare_region`]).
    region: Vec<Robust>,
    region_on: bool,
}

/// The result of a bounded evaluation ([`Scorer::score_bounded`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bounded {
    /// The exact score.
    Exact(f64),
    /// Evaluation stopped: the score is at most this, which is <= the bound given.
    AtMost(f64),
}

impl Scorer {
    /// A scorer for `grid` and `occlusion`. Allocates; call once.
    pub fn new(weights: Weights, fov: Fov, grid: &CanvasGrid, occlusion: &ArmOcclusion) -> Self {
        Scorer {
            weights,
            fov,
            view: ViewModel::from_fov([1280, 720], [fov.horizontal_rad.to_degrees(), fov.vertical_rad.to_degrees()]),
            objective: Objective::Seed,
            pen_w: Vector3::zeros(),
            n_w: grid.t_w_paper.rotation * Vector3::z(),
            factor: vec![1.0; grid.len()],
            tan_h: (0.5 * fov.horizontal_rad).tan(),
            tan_v: (0.5 * fov.vertical_rad).tan(),
            w: vec![0.0; grid.len()],
            total: 0.0,
            in_view: Vec::with_capacity(grid.len()),
            origin: occlusion.origin_scratch(),
            region: vec![Robust::Undecided; grid.len()],
            region_on: false,
        }
    }

    /// Classifies every grid point once for all camera positions within `delta_m` of `c_w` (the
    /// candidates of one step; [`ArmOcclusion::classify_from`]): until
    /// [`Scorer::clear_region`], scoring casts rays only for the points left undecided, and the
    /// field-of-view bound leaves out the points blocked for all. The same scores, exactly, as
    /// casting every ray; only for camera positions within `delta_m` of `c_w`. Allocation-free.
    /// Returns (clear, blocked, undecided) counts.
    pub fn prepare_region(
        &mut self,
        occlusion: &ArmOcclusion,
        grid: &CanvasGrid,
        c_w: &Vector3<f64>,
        delta_m: f64,
    ) -> (usize, usize, usize) {
        occlusion.prepare_origin(c_w, &mut self.origin);
        let mut n = (0, 0, 0);
        for (i, p) in grid.points_w.iter().enumerate() {
            let r = occlusion.classify_from(&mut self.origin, p, delta_m);
            match r {
                Robust::Clear => n.0 += 1,
                Robust::Blocked => n.1 += 1,
                Robust::Undecided => n.2 += 1,
            }
            self.region[i] = r;
        }
        self.region_on = true;
        n
    }

    /// The same scorer with the view model `view` and the objective `objective` (default: the
    /// seed's, with a 1280 x 720 camera of the field of view).
    pub fn with_view(mut self, view: ViewModel, objective: Objective) -> Self {
        self.view = view;
        self.objective = objective;
        self
    }

    /// The view model.
    pub fn view(&self) -> &ViewModel {
        &self.view
    }

    /// The objective.
    pub fn objective(&self) -> Objective {
        self.objective
    }

    /// The objective's factor of a point at `p_cam` (optical frame, in view) on the sheet whose
    /// normal in the optical frame is `n_cam`: 1 under the seed's, its readability otherwise.
    #[inline]
    fn factor_of(&self, p_cam: &Vector3<f64>, n_cam: &Vector3<f64>) -> f64 {
        match self.objective {
            Objective::Seed => 1.0,
            Objective::Readable => self.view.readability_cam(p_cam, n_cam, self.tan_h, self.tan_v),
        }
    }

    /// The pen tip in the world, m, for the readable objective's tip term (set each step).
    pub fn set_pen_tip(&mut self, p_w: &Vector3<f64>) {
        self.pen_w = *p_w;
    }

    /// The readable objective's pen-tip term of a pose whose optical frame holds the tip at
    /// `tip_cam`, before occlusion (0 out of view): `pen_tip_share` of the canvas's weight, less
    /// near the frame's edge.
    #[inline]
    fn readable_tip(&self, tip_cam: &Vector3<f64>) -> f64 {
        if !contains_tan(tip_cam, self.tan_h, self.tan_v, self.fov.near_m) {
            return 0.0;
        }
        self.view.pen_tip_share * self.total * self.view.edge_factor(tip_cam, self.tan_h, self.tan_v)
    }

    /// The objective's pen-tip term: [`Scorer::readable_tip`], 0 under the seed's.
    #[inline]
    fn tip_term(&self, tip_cam: &Vector3<f64>) -> f64 {
        if self.objective == Objective::Seed { 0.0 } else { self.readable_tip(tip_cam) }
    }

    /// The most a pose can score under the readable objective: the points' weights and the pen
    /// tip's term.
    fn readable_total(&self) -> f64 {
        self.total * (1.0 + self.view.pen_tip_share)
    }

    /// Ends [`Scorer::prepare_region`]: every point is cast again.
    pub fn clear_region(&mut self) {
        self.region_on = false;
    }

    /// The field of view.
    pub fn fov(&self) -> &Fov {
        &self.fov
    }

    /// Computes every point's weight at time `now_s` (s). Call once per planning step before
    /// scoring. Allocation-free. Returns the sum of all weights.
    pub fn prepare(&mut self, grid: &CanvasGrid, now_s: f64) -> f64 {
        self.n_w = grid.t_w_paper.rotation * Vector3::z();
        let mut total = 0.0;
        for i in 0..grid.len() {
            let w = self.weights.of(grid.drawn[i], now_s - grid.last_seen_s[i]);
            self.w[i] = w;
            total += w;
        }
        self.total = total;
        total
    }

    /// Sum of all weights from the last [`Scorer::prepare`].
    pub fn total_weight(&self) -> f64 {
        self.total
    }

    /// The most a pose can score under the objective with the weights of the last
    /// [`Scorer::prepare`] (the points' weights and, readable, the pen tip's term).
    pub fn objective_total_weight(&self) -> f64 {
        match self.objective {
            Objective::Seed => self.total,
            Objective::Readable => self.readable_total(),
        }
    }

    /// Sum of the weights of the points inside the field of view of `t_w_cam`, ignoring
    /// occlusion: an upper bound of [`Scorer::score`]. Allocation-free.
    pub fn fov_bound(&self, t_w_cam: &Isometry3<f64>, grid: &CanvasGrid) -> f64 {
        let r_cam_w = t_w_cam.rotation.to_rotation_matrix().into_inner().transpose();
        let c = t_w_cam.translation.vector;
        let n_cam = r_cam_w * self.n_w;
        let mut s = self.tip_term(&(r_cam_w * (self.pen_w - c)));
        for (i, p) in grid.points_w.iter().enumerate() {
            let p_cam = r_cam_w * (p - c);
            if contains_tan(&p_cam, self.tan_h, self.tan_v, self.fov.near_m)
                && !(self.region_on && self.region[i] == Robust::Blocked)
            {
                s += self.w[i] * self.factor_of(&p_cam, &n_cam);
            }
        }
        s
    }

    /// The score of camera pose `t_w_cam` (`T_w_cam`, optical frame z forward) with the weights
    /// of the last [`Scorer::prepare`], against `occlusion` as last updated. Allocation-free.
    pub fn score(&mut self, t_w_cam: &Isometry3<f64>, occlusion: &ArmOcclusion, grid: &CanvasGrid) -> Score {
        let s = match self.score_bounded(t_w_cam, occlusion, grid, f64::NEG_INFINITY) {
            Bounded::Exact(s) | Bounded::AtMost(s) => s,
        };
        let total = self.objective_total_weight();
        Score { score: s, quality: if total > 0.0 { s / total } else { 0.0 } }
    }

    /// As [`Scorer::score`], but stops as soon as the score can no longer exceed `bound`
    /// (branch and bound over candidates). Allocation-free.
    pub fn score_bounded(
        &mut self,
        t_w_cam: &Isometry3<f64>,
        occlusion: &ArmOcclusion,
        grid: &CanvasGrid,
        bound: f64,
    ) -> Bounded {
        let r_cam_w = t_w_cam.rotation.to_rotation_matrix().into_inner().transpose();
        let c = t_w_cam.translation.vector;
        let n_cam = r_cam_w * self.n_w;
        self.in_view.clear();
        let tip = self.tip_term(&(r_cam_w * (self.pen_w - c)));
        let mut upper = tip;
        for (i, p) in grid.points_w.iter().enumerate() {
            let p_cam = r_cam_w * (p - c);
            if contains_tan(&p_cam, self.tan_h, self.tan_v, self.fov.near_m) {
                match (self.region_on, self.region[i]) {
                    (true, Robust::Blocked) => continue,
                    (true, Robust::Clear) => {}
                    _ => self.in_view.push(i as u32),
                }
                let f = self.factor_of(&p_cam, &n_cam);
                self.factor[i] = f;
                upper += self.w[i] * f;
            }
        }
        if upper <= bound {
            return Bounded::AtMost(upper);
        }
        // Only the points that need a ray (all of them without a region), the tip first.
        occlusion.prepare_origin(&c, &mut self.origin);
        let mut lost = 0.0;
        if tip > 0.0 && occlusion.segment_blocked(&c, &self.pen_w) {
            lost += tip;
            if upper - lost <= bound {
                return Bounded::AtMost(upper - lost);
            }
        }
        for &i in &self.in_view {
            let i = i as usize;
            if self.factor[i] > 0.0 && occlusion.blocked_from(&mut self.origin, &grid.points_w[i]) {
                lost += self.w[i] * self.factor[i];
                if upper - lost <= bound {
                    return Bounded::AtMost(upper - lost);
                }
            }
        }
        Bounded::Exact(upper - lost)
    }

    /// What `t_w_cam` shows with the weights of the last [`Scorer::prepare`]: the objective's
    /// score, both objectives' qualities, and the resolution it gives the drawn points (casting
    /// every ray: for reports, once a frame). Allocation-free.
    pub fn assess(&mut self, t_w_cam: &Isometry3<f64>, occlusion: &ArmOcclusion, grid: &CanvasGrid) -> Assessment {
        let r_cam_w = t_w_cam.rotation.to_rotation_matrix().into_inner().transpose();
        let (c, a) = crate::view::centre_and_axis(t_w_cam);
        let n_cam = r_cam_w * self.n_w;
        occlusion.prepare_origin(&c, &mut self.origin);
        let (mut seed, mut readable) = (0.0, 0.0);
        let (mut drawn_seen, mut drawn_legible, mut px_sum) = (0usize, 0usize, 0.0);
        for (i, p) in grid.points_w.iter().enumerate() {
            let p_cam = r_cam_w * (p - c);
            if !contains_tan(&p_cam, self.tan_h, self.tan_v, self.fov.near_m)
                || occlusion.blocked_from(&mut self.origin, p)
            {
                continue;
            }
            seed += self.w[i];
            readable += self.w[i] * self.view.readability_cam(&p_cam, &n_cam, self.tan_h, self.tan_v);
            if grid.drawn[i] {
                let r = self.view.px_per_mm(&c, &a, &self.n_w, p);
                drawn_seen += 1;
                px_sum += r;
                drawn_legible += (r >= self.view.legible_px_per_mm) as usize;
            }
        }
        let tip = self.readable_tip(&(r_cam_w * (self.pen_w - c)));
        if tip > 0.0 && !occlusion.segment_blocked(&c, &self.pen_w) {
            readable += tip;
        }
        let q = |s: f64, total: f64| if total > 0.0 { s / total } else { 0.0 };
        let s = match self.objective {
            Objective::Seed => seed,
            Objective::Readable => readable,
        };
        Assessment {
            score: Score { score: s, quality: q(s, self.objective_total_weight()) },
            seed_quality: q(seed, self.total),
            readable_quality: q(readable, self.readable_total()),
            drawn_seen,
            drawn: grid.drawn_count(),
            drawn_px_per_mm: if drawn_seen > 0 { px_sum / drawn_seen as f64 } else { 0.0 },
            drawn_legible,
        }
    }

    /// Sets the last-seen time of every point `t_w_cam` sees (in view, unoccluded) to `now_s`.
    /// Returns how many. Allocation-free.
    pub fn mark_seen(
        &mut self,
        t_w_cam: &Isometry3<f64>,
        occlusion: &ArmOcclusion,
        grid: &mut CanvasGrid,
        now_s: f64,
    ) -> usize {
        let r_cam_w = t_w_cam.rotation.to_rotation_matrix().into_inner().transpose();
        let c = t_w_cam.translation.vector;
        occlusion.prepare_origin(&c, &mut self.origin);
        let mut n = 0;
        for i in 0..grid.len() {
            let p = grid.points_w[i];
            if contains_tan(&(r_cam_w * (p - c)), self.tan_h, self.tan_v, self.fov.near_m)
                && !occlusion.blocked_from(&mut self.origin, &p)
            {
                grid.last_seen_s[i] = now_s;
                n += 1;
            }
        }
        n
    }

    /// `true` if the world point `p_w` is in view of `t_w_cam` and not occluded (e.g. the pen tip).
    pub fn sees(&self, t_w_cam: &Isometry3<f64>, occlusion: &ArmOcclusion, p_w: &Vector3<f64>) -> bool {
        let p_cam = t_w_cam.inverse_transform_point(&Point3::from(*p_w)).coords;
        contains_tan(&p_cam, self.tan_h, self.tan_v, self.fov.near_m)
            && !occlusion.segment_blocked(&t_w_cam.translation.vector, p_w)
    }

    /// Ray statistics since the last [`Scorer::reset_counters`]: (segments tested, BVH casts).
    pub fn counters(&self) -> (u64, u64) {
        (self.origin.segments, self.origin.mesh_casts)
    }

    /// Zeroes the ray statistics.
    pub fn reset_counters(&mut self) {
        self.origin.reset_counters();
    }
}

/// One-shot score of `t_w_cam` at `now_s` (allocates a [`Scorer`]; for tests and tools, not for
/// the planning loop).
pub fn score(
    t_w_cam: &Isometry3<f64>,
    fov: Fov,
    weights: Weights,
    occlusion: &ArmOcclusion,
    grid: &CanvasGrid,
    now_s: f64,
) -> Score {
    let mut s = Scorer::new(weights, fov, grid, occlusion);
    s.prepare(grid, now_s);
    s.score(t_w_cam, occlusion, grid)
}
