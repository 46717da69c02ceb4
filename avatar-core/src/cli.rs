//! The command-line options the processes share, for clap's derive API: every process and the
//! `avatar` command get `--help`/`-h` and `--version`, options in any order, `--name=value`,
//! value enums that list their choices, and an unknown or misspelt option exits 2 naming it
//! (with the nearest valid one).

use std::path::PathBuf;

use shm_types::CameraCondition;
use shm_types::services::RUN_ID_ENV;

use crate::config::{Config, Mode};

/// What every stack process takes: the config, the run, where to write, and the mode.
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// The stack's configuration.
    #[arg(long, value_name = "FILE", default_value_os_t = Config::default_path())]
    pub config: PathBuf,
    /// The run's id: the prefix of its shared-memory services (the supervisor hands it down in
    /// the environment).
    #[arg(long, value_name = "ID", env = RUN_ID_ENV)]
    pub run_id: Option<String>,
    /// How the robot side keeps time (default: `run.mode` of the config).
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
}

/// The `--camera` values, listed with their meaning in `--help` and in the error for any other.
pub fn camera() -> impl clap::builder::TypedValueParser<Value = CameraCondition> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new([
        PossibleValue::new("au").help("autonomous: the planner moves the camera to the best viewpoint"),
        PossibleValue::new("st").help("stationary: the camera holds its configured pose"),
        PossibleValue::new("te").help("teleoperated: the person moves the camera with keys"),
    ])
    .map(|s| CameraCondition::parse(&s).expect("a listed value"))
}

/// Parses a positive, finite number of seconds (for `--duration-s`).
pub fn seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(d) if d.is_finite() && d > 0.0 => Ok(d),
        Ok(_) => Err("must be a positive number of seconds".into()),
        Err(e) => Err(e.to_string()),
    }
}

/// Parses a finite number (an element of a joint vector given as `a,b,c` with
/// `value_delimiter = ','`).
pub fn finite(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err("not a finite number".into()),
        Err(e) => Err(e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct P {
        #[command(flatten)]
        common: ProcessArgs,
        #[arg(long, value_parser = seconds, allow_hyphen_values = true)]
        duration_s: Option<f64>,
        #[arg(long, value_delimiter = ',', value_parser = finite, allow_hyphen_values = true)]
        q: Vec<f64>,
    }

    fn parse(s: &str) -> Result<P, clap::Error> {
        P::try_parse_from(std::iter::once("p").chain(s.split_whitespace()))
    }

    #[test]
    fn options_in_any_order_with_their_checks() {
        let p = parse("--mode=realtime --duration-s 2.5 --run-id r1 --config c.toml").unwrap();
        assert_eq!(p.common.mode, Some(Mode::Realtime));
        assert_eq!(p.duration_s, Some(2.5));
        assert_eq!(p.common.run_id.as_deref(), Some("r1"));
        assert_eq!(p.common.config, PathBuf::from("c.toml"));
        assert!(parse("").unwrap().common.config.ends_with("config/avatar.toml"));
        let e = parse("--duration-s -3").unwrap_err().to_string();
        assert!(e.contains("--duration-s") && e.contains("positive"), "{e}");
        let e = parse("--mode fast").unwrap_err().to_string();
        assert!(e.contains("lockstep") && e.contains("realtime"), "{e}");
        let e = parse("--duraton-s 1").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("--duraton-s") && e.to_string().contains("--duration-s"), "{e}");
        assert_eq!(parse("--q 1,2.5,-3").unwrap().q, [1.0, 2.5, -3.0]);
        let e = parse("--q 1,x").unwrap_err().to_string();
        assert!(e.contains("'x'") && e.contains("--q"), "{e}");
        assert!(parse("--q 1,NaN").unwrap_err().to_string().contains("not a finite number"));
    }
}
