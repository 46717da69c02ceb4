//! The trials table (`trials.csv`): one row per drawing, simulated or by a participant, with the
//! measures the study compares. Written and read by this module alone, so `avatar study report`
//! aggregates any mix of folders into the same table.
//!
//! Numbers are written with a fixed number of decimals (`{:.6}`; 9 for the Hu distances, which
//! are small), so that the same runs give the same bytes; a missing value is an empty field.

use std::fmt::Write as _;
use std::path::Path;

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
    /// From the start of teleoperation to the end of the drawing, s.
    pub completion_time_s: f64,
    /// Hu distances I1, I2, I3 of the drawing against the reference shape.
    pub hu: [f64; 3],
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

const HEADER: &str = "participant,shape,condition,trial,seed,outcome,viewpoint_quality,visible_ink_fraction,\
pen_tip_visible_fraction,completion_time_s,hu_i1,hu_i2,hu_i3,tracking_rms_mm,ink_coverage,keys,steering_s,unseen_s,run";

fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() { format!("{v:.decimals$}") } else { String::new() }
}

fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

/// The table as CSV text, header first.
pub fn to_csv(trials: &[Trial]) -> String {
    let mut out = String::from(HEADER);
    out.push('\n');
    for t in trials {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            field(&t.participant),
            field(&t.shape),
            t.condition.key(),
            t.trial,
            t.seed,
            field(&t.outcome),
            num(t.viewpoint_quality, 6),
            num(t.visible_ink_fraction, 6),
            num(t.pen_tip_visible_fraction, 6),
            num(t.completion_time_s, 3),
            num(t.hu[0], 9),
            num(t.hu[1], 9),
            num(t.hu[2], 9),
            num(t.tracking_rms_mm, 6),
            num(t.ink_coverage, 6),
            t.keys,
            num(t.steering_s, 3),
            num(t.unseen_s, 3),
            field(&t.run),
        );
    }
    out
}

/// Splits one CSV line, with `"` quoting.
fn split(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted, mut chars) = (vec![], String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// The rows of a table this module writes: `header` first, then `fields` fields a line, each
/// line made into a row by `row` (given the fields and a way to name the line in an error).
fn read_table<T>(
    path: &Path,
    header: &str,
    what: &str,
    fields: usize,
    row: impl Fn(&[String], &dyn Fn(&str) -> String) -> Result<T, String>,
) -> Result<Vec<T>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h == header => {}
        _ => return Err(format!("{}: line 1 is not the {what} table's header", path.display())),
    }
    let mut out = vec![];
    for (i, line) in lines.filter(|(_, l)| !l.trim().is_empty()) {
        let at = |what: &str| format!("{} line {}: {what}", path.display(), i + 1);
        let f = split(line);
        if f.len() != fields {
            return Err(at(&format!("{} fields, not {fields}", f.len())));
        }
        out.push(row(&f, &at)?);
    }
    Ok(out)
}

/// Reads a `trials.csv`.
///
/// # Errors
///
/// The file and line that is not a row of this table, and why.
pub fn read_csv(path: &Path) -> Result<Vec<Trial>, String> {
    read_table(path, HEADER, "trials", 19, |f, at| {
        let real = |k: usize| -> Result<f64, String> {
            if f[k].is_empty() {
                Ok(f64::NAN)
            } else {
                f[k].parse().map_err(|_| at(&format!("'{}' is not a number", f[k])))
            }
        };
        let int =
            |k: usize| -> Result<u64, String> { f[k].parse().map_err(|_| at(&format!("'{}' is not a count", f[k]))) };
        Ok(Trial {
            participant: f[0].clone(),
            shape: f[1].clone(),
            condition: Condition::parse(&f[2]).ok_or_else(|| at(&format!("'{}' is not a condition", f[2])))?,
            trial: int(3)? as u32,
            seed: int(4)?,
            outcome: f[5].clone(),
            viewpoint_quality: real(6)?,
            visible_ink_fraction: real(7)?,
            pen_tip_visible_fraction: real(8)?,
            completion_time_s: real(9)?,
            hu: [real(10)?, real(11)?, real(12)?],
            tracking_rms_mm: real(13)?,
            ink_coverage: real(14)?,
            keys: int(15)?,
            steering_s: real(16)?,
            unseen_s: real(17)?,
            run: f[18].clone(),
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

const ANSWERS_HEADER: &str = "participant,condition,item,value";

/// The answers as CSV text, header first.
pub fn answers_csv(answers: &[Answer]) -> String {
    let mut out = String::from(ANSWERS_HEADER);
    out.push('\n');
    for a in answers {
        let _ = writeln!(out, "{},{},{},{}", field(&a.participant), a.condition.key(), field(&a.item), num(a.value, 1));
    }
    out
}

/// Reads a `questionnaire.csv`.
///
/// # Errors
///
/// The file and line that is not a row of this table, and why.
pub fn read_answers(path: &Path) -> Result<Vec<Answer>, String> {
    read_table(path, ANSWERS_HEADER, "questionnaire", 4, |f, at| {
        Ok(Answer {
            participant: f[0].clone(),
            condition: Condition::parse(&f[1]).ok_or_else(|| at(&format!("'{}' is not a condition", f[1])))?,
            item: f[2].clone(),
            value: f[3].parse().map_err(|_| at(&format!("'{}' is not a number", f[3])))?,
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
            completion_time_s: 17.25,
            hu: [0.001, 0.0002, f64::NAN],
            tracking_rms_mm: 0.05,
            ink_coverage: 1.0,
            keys: 3,
            steering_s: 1.5,
            unseen_s: 0.0,
            run: "runs/circle, \"odd\"".into(),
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
        assert_eq!(to_csv(&back), csv, "what is read writes the same bytes");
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
