//! A planning step allocates nothing (STYLE.md rule 4), counted over many steps.

mod common;

use avatar_core::alloc_count::{CountingAllocator, count};
use nalgebra::Vector3;
use planner::*;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn planning_steps_do_not_allocate() {
    let mut s = common::scene();
    let paper = s.config.scene.paper.clone();
    let mut grid = CanvasGrid::new(paper.nominal.to_isometry(), paper.size_m, 32, 32);
    let arm = CameraArm::from_config(&s.config);
    let q_cam = s.config.scene.camera_arm.q_start;
    let mut planner = Planner::new(PlannerConfig::default(), arm, q_cam, &grid, &s.occlusion);
    let q0 = s.config.scene.drawing_arm.q_start;
    let ((), allocations) = count(|| {
        for k in 0..300 {
            let t = k as f64 * 0.033;
            let mut q = q0;
            q[0] += 0.3 * (0.5 * t).sin();
            q[3] += 0.2 * (0.7 * t).sin();
            let pen = s.pose_drawing_arm(&q);
            grid.mark_drawn_w(&Vector3::new(pen.x, pen.y, paper.nominal.xyz[2]), 0.0008, t);
            planner.step(&s.occlusion, &mut grid, &pen, t);
        }
    });
    assert_eq!(allocations, 0);
}

#[test]
fn camera_frames_with_clearance_do_not_allocate() {
    let s = common::scene();
    let mut cp = CameraPlanner::new(&s.config, CameraCondition::Autonomous).unwrap();
    let q0 = s.config.scene.drawing_arm.q_start;
    let mut q_cam = s.config.scene.camera_arm.q_start;
    cp.start_from(q_cam, [0.0; 7]);
    let paper = s.config.scene.paper.nominal.to_isometry();
    let ((), allocations) = count(|| {
        for k in 0..200 {
            let t = k as f64 * 0.033;
            let mut q = q0;
            q[0] += 0.3 * (0.5 * t).sin();
            let p = paper * nalgebra::Point3::new(0.1 + 0.001 * k as f64, 0.15, 0.0);
            cp.note_contact(&[p.x, p.y, p.z], t);
            let out = cp.frame(&FrameInput { now_s: t, drawing_q: q, drawing_fresh: k % 7 != 3, camera_q: q_cam });
            q_cam = out.q_target;
        }
    });
    assert_eq!(allocations, 0);
}

#[test]
fn backing_off_from_an_intruding_drawing_arm_does_not_allocate() {
    let s = common::scene();
    let mut cp = CameraPlanner::new(&s.config, CameraCondition::Stationary).unwrap();
    let q0 = s.config.scene.drawing_arm.q_start;
    let mut q_cam = s.config.scene.camera_arm.q_start;
    let ((), allocations) = count(|| {
        for k in 0..240 {
            // Joint 1 turns the drawing arm towards the stationary camera arm (+y) and back.
            let mut q = q0;
            q[0] += 0.6 * (std::f64::consts::PI * k as f64 / 240.0).sin();
            let out =
                cp.frame(&FrameInput { now_s: k as f64 * 0.033, drawing_q: q, drawing_fresh: true, camera_q: q_cam });
            q_cam = out.q_target;
        }
    });
    assert!(cp.backoff_frames > 0, "the camera never backed off");
    assert_eq!(allocations, 0);
}
