//! Renders the study's figures to SVG and PNG and checks them the way a reader would: the SVG parses and names
//! every condition and shape, the PNG has the expected size, a white background, every condition's colour, the
//! embedded drawings, and text that actually got drawn.
//!
//! The files are left in `<target dir>/figure-test/` for a look.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use resvg::usvg;
use study::figures::{
    BoxPlot, BoxSeries, FigureError, GridImage, ImageGrid, Panel, Rgb, box_plot_svg, condition_colour, image_grid_svg,
    svg_to_png,
};

const CONDITIONS: [&str; 4] = ["ST", "ST-best", "TE", "AU"];
const SHAPES: [&str; 4] = ["line", "square", "triangle", "circle"];
/// Pixels per user unit of the test rasters.
const SCALE: f32 = 2.0;

/// Where the rendered figures are written: `figure-test/` in the target directory.
fn output_dir() -> PathBuf {
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let dir = tmp.parent().unwrap_or(tmp).join("figure-test");
    std::fs::create_dir_all(&dir).expect("create the output directory");
    dir
}

fn save(name: &str, bytes: &[u8]) {
    std::fs::write(output_dir().join(name), bytes).expect("write a figure");
}

/// A uniform pseudo-random number in [0, 1) from a 64-bit LCG, so the test data are the same on every run.
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// Completion times (s) of 12 runs per shape and condition: AU fastest, ST slowest, a few slow outliers.
fn completion_times(shape: usize, condition: usize) -> Vec<f64> {
    let base = [22.0, 41.0, 36.0, 48.0][shape];
    let factor = [1.35, 1.2, 1.1, 0.85][condition];
    let mut state = (shape * 31 + condition * 7 + 1) as u64;
    (0..12)
        .map(|run| {
            let spread = (uniform(&mut state) - 0.5) * 0.3 * base;
            let outlier = if run == 5 && (shape + condition).is_multiple_of(3) { 0.8 * base } else { 0.0 };
            base * factor + spread + outlier
        })
        .collect()
}

fn completion_time_plot(y_label: &str) -> BoxPlot {
    BoxPlot {
        title: "Completion time by shape and camera condition".into(),
        y_label: y_label.into(),
        y_range: None,
        panels: SHAPES
            .iter()
            .enumerate()
            .map(|(s, shape)| Panel {
                title: (*shape).into(),
                boxes: CONDITIONS
                    .iter()
                    .enumerate()
                    .map(|(c, label)| BoxSeries { label: (*label).into(), values: completion_times(s, c) })
                    .collect(),
            })
            .collect(),
        show_points: true,
    }
}

/// A decoded RGBA raster.
struct Raster {
    width: u32,
    height: u32,
    rgba: Vec<u8>,
}

impl Raster {
    fn decode(png_bytes: &[u8]) -> Self {
        let mut decoder = png::Decoder::new(Cursor::new(png_bytes));
        decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::ALPHA);
        let mut reader = decoder.read_info().expect("PNG header");
        let mut rgba = vec![0; reader.output_buffer_size().expect("PNG size fits in memory")];
        let frame = reader.next_frame(&mut rgba).expect("PNG data");
        assert_eq!((frame.color_type, frame.bit_depth), (png::ColorType::Rgba, png::BitDepth::Eight));
        rgba.truncate(frame.buffer_size());
        Self { width: frame.width, height: frame.height, rgba }
    }

    fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = 4 * (y as usize * self.width as usize + x as usize);
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }

    fn pixels(&self) -> impl Iterator<Item = [u8; 4]> + '_ {
        self.rgba.chunks_exact(4).map(|p| [p[0], p[1], p[2], p[3]])
    }

    fn count(&self, wanted: impl Fn([u8; 4]) -> bool) -> usize {
        self.pixels().filter(|&p| wanted(p)).count()
    }
}

fn is_white(p: [u8; 4]) -> bool {
    p == [255, 255, 255, 255]
}

/// Whether `p` is `colour`, give or take antialiasing and rounding.
fn is_colour(p: [u8; 4], colour: Rgb) -> bool {
    let close = |a: u8, b: u8| a.abs_diff(b) <= 6;
    close(p[0], colour.r) && close(p[1], colour.g) && close(p[2], colour.b)
}

/// The raster size `svg` should have at `scale`.
fn expected_size(svg: &str, scale: f32) -> (u32, u32) {
    let size = parse(svg).size();
    ((size.width() * scale).ceil() as u32, (size.height() * scale).ceil() as u32)
}

/// Parses `svg` as resvg does, without fonts.
fn parse(svg: &str) -> usvg::Tree {
    usvg::Tree::from_str(svg, &usvg::Options::default(), &usvg::Resolvers::default()).expect("the SVG parses")
}

fn render(svg: &str, scale: f32) -> Raster {
    let png = svg_to_png(svg, scale).expect("the SVG renders");
    Raster::decode(&png)
}

#[test]
fn box_plot_has_every_label_and_condition_colour() {
    let spec = completion_time_plot("completion time (s)");
    let svg = box_plot_svg(&spec);
    assert_eq!(svg, box_plot_svg(&spec), "rendering is deterministic");
    save("completion_time.svg", svg.as_bytes());
    parse(&svg);
    for text in CONDITIONS.iter().chain(&SHAPES).chain(&[spec.title.as_str(), "completion time (s)", "n = 12"]) {
        assert!(svg.contains(&format!(">{text}</text>")), "the SVG has no text {text:?}");
    }

    let png = svg_to_png(&svg, SCALE).expect("the SVG renders");
    save("completion_time.png", &png);
    let raster = Raster::decode(&png);
    assert_eq!((raster.width, raster.height), expected_size(&svg, SCALE));
    // Four panels of four conditions fit a page-wide figure: about 1600 px at scale 2.
    assert!((1500..=1900).contains(&raster.width), "{} px wide", raster.width);
    assert!(is_white(raster.pixel(0, 0)) && is_white(raster.pixel(raster.width - 1, raster.height - 1)));
    assert!(raster.pixels().all(|p| p[3] == 255), "the background is opaque");
    let inked = raster.count(|p| !is_white(p));
    assert!(inked > raster.rgba.len() / 4 / 20, "only {inked} non-white pixels");
    for condition in CONDITIONS {
        let colour = condition_colour(condition);
        let count = raster.count(|p| is_colour(p, colour));
        assert!(count > 200, "{condition}'s colour {colour} covers only {count} pixels");
    }
}

#[test]
fn axis_label_is_drawn_as_text() {
    let with_label = render(&box_plot_svg(&completion_time_plot("completion time (s)")), 1.0);
    let without = render(&box_plot_svg(&completion_time_plot("")), 1.0);
    assert_eq!((with_label.width, with_label.height), (without.width, without.height), "the layout stays put");
    // The label is the only difference, and it lies in the leftmost 32 px.
    let (mut inside, mut outside) = (0, 0);
    for y in 0..with_label.height {
        for x in 0..with_label.width {
            if with_label.pixel(x, y) != without.pixel(x, y) {
                if x < 32 { inside += 1 } else { outside += 1 }
            }
        }
    }
    assert!(inside > 300, "the axis label changed only {inside} pixels");
    assert_eq!(outside, 0, "pixels outside the label's strip changed");
}

#[test]
fn ablation_plot_with_missing_and_non_finite_data() {
    let all_shapes = Panel {
        title: "all shapes".into(),
        boxes: vec![
            BoxSeries { label: "ST".into(), values: vec![] },
            BoxSeries { label: "TE".into(), values: vec![0.031, f64::NAN, 0.024, 0.027, f64::INFINITY, 0.035] },
            BoxSeries { label: "AU".into(), values: vec![0.012, 0.018, 0.015, 0.011, 0.02, 0.052] },
            BoxSeries { label: "AU (c_m = 0)".into(), values: vec![0.019, 0.025, 0.022, 0.028, 0.017] },
            BoxSeries { label: "<&> \"odd\"".into(), values: vec![0.01, 0.02] },
        ],
    };
    let spec = BoxPlot {
        title: "Shape error I1 & ablation".into(),
        y_label: "shape error I1 (unitless)".into(),
        panels: vec![all_shapes],
        ..BoxPlot::default()
    };
    let svg = box_plot_svg(&spec);
    save("ablation.svg", svg.as_bytes());
    parse(&svg);
    // The note keeps each entry together with no-break spaces.
    let plain = svg.replace('\u{a0}', " ");
    for text in
        ["no data", "Shape error I1 &amp; ablation", "&lt;&amp;&gt;", "&quot;odd&quot;", "all shapes \u{b7} TE: 2"]
    {
        assert!(plain.contains(text), "the SVG has no {text:?}");
    }
    assert!(svg.contains(">AU</text>") && svg.contains(">(c_m = 0)</text>"), "the long label is broken in two");
    assert!(svg.contains(">n = 0</text>") && svg.contains(">n = 4</text>"));

    let png = svg_to_png(&svg, SCALE).expect("the SVG renders");
    save("ablation.png", &png);
    let raster = Raster::decode(&png);
    assert_eq!((raster.width, raster.height), expected_size(&svg, SCALE));
    assert!(raster.count(|p| is_colour(p, condition_colour("AU (c_m = 0)"))) > 100);
}

#[test]
fn seven_shapes_wrap_into_two_rows() {
    let shapes = ["line", "square", "triangle", "circle", "spiral", "star", "signature"];
    let conditions = ["ST", "ST-best", "TE", "AU", "AU (c_m = 0)"];
    let spec = BoxPlot {
        title: "Shape error by shape, with the ablation".into(),
        y_label: "Hu distance I1 (unitless)".into(),
        panels: shapes
            .iter()
            .enumerate()
            .map(|(s, shape)| Panel {
                title: (*shape).into(),
                boxes: conditions
                    .iter()
                    .enumerate()
                    .map(|(c, label)| BoxSeries {
                        label: (*label).into(),
                        values: completion_times(s % 4, c % 4).iter().map(|t| t / 1000.0).collect(),
                    })
                    .collect(),
            })
            .collect(),
        ..BoxPlot::default()
    };
    let svg = box_plot_svg(&spec);
    save("seven_shapes.svg", svg.as_bytes());
    let size = parse(&svg).size();
    assert!(size.width() <= 1200.0, "{} units wide", size.width());
    // One value axis per row, four panels on the first row and three on the second.
    assert_eq!(svg.matches(">Hu distance I1 (unitless)</text>").count(), 2);
    let frame_tops: Vec<&str> = svg
        .lines()
        .filter(|l| l.contains("fill=\"none\" stroke=\"#4d4d4d\""))
        .filter_map(|l| l.split('"').nth(3))
        .collect();
    assert_eq!(frame_tops.len(), 7);
    assert!(frame_tops[..4].iter().all(|y| *y == frame_tops[0]) && frame_tops[4..].iter().all(|y| *y != frame_tops[0]));
    // Scale 1 keeps the debug-build test quick; the figure is for a look.
    save("seven_shapes.png", &svg_to_png(&svg, 1.0).expect("the SVG renders"));
}

/// Distance from `p` to the segment from `a` to `b`.
fn segment_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (abx, aby, apx, apy) = (b.0 - a.0, b.1 - a.1, p.0 - a.0, p.1 - a.1);
    let t = ((apx * abx + apy * aby) / (abx * abx + aby * aby)).clamp(0.0, 1.0);
    (apx - t * abx).hypot(apy - t * aby)
}

/// Distance from `p` (in units of the drawing's half-size, centred) to the outline of `shape` from [`SHAPES`].
fn shape_distance(shape: usize, p: (f64, f64)) -> f64 {
    let polyline: &[(f64, f64)] = match shape {
        0 => &[(-0.8, 0.0), (0.8, 0.0)],
        1 => &[(-0.7, -0.7), (0.7, -0.7), (0.7, 0.7), (-0.7, 0.7), (-0.7, -0.7)],
        2 => &[(0.0, -0.75), (0.8, 0.65), (-0.8, 0.65), (0.0, -0.75)],
        _ => return (p.0.hypot(p.1) - 0.75).abs(),
    };
    polyline.windows(2).map(|w| segment_distance(p, w[0], w[1])).fold(f64::INFINITY, f64::min)
}

/// A `width` × `height` RGB drawing of `shape`: white paper, a dark pen stroke, and a pure red block at the
/// centre that the rendered grid can be searched for.
fn drawing_png(shape: usize, width: u32, height: u32) -> Vec<u8> {
    let half = f64::from(width.min(height)) / 2.0;
    let (cx, cy) = (f64::from(width) / 2.0, f64::from(height) / 2.0);
    let mut rgb = Vec::with_capacity((width * height * 3) as usize);
    for y in 0..height {
        for x in 0..width {
            let (dx, dy) = (f64::from(x) + 0.5 - cx, f64::from(y) + 0.5 - cy);
            let pixel = if dx.abs() < 5.0 && dy.abs() < 5.0 {
                [255, 0, 0]
            } else if shape_distance(shape, (dx / half, dy / half)) * half < 1.5 {
                [30, 30, 60]
            } else {
                [255, 255, 255]
            };
            rgb.extend_from_slice(&pixel);
        }
    }
    let mut png_bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut png_bytes, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().expect("PNG header");
    writer.write_image_data(&rgb).expect("PNG data");
    writer.finish().expect("PNG end");
    png_bytes
}

#[test]
fn image_grid_embeds_every_drawing() {
    let sizes = [(120, 90), (90, 120), (100, 100)];
    let cells: Vec<Vec<Option<GridImage>>> = (0..SHAPES.len())
        .map(|row| {
            (0..CONDITIONS.len())
                .map(|col| {
                    // One run is missing, as happens when a trial is aborted.
                    ((row, col) != (2, 1)).then(|| {
                        let (width, height) = sizes[(row + col) % sizes.len()];
                        let caption = format!("I1 = {:.3}", 0.004 * (row + 1) as f64 + 0.001 * col as f64);
                        GridImage { png: drawing_png(row, width, height), width, height, caption: Some(caption) }
                    })
                })
                .collect()
        })
        .collect();
    let images = cells.iter().flatten().flatten().count();
    let spec = ImageGrid {
        title: "Drawings by shape and camera condition".into(),
        row_labels: SHAPES.iter().map(|s| (*s).into()).collect(),
        col_labels: CONDITIONS.iter().map(|c| (*c).into()).collect(),
        cells,
    };
    let svg = image_grid_svg(&spec);
    save("drawings.svg", svg.as_bytes());
    parse(&svg);
    assert_eq!(svg.matches("<image ").count(), images);
    assert_eq!(svg.matches("href=\"data:image/png;base64,").count(), images);
    for text in CONDITIONS.iter().chain(&SHAPES).chain(&["no run", "I1 = 0.004", spec.title.as_str()]) {
        assert!(svg.contains(&format!(">{text}</text>")), "the SVG has no text {text:?}");
    }

    // Scale 1: resampling the drawings is the slow part of rendering in a debug build.
    let png = svg_to_png(&svg, 1.0).expect("the SVG renders");
    save("drawings.png", &png);
    let raster = Raster::decode(&png);
    assert_eq!((raster.width, raster.height), expected_size(&svg, 1.0));
    // Each red block is 10 px of a drawing at most 120 px wide, fitted to 150 units: at least 12.5 px a side.
    let red = raster.count(|p| p[0] > 240 && p[1] < 15 && p[2] < 15);
    assert!(red >= images * 12 * 12, "only {red} red pixels from {images} drawings");
    for condition in CONDITIONS {
        assert!(raster.count(|p| is_colour(p, condition_colour(condition))) > 100, "no colour bar for {condition}");
    }
}

#[test]
fn bad_input_gives_errors_that_say_what_is_wrong() {
    let error = svg_to_png("<svg", 1.0).expect_err("not SVG");
    assert!(matches!(error, FigureError::InvalidSvg(_)), "{error:?}");
    assert!(error.to_string().starts_with("the figure is not valid SVG"), "{error}");

    let svg = box_plot_svg(&BoxPlot::default());
    for scale in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let error = svg_to_png(&svg, scale).expect_err("bad scale");
        assert!(matches!(error, FigureError::InvalidScale(_)), "{error:?}");
    }
    let error = svg_to_png(&svg, 1000.0).expect_err("too large");
    assert!(matches!(error, FigureError::BadRasterSize { .. }), "{error:?}");
    assert!(error.to_string().contains("between 1 and 16384 px"), "{error}");
}

#[test]
fn images_referring_to_files_are_not_read() {
    let path = output_dir().join("linked.png");
    std::fs::write(&path, drawing_png(3, 40, 40)).expect("write the linked image");
    let embedded = drawing_png(3, 40, 40);
    let svg = |href: &str| {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"40\" height=\"40\">\
             <image width=\"40\" height=\"40\" href=\"{href}\"/></svg>"
        )
    };
    let red = |raster: &Raster| raster.count(|p| p[0] > 240 && p[1] < 15 && p[2] < 15);
    let linked = svg(&path.display().to_string());
    assert_eq!(red(&render(&linked, 1.0)), 0, "the linked file was drawn");
    // Control: resvg's default resolver does read the file, so the check above can fail.
    let mut pixmap = resvg::tiny_skia::Pixmap::new(40, 40).expect("a pixmap");
    resvg::render(&parse(&linked), resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    assert!(pixmap.pixels().iter().any(|p| p.red() > 240 && p.green() < 15), "the control did not read the file");
    let data_uri = format!("data:image/png;base64,{}", base64_encode(&embedded));
    assert!(red(&render(&svg(&data_uri), 1.0)) > 50, "the embedded image was not drawn");
}

/// Standard base64 with padding, written out here so that the test does not share the library's encoder.
fn base64_encode(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let n = chunk.iter().enumerate().fold(0u32, |n, (i, &b)| n | u32::from(b) << (16 - 8 * i));
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(char::from(ALPHABET[(n >> (18 - 6 * i) & 63) as usize]));
            } else {
                out.push('=');
            }
        }
    }
    out
}
