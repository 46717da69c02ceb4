//! `avatar`: the command users run.
//!
//! ```text
//! avatar draw  SHAPE|RECORDING|operator:SHAPE:SEED [--config FILE] [--out DIR [--force]] [--mode M]
//!              [--camera au|st|te] [--keys KEYFILE]
//! avatar console [live|SHAPE|RECORDING] [--listen ADDR:PORT] [--max-minutes M] [the draw options]
//! avatar run   [--config FILE] [--out DIR [--force]] [--duration-s S] [--mode lockstep|realtime]
//! avatar export video RUN_DIR [--out FILE.mp4]
//! avatar study sim [--trials N] [--seed S] [--out DIR [--force]] [--shapes LIST] [--conditions LIST]
//! avatar study human --participant ID [--out DIR] [--shapes LIST] [--conditions LIST] [--training SHAPE] [--tlx]
//! avatar study report DIR... [--out DIR]
//! avatar model --urdf PATH [--package-path DIR]... --frame NAME --q q1,..,qn [--dq dq1,..,dqn]
//! ```
//! Options go in any order; `avatar --help`, `avatar draw --help` and so on list them.

// metrics.json is one json! literal of some fifty keys.
#![recursion_limit = "256"]

mod children;
mod draw_cmd;
mod export_cmd;
mod foxglove_topics;
mod gray_png;
mod jitter_cmd;
mod metrics;
mod model_cmd;
mod run_cmd;
mod run_dir;
mod run_log;
mod study_cmd;
mod tune_cmd;

use std::process::ExitCode;

use clap::Parser;

/// The robot avatar: a person draws on a tablet, one arm draws it on paper, the other carries
/// the camera. In simulation by default.
#[derive(Debug, Parser)]
#[command(name = "avatar", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// The stack draws a shape or a recording: calibration, handshake, drawing; writes a run
    /// folder (runs/<time>/, or --out DIR).
    Draw(draw_cmd::DrawArgs),
    /// `draw` with the operator's web page: the camera's live video, the robot's state as plots,
    /// the drawing input; `live` (the default) draws what the person draws on the page. Prints the
    /// page's URL with its session token.
    Console(draw_cmd::ConsoleArgs),
    /// The simulator alone, both arms holding still under their brakes; waits for it, reports.
    Run(run_cmd::RunArgs),
    /// Data from a run folder in a form other tools read: `export video` writes the camera's
    /// video as an MP4 file.
    Export(export_cmd::ExportArgs),
    /// Pose, Jacobian, mass matrix, gravity and Coriolis torques of a frame, as one JSON object.
    Model(model_cmd::ModelArgs),
    /// The evaluation: `study sim` runs every shape under every camera condition with a simulated
    /// operator and writes trials.csv, summary.md and figures; `study report` remakes them.
    Study(study_cmd::StudyArgs),
    /// The 1 kHz loop's wake-up latency beside cyclictest's on the same core, in one run:
    /// p50/p99/p99.9/max, their ratios, and a latency histogram (PNG and SVG).
    Jitter(jitter_cmd::JitterArgs),
    /// Reads this machine and the config's core plan and says what to change for real-time use
    /// (RT kernel, isolated cores, interrupts, governor, SMT, limits); changes nothing.
    Tune(tune_cmd::TuneArgs),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Model(a) => model_cmd::run(a),
        Command::Run(a) => run_cmd::run(a),
        Command::Draw(a) => draw_cmd::run(a),
        Command::Console(a) => draw_cmd::run_console(a),
        Command::Export(a) => export_cmd::run(a),
        Command::Study(a) => study_cmd::run(a),
        Command::Jitter(a) => jitter_cmd::run(a),
        // Exit 1 when a requirement the user asked for is missing (2 is for errors).
        Command::Tune(a) => match tune_cmd::run(a) {
            Ok(true) => Ok(()),
            Ok(false) => return ExitCode::from(1),
            Err(e) => Err(e),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("avatar: {e}");
            ExitCode::from(2)
        }
    }
}
