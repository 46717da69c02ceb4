//! The ink: a grayscale raster over the paper, in paper coordinates.

use std::path::Path;

/// White paper (255) with black ink (0). Pixel (col, row) covers paper x in
/// `[col, col + 1) * pixel_m` and paper y in `[row, row + 1) * pixel_m`, row 0 at paper y = 0.
#[derive(Debug, Clone)]
pub struct Canvas {
    width: usize,
    height: usize,
    pixel_m: f64,
    pixels: Vec<u8>,
    inked: u64,
    /// Pixels inked since the last [`Canvas::take_fresh`], as `row * width + col`, in order;
    /// bounded (`FRESH_CAPACITY`), beyond which they are counted in `fresh_dropped` only.
    fresh: Vec<u32>,
    fresh_dropped: u64,
}

/// Most pixels [`Canvas::take_fresh`] hands over at once (a camera frame inks a few hundred).
pub const FRESH_CAPACITY: usize = 1 << 16;

impl Canvas {
    /// A blank canvas for a sheet of `size_m` (paper x, y) at `pixel_m` per pixel.
    pub fn new(size_m: [f64; 2], pixel_m: f64) -> Self {
        let width = (size_m[0] / pixel_m).round() as usize;
        let height = (size_m[1] / pixel_m).round() as usize;
        Self {
            width,
            height,
            pixel_m,
            pixels: vec![255; width * height],
            inked: 0,
            fresh: Vec::with_capacity(FRESH_CAPACITY),
            fresh_dropped: 0,
        }
    }

    /// (width, height) in pixels.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Metres per pixel.
    pub fn pixel_m(&self) -> f64 {
        self.pixel_m
    }

    /// Pixels inked so far.
    pub fn inked_pixels(&self) -> u64 {
        self.inked
    }

    /// Raw pixels, row-major, 0 = ink.
    pub fn pixels(&self) -> &[u8] {
        &self.pixels
    }

    /// Whether pixel (col, row) holds ink.
    pub fn is_inked(&self, col: usize, row: usize) -> bool {
        self.pixels[row * self.width + col] == 0
    }

    /// Inks a disc of `radius_m` centred at paper (x, y), m; parts off the sheet are dropped.
    /// Allocates nothing.
    pub fn stamp(&mut self, x: f64, y: f64, radius_m: f64) {
        let r = radius_m / self.pixel_m;
        let (cx, cy) = (x / self.pixel_m, y / self.pixel_m);
        let c0 = (cx - r).floor().max(0.0) as usize;
        let c1 = ((cx + r).ceil().max(0.0) as usize).min(self.width);
        let r0 = (cy - r).floor().max(0.0) as usize;
        let r1 = ((cy + r).ceil().max(0.0) as usize).min(self.height);
        for row in r0..r1 {
            for col in c0..c1 {
                let (dx, dy) = (col as f64 + 0.5 - cx, row as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    let p = &mut self.pixels[row * self.width + col];
                    if *p != 0 {
                        *p = 0;
                        self.inked += 1;
                        if self.fresh.len() < FRESH_CAPACITY {
                            self.fresh.push((row * self.width + col) as u32);
                        } else {
                            self.fresh_dropped += 1;
                        }
                    }
                }
            }
        }
    }

    /// Hands the pixels inked since the last call to `f` (in the order they were inked, with the
    /// running count of pixels inked before the first of them) and forgets them. Pixels beyond
    /// `FRESH_CAPACITY` are not handed over, only counted: the next call's running count skips
    /// them, which is how a reader knows. Allocates nothing.
    pub fn take_fresh(&mut self, f: impl FnOnce(u64, &[u32])) {
        let first = self.inked - self.fresh.len() as u64 - self.fresh_dropped;
        f(first, &self.fresh);
        self.fresh.clear();
        self.fresh_dropped = 0;
    }

    /// Writes an 8-bit grayscale PNG, whole or not at all ([`avatar_core::whole_file`]).
    pub fn write_png(&self, path: &Path) -> std::io::Result<()> {
        let mut bytes = Vec::new();
        let mut enc = png::Encoder::new(&mut bytes, self.width as u32, self.height as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(std::io::Error::other)?;
        w.write_image_data(&self.pixels).map_err(std::io::Error::other)?;
        w.finish().map_err(std::io::Error::other)?;
        avatar_core::whole_file::write(path, &bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_inks_a_disc_once_and_clips_at_the_edge() {
        let mut c = Canvas::new([0.01, 0.005], 0.00025);
        assert_eq!(c.size(), (40, 20));
        c.stamp(0.005, 0.0025, 0.0005);
        let n = c.inked_pixels();
        // A disc of radius 2 pixels covers about pi * 4 pixels.
        assert!((10..=16).contains(&n), "{n}");
        c.stamp(0.005, 0.0025, 0.0005);
        assert_eq!(c.inked_pixels(), n);
        assert!(c.is_inked(20, 10) && !c.is_inked(0, 0));
        c.stamp(-0.001, -0.001, 0.0005);
        assert_eq!(c.inked_pixels(), n);
        c.stamp(0.0, 0.0, 0.0005);
        assert!(c.is_inked(0, 0));
    }
}
