//! The run's folder, its id, the configuration path, and the reserved `metrics.json`.
//!
//! Without `--out` a run gets a folder of its own, `runs/<UTC stamp>`, made with one
//! `mkdir` (which fails if it exists), so two runs started in the same second get `<stamp>` and
//! `<stamp>-2` (then `-3`, ...), never the same one. `--out DIR` is created if missing and used
//! if empty; a non-empty one is refused unless `--force`, which removes the old run's contents
//! before anything is written (never a mix of two runs), and only if it looks like a run folder.

use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

/// Files whose presence says that a folder is a run's or a study's (what `--force` may replace).
const RUN_FILES: [&str; 5] = ["metrics.json", "log.mcap", "sim_summary.json", "study.json", "jitter.json"];

/// Bytes reserved for `metrics.json` when the run folder is created, so that a full disk cannot
/// take the metrics: the final file is written in place over the reservation.
pub const METRICS_RESERVED_BYTES: usize = 64 * 1024;

/// The configuration file, checked to exist: a relative path is relative to the current folder,
/// and a missing file says so, naming both and how to pass another one.
pub fn config_path(given: Option<String>) -> Result<PathBuf, String> {
    let explicit = given.is_some();
    let path = given.map(PathBuf::from).unwrap_or_else(|| PathBuf::from("config/avatar.toml"));
    if path.is_file() {
        return Ok(path);
    }
    let cwd = std::env::current_dir().map_or_else(|e| format!("unknown: {e}"), |d| d.display().to_string());
    let what = if explicit { "--config" } else { "the default config" };
    let resolved = if path.is_relative() { format!(", relative to the current folder {cwd}") } else { String::new() };
    let problem = if path.exists() { "is not a file" } else { "does not exist" };
    Err(format!(
        "{what} {} {problem}{resolved}; run avatar from the repository's root or pass --config PATH",
        path.display()
    ))
}

/// A run id no other run uses: the folder's stamp and this process's id (iceoryx2 prefix).
pub fn run_id(stamp: &str) -> String {
    format!("{stamp}-{}", std::process::id())
}

/// Creates the run's folder: a new `base/<stamp>[-n]` when `out` is `None`, else `out` as the
/// module documentation says. Returns its path.
pub fn create(base: &Path, stamp: &str, out: Option<&Path>, force: bool) -> Result<PathBuf, String> {
    match out {
        None => create_unique(base, stamp),
        Some(dir) => prepare_out(dir, force).map(|()| dir.to_path_buf()),
    }
}

fn create_unique(base: &Path, stamp: &str) -> Result<PathBuf, String> {
    std::fs::create_dir_all(base).map_err(|e| format!("cannot create {}: {e}", base.display()))?;
    for n in 1u32.. {
        let dir = if n == 1 { base.join(stamp) } else { base.join(format!("{stamp}-{n}")) };
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(format!("cannot create the run folder {}: {e}", dir.display())),
        }
    }
    unreachable!("u32 ran out of run folders")
}

fn prepare_out(dir: &Path, force: bool) -> Result<(), String> {
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|e| format!("--out {}: cannot create {}: {e}", dir.display(), parent.display()))?;
    }
    match std::fs::create_dir(dir) {
        Ok(()) => return Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(format!("--out {}: cannot create it: {e}", dir.display())),
    }
    if !dir.is_dir() {
        return Err(format!("--out {}: exists and is not a folder", dir.display()));
    }
    let entries: Vec<std::fs::DirEntry> = std::fs::read_dir(dir)
        .and_then(|r| r.collect::<Result<_, _>>())
        .map_err(|e| format!("--out {}: cannot read it: {e}", dir.display()))?;
    if entries.is_empty() {
        return Ok(());
    }
    if !force {
        return Err(format!(
            "--out {} already holds {} entr{} (an earlier run?); nothing was changed. Choose another folder, or pass --force to replace its contents",
            dir.display(),
            entries.len(),
            if entries.len() == 1 { "y" } else { "ies" }
        ));
    }
    if !RUN_FILES.iter().any(|f| dir.join(f).is_file()) {
        return Err(format!(
            "--out {}: --force replaces only a run folder, and this one holds none of {}; nothing was changed",
            dir.display(),
            RUN_FILES.join(", ")
        ));
    }
    for e in entries {
        let p = e.path();
        let r = if e.file_type().is_ok_and(|t| t.is_dir()) {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.map_err(|err| format!("--out {} --force: cannot remove {}: {err}", dir.display(), p.display()))?;
    }
    println!("avatar: --force: removed the earlier run in {}", dir.display());
    Ok(())
}

/// `text` padded with spaces to [`METRICS_RESERVED_BYTES`] (a longer one as it is), ending in a
/// newline.
fn padded(mut text: String) -> String {
    if text.len() < METRICS_RESERVED_BYTES {
        text.extend(std::iter::repeat_n(' ', METRICS_RESERVED_BYTES - text.len() - 1));
        text.push('\n');
    }
    text
}

/// Writes `text` over `path` from its start, in place (the blocks it already has are reused, so
/// a full disk cannot refuse a text no longer than the file), cuts the file to `text`'s length and
/// syncs it.
fn write_in_place(path: &Path, text: &str) -> std::io::Result<()> {
    let mut f = std::fs::OpenOptions::new().write(true).create(true).truncate(false).open(path)?;
    f.rewind()?;
    f.write_all(text.as_bytes())?;
    f.set_len(text.len() as u64)?;
    f.sync_all()
}

/// Writes `dir/metrics.json` as a placeholder (`"outcome": "running"`) padded with spaces to
/// [`METRICS_RESERVED_BYTES`]: the space the final metrics need is taken while there is space.
pub fn reserve_metrics(dir: &Path) -> Result<(), String> {
    let path = dir.join("metrics.json");
    write_in_place(&path, &padded("{\"outcome\": \"running\"}\n".into()))
        .map_err(|e| format!("cannot reserve {}: {e}", path.display()))
}

/// Records in the reserved `metrics.json` that the run stopped early and why (`"outcome":
/// "stopped"`, `"reason"`), keeping the reservation for the final metrics. A failure is said on
/// stderr, naming the file.
pub fn note_stopped(dir: &Path, reason: &str) {
    let path = dir.join("metrics.json");
    let mut text =
        serde_json::to_string(&serde_json::json!({"outcome": "stopped", "reason": reason})).unwrap_or_default();
    text.push('\n');
    if let Err(e) = write_in_place(&path, &padded(text)) {
        eprintln!("avatar: {}: {e}", path.display());
    }
}

/// Writes the final metrics over the reservation in place (a full disk cannot refuse blocks the
/// file already has), then trims the padding. If that fails, the metrics go to stderr, whole, so
/// that they are not lost, and the error names the file.
pub fn write_metrics(dir: &Path, metrics: &serde_json::Value) -> Result<(), String> {
    let path = dir.join("metrics.json");
    let mut text = serde_json::to_string_pretty(metrics).unwrap_or_default();
    text.push('\n');
    write_in_place(&path, &text).map_err(|e| {
        eprintln!("avatar: the metrics, which could not be written to {}:\n{text}", path.display());
        format!("{}: {e}", path.display())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("avatar-run-dir-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn runs_in_the_same_second_get_their_own_folders() {
        let base = scratch("unique");
        let a = create(&base, "20260101-000000", None, false).unwrap();
        let b = create(&base, "20260101-000000", None, false).unwrap();
        let c = create(&base, "20260101-000000", None, false).unwrap();
        assert_eq!(a, base.join("20260101-000000"));
        assert_eq!(b, base.join("20260101-000000-2"));
        assert_eq!(c, base.join("20260101-000000-3"));
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn an_old_run_is_replaced_only_with_force_and_nothing_else_is() {
        let base = scratch("force");
        let out = base.join("run");
        prepare_out(&out, false).unwrap();
        // Empty: used as it is.
        prepare_out(&out, false).unwrap();
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        let e = prepare_out(&out, false).unwrap_err();
        assert!(e.contains(&out.display().to_string()) && e.contains("--force"), "{e}");
        // Not a run folder: even --force leaves it.
        let e = prepare_out(&out, true).unwrap_err();
        assert!(e.contains("metrics.json"), "{e}");
        assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");
        std::fs::write(out.join("metrics.json"), "{}").unwrap();
        std::fs::create_dir(out.join("sub")).unwrap();
        prepare_out(&out, true).unwrap();
        assert_eq!(std::fs::read_dir(&out).unwrap().count(), 0);
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn the_metrics_overwrite_their_reservation_and_parse() {
        let base = scratch("metrics");
        std::fs::create_dir_all(&base).unwrap();
        reserve_metrics(&base).unwrap();
        let path = base.join("metrics.json");
        assert_eq!(std::fs::metadata(&path).unwrap().len(), METRICS_RESERVED_BYTES as u64);
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(v["outcome"], "running");
        note_stopped(&base, "writing log.mcap: No space left on device");
        assert_eq!(std::fs::metadata(&path).unwrap().len(), METRICS_RESERVED_BYTES as u64);
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(
            (v["outcome"].as_str(), v["reason"].as_str()),
            (Some("stopped"), Some("writing log.mcap: No space left on device"))
        );
        let m = serde_json::json!({"outcome": "done", "tracking_rms_mm": 0.1});
        write_metrics(&base, &m).unwrap();
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(v, m);
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn a_missing_config_names_the_path_the_folder_and_the_option() {
        let e = config_path(Some("no/such/avatar.toml".into())).unwrap_err();
        let cwd = std::env::current_dir().unwrap();
        assert!(
            e.contains("no/such/avatar.toml") && e.contains(&cwd.display().to_string()) && e.contains("--config PATH"),
            "{e}"
        );
    }
}

/// The options `avatar draw` and `avatar run` share: the config, the mode, the run's folder.
#[derive(Debug, clap::Args)]
pub struct RunOptions {
    /// The stack's configuration (default: config/avatar.toml of this checkout).
    #[arg(long, value_name = "FILE")]
    pub config: Option<String>,
    /// How the robot side keeps time (default: run.mode of the config).
    #[arg(long, value_enum)]
    pub mode: Option<avatar_core::config::Mode>,
    /// The run's folder: an empty or new one (default: a new runs/<time>/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<std::path::PathBuf>,
    /// Replace an earlier run in --out DIR.
    #[arg(long, requires = "out")]
    pub force: bool,
}
