//! The study's report from a trials table: `summary.md` (mean and standard deviation per shape and
//! condition and per condition, paired comparisons, the targets, where the results follow the
//! seed's direction and where they do not) and the figures (box plots per condition in the style
//! of the seed's Fig. 7, the drawings side by side), as SVG and PNG.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

use crate::figures::{BoxPlot, BoxSeries, GridImage, ImageGrid, Panel, box_plot_svg, image_grid_svg, svg_to_png};
use crate::stats::{holm, mean, std_dev, wilcoxon_signed_rank};
use crate::trials::{Answer, Condition, Trial};

/// One measure of a trial.
#[derive(Clone, Copy)]
pub struct Measure {
    /// File-name stem of its figure, and its name in the tables.
    pub key: &'static str,
    pub name: &'static str,
    /// The axis label, with the unit.
    pub axis: &'static str,
    pub get: fn(&Trial) -> f64,
    /// Higher is better (else lower is).
    pub higher_better: bool,
    /// It has a box-plot figure.
    pub plotted: bool,
    /// The figure shows `log10` of it (the shapes' distances span orders of magnitude: the
    /// triangle's are a hundred times the others').
    pub log_plot: bool,
}

/// The measures, in the tables' order.
pub const MEASURES: [Measure; 16] = [
    Measure {
        key: "viewpoint_quality",
        name: "viewpoint quality",
        axis: "viewpoint quality (0-1)",
        get: |t| t.viewpoint_quality,
        higher_better: true,
        plotted: true,
        log_plot: false,
    },
    Measure {
        key: "visible_ink",
        name: "visible ink fraction",
        axis: "visible ink fraction (0-1)",
        get: |t| t.visible_ink_fraction,
        higher_better: true,
        plotted: true,
        log_plot: false,
    },
    Measure {
        key: "legible_ink",
        name: "legible ink",
        axis: "share of the ink shown at a legible resolution (0-1)",
        get: |t| t.legible_ink_fraction,
        higher_better: true,
        plotted: true,
        log_plot: false,
    },
    Measure {
        key: "px_per_mm_ink",
        name: "resolution at the ink (px/mm)",
        axis: "resolution at the visible ink (px/mm)",
        get: |t| t.px_per_mm_ink,
        higher_better: true,
        plotted: true,
        log_plot: false,
    },
    Measure {
        key: "sheet_share",
        name: "sheet's share of the frame",
        axis: "sheet's share of the frame (0-1)",
        get: |t| t.sheet_share,
        higher_better: true,
        plotted: false,
        log_plot: false,
    },
    Measure {
        key: "chamfer",
        name: "chamfer distance (mm)",
        axis: "chamfer distance to the reference, mean both ways (mm)",
        get: |t| t.accuracy.chamfer_mean_mm,
        higher_better: false,
        plotted: true,
        log_plot: false,
    },
    Measure {
        key: "chamfer_p95",
        name: "chamfer distance p95 (mm)",
        axis: "chamfer distance to the reference, p95 (mm)",
        get: |t| t.accuracy.chamfer_p95_mm,
        higher_better: false,
        plotted: false,
        log_plot: false,
    },
    Measure {
        key: "reference_within_1mm",
        name: "reference within 1 mm of ink",
        axis: "share of the reference within 1 mm of ink (0-1)",
        get: |t| t.accuracy.reference_covered,
        higher_better: true,
        plotted: true,
        log_plot: false,
    },
    Measure {
        key: "ink_within_1mm",
        name: "ink within 1 mm of the reference",
        axis: "share of the ink within 1 mm of the reference (0-1)",
        get: |t| t.accuracy.ink_on_reference,
        higher_better: true,
        plotted: false,
        log_plot: false,
    },
    Measure {
        key: "shape_distance",
        name: "shape distance I2",
        axis: "Hu shape distance I2, log10",
        get: |t| t.hu[1],
        higher_better: false,
        plotted: true,
        log_plot: true,
    },
    // I1 = sum |1/mA - 1/mB| explodes when a log-invariant m is near 0 (|h| near 1): a
    // signature's reaches thousands. In the tables, not in the figures or the directions.
    Measure {
        key: "shape_distance_i1",
        name: "shape distance I1",
        axis: "Hu shape distance I1, log10",
        get: |t| t.hu[0],
        higher_better: false,
        plotted: false,
        log_plot: false,
    },
    Measure {
        key: "shape_distance_i3",
        name: "shape distance I3",
        axis: "Hu shape distance I3 (-)",
        get: |t| t.hu[2],
        higher_better: false,
        plotted: false,
        log_plot: false,
    },
    Measure {
        key: "completion_time",
        name: "completion time (s)",
        axis: "completion time (s)",
        get: |t| t.completion_time_s,
        higher_better: false,
        plotted: true,
        log_plot: false,
    },
    Measure {
        key: "ink_coverage",
        name: "ink coverage",
        axis: "share of the operator's path inked (0-1)",
        get: |t| t.ink_coverage,
        higher_better: true,
        plotted: false,
        log_plot: false,
    },
    Measure {
        key: "tracking",
        name: "tracking RMS (mm)",
        axis: "tracking error RMS (mm)",
        get: |t| t.tracking_rms_mm,
        higher_better: false,
        plotted: false,
        log_plot: false,
    },
    Measure {
        key: "steering",
        name: "time steering (s)",
        axis: "time spent steering the camera (s)",
        get: |t| t.steering_s,
        higher_better: false,
        plotted: false,
        log_plot: false,
    },
];

/// The comparisons of the paired tests: (a, b), a's values against b's.
const PAIRS: [(Condition, Condition); 6] = [
    (Condition::Au, Condition::St),
    (Condition::Au, Condition::StBest),
    (Condition::Au, Condition::Te),
    (Condition::StBest, Condition::St),
    (Condition::Te, Condition::St),
    (Condition::Au, Condition::AuNoMemory),
];

/// What the report says about where its trials came from, at its top.
#[derive(Debug, Clone, Default)]
pub struct Provenance {
    /// Lines of Markdown (the command, the seed, the machine, the model statement).
    pub lines: Vec<String>,
}

fn finite(v: impl IntoIterator<Item = f64>) -> Vec<f64> {
    v.into_iter().filter(|x| x.is_finite()).collect()
}

/// A p-value: four decimals, or two significant digits below 0.001.
fn p_text(p: f64) -> String {
    if p < 1e-3 { format!("{p:.1e}") } else { format!("{p:.4}") }
}

/// A Markdown table's head: `first`, then a column per condition.
fn table_head(s: &mut String, first: &str, conds: &[Condition]) {
    let _ = write!(s, "| {first} |");
    for c in conds {
        let _ = write!(s, " {} |", c.label());
    }
    let _ = write!(s, "\n|---|");
    for _ in conds {
        let _ = write!(s, "---|");
    }
    s.push('\n');
}

fn mean_sd(v: &[f64]) -> String {
    match v.len() {
        0 => "-".into(),
        1 => format!("{:.3}", v[0]),
        _ => format!("{:.3} ± {:.3}", mean(v), std_dev(v)),
    }
}

/// The conditions and shapes present, in the tables' order.
fn present(trials: &[Trial]) -> (Vec<Condition>, Vec<String>) {
    let conds: BTreeSet<Condition> = trials.iter().map(|t| t.condition).collect();
    let mut shapes: Vec<String> = vec![];
    for t in trials {
        if !shapes.contains(&t.shape) {
            shapes.push(t.shape.clone());
        }
    }
    (conds.into_iter().collect(), shapes)
}

/// Values of `m` for completed trials, by (shape or `None` for all, condition).
fn values(trials: &[Trial], m: &Measure, shape: Option<&str>, c: Condition) -> Vec<f64> {
    finite(
        trials
            .iter()
            .filter(|t| t.outcome == "completed" && t.condition == c && shape.is_none_or(|s| t.shape == s))
            .map(m.get),
    )
}

/// Paired values of `m` for conditions `a` and `b`: the same participant, shape and trial.
fn paired(trials: &[Trial], m: &Measure, a: Condition, b: Condition) -> (Vec<f64>, Vec<f64>) {
    let key = |t: &Trial| (t.participant.clone(), t.shape.clone(), t.trial);
    let of = |c: Condition| -> BTreeMap<(String, String, u32), f64> {
        trials
            .iter()
            .filter(|t| t.outcome == "completed" && t.condition == c && (m.get)(t).is_finite())
            .map(|t| (key(t), (m.get)(t)))
            .collect()
    };
    let (va, vb) = (of(a), of(b));
    va.iter().filter_map(|(k, x)| vb.get(k).map(|y| (*x, *y))).unzip()
}

/// The Markdown summary.
pub fn summary_md(trials: &[Trial], provenance: &Provenance) -> String {
    let (conds, shapes) = present(trials);
    let mut s = String::from("# The study\n\n");
    for l in &provenance.lines {
        let _ = writeln!(s, "{l}");
    }
    let failed: Vec<&Trial> = trials.iter().filter(|t| t.outcome != "completed").collect();
    let _ = writeln!(
        s,
        "\n{} trials, {} completed{}.\n",
        trials.len(),
        trials.len() - failed.len(),
        if failed.is_empty() {
            String::new()
        } else {
            format!(
                "; not completed (left out of every figure and test): {}",
                failed
                    .iter()
                    .map(|t| format!("{} {} #{} ({})", t.shape, t.condition.label(), t.trial, t.outcome))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    // Per shape and condition, then per condition.
    let _ = writeln!(s, "## Mean ± standard deviation per shape and condition\n");
    for m in MEASURES {
        let _ = writeln!(s, "### {}\n", m.name);
        table_head(&mut s, "shape", &conds);
        for shape in shapes.iter().map(|x| Some(x.as_str())).chain([None]) {
            let _ = write!(s, "| {} |", shape.unwrap_or("**all shapes**"));
            for c in &conds {
                let _ = write!(s, " {} |", mean_sd(&values(trials, &m, shape, *c)));
            }
            s.push('\n');
        }
        s.push('\n');
    }
    // Paired comparisons.
    let _ = writeln!(
        s,
        "## Paired comparisons (all shapes)\n\nWilcoxon signed-rank test on the pairs of trials with the same \
         participant (or simulated operator's seed), shape and trial number; two-sided; exact where SciPy's `auto` \
         is exact. p (Holm) is adjusted over the comparisons of one measure. r is the matched-pairs rank-biserial \
         correlation (Kerby 2014): +1 when every pair favours the first condition's larger value. Not a \
         substitute for a user study: with the simulated operator the pairs share a seed, not a person.\n"
    );
    let _ = writeln!(s, "| measure | comparison | pairs | median difference | W | p | p (Holm) | r |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for m in MEASURES {
        let mut rows = vec![];
        for (a, b) in PAIRS {
            let (x, y) = paired(trials, &m, a, b);
            if x.is_empty() {
                continue;
            }
            let d: Vec<f64> = x.iter().zip(&y).map(|(a, b)| a - b).collect();
            rows.push((a, b, x.len(), crate::stats::median(&d), wilcoxon_signed_rank(&x, &y).ok()));
        }
        let ps: Vec<f64> = rows.iter().filter_map(|r| r.4.as_ref().map(|w| w.p_value)).collect();
        let adjusted = holm(&ps);
        let mut k = 0;
        for (a, b, n, med, w) in rows {
            match w {
                Some(w) => {
                    let _ = writeln!(
                        s,
                        "| {} | {} vs {} | {n} | {med:+.4} | {:.1} | {} | {} | {:+.2} |",
                        m.name,
                        a.label(),
                        b.label(),
                        w.statistic,
                        p_text(w.p_value),
                        p_text(adjusted[k]),
                        w.rank_biserial
                    );
                    k += 1;
                }
                None => {
                    let _ = writeln!(
                        s,
                        "| {} | {} vs {} | {n} | {med:+.4} | - | - | - | - |",
                        m.name,
                        a.label(),
                        b.label()
                    );
                }
            }
        }
    }
    s.push('\n');
    s.push_str(&directions(trials, &shapes));
    s
}

/// The targets on the view, and the seed's direction on the drawing, per shape: what
/// follows and what does not, as it came out.
fn directions(trials: &[Trial], shapes: &[String]) -> String {
    let mut s = String::from("## Against the targets and the seed's direction\n\n");
    let m_of = |key: &str| MEASURES.into_iter().find(|m| m.key == key).expect("a measure");
    let means = |m: &Measure, shape: Option<&str>, c: Condition| {
        let v = values(trials, m, shape, c);
        (!v.is_empty()).then(|| mean(&v))
    };
    let cmp = |m: &Measure, shape: Option<&str>, a: Condition, b: Condition| -> Option<(bool, f64, f64)> {
        let (x, y) = (means(m, shape, a)?, means(m, shape, b)?);
        Some((if m.higher_better { x >= y } else { x <= y }, x, y))
    };
    for key in ["legible_ink", "viewpoint_quality", "visible_ink"] {
        let m = m_of(key);
        let _ = writeln!(s, "- **AU at least ST in {}** (a target):", m.name);
        for shape in shapes {
            match cmp(&m, Some(shape), Condition::Au, Condition::St) {
                Some((ok, x, y)) => {
                    let _ =
                        writeln!(s, "  - {shape}: AU {x:.3}, ST {y:.3}: {}", if ok { "met" } else { "**not met**" });
                }
                None => {
                    let _ = writeln!(s, "  - {shape}: no AU or ST trial");
                }
            }
        }
        let _ = writeln!(s, "- {} against ST-best (as it comes out):", m.name);
        for shape in shapes {
            if let Some((ok, x, y)) = cmp(&m, Some(shape), Condition::Au, Condition::StBest) {
                let _ = writeln!(
                    s,
                    "  - {shape}: AU {x:.3}, ST-best {y:.3}: {}",
                    if ok { "AU at least as good" } else { "the best fixed pose is better" }
                );
            }
        }
    }
    // Where the seed's Hu distance and the distance in millimetres rank the conditions apart.
    let _ = writeln!(
        s,
        "- **Hu against the millimetres**: per shape, the conditions from the most accurate drawing to the least \
         (mean), by the shape distance I2 and by the chamfer distance; where they differ, the eye sides with the \
         millimetres (the drawings figure shows both):"
    );
    let (hu, chamfer) = (m_of("shape_distance"), m_of("chamfer"));
    for shape in shapes {
        let order = |m: &Measure| {
            let mut v: Vec<(Condition, f64)> = Condition::ALL
                .into_iter()
                .filter_map(|c| means(m, Some(shape), c).filter(|x| x.is_finite()).map(|x| (c, x)))
                .collect();
            v.sort_by(|a, b| a.1.total_cmp(&b.1));
            v.iter().map(|(c, _)| c.label()).collect::<Vec<_>>()
        };
        let (a, b) = (order(&hu), order(&chamfer));
        let _ = writeln!(
            s,
            "  - {shape}: I2 {}; chamfer {}{}",
            a.join(" < "),
            b.join(" < "),
            if a == b { "" } else { ": **they disagree**" }
        );
    }
    for (key, what) in [("shape_distance", "shape distance I2"), ("completion_time", "completion time")] {
        let m = m_of(key);
        let _ = writeln!(
            s,
            "- **{what}**: the seed found AU better (lower) than ST and TE. Here, per shape (mean; AU against ST, \
             against TE):"
        );
        for shape in shapes {
            let r = |b: Condition| match cmp(&m, Some(shape), Condition::Au, b) {
                Some((true, x, y)) => format!("AU {x:.4} vs {y:.4}: follows"),
                Some((false, x, y)) => format!("AU {x:.4} vs {y:.4}: **does not follow**"),
                None => "-".to_string(),
            };
            let _ = writeln!(s, "  - {shape}: vs ST {}; vs TE {}", r(Condition::St), r(Condition::Te));
        }
    }
    s
}

/// The box plots of the plotted measures: one panel per shape and one for all shapes, one box per
/// condition. (file stem, SVG).
pub fn box_plots(trials: &[Trial]) -> Vec<(String, String)> {
    let (conds, shapes) = present(trials);
    MEASURES
        .iter()
        .filter(|m| m.plotted)
        .map(|m| {
            let panel = |title: String, shape: Option<&str>| Panel {
                title,
                boxes: conds
                    .iter()
                    .map(|c| {
                        let v = values(trials, m, shape, *c);
                        let v = if m.log_plot { v.into_iter().map(f64::log10).collect() } else { v };
                        BoxSeries { label: c.label().to_string(), values: v }
                    })
                    .collect(),
            };
            let mut panels: Vec<Panel> = shapes.iter().map(|sh| panel(sh.clone(), Some(sh))).collect();
            panels.push(panel("all shapes".into(), None));
            let plot = BoxPlot {
                title: format!("{} per camera condition", capitalise(m.name)),
                y_label: m.axis.to_string(),
                y_range: m.axis.contains("(0-1)").then_some((0.0, 1.0)),
                panels,
                show_points: true,
            };
            (m.key.to_string(), box_plot_svg(&plot))
        })
        .collect()
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    c.next().map(|f| f.to_uppercase().collect::<String>() + c.as_str()).unwrap_or_default()
}

/// The drawings side by side (shape x condition): each cell the first completed trial's drawing
/// (`drawing(trial)` gives its PNG and size), captioned with its Hu shape distance, its chamfer
/// distance and the share of the reference it covers.
pub fn drawings_grid(trials: &[Trial], drawing: impl Fn(&Trial) -> Option<(Vec<u8>, u32, u32)>) -> String {
    let (conds, shapes) = present(trials);
    let cells = shapes
        .iter()
        .map(|sh| {
            conds
                .iter()
                .map(|c| {
                    let t = trials.iter().find(|t| &t.shape == sh && t.condition == *c && t.outcome == "completed")?;
                    let (png, width, height) = drawing(t)?;
                    let caption = format!(
                        "I2 {:.4}, chamfer {:.2} mm, {:.0} % within 1 mm",
                        t.hu[1],
                        t.accuracy.chamfer_mean_mm,
                        t.accuracy.reference_covered * 100.0
                    );
                    Some(GridImage { png, width, height, caption: Some(caption) })
                })
                .collect()
        })
        .collect();
    image_grid_svg(&ImageGrid {
        title: "The drawings (first trial of each shape and condition)".into(),
        row_labels: shapes,
        col_labels: conds.iter().map(|c| c.label().to_string()).collect(),
        cells,
    })
}

/// The questionnaire's items in the order they were first answered.
fn items(answers: &[Answer]) -> Vec<String> {
    let mut out: Vec<String> = vec![];
    for a in answers {
        if !out.contains(&a.item) {
            out.push(a.item.clone());
        }
    }
    out
}

/// The questionnaire's tables: mean and standard deviation of each item per condition.
pub fn questionnaire_md(answers: &[Answer]) -> String {
    if answers.is_empty() {
        return String::new();
    }
    let conds: Vec<Condition> = answers.iter().map(|a| a.condition).collect::<BTreeSet<_>>().into_iter().collect();
    let mut s = String::from(
        "## The questionnaire\n\nAfter each condition, in the page: the seed's items on its 10-point scale (1 bad, \
         10 good) and, where asked, NASA-TLX's raw subscales (0 to 100; lower is less demand, and better \
         performance).\n\n",
    );
    table_head(&mut s, "item", &conds);
    for item in items(answers) {
        let _ = write!(s, "| {item} |");
        for c in &conds {
            let v = finite(answers.iter().filter(|a| a.item == item && a.condition == *c).map(|a| a.value));
            let _ = write!(s, " {} |", mean_sd(&v));
        }
        s.push('\n');
    }
    s.push('\n');
    s
}

/// The questionnaire's box plots: one panel per item, one box per condition.
pub fn questionnaire_plot(answers: &[Answer]) -> Option<String> {
    if answers.is_empty() {
        return None;
    }
    let conds: BTreeSet<Condition> = answers.iter().map(|a| a.condition).collect();
    let panels = items(answers)
        .into_iter()
        .map(|item| Panel {
            boxes: conds
                .iter()
                .map(|c| BoxSeries {
                    label: c.label().to_string(),
                    values: finite(answers.iter().filter(|a| a.item == item && a.condition == *c).map(|a| a.value)),
                })
                .collect(),
            title: item,
        })
        .collect();
    Some(box_plot_svg(&BoxPlot {
        title: "The questionnaire per camera condition".into(),
        y_label: "answer (the item's scale)".into(),
        y_range: None,
        panels,
        show_points: true,
    }))
}

/// Writes `summary.md` and `figures/*.svg|png` into `out`.
///
/// # Errors
///
/// The file that could not be written, and why (a figure that cannot be rasterised names the
/// missing font package).
pub fn write_report(
    trials: &[Trial],
    answers: &[Answer],
    out: &Path,
    provenance: &Provenance,
    drawing: impl Fn(&Trial) -> Option<(Vec<u8>, u32, u32)>,
) -> Result<Vec<std::path::PathBuf>, String> {
    let write = |p: &Path, bytes: &[u8]| std::fs::write(p, bytes).map_err(|e| format!("writing {}: {e}", p.display()));
    let summary = out.join("summary.md");
    write(&summary, (summary_md(trials, provenance) + &questionnaire_md(answers)).as_bytes())?;
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).map_err(|e| format!("{}: {e}", figures.display()))?;
    let mut written = vec![summary];
    let mut all = box_plots(trials);
    all.push(("drawings".into(), drawings_grid(trials, drawing)));
    if let Some(svg) = questionnaire_plot(answers) {
        all.push(("questionnaire".into(), svg));
    }
    for (stem, svg) in all {
        let (svg_path, png_path) = (figures.join(format!("{stem}.svg")), figures.join(format!("{stem}.png")));
        write(&svg_path, svg.as_bytes())?;
        let png = svg_to_png(&svg, 2.0).map_err(|e| format!("{}: {e}", png_path.display()))?;
        write(&png_path, &png)?;
        written.extend([svg_path, png_path]);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(shape: &str, c: Condition, k: u32, q: f64, hu: f64, time: f64) -> Trial {
        Trial {
            participant: "sim".into(),
            shape: shape.into(),
            condition: c,
            trial: k,
            seed: k as u64,
            outcome: "completed".into(),
            viewpoint_quality: q,
            visible_ink_fraction: q,
            legible_ink_fraction: q,
            px_per_mm_ink: 1.0 + q,
            sheet_share: q / 2.0,
            pen_tip_visible_fraction: 1.0,
            completion_time_s: time,
            hu: [hu, hu / 2.0, hu / 3.0],
            accuracy: crate::accuracy::Accuracy {
                chamfer_mean_mm: hu,
                chamfer_p95_mm: 2.0 * hu,
                reference_covered: 1.0 - hu / 10.0,
                ink_on_reference: 1.0 - hu / 20.0,
            },
            tracking_rms_mm: 0.1,
            ink_coverage: 1.0,
            keys: 0,
            steering_s: 0.0,
            unseen_s: 0.0,
            run: format!("runs/{shape}-{}-{k}", c.key()),
        }
    }

    #[test]
    fn the_summary_pairs_trials_and_says_where_the_seed_is_not_followed() {
        let mut trials = vec![];
        for k in 1..=6 {
            let e = k as f64 * 0.01;
            trials.push(t("line", Condition::St, k, 0.6 + e, 0.02, 20.0));
            trials.push(t("line", Condition::Au, k, 0.95 + e / 10.0, 0.03 + e, 19.0));
            trials.push(t("line", Condition::Te, k, 0.7 + e, 0.04, 40.0 + e));
        }
        let s = summary_md(&trials, &Provenance { lines: vec!["A model, not a user study.".into()] });
        assert!(s.contains("A model, not a user study."));
        assert!(s.contains("| line | 0.635 ± 0.019 |"), "{s}");
        // Six pairs all favouring AU: W = 0, exact p = 2/64, r = +1.
        assert!(s.contains("| viewpoint quality | AU vs ST | 6 |") && s.contains("| 0.0312 |"), "{s}");
        assert!(s.contains("+1.00 |"));
        assert!(s.contains("  - line: AU 0.954, ST 0.635: met"), "{s}");
        // The shape distance of AU is worse here than ST's: said, not hidden.
        assert!(s.contains("vs ST AU 0.0325 vs 0.0100: **does not follow**"), "{s}");
        // Conditions without trials are not in the tables.
        assert!(!s.contains("ST-best |"));
    }

    #[test]
    fn a_failed_trial_is_named_and_left_out() {
        let mut trials =
            vec![t("circle", Condition::Au, 1, 0.9, 0.01, 10.0), t("circle", Condition::St, 1, 0.5, 0.01, 10.0)];
        trials[1].outcome = "stopped".into();
        let s = summary_md(&trials, &Provenance::default());
        assert!(s.contains("not completed (left out of every figure and test): circle ST #1 (stopped)"), "{s}");
        assert!(s.contains("  - circle: no AU or ST trial"));
    }
}
