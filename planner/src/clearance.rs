//! Clearance of the camera arm: a candidate is reachable only if the camera arm, posed by its IK
//! solution, keeps a configured distance from the drawing arm (with its pen) and from the table.
//!
//! Each link's collision geometry is wrapped once in its convex hull (parry's
//! [`ConvexPolyhedron`], f32, in the link frame): a hull contains the mesh, so a hull distance
//! never overstates the true clearance. Beside the links, the drawing arm carries its pen (a
//! capsule from the flange to the tip) and the camera arm its camera (a ball at the optical frame).
//! A query runs forward kinematics of the camera arm, rejects link pairs by bounding spheres and
//! only then asks parry (GJK, f32) for the closest points, with the relative pose of the pair
//! computed in f64. parry's distance itself can overstate the truth by millimetres on these hulls,
//! so the distance used is the gap between the two hulls' supports along parry's witness
//! direction: a lower bound of the true distance, within 3 mm of it in the tests (which compare
//! against an exact brute-force polytope distance). The check can only err on the safe side.
//! The table is the plane `z = table_z` in the world; the lowest hull vertex of every camera-arm
//! link from the upper arm (`panda_link2`) on must stay above it by the table clearance (links 0
//! and 1 stand on the table and turn about the vertical, so they cannot come closer).
//!
//! Allocation-free after [`Clearance::new`].

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::math::{Pose, Rot3, Vec3};
use parry3d::query::ClosestPoints;
use parry3d::shape::{Ball, Capsule, ConvexPolyhedron, Shape};
use robot_model::{CollisionGeometry, Data, FrameId, Model, fk};

use crate::occlusion::OcclusionError;

/// The clearances and the extra bodies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceConfig {
    /// Smallest distance between the camera arm (with its camera) and the drawing arm (with its
    /// pen), m.
    pub min_arm_m: f64,
    /// Smallest distance between the camera arm's links from `panda_link2` on (and the camera) and
    /// the table top, m.
    pub min_table_m: f64,
    /// Height of the table top in the world, m.
    pub table_z_m: f64,
    /// The pen: its tip is this far along the drawing arm's flange z, m.
    pub pen_length_m: f64,
    /// Radius of the capsule around the pen, m.
    pub pen_radius_m: f64,
    /// Radius of the ball around the camera body, centred on the optical frame, m.
    pub camera_radius_m: f64,
    /// Extra distance to the drawing arm that [`Clearance::check`], [`Clearance::margin`] and
    /// [`Clearance::allows`] demand on top of `min_arm_m`, m: the planner decides on poses a frame
    /// ahead while the drawing arm moves and the camera arm lags its target, so it acts below
    /// `min_arm_m + guard_arm_m` to keep `min_arm_m` all the time. [`Clearance::distances`] is
    /// unaffected. Default 0.
    pub guard_arm_m: f64,
}

impl Default for ClearanceConfig {
    fn default() -> Self {
        ClearanceConfig {
            min_arm_m: 0.05,
            min_table_m: 0.05,
            table_z_m: -0.05,
            pen_length_m: 0.2,
            pen_radius_m: 0.01,
            camera_radius_m: 0.05,
            guard_arm_m: 0.0,
        }
    }
}

/// Which clearance a pose violates, with the distance found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Violation {
    /// Closer than `min_arm_m` to the drawing arm.
    Arm {
        /// Distance found, m (0 when touching or overlapping).
        distance_m: f64,
    },
    /// Closer than `min_table_m` to the table.
    Table {
        /// Height of the lowest point above the table, m (negative below it).
        distance_m: f64,
    },
}

/// One convex body on a frame of an arm.
struct Body {
    /// What it is, for messages: the link's name, `pen` or `camera` (shared, so a message can
    /// carry it out of the planning step without allocating).
    name: Arc<str>,
    frame: FrameId,
    /// The body's own frame on `frame` (the shape, vertices and sphere are in it).
    t_frame_body: Isometry3<f64>,
    shape: Box<dyn Shape>,
    /// Hull vertices in the frame (for the table test), m.
    vertices: Vec<Vector3<f64>>,
    /// The body reaches this far beyond its vertices (a ball's radius), m.
    inflate_m: f64,
    /// Bounding sphere in the frame, m.
    center: Vector3<f64>,
    radius_m: f64,
    /// Checked against the table (camera arm).
    table: bool,
}

fn bounding_sphere(points: &[Vector3<f64>]) -> (Vector3<f64>, f64) {
    let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let c = 0.5 * (lo + hi);
    let r = points.iter().map(|p| (p - c).norm()).fold(0.0, f64::max);
    (c, r * (1.0 + 1e-6) + 1e-6)
}

fn to_pose(t: &Isometry3<f64>) -> Pose {
    let (v, q) = (t.translation.vector, t.rotation.coords);
    Pose::from_parts(
        Vec3::new(v.x as f32, v.y as f32, v.z as f32),
        Rot3::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32),
    )
}

/// The two arms' convex bodies and the table, for clearance queries.
pub struct Clearance {
    config: ClearanceConfig,
    model: Model,
    data: Data,
    t_w_drawing: Isometry3<f64>,
    t_w_camera: Isometry3<f64>,
    drawing: Vec<Body>,
    camera: Vec<Body>,
    /// Per drawing body: its pose in the world, as of the last update.
    drawing_w: Vec<Isometry3<f64>>,
    /// Per drawing body: bounding-sphere centre in the world.
    drawing_c: Vec<Vector3<f64>>,
    /// Per camera body, scratch: pose in the world.
    camera_w: Vec<Isometry3<f64>>,
    /// (camera body, drawing body) of the smallest distance of the last query.
    closest: (usize, usize),
    /// Scratch, one per pair: (bounding-sphere gap, camera body, drawing body), sorted by gap in
    /// a query so that the exact distances stop at the first gap beyond the least found.
    pairs: Vec<(f64, u16, u16)>,
}

impl Clearance {
    /// Builds the hulls of every link with collision geometry (both arms are Pandas of the same
    /// `model`), the pen on the drawing arm's `flange` and the camera at `t_flange_cam` on the camera
    /// arm's flange. `t_w_drawing` / `t_w_camera` are the arms' bases in the world. Allocates; call
    /// once. The drawing arm starts at `q = 0`: call [`Clearance::update_drawing_arm`].
    ///
    /// # Errors
    ///
    /// As [`crate::ArmOcclusion::new`]: a mesh that does not load, a link whose hull parry
    /// refuses, no geometry at all.
    pub fn new(
        config: ClearanceConfig,
        model: &Model,
        geometry: &[CollisionGeometry],
        flange: FrameId,
        t_w_drawing: Isometry3<f64>,
        t_w_camera: Isometry3<f64>,
        t_flange_cam: Isometry3<f64>,
    ) -> Result<Self, OcclusionError> {
        let mut frames: Vec<FrameId> = geometry.iter().map(|g| g.frame).collect();
        frames.sort_unstable();
        frames.dedup();
        let first_table_link = model.frame_id("panda_link2");
        let mut links = Vec::new();
        for &frame in &frames {
            let mut points: Vec<Vector3<f64>> = Vec::new();
            for g in geometry.iter().filter(|g| g.frame == frame) {
                let m = g.shape.mesh().map_err(OcclusionError::Mesh)?;
                points.extend(m.vertices.iter().map(|v| g.origin.transform_point(&v.coords)));
            }
            if points.is_empty() {
                continue;
            }
            let f32s: Vec<Vec3> = points.iter().map(|p| Vec3::new(p.x as f32, p.y as f32, p.z as f32)).collect();
            let hull = ConvexPolyhedron::from_convex_hull(&f32s).ok_or_else(|| OcclusionError::BadMesh {
                link: model.bodies[frame].name.clone(),
                message: "no convex hull (degenerate points)".into(),
            })?;
            let vertices: Vec<Vector3<f64>> =
                hull.points().iter().map(|p| Vector3::new(p.x as f64, p.y as f64, p.z as f64)).collect();
            let (center, radius_m) = bounding_sphere(&vertices);
            // Links below panda_link2 in the chain (link0, link1) never change height.
            let table = first_table_link.is_some_and(|l2| frame >= l2);
            links.push((frame, hull, vertices, center, radius_m, table));
        }
        if links.is_empty() {
            return Err(OcclusionError::NoGeometry);
        }
        let body = |(frame, hull, vertices, center, radius_m, table): &(
            FrameId,
            ConvexPolyhedron,
            Vec<Vector3<f64>>,
            Vector3<f64>,
            f64,
            bool,
        )| Body {
            name: model.bodies[*frame].name.as_str().into(),
            frame: *frame,
            t_frame_body: Isometry3::identity(),
            shape: Box::new(hull.clone()),
            vertices: vertices.clone(),
            inflate_m: 0.0,
            center: *center,
            radius_m: *radius_m,
            table: *table,
        };
        let mut drawing: Vec<Body> = links.iter().map(body).collect();
        let mut camera: Vec<Body> = links.iter().map(body).collect();
        let l = config.pen_length_m;
        drawing.push(Body {
            name: Arc::from("pen"),
            frame: flange,
            t_frame_body: Isometry3::identity(),
            shape: Box::new(Capsule::new(Vec3::ZERO, Vec3::new(0.0, 0.0, l as f32), config.pen_radius_m as f32)),
            vertices: vec![Vector3::zeros(), Vector3::new(0.0, 0.0, l)],
            inflate_m: config.pen_radius_m,
            center: Vector3::new(0.0, 0.0, 0.5 * l),
            radius_m: 0.5 * l + config.pen_radius_m + 1e-6,
            table: false,
        });
        let c = t_flange_cam.translation.vector;
        let r = config.camera_radius_m;
        camera.push(Body {
            name: Arc::from("camera"),
            frame: flange,
            t_frame_body: Isometry3::from_parts(c.into(), Default::default()),
            shape: Box::new(Ball::new(r as f32)),
            vertices: vec![Vector3::zeros()],
            inflate_m: r,
            center: Vector3::zeros(),
            radius_m: r + 1e-6,
            table: true,
        });
        let (nd, nc) = (drawing.len(), camera.len());
        let mut cl = Clearance {
            config,
            model: model.clone(),
            data: Data::new(model),
            t_w_drawing,
            t_w_camera,
            drawing,
            camera,
            drawing_w: vec![Isometry3::identity(); nd],
            drawing_c: vec![Vector3::zeros(); nd],
            camera_w: vec![Isometry3::identity(); nc],
            closest: (0, 0),
            pairs: Vec::with_capacity(nd * nc),
        };
        cl.update_drawing_arm(&vec![0.0; model.nv]);
        Ok(cl)
    }

    /// The configuration.
    pub fn config(&self) -> &ClearanceConfig {
        &self.config
    }

    /// Places the drawing arm at joint positions `q` (rad). Allocation-free.
    pub fn update_drawing_arm(&mut self, q: &[f64]) {
        fk(&self.model, &mut self.data, q);
        for (i, b) in self.drawing.iter().enumerate() {
            let t = self.t_w_drawing * self.data.o_m_i[b.frame].to_isometry() * b.t_frame_body;
            self.drawing_c[i] = t.transform_point(&Point3::from(b.center)).coords;
            self.drawing_w[i] = t;
        }
    }

    fn pose_camera_arm(&mut self, q_cam: &[f64; 7]) {
        let q = vec_q::<16>(q_cam, self.model.nv);
        fk(&self.model, &mut self.data, &q[..self.model.nv]);
        for (i, b) in self.camera.iter().enumerate() {
            self.camera_w[i] = self.t_w_camera * self.data.o_m_i[b.frame].to_isometry() * b.t_frame_body;
        }
    }

    /// Checks the camera arm at joint positions `q_cam` (rad) against both clearances, with
    /// the drawing arm as last updated. Stops at the first violation. Allocation-free.
    pub fn check(&mut self, q_cam: &[f64; 7]) -> Result<(), Violation> {
        self.measure(q_cam, true).map(|_| ())
    }

    /// The camera arm's distances at `q_cam`: `(to the drawing arm, above the table)`, m. Pairs
    /// whose bounding spheres are more than half a metre apart count as half a metre.
    /// Allocation-free.
    pub fn distances(&mut self, q_cam: &[f64; 7]) -> (f64, f64) {
        match self.measure(q_cam, false) {
            Ok(d) => d,
            Err(_) => unreachable!("measure without early exit reports distances"),
        }
    }

    /// The worse of the two margins at `q_cam`, m: `min(arm - min_arm - guard_arm, table -
    /// min_table)`; negative when a clearance (with the guard) is broken. Allocation-free.
    pub fn margin(&mut self, q_cam: &[f64; 7]) -> f64 {
        let (arm, table) = self.distances(q_cam);
        self.margin_of(arm, table)
    }

    /// [`Clearance::margin`] of distances already measured (`arm`, `table`, m, as
    /// [`Clearance::distances`] returns them).
    pub fn margin_of(&self, arm: f64, table: f64) -> f64 {
        (arm - self.config.min_arm_m - self.config.guard_arm_m).min(table - self.config.min_table_m)
    }

    /// The (camera arm, drawing arm) bodies closest to each other in the last query (a link's
    /// name, `pen` or `camera`). Exact for [`Clearance::distances`] and [`Clearance::margin`];
    /// after an early exit of [`Clearance::check`], the pair that broke the clearance.
    pub fn closest_pair(&self) -> (Arc<str>, Arc<str>) {
        self.pair_names(self.closest)
    }

    /// [`Clearance::closest_pair`] as indices, to name later with [`Clearance::pair_names`].
    pub fn closest_index(&self) -> (usize, usize) {
        self.closest
    }

    /// The names of a (camera body, drawing body) index pair from [`Clearance::closest_index`].
    pub fn pair_names(&self, pair: (usize, usize)) -> (Arc<str>, Arc<str>) {
        (self.camera[pair.0].name.clone(), self.drawing[pair.1].name.clone())
    }

    /// Whether the camera arm may go to `q_cam` from a pose whose [`Clearance::margin`] is
    /// `margin_from`: when that pose keeps its clearances, `q_cam` must keep them too; when it
    /// does not (the drawing arm came closer), `q_cam` must improve the margin, so the camera can
    /// always back out instead of freezing where it is.
    pub fn allows(&mut self, q_cam: &[f64; 7], margin_from: f64) -> bool {
        if margin_from >= 0.0 { self.check(q_cam).is_ok() } else { self.margin(q_cam) > margin_from }
    }

    fn measure(&mut self, q_cam: &[f64; 7], early_exit: bool) -> Result<(f64, f64), Violation> {
        self.pose_camera_arm(q_cam);
        let cfg = self.config;
        // Table first: a few hundred vertex heights.
        let mut table = f64::INFINITY;
        for (b, t) in self.camera.iter().zip(&self.camera_w) {
            if !b.table {
                continue;
            }
            let r = t.rotation.to_rotation_matrix();
            let row = r.matrix().row(2).transpose();
            let low = b.vertices.iter().map(|v| row.dot(v)).fold(f64::INFINITY, f64::min) - b.inflate_m;
            table = table.min(t.translation.vector.z + low - cfg.table_z_m);
        }
        if early_exit && table < cfg.min_table_m {
            return Err(Violation::Table { distance_m: table });
        }
        // Pairs whose spheres are farther apart than this need no exact distance.
        let min_arm = cfg.min_arm_m + cfg.guard_arm_m;
        let reach = if early_exit { min_arm } else { 0.5 };
        // The pairs nearest first by their bounding spheres' gap (a lower bound of their distance):
        // once a pair's gap is past the least distance found, no later pair can be nearer, and
        // the exact distances (GJK) stop there.
        self.pairs.clear();
        for (i, (cb, ct)) in self.camera.iter().zip(&self.camera_w).enumerate() {
            let cc = ct.transform_point(&Point3::from(cb.center)).coords;
            for (j, db) in self.drawing.iter().enumerate() {
                let gap = (cc - self.drawing_c[j]).norm() - cb.radius_m - db.radius_m;
                self.pairs.push((gap, i as u16, j as u16));
            }
        }
        self.pairs.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut arm = f64::INFINITY;
        for &(gap, i, j) in &self.pairs {
            let (i, j) = (usize::from(i), usize::from(j));
            if gap >= arm || gap >= reach {
                if gap.min(0.5) < arm {
                    arm = gap.min(0.5);
                    self.closest = (i, j);
                }
                break;
            }
            let d = pair_distance(&self.camera[i], &self.camera_w[i], &self.drawing[j], &self.drawing_w[j]);
            if d < arm {
                arm = d;
                self.closest = (i, j);
            }
            if early_exit && arm < min_arm {
                return Err(Violation::Arm { distance_m: arm });
            }
        }
        Ok((arm, table))
    }
}

/// A lower bound of the distance between two posed convex bodies, m, tight in practice.
///
/// parry's GJK (f32) gives the closest points; measured against an exact polytope distance its
/// distance overstates the truth by up to 8 mm on these hulls (it stops early on their many
/// coplanar cylinder vertices), so it is not used as such. Its witness direction `n` is: the gap
/// between the bodies' supports along `n`, `min_b n.b - max_a n.a` over the hull vertices (in
/// f64), is a separation no larger than the true distance for any `n`, and equals it when `n` is
/// the true one.
fn pair_distance(a: &Body, t_w_a: &Isometry3<f64>, b: &Body, t_w_b: &Isometry3<f64>) -> f64 {
    // Body b in body a's frame, composed in f64, then to f32 for parry.
    let rel = t_w_a.inverse() * t_w_b;
    let cp = parry3d::query::closest_points(&Pose::IDENTITY, &*a.shape, &to_pose(&rel), &*b.shape, 1.0);
    let (p1, p2) = match cp {
        Ok(ClosestPoints::WithinMargin(p1, p2)) => (p1, p2),
        Ok(ClosestPoints::Disjoint) => return 1.0,
        // Touching, overlapping, or a pair parry cannot answer: no clearance.
        Ok(ClosestPoints::Intersecting) | Err(_) => return 0.0,
    };
    let n = Vector3::new((p2.x - p1.x) as f64, (p2.y - p1.y) as f64, (p2.z - p1.z) as f64);
    let Some(n) = n.try_normalize(1e-12) else { return 0.0 };
    let n_b = rel.rotation.inverse() * n;
    let off = n.dot(&rel.translation.vector);
    let max_a = a.vertices.iter().map(|v| n.dot(v)).fold(f64::NEG_INFINITY, f64::max) + a.inflate_m;
    let min_b = b.vertices.iter().map(|v| n_b.dot(v)).fold(f64::INFINITY, f64::min) + off - b.inflate_m;
    (min_b - max_a).max(0.0)
}

/// `q_cam` padded with zeros to the model's `nv` (a Panda model has 7; a URDF with fingers more).
fn vec_q<const N: usize>(q_cam: &[f64; 7], nv: usize) -> [f64; N] {
    debug_assert!(nv <= N, "models up to {N} joints");
    let mut q = [0.0; N];
    q[..7].copy_from_slice(q_cam);
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance between segments `p1 q1` and `p2 q2` (Ericson, Real-Time Collision Detection 5.1.9).
    fn seg_seg(p1: Vector3<f64>, q1: Vector3<f64>, p2: Vector3<f64>, q2: Vector3<f64>) -> f64 {
        let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
        let (a, e, f, b, c) = (d1.dot(&d1), d2.dot(&d2), d2.dot(&r), d1.dot(&d2), d1.dot(&r));
        let denom = a * e - b * b;
        let mut s = if denom > 1e-18 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
        let mut t = if e > 1e-18 { (b * s + f) / e } else { 0.0 };
        if t < 0.0 {
            t = 0.0;
            s = if a > 1e-18 { (-c / a).clamp(0.0, 1.0) } else { 0.0 };
        } else if t > 1.0 {
            t = 1.0;
            s = if a > 1e-18 { ((b - c) / a).clamp(0.0, 1.0) } else { 0.0 };
        }
        ((p1 + d1 * s) - (p2 + d2 * t)).norm()
    }

    /// Distance from `p` to triangle `a b c`.
    fn point_triangle(p: Vector3<f64>, a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> f64 {
        let n = (b - a).cross(&(c - a));
        if let Some(n) = n.try_normalize(1e-15) {
            let d = (p - a).dot(&n);
            let q = p - n * d;
            let inside = (b - a).cross(&(q - a)).dot(&n) >= 0.0
                && (c - b).cross(&(q - b)).dot(&n) >= 0.0
                && (a - c).cross(&(q - c)).dot(&n) >= 0.0;
            if inside {
                return d.abs();
            }
        }
        seg_seg(p, p, a, b).min(seg_seg(p, p, b, c)).min(seg_seg(p, p, c, a))
    }

    /// Exact distance between two disjoint convex polytopes given by their hull triangles
    /// (vertex-face both ways and edge-edge), by brute force.
    fn polytope_distance(pa: &[Vector3<f64>], ta: &[[u32; 3]], pb: &[Vector3<f64>], tb: &[[u32; 3]]) -> f64 {
        let mut d = f64::INFINITY;
        let tri = |p: &[Vector3<f64>], t: &[u32; 3]| (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
        for (p, (qs, ts)) in [(pa, (pb, tb)), (pb, (pa, ta))] {
            for v in p {
                for t in ts {
                    let (a, b, c) = tri(qs, t);
                    d = d.min(point_triangle(*v, a, b, c));
                }
            }
        }
        for t in ta {
            for u in tb {
                for k in 0..3 {
                    for l in 0..3 {
                        let (a0, a1) = (pa[t[k] as usize], pa[t[(k + 1) % 3] as usize]);
                        let (b0, b1) = (pb[u[l] as usize], pb[u[(l + 1) % 3] as usize]);
                        d = d.min(seg_seg(a0, a1, b0, b1));
                    }
                }
            }
        }
        d
    }

    #[test]
    fn pair_distances_never_overstate_and_are_tight() {
        let urdf = robot_model::panda_urdf_path();
        let model = Model::from_urdf(&urdf).unwrap();
        let geometry = model.collision_geometry(&urdf, &robot_model::PackagePaths::default()).unwrap();
        let flange = model.frame_id("panda_link8").unwrap();
        let t_w_camera = Isometry3::translation(0.0, 0.6, 0.0);
        let mount = Isometry3::translation(0.0, 0.0, 0.05);
        let config = ClearanceConfig::default();
        let mut cl =
            Clearance::new(config, &model, &geometry, flange, Isometry3::identity(), t_w_camera, mount).unwrap();
        cl.update_drawing_arm(&robot_model::ik::PANDA_Q_READY);
        let mut rng = avatar_core::rng::SplitMix64(3);
        let (mut over, mut under, mut pairs) = (0.0f64, 0.0f64, 0);
        for _ in 0..25 {
            let q = [
                rng.uniform(-2.4, -0.9),
                rng.uniform(-1.5, 1.5),
                rng.uniform(-1.5, 1.5),
                rng.uniform(-3.0, -0.1),
                rng.uniform(-1.5, 1.5),
                rng.uniform(0.0, 3.7),
                rng.uniform(-1.5, 1.5),
            ];
            cl.pose_camera_arm(&q);
            // Link hulls against link hulls (the pen and camera bodies are exact parry shapes).
            for (cb, ct) in cl.camera.iter().zip(&cl.camera_w).filter(|(b, _)| b.inflate_m == 0.0) {
                for (db, dt) in cl.drawing.iter().zip(&cl.drawing_w).filter(|(b, _)| b.inflate_m == 0.0) {
                    let d = pair_distance(cb, ct, db, dt);
                    if !(1e-6..0.3).contains(&d) {
                        continue;
                    }
                    let hull = |b: &Body, t: &Isometry3<f64>| {
                        let h = b.shape.as_convex_polyhedron().unwrap();
                        let (v, i) = parry3d::transformation::convex_hull(h.points());
                        let v: Vec<Vector3<f64>> =
                            v.iter().map(|p| (t * Point3::new(p.x as f64, p.y as f64, p.z as f64)).coords).collect();
                        (v, i)
                    };
                    let ((pa, ta), (pb, tb)) = (hull(cb, ct), hull(db, dt));
                    let exact = polytope_distance(&pa, &ta, &pb, &tb);
                    over = over.max(d - exact);
                    under = under.max(exact - d);
                    pairs += 1;
                }
            }
        }
        println!(
            "{pairs} link pairs within 0.3 m: overstated by at most {over:.2e} m, understated by at most {under:.2e} m"
        );
        assert!(pairs > 100);
        assert!(over < 1e-6, "a distance was overstated by {over} m");
        assert!(under < 0.01, "a distance was understated by {under} m");
    }
}
