//! A small SVG writer: the elements the figures use, XML escaping, and text width estimates for layout.

use std::fmt::{self, Write as _};

use base64::prelude::{BASE64_STANDARD, Engine as _};

use super::FONT_FAMILY;

/// Colour of ordinary text.
pub(super) const INK: &str = "#1a1a1a";
/// Colour of secondary text: counts, notes, placeholders.
pub(super) const MUTED: &str = "#666666";
/// Colour of frames and tick marks.
pub(super) const FRAME: &str = "#4d4d4d";
/// Colour of grid lines.
pub(super) const GRID: &str = "#e3e3e3";
/// Baseline offset, in ems, that centres digits and lower-case text vertically on a point.
pub(super) const CENTRE_BASELINE: f64 = 0.36;
/// Height of capitals and ascenders above the baseline, in ems (DejaVu Sans).
pub(super) const ASCENT: f64 = 0.76;
/// Depth of descenders below the baseline, in ems (DejaVu Sans).
pub(super) const DESCENT: f64 = 0.24;

/// An SVG document being written. Coordinates are in user units (CSS pixels at scale 1).
pub(super) struct SvgWriter {
    buf: String,
}

impl SvgWriter {
    /// Starts a `width` × `height` document with a white background and the figures' font. The size is rounded
    /// up to whole units, so that a raster at a whole scale has no partly covered edge pixels.
    pub fn new(width: f64, height: f64) -> Self {
        let mut writer = Self { buf: String::with_capacity(16 * 1024) };
        let (w, h) = (Num(width.ceil()), Num(height.ceil()));
        writer.raw(format_args!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
             font-family=\"{FONT_FAMILY}\">\n<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n"
        ));
        writer
    }

    /// Closes the document and returns its text.
    pub fn finish(mut self) -> String {
        self.buf.push_str("</svg>\n");
        self.buf
    }

    /// Appends markup as it is; callers escape any text in it.
    pub fn raw(&mut self, markup: fmt::Arguments<'_>) {
        // Formatting into a `String` cannot fail.
        let _ = self.buf.write_fmt(markup);
    }

    /// A line segment.
    pub fn line(&mut self, (x1, y1): (f64, f64), (x2, y2): (f64, f64), stroke: &str, width: f64) {
        self.raw(format_args!(
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{stroke}\" stroke-width=\"{}\"/>\n",
            Num(x1),
            Num(y1),
            Num(x2),
            Num(y2),
            Num(width)
        ));
    }

    /// A rectangle; `style` holds its presentation attributes (fill, stroke, ...).
    pub fn rect(&mut self, x: f64, y: f64, width: f64, height: f64, style: &str) {
        self.raw(format_args!(
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" {style}/>\n",
            Num(x),
            Num(y),
            Num(width),
            Num(height)
        ));
    }

    /// A circle; `style` holds its presentation attributes.
    pub fn circle(&mut self, cx: f64, cy: f64, r: f64, style: &str) {
        self.raw(format_args!("<circle cx=\"{}\" cy=\"{}\" r=\"{}\" {style}/>\n", Num(cx), Num(cy), Num(r)));
    }

    /// A diamond (a square on its corner) of half-diagonal `r`; `style` holds its presentation attributes.
    pub fn diamond(&mut self, cx: f64, cy: f64, r: f64, style: &str) {
        self.raw(format_args!(
            "<path d=\"M{} {}L{} {}L{} {}L{} {}Z\" {style}/>\n",
            Num(cx),
            Num(cy - r),
            Num(cx + r),
            Num(cy),
            Num(cx),
            Num(cy + r),
            Num(cx - r),
            Num(cy)
        ));
    }

    /// A PNG image fitted into the given rectangle, embedded as a base64 `data:` URI so that the document stands
    /// alone. Callers size the rectangle to the image's aspect ratio; should it differ from the PNG's own, the
    /// image is centred in the rectangle rather than distorted.
    pub fn png_image(&mut self, x: f64, y: f64, width: f64, height: f64, png: &[u8]) {
        self.raw(format_args!(
            "<image x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" preserveAspectRatio=\"xMidYMid meet\" \
             href=\"data:image/png;base64,",
            Num(x),
            Num(y),
            Num(width),
            Num(height)
        ));
        BASE64_STANDARD.encode_string(png, &mut self.buf);
        self.buf.push_str("\"/>\n");
    }

    /// Text with its baseline at `y`; `content` is escaped here.
    pub fn text(&mut self, x: f64, y: f64, content: &str, style: &TextStyle) {
        self.raw(format_args!("<text x=\"{}\" y=\"{}\" {style}>{}</text>\n", Num(x), Num(y), Escaped(content)));
    }

    /// Text rotated a quarter turn anticlockwise (reading upwards), centred on `(x, y)` along its length, with
    /// `y` measured along the rotated baseline: used for the value axis label.
    pub fn text_upwards(&mut self, x: f64, y: f64, content: &str, style: &TextStyle) {
        self.raw(format_args!(
            "<text transform=\"translate({} {}) rotate(-90)\" {style}>{}</text>\n",
            Num(x),
            Num(y),
            Escaped(content)
        ));
    }
}

/// Horizontal alignment of text on its anchor point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Anchor {
    Start,
    Middle,
    End,
}

/// How a run of text looks.
#[derive(Debug, Clone, Copy)]
pub(super) struct TextStyle {
    pub size: f64,
    pub anchor: Anchor,
    pub bold: bool,
    pub italic: bool,
    pub fill: &'static str,
}

impl TextStyle {
    /// Regular ink-coloured text of `size` user units, anchored at its start.
    pub const fn new(size: f64) -> Self {
        Self { size, anchor: Anchor::Start, bold: false, italic: false, fill: INK }
    }

    pub const fn anchor(self, anchor: Anchor) -> Self {
        Self { anchor, ..self }
    }

    pub const fn bold(self) -> Self {
        Self { bold: true, ..self }
    }

    pub const fn italic(self) -> Self {
        Self { italic: true, ..self }
    }

    pub const fn fill(self, fill: &'static str) -> Self {
        Self { fill, ..self }
    }

    /// Estimated advance width of `text` in this style.
    pub fn width(&self, text: &str) -> f64 {
        text_width(text, self.size, self.bold)
    }
}

/// Writes the style as SVG presentation attributes.
impl fmt::Display for TextStyle {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "font-size=\"{}\" fill=\"{}\"", Num(self.size), self.fill)?;
        match self.anchor {
            Anchor::Start => {}
            Anchor::Middle => f.write_str(" text-anchor=\"middle\"")?,
            Anchor::End => f.write_str(" text-anchor=\"end\"")?,
        }
        if self.bold {
            f.write_str(" font-weight=\"bold\"")?;
        }
        if self.italic {
            f.write_str(" font-style=\"italic\"")?;
        }
        Ok(())
    }
}

/// Advance widths of DejaVu Sans for ASCII 32..=126, in thousandths of an em (read from `DejaVuSans.ttf`).
const DEJAVU_SANS_ADVANCE: [u16; 95] = [
    318, 401, 460, 838, 636, 950, 780, 275, 390, 390, 500, 838, 318, 361, 318, 337, 636, 636, 636, 636, 636, 636, 636,
    636, 636, 636, 337, 337, 838, 838, 838, 531, 1000, 684, 686, 698, 770, 632, 575, 775, 752, 295, 295, 656, 557, 863,
    748, 787, 603, 787, 695, 635, 611, 732, 684, 989, 685, 611, 685, 390, 337, 390, 838, 500, 500, 613, 635, 550, 635,
    615, 352, 635, 634, 278, 278, 579, 278, 974, 634, 612, 635, 635, 411, 521, 392, 634, 592, 818, 592, 592, 525, 636,
    337, 636, 838,
];
/// Width assumed for characters outside ASCII, in thousandths of an em.
const OTHER_ADVANCE: f64 = 700.0;
/// DejaVu Sans Bold is about this much wider than the regular face.
const BOLD_FACTOR: f64 = 1.1;

/// Estimated advance width of `text` at `size`, from DejaVu Sans metrics: the first font of [`FONT_FAMILY`] and
/// the widest of it, so the estimate errs on the safe side when a fallback font renders the text.
pub(super) fn text_width(text: &str, size: f64, bold: bool) -> f64 {
    let thousandths: f64 = text
        .chars()
        .map(|c| {
            let index = (c as usize).wrapping_sub(32);
            DEJAVU_SANS_ADVANCE.get(index).map_or(OTHER_ADVANCE, |&w| f64::from(w))
        })
        .sum();
    let factor = if bold { BOLD_FACTOR } else { 1.0 };
    thousandths / 1000.0 * size * factor
}

/// Breaks `text` at spaces (U+0020; a no-break space holds words together) into lines no wider than `max_width`
/// in `style`; a single word wider than that gets a line of its own.
pub(super) fn wrap(text: &str, max_width: f64, style: &TextStyle) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split(' ').filter(|word| !word.is_empty()) {
        match lines.last_mut() {
            Some(line) if style.width(&format!("{line} {word}")) <= max_width => {
                line.push(' ');
                line.push_str(word);
            }
            _ => lines.push(word.to_owned()),
        }
    }
    lines
}

/// Formats a coordinate with at most two decimals and no trailing zeros: `12`, `12.5`, `12.25`.
pub(super) struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let rounded = (self.0 * 100.0).round() / 100.0;
        // `+ 0.0` turns -0 into 0; non-finite values (which no layout should produce) print as 0 to keep the
        // document valid.
        let value = if rounded.is_finite() { rounded + 0.0 } else { 0.0 };
        write!(f, "{value}")
    }
}

/// Displays text with the five XML special characters escaped, for element content and attribute values.
pub(super) struct Escaped<'a>(pub &'a str);

impl fmt::Display for Escaped<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut rest = self.0;
        while let Some(i) = rest.find(['&', '<', '>', '"', '\'']) {
            f.write_str(&rest[..i])?;
            f.write_str(match rest.as_bytes()[i] {
                b'&' => "&amp;",
                b'<' => "&lt;",
                b'>' => "&gt;",
                b'"' => "&quot;",
                _ => "&apos;",
            })?;
            rest = &rest[i + 1..];
        }
        f.write_str(rest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_xml_specials() {
        assert_eq!(Escaped("a<b & \"c\" 'd'>").to_string(), "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;");
        assert_eq!(Escaped("plain µ text").to_string(), "plain µ text");
    }

    #[test]
    fn numbers_are_short() {
        assert_eq!(Num(12.0).to_string(), "12");
        assert_eq!(Num(12.256).to_string(), "12.26");
        assert_eq!(Num(-0.001).to_string(), "0");
        assert_eq!(Num(f64::NAN).to_string(), "0");
    }

    #[test]
    fn widths_follow_dejavu_metrics() {
        // "ST" = (635 + 611) / 1000 em.
        assert!((text_width("ST", 10.0, false) - 12.46).abs() < 1e-9);
        assert!(text_width("ST", 10.0, true) > text_width("ST", 10.0, false));
        assert_eq!(text_width("é", 10.0, false), 7.0);
    }

    #[test]
    fn wraps_at_spaces() {
        let style = TextStyle::new(10.0);
        let width = style.width("one two");
        assert_eq!(wrap("one two three", width, &style), ["one two", "three"]);
        assert_eq!(wrap("ST-best", 10.0, &style), ["ST-best"]);
        assert_eq!(wrap("  ", 10.0, &style), Vec::<String>::new());
        assert_eq!(wrap("a\u{a0}b c", 1.0, &style), ["a\u{a0}b", "c"]);
    }
}
