//! The trials table (`trials.csv`): one row per drawing, simulated or by a participant, with the
//! measures the study compares. Written and read by this module alone, so `avatar study report`
//! aggregates any mix of folders into the same table.
//!
//! Numbers are written with a fixed number of decimals (`{:.6}`; 9 for the Hu distances, which
//! are small), so that the same runs give the same bytes; a missing value is an empty field. The
//! `csv` crate quotes and reads the fields (a participant's id or a run folder with a comma, a
//! quote or a newline reads back as written), and a table is read by its header's column names,
//! so a table written before a column was added still reads.

use std::path::Path;

use crate::accuracy::Accuracy;

/// The camera conditions (the seed's three, the best fixed pose in hindsight, and the ablation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Condition {
    /// `st`: the stationary pose of the config.
    St,
    /// `st-best`: the one fixed pose that scores best over the drawing in hindsight.
    StBest,
    /// `te`: the operator steers the camera with keys.
    Te,
    /// `au`: the planner chooses the viewpoint.
    Au,
    /// `au-cm0`: the planner without memory (`planner.memory_rate_per_s` = 0).
    AuNoMemory,
}

impl Condition {
    /// Every condition, in the order of the tables and figures.
    pub const ALL: [Self; 5] = [Self::St, Self::StBest, Self::Te, Self::Au, Self::AuNoMemory];

    /// The name in `trials.csv` and on the command line.
    pub fn key(self) -> &'static str {
        match self {
            Self::St => "st",
            Self::StBest => "st-best",
            Self::Te => "te",
            Self::Au => "au",
            Self::AuNoMemory => "au-cm0",
        }
    }

    /// The name in the tables and figures (the seed's names for its three).
    pub fn label(self) -> &'static str {
        match self {
            Self::St => "ST",
            Self::StBest => "ST-best",
            Self::Te => "TE",
            Self::Au => "AU",
            Self::AuNoMemory => "AU (c_m = 0)",
        }
    }

    /// The stack's `--camera` for it.
    pub fn camera(self) -> &'static str {
        match self {
            Self::St | Self::StBest => "st",
            Self::Te => "te",
            Self::Au | Self::AuNoMemory => "au",
        }
    }

    /// Parses [`Self::key`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.key() == s)
    }
}

/// One drawing and its measures.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// `sim` for the simulated operator, else the participant's id.
    pub participant: String,
    pub shape: String,
    pub condition: Condition,
    /// The trial's number within its shape and condition, from 1.
    pub trial: u32,
    /// The simulated operator's seed (0 for a participant).
    pub seed: u64,
    /// `completed`, or why the run did not complete (`stopped`, `interrupted`, `failed`).
    pub outcome: String,
    /// Mean viewpoint quality over the drawing's frames, 0..=1.
    pub viewpoint_quality: f64,
    /// Mean share of the drawn ink the rendered frames showed, 0..=1.
    pub visible_ink_fraction: f64,
    /// Share of the frames that showed the pen tip (the planner's rays), 0..=1.
    pub pen_tip_visible_fraction: f64,
    /// What the picture showed a person (`metrics.json` `view`, means over the drawing's frames):
    /// the share of the inked canvas shown unhidden at `camera.legible_px_per_mm` or better,
    /// 0..=1; the resolution at the visible ink, px/mm; the sheet's share of the frame, 0..=1.
    pub legible_ink_fraction: f64,
    pub px_per_mm_ink: f64,
    pub sheet_share: f64,
    /// From the start of teleoperation to the end of the drawing, s.
    pub completion_time_s: f64,
    /// Hu distances I1, I2, I3 of the drawing against the reference shape.
    pub hu: [f64; 3],
    /// The drawing's ink against the path the drawer aimed at, in millimetres
    /// ([`crate::accuracy`]): the shape shown, or a simulated operator's trial's own path.
    pub accuracy: Accuracy,
    /// The ink against the operator's path, RMS, mm.
    pub tracking_rms_mm: f64,
    /// Share of the operator's pen-down path with ink on it.
    pub ink_coverage: f64,
    /// Camera keys pressed, and the time steering kept the operator from drawing, s.
    pub keys: u64,
    pub steering_s: f64,
    /// Drawing time the frames did not show the pen tip, s (the simulated operator's view).
    pub unseen_s: f64,
    /// The run folder, relative to the study's folder.
    pub run: String,
}

/// The columns, in order. A table written before a column was added reads with it missing (as
/// not a number): `OPTIONAL` names those.
const COLUMNS: [&str; 26] = [
    "participant",
    "shape",
    "condition",
    "trial",
    "seed",
    "outcome",
    "viewpoint_quality",
    "visible_ink_fraction",
    "pen_tip_visible_fraction",
    "legible_ink_fraction",
    "px_per_mm_ink",
    "sheet_share",
    "completion_time_s",
    "hu_i1",
    "hu_i2",
    "hu_i3",
    "chamfer_mean_mm",
    "chamfer_p95_mm",
    "reference_within_1mm",
    "ink_within_1mm",
    "tracking_rms_mm",
    "ink_coverage",
    "keys",
    "steering_s",
    "unseen_s",
    "run",
];

/// The columns added by issue 25: a table from before reads with them not a number.
const OPTIONAL: [&str; 7] = [
    "legible_ink_fraction",
    "px_per_mm_ink",
    "sheet_share",
    "chamfer_mean_mm",
    "chamfer_p95_mm",
    "reference_within_1mm",
    "ink_within_1mm",
];

fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() { format!("{v:.decimals$}") } else { String::new() }
}

/// A trial's fields in [`COLUMNS`]' order.
fn row(t: &Trial) -> Vec<String> {
    vec![
        t.participant.clone(),
        t.shape.clone(),
        t.condition.key().to_string(),
        t.trial.to_string(),
        t.seed.to_string(),
        t.outcome.clone(),
        num(t.viewpoint_quality, 6),
        num(t.visible_ink_fraction, 6),
        num(t.pen_tip_visible_fraction, 6),
        num(t.legible_ink_fraction, 6),
        num(t.px_per_mm_ink, 6),
        num(t.sheet_share, 6),
        num(t.completion_time_s, 3),
        num(t.hu[0], 9),
        num(t.hu[1], 9),
        num(t.hu[2], 9),
        num(t.accuracy.chamfer_mean_mm, 6),
        num(t.accuracy.chamfer_p95_mm, 6),
        num(t.accuracy.reference_covered, 6),
        num(t.accuracy.ink_on_reference, 6),
        num(t.tracking_rms_mm, 6),
        num(t.ink_coverage, 6),
        t.keys.to_string(),
        num(t.steering_s, 3),
        num(t.unseen_s, 3),
        t.run.clone(),
    ]
}

/// `records` as CSV text (RFC 4180 quoting by the `csv` crate), `header` first.
fn write_table(header: &[&str], records: impl Iterator<Item = Vec<String>>) -> String {
    let mut w = csv::Writer::from_writer(vec![]);
    let io = "a CSV writer into memory does not fail";
    w.write_record(header).expect(io);
    for r in records {
        w.write_record(&r).expect(io);
    }
    String::from_utf8(w.into_inner().expect(io)).expect("the fields are UTF-8")
}

/// The table as CSV text, header first.
pub fn to_csv(trials: &[Trial]) -> String {
    write_table(&COLUMNS, trials.iter().map(row))
}

/// The rows of a table this module writes, read by column name: `required` must all be in its
/// header (`optional` may be), each record made into a row by `row` (given a way to get a named
/// field, empty when an optional column is missing, and a way to name the record in an error).
fn read_table<T>(
    path: &Path,
    what: &str,
    required: &[&str],
    optional: &[&str],
    row: impl Fn(&dyn Fn(&str) -> String, &dyn Fn(&str) -> String) -> Result<T, String>,
) -> Result<Vec<T>, String> {
    let mut r = csv::ReaderBuilder::new().from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let header = r.headers().map_err(|e| format!("{}: line 1: {e}", path.display()))?.clone();
    let index = |name: &str| header.iter().position(|h| h == name);
    if let Some(missing) = required.iter().find(|c| !optional.contains(c) && index(c).is_none()) {
        return Err(format!("{}: line 1 is not the {what} table's header (no column '{missing}')", path.display()));
    }
    let columns: Vec<(&str, Option<usize>)> = required.iter().map(|c| (*c, index(c))).collect();
    let mut out = vec![];
    for rec in r.records() {
        let rec = rec.map_err(|e| format!("{}: {e}", path.display()))?;
        let line = rec.position().map_or(0, csv::Position::line);
        let at = |what: &str| format!("{} line {line}: {what}", path.display());
        let get = |name: &str| -> String {
            let i = columns.iter().find(|(c, _)| *c == name).and_then(|(_, i)| *i);
            i.and_then(|i| rec.get(i)).unwrap_or("").to_string()
        };
        out.push(row(&get, &at)?);
    }
    Ok(out)
}

/// Reads a `trials.csv`.
///
/// # Errors
///
/// The file and line that is not a row of this table, and why.
pub fn read_csv(path: &Path) -> Result<Vec<Trial>, String> {
    read_table(path, "trials", &COLUMNS, &OPTIONAL, |f, at| {
        let real = |k: &str| -> Result<f64, String> {
            let v = f(k);
            if v.is_empty() { Ok(f64::NAN) } else { v.parse().map_err(|_| at(&format!("{k} '{v}' is not a number"))) }
        };
        let int = |k: &str| -> Result<u64, String> {
            f(k).parse().map_err(|_| at(&format!("{k} '{}' is not a count", f(k))))
        };
        Ok(Trial {
            participant: f("participant"),
            shape: f("shape"),
            condition: Condition::parse(&f("condition"))
                .ok_or_else(|| at(&format!("'{}' is not a condition", f("condition"))))?,
            trial: int("trial")? as u32,
            seed: int("seed")?,
            outcome: f("outcome"),
            viewpoint_quality: real("viewpoint_quality")?,
            visible_ink_fraction: real("visible_ink_fraction")?,
            pen_tip_visible_fraction: real("pen_tip_visible_fraction")?,
            legible_ink_fraction: real("legible_ink_fraction")?,
            px_per_mm_ink: real("px_per_mm_ink")?,
            sheet_share: real("sheet_share")?,
            completion_time_s: real("completion_time_s")?,
            hu: [real("hu_i1")?, real("hu_i2")?, real("hu_i3")?],
            accuracy: Accuracy {
                chamfer_mean_mm: real("chamfer_mean_mm")?,
                chamfer_p95_mm: real("chamfer_p95_mm")?,
                reference_covered: real("reference_within_1mm")?,
                ink_on_reference: real("ink_within_1mm")?,
            },
            tracking_rms_mm: real("tracking_rms_mm")?,
            ink_coverage: real("ink_coverage")?,
            keys: int("keys")?,
            steering_s: real("steering_s")?,
            unseen_s: real("unseen_s")?,
            run: f("run"),
        })
    })
}

/// One questionnaire answer (`questionnaire.csv`): a participant's value of an item after a
/// condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    pub participant: String,
    pub condition: Condition,
    /// The item's id (`mental_demand`, ..., `tlx_effort`).
    pub item: String,
    pub value: f64,
}

const ANSWERS_HEADER: [&str; 4] = ["participant", "condition", "item", "value"];

/// The answers as CSV text, header first.
pub fn answers_csv(answers: &[Answer]) -> String {
    write_table(
        &ANSWERS_HEADER,
        answers
            .iter()
            .map(|a| vec![a.participant.clone(), a.condition.key().to_string(), a.item.clone(), num(a.value, 1)]),
    )
}

/// Reads a `questionnaire.csv`.
///
/// # Errors
///
/// The file and line that is not a row of this table, and why.
pub fn read_answers(path: &Path) -> Result<Vec<Answer>, String> {
    read_table(path, "questionnaire", &ANSWERS_HEADER, &[], |f, at| {
        Ok(Answer {
            participant: f("participant"),
            condition: Condition::parse(&f("condition"))
                .ok_or_else(|| at(&format!("'{}' is not a condition", f("condition"))))?,
            item: f("item"),
            value: f("value").parse().map_err(|_| at(&format!("'{}' is not a number", f("value"))))?,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(c: Condition, q: f64) -> Trial {
        Trial {
            participant: "sim".into(),
            shape: "circle".into(),
            condition: c,
            trial: 1,
            seed: 42,
            outcome: "completed".into(),
            viewpoint_quality: q,
            visible_ink_fraction: 0.5,
            pen_tip_visible_fraction: 1.0,
            legible_ink_fraction: 0.75,
            px_per_mm_ink: 1.5,
            sheet_share: 0.25,
            completion_time_s: 17.25,
            hu: [0.001, 0.0002, f64::NAN],
            accuracy: Accuracy {
                chamfer_mean_mm: 0.25,
                chamfer_p95_mm: 1.5,
                reference_covered: 0.95,
                ink_on_reference: f64::NAN,
            },
            tracking_rms_mm: 0.05,
            ink_coverage: 1.0,
            keys: 3,
            steering_s: 1.5,
            unseen_s: 0.0,
            run: "runs/circle, \"odd\"\nsecond line".into(),
        }
    }

    #[test]
    fn a_table_reads_back_as_written_and_a_foreign_file_is_refused_by_line() {
        let rows = vec![trial(Condition::Au, 0.987654321), trial(Condition::StBest, 0.5)];
        let csv = to_csv(&rows);
        let dir = std::env::temp_dir().join(format!("study-trials-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("trials.csv");
        std::fs::write(&p, &csv).unwrap();
        let back = read_csv(&p).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[0].viewpoint_quality, 0.987654);
        assert!(back[0].hu[2].is_nan() && back[0].run == rows[0].run && back[1].condition == Condition::StBest);
        assert!(back[0].accuracy.ink_on_reference.is_nan() && back[0].accuracy.chamfer_p95_mm == 1.5);
        assert_eq!(to_csv(&back), csv, "what is read writes the same bytes");
        // A table from before issue 25's columns reads, with them not a number.
        let old_header = "participant,shape,condition,trial,seed,outcome,viewpoint_quality,visible_ink_fraction,\
pen_tip_visible_fraction,completion_time_s,hu_i1,hu_i2,hu_i3,tracking_rms_mm,ink_coverage,keys,steering_s,unseen_s,run";
        std::fs::write(
            &p,
            format!(
                "{old_header}\nsim,circle,au,1,42,completed,0.9,0.5,1.0,17.25,0.001,0.0002,,0.05,1.0,3,1.5,0.0,runs/x\n"
            ),
        )
        .unwrap();
        let old = read_csv(&p).unwrap();
        assert!(old[0].legible_ink_fraction.is_nan() && old[0].accuracy.chamfer_mean_mm.is_nan() && old[0].keys == 3);
        std::fs::write(&p, csv.replace(",au,", ",xx,")).unwrap();
        let e = read_csv(&p).unwrap_err();
        assert!(e.contains("line 2") && e.contains("'xx' is not a condition"), "{e}");
        std::fs::write(&p, "a,b\n").unwrap();
        assert!(read_csv(&p).unwrap_err().contains("line 1"));
        let answers =
            vec![Answer { participant: "P1".into(), condition: Condition::Te, item: "overall".into(), value: 7.0 }];
        std::fs::write(&p, answers_csv(&answers)).unwrap();
        assert_eq!(read_answers(&p).unwrap(), answers);
        std::fs::write(&p, answers_csv(&answers).replace(",7.0", ",seven")).unwrap();
        assert!(read_answers(&p).unwrap_err().contains("'seven' is not a number"));
    }
}
