//! The reference drawing of a shape: its ideal path inked as the simulator inks the sheet (a disc
//! of the pen's width at every point, on a canvas of `sim.canvas_pixel_m` pixels the paper's
//! size), so that the study's shape distance compares the robot's drawing with the reference
//! framed the same way (`tablet-io --reference-png FILE --source SHAPE`); and a simulated
//! operator's trial's own path (`--source operator:SHAPE:SEED`), the one its hand aims at.

use std::path::Path;

use avatar_core::config::Config;

use crate::operator::OperatorSource;
use crate::shapes::ShapeSource;

/// A grayscale image, row-major: 0 ink, 255 paper.
#[derive(Debug, Clone, PartialEq)]
pub struct Gray {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
}

/// `shape`'s ideal path on the paper of `cfg`, inked with the pen's width.
pub fn reference_image(shape: &ShapeSource, cfg: &Config) -> Gray {
    path_image(shape.path_length_m(), |s| shape.path_point_m(s), cfg)
}

/// The path a simulated operator's trial aims at (the shape, scaled and moved by the trial's
/// draw of `[operator]`), inked with the pen's width: what its drawing is measured against.
pub fn intended_image(op: &OperatorSource, cfg: &Config) -> Gray {
    path_image(op.path_length_m(), |s| op.reference_point_m(s), cfg)
}

/// A path of `length_m` (its point at arc length `s`, paper m) on the paper of `cfg`, inked with
/// the pen's width.
fn path_image(length_m: f64, point: impl Fn(f64) -> [f64; 2], cfg: &Config) -> Gray {
    let px = cfg.sim.canvas_pixel_m;
    let [w_m, h_m] = cfg.scene.paper.size_m;
    let (width, height) = ((w_m / px).round() as usize, (h_m / px).round() as usize);
    let mut pixels = vec![255u8; width * height];
    let r = cfg.scene.pen.width_m / 2.0 / px;
    // A point every quarter pixel along the path: the discs overlap into an unbroken line.
    let n = (length_m / px * 4.0).ceil().max(1.0) as usize;
    for i in 0..=n {
        let p = point(length_m * i as f64 / n as f64);
        let (cx, cy) = (p[0] / px, p[1] / px);
        let (c0, c1) = ((cx - r).floor().max(0.0) as usize, ((cx + r).ceil().max(0.0) as usize).min(width));
        let (r0, r1) = ((cy - r).floor().max(0.0) as usize, ((cy + r).ceil().max(0.0) as usize).min(height));
        for row in r0..r1 {
            for col in c0..c1 {
                let (dx, dy) = (col as f64 + 0.5 - cx, row as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    pixels[row * width + col] = 0;
                }
            }
        }
    }
    Gray { width, height, pixels }
}

/// Writes `img` as an 8-bit grayscale PNG.
///
/// # Errors
///
/// The file and what went wrong.
pub fn write_png(img: &Gray, path: &Path) -> Result<(), String> {
    let at = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let file = std::fs::File::create(path).map_err(|e| at(&e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), img.width as u32, img.height as u32);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| at(&e))?;
    w.write_image_data(&img.pixels).map_err(|e| at(&e))?;
    w.finish().map_err(|e| at(&e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::ReferenceShape;

    #[test]
    fn the_line_is_a_pen_wide_stroke_between_the_margins() {
        let cfg = Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/avatar.toml")).unwrap();
        let line = ShapeSource::from_config(ReferenceShape::Line, &cfg).unwrap();
        let img = reference_image(&line, &cfg);
        assert_eq!((img.width, img.height), (1680, 1188));
        let inked: Vec<(usize, usize)> =
            (0..img.pixels.len()).filter(|i| img.pixels[*i] == 0).map(|i| (i % img.width, i / img.width)).collect();
        let (cols, rows): (Vec<usize>, Vec<usize>) = inked.iter().copied().unzip();
        let px = cfg.sim.canvas_pixel_m;
        let margin_px = cfg.tablet.shape_margin_m / px;
        assert!((*cols.iter().min().unwrap() as f64 - margin_px).abs() <= 2.0);
        assert!((*cols.iter().max().unwrap() as f64 - (1680.0 - margin_px)).abs() <= 2.0);
        // 0.8 mm wide: 3 to 4 rows of 0.25 mm pixels.
        let (r0, r1) = (*rows.iter().min().unwrap(), *rows.iter().max().unwrap());
        assert!((2..=4).contains(&(r1 - r0)), "rows {r0}..{r1}");
    }
}
