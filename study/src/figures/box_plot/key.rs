//! The key under a box plot: what the box, lines and marks stand for.

use super::{BOX_FILL_OPACITY, BOX_STROKE, MEAN_RADIUS, MEDIAN_STROKE, NOTE, OUTLIER_RADIUS, POINT_RADIUS};
use crate::figures::svg::{CENTRE_BASELINE, INK, SvgWriter};

/// Height of one line of the key.
pub(super) const LINE_HEIGHT: f64 = 18.0;
/// Width of a glyph.
const GLYPH: f64 = 14.0;
/// Space between a glyph and its text.
const GLYPH_GAP: f64 = 5.0;
/// Space between items.
const ITEM_GAP: f64 = 16.0;
/// The key's colour, neutral so that it belongs to no condition.
const GREY: &str = "#7f7f7f";

/// A mark the key explains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Glyph {
    Box,
    Median,
    Mean,
    Whisker,
    Outlier,
    Run,
}

/// One entry of the key: a mark and what it means.
pub(super) type Item = (Glyph, &'static str);

/// The key's items; the runs' dots only when they are drawn.
fn items(show_points: bool) -> impl Iterator<Item = Item> {
    [
        (Glyph::Box, "quartiles"),
        (Glyph::Median, "median"),
        (Glyph::Mean, "mean"),
        (Glyph::Whisker, "furthest run within 1.5 IQR"),
        (Glyph::Outlier, "outlier"),
    ]
    .into_iter()
    .chain(show_points.then_some((Glyph::Run, "run")))
}

/// Width of an item without the gap after it.
fn item_width((_, text): &Item) -> f64 {
    GLYPH + GLYPH_GAP + NOTE.width(text)
}

/// The key's items in lines no wider than `max_width` (an item wider than that gets a line of its own).
pub(super) fn lines(show_points: bool, max_width: f64) -> Vec<Vec<Item>> {
    let mut lines: Vec<Vec<Item>> = Vec::new();
    let mut line_width = 0.0;
    for item in items(show_points) {
        let width = item_width(&item);
        match lines.last_mut() {
            Some(line) if line_width + ITEM_GAP + width <= max_width => {
                line.push(item);
                line_width += ITEM_GAP + width;
            }
            _ => {
                lines.push(vec![item]);
                line_width = width;
            }
        }
    }
    lines
}

/// Width of the widest line of `lines`.
pub(super) fn width(lines: &[Vec<Item>]) -> f64 {
    lines.iter().map(|line| line_width(line)).fold(0.0, f64::max)
}

fn line_width(line: &[Item]) -> f64 {
    line.iter().map(item_width).sum::<f64>() + line.len().saturating_sub(1) as f64 * ITEM_GAP
}

/// Draws `lines` from `(x, top)` down.
pub(super) fn draw(w: &mut SvgWriter, x: f64, top: f64, lines: &[Vec<Item>]) {
    for (row, line) in lines.iter().enumerate() {
        let middle = top + (row as f64 + 0.5) * LINE_HEIGHT;
        let mut left = x;
        for item @ (glyph, text) in line {
            draw_glyph(w, *glyph, left + GLYPH / 2.0, middle);
            w.text(left + GLYPH + GLYPH_GAP, middle + CENTRE_BASELINE * NOTE.size, text, &NOTE);
            left += item_width(item) + ITEM_GAP;
        }
    }
}

/// Draws `glyph` centred on `(cx, cy)`, as the plot draws it but in grey.
fn draw_glyph(w: &mut SvgWriter, glyph: Glyph, cx: f64, cy: f64) {
    let half = GLYPH / 2.0;
    let open = format!("fill=\"#ffffff\" stroke=\"{GREY}\" stroke-width=\"1.2\"");
    match glyph {
        Glyph::Box => w.rect(
            cx - half,
            cy - 5.0,
            GLYPH,
            10.0,
            &format!(
                "fill=\"{GREY}\" fill-opacity=\"{BOX_FILL_OPACITY}\" stroke=\"{GREY}\" stroke-width=\"{BOX_STROKE}\""
            ),
        ),
        Glyph::Median => w.line((cx - half, cy), (cx + half, cy), INK, MEDIAN_STROKE),
        Glyph::Mean => {
            w.diamond(cx, cy, MEAN_RADIUS, &format!("fill=\"#ffffff\" stroke=\"{INK}\" stroke-width=\"1.2\""))
        }
        Glyph::Whisker => {
            w.line((cx, cy - 6.0), (cx, cy + 6.0), GREY, BOX_STROKE);
            w.line((cx - 3.5, cy - 6.0), (cx + 3.5, cy - 6.0), GREY, BOX_STROKE);
            w.line((cx - 3.5, cy + 6.0), (cx + 3.5, cy + 6.0), GREY, BOX_STROKE);
        }
        Glyph::Outlier => w.circle(cx, cy, OUTLIER_RADIUS, &open),
        Glyph::Run => w.circle(cx, cy, POINT_RADIUS, &format!("fill=\"{GREY}\"")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_wraps_to_the_width() {
        let one_line = lines(true, f64::INFINITY);
        assert_eq!(one_line.len(), 1);
        assert_eq!(one_line[0].len(), 6);
        let narrow = lines(true, 200.0);
        assert!(narrow.len() > 1 && narrow.iter().all(|line| line_width(line) <= 200.0));
        assert_eq!(narrow.concat(), one_line[0]);
        assert!(lines(false, f64::INFINITY)[0].iter().all(|(glyph, _)| *glyph != Glyph::Run));
    }
}
