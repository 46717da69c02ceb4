//! Triangle meshes for URDF collision geometry.
//!
//! [`load_mesh`] reads the two mesh formats that URDF `<collision>` elements commonly reference,
//! STL (binary and ASCII) and Wavefront OBJ, into a [`TriMesh`]. The URDF primitives `<box>`,
//! `<cylinder>` and `<sphere>` become the same representation through [`TriMesh::cuboid`],
//! [`TriMesh::cylinder`] and [`TriMesh::sphere`], so collision and ray-casting code has to handle
//! only one kind of geometry.
//!
//! The module depends only on `std` and `nalgebra`.

use std::collections::HashMap;
use std::error::Error;
use std::f64::consts::{PI, TAU};
use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};

/// An indexed triangle mesh.
///
/// Units: metres once the URDF `<mesh scale="...">` has been applied with [`TriMesh::scaled`].
/// A mesh file itself carries no unit; URDF meshes are authored in metres by convention, and
/// files drawn in millimetres rely on `scale="0.001 0.001 0.001"`.
///
/// Frame: the mesh file's own frame (for the primitive constructors, the URDF primitive's frame).
/// The URDF `<collision><origin>` still has to be applied to express the mesh in the link frame.
///
/// Winding: triangles are counter-clockwise seen from outside, so `(b - a) × (c - a)` points
/// outward. The constructors here guarantee that and produce closed meshes; meshes read from
/// files are the way their authors wrote them, which [`TriMesh::is_closed`] and
/// [`TriMesh::signed_volume`] can check.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as indices into [`TriMesh::vertices`], counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// The mesh with every vertex multiplied component-wise by `s`, as URDF's
    /// `<mesh scale="sx sy sz">` does.
    ///
    /// A scale with an odd number of negative components mirrors the mesh; the triangles are then
    /// re-wound so they still face outward. A zero component flattens the mesh.
    pub fn scaled(&self, s: Vector3<f64>) -> TriMesh {
        let vertices = self.vertices.iter().map(|p| Point3::from(p.coords.component_mul(&s))).collect();
        let mirrored = s.x * s.y * s.z < 0.0;
        let triangles = self.triangles.iter().map(|&[a, b, c]| if mirrored { [a, c, b] } else { [a, b, c] }).collect();
        TriMesh { vertices, triangles }
    }

    /// The axis-aligned bounding box `(min, max)` of the vertices.
    ///
    /// For a mesh without vertices this is the empty box `(+inf, -inf)` in every component.
    /// Meshes returned by [`load_mesh`] and the constructors are never empty.
    pub fn aabb(&self) -> (Point3<f64>, Point3<f64>) {
        let mut min = Point3::from(Vector3::repeat(f64::INFINITY));
        let mut max = Point3::from(Vector3::repeat(f64::NEG_INFINITY));
        for p in &self.vertices {
            min = min.inf(p);
            max = max.sup(p);
        }
        (min, max)
    }

    /// The three corners of triangle `i`.
    ///
    /// # Panics
    /// If `i` is out of range or the triangle refers to a vertex that does not exist.
    pub fn triangle(&self, i: usize) -> [Point3<f64>; 3] {
        self.triangles[i].map(|v| self.vertices[v as usize])
    }

    /// The enclosed volume by the divergence theorem, `Σ a · (b × c) / 6` over the triangles.
    ///
    /// Positive for a closed mesh whose triangles face outward, negative if they all face inward;
    /// meaningless for an open mesh. Overlapping closed parts (a union of separate shells) count
    /// their overlap once per shell.
    pub fn signed_volume(&self) -> f64 {
        (0..self.triangles.len())
            .map(|i| {
                let [a, b, c] = self.triangle(i);
                a.coords.dot(&b.coords.cross(&c.coords))
            })
            .sum::<f64>()
            / 6.0
    }

    /// Whether the mesh is closed and consistently oriented: every edge is shared by exactly two
    /// triangles, which traverse it in opposite directions.
    pub fn is_closed(&self) -> bool {
        let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
        for &[a, b, c] in &self.triangles {
            for edge in [(a, b), (b, c), (c, a)] {
                *directed.entry(edge).or_insert(0) += 1;
            }
        }
        !directed.is_empty() && directed.iter().all(|(&(a, b), &n)| n == 1 && directed.get(&(b, a)) == Some(&1))
    }

    /// A box centred at the origin with the given half extents, as URDF's `<box size="...">` with
    /// `size = 2 * half_extents`: 8 vertices, 12 triangles.
    pub fn cuboid(half_extents: Vector3<f64>) -> TriMesh {
        let h = half_extents;
        // Vertex i has the sign of x from bit 0, of y from bit 1 and of z from bit 2.
        let vertices = (0..8)
            .map(|i| {
                let sign = |bit: u32| if i & (1 << bit) == 0 { -1.0 } else { 1.0 };
                Point3::new(sign(0) * h.x, sign(1) * h.y, sign(2) * h.z)
            })
            .collect();
        let faces: [[[u32; 3]; 2]; 6] = [
            [[0, 4, 6], [0, 6, 2]], // -x
            [[1, 3, 7], [1, 7, 5]], // +x
            [[0, 1, 5], [0, 5, 4]], // -y
            [[2, 6, 7], [2, 7, 3]], // +y
            [[0, 2, 3], [0, 3, 1]], // -z
            [[4, 5, 7], [4, 7, 6]], // +z
        ];
        let triangles = faces.as_flattened().to_vec();
        TriMesh { vertices, triangles }
    }

    /// A cylinder along z, centred at the origin, as URDF's `<cylinder radius length>`: a prism
    /// over a regular `segments`-gon inscribed in the circle, with its caps at `z = ±length / 2`.
    ///
    /// `segments` below 3 is raised to 3. The result has `2 + 2 * segments` vertices and
    /// `4 * segments` triangles.
    ///
    /// # Panics
    /// If the vertex count does not fit in `u32`.
    pub fn cylinder(radius: f64, length: f64, segments: usize) -> TriMesh {
        let n = segments.max(3);
        let half = length / 2.0;
        let mut vertices = Vec::with_capacity(2 + 2 * n);
        vertices.push(Point3::new(0.0, 0.0, -half));
        vertices.push(Point3::new(0.0, 0.0, half));
        for z in [-half, half] {
            vertices.extend(ring(radius, z, n));
        }
        let bottom = |j: usize| index(2 + j % n);
        let top = |j: usize| index(2 + n + j % n);
        let mut triangles = Vec::with_capacity(4 * n);
        for j in 0..n {
            triangles.push([0, bottom(j + 1), bottom(j)]);
            triangles.push([1, top(j), top(j + 1)]);
            triangles.push([bottom(j), bottom(j + 1), top(j + 1)]);
            triangles.push([bottom(j), top(j + 1), top(j)]);
        }
        TriMesh { vertices, triangles }
    }

    /// A sphere centred at the origin, as URDF's `<sphere radius>`: a UV sphere with poles on the
    /// z axis, `rings` latitude bands from pole to pole and `segments` vertices around each
    /// parallel, every vertex on the sphere (so the mesh is slightly inside it).
    ///
    /// `rings` below 2 is raised to 2 and `segments` below 3 to 3. The result has
    /// `2 + (rings - 1) * segments` vertices and `2 * segments * (rings - 1)` triangles.
    ///
    /// # Panics
    /// If the vertex count does not fit in `u32`.
    pub fn sphere(radius: f64, rings: usize, segments: usize) -> TriMesh {
        let m = rings.max(2);
        let n = segments.max(3);
        let mut vertices = Vec::with_capacity(2 + (m - 1) * n);
        vertices.push(Point3::new(0.0, 0.0, radius));
        for k in 1..m {
            let polar = PI * k as f64 / m as f64;
            vertices.extend(ring(radius * polar.sin(), radius * polar.cos(), n));
        }
        let south = index(vertices.len());
        vertices.push(Point3::new(0.0, 0.0, -radius));
        // Vertex j of parallel k (1 = nearest the north pole).
        let at = |k: usize, j: usize| index(1 + (k - 1) * n + j % n);
        let mut triangles = Vec::with_capacity(2 * n * (m - 1));
        for j in 0..n {
            triangles.push([0, at(1, j), at(1, j + 1)]);
            for k in 1..m - 1 {
                triangles.push([at(k, j), at(k + 1, j), at(k + 1, j + 1)]);
                triangles.push([at(k, j), at(k + 1, j + 1), at(k, j + 1)]);
            }
            triangles.push([south, at(m - 1, j + 1), at(m - 1, j)]);
        }
        TriMesh { vertices, triangles }
    }
}

/// `n` points on the circle of radius `r` at height `z`, counter-clockwise seen from +z, the
/// first on +x.
fn ring(r: f64, z: f64, n: usize) -> impl Iterator<Item = Point3<f64>> {
    (0..n).map(move |j| {
        let theta = TAU * j as f64 / n as f64;
        Point3::new(r * theta.cos(), r * theta.sin(), z)
    })
}

/// A vertex index of a generated primitive.
fn index(i: usize) -> u32 {
    u32::try_from(i).expect("primitive mesh has more than 2^32 vertices")
}

/// Why a mesh file could not be read.
#[derive(Debug)]
pub enum MeshError {
    /// The file could not be read from disk.
    Io {
        /// The mesh file.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// The file's extension is neither `.stl` nor `.obj` (in any letter case).
    UnsupportedFormat {
        /// The mesh file.
        path: PathBuf,
        /// The extension as written, without the dot; empty if the file name has none.
        extension: String,
    },
    /// A line of an ASCII STL or OBJ file is malformed.
    Parse {
        /// The mesh file.
        path: PathBuf,
        /// The 1-based line number (the first line of a `\`-continued OBJ statement).
        line: usize,
        /// What is wrong with the line.
        reason: String,
    },
    /// The file is not ASCII STL and its size does not match the binary STL layout: an 80-byte
    /// header, a little-endian `u32` triangle count `n`, then 50 bytes per triangle, 84 + 50 n
    /// bytes in all. Covers truncated files and files with trailing bytes.
    TruncatedStl {
        /// The mesh file.
        path: PathBuf,
        /// The size in bytes the header's triangle count calls for (84 when the file is too
        /// short to hold the count).
        expected: u64,
        /// The file's actual size in bytes.
        actual: u64,
    },
    /// A binary STL triangle has a NaN or infinite coordinate.
    NonFiniteStl {
        /// The mesh file.
        path: PathBuf,
        /// The 0-based index of the triangle in the file.
        triangle: u64,
    },
    /// An OBJ face refers to a vertex that does not exist (index 0, beyond the last vertex, or
    /// a relative index reaching before the first vertex).
    IndexOutOfRange {
        /// The mesh file.
        path: PathBuf,
        /// The 1-based line number of the face.
        line: usize,
        /// The index as written in the file (1-based, or negative for relative indices).
        index: i64,
        /// How many vertices the index could refer to: all of the file's vertices for a
        /// positive index, those defined before the face for a relative one.
        vertex_count: usize,
    },
    /// The mesh has more vertices than a `u32` index can address.
    TooManyVertices {
        /// The mesh file.
        path: PathBuf,
    },
    /// The file contains no (non-degenerate) triangles.
    Empty {
        /// The mesh file.
        path: PathBuf,
    },
}

impl MeshError {
    /// The mesh file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            MeshError::Io { path, .. }
            | MeshError::UnsupportedFormat { path, .. }
            | MeshError::Parse { path, .. }
            | MeshError::TruncatedStl { path, .. }
            | MeshError::NonFiniteStl { path, .. }
            | MeshError::IndexOutOfRange { path, .. }
            | MeshError::TooManyVertices { path }
            | MeshError::Empty { path } => path,
        }
    }
}

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = self.path().display();
        match self {
            MeshError::Io { source, .. } => write!(f, "{path}: cannot read mesh file: {source}"),
            MeshError::UnsupportedFormat { extension, .. } if extension.is_empty() => {
                write!(f, "{path}: mesh file has no extension; supported formats are .stl and .obj")
            }
            MeshError::UnsupportedFormat { extension, .. } => {
                write!(f, "{path}: unsupported mesh format `.{extension}`; supported formats are .stl and .obj")
            }
            MeshError::Parse { line, reason, .. } => write!(f, "{path}:{line}: {reason}"),
            MeshError::TruncatedStl { expected, actual, .. } => write!(
                f,
                "{path}: not an ASCII STL, and as a binary STL it should be {expected} bytes \
                 (84-byte header and count, 50 bytes per triangle) but it is {actual} bytes"
            ),
            MeshError::NonFiniteStl { triangle, .. } => {
                write!(f, "{path}: binary STL triangle {triangle} has a NaN or infinite coordinate")
            }
            MeshError::IndexOutOfRange { line, index, vertex_count, .. } => write!(
                f,
                "{path}:{line}: vertex index {index} is out of range ({vertex_count} vertices \
                 available)"
            ),
            MeshError::TooManyVertices { .. } => {
                write!(f, "{path}: mesh has more than 2^32 vertices")
            }
            MeshError::Empty { .. } => write!(f, "{path}: mesh file contains no triangles"),
        }
    }
}

impl Error for MeshError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        match self {
            MeshError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Reads a mesh file, choosing the format from the extension (case-insensitive): `.stl` with
/// [`read_stl`], `.obj` with [`read_obj`].
///
/// # Errors
/// [`MeshError::UnsupportedFormat`] for any other extension, otherwise as [`read_stl`] or
/// [`read_obj`].
pub fn load_mesh(path: &Path) -> Result<TriMesh, MeshError> {
    let extension = path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_default();
    match extension.to_ascii_lowercase().as_str() {
        "stl" => read_stl(path),
        "obj" => read_obj(path),
        _ => Err(MeshError::UnsupportedFormat { path: path.to_path_buf(), extension }),
    }
}

/// Reads a binary or ASCII STL file; see [`parse_stl`].
///
/// # Errors
/// [`MeshError::Io`] if the file cannot be read, otherwise as [`parse_stl`].
pub fn read_stl(path: &Path) -> Result<TriMesh, MeshError> {
    parse_stl(&read_file(path)?, path)
}

/// Reads a Wavefront OBJ file; see [`parse_obj`].
///
/// # Errors
/// [`MeshError::Io`] if the file cannot be read, otherwise as [`parse_obj`].
pub fn read_obj(path: &Path) -> Result<TriMesh, MeshError> {
    parse_obj(&read_file(path)?, path)
}

fn read_file(path: &Path) -> Result<Vec<u8>, MeshError> {
    std::fs::read(path).map_err(|source| MeshError::Io { path: path.to_path_buf(), source })
}

/// Parses the contents of an STL file; `path` is used only in error messages.
///
/// The data is binary STL if its size is exactly 84 + 50 n bytes, n being the triangle count in
/// bytes 80..84, whatever the header says (binary exporters often start the header with
/// "solid"). Otherwise it is ASCII STL if it is text beginning with the keyword `solid`. Facet
/// normals are ignored; the winding of each triangle is kept as written.
///
/// Vertices are shared between triangles when their coordinates have exactly the same bit
/// pattern (with -0 taken as +0). Triangles that reuse a vertex (zero area) are dropped.
///
/// # Errors
/// [`MeshError::TruncatedStl`] if the data is neither ASCII STL nor the size binary STL calls
/// for, [`MeshError::Parse`] for malformed ASCII STL, [`MeshError::NonFiniteStl`] for a NaN or
/// infinite binary coordinate, [`MeshError::TooManyVertices`], and [`MeshError::Empty`] if no
/// triangle remains.
pub fn parse_stl(data: &[u8], path: &Path) -> Result<TriMesh, MeshError> {
    if data.iter().all(u8::is_ascii_whitespace) {
        return Err(MeshError::Empty { path: path.to_path_buf() });
    }
    let actual = data.len() as u64;
    let declared =
        data.get(80..84).map(|count| u64::from(u32::from_le_bytes([count[0], count[1], count[2], count[3]])));
    if let Some(n) = declared
        && 84 + 50 * n == actual
    {
        return parse_binary_stl(data, path);
    }
    if is_ascii_stl(data) {
        return parse_ascii_stl(&String::from_utf8_lossy(data), path);
    }
    Err(MeshError::TruncatedStl { path: path.to_path_buf(), expected: declared.map_or(84, |n| 84 + 50 * n), actual })
}

/// Text (no control characters other than whitespace) that starts with the keyword `solid`.
fn is_ascii_stl(data: &[u8]) -> bool {
    let text_like = data.iter().all(|&b| b >= 0x20 || matches!(b, b'\t' | b'\n' | b'\r' | 0x0b | 0x0c));
    let start = data.trim_ascii_start();
    text_like
        && start.len() >= 5
        && start[..5].eq_ignore_ascii_case(b"solid")
        && start.get(5).is_none_or(u8::is_ascii_whitespace)
}

/// Collects vertices, sharing those with identical coordinates.
struct Dedup {
    index_of: HashMap<[u64; 3], u32>,
    vertices: Vec<Point3<f64>>,
}

impl Dedup {
    fn new() -> Self {
        Dedup { index_of: HashMap::new(), vertices: Vec::new() }
    }

    /// The index of `p`, added if new; `None` once `u32` indices run out.
    fn insert(&mut self, p: Point3<f64>) -> Option<u32> {
        // Adding +0 turns -0 into +0 and leaves every other value unchanged.
        let p = p.map(|c| c + 0.0);
        let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        if let Some(&i) = self.index_of.get(&key) {
            return Some(i);
        }
        let i = u32::try_from(self.vertices.len()).ok()?;
        self.vertices.push(p);
        self.index_of.insert(key, i);
        Some(i)
    }
}

/// Whether a triangle uses three distinct vertices.
fn non_degenerate(&[a, b, c]: &[u32; 3]) -> bool {
    a != b && b != c && c != a
}

fn finish(vertices: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>, path: &Path) -> Result<TriMesh, MeshError> {
    if triangles.is_empty() {
        return Err(MeshError::Empty { path: path.to_path_buf() });
    }
    Ok(TriMesh { vertices, triangles })
}

/// Parses binary STL whose size has already been checked against its triangle count.
fn parse_binary_stl(data: &[u8], path: &Path) -> Result<TriMesh, MeshError> {
    let mut dedup = Dedup::new();
    let mut triangles = Vec::new();
    for (t, record) in data[84..].chunks_exact(50).enumerate() {
        let mut triangle = [0u32; 3];
        for (k, corner) in triangle.iter_mut().enumerate() {
            let coordinate = |axis: usize| {
                let at = 12 + 12 * k + 4 * axis;
                let bytes = [record[at], record[at + 1], record[at + 2], record[at + 3]];
                f64::from(f32::from_le_bytes(bytes))
            };
            let p = Point3::new(coordinate(0), coordinate(1), coordinate(2));
            if !p.iter().all(|c| c.is_finite()) {
                return Err(MeshError::NonFiniteStl { path: path.to_path_buf(), triangle: t as u64 });
            }
            *corner = dedup.insert(p).ok_or_else(|| MeshError::TooManyVertices { path: path.to_path_buf() })?;
        }
        if non_degenerate(&triangle) {
            triangles.push(triangle);
        }
    }
    finish(dedup.vertices, triangles, path)
}

/// Parses a coordinate; `what` names it in the error.
fn parse_coordinate(token: Option<&str>, what: &str) -> Result<f64, String> {
    let token = token.ok_or_else(|| format!("missing {what}"))?;
    match token.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("{what} `{token}` is not finite")),
        Err(_) => Err(format!("{what} `{token}` is not a number")),
    }
}

/// Parses three coordinates from `tokens`.
fn parse_point<'a>(tokens: &mut impl Iterator<Item = &'a str>) -> Result<Point3<f64>, String> {
    Ok(Point3::new(
        parse_coordinate(tokens.next(), "x coordinate")?,
        parse_coordinate(tokens.next(), "y coordinate")?,
        parse_coordinate(tokens.next(), "z coordinate")?,
    ))
}

/// Parses ASCII STL:
/// `solid [name]`, then per triangle `facet normal nx ny nz`, `outer loop`, three
/// `vertex x y z` lines, `endloop`, `endfacet`, and finally `endsolid [name]`. Keywords are
/// case-insensitive; several solids may follow one another; a missing final `endsolid` is
/// accepted.
fn parse_ascii_stl(text: &str, path: &Path) -> Result<TriMesh, MeshError> {
    #[derive(Clone, Copy, PartialEq)]
    enum State {
        /// Before `solid` or after `endsolid`.
        Outside,
        /// Inside a solid, between facets.
        Solid,
        /// After `facet normal ...`.
        Facet,
        /// After `outer loop`, with this many vertices so far.
        Loop(usize),
        /// After `endloop`.
        LoopDone,
    }
    let error = |line: usize, reason: String| MeshError::Parse { path: path.to_path_buf(), line, reason };
    let mut dedup = Dedup::new();
    let mut triangles = Vec::new();
    let mut corners = [0u32; 3];
    let mut state = State::Outside;
    let mut last_line = 0;
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let mut tokens = line.split_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        last_line = line_no;
        let keyword_lower = keyword.to_ascii_lowercase();
        state = match (state, keyword_lower.as_str()) {
            (State::Outside, "solid") => State::Solid,
            (State::Solid, "endsolid") => State::Outside,
            (State::Solid, "facet") => {
                if !tokens.next().is_some_and(|t| t.eq_ignore_ascii_case("normal")) {
                    return Err(error(line_no, "expected `facet normal nx ny nz`".into()));
                }
                State::Facet
            }
            (State::Facet, "outer") => {
                if !tokens.next().is_some_and(|t| t.eq_ignore_ascii_case("loop")) {
                    return Err(error(line_no, "expected `outer loop`".into()));
                }
                State::Loop(0)
            }
            (State::Loop(n), "vertex") => {
                if n == 3 {
                    return Err(error(line_no, "facet has more than 3 vertices".into()));
                }
                let p = parse_point(&mut tokens).map_err(|r| error(line_no, r))?;
                if let Some(extra) = tokens.next() {
                    return Err(error(line_no, format!("unexpected `{extra}` after the vertex's 3 coordinates")));
                }
                corners[n] = dedup.insert(p).ok_or_else(|| MeshError::TooManyVertices { path: path.to_path_buf() })?;
                State::Loop(n + 1)
            }
            (State::Loop(n), "endloop") => {
                if n != 3 {
                    return Err(error(line_no, format!("facet has {n} vertices, expected 3")));
                }
                State::LoopDone
            }
            (State::LoopDone, "endfacet") => {
                if non_degenerate(&corners) {
                    triangles.push(corners);
                }
                State::Solid
            }
            (state, _) => {
                let expected = match state {
                    State::Outside => "`solid`",
                    State::Solid => "`facet` or `endsolid`",
                    State::Facet => "`outer loop`",
                    State::Loop(_) => "`vertex` or `endloop`",
                    State::LoopDone => "`endfacet`",
                };
                return Err(error(line_no, format!("unexpected `{keyword}`, expected {expected}")));
            }
        };
    }
    if !matches!(state, State::Outside | State::Solid) {
        return Err(error(last_line, "file ends inside a facet".into()));
    }
    finish(dedup.vertices, triangles, path)
}

/// Parses the contents of a Wavefront OBJ file; `path` is used only in error messages.
///
/// Reads `v x y z` (further numbers such as `w` or a colour are ignored) and `f` statements with
/// vertex references in the forms `v`, `v/vt`, `v//vn` and `v/vt/vn`. Indices are 1-based;
/// negative indices count back from the last vertex defined before the face. Polygons are
/// fan-triangulated from their first vertex, keeping the written winding; triangles that reuse a
/// vertex (zero area) are dropped. Comments (`#`), `\` line continuations and every other
/// statement (`vt`, `vn`, `o`, `g`, `s`, `usemtl`, `mtllib`, `l`, ...) are accepted and ignored.
/// Vertices are kept as written, including unused ones.
///
/// # Errors
/// [`MeshError::Parse`] for a malformed `v` or `f` statement, [`MeshError::IndexOutOfRange`] for
/// a face referring to a missing vertex, [`MeshError::TooManyVertices`], and
/// [`MeshError::Empty`] if no triangle remains.
pub fn parse_obj(data: &[u8], path: &Path) -> Result<TriMesh, MeshError> {
    let text = String::from_utf8_lossy(data);
    let error = |line: usize, reason: String| MeshError::Parse { path: path.to_path_buf(), line, reason };
    let mut vertices: Vec<Point3<f64>> = Vec::new();
    // Triangles with 0-based indices not yet checked against the final vertex count, each with
    // its line and the indices as written (for error messages).
    let mut faces: Vec<([usize; 3], usize, [i64; 3])> = Vec::new();
    let mut statement = String::new();
    let mut statement_line = 0;
    let mut lines = text.lines().enumerate().peekable();
    while let Some((i, raw)) = lines.next() {
        if statement.is_empty() {
            statement_line = i + 1;
        }
        let content = raw.split('#').next().unwrap_or_default();
        if let Some(continued) = content.trim_end().strip_suffix('\\') {
            statement.push_str(continued);
            statement.push(' ');
            if lines.peek().is_some() {
                continue;
            }
        } else {
            statement.push_str(content);
        }
        let line_no = statement_line;
        let mut tokens = statement.split_whitespace();
        match tokens.next() {
            Some("v") => {
                vertices.push(parse_point(&mut tokens).map_err(|r| error(line_no, r))?);
            }
            Some("f") => {
                let mut corners: Vec<(usize, i64)> = Vec::new();
                for token in tokens {
                    let written = parse_vertex_reference(token).map_err(|r| error(line_no, r))?;
                    let count = vertices.len();
                    let resolved = match written {
                        1.. => usize::try_from(written - 1).ok(),
                        ..0 => usize::try_from(written.unsigned_abs()).ok().and_then(|back| count.checked_sub(back)),
                        0 => None,
                    };
                    let Some(resolved) = resolved else {
                        return Err(MeshError::IndexOutOfRange {
                            path: path.to_path_buf(),
                            line: line_no,
                            index: written,
                            vertex_count: count,
                        });
                    };
                    corners.push((resolved, written));
                }
                if corners.len() < 3 {
                    return Err(error(line_no, format!("face has {} vertices, at least 3 are needed", corners.len())));
                }
                for k in 1..corners.len() - 1 {
                    let [a, b, c] = [corners[0], corners[k], corners[k + 1]];
                    faces.push(([a.0, b.0, c.0], line_no, [a.1, b.1, c.1]));
                }
            }
            _ => {}
        }
        statement.clear();
    }
    if u32::try_from(vertices.len()).is_err() {
        return Err(MeshError::TooManyVertices { path: path.to_path_buf() });
    }
    let mut triangles = Vec::with_capacity(faces.len());
    for (indices, line, written) in faces {
        if let Some(k) = indices.iter().position(|&v| v >= vertices.len()) {
            return Err(MeshError::IndexOutOfRange {
                path: path.to_path_buf(),
                line,
                index: written[k],
                vertex_count: vertices.len(),
            });
        }
        // Every index is below the vertex count, which fits in u32.
        let triangle = indices.map(|v| v as u32);
        if non_degenerate(&triangle) {
            triangles.push(triangle);
        }
    }
    finish(vertices, triangles, path)
}

/// The vertex index of an OBJ face corner `v`, `v/vt`, `v//vn` or `v/vt/vn`.
fn parse_vertex_reference(token: &str) -> Result<i64, String> {
    let mut parts = token.split('/');
    let vertex = parts.next().unwrap_or_default();
    let others: Vec<&str> = parts.collect();
    let well_formed = others.len() <= 2 && others.iter().all(|p| p.is_empty() || p.parse::<i64>().is_ok());
    match vertex.parse::<i64>() {
        Ok(v) if well_formed => Ok(v),
        _ => Err(format!("bad face vertex `{token}`, expected `v`, `v/vt`, `v//vn` or `v/vt/vn` with integer indices")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A scratch directory under the system temp dir, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> Self {
            static COUNTER: AtomicUsize = AtomicUsize::new(0);
            let dir = std::env::temp_dir().join(format!(
                "robot-model-mesh-{}-{}-{tag}",
                std::process::id(),
                COUNTER.fetch_add(1, Ordering::Relaxed)
            ));
            let _ = fs::remove_dir_all(&dir);
            fs::create_dir_all(&dir).expect("create temp dir");
            TempDir(dir)
        }

        fn write(&self, name: &str, contents: impl AsRef<[u8]>) -> PathBuf {
            let path = self.0.join(name);
            fs::write(&path, contents).expect("write temp file");
            path
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    fn ascii_stl(mesh: &TriMesh) -> String {
        let mut s = String::from("solid test\n");
        for i in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.triangle(i);
            let n = (b - a).cross(&(c - a)).normalize();
            s += &format!("  facet normal {:e} {:e} {:e}\n    outer loop\n", n.x, n.y, n.z);
            for p in [a, b, c] {
                s += &format!("      vertex {} {} {}\n", p.x, p.y, p.z);
            }
            s += "    endloop\n  endfacet\n";
        }
        s + "endsolid test\n"
    }

    fn binary_stl(mesh: &TriMesh, header: &[u8]) -> Vec<u8> {
        let mut out = vec![0u8; 80];
        out[..header.len()].copy_from_slice(header);
        out.extend((mesh.triangles.len() as u32).to_le_bytes());
        for i in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.triangle(i);
            let n = (b - a).cross(&(c - a)).normalize();
            for v in [n, a.coords, b.coords, c.coords] {
                for x in v.iter() {
                    out.extend((*x as f32).to_le_bytes());
                }
            }
            out.extend([0, 0]);
        }
        out
    }

    /// Every triangle's outward normal points away from the origin (for convex meshes around it).
    fn faces_away_from_origin(mesh: &TriMesh) -> bool {
        (0..mesh.triangles.len()).all(|i| {
            let [a, b, c] = mesh.triangle(i);
            let centroid = (a.coords + b.coords + c.coords) / 3.0;
            (b - a).cross(&(c - a)).dot(&centroid) > 0.0
        })
    }

    fn assert_close(actual: f64, expected: f64, tolerance: f64) {
        assert!((actual - expected).abs() <= tolerance, "{actual} differs from {expected} by more than {tolerance}");
    }

    const H: f64 = 0.375;

    fn assert_cube(mesh: &TriMesh) {
        assert_eq!(mesh.vertices.len(), 8);
        assert_eq!(mesh.triangles.len(), 12);
        assert!(mesh.is_closed());
        assert_close(mesh.signed_volume(), 8.0 * H * H * H, 1e-12);
        let (min, max) = mesh.aabb();
        assert_eq!(min, Point3::new(-H, -H, -H));
        assert_eq!(max, Point3::new(H, H, H));
    }

    #[test]
    fn ascii_stl_round_trip_deduplicates_vertices() {
        let dir = TempDir::new("ascii");
        let cube = TriMesh::cuboid(Vector3::repeat(H));
        let path = dir.write("cube.stl", ascii_stl(&cube));
        let mesh = load_mesh(&path).unwrap();
        assert_cube(&mesh);
        assert!(faces_away_from_origin(&mesh));
    }

    #[test]
    fn ascii_stl_accepts_case_crlf_and_missing_endsolid() {
        let dir = TempDir::new("ascii-lenient");
        let text = "  SOLID\r\nFacet Normal 0 0 1\r\nOuter Loop\r\nVertex 0 0 0\r\nvertex 1 0 0\r\n\
                    vertex 0 1 0\r\nEndLoop\r\nendfacet\r\n";
        let mesh = read_stl(&dir.write("tri.stl", text)).unwrap();
        assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
        assert_eq!(mesh.vertices[1], Point3::new(1.0, 0.0, 0.0));
    }

    #[test]
    fn binary_stl_round_trip() {
        let dir = TempDir::new("binary");
        let cube = TriMesh::cuboid(Vector3::repeat(H));
        let path = dir.write("cube.stl", binary_stl(&cube, b"exported by test"));
        assert_cube(&read_stl(&path).unwrap());
    }

    #[test]
    fn binary_stl_whose_header_starts_with_solid_is_read_as_binary() {
        let dir = TempDir::new("binary-solid");
        let cube = TriMesh::cuboid(Vector3::repeat(H));
        let path = dir.write("CUBE.STL", binary_stl(&cube, b"solid cube exported as binary"));
        assert_cube(&load_mesh(&path).unwrap());
    }

    #[test]
    fn truncated_binary_stl_is_reported_with_sizes() {
        let dir = TempDir::new("truncated");
        let cube = TriMesh::cuboid(Vector3::repeat(H));
        for header in [&b"binary"[..], b"solid but binary"] {
            let mut data = binary_stl(&cube, header);
            data.truncate(data.len() - 7);
            let path = dir.write("short.stl", &data);
            let err = read_stl(&path).unwrap_err();
            match &err {
                MeshError::TruncatedStl { expected, actual, .. } => {
                    assert_eq!(*expected, 84 + 50 * 12);
                    assert_eq!(*actual, 84 + 50 * 12 - 7);
                }
                other => panic!("expected TruncatedStl, got {other:?}"),
            }
            assert!(err.to_string().contains("short.stl"), "{err}");
        }
        let path = dir.write("tiny.stl", [1u8, 2, 3]);
        assert!(matches!(read_stl(&path), Err(MeshError::TruncatedStl { expected: 84, actual: 3, .. })));
    }

    #[test]
    fn binary_stl_with_nan_is_rejected() {
        let dir = TempDir::new("nan");
        let cube = TriMesh::cuboid(Vector3::repeat(H));
        let mut data = binary_stl(&cube, b"");
        // Triangle 2, second vertex, y coordinate.
        let at = 84 + 2 * 50 + 12 + 12 + 4;
        data[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        let err = read_stl(&dir.write("nan.stl", data)).unwrap_err();
        assert!(matches!(err, MeshError::NonFiniteStl { triangle: 2, .. }), "{err:?}");
        assert!(err.to_string().contains("nan.stl"), "{err}");
    }

    #[test]
    fn empty_stl_files_are_reported() {
        let dir = TempDir::new("empty-stl");
        let no_triangles = binary_stl(&TriMesh::default(), b"solid");
        for (name, data) in [
            ("zero.stl", no_triangles),
            ("blank.stl", b" \n".to_vec()),
            ("solid.stl", b"solid x\nendsolid x\n".to_vec()),
        ] {
            let err = read_stl(&dir.write(name, data)).unwrap_err();
            assert!(matches!(err, MeshError::Empty { .. }), "{name}: {err:?}");
            assert!(err.to_string().contains(name), "{err}");
        }
    }

    #[test]
    fn ascii_stl_errors_name_file_and_line() {
        let dir = TempDir::new("ascii-errors");
        let cases: [(&str, usize, &str); 4] = [
            ("solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 x 0\n", 5, "y coordinate `x`"),
            (
                "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\n",
                6,
                "facet has 2 vertices",
            ),
            (
                "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n\
                 vertex 0 1 0\nendloop\n\n",
                7,
                "ends inside a facet",
            ),
            ("solid s\nfacet normal 0 0 1\nvertex 0 0 0\n", 3, "unexpected `vertex`"),
        ];
        for (k, (text, line, reason)) in cases.into_iter().enumerate() {
            let name = format!("bad{k}.stl");
            let err = read_stl(&dir.write(&name, text)).unwrap_err();
            match &err {
                MeshError::Parse { line: l, .. } => assert_eq!(*l, line, "{err}"),
                other => panic!("expected Parse, got {other:?}"),
            }
            let message = err.to_string();
            assert!(message.contains(&format!("{name}:{line}:")), "{message}");
            assert!(message.contains(reason), "{message}");
        }
    }

    /// A cube with quads in every face-vertex form, relative indices, a `\` continuation, CRLF
    /// line ends, comments and statements the reader ignores.
    const OBJ_CUBE: &str = "# test cube\r\nmtllib cube.mtl\r\no cube\r\n\
        v -0.375 -0.375 -0.375\r\nv 0.375 -0.375 -0.375\r\nv -0.375 0.375 -0.375\r\n\
        v 0.375 0.375 -0.375\r\nv -0.375 -0.375 0.375\r\nv 0.375 -0.375 0.375 1.0\r\n\
        v -0.375 0.375 0.375\r\nv 0.375 0.375 0.375 # last vertex\r\n\
        vt 0 0\r\nvt 1 0\r\nvt 1 1\r\nvt 0 1\r\nvn 0 0 1\r\ng side\r\nusemtl grey\r\ns off\r\n\
        f 1 5 7 3\r\n\
        f 2/1 4/2 8/3 6/4\r\n\
        f 1//1 2//1 6//1 5//1\r\n\
        f 3/1/1 7/2/1 8/3/1 4/4/1\r\n\
        f -8 -6 -5 -7\r\n\
        f 5 6 \\\r\n  8 7\r\n\
        l 1 2\r\n";

    #[test]
    fn obj_cube_in_all_index_forms() {
        let dir = TempDir::new("obj");
        let mesh = load_mesh(&dir.write("Cube.Obj", OBJ_CUBE)).unwrap();
        assert_cube(&mesh);
        assert!(faces_away_from_origin(&mesh));
        assert_eq!(mesh, TriMesh::cuboid(Vector3::repeat(H)));
    }

    #[test]
    fn obj_relative_indices_and_fans() {
        let dir = TempDir::new("obj-relative");
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 1\nf -4 -3 -1\n\
                    v 2 0 0\nv 2 1 0\nf 2 5 6 3 1\n";
        let mesh = read_obj(&dir.write("rel.obj", text)).unwrap();
        assert_eq!(mesh.triangles, vec![[0, 1, 2], [0, 1, 3], [1, 4, 5], [1, 5, 2], [1, 2, 0]]);
        assert_eq!(mesh.vertices.len(), 6);
    }

    #[test]
    fn obj_positive_indices_may_refer_to_later_vertices() {
        let dir = TempDir::new("obj-forward");
        let mesh = read_obj(&dir.write("fwd.obj", "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n")).unwrap();
        assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
    }

    #[test]
    fn obj_errors_name_file_and_line() {
        let dir = TempDir::new("obj-errors");
        let verts = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
        let out_of_range: [(&str, i64); 4] =
            [("f 1 2 9\n", 9), ("f 1 2 0\n", 0), ("f -4 -1 -2\n", -4), ("f 1 2 3\nf 3 2 4\n", 4)];
        for (k, (faces, index)) in out_of_range.into_iter().enumerate() {
            let name = format!("range{k}.obj");
            let err = read_obj(&dir.write(&name, format!("{verts}{faces}"))).unwrap_err();
            let line = 3 + faces.lines().count();
            match &err {
                MeshError::IndexOutOfRange { line: l, index: i, vertex_count: 3, .. } => {
                    assert_eq!((*l, *i), (line, index), "{err}")
                }
                other => panic!("expected IndexOutOfRange, got {other:?}"),
            }
            assert!(err.to_string().contains(&format!("{name}:{line}:")), "{err}");
        }
        let parse_errors: [(&str, usize, &str); 5] = [
            ("v 0 0 0\n\nv 1 2 abc\n", 3, "z coordinate `abc` is not a number"),
            ("v 0 0\n", 1, "missing z coordinate"),
            ("v 0 0 inf\n", 1, "not finite"),
            ("v 0 0 0\nv 1 0 0\nf 1 2\n", 3, "face has 2 vertices"),
            ("v 0 0 0\nf 1 x/1 1\n", 2, "bad face vertex `x/1`"),
        ];
        for (k, (text, line, reason)) in parse_errors.into_iter().enumerate() {
            let name = format!("parse{k}.obj");
            let err = read_obj(&dir.write(&name, text)).unwrap_err();
            assert!(matches!(&err, MeshError::Parse { line: l, .. } if *l == line), "{err:?}");
            let message = err.to_string();
            assert!(message.contains(&format!("{name}:{line}:")), "{message}");
            assert!(message.contains(reason), "{message}");
        }
        let err = read_obj(&dir.write("novf.obj", "# nothing\nv 0 0 0\n")).unwrap_err();
        assert!(matches!(err, MeshError::Empty { .. }), "{err:?}");
        assert!(err.to_string().contains("novf.obj"), "{err}");
    }

    #[test]
    fn load_mesh_errors_name_the_file() {
        let dir = TempDir::new("load");
        let dae = dir.write("link.dae", "<COLLADA/>");
        let err = load_mesh(&dae).unwrap_err();
        assert!(matches!(&err, MeshError::UnsupportedFormat { extension, .. } if extension == "dae"), "{err:?}");
        assert!(err.to_string().contains("link.dae"), "{err}");
        let err = load_mesh(&dir.0.join("noext")).unwrap_err();
        assert!(matches!(&err, MeshError::UnsupportedFormat { extension, .. } if extension.is_empty()));
        let missing = dir.0.join("missing.stl");
        let err = load_mesh(&missing).unwrap_err();
        assert!(matches!(err, MeshError::Io { .. }), "{err:?}");
        assert!(err.to_string().contains("missing.stl"), "{err}");
        assert!(err.source().is_some());
    }

    #[test]
    fn cuboid_is_closed_with_exact_volume() {
        let mesh = TriMesh::cuboid(Vector3::new(0.5, 1.0, 1.5));
        assert!(mesh.is_closed());
        assert!(faces_away_from_origin(&mesh));
        assert_close(mesh.signed_volume(), 6.0, 1e-12);
        let (min, max) = mesh.aabb();
        assert_eq!((min, max), (Point3::new(-0.5, -1.0, -1.5), Point3::new(0.5, 1.0, 1.5)));
    }

    #[test]
    fn cylinder_is_closed_with_the_right_volume() {
        let (r, l) = (0.3, 1.2);
        for n in [3, 7, 48] {
            let mesh = TriMesh::cylinder(r, l, n);
            assert_eq!(mesh.vertices.len(), 2 + 2 * n);
            assert_eq!(mesh.triangles.len(), 4 * n);
            assert!(mesh.is_closed());
            assert!(faces_away_from_origin(&mesh));
            // A prism over the inscribed regular n-gon.
            let prism = 0.5 * n as f64 * r * r * (TAU / n as f64).sin() * l;
            assert_close(mesh.signed_volume(), prism, 1e-12);
            let (min, max) = mesh.aabb();
            assert_close(min.z, -l / 2.0, 1e-15);
            assert_close(max.z, l / 2.0, 1e-15);
        }
        let fine = TriMesh::cylinder(r, l, 64).signed_volume();
        let exact = PI * r * r * l;
        assert!(fine < exact && fine > 0.995 * exact, "{fine} vs {exact}");
        assert_eq!(TriMesh::cylinder(r, l, 1).triangles.len(), 12);
    }

    #[test]
    fn sphere_is_closed_with_the_right_volume() {
        let r = 0.25;
        for (rings, segments) in [(2, 3), (3, 5), (24, 48)] {
            let mesh = TriMesh::sphere(r, rings, segments);
            assert_eq!(mesh.vertices.len(), 2 + (rings - 1) * segments);
            assert_eq!(mesh.triangles.len(), 2 * segments * (rings - 1));
            assert!(mesh.is_closed());
            assert!(faces_away_from_origin(&mesh));
            assert!(mesh.signed_volume() > 0.0);
            for p in &mesh.vertices {
                assert_close(p.coords.norm(), r, 1e-15);
            }
        }
        let fine = TriMesh::sphere(r, 24, 48);
        let exact = 4.0 / 3.0 * PI * r * r * r;
        let v = fine.signed_volume();
        assert!(v < exact && v > 0.98 * exact, "{v} vs {exact}");
        let (min, max) = fine.aabb();
        assert_close(min.z, -r, 1e-15);
        assert_close(max.x, r, 1e-15);
        assert!(TriMesh::sphere(r, 0, 0).is_closed());
    }

    #[test]
    fn mirroring_scale_keeps_triangles_outward() {
        let mesh = TriMesh::cylinder(0.5, 2.0, 16);
        let v = mesh.signed_volume();
        let scaled = mesh.scaled(Vector3::new(-1.0, 2.0, 3.0));
        assert!(scaled.is_closed());
        assert!(faces_away_from_origin(&scaled));
        assert_close(scaled.signed_volume(), 6.0 * v, 1e-12);
        let (min, max) = scaled.aabb();
        assert_close(min.z, -3.0, 1e-15);
        assert_close(max.y, 2.0 * 0.5 * (TAU * 4.0 / 16.0).sin(), 1e-15);
        let mm = TriMesh::cuboid(Vector3::repeat(500.0)).scaled(Vector3::repeat(0.001));
        assert_close(mm.signed_volume(), 1.0, 1e-12);
    }

    #[test]
    fn empty_mesh_has_empty_aabb() {
        let (min, max) = TriMesh::default().aabb();
        assert!(min.x > max.x);
        assert!(!TriMesh::default().is_closed());
    }
}
