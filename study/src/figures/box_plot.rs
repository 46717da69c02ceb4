//! Box plots of a per-run metric: one box per condition, one panel per shape, a shared value axis.

mod key;
mod layout;

use self::layout::{Frame, LABEL_GAP, Layout, Row, TICK_LENGTH};
use super::colour::{Rgb, condition_colour};
use super::svg::{ASCENT, Anchor, CENTRE_BASELINE, FRAME, GRID, INK, MUTED, Num, SvgWriter, TextStyle};
use super::ticks::Axis;
use crate::stats::{BoxStats, box_stats, mean};

/// The finite values of a series, sorted ascending, and how many non-finite ones (NaN, ±∞) were
/// dropped.
#[derive(Debug, Clone, PartialEq)]
struct Cleaned {
    sorted: Vec<f64>,
    dropped: usize,
}

/// Drops the non-finite values of `values` and sorts the rest.
fn clean(values: &[f64]) -> Cleaned {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    Cleaned { dropped: values.len() - sorted.len(), sorted }
}

/// The values of one condition in one panel: one box.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoxSeries {
    /// The condition, written under the box (`"ST"`, `"AU (c_m = 0)"`); it also picks the box's colour
    /// ([`condition_colour`](super::condition_colour)).
    pub label: String,
    /// One value per run. Non-finite values (NaN, ±∞) are left out of the box and counted in a note under the
    /// figure.
    pub values: Vec<f64>,
}

/// A group of boxes sharing the value axis, usually one shape.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Written above the panel (`"square"`, `"all shapes"`).
    pub title: String,
    /// The boxes, left to right.
    pub boxes: Vec<BoxSeries>,
}

/// A figure of box plots: panels side by side sharing one value axis. Panels that would make the figure wider
/// than a page wrap onto further rows, spread evenly (seven shapes: four and three).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoxPlot {
    /// Written above the figure; empty for none.
    pub title: String,
    /// The value axis label, with its unit: `"completion time (s)"`.
    pub y_label: String,
    /// The value axis limits; `None` (or limits that are not finite and increasing) picks a range that holds all
    /// data, from zero when the data are all positive and not far from it.
    pub y_range: Option<(f64, f64)>,
    /// The panels, left to right and then top to bottom.
    pub panels: Vec<Panel>,
    /// Whether to draw every run as a dot over its box, spread sideways by a deterministic jitter.
    pub show_points: bool,
}

// Text styles, in user units (CSS px at scale 1).
const TITLE: TextStyle = TextStyle::new(16.0).bold().anchor(Anchor::Middle);
const PANEL_TITLE: TextStyle = TextStyle::new(13.0).bold().anchor(Anchor::Middle);
const AXIS_LABEL: TextStyle = TextStyle::new(13.0).anchor(Anchor::Middle);
const TICK_LABEL: TextStyle = TextStyle::new(11.0).anchor(Anchor::End);
const CONDITION: TextStyle = TextStyle::new(12.0).anchor(Anchor::Middle);
const COUNT: TextStyle = TextStyle::new(10.0).anchor(Anchor::Middle).fill(MUTED);
const PLACEHOLDER: TextStyle = TextStyle::new(11.0).anchor(Anchor::Middle).italic().fill(MUTED);
const NOTE: TextStyle = TextStyle::new(10.0).fill(MUTED);

/// Space around the whole figure.
const MARGIN: f64 = 16.0;
/// Condition labels wider than this are broken into two lines (at a space).
const SPLIT_WIDTH: f64 = 50.0;
/// Line height as a multiple of the font size.
const LEADING: f64 = 1.25;
/// Dot radius of one run.
const POINT_RADIUS: f64 = 2.2;
/// Circle radius of an outlier.
const OUTLIER_RADIUS: f64 = 2.7;
/// Half-diagonal of the mean's diamond.
const MEAN_RADIUS: f64 = 3.5;
/// Fill opacity of the boxes; their outline is the full condition colour.
const BOX_FILL_OPACITY: f64 = 0.22;
/// Stroke width of box outlines and whiskers.
const BOX_STROKE: f64 = 1.4;
/// Stroke width of the median line.
const MEDIAN_STROKE: f64 = 2.2;

/// Renders `spec` as a standalone SVG document.
///
/// Each box spans the quartiles (numpy's linear interpolation) with a line at the median; whiskers reach the most
/// extreme run within 1.5 IQR of the box and runs beyond them are drawn as open circles (matplotlib's
/// convention); a diamond marks the mean. The number of runs is printed under each condition, and a key under
/// the figure explains the marks. A series without finite values shows "no data" instead of a box. All text is
/// XML-escaped.
#[must_use]
pub fn box_plot_svg(spec: &BoxPlot) -> String {
    let mut panels: Vec<PreparedPanel<'_>> = spec.panels.iter().map(PreparedPanel::new).collect();
    if panels.is_empty() {
        // An empty frame reading "no data" rather than a figure of only a title.
        panels.push(PreparedPanel { title: "", boxes: Vec::new() });
    }
    let axis = value_axis(spec.y_range, &panels);
    let layout = Layout::new(&spec.title, spec.show_points, &panels, &axis);

    let mut w = SvgWriter::new(layout.width, layout.height);
    for (i, line) in layout.title_lines.iter().enumerate() {
        w.text(layout.width / 2.0, MARGIN + TITLE.size + i as f64 * TITLE.size * LEADING, line, &TITLE);
    }
    for row in &layout.rows {
        draw_value_axis(&mut w, &layout, row, &axis, &spec.y_label);
        for frame in &row.frames {
            if let Some(panel) = panels.get(frame.panel) {
                draw_panel(&mut w, &layout, row, frame, &axis, panel, spec.show_points);
            }
        }
    }
    key::draw(&mut w, layout.plot_left, layout.footer_y, &layout.key_lines);
    for (i, line) in layout.notes.iter().enumerate() {
        w.text(layout.plot_left, layout.notes_y + i as f64 * NOTE.size * LEADING, line, &NOTE);
    }
    w.finish()
}

/// A series with its statistics computed.
struct PreparedBox<'a> {
    label: &'a str,
    label_lines: Vec<String>,
    colour: Rgb,
    data: Cleaned,
    stats: Option<BoxStats>,
}

impl<'a> PreparedBox<'a> {
    fn new(series: &'a BoxSeries) -> Self {
        let data = clean(&series.values);
        Self {
            label: &series.label,
            label_lines: condition_lines(&series.label),
            colour: condition_colour(&series.label),
            // The study's Tukey statistics (`stats::box_stats`, checked against Matplotlib's
            // `boxplot_stats`).
            stats: box_stats(&data.sorted),
            data,
        }
    }

    /// The run count printed under the label.
    fn count_text(&self) -> String {
        format!("n = {}", self.data.sorted.len())
    }
}

/// A panel with its series prepared.
struct PreparedPanel<'a> {
    title: &'a str,
    boxes: Vec<PreparedBox<'a>>,
}

impl<'a> PreparedPanel<'a> {
    fn new(panel: &'a Panel) -> Self {
        Self { title: &panel.title, boxes: panel.boxes.iter().map(PreparedBox::new).collect() }
    }
}

/// The condition label as one line, or two when it is long and has a space to break at. Breaks outside
/// parentheses come first, so that a qualifier such as `(c_m = 0)` stays whole; among those, the one leaving the
/// narrower widest line wins.
fn condition_lines(label: &str) -> Vec<String> {
    let label = label.trim();
    if CONDITION.width(label) <= SPLIT_WIDTH {
        return vec![label.to_owned()];
    }
    let mut depth = 0_i32;
    let mut breaks = Vec::new();
    for (i, c) in label.char_indices() {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => depth -= 1,
            ' ' => breaks.push((depth > 0, i)),
            _ => {}
        }
    }
    let widest = |i: usize| CONDITION.width(label[..i].trim_end()).max(CONDITION.width(label[i..].trim_start()));
    breaks
        .into_iter()
        .filter(|&(_, i)| !label[..i].trim().is_empty() && !label[i..].trim().is_empty())
        .min_by(|&(nested_a, a), &(nested_b, b)| nested_a.cmp(&nested_b).then(widest(a).total_cmp(&widest(b))))
        .map_or_else(
            || vec![label.to_owned()],
            |(_, i)| vec![label[..i].trim_end().to_owned(), label[i..].trim_start().to_owned()],
        )
}

/// The caller's value range when usable, else one fitted to all finite data.
fn value_axis(range: Option<(f64, f64)>, panels: &[PreparedPanel<'_>]) -> Axis {
    if let Some((lo, hi)) = range.filter(|&(lo, hi)| lo.is_finite() && hi.is_finite() && lo < hi) {
        return Axis::fixed(lo, hi);
    }
    let all = panels.iter().flat_map(|p| &p.boxes).flat_map(|b| &b.data.sorted);
    let (min, max) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    Axis::auto(min, max)
}

/// Ticks, their labels and the axis label, left of a row's first panel.
fn draw_value_axis(w: &mut SvgWriter, layout: &Layout, row: &Row, axis: &Axis, label: &str) {
    let x = layout.plot_left;
    for &tick in &axis.ticks {
        let y = row.y(axis, tick);
        w.line((x - TICK_LENGTH, y), (x, y), FRAME, 1.0);
        w.text(x - TICK_LENGTH - LABEL_GAP, y + CENTRE_BASELINE * TICK_LABEL.size, &axis.label(tick), &TICK_LABEL);
    }
    let middle = f64::midpoint(row.plot_top, row.plot_bottom);
    // The rotated text's ascenders point left, so its baseline sits one ascent right of the margin.
    w.text_upwards(MARGIN + ASCENT * AXIS_LABEL.size, middle, label, &AXIS_LABEL);
}

/// One panel: grid, boxes, frame, condition labels and counts, title.
fn draw_panel(
    w: &mut SvgWriter,
    layout: &Layout,
    row: &Row,
    frame: &Frame,
    axis: &Axis,
    panel: &PreparedPanel<'_>,
    show_points: bool,
) {
    let (top, bottom) = (row.plot_top, row.plot_bottom);
    let centre = |i: usize| frame.first_box + i as f64 * layout.slot;
    for &tick in &axis.ticks {
        let y = row.y(axis, tick);
        w.line((frame.x, y), (frame.x + frame.width, y), GRID, 1.0);
    }
    if !panel.title.is_empty() {
        w.text(frame.x + frame.width / 2.0, row.panel_title_y(), panel.title, &PANEL_TITLE);
    }

    // Data outside a caller-given range are clipped to the frame.
    let id = frame.panel;
    w.raw(format_args!(
        "<clipPath id=\"plot-area-{id}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>\n\
         <g clip-path=\"url(#plot-area-{id})\">\n",
        Num(frame.x),
        Num(top),
        Num(frame.width),
        Num(bottom - top)
    ));
    let placeholder_y = f64::midpoint(top, bottom) + CENTRE_BASELINE * PLACEHOLDER.size;
    let (y, half_box) = (|value: f64| row.y(axis, value), layout.box_width() / 2.0);
    for (i, series) in panel.boxes.iter().enumerate() {
        match &series.stats {
            Some(stats) => draw_box(w, y, (centre(i), half_box), series, stats, show_points),
            None => w.text(centre(i), placeholder_y, "no data", &PLACEHOLDER),
        }
    }
    if panel.boxes.is_empty() {
        w.text(frame.x + frame.width / 2.0, placeholder_y, "no data", &PLACEHOLDER);
    }
    w.raw(format_args!("</g>\n"));
    w.rect(frame.x, top, frame.width, bottom - top, &format!("fill=\"none\" stroke=\"{FRAME}\" stroke-width=\"1\""));

    let count_y = row.label_y() + (layout.label_lines - 1) as f64 * CONDITION.size * LEADING + COUNT.size * LEADING;
    for (i, series) in panel.boxes.iter().enumerate() {
        let x = centre(i);
        w.line((x, bottom), (x, bottom + TICK_LENGTH), FRAME, 1.0);
        for (line, text) in series.label_lines.iter().enumerate() {
            w.text(x, row.label_y() + line as f64 * CONDITION.size * LEADING, text, &CONDITION);
        }
        w.text(x, count_y, &series.count_text(), &COUNT);
    }
}

/// One box with its whiskers, outliers, runs, median and mean, centred on `cx` and `2 * half` wide; `y` maps
/// values to the page.
fn draw_box(
    w: &mut SvgWriter,
    y: impl Fn(f64) -> f64,
    (cx, half): (f64, f64),
    series: &PreparedBox<'_>,
    stats: &BoxStats,
    show_points: bool,
) {
    let colour = series.colour.to_string();

    for (end, edge) in [(stats.whisker_high, stats.q3), (stats.whisker_low, stats.q1)] {
        w.line((cx, y(edge)), (cx, y(end)), &colour, BOX_STROKE);
        w.line((cx - half / 2.0, y(end)), (cx + half / 2.0, y(end)), &colour, BOX_STROKE);
    }
    w.rect(
        cx - half,
        y(stats.q3),
        2.0 * half,
        y(stats.q1) - y(stats.q3),
        &format!(
            "fill=\"{colour}\" fill-opacity=\"{BOX_FILL_OPACITY}\" stroke=\"{colour}\" stroke-width=\"{BOX_STROKE}\""
        ),
    );

    let outlier_style = format!("fill=\"#ffffff\" stroke=\"{colour}\" stroke-width=\"1.2\"");
    let point_style = format!("fill=\"{colour}\" stroke=\"#ffffff\" stroke-width=\"0.5\"");
    for (i, &value) in series.data.sorted.iter().enumerate() {
        let outlier = value < stats.whisker_low || value > stats.whisker_high;
        if show_points {
            let x = cx + jitter(i) * 1.6 * half;
            let (radius, style) = if outlier { (OUTLIER_RADIUS, &outlier_style) } else { (POINT_RADIUS, &point_style) };
            w.circle(x, y(value), radius, style);
        } else if outlier {
            w.circle(cx, y(value), OUTLIER_RADIUS, &outlier_style);
        }
    }

    w.line((cx - half, y(stats.median)), (cx + half, y(stats.median)), INK, MEDIAN_STROKE);
    w.diamond(
        cx,
        y(mean(&series.data.sorted)),
        MEAN_RADIUS,
        &format!("fill=\"#ffffff\" stroke=\"{INK}\" stroke-width=\"1.2\""),
    );
}

/// Sideways offset of the `i`-th run, in `[-0.5, 0.5)`: the golden-ratio sequence spreads any number of runs
/// evenly, and the same data always land in the same places.
fn jitter(i: usize) -> f64 {
    const GOLDEN_FRACTION: f64 = 0.618_033_988_749_895;
    (i as f64 * GOLDEN_FRACTION + 0.5).fract() - 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_values_are_dropped_and_counted() {
        let c = clean(&[3.0, f64::NAN, 1.0, f64::INFINITY, 2.0, f64::NEG_INFINITY]);
        assert_eq!(c.sorted, [1.0, 2.0, 3.0]);
        assert_eq!(c.dropped, 3);
    }

    #[test]
    fn long_condition_labels_break_at_the_best_space() {
        assert_eq!(condition_lines("ST-best"), ["ST-best"]);
        assert_eq!(condition_lines("AU (c_m=0)"), ["AU", "(c_m=0)"]);
        assert_eq!(condition_lines("AU (c_m = 0)"), ["AU", "(c_m = 0)"]);
        assert_eq!(condition_lines("teleoperated camera"), ["teleoperated", "camera"]);
        assert_eq!(condition_lines("unbreakable_long_condition_name"), ["unbreakable_long_condition_name"]);
    }

    #[test]
    fn jitter_is_deterministic_and_bounded() {
        let offsets: Vec<f64> = (0..100).map(jitter).collect();
        assert!(offsets.iter().all(|o| (-0.5..0.5).contains(o)));
        assert_eq!(offsets, (0..100).map(jitter).collect::<Vec<_>>());
        assert_eq!(jitter(0), 0.0);
    }

    #[test]
    fn unusable_ranges_fall_back_to_the_data() {
        let panel =
            Panel { title: String::new(), boxes: vec![BoxSeries { label: "TE".into(), values: vec![2.0, 9.0] }] };
        let panels = [PreparedPanel::new(&panel)];
        assert_eq!(value_axis(Some((1.0, 1.0)), &panels).hi, 10.0);
        assert_eq!(value_axis(Some((0.0, f64::NAN)), &panels).hi, 10.0);
        assert_eq!(value_axis(Some((0.0, 5.0)), &panels).hi, 5.0);
    }

    #[test]
    fn empty_figures_still_render() {
        let svg = box_plot_svg(&BoxPlot::default());
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
    }
}
