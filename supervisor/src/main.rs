//! `avatar`: the command users run.
//!
//! ```text
//! avatar draw  line|square|triangle|circle|RECORDING [--config FILE] [--out DIR [--force]] [--mode M]
//! avatar run   [--config FILE] [--out DIR [--force]] [--duration-s S] [--mode lockstep|realtime]
//! avatar model --urdf PATH [--package-path DIR]... --frame NAME --q q1,..,qn [--dq dq1,..,dqn]
//! ```

// metrics.json is one json! literal of some fifty keys.
#![recursion_limit = "256"]

mod children;
mod draw_cmd;
mod mcap;
mod metrics;
mod model_cmd;
mod run_cmd;
mod run_dir;

use std::process::ExitCode;

const USAGE: &str = "usage:
  avatar draw  line|square|triangle|circle|RECORDING [--config FILE] [--out DIR [--force]] [--mode lockstep|realtime]
               [--camera au|st|te] [--keys KEYFILE]
      the stack draws it in simulation: calibration, handshake, drawing; writes runs/<time>/
      (--out DIR: an empty or new folder; --force replaces an earlier run there)
  avatar run   [--config FILE] [--out DIR [--force]] [--duration-s S] [--mode lockstep|realtime]
      start the simulator (both arms holding still under their brakes), wait for it, report
  avatar model --urdf PATH [--package-path DIR]... --frame NAME --q q1,..,qn [--dq dq1,..,dqn]
      pose, Jacobian, mass matrix, gravity and Coriolis torques of a frame, as one JSON object";

fn main() -> ExitCode {
    let mut args = avatar_core::args::Args::new(std::env::args().skip(1));
    let result = match args.positional().as_deref() {
        Some("model") => model_cmd::run(args),
        Some("run") => run_cmd::run(args),
        Some("draw") => draw_cmd::run(args),
        Some("help") | None => {
            println!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown command '{other}'\n{USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("avatar: {e}");
            ExitCode::from(2)
        }
    }
}
