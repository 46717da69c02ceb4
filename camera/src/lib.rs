//! What the camera on the camera arm sees (issue 10): the work cell rendered in software from the
//! camera's measured pose, at the camera rate.
//!
//! | concept | module |
//! |---|---|
//! | z-buffer triangle rasteriser, perspective-correct mip-mapped textures, near-plane clipping | [`raster`] |
//! | the cell: drawing arm meshes (back faces culled), pen, table, the sheet with its ink | [`scene`] |
//! | H.264 of the rendered frames (openh264) | [`video`] |
//! | the drawing scene of the benchmarks and tests | [`fixture`] |
//! | the `camera` process: ink copy, lockstep and realtime pacing, ports, summary | [`process`] |
//!
//! Frames (DESIGN.md): `w` world, `bR`/`bL` the arms' bases, `cam` the optical frame (z forward,
//! x right, y down), `paper` (corner origin, x along the long edge). SI units. Everything is sized
//! at construction; rendering a frame allocates nothing.

pub mod fixture;
pub mod measure;
pub mod process;
pub mod raster;
pub mod scene;
pub mod stamp;
pub mod video;

pub use raster::{Image, Intrinsics, Surface};
pub use scene::Scene;
