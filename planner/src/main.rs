//! `planner`: the camera planner, as its own process, one camera frame (33 ticks) at a time
//! (what it reads, writes and keeps: `planner::process`).
//!
//! ```text
//! planner [--config FILE] [--run-id ID] [--out DIR] [--mode lockstep|realtime]
//!         [--camera st|te|au] [--keys FILE | --page-keys]
//! planner --check [--config FILE] [--camera te --keys FILE]
//! planner --hindsight RUN_DIR [--config FILE] [--stride N]
//! ```
//! At the end it writes `planner_summary.json` into `--out`.

use std::path::PathBuf;
use std::process::ExitCode;

use avatar_core::cli::ProcessArgs;
use avatar_core::config::Config;
use avatar_core::{runtime, shutdown};
use clap::Parser;
use planner::process::PlannerProcess;
use planner::teleop::KeyScript;
use shm_types::CameraCondition;

/// The camera planner: where the camera arm should look from, every camera frame.
#[derive(Debug, clap::Parser)]
#[command(version)]
struct Options {
    #[command(flatten)]
    common: ProcessArgs,
    /// Where planner_summary.json and planner_canvas.json go.
    #[arg(long, value_name = "DIR", default_value = ".")]
    out: PathBuf,
    /// The camera condition: au (automatic viewpoint), st (stationary), te (teleoperated by keys).
    #[arg(long, value_name = "COND", default_value = "au", value_parser = avatar_core::cli::camera())]
    camera: CameraCondition,
    /// A key script for --camera te instead of the terminal (see planner::teleop).
    #[arg(long, value_name = "FILE")]
    keys: Option<PathBuf>,
    /// For --camera te: the keys pressed on the operator's web page (`avatar console`) instead of
    /// the terminal.
    #[arg(long, conflicts_with = "keys")]
    page_keys: bool,
    /// Load and check the config and --keys as a run would, print `planner check ok: ...` and
    /// exit (no shared memory).
    #[arg(long)]
    check: bool,
    /// The best fixed camera pose in hindsight over the finished run in RUN_DIR (its log.mcap and
    /// metrics.json; `planner::hindsight`): prints one JSON line and exits (no shared memory).
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["check", "keys", "page_keys"])]
    hindsight: Option<PathBuf>,
    /// Survey the fixed views of the sheet the camera arm can reach (`planner::survey`): print the
    /// stationary pose's view and the best views found, one JSON line each, and exit.
    #[arg(long, conflicts_with_all = ["check", "keys", "page_keys", "hindsight"])]
    survey: bool,
    /// --survey: how many of the best views to print.
    #[arg(long, value_name = "N", default_value_t = 10, requires = "survey")]
    top: usize,
    /// --hindsight: score every N-th camera frame while searching (the winner is scored on all).
    #[arg(long, value_name = "N", default_value_t = 4, requires = "hindsight")]
    stride: usize,
}

/// Counts the loop's allocations (only while the loop thread counts): the summary reports them.
#[global_allocator]
static GLOBAL: avatar_core::alloc_count::CountingAllocator = avatar_core::alloc_count::CountingAllocator;

/// The drawing arm with the pen at the sheet's centre and towards its corners (a fifth of the
/// sheet in from each edge), for the survey's clearance and occlusion.
fn survey_drawing_poses(cp: &planner::CameraPlanner, cfg: &Config) -> Vec<[f64; 7]> {
    let [w, h] = cfg.scene.paper.size_m;
    let pts: Vec<[f64; 2]> =
        [(0.5, 0.5), (0.2, 0.2), (0.8, 0.2), (0.2, 0.8), (0.8, 0.8)].iter().map(|&(a, b)| [a * w, b * h]).collect();
    cp.drawing_poses_at(&pts, &cfg.scene.drawing_arm.q_start)
}

fn fmt_position(t: &nalgebra::Isometry3<f64>) -> String {
    let p = t.translation.vector;
    format!("the camera at ({:.2}, {:.2}, {:.2}) m in the world", p.x, p.y, p.z)
}

fn view_json(kind: &str, v: &planner::survey::SurveyedView) -> serde_json::Value {
    let r = |x: f64| (x * 1000.0).round() / 1000.0;
    let p = v.t_w_cam.translation.vector;
    serde_json::json!({
        "view": kind,
        "position_m": [r(p.x), r(p.y), r(p.z)],
        "height_m": r(v.height_m),
        "q": v.q.map(r),
        "px_per_mm_min": r(v.px_per_mm_min),
        "px_per_mm_mean": r(v.px_per_mm_mean),
        "sheet_in_view": r(v.sheet_in_view),
        "sheet_share": r(v.sheet_share),
        "hidden": r(v.hidden),
        "clearance_m": r(v.clearance_m),
    })
}

fn main() -> ExitCode {
    runtime::main("planner", run)
}

fn run() -> Result<(), String> {
    let Options { common, out, camera, keys, page_keys, check, hindsight, stride, survey, top } = Options::parse();
    if survey {
        let cfg = Config::load(&common.config).map_err(|e| e.to_string())?;
        let mut cp = planner::CameraPlanner::new(&cfg, CameraCondition::Stationary)?;
        let poses = survey_drawing_poses(&cp, &cfg);
        let t_st = cp.camera_pose(&cfg.scene.camera_arm.q_start);
        let st = cp.view_of(&t_st, &poses);
        println!("{}", view_json("stationary", &st));
        for v in cp.survey(&poses).iter().take(top) {
            println!("{}", view_json("reachable", v));
        }
        return Ok(());
    }
    if let Some(run) = hindsight {
        let cfg = Config::load(&common.config).map_err(|e| e.to_string())?;
        let rec = planner::hindsight::read_run(&cfg, &run)?;
        let best = planner::hindsight::Hindsight::new(&cfg, &rec)?.best(stride)?;
        let e = |v: &planner::hindsight::Evaluation| serde_json::json!({"quality": v.quality, "clearance_min_m": v.clearance_min_m, "frames": v.frames});
        println!(
            "{}",
            serde_json::json!({
                "q": best.q,
                "position_m": best.t_w_cam.translation.vector.as_slice(),
                "best": e(&best.value),
                "stationary": e(&best.stationary),
                "evaluated": best.evaluated,
            })
        );
        return Ok(());
    }
    if keys.is_some() && camera != CameraCondition::Teleoperated {
        return Err(format!("--keys only applies to --camera te, not {}", camera.as_str()));
    }
    if page_keys && camera != CameraCondition::Teleoperated {
        return Err(format!("--page-keys only applies to --camera te, not {}", camera.as_str()));
    }
    let cfg = Config::load(&common.config).map_err(|e| e.to_string())?;
    if check {
        let mut cp = planner::CameraPlanner::new(&cfg, camera)?;
        let poses = survey_drawing_poses(&cp, &cfg);
        let legible = cfg.camera.legible_px_per_mm;
        let readable = |v: &planner::survey::SurveyedView| v.sheet_in_view >= 0.999 && v.px_per_mm_min >= legible;
        // The stationary pose is where every condition starts: when it shows the whole sheet
        // legibly, the cell can; only otherwise is the whole survey run, for the reason.
        let t_st = cp.camera_pose(&cfg.scene.camera_arm.q_start);
        let st = cp.view_of(&t_st, &poses);
        let best = if readable(&st) { Some(st) } else { cp.survey(&poses).into_iter().next() };
        match best {
            Some(v) if readable(&v) => {}
            Some(v) => {
                return Err(format!(
                    "the camera arm cannot show the whole sheet legibly (at least camera.legible_px_per_mm = {legible} \
                     px/mm) from any pose it reaches clear of the drawing arm: the best view found shows {:.0} % of \
                     the sheet at {:.2} px/mm at the least, from {} (check scene.camera_arm.base, scene.camera.mount, \
                     scene.camera.fov_deg and scene.camera.resolution)",
                    v.sheet_in_view * 100.0,
                    v.px_per_mm_min,
                    fmt_position(&v.t_w_cam)
                ));
            }
            None => {
                return Err("the camera arm reaches no pose that looks at the sheet clear of the drawing arm \
                            (check scene.camera_arm.base and scene.camera.mount)"
                    .into());
            }
        }
        let keys = match &keys {
            Some(p) => format!("{} key events", KeyScript::load(p)?.len()),
            None => "no key script".to_string(),
        };
        println!("planner check ok: camera {}, {keys}", camera.as_str());
        return Ok(());
    }
    let run_id = common.run_id.ok_or("--run-id ID (or AVATAR_RUN_ID) is required")?;
    let mode = common.mode.unwrap_or(cfg.run.mode);
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create --out {}: {e}", out.display()))?;
    shutdown::install();
    let task = PlannerProcess::new(&cfg, mode, &run_id, camera, keys.as_deref(), page_keys, &out)?;
    runtime::run(task, &run_id, mode, &cfg.planner.process.rt_request(mode), Some(&out)).map(|_| ())
}
