//! `avatar study`: a small simulated study end to end (real stacks, real run folders), its repeat
//! with the same seed byte for byte, the report over both, and its refusals.

use std::path::Path;
use std::process::Command;

use tests::{bin, scratch};

fn study(out: &Path, conditions: &str, extra: &[&str]) -> std::process::Output {
    Command::new(bin("avatar"))
        .current_dir(tests::root())
        .args(["study", "sim", "--trials", "1", "--shapes", "line", "--resolution", "320x180"])
        .args(["--conditions", conditions, "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

const ALL: &str = "st,st-best,te,au";

fn rows(csv: &str) -> Vec<Vec<String>> {
    csv.lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect()
}

#[test]
fn a_study_runs_every_condition_repeats_exactly_and_reports() {
    let dir = scratch("study");
    let (a, b) = (dir.join("a"), dir.join("b"));
    let out = study(&a, ALL, &[]);
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(a.join("trials.csv")).unwrap();
    let r = rows(&csv);
    assert_eq!(r.len(), 4, "{csv}");
    let col = |name: &str| csv.lines().next().unwrap().split(',').position(|h| h == name).unwrap();
    let get = |cond: &str, name: &str| -> f64 {
        let row = r.iter().find(|x| x[2] == cond).unwrap_or_else(|| panic!("no {cond} row in {csv}"));
        row[col(name)].parse().unwrap_or_else(|_| panic!("{cond} {name}: {:?}", row[col(name)]))
    };
    for row in &r {
        assert_eq!(row[5], "completed", "{csv}");
        assert!(Path::new(&a.join(&row[col("run")])).join("strokes.png").is_file());
    }
    // The camera conditions differ as they should: the planner sees more than the stationary pose,
    // the best fixed pose at least as much as the configured one, and keys cost the operator time.
    assert!(get("au", "viewpoint_quality") > get("st", "viewpoint_quality"), "{csv}");
    assert!(get("au", "visible_ink_fraction") > get("st", "visible_ink_fraction"), "{csv}");
    // What the picture showed: the planner's view legible where the stationary pose's is not (the
    // line: 0.96 against 0.20 at seed 11), and the best fixed pose, searched under the readable
    // objective, at least as legible as the configured one.
    assert!(get("au", "legible_ink_fraction") > get("st", "legible_ink_fraction"), "{csv}");
    assert!(get("st-best", "legible_ink_fraction") >= get("st", "legible_ink_fraction") - 0.01, "{csv}");
    // The accuracy against the trial's own path, in millimetres, for every condition.
    for c in ["st", "st-best", "te", "au"] {
        let (mean, covered) = (get(c, "chamfer_mean_mm"), get(c, "reference_within_1mm"));
        assert!(mean.is_finite() && mean >= 0.0 && mean < 50.0 && (0.0..=1.0).contains(&covered), "{c}: {csv}");
    }
    assert!(get("te", "keys") > 0.0 && get("te", "steering_s") > 0.0, "{csv}");
    assert!(get("te", "completion_time_s") > get("au", "completion_time_s"), "{csv}");
    assert_eq!(get("au", "keys"), 0.0);
    for c in ["st", "st-best", "te", "au"] {
        let i1 = get(c, "hu_i1");
        assert!(i1.is_finite() && i1 > 0.0 && i1 < 1.0, "{c}: I1 {i1}");
    }
    // The ST-best pose came from the search over the trial's ST run, and is not the stationary one.
    let best: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("configs/line-st-best-1.json")).unwrap()).unwrap();
    assert!(best["best"]["quality"].as_f64().unwrap() >= best["stationary"]["quality"].as_f64().unwrap());
    let summary = std::fs::read_to_string(a.join("summary.md")).unwrap();
    assert!(summary.contains("A model of an operator, not a user study"));
    assert!(summary.contains("| line |") && summary.contains("AU vs ST"));
    for f in ["viewpoint_quality", "visible_ink", "shape_distance", "completion_time", "drawings"] {
        let png = a.join("figures").join(format!("{f}.png"));
        let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        assert!(bytes.len() > 10_000 && bytes.starts_with(b"\x89PNG"), "{}", png.display());
        assert!(a.join("figures").join(format!("{f}.svg")).is_file());
    }
    // The same seed: the same table, byte for byte.
    let out = study(&b, ALL, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(b.join("trials.csv")).unwrap(), csv, "the repeat differs");
    // Another seed, another operator.
    let c = dir.join("c");
    let out = study(&c, "au", &["--seed", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let other = std::fs::read_to_string(c.join("trials.csv")).unwrap();
    assert_ne!(rows(&other)[0][4], r.iter().find(|x| x[2] == "au").unwrap()[4], "the seed changes the trial");
    // The report over the two studies: their rows in one table.
    let both = dir.join("both");
    let out =
        Command::new(bin("avatar")).args(["study", "report"]).arg(&a).arg(&c).arg("--out").arg(&both).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(rows(&std::fs::read_to_string(both.join("trials.csv")).unwrap()).len(), 5);
    assert!(both.join("figures/drawings.png").is_file());
    // A study folder is not overwritten without --force.
    let out = study(&a, ALL, &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--force"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn bad_study_options_are_named_before_anything_runs() {
    let dir = scratch("study-bad");
    for (args, says) in [
        (vec!["--shapes", "hexagon"], "'hexagon' is not one of"),
        (vec!["--conditions", "st,xx"], "'xx' is not one of"),
        (vec!["--conditions", "st-best"], "must hold st too"),
        (vec!["--resolution", "640"], "is not WIDTHxHEIGHT"),
        (vec!["--trials", "0"], "0 is not in 1..=50"),
    ] {
        let out = dir.join(args.join("_").replace(',', "-"));
        let o = Command::new(bin("avatar"))
            .current_dir(tests::root())
            .args(["study", "sim", "--out"])
            .arg(&out)
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!out.join("runs").exists(), "{args:?}: nothing may run");
    }
}
