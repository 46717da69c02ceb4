//! The drawings side by side: one row per shape, one column per condition.

use super::colour::condition_colour;
use super::svg::{Anchor, CENTRE_BASELINE, MUTED, SvgWriter, TextStyle, wrap};

/// One drawing, as a PNG file's bytes.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct GridImage {
    /// The PNG file.
    pub png: Vec<u8>,
    /// Its width in pixels, for the aspect ratio.
    pub width: u32,
    /// Its height in pixels, for the aspect ratio.
    pub height: u32,
    /// Written under the drawing: `"I1 = 0.012"`.
    pub caption: Option<String>,
}

/// A grid of drawings, shape × condition.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ImageGrid {
    /// Written above the grid; empty for none.
    pub title: String,
    /// One label per row, left of it (the shapes).
    pub row_labels: Vec<String>,
    /// One label per column, above it (the conditions), underlined in the condition's colour.
    pub col_labels: Vec<String>,
    /// The drawings, `cells[row][column]`; `None`, or a cell past the end of its row, reads "no run".
    pub cells: Vec<Vec<Option<GridImage>>>,
}

const TITLE: TextStyle = TextStyle::new(16.0).bold().anchor(Anchor::Middle);
const COLUMN: TextStyle = TextStyle::new(13.0).bold().anchor(Anchor::Middle);
const ROW: TextStyle = TextStyle::new(13.0).bold().anchor(Anchor::End);
const CAPTION: TextStyle = TextStyle::new(11.0).anchor(Anchor::Middle);
const PLACEHOLDER: TextStyle = TextStyle::new(12.0).anchor(Anchor::Middle).italic().fill(MUTED);

const MARGIN: f64 = 16.0;
/// Side of the square each drawing is fitted into.
const IMAGE_BOX: f64 = 150.0;
/// Space between columns.
const COLUMN_GAP: f64 = 14.0;
/// Space between rows, below the captions.
const ROW_GAP: f64 = 12.0;
/// Space between the row labels and the first column.
const ROW_LABEL_GAP: f64 = 12.0;
/// Height of the colour bar under each column label.
const COLOUR_BAR: f64 = 3.0;
const LEADING: f64 = 1.25;
/// Narrowest width the title is wrapped to.
const MIN_TITLE_WIDTH: f64 = 320.0;
/// Frame drawn around each drawing.
const IMAGE_FRAME: &str = "fill=\"none\" stroke=\"#9a9a9a\" stroke-width=\"0.75\"";
/// Outline of an empty cell.
const EMPTY_FRAME: &str = "fill=\"#fafafa\" stroke=\"#c8c8c8\" stroke-width=\"0.75\" stroke-dasharray=\"4 3\"";

/// The eight bytes every PNG file starts with.
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// Renders `spec` as a standalone SVG document.
///
/// Each drawing is embedded as a base64 `data:image/png` URI, scaled to fit a square cell with its aspect ratio
/// kept, framed thinly, and captioned underneath. Missing cells read "no run"; an image that is not a PNG or has
/// no size reads "invalid image". All text is XML-escaped.
#[must_use]
pub fn image_grid_svg(spec: &ImageGrid) -> String {
    let layout = Layout::new(spec);
    let mut w = SvgWriter::new(layout.width, layout.height);
    for (i, line) in layout.title_lines.iter().enumerate() {
        w.text(layout.width / 2.0, MARGIN + TITLE.size + i as f64 * TITLE.size * LEADING, line, &TITLE);
    }
    for column in 0..layout.columns {
        draw_column_header(&mut w, &layout, column, spec.col_labels.get(column).map_or("", String::as_str));
    }
    for row in 0..layout.rows {
        let label = spec.row_labels.get(row).map_or("", String::as_str);
        let middle = layout.row_top(row) + IMAGE_BOX / 2.0;
        w.text(layout.grid_left - ROW_LABEL_GAP, middle + CENTRE_BASELINE * ROW.size, label, &ROW);
        for column in 0..layout.columns {
            let cell = spec.cells.get(row).and_then(|cells| cells.get(column)).and_then(Option::as_ref);
            draw_cell(&mut w, layout.column_left(column), layout.row_top(row), cell);
        }
    }
    w.finish()
}

/// Where everything goes, in user units.
struct Layout {
    width: f64,
    height: f64,
    /// The title, broken into lines.
    title_lines: Vec<String>,
    rows: usize,
    columns: usize,
    /// Left edge of the first column.
    grid_left: f64,
    /// Baseline of the last line of column labels, just above the colour bars.
    header_y: f64,
    /// Column labels, broken into lines.
    headers: Vec<Vec<String>>,
    /// Top of the first row.
    grid_top: f64,
    /// Height of a row: drawing, captions and gap.
    row_height: f64,
}

impl Layout {
    fn new(spec: &ImageGrid) -> Self {
        let rows = spec.row_labels.len().max(spec.cells.len());
        let columns = spec.col_labels.len().max(spec.cells.iter().map(Vec::len).max().unwrap_or(0));
        let headers: Vec<Vec<String>> = (0..columns)
            .map(|c| spec.col_labels.get(c).map_or_else(Vec::new, |label| wrap(label, IMAGE_BOX, &COLUMN)))
            .collect();
        let header_lines = headers.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let caption_lines = spec
            .cells
            .iter()
            .flatten()
            .flatten()
            .filter_map(|image| image.caption.as_deref())
            .map(|caption| wrap(caption, IMAGE_BOX, &CAPTION).len())
            .max()
            .unwrap_or(0);

        let row_label_width = spec.row_labels.iter().map(|l| ROW.width(l)).fold(0.0, f64::max);
        let grid_left = MARGIN + row_label_width + ROW_LABEL_GAP;
        let grid_width = (columns as f64 * (IMAGE_BOX + COLUMN_GAP) - COLUMN_GAP).max(0.0);
        let title_lines = wrap(&spec.title, (grid_left - MARGIN + grid_width).max(MIN_TITLE_WIDTH), &TITLE);
        let mut y = MARGIN;
        if !title_lines.is_empty() {
            y += title_lines.len() as f64 * TITLE.size * LEADING + 10.0;
        }
        let header_y = y + COLUMN.size + (header_lines - 1) as f64 * COLUMN.size * LEADING;
        let grid_top = header_y + 6.0 + COLOUR_BAR + 10.0;
        let row_height = IMAGE_BOX + 4.0 + caption_lines as f64 * CAPTION.size * LEADING + ROW_GAP;

        let widest_title = title_lines.iter().map(|line| TITLE.width(line)).fold(0.0, f64::max);
        let width = (grid_left + grid_width + MARGIN).max(widest_title + 2.0 * MARGIN);
        let height = grid_top + rows as f64 * row_height - ROW_GAP + MARGIN;
        Self { width, height, title_lines, rows, columns, grid_left, header_y, headers, grid_top, row_height }
    }

    fn column_left(&self, column: usize) -> f64 {
        self.grid_left + column as f64 * (IMAGE_BOX + COLUMN_GAP)
    }

    fn row_top(&self, row: usize) -> f64 {
        self.grid_top + row as f64 * self.row_height
    }
}

/// A column label with a bar in its condition's colour underneath.
fn draw_column_header(w: &mut SvgWriter, layout: &Layout, column: usize, label: &str) {
    let x = layout.column_left(column);
    let lines = layout.headers.get(column).map_or(&[][..], Vec::as_slice);
    // Bottom-aligned, so that every label sits on its bar.
    for (i, line) in lines.iter().rev().enumerate() {
        w.text(x + IMAGE_BOX / 2.0, layout.header_y - i as f64 * COLUMN.size * LEADING, line, &COLUMN);
    }
    if !label.is_empty() {
        let bar_y = layout.grid_top - 10.0 - COLOUR_BAR;
        w.rect(x, bar_y, IMAGE_BOX, COLOUR_BAR, &format!("fill=\"{}\"", condition_colour(label)));
    }
}

/// One cell with its top-left corner at `(x, y)`: the fitted, framed drawing and its caption, or a placeholder.
fn draw_cell(w: &mut SvgWriter, x: f64, y: f64, image: Option<&GridImage>) {
    let Some(image) = image else {
        return draw_placeholder(w, x, y, "no run");
    };
    if image.width == 0 || image.height == 0 || !image.png.starts_with(&PNG_SIGNATURE) {
        return draw_placeholder(w, x, y, "invalid image");
    }
    let (width, height) = (f64::from(image.width), f64::from(image.height));
    let scale = (IMAGE_BOX / width).min(IMAGE_BOX / height);
    let (fitted_width, fitted_height) = (width * scale, height * scale);
    let (left, top) = (x + (IMAGE_BOX - fitted_width) / 2.0, y + (IMAGE_BOX - fitted_height) / 2.0);
    w.png_image(left, top, fitted_width, fitted_height, &image.png);
    w.rect(left, top, fitted_width, fitted_height, IMAGE_FRAME);

    if let Some(caption) = &image.caption {
        let first_baseline = y + IMAGE_BOX + 4.0 + CAPTION.size;
        for (i, line) in wrap(caption, IMAGE_BOX, &CAPTION).iter().enumerate() {
            w.text(x + IMAGE_BOX / 2.0, first_baseline + i as f64 * CAPTION.size * LEADING, line, &CAPTION);
        }
    }
}

/// An empty dashed cell with `text` in its middle.
fn draw_placeholder(w: &mut SvgWriter, x: f64, y: f64, text: &str) {
    w.rect(x, y, IMAGE_BOX, IMAGE_BOX, EMPTY_FRAME);
    w.text(x + IMAGE_BOX / 2.0, y + IMAGE_BOX / 2.0 + CENTRE_BASELINE * PLACEHOLDER.size, text, &PLACEHOLDER);
}
