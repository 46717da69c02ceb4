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
    // The check demands the minimum plus the planner's guard from the drawing arm.
    let arm_min = cl.config().min_arm_m + cl.config().guard_arm_m;
    assert!(cl.config().guard_arm_m > 0.02 && cl.config().guard_arm_m < 0.025);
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
                assert!(arm >= arm_min && table >= 0.05, "check passed at {arm} m / {table} m");
                clear += 1;
            }
            Err(Violation::Arm { distance_m }) => {
                assert!(distance_m < arm_min && table >= 0.05);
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

/// rt-control's camera follower, roughly: each joint moves towards the target at most 1.3 rad/s.
fn follow(q: &mut [f64; 7], target: &[f64; 7], dt: f64) {
    for j in 0..7 {
        q[j] += (target[j] - q[j]).clamp(-1.3 * dt, 1.3 * dt);
    }
}

#[test]
fn stationary_backs_off_from_a_drawing_arm_that_intrudes_and_returns_once_clear() {
    let s = common::scene();
    let min = s.config.planner.clearance_arm_m;
    let qs = s.config.scene.camera_arm.q_start;
    let q_draw0 = s.config.scene.drawing_arm.q_start;
    // A drawing-arm pose within the minimum of the stationary camera arm: the drawing arm turned
    // about its base towards the camera arm (+y) until they nearly touch.
    let mut cl = clearance(&s);
    let mut q_in = q_draw0;
    while {
        cl.update_drawing_arm(&q_in);
        cl.distances(&qs).0 > 0.5 * min
    } {
        q_in[0] += 0.01;
        assert!(q_in[0] < 2.8, "no intruding pose found");
    }
    cl.update_drawing_arm(&q_in);
    println!(
        "intruding pose: joint 1 at {:.2} rad, {:.1} mm from the stationary camera arm",
        q_in[0],
        cl.distances(&qs).0 * 1e3
    );
    let mut cp = CameraPlanner::new(&s.config, CameraCondition::Stationary).unwrap();
    let dt = 0.033;
    // In over 3 s (the arm's closest links move well under 0.5 m/s), 1 s there, out over 3 s, 2 s clear.
    let n_move = 90;
    let drawing_at = |k: usize| -> [f64; 7] {
        let u = if k < n_move {
            k as f64 / n_move as f64
        } else if k < n_move + 30 {
            1.0
        } else if k < 2 * n_move + 30 {
            1.0 - (k - n_move - 30) as f64 / n_move as f64
        } else {
            0.0
        };
        std::array::from_fn(|j| q_draw0[j] + u * (q_in[j] - q_draw0[j]))
    };
    let mut q_cam = qs;
    let (mut leaves, mut returns, mut was_away) = (0, 0, false);
    let mut min_measured = f64::INFINITY;
    for k in 0..(2 * n_move + 30 + 60) {
        let o = cp.frame(&FrameInput {
            now_s: k as f64 * dt,
            drawing_q: drawing_at(k),
            drawing_fresh: true,
            camera_q: q_cam,
        });
        assert_eq!(o.status, FrameStatus::Stationary);
        min_measured = min_measured.min(o.clearance_arm_m);
        assert!(
            o.clearance_target_m >= min,
            "frame {k}: target {:.1} mm from the drawing arm",
            o.clearance_target_m * 1e3
        );
        let away = cp.away_from_stationary();
        leaves += (away && !was_away) as u32;
        returns += (!away && was_away) as u32;
        was_away = away;
        if !away {
            assert_eq!(o.q_target, qs, "frame {k}: at the stationary pose when not away");
        }
        follow(&mut q_cam, &o.q_target, dt);
    }
    println!(
        "measured clearance at least {:.1} mm; {} back-off frames, {} violations",
        min_measured * 1e3,
        cp.backoff_frames,
        cp.clearance_violations
    );
    assert!(min_measured >= min, "the measured camera arm came {:.1} mm from the drawing arm", min_measured * 1e3);
    assert_eq!(cp.clearance_violations, 0);
    assert!((cp.clearance_min_m - min_measured).abs() < 1e-12);
    assert!(cp.backoff_frames > 0);
    // It left once, came back once (no oscillation), and ends at the stationary pose.
    assert_eq!((leaves, returns), (1, 1));
    assert!(!cp.away_from_stationary());
    assert_eq!(*cp.q_target(), qs);
}

/// `te`: a key that would bring the camera arm within the clearance of the drawing arm is refused
/// naming the distance (the drawing arm swung towards the camera arm, the camera stepped down
/// towards it).
#[test]
fn a_key_that_breaks_the_clearance_to_the_drawing_arm_is_refused_by_name() {
    let s = common::scene();
    let q0 = s.config.scene.camera_arm.q_start;
    let mut found = None;
    'search: for swing in [0.6, 0.8, 1.0, 1.2] {
        let mut drawing_q = s.config.scene.drawing_arm.q_start;
        drawing_q[0] += swing;
        let mut cp = CameraPlanner::new(&s.config, CameraCondition::Teleoperated).unwrap();
        cp.start_from(q0, [0.0; 7]);
        let frame = FrameInput { now_s: 1.0, drawing_q, drawing_fresh: true, camera_q: q0 };
        cp.frame(&frame);
        for key in [b'f', b'd', b's', b'w', b'a'] {
            for _ in 0..60 {
                match cp.press(key) {
                    Ok(_) => {}
                    Err(e @ KeyRefused::TooClose(_)) => {
                        found = Some((swing, key as char, e.to_string()));
                        break 'search;
                    }
                    Err(_) => break,
                }
            }
        }
    }
    let (swing, key, why) = found.expect("stepping towards the swung drawing arm is refused for clearance");
    println!("drawing arm swung {swing} rad, key '{key}': {why}");
    assert!(why.contains("would come within") && why.contains("mm of the drawing arm"), "{why}");
}
