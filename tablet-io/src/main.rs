//! `tablet-io`: the tablet process. Publishes the drawing arm's pen target at `tablet.rate_hz`
//! (DESIGN.md "Time"): in lockstep for every `Config::ticks_per_pen_target`-th robot tick, at the simulated
//! time `tick * period`; in realtime on an absolute CLOCK_MONOTONIC period.
//!
//! ```text
//! tablet-io [--config FILE] [--run-id ID] [--mode lockstep|realtime] [--duration-s S] [--out DIR]
//!           [--source line|square|triangle|circle|replay:FILE|device:/dev/input/eventN|events:FILE|console|operator:SHAPE:SEED]
//!           [--steer-camera]
//! tablet-io --check [--config FILE] --source SRC
//! tablet-io --reference-png FILE [--config FILE] --source SHAPE
//! ```
//! `--check` loads and validates the source as a run would, opens no shared memory, prints one
//! line `source ok: <N> samples, <D> s` and exits 0, or exits 2 with the error on stderr.
//! Reads `robot/state` (the tick) and `control/paper_calibration` (the paper; the configured
//! nominal one until a valid calibration arrives), writes `tablet/pen_target`. Prints
//! `tablet-io ready` once its ports are open and `tablet-io done` when it ends: on SIGINT/SIGTERM,
//! or after `--duration-s` of (simulated or wall) time. At the end of the source it keeps
//! publishing the pen up at the last position. With `--out DIR` it writes
//! `DIR/tablet_io_summary.json` at the end: `samples` and `duration_s` of the source (null for a
//! live tablet), `rejected_at_read`, `rejected_while_streaming`, `rejected` (their sum),
//! `targets_published`, `long_gaps`.

use std::path::PathBuf;
use std::process::ExitCode;

use avatar_core::cli::{ProcessArgs, seconds};
use avatar_core::config::Config;
use avatar_core::{runtime, shutdown};
use clap::Parser;
use tablet_io::SourceSpec;
use tablet_io::process::Tablet;

/// The tablet: the person's pen samples, as the drawing arm's pen targets.
#[derive(Debug, clap::Parser)]
#[command(version)]
struct Options {
    #[command(flatten)]
    common: ProcessArgs,
    /// Load and validate the source as a run would, print `source ok: <N> samples, <D> s` and exit
    /// (no shared memory).
    #[arg(long, conflicts_with_all = ["mode", "duration_s", "out"])]
    check: bool,
    /// line, square, triangle, circle, replay:FILE (a recording), device:/dev/input/eventN (a
    /// tablet), events:FILE (a captured event stream, decoded as the device's are), console (the
    /// operator's web page, from `avatar console`; realtime only), operator:SHAPE:SEED (a simulated
    /// operator drawing SHAPE, watching the camera's view; `avatar study sim`).
    #[arg(long, value_name = "SRC", default_value = "line")]
    source: SourceSpec,
    /// Write the reference drawing of --source as a PNG the simulator's canvas size, inked with
    /// the pen's width, and exit (no shared memory): a shape's ideal path, or the path a simulated
    /// operator's trial aims at (operator:SHAPE:SEED: the shape scaled and moved by the trial).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["check", "mode", "duration_s", "out"])]
    reference_png: Option<PathBuf>,
    /// A simulated operator (--source operator:SHAPE:SEED) steers the camera with keys (`te`;
    /// the planner reads them with --page-keys).
    #[arg(long, conflicts_with = "check")]
    steer_camera: bool,
    /// Stop after this much (simulated or wall) time, s.
    #[arg(long, value_name = "S", value_parser = seconds, allow_hyphen_values = true)]
    duration_s: Option<f64>,
    /// Where tablet_io_summary.json goes (none without it).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// Counts the loop's allocations (only while the loop thread counts): the summary reports them.
#[global_allocator]
static GLOBAL: avatar_core::alloc_count::CountingAllocator = avatar_core::alloc_count::CountingAllocator;

fn main() -> ExitCode {
    runtime::main("tablet-io", run)
}

fn run() -> Result<(), String> {
    let opts = Options::parse();
    let run_id = opts.common.run_id.clone().unwrap_or_else(|| format!("tablet-io-{}", std::process::id()));
    let cfg = Config::load(&opts.common.config).map_err(|e| e.to_string())?;
    if opts.check {
        let c = opts.source.check(&cfg).map_err(|e| e.to_string())?;
        for n in c.notes.iter().chain(&c.rejected) {
            eprintln!("tablet-io: {n}");
        }
        println!("{}", c.line());
        return Ok(());
    }
    if let Some(path) = &opts.reference_png {
        let (image, what) = match &opts.source {
            SourceSpec::Shape(s) => {
                let layout = tablet_io::shapes::ShapeSource::from_config(*s, &cfg).map_err(|e| e.to_string())?;
                (tablet_io::reference::reference_image(&layout, &cfg), s.as_str().to_string())
            }
            SourceSpec::Operator(s, seed) => {
                let op = tablet_io::operator::OperatorSource::new(*s, *seed, false, &cfg).map_err(|e| e.to_string())?;
                (tablet_io::reference::intended_image(&op, &cfg), format!("operator {}:{seed}'s path", s.as_str()))
            }
            other => {
                return Err(format!("--reference-png needs a shape or operator:SHAPE:SEED as --source, not {other:?}"));
            }
        };
        tablet_io::reference::write_png(&image, path)?;
        println!("reference {what}: {}", path.display());
        return Ok(());
    }
    let mode = opts.common.mode.unwrap_or(cfg.run.mode);
    if let Some(out) = &opts.out
        && !out.is_dir()
    {
        return Err(format!("--out {}: not a directory", out.display()));
    }
    shutdown::install();
    let task = Tablet::new(&cfg, mode, &run_id, &opts.source, opts.duration_s, opts.steer_camera)?;
    runtime::run(task, &run_id, mode, &cfg.tablet.process.rt_request(mode), opts.out.as_deref()).map(|_| ())
}
