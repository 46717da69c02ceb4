//! Compares `study::stats` with SciPy, NumPy and Matplotlib on `fixtures/stats/scipy.json`,
//! written by `tools/make_stats_fixtures.py`.
//!
//! Tolerances, relative (`|a - b| <= tol * max(|a|, |b|)`), with no absolute floor:
//! * rank sums, statistics, counts and the chosen method: equal;
//! * exact p-values: equal to the exact fraction the script counted (they are dyadic rationals,
//!   exact in binary floating point), and to SciPy's within `1e-12`;
//! * normal-approximation p-values: `1e-10` (they go through different erfc implementations);
//! * everything else (z, effect size, Holm, mean, standard deviation, quantiles, box statistics):
//!   `1e-12`.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::Value;
use study::stats::{WilcoxonMethod, box_stats, holm, mean, median, quantile, std_dev, wilcoxon_signed_rank};

const REL: f64 = 1e-12;
const REL_NORMAL_P: f64 = 1e-10;

fn load() -> Result<Value, String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures").join("stats").join("scipy.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

fn field<'a>(v: &'a Value, key: &str) -> Result<&'a Value, String> {
    v.get(key).ok_or_else(|| format!("missing `{key}`"))
}

fn num(v: &Value, key: &str) -> Result<f64, String> {
    field(v, key)?.as_f64().ok_or_else(|| format!("`{key}` is not a number"))
}

fn nums(v: &Value, key: &str) -> Result<Vec<f64>, String> {
    field(v, key)?
        .as_array()
        .ok_or_else(|| format!("`{key}` is not an array"))?
        .iter()
        .map(|x| x.as_f64().ok_or_else(|| format!("`{key}` has a non-number")))
        .collect()
}

fn text<'a>(v: &'a Value, key: &str) -> Result<&'a str, String> {
    field(v, key)?.as_str().ok_or_else(|| format!("`{key}` is not a string"))
}

fn list<'a>(v: &'a Value, key: &str) -> Result<&'a Vec<Value>, String> {
    field(v, key)?.as_array().ok_or_else(|| format!("`{key}` is not an array"))
}

fn rel_diff(a: f64, b: f64) -> f64 {
    if a == b { 0.0 } else { (a - b).abs() / a.abs().max(b.abs()) }
}

/// Records the worst relative difference per quantity and collects the failures.
#[derive(Default)]
struct Checker {
    worst: BTreeMap<String, (f64, String)>,
    errors: Vec<String>,
}

impl Checker {
    fn check(&mut self, quantity: &str, at: &str, ours: f64, reference: f64, tol: f64) {
        let d = rel_diff(ours, reference);
        let e = self.worst.entry(quantity.to_string()).or_insert((0.0, at.to_string()));
        if d > e.0 {
            *e = (d, at.to_string());
        }
        if d.is_nan() || d > tol {
            self.errors.push(format!("{at}: {quantity} = {ours:e}, reference {reference:e} (relative {d:.2e})"));
        }
    }
    fn exact(&mut self, quantity: &str, at: &str, ours: f64, reference: f64) {
        self.check(quantity, at, ours, reference, 0.0);
    }
    fn fail(&mut self, msg: String) {
        self.errors.push(msg);
    }
    fn finish(self, title: &str) -> Result<(), String> {
        eprintln!("{title}");
        for (q, (d, at)) in &self.worst {
            eprintln!("  {q:<22} {d:9.2e}  ({at})");
        }
        if self.errors.is_empty() {
            Ok(())
        } else {
            Err(format!("{} mismatches:\n{}", self.errors.len(), self.errors.join("\n")))
        }
    }
}

#[test]
fn wilcoxon_matches_scipy() -> Result<(), String> {
    let doc = load()?;
    eprintln!("fixture: SciPy {}, NumPy {}", field(&doc, "scipy_version")?, field(&doc, "numpy_version")?);
    let mut c = Checker::default();
    let mut seen = BTreeMap::new();
    for case in list(&doc, "wilcoxon")? {
        let name = text(case, "name")?;
        let (x, y) = (nums(case, "x")?, nums(case, "y")?);
        let w = wilcoxon_signed_rank(&x, &y).map_err(|e| format!("{name}: {e}"))?;
        let method = match text(case, "method")? {
            "exact" => WilcoxonMethod::Exact,
            "exact_conditional" => WilcoxonMethod::ExactConditional,
            "normal" => WilcoxonMethod::Normal,
            other => return Err(format!("{name}: unknown method {other}")),
        };
        *seen.entry(format!("{method:?}")).or_insert(0) += 1;
        if w.method != method || w.exact != (method != WilcoxonMethod::Normal) {
            c.fail(format!("{name}: method {:?} (exact {}), SciPy's auto chose {method:?}", w.method, w.exact));
        }
        c.exact("n", name, w.n as f64, num(case, "n")?);
        c.exact("zeros", name, w.zeros as f64, num(case, "zeros")?);
        c.exact("w_plus", name, w.w_plus, num(case, "w_plus")?);
        c.exact("w_minus", name, w.w_minus, num(case, "w_minus")?);
        c.exact("statistic", name, w.statistic, num(case, "statistic")?);
        c.check("rank_biserial", name, w.rank_biserial, num(case, "rank_biserial")?, REL);
        let p_scipy = num(case, "p_value")?;
        if method == WilcoxonMethod::Normal {
            c.check("p (normal)", name, w.p_value, p_scipy, REL_NORMAL_P);
            match w.z {
                Some(z) => c.check("|z|", name, z.abs(), num(case, "z_abs")?, REL),
                None => c.fail(format!("{name}: no z with the normal approximation")),
            }
        } else {
            c.check("p (exact)", name, w.p_value, p_scipy, REL);
            let numerator = field(case, "p_exact_numerator")?.as_u64().ok_or("numerator not a u64")?;
            let denominator = field(case, "p_exact_denominator")?.as_u64().ok_or("denominator not a u64")?;
            if numerator >= 1 << 53 || !denominator.is_power_of_two() {
                c.fail(format!("{name}: fraction {numerator}/{denominator} is not exactly representable"));
            }
            c.exact("p (exact) vs fraction", name, w.p_value, numerator as f64 / denominator as f64);
            if w.z.is_some() {
                c.fail(format!("{name}: z given with an exact method"));
            }
        }
    }
    // Every branch of `method='auto'` is exercised.
    if seen.len() != 3 || seen.values().any(|&k| k < 3) {
        c.fail(format!("fixture covers the methods {seen:?}"));
    }
    c.finish("worst relative differences against scipy.stats.wilcoxon:")
}

#[test]
fn holm_matches_reference() -> Result<(), String> {
    let doc = load()?;
    let mut c = Checker::default();
    for (k, case) in list(&doc, "holm")?.iter().enumerate() {
        let (p, want) = (nums(case, "p")?, nums(case, "adjusted")?);
        let got = holm(&p);
        if got.len() != want.len() {
            c.fail(format!("holm #{k}: {} values for {}", got.len(), want.len()));
            continue;
        }
        for (g, w) in got.iter().zip(&want) {
            c.check("holm", &format!("vector #{k}"), *g, *w, REL);
        }
    }
    c.finish("worst relative differences of the Holm adjustment:")
}

#[test]
fn descriptive_statistics_match_numpy_and_matplotlib() -> Result<(), String> {
    let doc = load()?;
    eprintln!("fixture: Matplotlib {}", field(&doc, "matplotlib_version")?);
    let mut c = Checker::default();
    for case in list(&doc, "descriptive")? {
        let name = text(case, "name")?;
        let x = nums(case, "x")?;
        c.check("mean", name, mean(&x), num(case, "mean")?, REL);
        c.check("median", name, median(&x), num(case, "median")?, REL);
        match case.get("std_dev").and_then(Value::as_f64) {
            Some(s) => c.check("std_dev", name, std_dev(&x), s, REL),
            None if std_dev(&x).is_nan() => {}
            None => c.fail(format!("{name}: std_dev of {} values should be NaN", x.len())),
        }
        for (q, want) in nums(case, "quantile_levels")?.iter().zip(nums(case, "quantiles")?) {
            c.check("quantile", &format!("{name} q={q:.3}"), quantile(&x, *q), want, REL);
        }
        let b = box_stats(&x).ok_or(format!("{name}: no box stats"))?;
        let want = field(case, "box")?;
        for (key, ours) in [
            ("q1", b.q1),
            ("median", b.median),
            ("q3", b.q3),
            ("whisker_low", b.whisker_low),
            ("whisker_high", b.whisker_high),
            ("min", b.min),
            ("max", b.max),
        ] {
            c.check(&format!("box {key}"), name, ours, num(want, key)?, REL);
        }
        if b.outliers != nums(want, "outliers")? || b.n != x.len() {
            c.fail(format!("{name}: outliers {:?} (n {}) vs {:?}", b.outliers, b.n, nums(want, "outliers")?));
        }
    }
    c.finish("worst relative differences against NumPy / Matplotlib:")
}

/// The comparison can fail: a case with one difference changed gets a different p-value, and
/// swapping x and y keeps p but not W+.
#[test]
fn perturbed_inputs_are_detected() -> Result<(), String> {
    let doc = load()?;
    let cases = list(&doc, "wilcoxon")?;
    for name in ["n12_exact", "n12_ties", "n30_ties_zeros_normal"] {
        let case = cases.iter().find(|c| c.get("name").and_then(Value::as_str) == Some(name)).ok_or(name)?;
        let (mut x, y) = (nums(case, "x")?, nums(case, "y")?);
        let p = num(case, "p_value")?;
        let swapped = wilcoxon_signed_rank(&y, &x).map_err(|e| e.to_string())?;
        if rel_diff(swapped.p_value, p) > REL_NORMAL_P || swapped.w_plus != num(case, "w_minus")? {
            return Err(format!("{name}: swapping x and y gave p {} W+ {}", swapped.p_value, swapped.w_plus));
        }
        // Flip the sign of the largest |difference|.
        let i = (0..x.len()).max_by(|&i, &j| (x[i] - y[i]).abs().total_cmp(&(x[j] - y[j]).abs())).ok_or(name)?;
        x[i] = 2.0 * y[i] - x[i];
        let w = wilcoxon_signed_rank(&x, &y).map_err(|e| e.to_string())?;
        if rel_diff(w.p_value, p) <= REL_NORMAL_P {
            return Err(format!("{name}: flipping pair {i} left p = {p} unchanged"));
        }
    }
    Ok(())
}
