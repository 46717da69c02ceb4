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
