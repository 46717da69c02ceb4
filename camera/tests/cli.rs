//! The `camera` binary's command line (and, by being an integration test, what makes `cargo test`
//! build the binary the stack tests start).

use std::process::Command;

fn camera() -> Command {
    Command::new(env!("CARGO_BIN_EXE_camera"))
}

#[test]
fn help_and_version_answer_and_an_unknown_flag_is_named() {
    let help = camera().arg("--help").output().unwrap();
    assert!(help.status.success());
    let text = String::from_utf8_lossy(&help.stdout);
    for flag in ["--config", "--run-id", "--out", "--mode"] {
        assert!(text.contains(flag), "{flag} not in --help: {text}");
    }
    assert!(camera().arg("--version").output().unwrap().status.success());
    let bad = camera().arg("--resolutoin").output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--resolutoin"));
}

#[test]
fn a_config_with_an_odd_resolution_is_refused_by_key() {
    let dir = std::env::temp_dir().join(format!("camera-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let text = std::fs::read_to_string(root.join("config/avatar.toml")).unwrap();
    let assets = root.join("robot-model/assets");
    let text = text
        .replace(
            "\"../robot-model/assets/avatar_panda/urdf/panda.urdf\"",
            &format!("\"{}\"", assets.join("avatar_panda/urdf/panda.urdf").display()),
        )
        .replace("[\"../robot-model/assets\"]", &format!("[\"{}\"]", assets.display()))
        .replace("resolution = [1280, 720]", "resolution = [1279, 720]");
    let cfg = dir.join("avatar.toml");
    std::fs::write(&cfg, text).unwrap();
    let out = camera().args(["--config", cfg.to_str().unwrap(), "--run-id", "camera-cli"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("scene.camera.resolution") && err.contains("1279"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
