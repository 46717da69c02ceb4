//! Occlusion of the camera's view by the drawing arm: ray (segment) casting against one parry
//! [`TriMesh`] per link.
//!
//! Built once from the drawing arm's URDF collision geometry: every `<collision>` of a link is
//! transformed by its origin and scale into the **link frame** and merged into one triangle mesh
//! with its BVH. Each planning frame, [`ArmOcclusion::update`] runs forward kinematics and stores
//! `T_w_link = T_w_bR * oMi` per link (no mesh is rebuilt). A query transforms the world segment
//! into each link frame (in f64) and casts one f32 ray against that link's BVH with the segment
//! length as the maximum time of impact, after a bounding-sphere rejection test in the world
//! frame.
//!
//! Semantics: a segment is blocked when it crosses a triangle of any link mesh (the meshes are
//! hollow surfaces: a segment entirely inside a link is *not* blocked; the camera is never inside
//! the arm in practice). parry3d 0.31 works in f32: hits within about 1e-7 m of a triangle edge or
//! of the segment's end may be decided either way.
//!
//! Nothing allocates after [`ArmOcclusion::new`] except the parry traversal stack, which is a
//! `SmallVec` inline for trees up to 32 deep (a few hundred triangles per link are about 10 deep).

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::math::{Pose, Vec3};
use parry3d::partitioning::TraversalAction;
use parry3d::query::{PointQuery, Ray, RayCast, ShapeCastOptions};
use parry3d::shape::{Ball, TriMesh};
use robot_model::mesh::MeshError;
use robot_model::{CollisionGeometry, Data, FrameId, Model, fk};

/// Why [`ArmOcclusion::new`] failed.
#[derive(Debug)]
pub enum OcclusionError {
    /// A collision mesh file could not be loaded.
    Mesh(MeshError),
    /// parry refused a link's merged mesh (degenerate triangles or bad indices).
    BadMesh {
        /// The link's name.
        link: String,
        /// parry's message.
        message: String,
    },
    /// The geometry list has no triangles at all (nothing would ever occlude).
    NoGeometry,
}

impl std::fmt::Display for OcclusionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OcclusionError::Mesh(e) => write!(f, "collision mesh: {e}"),
            OcclusionError::BadMesh { link, message } => write!(f, "collision mesh of link {link}: {message}"),
            OcclusionError::NoGeometry => write!(f, "the drawing arm has no collision geometry"),
        }
    }
}

impl std::error::Error for OcclusionError {}

/// One link's occluder.
pub struct LinkOccluder {
    /// The link (a frame of the model).
    pub frame: FrameId,
    /// The merged collision mesh in the link frame, f32 metres, with its BVH.
    pub mesh: TriMesh,
    /// Centre of the bounding sphere in the link frame, m.
    pub center_link: Vector3<f64>,
    /// Radius of the bounding sphere, m (slightly inflated so f32 rounding cannot leak).
    pub radius_m: f64,
    /// Every edge of the merged mesh is shared by an even number of triangles (vertices matched
    /// by position): its surfaces are closed, so inside and outside are defined.
    pub closed: bool,
}

/// The drawing arm's link meshes and their current world poses.
pub struct ArmOcclusion {
    links: Vec<LinkOccluder>,
    /// `T_w_bR`: the drawing arm's base in the world.
    t_w_base: Isometry3<f64>,
    /// Per link (same order as `links`): `T_link_w`, the world expressed in the link frame.
    t_link_w: Vec<Isometry3<f64>>,
    /// Per link: bounding-sphere centre in the world, m.
    center_w: Vec<Vector3<f64>>,
}

/// Per-origin scratch for many segments sharing one start point (the camera): the origin in each
/// link frame and the sphere test terms. Sized once by [`ArmOcclusion::origin_scratch`].
pub struct OriginScratch {
    origin_w: Vector3<f64>,
    /// Per link: the origin in the link frame (f32, ready for parry).
    origin_link: Vec<Vec3>,
    /// Per link: the origin in the link frame, f64.
    origin_link_f64: Vec<Vector3<f64>>,
    /// Per link: `c - o` in the world, m.
    to_center_w: Vec<Vector3<f64>>,
    /// Per link: `|c - o|^2`, m^2.
    to_center_sq: Vec<f64>,
    /// Per link: distance from the origin to the link's mesh, m (NaN until needed).
    origin_depth: Vec<f64>,
    /// Segments tested since the last [`OriginScratch::reset_counters`].
    pub segments: u64,
    /// Ray casts into a link BVH (segments that passed a bounding-sphere test).
    pub mesh_casts: u64,
}

impl OriginScratch {
    /// Squared distance from link `i`'s bounding-sphere centre to the segment from the origin
    /// along `d` (world, m; `len_sq = |d|^2`), m^2.
    #[inline]
    fn center_dist_sq(&self, i: usize, d: &Vector3<f64>, len_sq: f64) -> f64 {
        let w = &self.to_center_w[i];
        let wd = w.dot(d);
        if wd <= 0.0 {
            self.to_center_sq[i]
        } else if wd >= len_sq {
            (w - d).norm_squared()
        } else {
            self.to_center_sq[i] - wd * wd / len_sq
        }
    }

    /// Zeroes [`OriginScratch::segments`] and [`OriginScratch::mesh_casts`].
    pub fn reset_counters(&mut self) {
        self.segments = 0;
        self.mesh_casts = 0;
    }
}

/// The pen's barrel on the flange as an occluder (`scene.pen`: from the flange to
/// `tip_length_m` short of the tip, `barrel_radius_m` round; the cone of the tip is left out, so
/// that the tip itself stays visible): what the rendered camera view shows of the pen, for
/// [`ArmOcclusion::new`] beside the links' meshes.
pub fn pen_barrel(cfg: &avatar_core::config::Config, flange: FrameId) -> CollisionGeometry {
    let pen = &cfg.scene.pen;
    CollisionGeometry::z_cylinder(flange, pen.barrel_radius_m, pen.length_m - pen.tip_length_m)
}

impl ArmOcclusion {
    /// Builds one parry mesh per link from `geometry` (as returned by
    /// [`Model::collision_geometry`]): each shape is scaled, moved by its collision origin into
    /// the link frame and merged per link. `t_w_base` is `T_w_bR`, the arm's base in the world.
    /// The link poses start at `q = 0`; call [`ArmOcclusion::update`] before querying.
    ///
    /// # Errors
    ///
    /// [`OcclusionError::Mesh`] if a mesh file does not load, [`OcclusionError::BadMesh`] if parry
    /// refuses a link's mesh, [`OcclusionError::NoGeometry`] if there is no triangle at all.
    pub fn new(
        model: &Model,
        geometry: &[CollisionGeometry],
        t_w_base: Isometry3<f64>,
    ) -> Result<Self, OcclusionError> {
        let mut frames: Vec<FrameId> = geometry.iter().map(|g| g.frame).collect();
        frames.sort_unstable();
        frames.dedup();
        // Distal links first: they are the likeliest to block a view of the pen, so an
        // any-hit query exits earlier.
        frames.reverse();
        let mut links = Vec::with_capacity(frames.len());
        for &frame in &frames {
            let mut vertices: Vec<Vec3> = Vec::new();
            let mut indices: Vec<[u32; 3]> = Vec::new();
            for g in geometry.iter().filter(|g| g.frame == frame) {
                let m = g.shape.mesh().map_err(OcclusionError::Mesh)?;
                let base = vertices.len() as u32;
                for v in &m.vertices {
                    let p_link = g.origin.transform_point(&v.coords);
                    vertices.push(Vec3::new(p_link.x as f32, p_link.y as f32, p_link.z as f32));
                }
                indices.extend(m.triangles.iter().map(|t| [t[0] + base, t[1] + base, t[2] + base]));
            }
            if indices.is_empty() {
                continue;
            }
            // Bounding sphere about the AABB centre.
            let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
            for v in &vertices {
                let p = Vector3::new(v.x as f64, v.y as f64, v.z as f64);
                lo = lo.inf(&p);
                hi = hi.sup(&p);
            }
            let center_link = 0.5 * (lo + hi);
            let radius = vertices
                .iter()
                .map(|v| (Vector3::new(v.x as f64, v.y as f64, v.z as f64) - center_link).norm())
                .fold(0.0, f64::max);
            let mesh = TriMesh::new(vertices, indices).map_err(|e| OcclusionError::BadMesh {
                link: model.bodies[frame].name.clone(),
                message: format!("{e:?}"),
            })?;
            let closed = is_closed(mesh.vertices(), mesh.indices());
            links.push(LinkOccluder { frame, mesh, center_link, radius_m: radius * (1.0 + 1e-6) + 1e-6, closed });
        }
        if links.is_empty() {
            return Err(OcclusionError::NoGeometry);
        }
        let n = links.len();
        let mut occ = ArmOcclusion {
            links,
            t_w_base,
            t_link_w: vec![Isometry3::identity(); n],
            center_w: vec![Vector3::zeros(); n],
        };
        let mut data = Data::new(model);
        occ.update(model, &mut data, &vec![0.0; model.nv]);
        Ok(occ)
    }

    /// The link occluders, distal first.
    pub fn links(&self) -> &[LinkOccluder] {
        &self.links
    }

    /// Total number of triangles over all links.
    pub fn triangle_count(&self) -> usize {
        self.links.iter().map(|l| l.mesh.indices().len()).sum()
    }

    /// `T_w_link` of occluder `i` (in [`ArmOcclusion::links`] order) as of the last update.
    pub fn t_w_link(&self, i: usize) -> Isometry3<f64> {
        self.t_link_w[i].inverse()
    }

    /// Places the links for the drawing arm's joint positions `q` (rad, `model.nv` values): runs
    /// [`fk`] into `data` and stores `T_link_w = (T_w_bR * oMi)^-1` per link. Allocation-free.
    pub fn update(&mut self, model: &Model, data: &mut Data, q: &[f64]) {
        fk(model, data, q);
        self.update_from_data(data);
    }

    /// As [`ArmOcclusion::update`], with `data.o_m_i` already filled by [`fk`].
    pub fn update_from_data(&mut self, data: &Data) {
        for (i, link) in self.links.iter().enumerate() {
            let t_w_link = self.t_w_base * data.o_m_i[link.frame].to_isometry();
            self.center_w[i] = t_w_link.transform_point(&Point3::from(link.center_link)).coords;
            self.t_link_w[i] = t_w_link.inverse();
        }
    }

    /// A scratch for [`ArmOcclusion::prepare_origin`] / [`ArmOcclusion::blocked_from`], sized for
    /// this arm. Allocates; call once.
    pub fn origin_scratch(&self) -> OriginScratch {
        let n = self.links.len();
        OriginScratch {
            origin_w: Vector3::zeros(),
            origin_link: vec![Vec3::ZERO; n],
            origin_link_f64: vec![Vector3::zeros(); n],
            to_center_w: vec![Vector3::zeros(); n],
            to_center_sq: vec![0.0; n],
            origin_depth: vec![f64::NAN; n],
            segments: 0,
            mesh_casts: 0,
        }
    }

    /// `true` when the segment from `p_w_from` to `p_w_to` (world, m) crosses any link mesh.
    /// A zero-length segment is never blocked. Allocation-free.
    pub fn segment_blocked(&self, p_w_from: &Vector3<f64>, p_w_to: &Vector3<f64>) -> bool {
        let d = p_w_to - p_w_from;
        let len = d.norm();
        if len.is_nan() || len <= 0.0 {
            return false;
        }
        let u = d / len;
        for (i, link) in self.links.iter().enumerate() {
            let w = self.center_w[i] - p_w_from;
            let t = w.dot(&u).clamp(0.0, len);
            if (w - u * t).norm_squared() > link.radius_m * link.radius_m {
                continue;
            }
            let t_link_w = &self.t_link_w[i];
            let o = t_link_w * Point3::from(*p_w_from);
            let u_link = t_link_w.rotation * u;
            let ray = Ray::new(
                Vec3::new(o.x as f32, o.y as f32, o.z as f32),
                Vec3::new(u_link.x as f32, u_link.y as f32, u_link.z as f32),
            );
            if any_hit(&link.mesh, &ray, len as f32) {
                return true;
            }
        }
        false
    }

    /// Prepares `scratch` for segments starting at `p_w_from` (world, m): the origin in every link
    /// frame and the sphere-test terms. Allocation-free.
    pub fn prepare_origin(&self, p_w_from: &Vector3<f64>, scratch: &mut OriginScratch) {
        scratch.origin_w = *p_w_from;
        for i in 0..self.links.len() {
            let o = self.t_link_w[i] * Point3::from(*p_w_from);
            scratch.origin_link[i] = Vec3::new(o.x as f32, o.y as f32, o.z as f32);
            scratch.origin_link_f64[i] = o.coords;
            let w = self.center_w[i] - p_w_from;
            scratch.to_center_w[i] = w;
            scratch.to_center_sq[i] = w.norm_squared();
            scratch.origin_depth[i] = f64::NAN;
        }
    }

    /// [`ArmOcclusion::segment_blocked`] from the origin last given to
    /// [`ArmOcclusion::prepare_origin`] to `p_w_to` (world, m); the same answer, cheaper when
    /// many segments share the origin. Counts into `scratch`. Allocation-free.
    pub fn blocked_from(&self, scratch: &mut OriginScratch, p_w_to: &Vector3<f64>) -> bool {
        scratch.segments += 1;
        let d = p_w_to - scratch.origin_w;
        let len_sq = d.norm_squared();
        if len_sq.is_nan() || len_sq <= 0.0 {
            return false;
        }
        let mut len = f64::NAN; // computed lazily: most segments miss every sphere
        for (i, link) in self.links.iter().enumerate() {
            if scratch.center_dist_sq(i, &d, len_sq) > link.radius_m * link.radius_m {
                continue;
            }
            if len.is_nan() {
                len = len_sq.sqrt();
            }
            scratch.mesh_casts += 1;
            let u_link = self.t_link_w[i].rotation * (d / len);
            let ray = Ray::new(scratch.origin_link[i], Vec3::new(u_link.x as f32, u_link.y as f32, u_link.z as f32));
            if any_hit(&link.mesh, &ray, len as f32) {
                return true;
            }
        }
        false
    }
}

/// A segment's answer for every origin within a distance `delta` of a given one (the candidate
/// camera positions of one planning step lie within millimetres of each other), from
/// [`ArmOcclusion::classify_from`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Robust {
    /// Clear from every such origin: the segment stays farther than `delta` from every triangle.
    Clear,
    /// Blocked from every such origin: it crosses a triangle far enough inside its edges (and
    /// starts far enough from its plane) that a segment moved by `delta` at the origin end
    /// crosses it too.
    Blocked,
    /// Neither could be shown: cast from each origin.
    Undecided,
}

impl ArmOcclusion {
    /// Classifies the segment from the origin last given to [`ArmOcclusion::prepare_origin`] to
    /// `p_w_to` (world, m) for every origin within `delta` (m) of it, the end fixed (see
    /// [`Robust`]). Exact decisions, no sampling: a segment from an origin `c + e`, `|e| <=
    /// delta`, to `p` stays within `delta` of the segment from `c`, and crosses a triangle's plane
    /// within `delta (1 + 1 / cos theta)` of where it does (`theta` between the ray and the
    /// normal). Allocation-free.
    pub fn classify_from(&self, scratch: &mut OriginScratch, p_w_to: &Vector3<f64>, delta: f64) -> Robust {
        scratch.segments += 1;
        let d = p_w_to - scratch.origin_w;
        let len_sq = d.norm_squared();
        if len_sq.is_nan() || len_sq <= 0.0 {
            return Robust::Undecided;
        }
        let len = len_sq.sqrt();
        let mut near = false;
        for (i, link) in self.links.iter().enumerate() {
            let r = link.radius_m + delta;
            if scratch.center_dist_sq(i, &d, len_sq) > r * r {
                continue;
            }
            scratch.mesh_casts += 1;
            let u = d / len;
            let u_link = self.t_link_w[i].rotation * u;
            let ray = Ray::new(scratch.origin_link[i], Vec3::new(u_link.x as f32, u_link.y as f32, u_link.z as f32));
            if let Some(tri) = first_hit(&link.mesh, &ray, len as f32) {
                let o = scratch.origin_link_f64[i];
                let t = link.mesh.triangle(tri);
                let f = |v: Vec3| Vector3::new(v.x as f64, v.y as f64, v.z as f64);
                if robust_crossing([f(t.a), f(t.b), f(t.c)], &o, &u_link, len, delta)
                    || (link.closed && self.deep_chord(i, scratch, &ray, len, delta))
                {
                    return Robust::Blocked;
                }
                return Robust::Undecided;
            }
            // Missed this link: is it within `delta` of the segment anywhere?
            if !near {
                let ball = Ball::new(delta as f32);
                let cast = parry3d::query::cast_shapes(
                    &Pose::from_translation(scratch.origin_link[i]),
                    ray.dir,
                    &ball,
                    &Pose::IDENTITY,
                    Vec3::ZERO,
                    &link.mesh,
                    ShapeCastOptions {
                        max_time_of_impact: len as f32,
                        stop_at_penetration: true,
                        ..ShapeCastOptions::default()
                    },
                );
                near = !matches!(cast, Ok(None));
            }
        }
        if near { Robust::Undecided } else { Robust::Clear }
    }
}

impl ArmOcclusion {
    /// For a closed link mesh the segment crosses: the origin is farther than `delta` from the
    /// surface, and the midpoint between the ray's first two crossings lies deeper than `delta`
    /// (on the far side of the first crossing from the origin). Then every origin within `delta`
    /// is on the origin's side of the surface and every segment from one passes within `delta`
    /// of the midpoint, on the other side: each crosses the surface.
    fn deep_chord(&self, i: usize, scratch: &mut OriginScratch, ray: &Ray, len: f64, delta: f64) -> bool {
        let mesh = &self.links[i].mesh;
        if scratch.origin_depth[i].is_nan() {
            scratch.origin_depth[i] = mesh.distance_to_local_point(scratch.origin_link[i], false) as f64;
        }
        if scratch.origin_depth[i] <= delta + 1e-6 {
            return false;
        }
        let Some(t1) = mesh.cast_local_ray(ray, len as f32, false) else { return false };
        let start = ray.point_at(t1 + 1e-6);
        let Some(t2) = mesh.cast_local_ray(&Ray::new(start, ray.dir), len as f32 - t1, false) else { return false };
        let mid = ray.point_at(t1 + 1e-6 + 0.5 * t2);
        mesh.distance_to_local_point(mid, false) as f64 > delta + 1e-6
    }
}

/// Whether every edge of a triangle mesh is shared by an even number of triangles, vertices
/// matched by position (to 1e-7 m): closed surfaces, possibly several and overlapping.
fn is_closed(vertices: &[Vec3], indices: &[[u32; 3]]) -> bool {
    use std::collections::HashMap;
    let key = |v: Vec3| ((v.x * 1e7).round() as i64, (v.y * 1e7).round() as i64, (v.z * 1e7).round() as i64);
    let mut ids: HashMap<(i64, i64, i64), u32> = HashMap::new();
    let id: Vec<u32> = vertices
        .iter()
        .map(|v| {
            let n = ids.len() as u32;
            *ids.entry(key(*v)).or_insert(n)
        })
        .collect();
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for t in indices {
        for k in 0..3 {
            let (a, b) = (id[t[k] as usize], id[t[(k + 1) % 3] as usize]);
            if a != b {
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
    }
    edges.values().all(|c| c % 2 == 0)
}

/// Whether a segment from `o` along unit `u` (link frame, m) for `len` that crosses triangle `v`
/// still crosses it from any origin within `delta` of `o` (the end fixed): the origin is farther
/// than `delta` from the triangle's plane and the crossing point is farther than
/// `delta (1 + 1 / cos theta)` inside every edge.
fn robust_crossing(v: [Vector3<f64>; 3], o: &Vector3<f64>, u: &Vector3<f64>, len: f64, delta: f64) -> bool {
    let Some(n) = (v[1] - v[0]).cross(&(v[2] - v[0])).try_normalize(1e-15) else { return false };
    let (h_o, cos) = (n.dot(&(o - v[0])), n.dot(u));
    if h_o.abs() <= delta || cos.abs() < 1e-6 {
        return false;
    }
    let t = -h_o / cos;
    if !(0.0..=len).contains(&t) {
        return false;
    }
    let q = o + u * t;
    let margin = delta * (1.0 + 1.0 / cos.abs());
    (0..3).all(|k| {
        let (a, b) = (v[k], v[(k + 1) % 3]);
        // Inward normal of edge a-b within the plane (the triangle is on its left about n).
        let Some(inward) = n.cross(&(b - a)).try_normalize(1e-15) else { return false };
        inward.dot(&(q - a)) > margin
    })
}

/// The first triangle found crossing the ray within `max_toi` (any hit, not the nearest).
fn first_hit(mesh: &TriMesh, ray: &Ray, max_toi: f32) -> Option<u32> {
    let mut hit = None;
    mesh.bvh().traverse(|node| {
        if node.cast_ray(ray, max_toi) == f32::MAX {
            return TraversalAction::Prune;
        }
        if let Some(leaf) = node.leaf_data() {
            if mesh.triangle(leaf).intersects_local_ray(ray, max_toi) {
                hit = Some(leaf);
                return TraversalAction::EarlyExit;
            }
            return TraversalAction::Prune;
        }
        TraversalAction::Continue
    });
    hit
}

/// Any-hit ray cast into a mesh: depth-first BVH traversal, leaving as soon as one triangle is
/// hit within `max_toi` (ray parameter; `ray.dir` is a unit vector, so metres).
#[inline]
fn any_hit(mesh: &TriMesh, ray: &Ray, max_toi: f32) -> bool {
    first_hit(mesh, ray, max_toi).is_some()
}
