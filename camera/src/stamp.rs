//! The frame number stamped into a frame (`[camera] stamp_frame_number`), for the glass-to-glass
//! latency bench: the browser reads it back from the decoded picture, so the frame it shows is
//! known without trusting any timestamp on the way.
//!
//! A row of square cells along the top-left corner: a white cell and a black cell (the levels a
//! reader thresholds between, whatever the encoder did to the contrast), then [`BITS`] bits of the
//! number, most significant first, white for 1. The cell is a 64th of the width (at least 4
//! pixels): 20 px at 720p, large enough to survive H.264 at the project's bit rates. The page's
//! reader (`console/web/console.js`, `readFrameNumber`) samples each cell's centre as
//! [`read`] does.

/// Bits of the frame number (at 30 frames a second, 9.7 hours before it wraps).
pub const BITS: u32 = 20;

/// The side of one cell for a frame `width` pixels wide.
pub fn cell_px(width: usize) -> usize {
    (width / 64).max(4)
}

/// Writes `number` (its low [`BITS`] bits) into the RGB8 frame `rgb` of `width` x `height`.
pub fn write(rgb: &mut [u8], width: usize, height: usize, number: u64) {
    let c = cell_px(width);
    let cells = 2 + BITS as usize;
    if cells * c > width || c > height {
        return;
    }
    for i in 0..cells {
        let white = match i {
            0 => true,
            1 => false,
            _ => (number >> (BITS as usize - 1 - (i - 2))) & 1 == 1,
        };
        let v = if white { 255 } else { 0 };
        for y in 0..c {
            let row = (y * width + i * c) * 3;
            rgb[row..row + 3 * c].fill(v);
        }
    }
}

/// Reads the number back from a frame (as the page does): `None` when the reference cells are
/// not clearly white and black.
pub fn read(rgb: &[u8], width: usize, height: usize) -> Option<u64> {
    let c = cell_px(width);
    let cells = 2 + BITS as usize;
    if cells * c > width || c > height || rgb.len() < 3 * width * height {
        return None;
    }
    let luma = |i: usize| {
        let p = ((c / 2) * width + i * c + c / 2) * 3;
        (rgb[p] as u32 + rgb[p + 1] as u32 + rgb[p + 2] as u32) / 3
    };
    let (white, black) = (luma(0), luma(1));
    if white < black + 96 {
        return None;
    }
    let mid = (white + black) / 2;
    Some((2..cells).fold(0u64, |n, i| (n << 1) | (luma(i) > mid) as u64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamped_number_reads_back_at_every_size() {
        for (w, h) in [(1280, 720), (640, 360), (320, 180)] {
            let mut rgb = vec![128u8; 3 * w * h];
            assert_eq!(read(&rgb, w, h), None, "an unstamped grey frame has no number");
            for n in [0u64, 1, 0x5_5555, (1 << BITS) - 1, 123_456] {
                write(&mut rgb, w, h, n);
                assert_eq!(read(&rgb, w, h), Some(n), "{w} x {h}: {n}");
            }
            write(&mut rgb, w, h, (1 << BITS) + 3);
            assert_eq!(read(&rgb, w, h), Some(3), "the number wraps at {BITS} bits");
        }
    }
}
