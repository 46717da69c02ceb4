//! 8-bit grayscale PNGs: the simulator's canvas (`ink.png`), the drawing alone (`strokes.png`),
//! the study's reference drawings and thumbnails. 0 is ink, 255 paper.

use std::path::Path;

/// An image's pixels (row-major), width and height.
pub(crate) type Gray = (Vec<u8>, usize, usize);

/// Reads an 8-bit grayscale PNG.
///
/// # Errors
///
/// The file and what is wrong with it (missing, not a PNG, not 8-bit grayscale).
pub(crate) fn read(path: &Path) -> Result<Gray, String> {
    let at = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let file = std::fs::File::open(path).map_err(|e| at(&e))?;
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().map_err(|e| at(&e))?;
    let mut buf = vec![0; reader.output_buffer_size().ok_or_else(|| at(&"too large"))?];
    let info = reader.next_frame(&mut buf).map_err(|e| at(&e))?;
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Eight {
        return Err(at(&"not an 8-bit grayscale image"));
    }
    buf.truncate(info.width as usize * info.height as usize);
    Ok((buf, info.width as usize, info.height as usize))
}

/// `pixels` (`width` x `height`) as PNG bytes.
///
/// # Errors
///
/// The encoder's.
pub(crate) fn encode(pixels: &[u8], width: usize, height: usize) -> Result<Vec<u8>, String> {
    let mut bytes = vec![];
    let mut enc = png::Encoder::new(&mut bytes, width as u32, height as u32);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| e.to_string())?;
    w.write_image_data(pixels).map_err(|e| e.to_string())?;
    w.finish().map_err(|e| e.to_string())?;
    Ok(bytes)
}
