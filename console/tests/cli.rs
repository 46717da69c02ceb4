//! The `console` binary's command line and start-up refusals (and, by being an integration test,
//! what makes `cargo test` build the binary the stack tests start).

use std::process::Command;

fn console() -> Command {
    Command::new(env!("CARGO_BIN_EXE_console"))
}

/// The repository's config with its asset paths made absolute and `edits` applied, in a folder of
/// its own.
fn config(tag: &str, edits: &[(&str, &str)]) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("console-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let assets = root.join("robot-model/assets");
    let mut text = std::fs::read_to_string(root.join("config/avatar.toml"))
        .unwrap()
        .replace(
            "\"../robot-model/assets/avatar_panda/urdf/panda.urdf\"",
            &format!("\"{}\"", assets.join("avatar_panda/urdf/panda.urdf").display()),
        )
        .replace("[\"../robot-model/assets\"]", &format!("[\"{}\"]", assets.display()));
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    let cfg = dir.join("avatar.toml");
    std::fs::write(&cfg, text).unwrap();
    cfg
}

#[test]
fn help_and_version_answer_and_an_unknown_flag_is_named() {
    let help = console().arg("--help").output().unwrap();
    assert!(help.status.success());
    let text = String::from_utf8_lossy(&help.stdout);
    for flag in ["--config", "--run-id", "--out", "--mode", "--listen", "--camera", "--source"] {
        assert!(text.contains(flag), "{flag} not in --help: {text}");
    }
    assert!(console().arg("--version").output().unwrap().status.success());
    let bad = console().arg("--lisen").output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--listen"), "the nearest flag is suggested");
}

#[test]
fn a_bad_listen_address_is_refused_by_key_and_a_taken_port_by_address() {
    let cfg = config("listen", &[("listen = \"127.0.0.1:8080\"", "listen = \"localhost-ish\"")]);
    let out = console().args(["--config", cfg.to_str().unwrap(), "--run-id", "console-cli"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("console.listen") && err.contains("localhost-ish"), "{err}");

    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let cfg = config("taken", &[]);
    let out = console()
        .args(["--config", cfg.to_str().unwrap(), "--run-id", "console-cli-2", "--listen", &addr])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&addr) && err.contains("--listen"), "{err}");
}
