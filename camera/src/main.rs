//! `camera`: what the camera on the camera arm sees, rendered and encoded every camera frame
//! (what it reads, writes and keeps: `camera::process`).
//!
//! ```text
//! camera [--config FILE] [--run-id ID] [--out DIR] [--mode lockstep|realtime]
//! ```
//! At the end it writes `camera_summary.json` into `--out`.

use std::path::PathBuf;
use std::process::ExitCode;

use avatar_core::cli::ProcessArgs;
use avatar_core::config::Config;
use avatar_core::{runtime, shutdown};
use camera::process::CameraProcess;
use clap::Parser;

/// The camera: the view from the camera arm, as images and H.264 video.
#[derive(Debug, clap::Parser)]
#[command(version)]
struct Options {
    #[command(flatten)]
    common: ProcessArgs,
    /// Where camera_summary.json goes.
    #[arg(long, value_name = "DIR", default_value = ".")]
    out: PathBuf,
}

/// Counts the loop's allocations (only while the loop thread counts): the summary reports them.
#[global_allocator]
static GLOBAL: avatar_core::alloc_count::CountingAllocator = avatar_core::alloc_count::CountingAllocator;

fn main() -> ExitCode {
    runtime::main("camera", run)
}

fn run() -> Result<(), String> {
    let Options { common, out } = Options::parse();
    let run_id = common.run_id.ok_or("--run-id ID (or AVATAR_RUN_ID) is required")?;
    let cfg = Config::load(&common.config).map_err(|e| e.to_string())?;
    let mode = common.mode.unwrap_or(cfg.run.mode);
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create --out {}: {e}", out.display()))?;
    shutdown::install();
    let task = CameraProcess::new(&cfg, mode, &run_id)?;
    runtime::run(task, &run_id, mode, &cfg.camera.process.rt_request(mode), Some(&out)).map(|_| ())
}
