//! `sim`: the simulator process. Publishes both arms' state every tick and takes the tick's
//! torque command back, in lockstep or realtime mode (DESIGN.md "Timing contract").
//!
//! ```text
//! sim [--config FILE] [--run-id ID] [--out DIR] [--mode lockstep|realtime]
//!     [--duration-s S] [--controller external|none] [--fci [ADDR]]
//! ```
//! `--fci` (or `[sim] fci = true`) serves over the Franka Control Interface the arms the
//! config's `[arms]` puts on FCI, or both arms when it puts none there, at their `[arms.*]`
//! addresses (`ADDR` replaces the drawing arm's): libfranka, or rt-control's FCI backend,
//! connects to the simulated arm as to a robot. Realtime only.
//! `--controller none` runs without a controller: the arms stay braked (the idle robot). With an
//! external controller, lockstep waits for the first command before tick 0 advances.
//! At the end it writes `ink.png` and `sim_summary.json` into `--out`; the summary holds the
//! count and a digest of every state published, which a reader of the run's log checks against.

use std::path::PathBuf;
use std::process::ExitCode;

use avatar_core::cli::{ProcessArgs, seconds};
use avatar_core::config::Config;
use avatar_core::{runtime, shutdown};
use clap::Parser;
use sim::Simulator;
use sim::process::Sim;

/// The simulator of both arms and the paper (DESIGN.md "Timing contract").
#[derive(Debug, clap::Parser)]
#[command(version)]
struct Options {
    #[command(flatten)]
    common: ProcessArgs,
    /// Where ink.png and sim_summary.json go.
    #[arg(long, value_name = "DIR", default_value = ".")]
    out: PathBuf,
    /// Stop after this much simulated time, s (default: run until SIGINT/SIGTERM).
    #[arg(long, value_name = "S", value_parser = seconds, allow_hyphen_values = true)]
    duration_s: Option<f64>,
    /// `none`: no controller, the arms stay braked (the idle robot).
    #[arg(long, value_enum, default_value_t = Controller::External)]
    controller: Controller,
    /// Serve the arms over FCI (realtime): those `[arms]` puts on FCI, or both; ADDR (`IP` or
    /// `IP:PORT`, port 1337 by default) replaces the drawing arm's address.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, value_parser = avatar_core::config::parse_fci_address)]
    fci: Option<Option<std::net::SocketAddr>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Controller {
    /// A controller process answers every state (rt-control, or a test's).
    External,
    /// Nobody commands the arms.
    None,
}

/// Counts the loop's allocations (only while the loop thread counts): the summary reports them.
#[global_allocator]
static GLOBAL: avatar_core::alloc_count::CountingAllocator = avatar_core::alloc_count::CountingAllocator;

fn main() -> ExitCode {
    runtime::main("sim", run)
}

/// The arms to serve over FCI, (index, address): those the config puts on FCI, or both.
fn fci_arms(cfg: &Config, drawing_addr: Option<std::net::SocketAddr>) -> Vec<(usize, std::net::SocketAddr)> {
    use avatar_core::config::RobotBackend;
    let arms = [&cfg.arms.drawing, &cfg.arms.camera];
    let any = cfg.arms.any_fci();
    let mut out: Vec<_> =
        (0..2).filter(|&i| !any || arms[i].robot == RobotBackend::Fci).map(|i| (i, arms[i].address)).collect();
    if let Some(addr) = drawing_addr
        && let Some(d) = out.iter_mut().find(|(i, _)| *i == shm_types::DRAWING_ARM)
    {
        d.1 = addr;
    }
    out
}

fn run() -> Result<(), String> {
    let opts = Options::parse();
    let run_id = opts.common.run_id.clone().unwrap_or_else(|| format!("sim-{}", std::process::id()));
    let cfg = Config::load(&opts.common.config).map_err(|e| e.to_string())?;
    let mode = opts.common.mode.unwrap_or(cfg.run.mode);
    let sim = Simulator::from_config(&cfg).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&opts.out).map_err(|e| format!("cannot create --out {}: {e}", opts.out.display()))?;
    shutdown::install();
    let external = opts.controller == Controller::External;
    let fci = if opts.fci.is_some() || cfg.sim.fci { fci_arms(&cfg, opts.fci.flatten()) } else { Vec::new() };
    let urdf = if fci.is_empty() {
        String::new()
    } else {
        std::fs::read_to_string(&cfg.robot.urdf)
            .map_err(|e| format!("cannot read robot.urdf {}: {e}", cfg.robot.urdf.display()))?
    };
    let task = Sim::new(sim, &cfg, mode, &run_id, &opts.out, opts.duration_s, external, &fci, &urdf)?;
    runtime::run(task, &run_id, mode, &cfg.sim.process.rt_request(mode), Some(&opts.out)).map(|_| ())
}
