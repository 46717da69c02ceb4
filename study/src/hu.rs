//! Image moments, Hu's seven moment invariants and the Hu-based shape distances, with the
//! semantics of OpenCV's `cv::moments(img, binaryImage = true)`, `cv::HuMoments` and
//! `cv::matchShapes` (`CONTOURS_MATCH_I1`, `I2`, `I3`), without OpenCV at run time.
//!
//! # Conventions
//!
//! * Images are row-major, `width` columns by `height` rows. A pixel is *set* (weight 1) when its
//!   value is nonzero and unset (weight 0) otherwise, as `cv2.moments(img, binaryImage=True)`
//!   binarises its input.
//! * `x` is the column index and `y` the row index; pixel (0, 0) is the top-left one, and a pixel
//!   stands at its integer index (not at its centre `+ 0.5`), as in OpenCV. All moments are
//!   therefore in pixel units: `m_pq` in px^(p+q), `mu_pq` in px^(p+q); `nu_pq` and the Hu
//!   invariants are dimensionless.
//!
//! # Definitions
//!
//! For the set pixels `(x, y)` of the image:
//!
//! * spatial moments `m_pq = Σ x^p y^q`, for `p + q <= 3`;
//! * central moments `mu_pq = Σ (x - x̄)^p (y - ȳ)^q` with the centroid `x̄ = m10 / m00`,
//!   `ȳ = m01 / m00`, for `2 <= p + q <= 3` (`mu00 = m00`, `mu10 = mu01 = 0`);
//! * normalised central moments `nu_pq = mu_pq / m00^(1 + (p + q) / 2)`, invariant to translation
//!   and, up to rasterisation, to scale;
//! * Hu's invariants `h1..h7` (Hu 1962), polynomials in the `nu_pq` that are also invariant to
//!   rotation; `h7` changes sign under reflection.
//!
//! The distances between two shapes `A` and `B` (OpenCV's `matchShapes`) work on
//! `m_i = sign(h_i) · log10 |h_i|` and skip invariant `i` unless both `|h_i^A|` and `|h_i^B|`
//! exceed `1e-5`:
//!
//! * I1 = `Σ_i |1/m_i^A - 1/m_i^B|`,
//! * I2 = `Σ_i |m_i^A - m_i^B|`,
//! * I3 = `max_i |m_i^A - m_i^B| / |m_i^A|` (a maximum in OpenCV's code, not the sum
//!   that some descriptions of it give).
//!
//! # Numerical agreement with OpenCV
//!
//! The raw moments are accumulated exactly in integers, so they do not depend on the summation
//! order and equal OpenCV's (which are exact too while they stay below 2^53: true of every image
//! up to the project's 1680 x 1188 canvas, even one fully inked). The central and normalised
//! moments and the Hu invariants are then evaluated with the same floating-point expressions, in
//! the same order, as OpenCV's `completeMomentState` and `HuMoments` (OpenCV 5.1,
//! `modules/imgproc/src/moments.cpp`), so the results reproduce `cv2.moments(img, True)` and
//! `cv2.HuMoments` to the last bit, and `matchShapes`' decisions at its `1e-5` threshold come out
//! the same way. That is deliberate: OpenCV's expressions (`mu20 = m20 - m10 · x̄`, ...) cancel
//! for a small shape far from the origin, losing about `log10((x̄/σ)^3)` digits on the
//! third-order moments (on a 65-pixel triangle at (1600, 1117) of the canvas they differ from the
//! exact values by up to 4e-9 relative), and reproducing OpenCV beats being closer to the exact
//! value for a tool whose job is to stand in for it. Note also that `cv2.matchShapes` given
//! *images* computes non-binary moments, which OpenCV's PyPI builds hand to Intel IPP; those
//! round differently again (relative differences around 1e-11 to 1e-8 from the binary path).
//!
//! # Example
//!
//! ```
//! use study::hu::{hu_invariants, moments_binary, shape_distances};
//!
//! // A 5 x 3 px bar in an 8 x 6 image, and the same bar standing upright in a 6 x 8 image.
//! let (w, h) = (8, 6);
//! let mut lying = vec![0u8; w * h];
//! let mut standing = vec![0u8; h * w];
//! for y in 1..4 {
//!     for x in 2..7 {
//!         lying[y * w + x] = 255;
//!         standing[x * h + y] = 255;
//!     }
//! }
//! let m = moments_binary(&lying, w, h);
//! assert_eq!((m.m00, m.m10 / m.m00, m.m01 / m.m00), (15.0, 4.0, 2.0)); // area (px), centroid (px)
//! let a = hu_invariants(&m);
//! let b = hu_invariants(&moments_binary(&standing, h, w));
//! assert_eq!(shape_distances(&a, &b), [0.0; 3]); // a 90° rotation leaves the invariants unchanged
//! ```
//!
//! # References
//!
//! * M.-K. Hu, "Visual pattern recognition by moment invariants", IRE Transactions on Information
//!   Theory 8(2), 179–187, 1962.
//! * OpenCV documentation, imgproc module, "Structural Analysis and Shape Descriptors":
//!   `cv::moments`, `cv::HuMoments`, `cv::matchShapes` and `cv::ShapeMatchModes`.

/// Spatial, central and normalised central moments of a binary image, up to order 3, with the
/// field names and meaning of OpenCV's `cv::Moments`.
///
/// Units: `m_pq` and `mu_pq` are in px^(p+q) (pixel (x, y) at its integer index, x = column,
/// y = row); `nu_pq` is dimensionless. `m00` is the number of set pixels.
///
/// For an empty image (`m00 == 0`) every field is 0, as in OpenCV: the centroid is then taken as
/// (0, 0) and the normalisation factors as 0, so the `nu_pq` are 0 rather than undefined.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Moments {
    /// Spatial moment `Σ 1`: the number of set pixels.
    pub m00: f64,
    /// Spatial moment `Σ x`.
    pub m10: f64,
    /// Spatial moment `Σ y`.
    pub m01: f64,
    /// Spatial moment `Σ x²`.
    pub m20: f64,
    /// Spatial moment `Σ x y`.
    pub m11: f64,
    /// Spatial moment `Σ y²`.
    pub m02: f64,
    /// Spatial moment `Σ x³`.
    pub m30: f64,
    /// Spatial moment `Σ x² y`.
    pub m21: f64,
    /// Spatial moment `Σ x y²`.
    pub m12: f64,
    /// Spatial moment `Σ y³`.
    pub m03: f64,
    /// Central moment `Σ (x - x̄)²`.
    pub mu20: f64,
    /// Central moment `Σ (x - x̄)(y - ȳ)`.
    pub mu11: f64,
    /// Central moment `Σ (y - ȳ)²`.
    pub mu02: f64,
    /// Central moment `Σ (x - x̄)³`.
    pub mu30: f64,
    /// Central moment `Σ (x - x̄)²(y - ȳ)`.
    pub mu21: f64,
    /// Central moment `Σ (x - x̄)(y - ȳ)²`.
    pub mu12: f64,
    /// Central moment `Σ (y - ȳ)³`.
    pub mu03: f64,
    /// Normalised central moment `mu20 / m00²`.
    pub nu20: f64,
    /// Normalised central moment `mu11 / m00²`.
    pub nu11: f64,
    /// Normalised central moment `mu02 / m00²`.
    pub nu02: f64,
    /// Normalised central moment `mu30 / m00^2.5`.
    pub nu30: f64,
    /// Normalised central moment `mu21 / m00^2.5`.
    pub nu21: f64,
    /// Normalised central moment `mu12 / m00^2.5`.
    pub nu12: f64,
    /// Normalised central moment `mu03 / m00^2.5`.
    pub nu03: f64,
}

/// Largest width or height accepted by [`moments_binary`] and [`moments_binary_by`]: below it
/// the exact integer sums cannot overflow `u128` (`m30 <= width^4 · height < 2^120`).
pub const MAX_SIDE: usize = 1 << 24;

/// Exact raw moments `Σ x^p y^q`, `p + q <= 3`, in OpenCV's order m00, m10, m01, m20, m11, m02,
/// m30, m21, m12, m03.
#[derive(Debug, Clone, Copy, Default)]
struct RawMoments([u128; 10]);

impl RawMoments {
    /// Adds row `y` given the sums over its set pixels of `x^0, x^1, x^2, x^3`.
    fn add_row(&mut self, y: u128, s: [u128; 4]) {
        let m = &mut self.0;
        let yy = y * y;
        m[0] += s[0];
        m[1] += s[1];
        m[2] += y * s[0];
        m[3] += s[2];
        m[4] += y * s[1];
        m[5] += yy * s[0];
        m[6] += s[3];
        m[7] += y * s[2];
        m[8] += yy * s[1];
        m[9] += yy * y * s[0];
    }

    /// Accumulates an image row by row; `row_is_set(y, x)` tells whether pixel (x, y) is set.
    fn accumulate(width: usize, height: usize, row_is_set: impl Fn(usize, usize) -> bool) -> Self {
        assert!(
            width < MAX_SIDE && height < MAX_SIDE,
            "image of {width} x {height} px: each side must be below {MAX_SIDE} px"
        );
        let mut raw = RawMoments::default();
        for y in 0..height {
            let mut s = [0u128; 4];
            for x in 0..width {
                if row_is_set(y, x) {
                    let x = x as u128;
                    let xx = x * x;
                    s[0] += 1;
                    s[1] += x;
                    s[2] += xx;
                    s[3] += xx * x;
                }
            }
            if s[0] != 0 {
                raw.add_row(y as u128, s);
            }
        }
        raw
    }

    /// The central and normalised moments, evaluated exactly as OpenCV's `completeMomentState`
    /// (moments.cpp) does, so that the result matches `cv2.moments(img, True)` bit for bit.
    fn complete(&self) -> Moments {
        // u128 -> f64 rounds to nearest; exact below 2^53.
        let [m00, m10, m01, m20, m11, m02, m30, m21, m12, m03] = self.0.map(|v| v as f64);

        let (mut cx, mut cy, mut inv_m00) = (0.0, 0.0, 0.0);
        if m00.abs() > f64::EPSILON {
            inv_m00 = 1.0 / m00;
            cx = m10 * inv_m00;
            cy = m01 * inv_m00;
        }

        let mu20 = m20 - m10 * cx;
        let mu11 = m11 - m10 * cy;
        let mu02 = m02 - m01 * cy;

        let mu30 = m30 - cx * (3.0 * mu20 + cx * m10);
        let mu11_2 = mu11 + mu11;
        let mu21 = m21 - cx * (mu11_2 + cx * m01) - cy * mu20;
        let mu12 = m12 - cy * (mu11_2 + cy * m10) - cx * mu02;
        let mu03 = m03 - cy * (3.0 * mu02 + cy * m01);

        let inv_sqrt_m00 = inv_m00.abs().sqrt();
        let s2 = inv_m00 * inv_m00;
        let s3 = s2 * inv_sqrt_m00;

        Moments {
            m00,
            m10,
            m01,
            m20,
            m11,
            m02,
            m30,
            m21,
            m12,
            m03,
            mu20,
            mu11,
            mu02,
            mu30,
            mu21,
            mu12,
            mu03,
            nu20: mu20 * s2,
            nu11: mu11 * s2,
            nu02: mu02 * s2,
            nu30: mu30 * s3,
            nu21: mu21 * s3,
            nu12: mu12 * s3,
            nu03: mu03 * s3,
        }
    }
}

/// Moments of a binarised 8-bit image, as `cv2.moments(img, binaryImage=True)`.
///
/// `pixels` is row-major, `width` pixels per row and `height` rows, with no padding between rows;
/// any nonzero value counts as a set pixel (weight 1). See the [module documentation](self) for
/// the coordinate conventions and the agreement with OpenCV.
///
/// # Panics
///
/// If `pixels.len() != width * height`, or if `width` or `height` is not below [`MAX_SIDE`].
pub fn moments_binary(pixels: &[u8], width: usize, height: usize) -> Moments {
    assert_eq!(
        Some(pixels.len()),
        width.checked_mul(height),
        "pixel buffer of {} bytes for a {width} x {height} image",
        pixels.len()
    );
    RawMoments::accumulate(width, height, |y, x| pixels[y * width + x] != 0).complete()
}

/// Moments of a binary image given as a predicate: `is_set(x, y)` tells whether the pixel at
/// column `x` (`0..width`) and row `y` (`0..height`) is set. Identical to [`moments_binary`] on the
/// same image; useful for images that are not stored as one byte per pixel (bit masks, strided or
/// multi-channel buffers, thresholds applied on the fly).
///
/// # Panics
///
/// If `width` or `height` is not below [`MAX_SIDE`], or if `is_set` panics.
pub fn moments_binary_by(width: usize, height: usize, is_set: impl Fn(usize, usize) -> bool) -> Moments {
    RawMoments::accumulate(width, height, |y, x| is_set(x, y)).complete()
}

/// Hu's seven moment invariants `[h1, ..., h7]` from the normalised central moments, as
/// `cv2.HuMoments` (same expressions, same order of evaluation):
///
/// * h1 = ν20 + ν02
/// * h2 = (ν20 − ν02)² + 4ν11²
/// * h3 = (ν30 − 3ν12)² + (3ν21 − ν03)²
/// * h4 = (ν30 + ν12)² + (ν21 + ν03)²
/// * h5 = (ν30 − 3ν12)(ν30 + ν12)[(ν30 + ν12)² − 3(ν21 + ν03)²]
///   \+ (3ν21 − ν03)(ν21 + ν03)[3(ν30 + ν12)² − (ν21 + ν03)²]
/// * h6 = (ν20 − ν02)[(ν30 + ν12)² − (ν21 + ν03)²] + 4ν11(ν30 + ν12)(ν21 + ν03)
/// * h7 = (3ν21 − ν03)(ν30 + ν12)[(ν30 + ν12)² − 3(ν21 + ν03)²]
///   − (ν30 − 3ν12)(ν21 + ν03)[3(ν30 + ν12)² − (ν21 + ν03)²]
///
/// All are dimensionless and invariant to translation, scale and rotation (up to rasterisation);
/// h7 changes sign under reflection. An empty image gives all zeros, and so does a single pixel
/// (all its central moments are 0). Reference: Hu (1962), see the [module documentation](self).
pub fn hu_invariants(m: &Moments) -> [f64; 7] {
    let mut t0 = m.nu30 + m.nu12;
    let mut t1 = m.nu21 + m.nu03;

    let mut q0 = t0 * t0;
    let mut q1 = t1 * t1;

    let n4 = 4.0 * m.nu11;
    let s = m.nu20 + m.nu02;
    let d = m.nu20 - m.nu02;

    let mut hu = [0.0; 7];
    hu[0] = s;
    hu[1] = d * d + n4 * m.nu11;
    hu[3] = q0 + q1;
    hu[5] = d * (q0 - q1) + n4 * t0 * t1;

    t0 *= q0 - 3.0 * q1;
    t1 *= 3.0 * q0 - q1;

    q0 = m.nu30 - 3.0 * m.nu12;
    q1 = 3.0 * m.nu21 - m.nu03;

    hu[2] = q0 * q0 + q1 * q1;
    hu[4] = q0 * t0 + q1 * t1;
    hu[6] = q1 * t0 - q0 * t1;
    hu
}

/// The comparison methods of OpenCV's `matchShapes` (`cv::ShapeMatchModes`). With
/// `m_i = sign(h_i) · log10 |h_i|` over the invariants for which both `|h_i^A|` and `|h_i^B|`
/// exceed `1e-5`:
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ShapeDistance {
    /// `CONTOURS_MATCH_I1`: `Σ_i |1/m_i^A − 1/m_i^B|`.
    I1,
    /// `CONTOURS_MATCH_I2`: `Σ_i |m_i^A − m_i^B|`.
    I2,
    /// `CONTOURS_MATCH_I3`: `max_i |m_i^A − m_i^B| / |m_i^A|` (not symmetric in A and B).
    I3,
}

/// Invariants of magnitude at or below this are left out of the distances (`eps` in OpenCV's
/// matchcontours.cpp).
pub const HU_EPS: f64 = 1.0e-5;

/// Distance between two shapes given their Hu invariants ([`hu_invariants`]), as
/// `cv2.matchShapes(a, b, method, 0)`; dimensionless, 0 for identical invariants.
///
/// Semantics follow OpenCV's matchcontours.cpp exactly:
///
/// * invariant `i` contributes only if `|a_i| > 1e-5` and `|b_i| > 1e-5` ([`HU_EPS`]), so two
///   shapes whose invariants are all small are at distance 0;
/// * the sign of `m_i = sign(h_i) · log10 |h_i|` is the sign of `h_i`;
/// * if exactly one of the two shapes has all seven invariants equal to 0 (an empty image, a single
///   pixel), the result is `f64::MAX` (OpenCV's `DBL_MAX`), since a 0 would claim a perfect match;
///   if both do, it is 0.
///
/// Non-finite inputs propagate as IEEE arithmetic does in OpenCV's code (an `|h| == 1` gives
/// `m == 0` and an infinite I1 or I3 term, as in OpenCV).
pub fn match_shapes(a: &[f64; 7], b: &[f64; 7], method: ShapeDistance) -> f64 {
    let mut result: f64 = 0.0;
    let mut any_a = false;
    let mut any_b = false;
    for (&ha, &hb) in a.iter().zip(b) {
        let (ama, amb) = (ha.abs(), hb.abs());
        any_a |= ama > 0.0;
        any_b |= amb > 0.0;
        if ama > HU_EPS && amb > HU_EPS {
            let la = sign(ha) * ama.log10();
            let lb = sign(hb) * amb.log10();
            match method {
                ShapeDistance::I1 => result += (-(1.0 / la) + 1.0 / lb).abs(),
                ShapeDistance::I2 => result += (-la + lb).abs(),
                ShapeDistance::I3 => {
                    let term = ((la - lb) / la).abs();
                    // `if (result < mmm) result = mmm;` in OpenCV: a NaN term is ignored.
                    if result < term {
                        result = term;
                    }
                }
            }
        }
    }
    if any_a != any_b { f64::MAX } else { result }
}

/// The three distances `[I1, I2, I3]` of [`match_shapes`] between shapes `a` and `b`.
pub fn shape_distances(a: &[f64; 7], b: &[f64; 7]) -> [f64; 3] {
    [ShapeDistance::I1, ShapeDistance::I2, ShapeDistance::I3].map(|method| match_shapes(a, b, method))
}

/// -1, 0 or 1 as OpenCV's `sma`/`smb` (0 for ±0 and NaN).
fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A binary test image with helpers to draw simple shapes.
    struct Canvas {
        w: usize,
        h: usize,
        px: Vec<u8>,
    }

    impl Canvas {
        fn new(w: usize, h: usize) -> Self {
            Canvas { w, h, px: vec![0; w * h] }
        }
        fn set(&mut self, x: usize, y: usize) {
            self.px[y * self.w + x] = 255;
        }
        /// Fills the axis-aligned rectangle [x0, x1) x [y0, y1).
        fn rect(&mut self, x0: usize, y0: usize, x1: usize, y1: usize) {
            for y in y0..y1 {
                for x in x0..x1 {
                    self.set(x, y);
                }
            }
        }
        /// Fills the triangle with vertices `v` (pixel centres inside or on an edge).
        fn triangle(&mut self, v: [(f64, f64); 3]) {
            let edge =
                |a: (f64, f64), b: (f64, f64), p: (f64, f64)| (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0);
            for y in 0..self.h {
                for x in 0..self.w {
                    let p = (x as f64, y as f64);
                    let e = [edge(v[0], v[1], p), edge(v[1], v[2], p), edge(v[2], v[0], p)];
                    if e.iter().all(|&e| e >= 0.0) || e.iter().all(|&e| e <= 0.0) {
                        self.set(x, y);
                    }
                }
            }
        }
        /// An asymmetric test shape (all seven invariants well away from 0), drawn at `scale`
        /// with its bounding box starting at (`ox`, `oy`).
        fn asymmetric(w: usize, h: usize, ox: usize, oy: usize, scale: usize) -> Self {
            let mut c = Canvas::new(w, h);
            let (ox, oy) = (ox as f64, oy as f64);
            let s = scale as f64;
            c.triangle([(ox, oy), (ox + 13.0 * s, oy + 3.0 * s), (ox + 4.0 * s, oy + 9.0 * s)]);
            let (rx, ry) = (ox as usize + 2 * scale, oy as usize + 9 * scale);
            c.rect(rx, ry, rx + 3 * scale, ry + 7 * scale);
            c
        }
        fn moments(&self) -> Moments {
            moments_binary(&self.px, self.w, self.h)
        }
        /// The image rotated by 90 degrees counter-clockwise (as `np.rot90`).
        fn rot90(&self) -> Self {
            let mut r = Canvas::new(self.h, self.w);
            for y in 0..self.h {
                for x in 0..self.w {
                    if self.px[y * self.w + x] != 0 {
                        r.set(y, self.w - 1 - x);
                    }
                }
            }
            r
        }
    }

    fn assert_rel(a: f64, b: f64, rel: f64, what: &str) {
        assert!((a - b).abs() <= rel * a.abs().max(b.abs()), "{what}: {a:e} vs {b:e} (relative tolerance {rel:e})");
    }

    fn nus(m: &Moments) -> [f64; 7] {
        [m.nu20, m.nu11, m.nu02, m.nu30, m.nu21, m.nu12, m.nu03]
    }

    #[test]
    fn raw_moments_of_a_tiny_image_by_hand() {
        // Set pixels (x, y): (1, 0), (0, 2), (2, 2).
        #[rustfmt::skip]
        let px = [
            0, 7, 0,
            0, 0, 0,
            1, 0, 255,
        ];
        let m = moments_binary(&px, 3, 3);
        assert_eq!((m.m00, m.m10, m.m01), (3.0, 3.0, 4.0));
        assert_eq!((m.m20, m.m11, m.m02), (5.0, 4.0, 8.0));
        assert_eq!((m.m30, m.m21, m.m12, m.m03), (9.0, 8.0, 8.0, 16.0));
        // Centroid (1, 4/3): mu20 = 0 + 1 + 1 = 2, mu02 = 16/9 + 4/9 + 4/9 = 8/3, mu11 = 0 + (-1)(2/3) + (1)(2/3) = 0.
        assert_rel(m.mu20, 2.0, 1e-15, "mu20");
        assert_rel(m.mu02, 8.0 / 3.0, 1e-15, "mu02");
        assert!(m.mu11.abs() < 1e-15);
        assert_rel(m.nu20, 2.0 / 9.0, 1e-15, "nu20");
    }

    #[test]
    fn empty_image_gives_zeros() {
        let m = moments_binary(&[0; 12], 4, 3);
        assert_eq!(m, Moments::default());
        assert_eq!(hu_invariants(&m), [0.0; 7]);
        assert_eq!(moments_binary(&[], 0, 0), Moments::default());
    }

    #[test]
    fn single_pixel_has_no_spread() {
        let mut c = Canvas::new(9, 7);
        c.set(5, 3);
        let m = c.moments();
        assert_eq!((m.m00, m.m10, m.m01, m.m30, m.m03), (1.0, 5.0, 3.0, 125.0, 27.0));
        assert_eq!(nus(&m), [0.0; 7]);
        assert_eq!(hu_invariants(&m), [0.0; 7]);
    }

    #[test]
    fn any_nonzero_value_is_ink() {
        let a = Canvas::asymmetric(40, 40, 3, 5, 2);
        let graded: Vec<u8> =
            a.px.iter().enumerate().map(|(i, &p)| if p != 0 { 1 + (i % 200) as u8 } else { 0 }).collect();
        assert_eq!(moments_binary(&graded, a.w, a.h), a.moments());
    }

    #[test]
    fn predicate_form_matches_buffer_form() {
        let a = Canvas::asymmetric(37, 41, 6, 2, 2);
        let by = moments_binary_by(a.w, a.h, |x, y| a.px[y * a.w + x] != 0);
        assert_eq!(by, a.moments());
    }

    #[test]
    #[should_panic(expected = "pixel buffer")]
    fn wrong_buffer_length_panics() {
        moments_binary(&[0; 11], 4, 3);
    }

    #[test]
    fn central_moments_are_translation_invariant() {
        // OpenCV's expressions round differently at another position, so the invariance holds to
        // rounding (a few ulps, amplified by (x̄/σ)^3 cancellation), not bit for bit.
        let a = Canvas::asymmetric(40, 40, 1, 2, 2).moments();
        let b = Canvas::asymmetric(60, 50, 18, 9, 2).moments();
        assert_ne!(a.m10, b.m10);
        let mu = |m: &Moments| [m.mu20, m.mu11, m.mu02, m.mu30, m.mu21, m.mu12, m.mu03];
        for i in 0..7 {
            assert_rel(mu(&a)[i], mu(&b)[i], 1e-12, "mu");
            assert_rel(nus(&a)[i], nus(&b)[i], 1e-12, "nu");
        }
        let (ha, hb) = (hu_invariants(&a), hu_invariants(&b));
        for i in 0..7 {
            assert_rel(ha[i], hb[i], 1e-12, &format!("h{}", i + 1));
        }
    }

    #[test]
    fn hu_invariants_are_approximately_scale_invariant() {
        // Rasterisation makes the invariance approximate (e.g. a w-pixel-wide bar has
        // mu20 = m00 (w² − 1)/12 rather than m00 w²/12), with an error that shrinks as the shape
        // grows: h1 differs by 0.9 % between scales 4 and 8 and by 0.5 % between 8 and 16.
        let hu = |s: usize| hu_invariants(&Canvas::asymmetric(21 * s, 17 * s, s, s / 2, s).moments());
        let (h4, h8, h16) = (hu(4), hu(8), hu(16));
        assert_rel(h8[0], h16[0], 1e-2, "h1");
        assert_rel(h8[1], h16[1], 3e-2, "h2");
        let (d48, d816) = (shape_distances(&h4, &h8), shape_distances(&h8, &h16));
        for k in 0..3 {
            assert!(d816[k] < d48[k] && d816[k] < 0.1, "I{}: {} (scales 4, 8) then {} (8, 16)", k + 1, d48[k], d816[k]);
        }
    }

    #[test]
    fn rotation_by_90_degrees_preserves_hu() {
        let a = Canvas::asymmetric(44, 38, 5, 3, 2);
        let r = a.rot90();
        let (ha, hr) = (hu_invariants(&a.moments()), hu_invariants(&r.moments()));
        for i in 0..7 {
            assert!(ha[i].abs() > 1e-12, "h{} is too close to 0 for a relative test", i + 1);
            assert_rel(ha[i], hr[i], 1e-12, &format!("h{}", i + 1));
        }
    }

    #[test]
    fn reflection_flips_h7_only() {
        let a = Canvas::asymmetric(44, 38, 5, 3, 2);
        let mut f = Canvas::new(a.w, a.h);
        for y in 0..a.h {
            for x in 0..a.w {
                if a.px[y * a.w + x] != 0 {
                    f.set(a.w - 1 - x, y);
                }
            }
        }
        let (ha, hf) = (hu_invariants(&a.moments()), hu_invariants(&f.moments()));
        for i in 0..6 {
            assert_rel(ha[i], hf[i], 1e-12, &format!("h{}", i + 1));
        }
        assert_rel(ha[6], -hf[6], 1e-12, "h7");
    }

    #[test]
    fn identical_shapes_are_at_distance_zero() {
        let h = hu_invariants(&Canvas::asymmetric(44, 38, 5, 3, 2).moments());
        assert_eq!(shape_distances(&h, &h), [0.0; 3]);
        let zero = [0.0; 7];
        assert_eq!(shape_distances(&zero, &zero), [0.0; 3]);
    }

    #[test]
    fn distances_follow_opencv_rules() {
        // Invariant 1 contributes: m = sign(h) log10|h| = -1 (A) and -2 (B). Invariant 2 has
        // opposite signs: m = -2 (A, h = 1e-2) and +2 (B, h = -1e-2). Invariant 3 is skipped as
        // |h| <= 1e-5 in B; invariants 4-7 are skipped as 0 or tiny in both.
        let a = [0.1, 1e-2, 1e-3, 0.0, 0.0, 0.0, 0.0];
        let b = [0.01, -1e-2, 1e-5, 0.0, 1e-6, 0.0, 0.0];
        let [i1, i2, i3] = shape_distances(&a, &b);
        assert_rel(i1, (1.0 / -1.0 - 1.0 / -2.0_f64).abs() + (1.0 / -2.0 - 1.0 / 2.0_f64).abs(), 1e-15, "I1");
        assert_rel(i2, 1.0 + 4.0, 1e-15, "I2");
        // I3 is the maximum of |mA - mB| / |mA| = 1 and 2, not their sum.
        assert_rel(i3, 2.0, 1e-15, "I3");
        // I3 divides by A's term, so it is not symmetric: m = -1 and -2 give 1 one way, 0.5 the other.
        let (c, d) = ([0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_rel(match_shapes(&c, &d, ShapeDistance::I3), 1.0, 1e-15, "I3(C, D)");
        assert_rel(match_shapes(&d, &c, ShapeDistance::I3), 0.5, 1e-15, "I3(D, C)");
        // One shape without any invariant (empty image, single pixel): OpenCV's DBL_MAX.
        assert_eq!(shape_distances(&a, &[0.0; 7]), [f64::MAX; 3]);
        assert_eq!(shape_distances(&[0.0; 7], &a), [f64::MAX; 3]);
        // Nonzero but below the threshold everywhere: no term, no DBL_MAX.
        assert_eq!(shape_distances(&[1e-6; 7], &a), [0.0; 3]);
    }
}
