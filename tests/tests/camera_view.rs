//! The picture checks the planner (issue 10): on test scenes (drawing-arm poses along a stroke,
//! several camera poses), the canvas grid points the planner's ray casting calls visible project
//! onto sheet pixels of the rendered image, and the hidden ones onto arm pixels: at least 99.5 %
//! agreement over the points more than 2 px from a silhouette edge.

use avatar_core::config::Config;
use camera::fixture::DrawingScene;
use camera::{Image, Intrinsics, Scene, Surface};
use nalgebra::Vector3;
use planner::{ArmOcclusion, CanvasGrid, Fov, Scorer, Weights};
use robot_model::{Data, Model, PackagePaths};

/// Whether every pixel within `r` of (x, y) shows the same surface (and is inside the image).
fn away_from_edges(img: &Image, x: usize, y: usize, r: usize) -> bool {
    if x < r || y < r || x + r >= img.width || y + r >= img.height {
        return false;
    }
    let s = img.surface_at(x, y);
    (y - r..=y + r).all(|yy| (x - r..=x + r).all(|xx| img.surface_at(xx, yy) == s))
}

#[test]
fn the_planners_visible_points_are_sheet_pixels_and_its_hidden_ones_arm_pixels() {
    let cfg = Config::load(&Config::default_path()).unwrap();
    let fixture = DrawingScene::new(&cfg, 12).unwrap();
    let model = Model::from_urdf(&cfg.robot.urdf).unwrap();
    let mut geometry =
        model.collision_geometry(&cfg.robot.urdf, &PackagePaths(cfg.robot.package_paths.clone())).unwrap();
    // As the planner process builds it: the links and the pen's barrel.
    geometry.push(planner::pen_barrel(&cfg, model.frame_id(&cfg.robot.flange_frame).unwrap()));
    let t_w_br = cfg.scene.drawing_arm.base.to_isometry();
    let mut occlusion = ArmOcclusion::new(&model, &geometry, t_w_br).unwrap();
    let mut data = Data::new(&model);
    let paper = &cfg.scene.paper;
    let grid = CanvasGrid::new(fixture.t_w_paper, paper.size_m, 96, 64);
    let fov = cfg.scene.camera.fov_deg;
    let fov = Fov { horizontal_rad: fov[0].to_radians(), vertical_rad: fov[1].to_radians(), near_m: 0.05 };
    let scorer = Scorer::new(Weights::default(), fov, &grid, &occlusion);
    let (w, h) = (640, 360);
    let k = Intrinsics::from_fov(w, h, cfg.scene.camera.fov_deg);
    let mut scene = Scene::new(&cfg, k, fixture.t_w_paper, fixture.canvas_size).unwrap();
    let mut img = Image::new(w, h);
    // The camera arm at its start pose and turned a little about four joints either way.
    let q0 = cfg.scene.camera_arm.q_start;
    let mut cameras = vec![q0];
    for (j, d) in [(0usize, 0.12), (0, -0.12), (1, 0.1), (3, -0.1), (5, 0.15)] {
        let mut q = q0;
        q[j] += d;
        cameras.push(q);
    }
    let (mut agree, mut total, mut hidden_total) = (0usize, 0usize, 0usize);
    let mut disagreements = Vec::new();
    for q_draw in fixture.poses.iter().step_by(2) {
        occlusion.update(&model, &mut data, q_draw);
        for q_cam in &cameras {
            let t_w_cam = scene.camera_pose(q_cam);
            scene.render(&mut img, q_draw, &t_w_cam, &fixture.canvas);
            let t_cam_w = t_w_cam.inverse();
            for p_w in grid.points_w() {
                let p_cam: Vector3<f64> = (t_cam_w * nalgebra::Point3::from(*p_w)).coords;
                let Some((x, y)) = k.project(&p_cam) else { continue };
                if x < 0.0 || y < 0.0 {
                    continue;
                }
                let (x, y) = (x as usize, y as usize);
                if !away_from_edges(&img, x, y, 2) {
                    continue;
                }
                let surface = img.surface_at(x, y);
                let visible = scorer.sees(&t_w_cam, &occlusion, p_w);
                let ok = if visible {
                    surface == Surface::Sheet as u8
                } else {
                    surface == Surface::DrawingArm as u8
                        || surface == Surface::Pen as u8
                        || surface == Surface::PenTip as u8
                };
                total += 1;
                hidden_total += !visible as usize;
                agree += ok as usize;
                if !ok && disagreements.len() < 5 {
                    disagreements.push((p_w.x, p_w.y, visible, surface));
                }
            }
        }
    }
    let fraction = agree as f64 / total as f64;
    println!("{agree} of {total} points agree ({:.3} %), {hidden_total} hidden", fraction * 100.0);
    assert!(total > 20_000, "{total} points compared");
    assert!(hidden_total > 500, "the scenes hide something: {hidden_total} hidden points");
    assert!(
        fraction >= 0.995,
        "{:.3} % agree; first disagreements (x, y, planner visible, surface): {disagreements:?}",
        fraction * 100.0
    );
}
