//! The robot model shared by the simulator, the controller and the planner.
//!
//! An immutable [`Model`] (kinematic tree, inertias, limits) is loaded once from a URDF; a
//! [`Data`] workspace is sized once from it; the algorithms are free functions writing into the
//! workspace, one per file, after Pinocchio's layout:
//!
//! | algorithm | function | reference |
//! |---|---|---|
//! | forward kinematics of every frame | [`fk`] | Craig, *Introduction to Robotics*, ch. 3 |
//! | geometric Jacobian of a frame | [`jacobian`] | Siciliano et al., *Robotics*, sec. 3.1 |
//! | inverse dynamics (RNEA) | [`rnea`], [`gravity`], [`coriolis`], [`nonlinear_effects`] | Featherstone, *Rigid Body Dynamics Algorithms*, sec. 5.3 |
//! | joint-space inertia (CRBA) | [`crba`] | Featherstone, sec. 6.2 |
//! | forward dynamics | [`forward_dynamics`] | CRBA + RNEA + Cholesky |
//! | joint friction | [`Friction`] | Gaz et al., RA-L 2019 |
//! | analytical Panda IK | [`ik::PandaIk`] | He and Liu, ICCMA 2021 |
//!
//! Conventions: SI units; `q` joint positions (rad or m), `v` velocities, `a` accelerations,
//! `tau` generalised forces. Every frame is a URDF link frame; poses are named by their frames,
//! reference first (`t_base_flange`). Gravity acts along the model's `gravity` vector in the base
//! frame (default 9.81 m/s^2 along -z). Nothing in the algorithms allocates after `Data::new`.

mod crba;
mod data;
mod dynamics;
mod fk;
mod friction;
pub mod ik;
mod jacobian;
pub mod mesh;
mod model;
mod rnea;
mod spatial;
mod urdf;

pub use crba::crba;
pub use data::{Data, Placement};
pub use dynamics::{ForwardDynamicsError, forward_dynamics};
pub use fk::fk;
pub use friction::Friction;
pub use jacobian::jacobian;
pub use model::{Body, FrameId, Inertial, JointKind, JointLimits, Model};
pub use rnea::{coriolis, gravity, nonlinear_effects, rnea};
pub use urdf::{CollisionGeometry, CollisionShape, PackagePaths, UrdfError};

/// Where this crate keeps the project's own Panda description (`avatar_panda/urdf/panda.urdf`).
pub fn assets_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets")
}

/// Path of the project's own Panda URDF.
pub fn panda_urdf_path() -> std::path::PathBuf {
    assets_dir().join("avatar_panda/urdf/panda.urdf")
}
