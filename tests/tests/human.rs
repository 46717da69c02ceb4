//! A person's speed (issue 8): the committed human-speed recordings (`tests/fixtures/recordings`,
//! written by `tools/make_human_recordings.py`: zig-zags to 0.5 m/s, sharp corners, a scribble,
//! quick taps, long holds, a fast signature-like stroke, a fast circle and line) drawn over the real
//! processes in lockstep, and the reference shapes at 0.15 m/s, five times their usual speed.
//!
//! What must hold for every recording, at any speed: no arm is stopped (no reflex), the run
//! completes, and every metric that says how well it was drawn is there (coverage, lag, the
//! shaped path's deviation) so that nothing can look fine when it is not. The figures are printed
//! (`cargo test -p tests --test human -- --nocapture`) and quoted in the README.

use std::process::Command;

use serde_json::Value;
use tests::{bin, config, root, scratch};

fn draw(tag: &str, what: &str, edits: &[(&str, &str)]) -> Value {
    let dir = scratch(tag);
    let cfg = config(&dir, edits);
    let out = dir.join("run");
    let o = Command::new(bin("avatar"))
        .args(["draw", what, "--camera", "st", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let m: Value = std::fs::read_to_string(out.join("metrics.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    assert!(
        o.status.success(),
        "{what}: {}\n{}\nmetrics: {m}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(m["outcome"]["status"], "completed", "{what}: {m}");
    assert_eq!(m["arms_stopped"], serde_json::json!([]), "{what}: an arm was stopped: {m}");
    assert_eq!(m["lost_commands"], 0, "{what}");
    for key in ["ink_coverage", "lag_ms", "lookahead_ms"] {
        assert!(m[key].as_f64().is_some(), "{what}: metrics.json lacks {key}: {m}");
    }
    for key in ["lag_distance_mm", "shaped_path_deviation_mm", "controller_tracking_mm"] {
        assert!(m[key].is_object(), "{what}: metrics.json lacks {key}: {m}");
    }
    eprintln!(
        "{what}: coverage {:.3}, tracking RMS {:.2} mm, shaped-path deviation RMS {:.2} mm, lag {} ms, force RMS {:.3} N, contact {:.2} s",
        m["ink_coverage"].as_f64().unwrap(),
        m["tracking_rms_mm"].as_f64().unwrap_or(f64::NAN),
        m["shaped_path_deviation_mm"]["rms"].as_f64().unwrap_or(f64::NAN),
        m["lag_ms"],
        m["force_rms_n"].as_f64().unwrap_or(f64::NAN),
        m["contact_time_s"].as_f64().unwrap_or(f64::NAN),
    );
    m
}

/// Draws the recording `name` and checks that at least `floor` of its pen-down path was inked
/// (issue 8: 95 % for strokes up to 0.3 m/s; reported, and guarded lower, for faster ones).
fn recording(name: &str, floor: f64) -> Value {
    let path = root().join("tests/fixtures/recordings").join(format!("{name}.txt"));
    let m = draw(&format!("human-{name}"), path.to_str().unwrap(), &[]);
    assert!(m["ink_coverage"].as_f64().unwrap() >= floor, "{name}: coverage under {floor}: {m}");
    m
}

/// Issue 8's target for strokes up to 0.3 m/s.
const UP_TO_0_3: f64 = 0.95;

#[test]
fn zigzag_at_0_3_m_s_draws_without_a_reflex() {
    recording("zigzag_0_3", UP_TO_0_3);
}

#[test]
fn zigzag_at_0_5_m_s_draws_without_a_reflex() {
    recording("zigzag_0_5", 0.95);
}

#[test]
fn sharp_reversals_at_a_constant_0_3_m_s_draw_without_a_reflex() {
    recording("zigzag_sharp_0_3", UP_TO_0_3);
}

#[test]
fn a_scribble_draws_without_a_reflex() {
    recording("scribble", 0.95);
}

#[test]
fn a_star_of_sharp_corners_draws_without_a_reflex() {
    recording("star_corners", UP_TO_0_3);
}

#[test]
fn quick_taps_draw_without_a_reflex() {
    recording("quick_taps", 0.95);
}

#[test]
fn long_holds_draw_without_a_reflex() {
    let m = recording("long_hold", UP_TO_0_3);
    // Pressed still for seconds: the force stays regulated.
    assert!(m["force_rms_n"].as_f64().unwrap() < 0.5, "{m}");
}

#[test]
fn a_fast_signature_draws_without_a_reflex() {
    recording("signature", 0.95);
}

#[test]
fn a_circle_in_1_2_s_and_a_line_at_0_28_m_s_draw_without_a_reflex() {
    recording("circle_fast", UP_TO_0_3);
    recording("line_fast", UP_TO_0_3);
}

/// The reference shapes at five times their speed (0.15 m/s), each under issue 8's 1 mm RMS
/// (measured: line 0.14, square 0.08, triangle 0.97, circle 0.94 mm; lockstep runs are
/// deterministic) with at least 85 % inked: the retimer slows each corner down to what the
/// joints allow instead of rounding it.
#[test]
fn reference_shapes_at_0_15_m_s_are_drawn_within_1_mm() {
    let mut worst = Vec::new();
    for shape in ["line", "square", "triangle", "circle"] {
        let m = draw(&format!("fast-{shape}"), shape, &[("shape_speed_m_s = 0.03", "shape_speed_m_s = 0.15")]);
        worst.push((shape, m["tracking_rms_mm"].as_f64().unwrap(), m["ink_coverage"].as_f64().unwrap()));
    }
    eprintln!("reference shapes at 0.15 m/s (shape, tracking RMS mm, coverage): {worst:?}");
    for (shape, rms, coverage) in &worst {
        assert!(*rms < 1.0 && *coverage > 0.85, "{shape} at 0.15 m/s: tracking RMS {rms} mm, coverage {coverage}");
    }
}
