//! The occlusion query against Embree, an independent ray tracer: the committed fixture
//! `tests/fixtures/embree_occlusion.json` holds 20 000 camera->canvas segments in four drawing-arm
//! configurations with Embree's blocked/clear answer (written by `tools/embree_compare.py` from
//! the segments of `examples/export_rays.rs`; regenerate with
//! `bash bench/embree.sh --write-fixture planner/tests/fixtures/embree_occlusion.json`, only when
//! the meshes, the scene config or the export change). No Python is needed here.
//!
//! Grazing tolerance. Both libraries decide in f32: Embree on world-frame triangles rounded to
//! f32, parry on link-frame triangles with the ray moved into the link frame, so the two see
//! geometry that differs by a few f32 ulps of world coordinates (below 1.5 m half an ulp is at
//! most 6e-8 m per rounding, and several roundings add up). A decision that can flip under such
//! perturbations belongs to a segment passing that close to a triangle edge, or with an endpoint
//! that close to a triangle: the margin below. Observed: on the planner's distribution, no
//! disagreement at all in 65 536 segments (and none in 1 048 576 with 256 origins per
//! configuration); with `export_rays --graze` (half of the ends within 1 um of an arm vertex),
//! 80 disagreements in 65 536 segments, margins 1.8e-10 to 2.2e-7 m (median 1.6e-8 m), and 1479
//! in 1 048 576, all below 3.8e-7 m. The tolerance, 1e-6 m, is 2.6 times the largest margin seen
//! and far below any feature of the arm's meshes (millimetres).

mod common;

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};
use planner::ArmOcclusion;
use robot_model::{Data, Model, PackagePaths};
use serde_json::Value;

/// Disagreements with a margin below this are grazing and tolerated, m (see the module docs).
const GRAZING_TOLERANCE_M: f64 = 1e-6;
/// At most this fraction of the segments may be tolerated grazing cases.
const MAX_GRAZING_FRACTION: f64 = 1e-3;
/// Checksum tolerance on the sum of all posed vertices, m. Python summed Embree's f32-rounded
/// world vertices, this test sums unrounded ones: 9792 roundings of at most 6e-8 m each bound the
/// difference by 6e-4 m (observed: 6e-6 m); a link moved by 0.1 mm shifts the sum by centimetres.
const VERTEX_SUM_TOLERANCE_M: f64 = 1e-3;

/// The pose error the fixture must detect on any single joint, rad (3 degrees). 0.01 rad is
/// caught on joints 1 to 6 as well, by 12 to 220 segments, but joint 7 turns only link 7, nearly a
/// body of revolution about that axis, and changes just one segment at 0.01 rad (7 at 0.05).
const JOINT_ERROR_RAD: f64 = 0.05;

/// One drawing-arm configuration of the fixture.
struct FixtureConfig {
    /// Drawing arm joint positions, rad.
    q_rad: [f64; 7],
    /// Triangles Embree saw.
    triangles: usize,
    /// Sum of Embree's posed (world, f32) vertices, m.
    vertex_sum_w_m: Vector3<f64>,
    /// Segment starts, world, m.
    origins_w_m: Vec<Vector3<f64>>,
    /// (origin index, end in the world (m), Embree says blocked), grouped by origin.
    segments: Vec<(usize, Vector3<f64>, bool)>,
}

fn fixture_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/embree_occlusion.json")
}

fn num(v: &Value, what: &str) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{}: {what}: expected a number, found {v}", fixture_path().display()))
}

fn arr<'a>(v: &'a Value, what: &str) -> &'a Vec<Value> {
    v.as_array().unwrap_or_else(|| panic!("{}: {what}: expected an array", fixture_path().display()))
}

/// A point of three numbers, rounded to f32 as the export wrote it (9 significant digits parse
/// back to the exact f32).
fn point_f32(v: &[Value], what: &str) -> Vector3<f64> {
    assert_eq!(v.len(), 3, "{}: {what}: expected 3 coordinates", fixture_path().display());
    Vector3::from_fn(|i, _| num(&v[i], what) as f32 as f64)
}

fn load_fixture() -> Vec<FixtureConfig> {
    let path = fixture_path();
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let root: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let tolerance = num(&root["grazing_tolerance_m"], "grazing_tolerance_m");
    assert_eq!(tolerance, GRAZING_TOLERANCE_M, "{}: written with another grazing tolerance", path.display());
    arr(&root["configs"], "configs")
        .iter()
        .enumerate()
        .map(|(c, cfg)| {
            let q = arr(&cfg["q_rad"], &format!("configs[{c}].q_rad"));
            assert_eq!(q.len(), 7, "{}: configs[{c}].q_rad: expected 7 joints", path.display());
            let origins_w_m: Vec<Vector3<f64>> = arr(&cfg["origins_w_m"], &format!("configs[{c}].origins_w_m"))
                .iter()
                .enumerate()
                .map(|(o, p)| point_f32(arr(p, "origin"), &format!("configs[{c}].origins_w_m[{o}]")))
                .collect();
            let segments = arr(&cfg["segments"], &format!("configs[{c}].segments"))
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    let what = format!("configs[{c}].segments[{k}]");
                    let s = arr(s, &what);
                    assert_eq!(s.len(), 5, "{}: {what}: expected [origin, x, y, z, blocked]", path.display());
                    let o = num(&s[0], &what) as usize;
                    assert!(o < origins_w_m.len(), "{}: {what}: origin index {o} out of range", path.display());
                    let blocked = match num(&s[4], &what) {
                        0.0 => false,
                        1.0 => true,
                        x => panic!("{}: {what}: blocked must be 0 or 1, found {x}", path.display()),
                    };
                    (o, point_f32(&s[1..4], &what), blocked)
                })
                .collect();
            FixtureConfig {
                q_rad: std::array::from_fn(|i| num(&q[i], &format!("configs[{c}].q_rad"))),
                triangles: num(&cfg["triangles"], &format!("configs[{c}].triangles")) as usize,
                vertex_sum_w_m: {
                    let what = format!("configs[{c}].vertex_sum_w_m");
                    let v = arr(&cfg["vertex_sum_w_m"], &what);
                    assert_eq!(v.len(), 3, "{}: {what}: expected 3 coordinates", path.display());
                    Vector3::from_fn(|i, _| num(&v[i], &what))
                },
                origins_w_m,
                segments,
            }
        })
        .collect()
}

/// Distance between segments p-q and a-b, m (closest points, Ericson, "Real-Time Collision
/// Detection", 5.1.9).
fn segment_segment_distance(p: &Vector3<f64>, q: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let (d1, d2, r) = (q - p, b - a, p - a);
    let (aa, e, f) = (d1.dot(&d1), d2.dot(&d2), d2.dot(&r));
    let (c, bb) = (d1.dot(&r), d1.dot(&d2));
    let denom = aa * e - bb * bb;
    let mut s = if denom > 1e-300 { ((bb * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    let mut t = (bb * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / aa).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((bb - c) / aa).clamp(0.0, 1.0);
    }
    ((p + d1 * s) - (a + d2 * t)).norm()
}

fn point_segment_distance(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

/// Distance from `p` to triangle a-b-c, m.
fn point_triangle_distance(p: &Vector3<f64>, [a, b, c]: &[Vector3<f64>; 3]) -> f64 {
    let n = (b - a).cross(&(c - a));
    let nn = n.norm();
    if nn > 0.0 {
        let h = (p - a).dot(&n) / nn;
        let x = p - n * (h / nn);
        let inside = (b - a).cross(&(x - a)).dot(&n) >= 0.0
            && (c - b).cross(&(x - b)).dot(&n) >= 0.0
            && (a - c).cross(&(x - c)).dot(&n) >= 0.0;
        if inside {
            return h.abs();
        }
    }
    point_segment_distance(p, a, b).min(point_segment_distance(p, b, c)).min(point_segment_distance(p, c, a))
}

/// How fragile the blocked/clear decision of segment p-q is, m: its distance to the nearest
/// triangle edge, or an endpoint's to the nearest triangle, whichever is smaller.
fn margin_m(p: &Vector3<f64>, q: &Vector3<f64>, triangles_w: &[[Vector3<f64>; 3]]) -> f64 {
    triangles_w
        .iter()
        .map(|t| {
            let edges = segment_segment_distance(p, q, &t[0], &t[1])
                .min(segment_segment_distance(p, q, &t[1], &t[2]))
                .min(segment_segment_distance(p, q, &t[2], &t[0]));
            edges.min(point_triangle_distance(p, t)).min(point_triangle_distance(q, t))
        })
        .fold(f64::INFINITY, f64::min)
}

/// Every link's triangles posed in the world by the occluder's last update, f64 m.
fn world_triangles(occlusion: &ArmOcclusion) -> Vec<[Vector3<f64>; 3]> {
    let mut out = Vec::with_capacity(occlusion.triangle_count());
    for (i, link) in occlusion.links().iter().enumerate() {
        let t_w_link = occlusion.t_w_link(i);
        let v = link.mesh.vertices();
        out.extend(link.mesh.indices().iter().map(|tri| {
            tri.map(|k| {
                let p = v[k as usize];
                (t_w_link * Point3::new(p.x as f64, p.y as f64, p.z as f64)).coords
            })
        }));
    }
    out
}

/// The outcome of checking one occluder against the whole fixture.
#[derive(Default)]
struct Outcome {
    segments: usize,
    embree_blocked: usize,
    /// Segments where `segment_blocked` or `blocked_from` differs from Embree.
    disagreements: usize,
    /// Of those, within [`GRAZING_TOLERANCE_M`] of an edge or surface (only when margins are computed).
    grazing: usize,
    /// The others: (config, segment, Embree, segment_blocked, blocked_from, margin m).
    real: Vec<(usize, usize, bool, bool, bool, f64)>,
}

/// Poses `occlusion` in every fixture configuration and compares both query paths with Embree;
/// with `margins`, computes the margin of each disagreement.
fn check(
    occlusion: &mut ArmOcclusion,
    model: &Model,
    data: &mut Data,
    fixture: &[FixtureConfig],
    margins: bool,
) -> Outcome {
    let mut out = Outcome::default();
    let mut scratch = occlusion.origin_scratch();
    for (c, cfg) in fixture.iter().enumerate() {
        occlusion.update(model, data, &cfg.q_rad);
        let triangles_w = world_triangles(occlusion);
        let mut prepared = usize::MAX;
        for (k, &(o, to, embree)) in cfg.segments.iter().enumerate() {
            let from = &cfg.origins_w_m[o];
            if prepared != o {
                occlusion.prepare_origin(from, &mut scratch);
                prepared = o;
            }
            let (single, grouped) = (occlusion.segment_blocked(from, &to), occlusion.blocked_from(&mut scratch, &to));
            out.segments += 1;
            out.embree_blocked += embree as usize;
            if single == embree && grouped == embree {
                continue;
            }
            out.disagreements += 1;
            if margins {
                let m = margin_m(from, &to, &triangles_w);
                if m < GRAZING_TOLERANCE_M {
                    out.grazing += 1;
                } else {
                    out.real.push((c, k, embree, single, grouped, m));
                }
            }
        }
    }
    out
}

#[test]
fn occlusion_agrees_with_embree_on_20k_segments() {
    let fixture = load_fixture();
    let common::Scene { model, mut data, mut occlusion, .. } = common::scene();
    // The arm Embree saw: same triangle count, same posed vertices.
    for (c, cfg) in fixture.iter().enumerate() {
        occlusion.update(&model, &mut data, &cfg.q_rad);
        let tris = world_triangles(&occlusion);
        assert_eq!(tris.len(), cfg.triangles, "configuration {c}: the meshes changed; regenerate the fixture");
        let sum: Vector3<f64> = tris.iter().flatten().sum();
        assert!(
            (sum - cfg.vertex_sum_w_m).amax() < VERTEX_SUM_TOLERANCE_M,
            "configuration {c}: the arm is posed differently from the fixture (vertex sum {sum:?}, fixture {:?})",
            cfg.vertex_sum_w_m
        );
    }

    let out = check(&mut occlusion, &model, &mut data, &fixture, true);
    println!(
        "{} segments, {} blocked for Embree; {} disagreements, {} of them grazing (< {GRAZING_TOLERANCE_M:e} m)",
        out.segments, out.embree_blocked, out.disagreements, out.grazing
    );
    assert!(out.segments >= 20_000, "the fixture is too small: {} segments", out.segments);
    let blocked_fraction = out.embree_blocked as f64 / out.segments as f64;
    assert!((0.15..=0.65).contains(&blocked_fraction), "too few or too many blocked segments: {blocked_fraction}");
    for r in &out.real {
        eprintln!(
            "disagreement: configuration {} segment {}: Embree {}, segment_blocked {}, blocked_from {}, margin {:.2e} m",
            r.0, r.1, r.2, r.3, r.4, r.5
        );
    }
    assert!(out.real.is_empty(), "{} disagreements with Embree beyond the grazing tolerance", out.real.len());
    assert!(
        out.grazing as f64 <= MAX_GRAZING_FRACTION * out.segments as f64,
        "{} grazing disagreements: more than {MAX_GRAZING_FRACTION} of the segments",
        out.grazing
    );
}

/// The fixture can tell a wrong arm from the right one: with any one link's mesh missing, or
/// with one joint off by [`JOINT_ERROR_RAD`], far more segments disagree with Embree than the grazing
/// allowance of the test above.
#[test]
fn the_fixture_catches_a_missing_link_or_a_wrong_pose() {
    let fixture = load_fixture();
    let common::Scene { model, mut data, t_w_bR, .. } = common::scene();
    let geometry = model.collision_geometry(&robot_model::panda_urdf_path(), &PackagePaths::default()).unwrap();
    let mut frames: Vec<_> = geometry.iter().map(|g| g.frame).collect();
    frames.dedup();
    for frame in frames {
        let without: Vec<_> = geometry.iter().filter(|g| g.frame != frame).cloned().collect();
        let mut occlusion = ArmOcclusion::new(&model, &without, t_w_bR).unwrap();
        let out = check(&mut occlusion, &model, &mut data, &fixture, true);
        let name = &model.bodies[frame].name;
        println!(
            "without {name}: {} disagreements, {} beyond the grazing tolerance",
            out.disagreements,
            out.real.len()
        );
        assert!(!out.real.is_empty(), "without {name} the agreement test would pass");
    }
    for joint in 0..7 {
        let mut occlusion = ArmOcclusion::new(&model, &geometry, t_w_bR).unwrap();
        let wrong: Vec<FixtureConfig> = fixture
            .iter()
            .map(|c| {
                let mut q_rad = c.q_rad;
                q_rad[joint] += JOINT_ERROR_RAD;
                FixtureConfig { q_rad, segments: c.segments.clone(), origins_w_m: c.origins_w_m.clone(), ..*c }
            })
            .collect();
        let out = check(&mut occlusion, &model, &mut data, &wrong, true);
        println!(
            "joint {} off by {JOINT_ERROR_RAD} rad: {} disagreements, {} beyond the grazing tolerance",
            joint + 1,
            out.disagreements,
            out.real.len()
        );
        assert!(
            !out.real.is_empty(),
            "with joint {} off by {JOINT_ERROR_RAD} rad the agreement test would pass",
            joint + 1
        );
    }
}
