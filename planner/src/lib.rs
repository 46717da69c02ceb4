//! The camera planner (DESIGN.md, "One stroke sample", step 3): every 33 ms, choose the next
//! pose of the camera carried by the camera arm so that the drawing arm hides neither the pen tip
//! nor what was drawn.
//!
//! | concept | module |
//! |---|---|
//! | occlusion by the drawing arm's link meshes (parry3d ray casts) | [`occlusion`] |
//! | canvas grid, memory weights, viewpoint score | [`score`] |
//! | candidate poses from sampled accelerations (seed's Algorithm 2) | [`candidates`] |
//! | clearance from the drawing arm and the table (parry distances) | [`clearance`] |
//! | reachability by analytical IK and the argmax | [`plan`] |
//! | keyboard teleoperation and key scripts (condition `te`) | [`teleop`] |
//! | one camera frame of the process, in every condition | [`frame`] |
//! | the best fixed pose in hindsight over a recorded drawing (the study's ST-best) | [`hindsight`] |
//! | the `planner` process: ports, clock, keys, canvas memory, summary | [`process`] |
//!
//! Frames (DESIGN.md): `w` world, `bR` drawing arm base, `bL` camera arm base, `flange`, `cam`
//! (optical frame, z forward, x right, y down), `paper` (corner origin, x along the long edge,
//! z out of the paper). SI units. Everything is sized at construction; a planning step allocates
//! nothing (tested with a counting allocator).
//!
//! parry3d 0.31 computes in f32 (glam types); this crate converts at the boundary and keeps
//! nalgebra f64 everywhere else.

pub mod candidates;
pub mod clearance;
pub mod frame;
pub mod hindsight;
pub mod occlusion;
pub mod plan;
pub mod process;
pub mod score;
pub mod survey;
pub mod teleop;
pub mod view;

pub use candidates::{CameraState, Candidate, CandidateParams, CandidateSet};
pub use clearance::{Clearance, ClearanceConfig, Violation};
pub use frame::{CameraPlanner, FrameInput, FrameOutput, KeyRefused};
pub use occlusion::{ArmOcclusion, OcclusionError, pen_barrel};
pub use plan::{CameraArm, PlanOutput, Planner, PlannerConfig};
pub use score::{Assessment, CanvasGrid, Fov, Score, Scorer, Weights};
/// The camera conditions and what a frame did, as they go on the wire.
pub use shm_types::{CameraCondition, FrameStatus};
pub use view::{Objective, ViewModel};
