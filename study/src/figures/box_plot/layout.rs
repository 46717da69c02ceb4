//! Where everything of a box plot goes, in user units.

use super::key::{self, Item};
use super::{
    AXIS_LABEL, CONDITION, COUNT, LEADING, MARGIN, NOTE, PANEL_TITLE, PreparedBox, PreparedPanel, TICK_LABEL, TITLE,
};
use std::ops::Range;

use crate::figures::svg::{ASCENT, DESCENT, wrap};
use crate::figures::ticks::Axis;

/// Height of each plotting area.
const PLOT_HEIGHT: f64 = 260.0;
/// Widest the figure may grow before panels wrap onto another row; with the fonts used here, a figure this wide
/// still reads at the width of a printed page.
const MAX_WIDTH: f64 = 1200.0;
/// Narrowest spacing of neighbouring boxes.
const MIN_SLOT: f64 = 36.0;
/// Free space kept between neighbouring condition labels (and counts).
const LABEL_SPACING: f64 = 10.0;
/// Widest box.
const MAX_BOX_WIDTH: f64 = 30.0;
/// Width of a box as a fraction of the spacing of boxes.
const BOX_FRACTION: f64 = 0.6;
/// Least space between a panel's frame and the centre-to-centre slots of its outer boxes.
const PANEL_PAD: f64 = 6.0;
/// Space between panels side by side.
const PANEL_GAP: f64 = 12.0;
/// Space between rows of panels.
const ROW_GAP: f64 = 22.0;
/// Length of the tick marks, outside the frame.
pub(super) const TICK_LENGTH: f64 = 4.0;
/// Gap between tick labels and tick marks, and between the axis label and the tick labels.
pub(super) const LABEL_GAP: f64 = 6.0;
/// Space between the bottom of a panel title and the frame.
const PANEL_TITLE_GAP: f64 = 7.0;
/// Space between the frame and the top of the condition labels.
const CONDITION_GAP: f64 = 7.0;
/// Narrowest width the figure's title and key are wrapped to, for figures of a single narrow panel.
const MIN_TEXT_WIDTH: f64 = 320.0;

/// Horizontal extent of one panel's frame.
pub(super) struct Frame {
    /// Index of the panel in the figure.
    pub panel: usize,
    pub x: f64,
    pub width: f64,
    /// Centre of the panel's first box.
    pub first_box: f64,
}

/// A row of panels sharing one value axis drawing.
pub(super) struct Row {
    pub plot_top: f64,
    pub plot_bottom: f64,
    pub frames: Vec<Frame>,
}

impl Row {
    /// Baseline of the panel titles.
    pub fn panel_title_y(&self) -> f64 {
        self.plot_top - PANEL_TITLE_GAP - DESCENT * PANEL_TITLE.size
    }

    /// Baseline of the first line of condition labels.
    pub fn label_y(&self) -> f64 {
        self.plot_bottom + CONDITION_GAP + ASCENT * CONDITION.size
    }

    /// The y coordinate of `value` on `axis`.
    pub fn y(&self, axis: &Axis, value: f64) -> f64 {
        self.plot_bottom - (value - axis.lo) / (axis.hi - axis.lo) * (self.plot_bottom - self.plot_top)
    }
}

/// The whole figure's layout.
pub(super) struct Layout {
    pub width: f64,
    pub height: f64,
    /// The figure title, broken into lines.
    pub title_lines: Vec<String>,
    /// Left edge of each row's first panel: where the value axis is.
    pub plot_left: f64,
    /// Distance between neighbouring box centres.
    pub slot: f64,
    /// Most lines of any condition label.
    pub label_lines: usize,
    pub rows: Vec<Row>,
    /// Top of the key under the figure.
    pub footer_y: f64,
    pub key_lines: Vec<Vec<Item>>,
    /// Baseline of the first line of the note on dropped values.
    pub notes_y: f64,
    /// The note on dropped values, broken into lines.
    pub notes: Vec<String>,
}

impl Layout {
    pub fn new(title: &str, show_points: bool, panels: &[PreparedPanel<'_>], axis: &Axis) -> Self {
        let tick_width = axis.ticks.iter().map(|&t| TICK_LABEL.width(&axis.label(t))).fold(0.0, f64::max);
        // The axis label's space is kept even when it is empty, so that the plot does not move.
        let plot_left = MARGIN + AXIS_LABEL.size + LABEL_GAP + tick_width + LABEL_GAP + TICK_LENGTH;
        let slot = slot_width(panels);
        let widths: Vec<f64> = panels.iter().map(|p| panel_width(p, slot)).collect();
        let row_ranges = row_ranges(&widths, MAX_WIDTH - plot_left - MARGIN);
        let widest_row = row_ranges.iter().map(|r| chunk_width(&widths[r.clone()])).fold(0.0, f64::max);

        // Title, key and notes wrap to the plot's width (or a readable minimum), not the other way round.
        let text_width = widest_row.max(MIN_TEXT_WIDTH);
        let title_lines = wrap(title, text_width + plot_left - MARGIN, &TITLE);
        let key_lines = key::lines(show_points, text_width);
        let widest_title = title_lines.iter().map(|l| TITLE.width(l)).fold(0.0, f64::max);
        let width = (plot_left + widest_row.max(key::width(&key_lines)) + MARGIN).max(widest_title + 2.0 * MARGIN);
        let notes = dropped_notes(panels, width - plot_left - MARGIN);

        let label_lines = panels.iter().flat_map(|p| &p.boxes).map(|b| b.label_lines.len()).max().unwrap_or(1);
        let titled = panels.iter().any(|p| !p.title.is_empty());
        // Above the frame: the panel titles, or at least room for the top tick label, centred on the frame's edge.
        let above = if titled { PANEL_TITLE.size + PANEL_TITLE_GAP } else { TICK_LABEL.size };
        let below = CONDITION_GAP + label_lines as f64 * CONDITION.size * LEADING + COUNT.size * LEADING;
        let row_pitch = above + PLOT_HEIGHT + below + ROW_GAP;
        let title_height =
            if title_lines.is_empty() { 0.0 } else { title_lines.len() as f64 * TITLE.size * LEADING + 8.0 };
        let rows: Vec<Row> = row_ranges
            .into_iter()
            .enumerate()
            .map(|(i, range)| {
                let plot_top = MARGIN + title_height + i as f64 * row_pitch + above;
                let frames = place_frames(range, &widths, panels, plot_left, slot);
                Row { plot_top, plot_bottom: plot_top + PLOT_HEIGHT, frames }
            })
            .collect();

        let footer_y = MARGIN + title_height + rows.len() as f64 * row_pitch - ROW_GAP + 8.0;
        let notes_y = footer_y + key_lines.len() as f64 * key::LINE_HEIGHT + NOTE.size;
        let height = notes_y - NOTE.size + notes.len() as f64 * NOTE.size * LEADING + MARGIN;
        Self { width, height, title_lines, plot_left, slot, label_lines, rows, footer_y, key_lines, notes_y, notes }
    }

    /// Width of a drawn box.
    pub fn box_width(&self) -> f64 {
        (self.slot * BOX_FRACTION).min(MAX_BOX_WIDTH)
    }
}

/// Width taken under a box by its label or its count, whichever is wider.
fn footprint(series: &PreparedBox<'_>) -> f64 {
    let label = series.label_lines.iter().map(|line| CONDITION.width(line)).fold(0.0, f64::max);
    label.max(COUNT.width(&series.count_text()))
}

/// Least distance between the centres of neighbouring boxes `a` and `b` for their texts to keep
/// [`LABEL_SPACING`] apart, line by line: label lines side by side, and the counts on their own line.
fn pair_spacing(a: &PreparedBox<'_>, b: &PreparedBox<'_>) -> f64 {
    let line = |series: &PreparedBox<'_>, i: usize| series.label_lines.get(i).map_or(0.0, |l| CONDITION.width(l));
    let lines = a.label_lines.len().max(b.label_lines.len());
    let labels = (0..lines).map(|i| line(a, i) + line(b, i)).fold(0.0, f64::max);
    let counts = COUNT.width(&a.count_text()) + COUNT.width(&b.count_text());
    labels.max(counts) / 2.0 + LABEL_SPACING
}

/// Distance between neighbouring box centres: the same everywhere in the figure, enough for the boxes and for
/// every two neighbouring labels.
fn slot_width(panels: &[PreparedPanel<'_>]) -> f64 {
    panels
        .iter()
        .flat_map(|panel| panel.boxes.windows(2))
        .map(|pair| pair_spacing(&pair[0], &pair[1]))
        .fold(MIN_SLOT, f64::max)
}

/// Offset from the frame's left edge to the centre of the first box: the boxes are centred in the frame, with
/// room for the outer labels to stay within it.
fn first_box_offset(panel: &PreparedPanel<'_>, width: f64, slot: f64) -> f64 {
    let spread = panel.boxes.len().saturating_sub(1) as f64 * slot;
    (width - spread) / 2.0
}

/// Width of a panel's frame: its boxes' slots with the outer labels inside, or its title if wider. The frame is
/// symmetric about the boxes, so that [`first_box_offset`] centres them.
fn panel_width(panel: &PreparedPanel<'_>, slot: f64) -> f64 {
    let spread = panel.boxes.len().saturating_sub(1) as f64 * slot;
    // Each outer box needs half a slot, or half its label, beyond its centre.
    let outer = |series: Option<&PreparedBox<'_>>| series.map_or(slot, footprint).max(slot) / 2.0 + PANEL_PAD;
    let boxes = spread + 2.0 * outer(panel.boxes.first()).max(outer(panel.boxes.last()));
    boxes.max(PANEL_TITLE.width(panel.title) + 2.0 * PANEL_PAD)
}

/// Which panels go on each row: as few rows as fit `max_row_width`, with the panels spread evenly over them and
/// the fuller rows first (7 panels in two rows: 4 and 3; in three: 3, 2 and 2). A panel too wide for any row gets
/// one of its own.
fn row_ranges(widths: &[f64], max_row_width: f64) -> Vec<Range<usize>> {
    let n = widths.len();
    let split = |rows: usize| {
        let mut start = 0;
        (0..rows)
            .map(|row| {
                let size = n / rows + usize::from(row < n % rows);
                start += size;
                start - size..start
            })
            .collect::<Vec<_>>()
    };
    (1..=n)
        .map(split)
        .find(|ranges| ranges.iter().all(|r| chunk_width(&widths[r.clone()]) <= max_row_width))
        .unwrap_or_else(|| split(n))
}

/// The frames of the panels in `range`, side by side from `left`.
fn place_frames(range: Range<usize>, widths: &[f64], panels: &[PreparedPanel<'_>], left: f64, slot: f64) -> Vec<Frame> {
    let mut x = left;
    range
        .filter_map(|panel| Some((panel, *widths.get(panel)?, panels.get(panel)?)))
        .map(|(panel, width, prepared)| {
            let frame = Frame { panel, x, width, first_box: x + first_box_offset(prepared, width, slot) };
            x += width + PANEL_GAP;
            frame
        })
        .collect()
}

fn chunk_width(widths: &[f64]) -> f64 {
    widths.iter().sum::<f64>() + widths.len().saturating_sub(1) as f64 * PANEL_GAP
}

/// A note naming the series whose non-finite values were dropped, with how many, broken into lines of at most
/// `max_width` (each series' entry stays on one line).
fn dropped_notes(panels: &[PreparedPanel<'_>], max_width: f64) -> Vec<String> {
    let entries: Vec<String> = panels
        .iter()
        .flat_map(|panel| panel.boxes.iter().map(move |b| (panel.title, b)))
        .filter(|(_, b)| b.data.dropped > 0)
        .map(|(title, b)| {
            let entry = if title.is_empty() {
                format!("{}: {}", b.label, b.data.dropped)
            } else {
                format!("{title} \u{b7} {}: {}", b.label, b.data.dropped)
            };
            entry.replace(' ', "\u{a0}")
        })
        .collect();
    if entries.is_empty() {
        return Vec::new();
    }
    let text = format!("Left out as not finite (NaN or \u{b1}\u{221e}): {}.", entries.join(", "));
    wrap(&text, max_width, &NOTE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_wrap_into_even_rows() {
        let sizes = |widths: &[f64], max| row_ranges(widths, max).into_iter().map(|r| r.len()).collect::<Vec<_>>();
        assert_eq!(sizes(&[200.0; 7], 900.0), [4, 3]);
        assert_eq!(sizes(&[200.0; 4], 900.0), [4]);
        assert_eq!(sizes(&[200.0; 7], 700.0), [3, 2, 2]);
        assert_eq!(sizes(&[200.0; 7], 500.0), [2, 2, 2, 1]);
        assert_eq!(sizes(&[2000.0, 10.0], 900.0), [1, 1]);
        assert_eq!(sizes(&[], 900.0), Vec::<usize>::new());
        assert_eq!(row_ranges(&[200.0; 7], 900.0), [0..4, 4..7]);
    }
}
