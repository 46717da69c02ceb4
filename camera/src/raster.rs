//! A z-buffer triangle rasteriser for one pinhole camera, in software (no GPU).
//!
//! Hand-written rather than taken from a crate: `euc` was measured at 22-27 ms for a 720p frame
//! with one full-screen textured quad, and a camera frame has 33 ms for rendering, encoding and
//! everything else on a shared core. What makes this one fast enough: triangles are filled span by
//! span (each row's span solved from the three edge equations, so no pixel outside a triangle is
//! tested), attributes step by one addition per pixel, depth is `1/z` (affine in screen space),
//! and the sheet's texture coordinates are perspective-correct with one division per pixel, read
//! from the texture's mip level of the sheet's size on screen ([`Mipmap`]: at 720p the full-size
//! canvas spends most of the sheet's time waiting on memory, and speckles thin lines).
//!
//! Frames: the camera's optical frame (x right, y down, z forward), pixel (0, 0) at the image's
//! top left, pixel centres at half-integers.

use nalgebra::Vector3;

/// What a pixel shows (the [`Image::surface`] buffer), for tests and image measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Surface {
    /// Nothing (beyond the table).
    Background = 0,
    /// The table top.
    Table = 1,
    /// The sheet of paper.
    Sheet = 2,
    /// A link of the drawing arm.
    DrawingArm = 3,
    /// The pen's barrel.
    Pen = 4,
    /// The pen's cone, up to its tip.
    PenTip = 5,
}

/// A pinhole camera: focal lengths and principal point in pixels, the image size, the near plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Nothing nearer than this is drawn, m.
    pub near_m: f64,
}

impl Intrinsics {
    /// A camera of `width` x `height` pixels whose image spans `fov_deg` (horizontal, vertical),
    /// principal point at the centre.
    pub fn from_fov(width: usize, height: usize, fov_deg: [f64; 2]) -> Self {
        let [fx, fy] = avatar_core::config::CameraConfig::focal_px([width, height], fov_deg);
        Self { width, height, fx, fy, cx: 0.5 * width as f64, cy: 0.5 * height as f64, near_m: 0.02 }
    }

    /// The pixel (x, y, continuous) of a point in the optical frame, if it is in front of the
    /// near plane.
    pub fn project(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        (p.z > self.near_m).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }
}

/// A rendered image: RGB pixels, the depth buffer (`1/z`, 0 where nothing was drawn) and what
/// each pixel shows. Sized once; rendering allocates nothing.
#[derive(Debug, Clone)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    /// Row-major, 3 bytes a pixel.
    pub rgb: Vec<u8>,
    /// `1/z` of the nearest surface drawn, 1/m (0 where nothing was, or only a surface painted
    /// by [`Image::clear_to`]).
    pub inv_z: Vec<f32>,
    /// [`Surface`] as u8.
    pub surface: Vec<u8>,
}

impl Image {
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        Self { width, height, rgb: vec![0; 3 * n], inv_z: vec![0.0; n], surface: vec![0; n] }
    }

    /// Clears depth and surfaces (the colour is written wherever something is drawn, and by
    /// [`Image::fill_background`] everywhere else).
    pub fn clear(&mut self) {
        self.inv_z.fill(0.0);
        self.surface.fill(Surface::Background as u8);
    }

    /// Clears depth, and paints every pixel `rgb` as `surface`: for a surface that fills the
    /// view from behind everything drawn after it (a table seen from above), which then costs a
    /// copy per row instead of a rasterised pass. Its depth stays 0, so everything drawn wins.
    pub fn clear_to(&mut self, rgb: [u8; 3], surface: Surface) {
        self.inv_z.fill(0.0);
        self.surface.fill(surface as u8);
        let row = 3 * self.width;
        let (first, rest) = self.rgb.split_at_mut(row);
        for px in first.chunks_exact_mut(3) {
            px.copy_from_slice(&rgb);
        }
        for r in rest.chunks_exact_mut(row) {
            r.copy_from_slice(first);
        }
    }

    /// Colours every pixel nothing was drawn on.
    pub fn fill_background(&mut self, rgb: [u8; 3]) {
        for (i, s) in self.surface.iter().enumerate() {
            if *s == Surface::Background as u8 {
                self.rgb[3 * i..3 * i + 3].copy_from_slice(&rgb);
            }
        }
    }

    /// What pixel (x, y) shows.
    pub fn surface_at(&self, x: usize, y: usize) -> u8 {
        self.surface[y * self.width + x]
    }
}

/// A vertex in the optical frame with texture coordinates (texels; unused by flat triangles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vertex {
    pub p: Vector3<f32>,
    pub uv: [f32; 2],
}

/// A greyscale texture (0 black, 255 white) and its mip levels: level 0 is the texture, and each
/// level after it is half the size of the one before (rounded up), a texel the mean of the (up to
/// four) texels it covers. A textured triangle samples the level whose texels come nearest a
/// pixel's size without being larger, so a sheet seen from afar is neither speckled (aliased) nor
/// slow: the nearest texels of a full-size texture lie rows apart for neighbouring pixels, and the
/// rasteriser then waits on memory for most of them.
///
/// Each level is stored in tiles of 8 x 8 texels, a cache line each: a sheet turned on screen walks
/// its texture across rows, and row-major texels would put nearly every pixel on a line of its own.
///
/// Sized once; [`Mipmap::set`] keeps the levels up to date in O(levels) for every texel written.
#[derive(Debug, Clone)]
pub struct Mipmap {
    levels: Vec<Level>,
}

#[derive(Debug, Clone)]
struct Level {
    width: usize,
    height: usize,
    /// Tiles across.
    tiles: usize,
    texels: Vec<u8>,
}

/// A tile's side, texels.
const TILE: usize = 8;

impl Level {
    fn new(width: usize, height: usize, value: u8) -> Self {
        let tiles = width.div_ceil(TILE);
        Self { width, height, tiles, texels: vec![value; tiles * height.div_ceil(TILE) * TILE * TILE] }
    }

    /// Where texel (x, y) is stored.
    #[inline(always)]
    fn index(&self, x: usize, y: usize) -> usize {
        ((y / TILE * self.tiles + x / TILE) * TILE + y % TILE) * TILE + x % TILE
    }
}

impl Mipmap {
    /// A `width` x `height` texture of one `value`, with its levels down to one texel.
    pub fn new(width: usize, height: usize, value: u8) -> Self {
        assert!(width > 0 && height > 0, "a texture of {width} x {height} texels");
        let mut levels = vec![Level::new(width, height, value)];
        while let Some(l) = levels.last().filter(|l| l.width > 1 || l.height > 1) {
            let (w, h) = (l.width.div_ceil(2), l.height.div_ceil(2));
            levels.push(Level::new(w, h, value));
        }
        Self { levels }
    }

    /// Level 0's size, texels.
    pub fn width(&self) -> usize {
        self.levels[0].width
    }

    pub fn height(&self) -> usize {
        self.levels[0].height
    }

    /// How many levels there are (level 0 included).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// Texel (x, y) of level `level`.
    pub fn at(&self, level: usize, x: usize, y: usize) -> u8 {
        let l = &self.levels[level];
        l.texels[l.index(x, y)]
    }

    /// Sets level 0's texel (x, y) to `value` and mends the levels above it.
    pub fn set(&mut self, x: usize, y: usize, value: u8) {
        let l0 = &mut self.levels[0];
        let i = l0.index(x, y);
        if l0.texels[i] == value {
            return;
        }
        l0.texels[i] = value;
        let (mut x, mut y) = (x, y);
        for n in 1..self.levels.len() {
            (x, y) = (x / 2, y / 2);
            if !self.mend(n, x, y) {
                break;
            }
        }
    }

    /// Takes over level 0 from `texels` (row-major, of level 0's size) and rebuilds the levels
    /// above.
    pub fn load(&mut self, texels: &[u8]) {
        let l0 = &mut self.levels[0];
        assert_eq!(texels.len(), l0.width * l0.height, "a texture of {} x {} texels", l0.width, l0.height);
        for (y, row) in texels.chunks_exact(l0.width).enumerate() {
            for (x, &t) in row.iter().enumerate() {
                let i = l0.index(x, y);
                l0.texels[i] = t;
            }
        }
        for n in 1..self.levels.len() {
            let (w, h) = (self.levels[n].width, self.levels[n].height);
            for y in 0..h {
                for x in 0..w {
                    self.mend(n, x, y);
                }
            }
        }
    }

    /// Texel (x, y) of level `n` as the mean of the texels below it; whether it changed.
    fn mend(&mut self, n: usize, x: usize, y: usize) -> bool {
        let (below, this) = self.levels.split_at_mut(n);
        let (b, l) = (&below[n - 1], &mut this[0]);
        let (mut sum, mut count) = (0u32, 0u32);
        for yy in 2 * y..(2 * y + 2).min(b.height) {
            for xx in 2 * x..(2 * x + 2).min(b.width) {
                sum += b.texels[b.index(xx, yy)] as u32;
                count += 1;
            }
        }
        let mean = ((sum + count / 2) / count) as u8;
        let i = l.index(x, y);
        let t = &mut l.texels[i];
        let changed = *t != mean;
        *t = mean;
        changed
    }
}

/// How a triangle is filled.
#[derive(Debug, Clone, Copy)]
pub enum Fill<'a> {
    /// One colour.
    Flat([u8; 3]),
    /// One colour under everything: no depth test, and the depth is left as it is (0 after
    /// [`Image::clear_to`]), so whatever is drawn after it wins. For a surface known to lie behind
    /// all else (the table, seen from above).
    Behind([u8; 3]),
    /// Nearest texel of a texture's level (the one of the triangle's texel size on screen),
    /// perspective-correct, through a palette of its 256 values. Texture coordinates are level
    /// 0's texels.
    Textured(&'a Mipmap, &'a [[u8; 3]; 256]),
}

/// The 256 colours of a texture's values, `dark` to `light`.
pub fn palette(dark: [u8; 3], light: [u8; 3]) -> [[u8; 3]; 256] {
    std::array::from_fn(|v| {
        std::array::from_fn(|c| (dark[c] as f32 + (light[c] as f32 - dark[c] as f32) * v as f32 / 255.0).round() as u8)
    })
}

/// A vertex projected to the screen: pixel position and the attributes that are affine there.
#[derive(Debug, Clone, Copy)]
struct Screen {
    x: f32,
    y: f32,
    /// 1/z, u/z, v/z.
    a: [f32; 3],
}

/// Draws triangle `tri` (optical frame) into `img` with depth test, as `surface`. Parts nearer
/// than the near plane are clipped away; either winding is drawn.
pub fn draw_triangle(img: &mut Image, k: &Intrinsics, tri: &[Vertex; 3], fill: Fill<'_>, surface: Surface) {
    let near = k.near_m as f32;
    let inside = tri.iter().filter(|v| v.p.z >= near).count();
    match inside {
        0 => {}
        3 => raster(img, k, [tri[0], tri[1], tri[2]], fill, surface),
        _ => {
            // Sutherland-Hodgman against z = near: at most four vertices, two triangles.
            let mut poly = [tri[0]; 4];
            let mut n = 0;
            for i in 0..3 {
                let (a, b) = (tri[i], tri[(i + 1) % 3]);
                if a.p.z >= near {
                    poly[n] = a;
                    n += 1;
                }
                if (a.p.z >= near) != (b.p.z >= near) {
                    let t = (near - a.p.z) / (b.p.z - a.p.z);
                    poly[n] = Vertex {
                        p: a.p + (b.p - a.p) * t,
                        uv: [a.uv[0] + (b.uv[0] - a.uv[0]) * t, a.uv[1] + (b.uv[1] - a.uv[1]) * t],
                    };
                    n += 1;
                }
            }
            for i in 1..n - 1 {
                raster(img, k, [poly[0], poly[i], poly[i + 1]], fill, surface);
            }
        }
    }
}

fn raster(img: &mut Image, k: &Intrinsics, v: [Vertex; 3], fill: Fill<'_>, surface: Surface) {
    let s = v.map(|v| {
        let iz = 1.0 / v.p.z;
        Screen {
            x: (k.fx as f32) * v.p.x * iz + k.cx as f32,
            y: (k.fy as f32) * v.p.y * iz + k.cy as f32,
            a: [iz, v.uv[0] * iz, v.uv[1] * iz],
        }
    });
    // Twice the signed area; orient counter-clockwise in pixel coordinates (y down).
    let area = (s[1].x - s[0].x) * (s[2].y - s[0].y) - (s[2].x - s[0].x) * (s[1].y - s[0].y);
    // (NaN areas, from degenerate input, fail the comparison and are dropped too.)
    if area.abs().partial_cmp(&1e-12) != Some(std::cmp::Ordering::Greater) {
        return;
    }
    let mut s = if area > 0.0 { s } else { [s[0], s[2], s[1]] };
    let area = area.abs();
    let paint = match fill {
        Fill::Flat(c) => Paint::Flat(c),
        Fill::Behind(c) => Paint::Behind(c),
        Fill::Textured(m, pal) => {
            // Texels (level 0) a pixel covers on average; the level of that size, its texture
            // coordinates scaled down to it.
            let (d1, d2) = (
                [v[1].uv[0] - v[0].uv[0], v[1].uv[1] - v[0].uv[1]],
                [v[2].uv[0] - v[0].uv[0], v[2].uv[1] - v[0].uv[1]],
            );
            let texels_per_pixel = (d1[0] * d2[1] - d2[0] * d1[1]).abs() / area;
            let mut level = 0;
            while level + 1 < m.levels.len() && 4f32.powi(level as i32 + 1) <= texels_per_pixel {
                level += 1;
            }
            let scale = 1.0 / (1u32 << level) as f32;
            for p in &mut s {
                p.a[1] *= scale;
                p.a[2] *= scale;
            }
            Paint::Textured(&m.levels[level], pal)
        }
    };
    // Edge i runs from s[i] to s[i+1]; inside where e_i(x, y) = A x + B y + C >= 0.
    let edge = |a: Screen, b: Screen| {
        let (ea, eb) = (-(b.y - a.y), b.x - a.x);
        (ea, eb, -(ea * a.x + eb * a.y))
    };
    let edges = [edge(s[0], s[1]), edge(s[1], s[2]), edge(s[2], s[0])];
    // Attribute planes: a(x, y) = a0 + ax x + ay y, from the barycentric weights.
    let mut grad = [[0.0f32; 3]; 3]; // [attribute][0: constant, 1: x, 2: y]
    for (j, g) in grad.iter_mut().enumerate() {
        // Weight of vertex i is e_{i+1}(x, y) / area (the edge opposite vertex i).
        for i in 0..3 {
            let (ea, eb, ec) = edges[(i + 1) % 3];
            let w = s[i].a[j] / area;
            g[0] += ec * w;
            g[1] += ea * w;
            g[2] += eb * w;
        }
    }
    let (w, h) = (img.width as i64, img.height as i64);
    let y_min = s.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
    let y_max = s.iter().map(|p| p.y).fold(f32::NEG_INFINITY, f32::max);
    let x_min = s.iter().map(|p| p.x).fold(f32::INFINITY, f32::min);
    let x_max = s.iter().map(|p| p.x).fold(f32::NEG_INFINITY, f32::max);
    let row0 = ((y_min - 0.5).ceil() as i64).max(0);
    let row1 = ((y_max - 0.5).floor() as i64).min(h - 1);
    let col_lo = ((x_min - 0.5).ceil() as i64).max(0);
    let col_hi = ((x_max - 0.5).floor() as i64).min(w - 1);
    for row in row0..=row1 {
        let yc = row as f32 + 0.5;
        // The span of pixel centres inside all three edges.
        let (mut lo, mut hi) = (col_lo as f32, col_hi as f32);
        for &(ea, eb, ec) in &edges {
            let c = eb * yc + ec;
            if ea > 0.0 {
                lo = lo.max((-c / ea - 0.5).ceil());
            } else if ea < 0.0 {
                hi = hi.min((-c / ea - 0.5).floor());
            } else if c < 0.0 {
                hi = -1.0;
            }
        }
        if hi < lo {
            continue;
        }
        let (c0, c1) = (lo as usize, hi as usize);
        let xc = c0 as f32 + 0.5;
        let at = |g: &[f32; 3]| g[0] + g[1] * xc + g[2] * yc;
        let base = row as usize * img.width;
        span(img, base + c0, base + c1 + 1, [at(&grad[0]), at(&grad[1]), at(&grad[2])], grad, paint, surface);
    }
}

/// A [`Fill`] as one triangle is drawn: a texture's level chosen.
#[derive(Clone, Copy)]
enum Paint<'a> {
    Flat([u8; 3]),
    Behind([u8; 3]),
    Textured(&'a Level, &'a [[u8; 3]; 256]),
}

#[inline(always)]
fn span(
    img: &mut Image,
    start: usize,
    end: usize,
    mut a: [f32; 3],
    grad: [[f32; 3]; 3],
    paint: Paint<'_>,
    surface: Surface,
) {
    let da = [grad[0][1], grad[1][1], grad[2][1]];
    let inv_z = &mut img.inv_z[start..end];
    let surf = &mut img.surface[start..end];
    let rgb = &mut img.rgb[3 * start..3 * end];
    match paint {
        Paint::Flat(c) => {
            for i in 0..inv_z.len() {
                if a[0] > inv_z[i] {
                    inv_z[i] = a[0];
                    surf[i] = surface as u8;
                    rgb[3 * i..3 * i + 3].copy_from_slice(&c);
                }
                a[0] += da[0];
            }
        }
        Paint::Behind(c) => {
            surf.fill(surface as u8);
            for px in rgb.chunks_exact_mut(3) {
                px.copy_from_slice(&c);
            }
        }
        Paint::Textured(t, pal) => {
            let (tw, th) = (t.width as i32 - 1, t.height as i32 - 1);
            for i in 0..inv_z.len() {
                if a[0] > inv_z[i] {
                    inv_z[i] = a[0];
                    surf[i] = surface as u8;
                    let z = 1.0 / a[0];
                    let u = ((a[1] * z) as i32).clamp(0, tw) as usize;
                    let v = ((a[2] * z) as i32).clamp(0, th) as usize;
                    rgb[3 * i..3 * i + 3].copy_from_slice(&pal[t.texels[t.index(u, v)] as usize]);
                }
                a[0] += da[0];
                a[1] += da[1];
                a[2] += da[2];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 64 x 48 pixels spanning x and y in -1..1 at z = 1.
    fn k() -> Intrinsics {
        Intrinsics::from_fov(64, 48, [90.0, 90.0])
    }

    fn v(x: f32, y: f32, z: f32) -> Vertex {
        Vertex { p: Vector3::new(x, y, z), uv: [0.0, 0.0] }
    }

    #[test]
    fn a_triangle_covers_the_pixels_inside_it_in_either_winding() {
        for tri in [
            [v(-1.0, -1.0, 1.0), v(1.0, -1.0, 1.0), v(-1.0, 1.0, 1.0)],
            [v(-1.0, -1.0, 1.0), v(-1.0, 1.0, 1.0), v(1.0, -1.0, 1.0)],
        ] {
            let mut img = Image::new(64, 48);
            img.clear();
            draw_triangle(&mut img, &k(), &tri, Fill::Flat([255, 0, 0]), Surface::Pen);
            let covered = img.surface.iter().filter(|s| **s == Surface::Pen as u8).count();
            // Half of the 2 x 2 square at z = 1, which spans the whole image; the pixel centres
            // on the diagonal count once.
            let expected = 64.0 * 48.0 * 0.5;
            assert!((covered as f64 - expected).abs() <= 48.0, "{covered} vs {expected}");
            assert_eq!(img.surface_at(2, 2), Surface::Pen as u8);
            assert_eq!(img.surface_at(62, 46), Surface::Background as u8);
        }
    }

    #[test]
    fn the_nearer_surface_wins_whatever_the_order() {
        let near = [v(-1.0, -1.0, 1.0), v(1.0, -1.0, 1.0), v(0.0, 1.0, 1.0)];
        let far = [v(-4.0, -4.0, 2.0), v(4.0, -4.0, 2.0), v(0.0, 4.0, 2.0)];
        for order in [[near, far], [far, near]] {
            let mut img = Image::new(64, 48);
            img.clear();
            for (i, t) in order.iter().enumerate() {
                let s = if t[0].p.z == 1.0 { Surface::Pen } else { Surface::Table };
                draw_triangle(&mut img, &k(), t, Fill::Flat([i as u8, 0, 0]), s);
            }
            assert_eq!(img.surface_at(32, 24), Surface::Pen as u8);
        }
    }

    #[test]
    fn a_triangle_through_the_near_plane_is_clipped_not_lost() {
        let mut img = Image::new(64, 48);
        img.clear();
        // A floor under the camera from behind it to 5 m ahead.
        let floor = [v(-3.0, 0.5, -1.0), v(3.0, 0.5, -1.0), v(0.0, 0.5, 5.0)];
        draw_triangle(&mut img, &k(), &floor, Fill::Flat([9, 9, 9]), Surface::Table);
        assert_eq!(img.surface_at(32, 40), Surface::Table as u8, "the floor below the centre");
        assert_eq!(img.surface_at(32, 10), Surface::Background as u8, "nothing above the horizon");
    }

    #[test]
    fn texture_coordinates_are_perspective_correct() {
        // A floor quad receding from z = 1 to z = 3 with v running 0..2 (two texel rows): the
        // boundary between the rows lies where the floor is at its middle in depth (z = 2), not
        // half-way down the screen.
        let mut t = Mipmap::new(1, 2, 255);
        t.set(0, 0, 0);
        let pal = palette([0; 3], [255; 3]);
        let mut img = Image::new(64, 48);
        img.clear();
        let q = |x: f32, z: f32, vv: f32| Vertex { p: Vector3::new(x, 0.5, z), uv: [0.5, vv] };
        let (a, b, c, d) = (q(-2.0, 1.0, 0.0), q(2.0, 1.0, 0.0), q(2.0, 3.0, 2.0), q(-2.0, 3.0, 2.0));
        for tri in [[a, b, c], [a, c, d]] {
            draw_triangle(&mut img, &k(), &tri, Fill::Textured(&t, &pal), Surface::Sheet);
        }
        let kk = k();
        let row_at = |z: f64| (kk.fy * 0.5 / z + kk.cy) as usize;
        let px = |row: usize| img.rgb[3 * (row * 64 + 32)];
        assert_eq!(px(row_at(1.8)), 0, "texel row 0 up to z = 2 (screen-affine v would be 1.33 here)");
        assert_eq!(px(row_at(2.5)), 255, "far half is texel row 1");
    }

    #[test]
    fn the_mip_levels_stay_the_means_of_the_texels_under_them() {
        let (w, h) = (37, 20);
        let mut m = Mipmap::new(w, h, 255);
        assert_eq!(m.levels(), 7, "37 x 20, 19 x 10, 10 x 5, 5 x 3, 3 x 2, 2 x 1, 1 x 1");
        let mut base = vec![255u8; w * h];
        for k in 0..300usize {
            let (x, y, v) = ((k * 7) % w, (k * 13) % h, ((k * 31) % 256) as u8);
            m.set(x, y, v);
            base[y * w + x] = v;
        }
        let mut rebuilt = Mipmap::new(w, h, 0);
        rebuilt.load(&base);
        for (i, &b) in base.iter().enumerate() {
            assert_eq!(m.at(0, i % w, i / w), b);
        }
        for l in 0..m.levels() {
            let (lw, lh) = (m.levels[l].width, m.levels[l].height);
            for (x, y) in (0..lh).flat_map(|y| (0..lw).map(move |x| (x, y))) {
                assert_eq!(m.at(l, x, y), rebuilt.at(l, x, y), "level {l}, texel ({x}, {y})");
            }
        }
        // An odd edge: the last column of level 1 is the mean of level 0's last column alone.
        let col = |y: usize| base[y * w + 36] as u32;
        assert_eq!(m.at(1, 18, 0) as u32, (col(0) + col(1)).div_ceil(2));
    }

    #[test]
    fn a_texture_seen_from_afar_is_sampled_from_its_coarser_level() {
        // A checkerboard of single texels, 4 x 4 texels to a pixel: from level 0 every pixel
        // would be black or white by where its centre falls (aliasing); from level 2 it is grey.
        let n = 256;
        let mut t = Mipmap::new(n, n, 255);
        for y in 0..n {
            for x in (y % 2..n).step_by(2) {
                t.set(x, y, 0);
            }
        }
        let pal = palette([0; 3], [255; 3]);
        let mut img = Image::new(64, 48);
        img.clear();
        // The square x, y in -1..1 at z = 1 spans the image's 64 x 48 pixels: 4 x 5.3 texels a
        // pixel.
        let q = |x: f32, y: f32, u: f32, v: f32| Vertex { p: Vector3::new(x, y, 1.0), uv: [u, v] };
        let (a, b, c, d) =
            (q(-1.0, -1.0, 0.0, 0.0), q(1.0, -1.0, 256.0, 0.0), q(1.0, 1.0, 256.0, 256.0), q(-1.0, 1.0, 0.0, 256.0));
        for tri in [[a, b, c], [a, c, d]] {
            draw_triangle(&mut img, &k(), &tri, Fill::Textured(&t, &pal), Surface::Sheet);
        }
        for px in img.rgb.chunks(3) {
            assert!((100..=155).contains(&px[0]), "a pixel of {} (grey expected)", px[0]);
        }
    }
}
