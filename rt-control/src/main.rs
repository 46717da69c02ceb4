//! `rt-control`: the 1 kHz torque loop of both arms, as its own process.
//!
//! ```text
//! rt-control [--config FILE] [--run-id ID] [--out DIR] [--mode lockstep|realtime]
//! ```
//! Reads `robot/state` and `tablet/pen_target`; writes `robot/command`, `control/feedback` and
//! `control/paper_calibration`. In lockstep it answers every tick and, on ticks that carry a pen
//! target (every `1 / (tablet.rate_hz * period)`), first waits for that target, so the whole
//! stack advances on the simulator's tick. In realtime the robot is the clock, as it is for
//! libfranka's control callback: the loop sleeps until the next state arrives, answers the newest
//! and waits for nobody else. Ends on SIGTERM/SIGINT or when the robot side goes silent, and
//! writes `rt_control_summary.json` (phases, rejections, cycle compute, and wake-up latency: how
//! long after the robot sent a state the loop woke) into `--out`.

use std::path::PathBuf;
use std::process::ExitCode;

use avatar_core::cli::ProcessArgs;
use avatar_core::config::Config;
use avatar_core::{runtime, shutdown};
use clap::Parser;
use rt_control::process::Controller;

/// Counts the loop's allocations (only while the loop thread counts): the summary reports them.
#[global_allocator]
static GLOBAL: avatar_core::alloc_count::CountingAllocator = avatar_core::alloc_count::CountingAllocator;

fn main() -> ExitCode {
    runtime::main("rt-control", run)
}

/// The 1 kHz torque loop of both arms.
#[derive(Debug, clap::Parser)]
#[command(version)]
struct Options {
    #[command(flatten)]
    common: ProcessArgs,
    /// Where rt_control_summary.json goes.
    #[arg(long, value_name = "DIR", default_value = ".")]
    out: PathBuf,
}

fn run() -> Result<(), String> {
    let Options { common, out } = Options::parse();
    let run_id = common.run_id.ok_or("--run-id ID (or AVATAR_RUN_ID) is required")?;
    let cfg = Config::load(&common.config).map_err(|e| e.to_string())?;
    let mode = common.mode.unwrap_or(cfg.run.mode);
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create --out {}: {e}", out.display()))?;
    shutdown::install();
    let controller = Controller::new(&cfg, mode, &run_id)?;
    runtime::run(controller, &run_id, mode, &cfg.control.process.rt_request(mode), Some(&out)).map(|_| ())
}
