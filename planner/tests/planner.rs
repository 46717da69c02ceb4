//! Memory weights, the occluded-pen scene, candidate sampling and pruning.

mod common;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use planner::*;
use robot_model::ik::PandaIk;

/// A camera at `eye` looking at `target` (optical z towards it).
fn look_at(eye: Vector3<f64>, target: Vector3<f64>) -> Isometry3<f64> {
    let rot = UnitQuaternion::face_towards(&(target - eye), &Vector3::x());
    Isometry3::from_parts(Translation3::from(eye), rot)
}

#[test]
fn weights_follow_the_formula() {
    let w = Weights::default();
    assert_eq!(w.of(false, 100.0), 0.1);
    assert!((w.of(true, 0.0) - 1.0).abs() < 1e-15);
    assert!((w.of(true, 10.0) - (2.0 - (-1.8f64).exp())).abs() < 1e-15);
    assert!(w.of(true, 20.0) > w.of(true, 10.0));
}

#[test]
fn a_drawn_point_hidden_for_longer_wins() {
    let mut s = common::scene();
    s.pose_drawing_arm(&s.config.scene.drawing_arm.q_start.clone());
    let paper = &s.config.scene.paper;
    let mut grid = CanvasGrid::new(paper.nominal.to_isometry(), paper.size_m, 16, 16);
    // Two corner points, far from the arm at its start pose.
    let (ia, ib) = (0, grid.len() - 1);
    let (pa, pb) = (grid.points_w()[ia], grid.points_w()[ib]);
    let now = 10.0;
    // Cameras 0.15 m above each point with a 4-degree view: each sees only its own point.
    let fov = Fov { horizontal_rad: 4f64.to_radians(), vertical_rad: 4f64.to_radians(), near_m: 0.01 };
    let (cam_a, cam_b) = (look_at(pa + Vector3::z() * 0.15, pa), look_at(pb + Vector3::z() * 0.15, pb));
    let mut scorer = Scorer::new(Weights::default(), fov, &grid, &s.occlusion);
    assert!(scorer.sees(&cam_a, &s.occlusion, &pa) && scorer.sees(&cam_b, &s.occlusion, &pb));
    for (a_seen, b_seen, a_wins) in [(0.0, 8.0, true), (8.0, 0.0, false)] {
        grid.set_point(ia, true, a_seen);
        grid.set_point(ib, true, b_seen);
        scorer.prepare(&grid, now);
        let (sa, sb) = (scorer.score(&cam_a, &s.occlusion, &grid), scorer.score(&cam_b, &s.occlusion, &grid));
        let w = Weights::default();
        assert!((sa.score - w.of(true, now - a_seen)).abs() < 1e-12, "camera A sees exactly point A");
        assert!((sb.score - w.of(true, now - b_seen)).abs() < 1e-12, "camera B sees exactly point B");
        assert_eq!(sa.score > sb.score, a_wins);
    }
    // Seeing a point resets its memory: after A's camera looks, B's point (unseen longer) wins.
    grid.set_point(ia, true, 0.0);
    grid.set_point(ib, true, 5.0);
    assert_eq!(scorer.mark_seen(&cam_a, &s.occlusion, &mut grid, now), 1);
    assert_eq!(grid.last_seen_s()[ia], now);
    scorer.prepare(&grid, now);
    assert!(scorer.score(&cam_b, &s.occlusion, &grid).score > scorer.score(&cam_a, &s.occlusion, &grid).score);
}

#[test]
fn candidate_counts_and_acceleration_bounds() {
    for (n, count) in [(2, 125), (3, 343)] {
        let params = CandidateParams { n, ..CandidateParams::default() };
        let mut set = CandidateSet::new(params);
        let state = CameraState {
            t_w_cam: look_at(Vector3::new(0.2, 0.3, 0.5), Vector3::new(0.5, 0.0, 0.0)),
            v_w: Vector3::new(0.1, -0.05, 0.02),
            omega_w: Vector3::new(0.3, 0.0, -0.2),
        };
        // The pen far off-axis so the rotation limit is active.
        set.generate(&state, &Vector3::new(-0.5, 1.0, 0.0));
        let c = set.as_slice();
        assert_eq!(c.len(), count);
        let dt = params.dt_s;
        let mut distinct: Vec<[i64; 3]> = Vec::new();
        for k in c {
            let a_per_axis = k.a_w.abs().max();
            assert!(a_per_axis <= params.a_max_m_s2 + 1e-12);
            // On the grid {0, +-S_r, ..., +-n S_r}.
            let steps = k.a_w / params.step_m_s2();
            assert!((steps - steps.map(f64::round)).abs().max() < 1e-9);
            distinct.push(steps.map(|x| x.round() as i64).into());
            // Kinematics: p + v dt + a dt^2/2.
            let p = state.t_w_cam.translation.vector + state.v_w * dt + k.a_w * (0.5 * dt * dt);
            assert!((k.next.t_w_cam.translation.vector - p).norm() < 1e-12);
            assert!((k.next.v_w - (state.v_w + k.a_w * dt)).norm() < 1e-12);
            // Rotation: the angular acceleration bound, and the orientation it produces.
            let alpha = (k.next.omega_w - state.omega_w) / dt;
            assert!(alpha.norm() <= params.alpha_max_rad_s2 * (1.0 + 1e-9));
            let r = UnitQuaternion::from_scaled_axis(k.next.omega_w * dt) * state.t_w_cam.rotation;
            assert!(r.angle_to(&k.next.t_w_cam.rotation) < 1e-12);
        }
        distinct.sort();
        distinct.dedup();
        assert_eq!(distinct.len(), count, "every acceleration once");
    }
}

#[test]
fn rotation_converges_on_the_pen_without_overshoot_blowup() {
    let params = CandidateParams::default();
    let mut set = CandidateSet::new(params);
    let pen = Vector3::new(0.45, 0.0, -0.05);
    let mut state = CameraState::at_rest(look_at(Vector3::new(0.2, 0.4, 0.5), Vector3::new(0.9, 0.9, 0.3)));
    let angle = |s: &CameraState| (s.t_w_cam.rotation * Vector3::z()).angle(&(pen - s.t_w_cam.translation.vector));
    let start = angle(&state);
    for _ in 0..60 {
        set.generate(&state, &pen);
        state = set.as_slice()[params.count() / 2].next; // zero acceleration
    }
    assert!(start > 0.5);
    assert!(angle(&state) < 1e-3, "optical axis still {} rad off the pen", angle(&state));
}

struct Occluded {
    s: common::Scene,
    grid: CanvasGrid,
    pen: Vector3<f64>,
    q_cam: [f64; 7],
}

/// The drawing arm with its pen on the paper's centre, a stroke drawn around it 5 s ago, and the
/// camera arm placed (fixed-seed search near its start pose) so that the drawing arm hides the
/// pen tip from the camera while the tip is in its field of view.
fn occluded_scene() -> Occluded {
    let mut s = common::scene();
    let ik = PandaIk::default();
    let paper = s.config.scene.paper.clone();
    let t_w_paper = paper.nominal.to_isometry();
    let centre_w = (t_w_paper * Point3::new(0.5 * paper.size_m[0], 0.5 * paper.size_m[1], 0.0)).coords;
    let t_br_flange = Isometry3::from_parts(
        Translation3::from(
            s.t_w_bR.inverse_transform_point(&Point3::from(centre_w)).coords
                + Vector3::z() * s.config.scene.pen.length_m,
        ),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
    );
    let qd = ik
        .solve_case_consistent(&t_br_flange, std::f64::consts::FRAC_PI_4, &s.config.scene.drawing_arm.q_start)
        .unwrap();
    let pen = s.pose_drawing_arm(&qd);
    assert!((pen - centre_w).norm() < 1e-9);
    let mut grid = CanvasGrid::new(t_w_paper, paper.size_m, 32, 32);
    for k in 0..200 {
        let a = k as f64 / 200.0 * std::f64::consts::TAU;
        let p = [0.5 * paper.size_m[0] + 0.04 * a.cos(), 0.5 * paper.size_m[1] + 0.04 * a.sin()];
        grid.mark_drawn(p, s.config.scene.pen.width_m, 0.0);
    }
    let arm = CameraArm::from_config(&s.config);
    let fov = Fov::default();
    let q0 = s.config.scene.camera_arm.q_start;
    let mut rng = common::SplitMix(7);
    let q_cam = (0..20_000)
        .map(|_| -> [f64; 7] { std::array::from_fn(|j| q0[j] + rng.uniform(-0.6, 0.6)) })
        .find(|q| {
            let t = arm.t_w_base * ik.fk_flange(q) * arm.t_flange_cam;
            let p_cam = t.inverse_transform_point(&Point3::from(pen)).coords;
            q[1].abs() > 0.2
                && fov.contains(&p_cam)
                && p_cam.norm() > 0.4
                && s.occlusion.segment_blocked(&t.translation.vector, &pen)
                // Robustly hidden: also from 2 cm off along every axis, not just grazing.
                && (0..6).all(|k| {
                    let mut d = Vector3::zeros();
                    d[k / 2] = if k % 2 == 0 { 0.02 } else { -0.02 };
                    s.occlusion.segment_blocked(&(t.translation.vector + d), &pen)
                })
        })
        .expect("an occluded camera configuration");
    Occluded { s, grid, pen, q_cam }
}

#[test]
fn the_planner_moves_the_camera_until_it_sees_the_pen() {
    let Occluded { s, mut grid, pen, q_cam } = occluded_scene();
    let arm = CameraArm::from_config(&s.config);
    let mut planner = Planner::new(PlannerConfig::default(), arm, q_cam, &grid, &s.occlusion);
    let dt = planner.config().candidates.dt_s;
    assert!(!planner.scorer().sees(&planner.state().t_w_cam, &s.occlusion, &pen));
    let (mut seen_at, mut held) = (None, 0);
    for frame in 0..30 {
        let now = 5.0 + frame as f64 * dt;
        let out = planner.step(&s.occlusion, &mut grid, &pen, now);
        // Accelerating hard towards the view, the camera can outrun the joint-speed bound for a
        // frame: then nothing is reachable and it stops (holds) for that frame.
        held += out.candidate.is_none() as usize;
        if frame == 0 {
            println!(
                "frame 0: current quality {:.4}, best {:.4}, {} reachable, {} evaluated",
                out.current.quality, out.score.quality, out.reachable, out.evaluated
            );
            assert!(out.score.quality > out.current.quality);
        }
        // The joint target really puts the camera at the chosen pose.
        let t = arm.t_w_base * PandaIk::default().fk_flange(&out.q_target) * arm.t_flange_cam;
        assert!((t.translation.vector - out.t_w_cam.translation.vector).norm() < 1e-9);
        assert!(t.rotation.angle_to(&out.t_w_cam.rotation) < 1e-9);
        if planner.scorer().sees(&out.t_w_cam, &s.occlusion, &pen) {
            seen_at = Some(frame);
            println!(
                "pen tip seen at frame {frame} ({:.3} s), quality {:.4}",
                (frame + 1) as f64 * dt,
                out.score.quality
            );
            break;
        }
    }
    assert!(seen_at.is_some(), "the pen tip is still hidden after 30 frames");
    assert!(held <= 3, "{held} frames without a reachable candidate");
}

#[test]
fn pruning_does_not_change_the_best_score() {
    for n in [2, 3] {
        let Occluded { s, grid, pen, q_cam } = occluded_scene();
        let arm = CameraArm::from_config(&s.config);
        let mut results = Vec::new();
        for bound_pruning in [true, false] {
            let config = PlannerConfig {
                bound_pruning,
                candidates: CandidateParams { n, ..CandidateParams::default() },
                ..PlannerConfig::default()
            };
            let mut grid = grid.clone();
            let mut planner = Planner::new(config, arm, q_cam, &grid, &s.occlusion);
            let mut scores = Vec::new();
            for frame in 0..10 {
                let out = planner.step(&s.occlusion, &mut grid, &pen, 5.0 + frame as f64 * 0.033);
                scores.push((out.score.score, out.reachable, out.evaluated));
            }
            results.push(scores);
        }
        for (p, f) in results[0].iter().zip(&results[1]) {
            assert!((p.0 - f.0).abs() < 1e-9, "pruned {} vs full {}", p.0, f.0);
            assert_eq!(p.1, f.1);
            assert!(p.2 <= f.2);
        }
        println!("n = {n}: evaluated with pruning {:?}", results[0].iter().map(|r| r.2).collect::<Vec<_>>());
    }
}

#[test]
fn mark_drawn_marks_the_nearest_point_and_the_pen_disc() {
    let mut grid = CanvasGrid::new(Isometry3::identity(), [0.32, 0.32], 32, 32); // 1 cm spacing
    assert_eq!(grid.mark_drawn([0.052, 0.031], 0.0008, 1.0), 1);
    assert!(grid.drawn()[3 * 32 + 5]);
    assert_eq!(grid.last_seen_s()[3 * 32 + 5], 1.0);
    assert_eq!(grid.mark_drawn([0.052, 0.031], 0.0008, 2.0), 0, "already drawn");
    // A 3 cm wide pen centred on a grid point marks the 3 x 3 block within 1.5 cm... and the
    // diagonal ones at 1.41 cm.
    assert_eq!(grid.mark_drawn([0.205, 0.205], 0.03, 3.0), 9);
    assert_eq!(grid.mark_drawn([-0.01, 0.1], 0.0008, 3.0), 0, "off the sheet");
    assert_eq!(grid.mark_drawn_w(&Vector3::new(0.105, 0.105, 0.0), 0.0008, 4.0), 1);
}

#[test]
fn shared_visibility_gives_every_candidate_exactly_its_own_score() {
    let Occluded { mut s, grid, pen, q_cam } = occluded_scene();
    let arm = CameraArm::from_config(&s.config);
    let ik = PandaIk::default();
    let params = CandidateParams::default();
    let mut set = CandidateSet::new(params);
    let mut scorer = Scorer::new(Weights::default(), Fov::default(), &grid, &s.occlusion);
    scorer.prepare(&grid, 6.0);
    let mut rng = common::SplitMix(21);
    let (mut compared, mut undecided, mut blocked) = (0, 0, 0);
    for trial in 0..12 {
        // Drawing arm moved a little, camera arm near the occluded pose, moving.
        let q_draw: [f64; 7] = std::array::from_fn(|j| s.config.scene.drawing_arm.q_start[j] + rng.uniform(-0.3, 0.3));
        if trial > 0 {
            s.pose_drawing_arm(&q_draw);
        }
        let q: [f64; 7] = std::array::from_fn(|j| q_cam[j] + rng.uniform(-0.2, 0.2));
        let state = CameraState {
            t_w_cam: arm.t_w_base * ik.fk_flange(&q) * arm.t_flange_cam,
            v_w: Vector3::new(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)),
            omega_w: Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)),
        };
        set.generate(&state, &pen);
        let c = set.as_slice();
        let c0 = c[c.len() / 2].next.t_w_cam.translation.vector;
        let delta = c.iter().map(|k| (k.next.t_w_cam.translation.vector - c0).norm()).fold(0.0, f64::max) + 1e-5;
        scorer.clear_region();
        let plain: Vec<f64> = c.iter().map(|k| scorer.score(&k.next.t_w_cam, &s.occlusion, &grid).score).collect();
        let (_, b, u) = scorer.prepare_region(&s.occlusion, &grid, &c0, delta);
        blocked += b;
        undecided += u;
        for (k, want) in c.iter().zip(&plain) {
            let got = scorer.score(&k.next.t_w_cam, &s.occlusion, &grid).score;
            assert!((got - want).abs() < 1e-9, "trial {trial}: shared {got} vs own rays {want}");
            compared += 1;
        }
    }
    println!(
        "{compared} candidate scores equal; per step {:.0} of 1024 points blocked for all, {:.0} undecided",
        blocked as f64 / 12.0,
        undecided as f64 / 12.0
    );
    assert!(blocked > 0, "the scene blocks something");
}

#[test]
fn the_report_scores_a_pose_as_the_search_does_under_both_objectives() {
    // `Scorer::assess` (the reports) and `Scorer::score` (the search) are one formula: the same
    // score under the scorer's objective, and the seed's quality whichever objective scores.
    let Occluded { s, grid, pen, q_cam } = occluded_scene();
    let arm = CameraArm::from_config(&s.config);
    let ik = PandaIk::default();
    let view = planner::frame::view_model(&s.config);
    let mut seed =
        Scorer::new(Weights::default(), Fov::default(), &grid, &s.occlusion).with_view(view, Objective::Seed);
    let mut readable =
        Scorer::new(Weights::default(), Fov::default(), &grid, &s.occlusion).with_view(view, Objective::Readable);
    for sc in [&mut seed, &mut readable] {
        sc.prepare(&grid, 6.0);
        sc.set_pen_tip(&pen);
    }
    let mut rng = common::SplitMix(5);
    let (mut seen, mut tip_seen) = (0, 0);
    for _ in 0..40 {
        let q: [f64; 7] = std::array::from_fn(|j| q_cam[j] + rng.uniform(-0.4, 0.4));
        let t = arm.t_w_base * ik.fk_flange(&q) * arm.t_flange_cam;
        let (a_seed, a_read) = (seed.assess(&t, &s.occlusion, &grid), readable.assess(&t, &s.occlusion, &grid));
        let (s_seed, s_read) = (seed.score(&t, &s.occlusion, &grid), readable.score(&t, &s.occlusion, &grid));
        assert!((a_seed.score.score - s_seed.score).abs() < 1e-9, "seed: {a_seed:?} vs {s_seed:?}");
        assert!((a_read.score.score - s_read.score).abs() < 1e-9, "readable: {a_read:?} vs {s_read:?}");
        assert!(
            (a_read.seed_quality - s_seed.quality).abs() < 1e-12
                && (a_seed.readable_quality - s_read.quality).abs() < 1e-9
        );
        seen += (s_read.score > 0.0) as usize;
        tip_seen += readable.sees(&t, &s.occlusion, &pen) as usize;
    }
    assert!(seen > 10 && tip_seen > 0, "the poses see the sheet ({seen}) and the tip ({tip_seen})");
}

#[test]
fn a_camera_arm_where_the_analytic_ik_cannot_step_still_moves_by_its_redundancy() {
    // Where the square's camera froze for 15 s (joint 2 at -0.23 rad, joint 4 folded to -2.87):
    // with q7 held, a millimetre's move needs joints 1 and 3 to turn 0.1-0.5 rad, or has no
    // solution, so no q7 the analytic IK tries steps within a frame's joint speed. The planner's
    // reach carries small moves and turns of the camera by the whole arm instead.
    let s = common::scene();
    let paper = &s.config.scene.paper;
    let grid = CanvasGrid::new(paper.nominal.to_isometry(), paper.size_m, 8, 8);
    let arm = CameraArm::from_config(&s.config);
    let q = [-0.78506, -0.22831, -0.61439, -2.86922, 1.56440, 2.60624, -1.43618];
    let planner = Planner::new(PlannerConfig::default(), arm, q, &grid, &s.occlusion);
    let ik = PandaIk::default();
    let t = arm.t_w_base * ik.fk_flange(&q) * arm.t_flange_cam;
    let cfg = planner.config();
    let dq_frame: Vec<f64> = cfg.dq_max_rad_s.iter().map(|v| v * cfg.candidates.dt_s).collect();
    let moves = [
        Translation3::new(0.002, 0.0, 0.0) * t,
        Translation3::new(-0.002, 0.0, 0.0) * t,
        Translation3::new(0.0, 0.0, 0.002) * t,
        Translation3::new(0.0, -0.002, 0.001) * t,
        Isometry3::from_parts(t.translation, UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.01) * t.rotation),
    ];
    for (k, target) in moves.iter().enumerate() {
        // The analytic IK alone (as before): no q7 of those tried gives a step within a frame.
        let analytic = [0.0, 0.5, -0.5, 1.0, -1.0].iter().any(|f| {
            let t_base = arm.t_w_base.inverse() * target;
            ik.solve_tool_case_consistent(&t_base, &arm.t_flange_cam, q[6] + f * dq_frame[6], &q)
                .is_ok_and(|s| (0..7).all(|j| (s[j] - q[j]).abs() <= dq_frame[j]))
        });
        assert!(!analytic, "move {k}: the analytic IK reaches it after all");
        let r = planner.reach(target, &q).unwrap_or_else(|| panic!("move {k}: not reached"));
        let got = arm.t_w_base * ik.fk_flange(&r) * arm.t_flange_cam;
        assert!((got.translation.vector - target.translation.vector).norm() <= 5e-4, "move {k}: {got:?}");
        assert!(got.rotation.angle_to(&target.rotation) <= 1e-3, "move {k}");
        assert!((0..7).all(|j| (r[j] - q[j]).abs() <= dq_frame[j] + 1e-12), "move {k}: {r:?} from {q:?}");
    }
    // A move that would fold joint 4 deeper into the joint margin's band (its edge at -2.872) is
    // still refused.
    assert_eq!(planner.reach(&(Translation3::new(0.0, 0.002, -0.001) * t), &q), None);
}
