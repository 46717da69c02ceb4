//! A run's files written whole or not at all: into a temporary file beside the target (`.NAME.tmp`),
//! then renamed over it. When that fails (a full disk, say), the temporary file is removed, so the
//! run folder is left with no empty or half-written file, and the error is the file system's.

use std::path::{Path, PathBuf};

/// The temporary file [`write`] uses for `path`.
pub fn temporary(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(Default::default, |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.tmp"))
}

/// Writes `bytes` to `path` whole, or leaves `path` as it was and nothing beside it.
pub fn write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temporary(path);
    let written = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("whole-file-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_file_is_written_or_replaced_whole() {
        let d = scratch("ok");
        let p = d.join("summary.json");
        write(&p, b"first").unwrap();
        write(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "nothing left beside it");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_write_that_fails_leaves_nothing_behind() {
        let d = scratch("fails");
        // The rename cannot replace a directory that holds something.
        let p = d.join("ink.png");
        std::fs::create_dir_all(p.join("inside")).unwrap();
        assert!(write(&p, b"pixels").is_err());
        assert!(!temporary(&p).exists(), "the temporary file is removed");
        assert!(p.join("inside").is_dir(), "what was there stays");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
