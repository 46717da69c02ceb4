//! The planner process's logic without its shared memory: clearance checks, the three camera
//! conditions frame by frame, teleoperation keys, staleness and the canvas memory.

mod common;

use nalgebra::{Point3, Vector3};
use planner::*;
use robot_model::PackagePaths;

/// Panda joint limits (REFERENCE.md section 2).
const Q_MIN: [f64; 7] = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973];
const Q_MAX: [f64; 7] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];

fn clearance(s: &common::Scene) -> Clearance {
    let urdf = robot_model::panda_urdf_path();
    let geometry = s.model.collision_geometry(&urdf, &PackagePaths::default()).unwrap();
    Clearance::new(
        frame::clearance_config(&s.config),
        &s.model,
        &geometry,
        s.flange,
        s.t_w_bR,
        s.config.scene.camera_arm.base.to_isometry(),
        s.config.scene.camera.mount.to_isometry(),
    )
    .unwrap()
}

/// Smallest distance between the vertices of two posed arms' link meshes, m: an upper bound of
/// the true mesh distance.
fn vertex_distance(a: &ArmOcclusion, b: &ArmOcclusion) -> f64 {
    let posed = |o: &ArmOcclusion| -> Vec<Vec<Vector3<f64>>> {
        o.links()
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let t = o.t_w_link(i);
                l.mesh.vertices().iter().map(|v| (t * Point3::new(v.x as f64, v.y as f64, v.z as f64)).coords).collect()
            })
            .collect()
    };
    let (pa, pb) = (posed(a), posed(b));
    let mut best = f64::INFINITY;
    for la in &pa {
        for lb in &pb {
            for p in la {
                for q in lb {
                    best = best.min((p - q).norm());
                }
            }
        }
    }
    best
}

#[test]
fn clearance_is_conservative_and_catches_near_collisions() {
    let mut s = common::scene();
    let q_draw = s.config.scene.drawing_arm.q_start;
    s.pose_drawing_arm(&q_draw);
    let mut cl = clearance(&s);
    cl.update_drawing_arm(&q_draw);
    // The start poses are clear of each other and of the table.
    let (arm, table) = cl.distances(&s.config.scene.camera_arm.q_start);
    println!("start poses: {arm:.3} m between the arms, {table:.3} m above the table");
    assert!(arm > 0.05 && table > 0.05);
    assert!(cl.check(&s.config.scene.camera_arm.q_start).is_ok());
    // Random camera-arm configurations turned towards the drawing arm.
    let urdf = robot_model::panda_urdf_path();
    let geometry = s.model.collision_geometry(&urdf, &PackagePaths::default()).unwrap();
    let mut cam = ArmOcclusion::new(&s.model, &geometry, s.config.scene.camera_arm.base.to_isometry()).unwrap();
    let mut data = robot_model::Data::new(&s.model);
    let mut rng = common::SplitMix(11);
    let (mut near, mut violations, mut table_violations, mut clear) = (0, 0, 0, 0);
    for _ in 0..400 {
        let mut q: [f64; 7] = std::array::from_fn(|j| rng.uniform(Q_MIN[j], Q_MAX[j]));
        q[0] = rng.uniform(-2.4, -0.9); // towards -y, where the drawing arm stands
        let (arm, table) = cl.distances(&q);
        cam.update(&s.model, &mut data, &q);
        let vd = vertex_distance(&s.occlusion, &cam);
        // Hulls contain the meshes (and the pen and camera are extra bodies), and the distance is
        // a lower bound: never more distant than any two mesh vertices.
        assert!(arm <= vd + 1e-9, "hull distance {arm} above the mesh vertex distance {vd} at {q:?}");
        match cl.check(&q) {
            Ok(()) => {
                assert!(arm >= 0.05 && table >= 0.05, "check passed at {arm} m / {table} m");
                clear += 1;
            }
            Err(Violation::Arm { distance_m }) => {
                assert!(distance_m < 0.05 && table >= 0.05);
                violations += 1;
            }
            Err(Violation::Table { distance_m }) => {
                assert!((distance_m - table).abs() < 1e-12 && table < 0.05);
                table_violations += 1;
            }
        }
        if vd < 0.01 {
            near += 1;
            assert!(cl.check(&q).is_err(), "meshes within {vd} m passed the clearance check");
        }
    }
    println!(
        "{clear} clear, {violations} too close to the arm, {table_violations} to the table, {near} nearly touching"
    );
    assert!(near > 5 && violations > 5 && table_violations > 5 && clear > 50);
}

fn input(s: &common::Scene, now_s: f64, camera_q: [f64; 7], fresh: bool) -> FrameInput {
    FrameInput { now_s, drawing_q: s.config.scene.drawing_arm.q_start, drawing_fresh: fresh, camera_q }
}

#[test]
fn stationary_keeps_the_configured_pose_and_scores_the_measured_one() {
    let s = common::scene();
    let mut cp = CameraPlanner::new(&s.config, CameraCondition::Stationary).unwrap();
    let q0 = s.config.scene.camera_arm.q_start;
    let mut moved = q0;
    moved[0] += 0.3;
    let a = cp.frame(&input(&s, 1.0, q0, true));
    let b = cp.frame(&input(&s, 1.033, moved, true));
    for o in [a, b] {
        assert_eq!(o.status, FrameStatus::Stationary);
        assert_eq!(o.q_target, q0);
        assert!((0.0..=1.0).contains(&o.quality));
    }
    // The measured pose is what is scored: at the configured pose it equals the target's.
    assert!((a.quality - a.quality_target).abs() < 1e-12);
    assert!((b.quality - b.quality_target).abs() > 1e-6, "a turned camera sees something else");
}

#[test]
fn a_stale_drawing_arm_state_holds_the_autonomous_camera() {
    let s = common::scene();
    let mut cp = CameraPlanner::new(&s.config, CameraCondition::Autonomous).unwrap();
    let q0 = s.config.scene.camera_arm.q_start;
    cp.start_from(q0, [0.0; 7]);
    let o1 = cp.frame(&input(&s, 1.0, q0, true));
    assert_eq!(o1.status, FrameStatus::Planned);
    assert!(o1.reachable > 0);
    let o2 = cp.frame(&input(&s, 1.033, o1.q_target, false));
    assert_eq!(o2.status, FrameStatus::StaleState);
    assert_eq!(o2.q_target, o1.q_target, "held");
    assert_eq!(cp.stale_frames, 1);
    let o3 = cp.frame(&input(&s, 1.066, o1.q_target, true));
    assert_eq!(o3.status, FrameStatus::Planned, "planning resumes with a fresh state");
}

#[test]
fn keys_step_the_teleoperated_camera_and_unreachable_steps_are_refused() {
    let s = common::scene();
    let mut cp = CameraPlanner::new(&s.config, CameraCondition::Teleoperated).unwrap();
    let q0 = s.config.scene.camera_arm.q_start;
    cp.start_from(q0, [0.0; 7]);
    let t0 = cp.camera_pose(&q0);
    for _ in 0..3 {
        cp.press(b'r').unwrap();
    }
    cp.press(b'j').unwrap();
    let o = cp.frame(&input(&s, 1.0, q0, true));
    assert_eq!(o.status, FrameStatus::Teleoperated);
    // The joint target really puts the camera 3 cm higher, turned 1 degree about its y.
    let t = cp.camera_pose(&o.q_target);
    let dz = t.translation.vector - t0.translation.vector;
    assert!((dz - Vector3::new(0.0, 0.0, 0.03)).norm() < 1e-9, "moved by {dz:?}");
    assert!((t.rotation.angle_to(&t0.rotation) - s.config.planner.teleop_step_deg.to_radians()).abs() < 1e-9);
    assert!((t.rotation * Vector3::z()).dot(&(t0.rotation * Vector3::z())) < 1.0 - 1e-6);
    assert_eq!(cp.press(b'x'), Err(KeyRefused::NotAKey));
    // Down towards the table until a step is refused; the target stays a reachable one.
    let mut refused = None;
    for _ in 0..200 {
        if let Err(e) = cp.press(b'f') {
            refused = Some(e);
            break;
        }
    }
    let e = refused.expect("the table stops the camera");
    println!("refused: {e}");
    assert_eq!(cp.refused_keys, 2);
    let q = *cp.q_target();
    let mut cl_scene = common::scene();
    cl_scene.pose_drawing_arm(&s.config.scene.drawing_arm.q_start);
    let mut cl = clearance(&cl_scene);
    cl.update_drawing_arm(&s.config.scene.drawing_arm.q_start);
    assert!(cl.check(&q).is_ok(), "the last accepted pose keeps its clearances");
}

#[test]
fn pen_contacts_draw_the_canvas_and_the_measured_view_resets_their_memory() {
    let s = common::scene();
    let mut cp = CameraPlanner::new(&s.config, CameraCondition::Stationary).unwrap();
    let q0 = s.config.scene.camera_arm.q_start;
    // A stroke across the paper's middle (in the drawing arm's base frame, which is the world).
    let paper = s.config.scene.paper.nominal.to_isometry();
    let mut drawn = 0;
    for k in 0..100 {
        let p = paper * Point3::new(0.1 + 0.002 * k as f64, 0.15, 0.0);
        drawn += cp.note_contact(&[p.x, p.y, p.z], 0.0);
    }
    assert!(drawn >= 15, "{drawn} grid points drawn");
    let unseen_before =
        cp.grid().last_seen_s().iter().zip(cp.grid().drawn()).filter(|(t, d)| **d && **t == 0.0).count();
    let o = cp.frame(&input(&s, 10.0, q0, true));
    let seen_now = cp.grid().last_seen_s().iter().zip(cp.grid().drawn()).filter(|(t, d)| **d && **t == 10.0).count();
    println!("{drawn} drawn, {seen_now} of them seen by the stationary camera; quality {:.3}", o.quality);
    assert_eq!(unseen_before, drawn);
    assert!(seen_now > 0, "the stationary camera sees part of the stroke");
}
