//! The occlusion query against an independent brute force: every triangle of every link, loaded
//! again from the URDF (f64, own Moller-Trumbore), on 100 000 fixed-seed random segments.

mod common;

use nalgebra::{Point3, Vector3};
use robot_model::mesh::load_mesh;
use robot_model::{CollisionShape, Data, Model, PackagePaths, fk};

/// Segment-triangle test (Moller-Trumbore, f64). Returns (hit, margin): `margin` is the distance
/// in metres from the crossing point to the nearest triangle edge or from the crossing to the
/// nearest segment end, whichever is smaller (small = the decision is fragile), or `INFINITY`
/// when the segment's line does not cross the triangle's plane near the segment.
fn segment_triangle(
    o: &Vector3<f64>,
    d: &Vector3<f64>,
    len: f64,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> (bool, f64) {
    let e1 = b - a;
    let e2 = c - a;
    let p = d.cross(&e2);
    let det = e1.dot(&p);
    if det.abs() < 1e-15 {
        return (false, f64::INFINITY);
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(&p) * inv;
    let q = s.cross(&e1);
    let v = d.dot(&q) * inv;
    let t = e2.dot(&q) * inv;
    let w = 1.0 - u - v;
    // X = w a + u b + v c: a barycentric coordinate times the opposite vertex's height is the
    // signed distance to that edge (positive inside), m.
    let area2 = e1.cross(&e2).norm();
    let du = u * area2 / (c - a).norm();
    let dv = v * area2 / (b - a).norm();
    let dw = w * area2 / (c - b).norm();
    let edge = du.min(dv).min(dw);
    let inside = u >= 0.0 && v >= 0.0 && w >= 0.0;
    let hit = inside && t >= 0.0 && t <= len;
    let end = t.abs().min((t - len).abs());
    let margin = if t < -1e-6 || t > len + 1e-6 {
        f64::INFINITY
    } else if inside {
        edge.min(end)
    } else {
        edge.abs()
    };
    (hit, margin)
}

#[test]
fn ray_casting_agrees_with_brute_force_on_100k_segments() {
    let mut s = common::scene();
    let urdf = robot_model::panda_urdf_path();
    let model = Model::from_urdf(&urdf).unwrap();
    let mut data = Data::new(&model);
    // The brute force's own triangle soup, in link frames, f64.
    let mut link_tris: Vec<(usize, Vec<[Vector3<f64>; 3]>)> = Vec::new();
    for g in model.collision_geometry(&urdf, &PackagePaths::default()).unwrap() {
        let CollisionShape::Mesh { path, scale } = &g.shape else { panic!("expected meshes") };
        let m = load_mesh(path).unwrap();
        let tris = m
            .triangles
            .iter()
            .map(|t| t.map(|i| g.origin.transform_point(&m.vertices[i as usize].coords.component_mul(scale))))
            .collect();
        link_tris.push((g.frame, tris));
    }
    let n_tris: usize = link_tris.iter().map(|l| l.1.len()).sum();
    assert_eq!(n_tris, s.occlusion.triangle_count());

    let configs: [[f64; 7]; 4] = [
        s.config.scene.drawing_arm.q_start,
        [1.98627, -0.68088, -2.14591, -2.44205, -1.14696, 2.52349, std::f64::consts::FRAC_PI_4],
        [0.5, 0.3, -0.4, -1.8, 0.7, 1.2, -0.5],
        [-1.0, 1.0, 1.2, -0.8, -1.5, 3.0, 2.0],
    ];
    let mut rng = common::SplitMix(0x5EED_0A11);
    let (mut hits, mut disagreements, mut grazing_1e9, mut grazing_1e6, mut disagree_graze) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    let mut scratch = s.occlusion.origin_scratch();
    let per_config = 25_000;
    for q in &configs {
        s.occlusion.update(&s.model, &mut s.data, q);
        fk(&model, &mut data, q);
        let world: Vec<[Vector3<f64>; 3]> = link_tris
            .iter()
            .flat_map(|(frame, tris)| {
                let t_w_link = s.t_w_bR * data.o_m_i[*frame].to_isometry();
                tris.iter().map(move |t| t.map(|p| t_w_link.transform_point(&Point3::from(p)).coords))
            })
            .collect();
        for k in 0..per_config {
            let a = Vector3::new(rng.uniform(-0.9, 1.1), rng.uniform(-1.0, 1.0), rng.uniform(-0.2, 1.4));
            // Two in five segments aim at a triangle vertex (plus up to 2 cm of noise), so that
            // near-silhouette crossings and segment ends near the surface are well represented.
            let b = if k % 5 < 2 {
                let tri = &world[(rng.next_u64() % world.len() as u64) as usize];
                tri[(rng.next_u64() % 3) as usize]
                    + Vector3::new(rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02))
            } else {
                Vector3::new(rng.uniform(-0.9, 1.1), rng.uniform(-1.0, 1.0), rng.uniform(-0.2, 1.4))
            };
            let d = b - a;
            let len = d.norm();
            let u = d / len;
            let (mut brute, mut margin) = (false, f64::INFINITY);
            for t in &world {
                let (h, m) = segment_triangle(&a, &u, len, &t[0], &t[1], &t[2]);
                brute |= h;
                margin = margin.min(m);
            }
            let fast = s.occlusion.segment_blocked(&a, &b);
            s.occlusion.prepare_origin(&a, &mut scratch);
            assert_eq!(fast, s.occlusion.blocked_from(&mut scratch, &b), "the two query paths disagree");
            hits += brute as usize;
            if margin < 1e-9 {
                grazing_1e9 += 1;
            }
            if margin < 1e-6 {
                grazing_1e6 += 1;
            }
            if fast != brute {
                if margin < 1e-9 {
                    disagree_graze += 1;
                } else {
                    disagreements += 1;
                    eprintln!("disagreement: a {a:?} b {b:?} brute {brute} fast {fast} margin {margin:e}");
                }
            }
        }
    }
    let total = configs.len() * per_config;
    println!(
        "{total} segments, {hits} blocked (brute force); grazing within 1e-9 m: {grazing_1e9} (disagreeing: {disagree_graze}); within 1e-6 m: {grazing_1e6}; disagreements outside 1e-9: {disagreements}"
    );
    assert!(hits > total / 10, "too few hits for the test to mean anything: {hits}");
    assert_eq!(disagreements, 0);
}
