//! One planning step (`cargo bench -p planner`): n = 2 (125 candidates) and n = 3 (343) against a
//! 32 x 32 canvas grid and the drawing arm's full link meshes, in the occluded scene of the tests
//! (drawing arm's pen on the paper's centre, a stroke around it, the camera arm at its start
//! pose). Targets: < 8 ms (n = 2) and < 20 ms (n = 3) on one core. Each call restores the same
//! planner and grid state, so every sample plans the same frame. Variants: scoring every
//! candidate; bound pruning with rays cast per candidate for every point; bound pruning with the
//! grid classified once for all candidates (the default); and that with the clearance check (what
//! the planner process runs).

use avatar_core::bench::{machine, measure, pin, report};
use avatar_core::config::Config;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use planner::*;
use robot_model::ik::PandaIk;
use robot_model::{Data, Model, PackagePaths};

fn main() {
    println!("planner benchmarks on {}", machine());
    pin(1);
    let config = Config::load(&Config::default_path()).unwrap();
    let urdf = robot_model::panda_urdf_path();
    let model = Model::from_urdf(&urdf).unwrap();
    let geometry = model.collision_geometry(&urdf, &PackagePaths::default()).unwrap();
    let t_w_br = config.scene.drawing_arm.base.to_isometry();
    let mut occlusion = ArmOcclusion::new(&model, &geometry, t_w_br).unwrap();
    let mut data = Data::new(&model);
    let ik = PandaIk::default();
    let paper = &config.scene.paper;
    let t_w_paper = paper.nominal.to_isometry();
    let centre_w = (t_w_paper * Point3::new(0.5 * paper.size_m[0], 0.5 * paper.size_m[1], 0.0)).coords;
    let t_br_flange = Isometry3::from_parts(
        Translation3::from(
            t_w_br.inverse_transform_point(&Point3::from(centre_w)).coords + Vector3::z() * config.scene.pen.length_m,
        ),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
    );
    let qd =
        ik.solve_case_consistent(&t_br_flange, std::f64::consts::FRAC_PI_4, &config.scene.drawing_arm.q_start).unwrap();
    occlusion.update(&model, &mut data, &qd);
    let pen = centre_w;
    let mut grid = CanvasGrid::new(t_w_paper, paper.size_m, 32, 32);
    for k in 0..200 {
        let a = k as f64 / 200.0 * std::f64::consts::TAU;
        grid.mark_drawn([0.5 * paper.size_m[0] + 0.04 * a.cos(), 0.5 * paper.size_m[1] + 0.04 * a.sin()], 0.0008, 0.0);
    }
    println!(
        "{} link meshes, {} triangles, grid {} points",
        occlusion.links().len(),
        occlusion.triangle_count(),
        grid.len()
    );
    let arm = CameraArm::from_config(&config);
    let q_cam = config.scene.camera_arm.q_start;
    let flange = model.frame_id("panda_link8").unwrap();
    for (n, target_ms) in [(2usize, 8.0), (3, 20.0)] {
        // Scoring every candidate; with bound pruning; and as the planner process runs it, with
        // pruning and the clearance check of every IK-reachable candidate.
        // The last row again under the readable objective (`[planner] objective`, the default
        // of the shipped config: each point weighted by its projected resolution, the pen-tip
        // term and the keep-away factor from the clearance).
        for (bound_pruning, with_clearance, shared_visibility, objective) in [
            (false, false, true, Objective::Seed),
            (true, false, false, Objective::Seed),
            (true, false, true, Objective::Seed),
            (true, true, true, Objective::Seed),
            (true, true, true, Objective::Readable),
        ] {
            let cfg = PlannerConfig {
                bound_pruning,
                shared_visibility,
                candidates: CandidateParams { n, ..CandidateParams::default() },
                view: frame::view_model(&config),
                objective,
                ..PlannerConfig::default()
            };
            let mut planner = Planner::new(cfg, arm, q_cam, &grid, &occlusion);
            if with_clearance {
                let mut cl = Clearance::new(
                    frame::clearance_config(&config),
                    &model,
                    &geometry,
                    flange,
                    t_w_br,
                    arm.t_w_base,
                    arm.t_flange_cam,
                )
                .unwrap();
                cl.update_drawing_arm(&qd);
                planner = planner.with_clearance(cl);
            }
            let mut g = grid.clone();
            // Count the rays of one step.
            planner.scorer_mut().reset_counters();
            let out = planner.step(&occlusion, &mut g, &pen, 5.0);
            let (segments, casts) = planner.scorer().counters();
            let (clear, blocked, undecided) = planner.shared_visibility_counts();
            let m = measure(15, 60.0, || {
                planner.reset(q_cam);
                g.clone_from(&grid);
                planner.step(&occlusion, &mut g, &pen, 5.0).score.score
            });
            let name = format!(
                "plan step n={n} ({} cand.){}{}{}, {} objective",
                cfg.candidates.count(),
                if bound_pruning { ", bound pruning" } else { "" },
                if shared_visibility { "" } else { ", rays per candidate" },
                if with_clearance { ", clearance" } else { "" },
                objective.as_str()
            );
            report(&name, &m, Some(target_ms * 1e6));
            println!(
                "    grid points for all candidates at once: {clear} clear, {blocked} blocked, {undecided} cast per candidate"
            );
            println!(
                "    {} reachable, {} evaluated, {segments} segments ({casts} BVH casts) per step: {:.1} Msegments/s, {:.1} M BVH casts/s; quality {:.3} -> {:.3}",
                out.reachable,
                out.evaluated,
                segments as f64 / m.median_ns * 1e3,
                casts as f64 / m.median_ns * 1e3,
                out.current.quality,
                out.score.quality
            );
        }
    }
    // Raw ray throughput: segments from the start camera to every grid point, repeated.
    let t_w_cam = arm.t_w_base * ik.fk_flange(&q_cam) * arm.t_flange_cam;
    let c = t_w_cam.translation.vector;
    let mut scratch = occlusion.origin_scratch();
    let m = measure(15, 40.0, || {
        occlusion.prepare_origin(&c, &mut scratch);
        grid.points_w().iter().filter(|p| occlusion.blocked_from(&mut scratch, p)).count()
    });
    report("1024 segments camera->grid", &m, None);
    println!("    {:.1} Msegments/s", grid.len() as f64 / m.median_ns * 1e3);
}
