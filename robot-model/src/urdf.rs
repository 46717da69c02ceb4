//! Loading a [`Model`] and its collision geometry from a URDF through `urdf-rs`.
//!
//! Supported: revolute, continuous, prismatic and fixed joints in a tree; inertials with any
//! origin; collision geometry as box, cylinder, sphere, capsule or mesh (STL, OBJ), with
//! `package://P/...` URIs resolved against a list of package directories as ROS does (a package
//! `P` is the folder `DIR/P`), then against the URDF's own ancestors named `P`.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::data::Placement;
use crate::model::{Body, FrameId, Inertial, JointKind, JointLimits, Model};

/// Why a URDF could not be loaded. Every variant names what is wrong.
#[derive(Debug)]
pub enum UrdfError {
    /// The file could not be read or is not valid URDF XML.
    Read {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        reason: String,
    },
    /// No link is free of a parent joint.
    NoRoot,
    /// More than one link has no parent joint: the URDF is a forest, not a tree.
    MultipleRoots(Vec<String>),
    /// A joint names a link that does not exist.
    UnknownLink {
        /// The joint.
        joint: String,
        /// The missing link.
        link: String,
    },
    /// A link is the child of two joints, or the joints form a loop.
    NotATree {
        /// The link reached twice.
        link: String,
    },
    /// A joint type this model does not support (floating, planar, spherical).
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// A moving joint's axis is zero or not finite.
    BadAxis {
        /// The joint.
        joint: String,
    },
    /// A number that must be finite is not, or a mass is negative.
    BadValue {
        /// Where: `"link L inertial"`, `"joint J origin"`, ...
        element: String,
    },
    /// A `package://` URI names a package found in none of the searched directories.
    PackageNotFound {
        /// The URI.
        uri: String,
        /// The directories searched.
        searched: Vec<PathBuf>,
    },
    /// A mesh file resolved to a path that does not exist.
    MeshNotFound {
        /// The URI as written in the URDF.
        uri: String,
        /// Where it was looked for.
        path: PathBuf,
    },
}

impl core::fmt::Display for UrdfError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Read { path, reason } => write!(f, "cannot read URDF {}: {reason}", path.display()),
            Self::NoRoot => write!(f, "URDF has no root link (every link is some joint's child)"),
            Self::MultipleRoots(r) => write!(f, "URDF has several root links: {}", r.join(", ")),
            Self::UnknownLink { joint, link } => write!(f, "joint '{joint}' refers to unknown link '{link}'"),
            Self::NotATree { link } => write!(f, "link '{link}' is reached twice: the joints do not form a tree"),
            Self::UnsupportedJoint { joint, kind } => write!(f, "joint '{joint}' has unsupported type '{kind}'"),
            Self::BadAxis { joint } => write!(f, "joint '{joint}' has a zero or non-finite axis"),
            Self::BadValue { element } => write!(f, "{element} holds a non-finite or negative value"),
            Self::PackageNotFound { uri, searched } => {
                let s: Vec<String> = searched.iter().map(|p| p.display().to_string()).collect();
                write!(f, "cannot resolve '{uri}': package not found in [{}] (add --package-path DIR)", s.join(", "))
            }
            Self::MeshNotFound { uri, path } => {
                write!(f, "mesh '{uri}' resolved to {}, which does not exist", path.display())
            }
        }
    }
}

impl std::error::Error for UrdfError {}

/// Directories in which a package `P` is the folder `DIR/P` (like `ROS_PACKAGE_PATH`).
#[derive(Debug, Clone, Default)]
pub struct PackagePaths(pub Vec<PathBuf>);

impl PackagePaths {
    /// Resolves a mesh `filename` from `urdf_path`'s file: `package://P/rest`, `file://abs`, or a
    /// path relative to the URDF's directory.
    pub fn resolve(&self, filename: &str, urdf_path: &Path) -> Result<PathBuf, UrdfError> {
        let urdf_dir = urdf_path.parent().unwrap_or(Path::new("."));
        let path = if let Some(rest) = filename.strip_prefix("package://") {
            let (pkg, tail) = rest.split_once('/').unwrap_or((rest, ""));
            let mut searched = self.0.clone();
            let mut found = self.0.iter().map(|d| d.join(pkg)).find(|d| d.is_dir());
            if found.is_none() {
                // A URDF inside its own package: an ancestor directory named like the package.
                for anc in urdf_dir.ancestors() {
                    searched.push(anc.to_path_buf());
                    if anc.file_name().is_some_and(|n| n == pkg) {
                        found = Some(anc.to_path_buf());
                        break;
                    }
                }
            }
            match found {
                Some(dir) => dir.join(tail),
                None => return Err(UrdfError::PackageNotFound { uri: filename.to_string(), searched }),
            }
        } else if let Some(abs) = filename.strip_prefix("file://") {
            PathBuf::from(abs)
        } else {
            urdf_dir.join(filename)
        };
        if path.is_file() { Ok(path) } else { Err(UrdfError::MeshNotFound { uri: filename.to_string(), path }) }
    }
}

/// A collision shape in its link's frame.
#[derive(Debug, Clone, PartialEq)]
pub enum CollisionShape {
    /// A box with these full side lengths, m, centred on the origin.
    Box {
        /// (x, y, z) sizes.
        size: Vector3<f64>,
    },
    /// A cylinder along z, centred on the origin.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Length, m.
        length: f64,
    },
    /// A capsule along z (cylinder part `length`), centred on the origin.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Length of the cylindrical part, m.
        length: f64,
    },
    /// A sphere centred on the origin.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// A triangle mesh file, resolved and checked to exist.
    Mesh {
        /// The file.
        path: PathBuf,
        /// Per-axis scale applied to the file's coordinates.
        scale: Vector3<f64>,
    },
}

/// One `<collision>` (or `<visual>`) element of a link.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionGeometry {
    /// The link it belongs to.
    pub frame: FrameId,
    /// The shape's frame in the link frame.
    pub origin: Placement,
    /// The shape.
    pub shape: CollisionShape,
}

fn rpy_matrix(rpy: [f64; 3]) -> Matrix3<f64> {
    Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).into_inner()
}

fn finite(v: &[f64], element: impl FnOnce() -> String) -> Result<(), UrdfError> {
    if v.iter().all(|x| x.is_finite()) { Ok(()) } else { Err(UrdfError::BadValue { element: element() }) }
}

fn read(path: &Path) -> Result<urdf_rs::Robot, UrdfError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| UrdfError::Read { path: path.to_path_buf(), reason: e.to_string() })?;
    urdf_rs::read_from_string(&text).map_err(|e| UrdfError::Read { path: path.to_path_buf(), reason: e.to_string() })
}

impl Model {
    /// Loads the kinematic tree and inertias of the URDF at `path` (meshes are not read).
    pub fn from_urdf(path: &Path) -> Result<Model, UrdfError> {
        build(&read(path)?)
    }

    /// Loads a URDF given as text.
    pub fn from_urdf_str(text: &str) -> Result<Model, UrdfError> {
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| UrdfError::Read { path: PathBuf::from("<string>"), reason: e.to_string() })?;
        build(&robot)
    }

    /// The project's own Panda ([`crate::panda_urdf_path`]).
    pub fn panda() -> Result<Model, UrdfError> {
        Self::from_urdf(&crate::panda_urdf_path())
    }

    /// Every `<collision>` element of the URDF at `path`, meshes resolved through `packages`,
    /// for this model (loaded from the same file).
    pub fn collision_geometry(
        &self,
        path: &Path,
        packages: &PackagePaths,
    ) -> Result<Vec<CollisionGeometry>, UrdfError> {
        let robot = read(path)?;
        let mut out = Vec::new();
        for link in &robot.links {
            let frame = self.link_frame(&link.name)?;
            for c in &link.collision {
                out.push(geometry(frame, &link.name, "collision", &c.origin, &c.geometry, path, packages)?);
            }
        }
        Ok(out)
    }

    /// What a camera sees of each link: its `<visual>` elements, or, for a link that has none,
    /// its `<collision>` elements; meshes resolved through `packages` (franka_description's
    /// visual meshes when its package path is given).
    pub fn visual_geometry(&self, path: &Path, packages: &PackagePaths) -> Result<Vec<CollisionGeometry>, UrdfError> {
        let robot = read(path)?;
        let mut out = Vec::new();
        for link in &robot.links {
            let frame = self.link_frame(&link.name)?;
            if link.visual.is_empty() {
                for c in &link.collision {
                    out.push(geometry(frame, &link.name, "collision", &c.origin, &c.geometry, path, packages)?);
                }
            }
            for v in &link.visual {
                out.push(geometry(frame, &link.name, "visual", &v.origin, &v.geometry, path, packages)?);
            }
        }
        Ok(out)
    }

    fn link_frame(&self, link: &str) -> Result<FrameId, UrdfError> {
        self.frame_id(link).ok_or_else(|| UrdfError::UnknownLink { joint: String::new(), link: link.to_string() })
    }
}

/// One `<collision>` or `<visual>` element (`element`) of `link` as a shape in the link's frame.
fn geometry(
    frame: FrameId,
    link: &str,
    element: &str,
    origin: &urdf_rs::Pose,
    g: &urdf_rs::Geometry,
    path: &Path,
    packages: &PackagePaths,
) -> Result<CollisionGeometry, UrdfError> {
    finite(&origin.xyz.0, || format!("link {link} {element} origin"))?;
    let origin = Placement { rotation: rpy_matrix(origin.rpy.0), translation: Vector3::from(origin.xyz.0) };
    let shape = match g {
        urdf_rs::Geometry::Box { size } => CollisionShape::Box { size: Vector3::from(size.0) },
        urdf_rs::Geometry::Cylinder { radius, length } => CollisionShape::Cylinder { radius: *radius, length: *length },
        urdf_rs::Geometry::Capsule { radius, length } => CollisionShape::Capsule { radius: *radius, length: *length },
        urdf_rs::Geometry::Sphere { radius } => CollisionShape::Sphere { radius: *radius },
        urdf_rs::Geometry::Mesh { filename, scale } => CollisionShape::Mesh {
            path: packages.resolve(filename, path)?,
            scale: scale.as_ref().map_or(Vector3::repeat(1.0), |s| Vector3::from(s.0)),
        },
    };
    Ok(CollisionGeometry { frame, origin, shape })
}

impl CollisionGeometry {
    /// A tool along `frame`'s z (a pen's barrel): a cylinder of `radius` from the frame's origin
    /// to `length` along z.
    pub fn z_cylinder(frame: FrameId, radius: f64, length: f64) -> Self {
        Self {
            frame,
            origin: Placement { rotation: Matrix3::identity(), translation: Vector3::new(0.0, 0.0, 0.5 * length) },
            shape: CollisionShape::Cylinder { radius, length },
        }
    }
}

impl CollisionShape {
    /// The shape as a triangle mesh in its own frame (a mesh file read and scaled; primitives
    /// tessellated: 24 segments around, 12 rings).
    pub fn mesh(&self) -> Result<crate::mesh::TriMesh, crate::mesh::MeshError> {
        use crate::mesh::{TriMesh, load_mesh};
        Ok(match self {
            CollisionShape::Mesh { path, scale } => load_mesh(path)?.scaled(*scale),
            CollisionShape::Box { size } => TriMesh::cuboid(size * 0.5),
            CollisionShape::Cylinder { radius, length } => TriMesh::cylinder(*radius, *length, 24),
            CollisionShape::Sphere { radius } => TriMesh::sphere(*radius, 12, 24),
            CollisionShape::Capsule { radius, length } => {
                // Cylinder plus two end spheres, overlapping (hollow surfaces: crossing any counts).
                let mut m = TriMesh::cylinder(*radius, *length, 24);
                for z in [-0.5 * length, 0.5 * length] {
                    let s = TriMesh::sphere(*radius, 12, 24);
                    let base = m.vertices.len() as u32;
                    m.vertices.extend(s.vertices.iter().map(|v| nalgebra::Point3::new(v.x, v.y, v.z + z)));
                    m.triangles.extend(s.triangles.iter().map(|t| [t[0] + base, t[1] + base, t[2] + base]));
                }
                m
            }
        })
    }
}

fn build(robot: &urdf_rs::Robot) -> Result<Model, UrdfError> {
    use std::collections::HashMap;
    let link_index: HashMap<&str, usize> = robot.links.iter().enumerate().map(|(i, l)| (l.name.as_str(), i)).collect();
    // For each link, the joint whose child it is.
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        let unknown = |link: &str| UrdfError::UnknownLink { joint: j.name.clone(), link: link.to_string() };
        let c = *link_index.get(j.child.link.as_str()).ok_or_else(|| unknown(&j.child.link))?;
        let p = *link_index.get(j.parent.link.as_str()).ok_or_else(|| unknown(&j.parent.link))?;
        if parent_joint[c].is_some() {
            return Err(UrdfError::NotATree { link: j.child.link.clone() });
        }
        parent_joint[c] = Some(ji);
        children[p].push(ji);
    }
    let roots: Vec<usize> = (0..robot.links.len()).filter(|i| parent_joint[*i].is_none()).collect();
    let root = match roots.as_slice() {
        [] => return Err(UrdfError::NoRoot),
        [r] => *r,
        _ => return Err(UrdfError::MultipleRoots(roots.iter().map(|r| robot.links[*r].name.clone()).collect())),
    };
    let inertial_of = |li: usize| -> Result<Inertial, UrdfError> {
        let l = &robot.links[li];
        let i = &l.inertial;
        let vals =
            [i.mass.value, i.inertia.ixx, i.inertia.ixy, i.inertia.ixz, i.inertia.iyy, i.inertia.iyz, i.inertia.izz];
        finite(&vals, || format!("link {} inertial", l.name))?;
        finite(&i.origin.xyz.0, || format!("link {} inertial origin", l.name))?;
        if i.mass.value < 0.0 {
            return Err(UrdfError::BadValue { element: format!("link {} mass", l.name) });
        }
        let ii = &i.inertia;
        let i_frame = Matrix3::new(ii.ixx, ii.ixy, ii.ixz, ii.ixy, ii.iyy, ii.iyz, ii.ixz, ii.iyz, ii.izz);
        let r = rpy_matrix(i.origin.rpy.0);
        Ok(Inertial {
            mass: i.mass.value,
            com: Vector3::from(i.origin.xyz.0),
            inertia_com: r * i_frame * r.transpose(),
        })
    };
    let mut bodies = vec![Body {
        name: robot.links[root].name.clone(),
        joint_name: String::new(),
        parent: None,
        origin_rotation: Matrix3::identity(),
        origin_translation: Vector3::zeros(),
        kind: JointKind::Fixed,
        dof: None,
        limits: JointLimits { lower: 0.0, upper: 0.0, velocity: 0.0, effort: 0.0 },
        inertial: inertial_of(root)?,
    }];
    let mut dof_body = Vec::new();
    // Breadth-first: parents before children, joints in file order among siblings.
    let mut queue = std::collections::VecDeque::from([(root, 0usize)]);
    let mut seen = vec![false; robot.links.len()];
    seen[root] = true;
    while let Some((li, bi)) = queue.pop_front() {
        for &ji in &children[li] {
            let j = &robot.joints[ji];
            let c = link_index[j.child.link.as_str()];
            if seen[c] {
                return Err(UrdfError::NotATree { link: j.child.link.clone() });
            }
            seen[c] = true;
            finite(&j.origin.xyz.0, || format!("joint {} origin", j.name))?;
            finite(&j.origin.rpy.0, || format!("joint {} origin", j.name))?;
            let axis = Vector3::from(j.axis.xyz.0);
            let unit_axis = || -> Result<Vector3<f64>, UrdfError> {
                let n = axis.norm();
                if n.is_finite() && n > 1e-12 {
                    Ok(axis / n)
                } else {
                    Err(UrdfError::BadAxis { joint: j.name.clone() })
                }
            };
            let mut limits = JointLimits {
                lower: j.limit.lower,
                upper: j.limit.upper,
                velocity: j.limit.velocity,
                effort: j.limit.effort,
            };
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute => JointKind::Revolute { axis: unit_axis()? },
                urdf_rs::JointType::Continuous => {
                    limits.lower = f64::NEG_INFINITY;
                    limits.upper = f64::INFINITY;
                    JointKind::Revolute { axis: unit_axis()? }
                }
                urdf_rs::JointType::Prismatic => JointKind::Prismatic { axis: unit_axis()? },
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                ref other => {
                    return Err(UrdfError::UnsupportedJoint {
                        joint: j.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    });
                }
            };
            let dof = match kind {
                JointKind::Fixed => None,
                _ => {
                    dof_body.push(bodies.len());
                    Some(dof_body.len() - 1)
                }
            };
            bodies.push(Body {
                name: j.child.link.clone(),
                joint_name: j.name.clone(),
                parent: Some(bi),
                origin_rotation: rpy_matrix(j.origin.rpy.0),
                origin_translation: Vector3::from(j.origin.xyz.0),
                kind,
                dof,
                limits,
                inertial: inertial_of(c)?,
            });
            queue.push_back((c, bodies.len() - 1));
        }
    }
    Ok(Model { name: robot.name.clone(), nv: dof_body.len(), dof_body, bodies, gravity: Vector3::new(0.0, 0.0, -9.81) })
}
