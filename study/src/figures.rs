//! Publication-style figures for `avatar study`.
//!
//! The study compares drawings made by the robot under several camera conditions (ST: stationary camera, ST-best:
//! best fixed camera pose in hindsight, TE: teleoperated camera, AU: autonomous camera, plus ablations such as
//! `AU (c_m = 0)`). This module turns the per-run metrics and drawings into figures of the kind a paper shows:
//!
//! - [`box_plot_svg`]: Tukey box plots, one box per condition, one panel per shape (or one "all shapes" panel),
//!   with the individual runs optionally overlaid.
//! - [`image_grid_svg`]: the drawings themselves side by side, shape × condition.
//! - [`svg_to_png`]: rasterises either figure (or any SVG) to a PNG on a white background.
//!
//! Figures are plain, self-contained SVG strings: they can be written to disk as they are, embedded in HTML, or
//! rasterised. Every condition keeps the same colour in every figure ([`condition_colour`]), taken from the
//! colour-blind safe Okabe–Ito palette.
//!
//! ```no_run
//! use study::figures::{box_plot_svg, svg_to_png, BoxPlot, BoxSeries, Panel};
//!
//! let plot = BoxPlot {
//!     title: "Completion time".into(),
//!     y_label: "completion time (s)".into(),
//!     panels: vec![Panel {
//!         title: "square".into(),
//!         boxes: vec![
//!             BoxSeries { label: "ST".into(), values: vec![41.0, 44.5, 39.2] },
//!             BoxSeries { label: "AU".into(), values: vec![30.1, 28.7, 33.0] },
//!         ],
//!     }],
//!     ..BoxPlot::default()
//! };
//! let svg = box_plot_svg(&plot);
//! let png = svg_to_png(&svg, 2.0)?;
//! # Ok::<(), study::figures::FigureError>(())
//! ```

mod box_plot;
mod colour;
mod image_grid;
mod latency;
mod raster;
mod svg;
mod ticks;

pub use box_plot::{BoxPlot, BoxSeries, Panel, box_plot_svg};
pub use colour::{Rgb, condition_colour};
pub use image_grid::{GridImage, ImageGrid, image_grid_svg};
pub use latency::{LatencyHistogram, LatencySeries, latency_histogram_svg};
pub use raster::{FONT_PACKAGE, FigureError, svg_to_png};

/// The font stack every figure asks for. DejaVu Sans comes first because the rasteriser's layout estimates are
/// made with its metrics (it is also the widest of the three, so the estimates are safe for the others).
pub const FONT_FAMILY: &str = "DejaVu Sans, Liberation Sans, Arial, sans-serif";
