//! `avatar study`: the evaluation of the drawing robot avatar (issue 12).
//!
//! * [`accuracy`]: the drawing's ink against the reference path in millimetres (chamfer
//!   distances, coverage and precision within 1 mm), which rank drawings as the eye does.
//! * [`hu`]: image moments, Hu's moment invariants and the Hu-based shape distances, reproducing
//!   OpenCV's `moments`, `HuMoments` and `matchShapes` without OpenCV at run time.
//! * [`stats`]: descriptive statistics (mean, standard deviation, NumPy's quantiles, Tukey box
//!   statistics), the Wilcoxon signed-rank test for paired samples as SciPy computes it, and the
//!   Holm-Bonferroni adjustment of p-values.
//! * [`trials`]: the trials table (`trials.csv`), one row per drawing.
//! * [`report`]: `summary.md` and the figures from a trials table.
//! * [`figures`]: box plots per condition and the drawings side by side, as SVG and PNG.

pub mod accuracy;
pub mod figures;
pub mod hu;
pub mod report;
pub mod stats;
pub mod trials;
