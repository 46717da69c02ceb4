//! The work cell as the camera on the camera arm sees it: the drawing arm's links (the URDF's
//! visual meshes, or its collision meshes for a link without), the pen, the table, and the sheet
//! with its ink, rendered from the camera's measured pose by [`crate::raster`].

use avatar_core::config::Config;
use nalgebra::{Isometry3, Point3, Vector3};
use robot_model::{Data, FrameId, Model, PackagePaths, fk};
use shm_types::PenTipView;

use crate::raster::{self, Fill, Image, Intrinsics, Mipmap, Surface, Vertex};

/// The sheet is drawn this far above the table top (its thickness, rounded up so that the two
/// never fight over depth), m.
pub const SHEET_LIFT_M: f64 = 0.0005;
/// Half the side of the square table top, centred between the arms, m.
pub const TABLE_HALF_M: f64 = 1.2;

const ARM_RGB: [f32; 3] = [215.0, 215.0, 220.0];
const PEN_RGB: [f32; 3] = [40.0, 50.0, 140.0];
const TABLE_RGB: [u8; 3] = [150, 118, 84];
const BACKGROUND_RGB: [u8; 3] = [52, 56, 64];
/// The sheet's paper and ink.
pub const PAPER_RGB: [u8; 3] = [242, 241, 236];
pub const INK_RGB: [u8; 3] = [22, 24, 48];

/// One rigid mesh on a link: vertices in the link frame, triangles.
#[derive(Debug, Clone)]
struct Part {
    frame: FrameId,
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    rgb: [f32; 3],
    surface: Surface,
    /// Closed and wound outward ([`closed_and_outward`]): its faces turned away from the camera
    /// are hidden behind its own, and are not drawn.
    cull_back_faces: bool,
}

/// The scene, sized once; [`Scene::render`] allocates nothing.
#[derive(Debug)]
pub struct Scene {
    model: Model,
    data: Data,
    flange: FrameId,
    t_w_br: Isometry3<f64>,
    t_w_bl: Isometry3<f64>,
    t_flange_cam: Isometry3<f64>,
    parts: Vec<Part>,
    /// Transformed vertices of the part being drawn (the largest part's size).
    scratch: Vec<Vector3<f32>>,
    table_w: [Vector3<f64>; 4],
    sheet_w: [Vector3<f64>; 4],
    /// The sheet's size in canvas pixels (texture coordinates of its far corner).
    sheet_texels: [f32; 2],
    intrinsics: Intrinsics,
    /// The pen's tip beyond the flange along its z, m.
    pen_length_m: f64,
    palette: [[u8; 3]; 256],
    /// Triangles drawn in the last frame (after clipping away those behind the camera).
    pub triangles_drawn: usize,
}

impl Scene {
    /// The scene of `cfg` seen through `intrinsics`, the sheet at `t_w_paper` (the real one, where
    /// the simulator inks it) with a canvas of `canvas_size` pixels. Reads the URDF and its meshes.
    pub fn new(
        cfg: &Config,
        intrinsics: Intrinsics,
        t_w_paper: Isometry3<f64>,
        canvas_size: (usize, usize),
    ) -> Result<Self, String> {
        let urdf = &cfg.robot.urdf;
        let model = Model::from_urdf(urdf).map_err(|e| e.to_string())?;
        let paths = PackagePaths(cfg.robot.package_paths.clone());
        let geometry = model.visual_geometry(urdf, &paths).map_err(|e| e.to_string())?;
        let flange = model
            .frame_id(&cfg.robot.flange_frame)
            .ok_or_else(|| format!("robot.flange_frame '{}' is not in the URDF", cfg.robot.flange_frame))?;
        let mut parts = Vec::new();
        for g in &geometry {
            let mesh = g.shape.mesh().map_err(|e| e.to_string())?;
            let origin = g.origin.to_isometry();
            let vertices: Vec<Point3<f64>> = mesh.vertices.iter().map(|v| origin * v).collect();
            parts.push(Part {
                frame: g.frame,
                cull_back_faces: closed_and_outward(&vertices, &mesh.triangles),
                vertices,
                triangles: mesh.triangles.clone(),
                rgb: ARM_RGB,
                surface: Surface::DrawingArm,
            });
        }
        // The pen (`scene.pen`): its barrel, the very shape the planner's rays meet, and a cone
        // to the tip.
        let pen = &cfg.scene.pen;
        let barrel = pen.length_m - pen.tip_length_m;
        let g = robot_model::CollisionGeometry::z_cylinder(flange, pen.barrel_radius_m, barrel);
        let mesh = g.shape.mesh().map_err(|e| e.to_string())?;
        let origin = g.origin.to_isometry();
        let vertices: Vec<Point3<f64>> = mesh.vertices.iter().map(|v| origin * v).collect();
        parts.push(Part {
            frame: flange,
            cull_back_faces: closed_and_outward(&vertices, &mesh.triangles),
            vertices,
            triangles: mesh.triangles.clone(),
            rgb: PEN_RGB,
            surface: Surface::Pen,
        });
        // The cone, a surface of its own: what shows of it shows the tip's place.
        let n = 24u32;
        let mut vertices: Vec<Point3<f64>> = (0..n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                Point3::new(pen.barrel_radius_m * a.cos(), pen.barrel_radius_m * a.sin(), barrel)
            })
            .collect();
        vertices.push(Point3::new(0.0, 0.0, pen.length_m));
        let triangles: Vec<[u32; 3]> = (0..n).map(|i| [i, (i + 1) % n, n]).collect();
        let cull_back_faces = closed_and_outward(&vertices, &triangles);
        parts.push(Part {
            frame: flange,
            vertices,
            triangles,
            rgb: PEN_RGB,
            surface: Surface::PenTip,
            cull_back_faces,
        });
        let most = parts.iter().map(|p| p.vertices.len()).max().unwrap_or(0);
        let t_w_br = cfg.scene.drawing_arm.base.to_isometry();
        let t_w_bl = cfg.scene.camera_arm.base.to_isometry();
        let z = cfg.scene.table_height_m;
        let (cx, cy) =
            (0.5 * (t_w_br.translation.x + t_w_bl.translation.x), 0.5 * (t_w_br.translation.y + t_w_bl.translation.y));
        let table_w = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .map(|(sx, sy)| Vector3::new(cx + sx * TABLE_HALF_M, cy + sy * TABLE_HALF_M, z));
        let [w, h] = cfg.scene.paper.size_m;
        let sheet_w =
            [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)].map(|(x, y)| (t_w_paper * Point3::new(x, y, SHEET_LIFT_M)).coords);
        Ok(Self {
            data: Data::new(&model),
            model,
            flange,
            t_w_br,
            t_w_bl,
            t_flange_cam: cfg.scene.camera.mount.to_isometry(),
            parts,
            scratch: vec![Vector3::zeros(); most],
            table_w,
            sheet_w,
            sheet_texels: [canvas_size.0 as f32, canvas_size.1 as f32],
            intrinsics,
            pen_length_m: pen.length_m,
            palette: raster::palette(INK_RGB, PAPER_RGB),
            triangles_drawn: 0,
        })
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// `T_w_cam` of the camera arm at joints `q_cam` (forward kinematics and the mount).
    pub fn camera_pose(&mut self, q_cam: &[f64; 7]) -> Isometry3<f64> {
        fk(&self.model, &mut self.data, q_cam);
        self.t_w_bl * self.data.o_m_i[self.flange].to_isometry() * self.t_flange_cam
    }

    /// Renders the drawing arm at `q_draw` and the sheet with `canvas` (0 ink, 255 paper, level
    /// 0 of the size given to [`Scene::new`]) from `t_w_cam` into `img` (of the intrinsics' size).
    pub fn render(&mut self, img: &mut Image, q_draw: &[f64; 7], t_w_cam: &Isometry3<f64>, canvas: &Mipmap) {
        self.render_as(img, q_draw, t_w_cam, canvas, Shortcuts::Taken);
    }

    fn render_as(
        &mut self,
        img: &mut Image,
        q_draw: &[f64; 7],
        t_w_cam: &Isometry3<f64>,
        canvas: &Mipmap,
        shortcuts: Shortcuts,
    ) {
        let k = self.intrinsics;
        let taken = shortcuts == Shortcuts::Taken;
        // Seen from above, the table is behind everything else: the frame starts as the table
        // (most of the pixels), painted without a depth test, or as a copy per row when the table
        // fills the view. It is a third of the rasterising otherwise.
        let t_cam_w = t_w_cam.inverse();
        let table_first = taken && self.table_below_camera(t_w_cam);
        if table_first && self.table_fills_view(t_w_cam) {
            img.clear_to(TABLE_RGB, Surface::Table);
        } else if table_first {
            img.clear_to(BACKGROUND_RGB, Surface::Background);
            self.draw_table(img, &t_cam_w, Fill::Behind(TABLE_RGB));
        } else {
            img.clear();
        }
        self.triangles_drawn = 0;
        fk(&self.model, &mut self.data, q_draw);
        // Nearest first: the arm and the pen, then the sheet, then the table, so that the
        // texture is looked up only where the sheet is in view.
        for part in &self.parts {
            let t_cam_link = t_cam_w * self.t_w_br * self.data.o_m_i[part.frame].to_isometry();
            let (r, t) = (t_cam_link.rotation.to_rotation_matrix().into_inner(), t_cam_link.translation.vector);
            for (s, v) in self.scratch.iter_mut().zip(&part.vertices) {
                *s = (r * v.coords + t).cast::<f32>();
            }
            for tri in &part.triangles {
                let p = tri.map(|i| self.scratch[i as usize]);
                if p.iter().all(|p| p.z < k.near_m as f32) {
                    continue;
                }
                // Flat shading by a head light: the face's normal against the view ray.
                let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
                let c = (p[0] + p[1] + p[2]) / 3.0;
                if taken && part.cull_back_faces && n.dot(&c) > 0.0 {
                    continue;
                }
                let lambert = n.dot(&c).abs() / (n.norm() * c.norm()).max(1e-12);
                let shade = 0.35 + 0.65 * lambert;
                let rgb = part.rgb.map(|v| (v * shade).min(255.0) as u8);
                let tri = p.map(|p| Vertex { p, uv: [0.0, 0.0] });
                raster::draw_triangle(img, &k, &tri, Fill::Flat(rgb), part.surface);
                self.triangles_drawn += 1;
            }
        }
        let to_cam = |p: &Vector3<f64>| (t_cam_w * Point3::from(*p)).coords.cast::<f32>();
        let [tw, th] = self.sheet_texels;
        let uv = [[0.0, 0.0], [tw, 0.0], [tw, th], [0.0, th]];
        let sheet = self.sheet_w.map(|p| to_cam(&p));
        for [a, b, c] in [[0, 1, 2], [0, 2, 3]] {
            let tri = [a, b, c].map(|i| Vertex { p: sheet[i], uv: uv[i] });
            raster::draw_triangle(img, &k, &tri, Fill::Textured(canvas, &self.palette), Surface::Sheet);
        }
        if !table_first {
            self.draw_table(img, &t_cam_w, Fill::Flat(TABLE_RGB));
            img.fill_background(BACKGROUND_RGB);
        }
    }

    fn draw_table(&self, img: &mut Image, t_cam_w: &Isometry3<f64>, fill: Fill<'_>) {
        let table = self.table_w.map(|p| (t_cam_w * Point3::from(p)).coords.cast::<f32>());
        for [a, b, c] in [[0, 1, 2], [0, 2, 3]] {
            let tri = [a, b, c].map(|i| Vertex { p: table[i], uv: [0.0, 0.0] });
            raster::draw_triangle(img, &self.intrinsics, &tri, fill, Surface::Table);
        }
    }

    /// Whether the camera at `t_w_cam` is above the table top: then nothing in the cell (all of
    /// it above the table) can be behind the table from the camera.
    fn table_below_camera(&self, t_w_cam: &Isometry3<f64>) -> bool {
        t_w_cam.translation.vector.z > self.table_w[0].z
    }

    /// Whether the camera at `t_w_cam`, above the table top, sees nothing but it at the image's
    /// edges: the rays through the image's four corners meet the table top inside it (the table
    /// is convex, so then every pixel's ray does).
    fn table_fills_view(&self, t_w_cam: &Isometry3<f64>) -> bool {
        let k = &self.intrinsics;
        let [lo, _, hi, _] = self.table_w;
        let eye = t_w_cam.translation.vector;
        if !self.table_below_camera(t_w_cam) {
            return false;
        }
        [(0.0, 0.0), (k.width as f64, 0.0), (0.0, k.height as f64), (k.width as f64, k.height as f64)].iter().all(
            |&(x, y)| {
                let d = t_w_cam.rotation * Vector3::new((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1.0);
                if d.z >= 0.0 {
                    return false;
                }
                let p = eye + d * ((lo.z - eye.z) / d.z);
                p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y
            },
        )
    }

    /// The pen tip in the world at the drawing arm's pose of the last [`Scene::render`], m.
    pub fn pen_tip_w(&self) -> Point3<f64> {
        let t_w_flange = self.t_w_br * self.data.o_m_i[self.flange].to_isometry();
        t_w_flange * Point3::new(0.0, 0.0, self.pen_length_m)
    }

    /// What `img`, just rendered by [`Scene::render`] from `t_w_cam`, shows of the pen tip, and
    /// where the tip projects (pixels; 0 behind the camera). What the tip's pixel shows decides:
    /// the pen's cone or the sheet under it is the tip seen (from above the pen, the cone's end is
    /// what a person sees of a tip); the drawing arm or the pen's barrel hides it.
    ///
    /// Also the centroid of the drawing arm's and the barrel's pixels within a tenth of the
    /// image's width of the tip (`[0, 0]` when none is): the side the arm covers the tip from.
    pub fn pen_tip_view(&self, img: &Image, t_w_cam: &Isometry3<f64>) -> (PenTipView, [f64; 2], [f64; 2]) {
        let tip_cam = t_w_cam.inverse() * self.pen_tip_w();
        let Some((x, y)) = self.intrinsics.project(&tip_cam.coords) else {
            return (PenTipView::OutOfView, [0.0; 2], [0.0; 2]);
        };
        let arm = arm_centroid(img, x, y, img.width as f64 / 10.0);
        if !(x >= 0.0 && y >= 0.0 && (x as usize) < img.width && (y as usize) < img.height) {
            return (PenTipView::OutOfView, [x, y], arm);
        }
        let s = img.surface_at(x as usize, y as usize);
        let hidden = s == Surface::DrawingArm as u8 || s == Surface::Pen as u8;
        (if hidden { PenTipView::Hidden } else { PenTipView::Visible }, [x, y], arm)
    }
}

/// Whether [`Scene::render`] skips what cannot show (the tests draw everything to compare).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shortcuts {
    Taken,
    #[cfg_attr(not(test), allow(dead_code))]
    None,
}

/// Whether a mesh is closed and wound outward: every edge is shared by two triangles that run it
/// in opposite directions, and the volume this winding encloses is positive. Seen from outside,
/// such a mesh hides each of its faces turned away from the camera behind one turned towards it
/// (half its triangles, which need not be drawn). A mesh that is open or wound either way
/// (hand-made, or a converted scan) is drawn whole.
fn closed_and_outward(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> bool {
    // Per edge (low vertex, high vertex): how often it runs low to high, and high to low.
    let mut edges: std::collections::HashMap<(u32, u32), [u32; 2]> = std::collections::HashMap::new();
    let mut volume = 0.0;
    for t in triangles {
        for i in 0..3 {
            let (a, b) = (t[i], t[(i + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default()[(a > b) as usize] += 1;
        }
        let [p0, p1, p2] = t.map(|i| vertices[i as usize].coords);
        volume += p0.dot(&p1.cross(&p2)) / 6.0;
    }
    !triangles.is_empty() && volume > 0.0 && edges.values().all(|&n| n == [1, 1])
}

/// The centroid of the arm's and the barrel's pixels within `r` pixels of `(x, y)`; `[0, 0]`
/// without one.
fn arm_centroid(img: &Image, x: f64, y: f64, r: f64) -> [f64; 2] {
    let clamp = |v: f64, n: usize| v.clamp(0.0, n as f64) as usize;
    let (x0, x1) = (clamp(x - r, img.width), clamp(x + r + 1.0, img.width));
    let (y0, y1) = (clamp(y - r, img.height), clamp(y + r + 1.0, img.height));
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0u64);
    for row in y0..y1 {
        for col in x0..x1 {
            let s = img.surface[row * img.width + col];
            if s == Surface::DrawingArm as u8 || s == Surface::Pen as u8 {
                sx += col as f64 + 0.5;
                sy += row as f64 + 0.5;
                n += 1;
            }
        }
    }
    if n == 0 { [0.0; 2] } else { [sx / n as f64, sy / n as f64] }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixture::DrawingScene;

    fn cube(outward: bool, open: bool) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        let v = (0..8).map(|i| Point3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64)).collect();
        // Two triangles a face, counter-clockwise seen from outside.
        let mut t = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        if !outward {
            t.iter_mut().for_each(|t| t.swap(1, 2));
        }
        if open {
            t.truncate(10);
        }
        (v, t)
    }

    #[test]
    fn only_a_closed_mesh_wound_outward_has_its_back_faces_culled() {
        let (v, t) = cube(true, false);
        assert!(closed_and_outward(&v, &t));
        let (v, t) = cube(false, false);
        assert!(!closed_and_outward(&v, &t), "wound inward");
        let (v, t) = cube(true, true);
        assert!(!closed_and_outward(&v, &t), "a face missing");
        let (v, mut t) = cube(true, false);
        t[3].swap(1, 2);
        assert!(!closed_and_outward(&v, &t), "one triangle the wrong way round");
    }

    #[test]
    fn the_shortcuts_draw_the_picture_drawing_everything_draws() {
        let cfg = Config::load(&Config::default_path()).unwrap();
        let fixture = DrawingScene::new(&cfg, 6).unwrap();
        let (w, h) = (320, 180);
        let k = Intrinsics::from_fov(w, h, cfg.scene.camera.fov_deg);
        let mut scene = Scene::new(&cfg, k, fixture.t_w_paper, fixture.canvas_size).unwrap();
        assert!(scene.parts.iter().filter(|p| p.surface == Surface::DrawingArm).all(|p| p.cull_back_faces));
        let (mut fast, mut full) = (Image::new(w, h), Image::new(w, h));
        let q0 = cfg.scene.camera_arm.q_start;
        let (mut differ, mut total, mut fills) = (0usize, 0usize, 0usize);
        // From the camera's start pose, turned, and tipped up to the horizon (the table then
        // does not fill the view: the table painted behind, not copied).
        for (j, d) in [(0usize, 0.0), (0, 0.3), (1, 0.3), (3, -0.3), (5, 0.4), (5, -1.2)] {
            let mut q = q0;
            q[j] += d;
            let t = scene.camera_pose(&q);
            assert!(scene.table_below_camera(&t));
            fills += scene.table_fills_view(&t) as usize;
            for p in &fixture.poses {
                scene.render_as(&mut fast, p, &t, &fixture.canvas, Shortcuts::Taken);
                let drawn = scene.triangles_drawn;
                scene.render_as(&mut full, p, &t, &fixture.canvas, Shortcuts::None);
                assert!(drawn < scene.triangles_drawn * 3 / 4, "{drawn} of {} triangles", scene.triangles_drawn);
                for i in 0..w * h {
                    total += 1;
                    differ += (fast.surface[i] != full.surface[i]
                        || fast.rgb[3 * i..3 * i + 3] != full.rgb[3 * i..3 * i + 3])
                        as usize;
                }
            }
        }
        assert!((1..6).contains(&fills), "{fills} of 6 camera poses with the table filling the view");
        // Edge-on faces at a silhouette may cover a pixel centre or not by rounding.
        assert!(differ * 10_000 <= total, "{differ} of {total} pixels differ");
    }
}
