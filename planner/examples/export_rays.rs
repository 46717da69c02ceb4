//! Exports the drawing arm's posed link meshes and camera->canvas segments for the Embree
//! comparison (`tools/embree_compare.py`, run by `bench/embree.sh`), with parry's answer for every
//! segment; with `--time` it first times parry occlusion on the very same segments.
//!
//! ```sh
//! cargo run --release -p planner --example export_rays -- OUT.bin [--time] [--graze]
//! ```
//!
//! Scene: the one of `benches/plan.rs` and `tests/common` (project config, the Panda URDF's
//! collision meshes, the drawing arm's base from `scene.drawing_arm.base`). The drawing arm takes
//! [`PEN_ON_PAPER`].len() configurations, the first the bench's occluded scene (pen tip on the
//! paper centre, flange pointing down, q7 = pi/4), the others the pen on other paper points.
//! Per configuration [`ORIGINS_PER_CONFIG`] camera positions: the camera arm's start pose
//! (`scene.camera_arm.q_start`) with every joint moved by up to +-[`CAMERA_DQ_RAD`], its optical
//! frame's origin by `fk_flange` and `scene.camera.mount`. Per origin [`ENDS_PER_ORIGIN`] ends:
//! the 32 x 32 canvas grid points of the planner, except every [`NEAR_ARM_EVERY`]-th, which is a
//! vertex of the posed arm moved by up to +-[`NEAR_ARM_NOISE_M`] per axis (ends near and inside
//! the links, the fragile cases). Everything from `SplitMix64(`[`SEED`]`)`. Every coordinate is
//! rounded to f32 *before* parry sees it, so both libraries get bit-identical segments.
//!
//! `--graze` (a stress test, not the planner's distribution): every [`GRAZE_EVERY`]-th end is an
//! arm vertex moved by at most +-[`GRAZE_NOISE_M`] per axis, so many segments end on a link's
//! surface or pass within micrometres of a triangle edge; it is how the grazing tolerance of
//! `tests/embree.rs` was chosen.
//!
//! Timing (`--time`): single thread pinned to core 1, per configuration the median of
//! [`BATCHES`] batches of ~[`BATCH_MS`] ms ([`avatar_core::bench::measure`]) of (a)
//! [`ArmOcclusion::segment_blocked`] on every segment and (b) the planner's grouped path,
//! [`ArmOcclusion::prepare_origin`] once per origin then [`ArmOcclusion::blocked_from`] per end.
//! Throughput = all segments / sum over configurations of the medians; `update` (forward
//! kinematics) is outside the timed part.
//!
//! File format, all little-endian, in this order (`C` configurations, `T` triangles, `O` origins
//! per configuration, `E` ends per origin):
//!
//! | field | type | meaning |
//! |---|---|---|
//! | magic | 8 bytes | `AVEMBRAY` |
//! | version | u32 | 1 |
//! | C, T, O, E | 4 x u32 | counts |
//! | graze | u32 | 1 if written with `--graze`, else 0 |
//! | parry_segment_rays_per_s | f64 | `segment_blocked` throughput, NaN without `--time` |
//! | parry_grouped_rays_per_s | f64 | `prepare_origin` + `blocked_from` throughput, NaN without `--time` |
//! | triangle_link | T x u16 | per triangle its link, index into [`ArmOcclusion::links`] (distal first) |
//! | then per configuration: | | |
//! | q_rad | 7 x f64 | the drawing arm's joint positions |
//! | triangles_w_m | T x 3 x 3 f32 | all links' triangles merged, in the world frame: triangle, vertex, xyz |
//! | origins_w_m | O x 3 f32 | segment starts (camera positions), world |
//! | ends_w_m | O x E x 3 f32 | segment ends, world, origin-major (ends of origin 0 first) |
//! | parry_segment_blocked | O x E u8 | 1 if `segment_blocked` says blocked |
//! | parry_grouped_blocked | O x E u8 | 1 if `blocked_from` says blocked |
//! | end magic | 8 bytes | `AVEMBEND` |

use std::f64::consts::{FRAC_PI_4, PI};
use std::path::PathBuf;
use std::process::ExitCode;

use avatar_core::bench::{machine, measure, pin, report};
use avatar_core::config::Config;
use avatar_core::rng::SplitMix64;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use planner::{ArmOcclusion, CameraArm, CanvasGrid};
use robot_model::ik::PandaIk;
use robot_model::{Data, Model, PackagePaths};

/// Drawing-arm configurations: pen tip on the paper point at these fractions of the paper's size
/// (paper frame x, y), flange pointing down, with this q7 (rad). The first is the bench's.
const PEN_ON_PAPER: [([f64; 2], f64); 4] =
    [([0.5, 0.5], FRAC_PI_4), ([0.15, 0.2], 0.2), ([0.85, 0.3], 0.8), ([0.4, 0.9], -0.8)];
/// Camera positions per drawing-arm configuration.
const ORIGINS_PER_CONFIG: usize = 16;
/// Segment ends per camera position: the 32 x 32 canvas grid.
const ENDS_PER_ORIGIN: usize = GRID_N * GRID_N;
/// Canvas grid points per paper side (as in `benches/plan.rs`).
const GRID_N: usize = 32;
/// Every this many-th end is a jittered arm vertex instead of a grid point.
const NEAR_ARM_EVERY: usize = 4;
/// Jitter of the near-arm ends, per axis, m.
const NEAR_ARM_NOISE_M: f64 = 0.02;
/// Every this many-th end is a barely jittered arm vertex with `--graze`.
const GRAZE_EVERY: usize = 2;
/// Jitter of those ends with `--graze`, per axis, m.
const GRAZE_NOISE_M: f64 = 1e-6;
/// Camera arm joint perturbation about `scene.camera_arm.q_start`, per joint, rad.
const CAMERA_DQ_RAD: f64 = 0.35;
/// The generator's seed.
const SEED: u64 = 0x0E3B_0CC1;
/// Timed batches per configuration and path.
const BATCHES: usize = 15;
/// Batch duration, ms.
const BATCH_MS: f64 = 40.0;
/// The core the timing runs on.
const CORE: usize = 1;

/// One drawing-arm configuration and its segments.
struct Case {
    /// Drawing arm joint positions, rad.
    q_rad: [f64; 7],
    /// Merged triangles in the world, f32 m.
    triangles_w_m: Vec<[[f32; 3]; 3]>,
    /// Segment starts, world, m (f32 values).
    origins_w_m: Vec<Vector3<f64>>,
    /// Segment ends, world, m (f32 values), origin-major.
    ends_w_m: Vec<Vector3<f64>>,
    /// `segment_blocked` per segment.
    segment_blocked: Vec<u8>,
    /// `blocked_from` per segment.
    grouped_blocked: Vec<u8>,
}

/// `p` rounded to f32 per coordinate, back in f64.
fn f32_exact(p: Vector3<f64>) -> Vector3<f64> {
    p.map(|x| x as f32 as f64)
}

fn run() -> Result<(), String> {
    let usage = "usage: export_rays OUT.bin [--time] [--graze]";
    let mut out: Option<PathBuf> = None;
    let (mut time, mut graze) = (false, false);
    for a in std::env::args().skip(1) {
        match a.as_str() {
            "--time" => time = true,
            "--graze" => graze = true,
            "-h" | "--help" => return Err(usage.into()),
            s if s.starts_with('-') => return Err(format!("unknown option {s}; {usage}")),
            s if out.is_none() => out = Some(PathBuf::from(s)),
            s => return Err(format!("unexpected argument {s}; {usage}")),
        }
    }
    let out = out.ok_or(usage)?;

    let machine_line = machine(); // before pinning, which would make it count one core
    let config_path = Config::default_path();
    let config = Config::load(&config_path).map_err(|e| format!("{}: {e}", config_path.display()))?;
    let urdf = robot_model::panda_urdf_path();
    let model = Model::from_urdf(&urdf).map_err(|e| format!("{}: {e}", urdf.display()))?;
    let geometry =
        model.collision_geometry(&urdf, &PackagePaths::default()).map_err(|e| format!("{}: {e}", urdf.display()))?;
    let t_w_br = config.scene.drawing_arm.base.to_isometry();
    let mut occlusion = ArmOcclusion::new(&model, &geometry, t_w_br).map_err(|e| e.to_string())?;
    let mut data = Data::new(&model);
    let ik = PandaIk::default();
    let paper = &config.scene.paper;
    let t_w_paper = paper.nominal.to_isometry();
    let grid = CanvasGrid::new(t_w_paper, paper.size_m, GRID_N, GRID_N);
    let arm = CameraArm::from_config(&config);
    let q_cam = config.scene.camera_arm.q_start;
    let (near_every, near_noise_m) =
        if graze { (GRAZE_EVERY, GRAZE_NOISE_M) } else { (NEAR_ARM_EVERY, NEAR_ARM_NOISE_M) };

    let triangle_link: Vec<u16> = occlusion
        .links()
        .iter()
        .enumerate()
        .flat_map(|(i, l)| std::iter::repeat_n(i as u16, l.mesh.indices().len()))
        .collect();
    println!(
        "{} link meshes, {} triangles; {} configurations x {ORIGINS_PER_CONFIG} origins x {ENDS_PER_ORIGIN} ends",
        occlusion.links().len(),
        occlusion.triangle_count(),
        PEN_ON_PAPER.len()
    );

    let mut rng = SplitMix64(SEED);
    let mut cases = Vec::with_capacity(PEN_ON_PAPER.len());
    for (c, &([fx, fy], q7)) in PEN_ON_PAPER.iter().enumerate() {
        // The pen tip on the paper, the flange pen-length above it pointing down (as plan.rs).
        let tip_w = (t_w_paper * Point3::new(fx * paper.size_m[0], fy * paper.size_m[1], 0.0)).coords;
        let t_br_flange = Isometry3::from_parts(
            Translation3::from(
                t_w_br.inverse_transform_point(&Point3::from(tip_w)).coords + Vector3::z() * config.scene.pen.length_m,
            ),
            UnitQuaternion::from_euler_angles(PI, 0.0, 0.0),
        );
        let q_rad = ik
            .solve_case_consistent(&t_br_flange, q7, &config.scene.drawing_arm.q_start)
            .map_err(|e| format!("configuration {c} (pen at {fx}, {fy} of the paper, q7 {q7}): IK: {e:?}"))?;
        occlusion.update(&model, &mut data, &q_rad);

        let mut triangles_w_m = Vec::with_capacity(occlusion.triangle_count());
        for (i, link) in occlusion.links().iter().enumerate() {
            let t_w_link = occlusion.t_w_link(i);
            let v = link.mesh.vertices();
            for tri in link.mesh.indices() {
                triangles_w_m.push(tri.map(|k| {
                    let p = v[k as usize];
                    let p_w = t_w_link * Point3::new(p.x as f64, p.y as f64, p.z as f64);
                    [p_w.x as f32, p_w.y as f32, p_w.z as f32]
                }));
            }
        }

        let mut origins_w_m = Vec::with_capacity(ORIGINS_PER_CONFIG);
        let mut ends_w_m = Vec::with_capacity(ORIGINS_PER_CONFIG * ENDS_PER_ORIGIN);
        for _ in 0..ORIGINS_PER_CONFIG {
            let q = q_cam.map(|q| q + rng.uniform(-CAMERA_DQ_RAD, CAMERA_DQ_RAD));
            let t_w_cam = arm.t_w_base * ik.fk_flange(&q) * arm.t_flange_cam;
            origins_w_m.push(f32_exact(t_w_cam.translation.vector));
            for e in 0..ENDS_PER_ORIGIN {
                let end = if e % near_every == near_every - 1 {
                    let tri = &triangles_w_m[(rng.next_u64() % triangles_w_m.len() as u64) as usize];
                    let v = tri[(rng.next_u64() % 3) as usize];
                    Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64)
                        + Vector3::from_fn(|_, _| rng.uniform(-near_noise_m, near_noise_m))
                } else {
                    grid.points_w()[e]
                };
                ends_w_m.push(f32_exact(end));
            }
        }

        let mut scratch = occlusion.origin_scratch();
        let mut segment_blocked = Vec::with_capacity(ends_w_m.len());
        let mut grouped_blocked = Vec::with_capacity(ends_w_m.len());
        for (o, origin) in origins_w_m.iter().enumerate() {
            occlusion.prepare_origin(origin, &mut scratch);
            for end in &ends_w_m[o * ENDS_PER_ORIGIN..(o + 1) * ENDS_PER_ORIGIN] {
                segment_blocked.push(occlusion.segment_blocked(origin, end) as u8);
                grouped_blocked.push(occlusion.blocked_from(&mut scratch, end) as u8);
            }
        }
        let blocked = segment_blocked.iter().filter(|&&b| b == 1).count();
        let near_arm_blocked =
            segment_blocked.iter().skip(near_every - 1).step_by(near_every).filter(|&&b| b == 1).count();
        let differ = segment_blocked.iter().zip(&grouped_blocked).filter(|(a, b)| a != b).count();
        println!(
            "configuration {c}: q = {q_rad:.4?} rad; {blocked} of {} segments blocked ({:.1} %; {near_arm_blocked} \
             of them to near-arm ends); segment_blocked and blocked_from differ on {differ}",
            segment_blocked.len(),
            100.0 * blocked as f64 / segment_blocked.len() as f64
        );
        cases.push(Case { q_rad, triangles_w_m, origins_w_m, ends_w_m, segment_blocked, grouped_blocked });
    }

    let n_segments: usize = cases.iter().map(|c| c.ends_w_m.len()).sum();
    let (mut segment_rays_per_s, mut grouped_rays_per_s) = (f64::NAN, f64::NAN);
    if time {
        println!(
            "parry timing on {machine_line} (cores: those this process may use), pinned to core {CORE}, \
             {BATCHES} batches of ~{BATCH_MS} ms:"
        );
        pin(CORE);
        let mut scratch = occlusion.origin_scratch();
        let (mut segment_ns, mut grouped_ns) = (0.0, 0.0);
        for (c, case) in cases.iter().enumerate() {
            occlusion.update(&model, &mut data, &case.q_rad);
            let occ = &occlusion;
            let m = measure(BATCHES, BATCH_MS, || {
                let mut n = 0usize;
                for (o, origin) in case.origins_w_m.iter().enumerate() {
                    for end in &case.ends_w_m[o * ENDS_PER_ORIGIN..(o + 1) * ENDS_PER_ORIGIN] {
                        n += occ.segment_blocked(origin, end) as usize;
                    }
                }
                n
            });
            report(&format!("config {c}: {} x segment_blocked", case.ends_w_m.len()), &m, None);
            segment_ns += m.median_ns;
            let m = measure(BATCHES, BATCH_MS, || {
                let mut n = 0usize;
                for (o, origin) in case.origins_w_m.iter().enumerate() {
                    occ.prepare_origin(origin, &mut scratch);
                    for end in &case.ends_w_m[o * ENDS_PER_ORIGIN..(o + 1) * ENDS_PER_ORIGIN] {
                        n += occ.blocked_from(&mut scratch, end) as usize;
                    }
                }
                n
            });
            report(
                &format!(
                    "config {c}: {} x prepare_origin + {} x blocked_from",
                    case.origins_w_m.len(),
                    case.ends_w_m.len()
                ),
                &m,
                None,
            );
            grouped_ns += m.median_ns;
        }
        segment_rays_per_s = n_segments as f64 / segment_ns * 1e9;
        grouped_rays_per_s = n_segments as f64 / grouped_ns * 1e9;
        println!(
            "parry {n_segments} segments: segment_blocked {:.2} Mrays/s, prepare_origin + blocked_from {:.2} Mrays/s",
            segment_rays_per_s * 1e-6,
            grouped_rays_per_s * 1e-6
        );
    }

    let mut buf: Vec<u8> = Vec::new();
    buf.extend_from_slice(b"AVEMBRAY");
    for n in [1, cases.len(), triangle_link.len(), ORIGINS_PER_CONFIG, ENDS_PER_ORIGIN, graze as usize] {
        buf.extend_from_slice(&(n as u32).to_le_bytes());
    }
    buf.extend_from_slice(&segment_rays_per_s.to_le_bytes());
    buf.extend_from_slice(&grouped_rays_per_s.to_le_bytes());
    for l in &triangle_link {
        buf.extend_from_slice(&l.to_le_bytes());
    }
    for case in &cases {
        for q in case.q_rad {
            buf.extend_from_slice(&q.to_le_bytes());
        }
        for x in case.triangles_w_m.iter().flatten().flatten() {
            buf.extend_from_slice(&x.to_le_bytes());
        }
        for p in case.origins_w_m.iter().chain(&case.ends_w_m) {
            for x in p.iter() {
                buf.extend_from_slice(&(*x as f32).to_le_bytes());
            }
        }
        buf.extend_from_slice(&case.segment_blocked);
        buf.extend_from_slice(&case.grouped_blocked);
    }
    buf.extend_from_slice(b"AVEMBEND");
    std::fs::write(&out, &buf).map_err(|e| format!("{}: cannot write: {e}", out.display()))?;
    println!("wrote {} ({n_segments} segments, {} bytes)", out.display(), buf.len());
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("export_rays: {e}");
            ExitCode::FAILURE
        }
    }
}
