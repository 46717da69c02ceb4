//! How far the drawing's ink lies from the reference path, in millimetres on the paper: the
//! measures that rank drawings as the eye does (issue 25), beside the seed's Hu distances.
//!
//! Both drawings are binary images on the same canvas (the simulator's, `sim.canvas_pixel_m` a
//! pixel, the paper's frame): the robot's `strokes.png` and the reference path inked with the
//! pen's width (`tablet-io --reference-png`). Every distance is from an inked pixel's centre to the
//! nearest inked pixel's centre of the other image, read off an exact Euclidean distance transform.
//!
//! - The chamfer distance, both ways: ink to reference (what was drawn where nothing should be:
//!   an overshoot, a stray line) and reference to ink (what should be there and is not: a gap).
//!   The symmetric mean is the mean of the two directed means; the symmetric p95 is the larger of
//!   the two directed 95th percentiles, so a defect on either side shows.
//! - The share of the reference within `tolerance` of ink (a missing corner or a break lowers it)
//!   and the share of the ink within `tolerance` of the reference (an overshoot lowers it). A shift
//!   or a wrong scale lowers both.
//!
//! Unlike the Hu invariants, these see position and size (Hu is translation and scale invariant
//! by construction) and do not divide by invariants that vanish for symmetric shapes.

use crate::stats::{mean, quantile};

/// The accuracy of one drawing against its reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accuracy {
    /// Mean of the two directed mean distances, mm.
    pub chamfer_mean_mm: f64,
    /// The larger of the two directed 95th percentiles, mm.
    pub chamfer_p95_mm: f64,
    /// Share of the reference's pixels within the tolerance of ink, 0..=1.
    pub reference_covered: f64,
    /// Share of the ink's pixels within the tolerance of the reference, 0..=1.
    pub ink_on_reference: f64,
}

impl Accuracy {
    /// Every measure not a number: a drawing with no ink, or no drawing.
    pub const NONE: Self = Self {
        chamfer_mean_mm: f64::NAN,
        chamfer_p95_mm: f64::NAN,
        reference_covered: f64::NAN,
        ink_on_reference: f64::NAN,
    };
}

/// The millimetre distance within which ink counts as on the path (issue 25: 1 mm).
pub const TOLERANCE_MM: f64 = 1.0;

/// The squared Euclidean distance, in pixels squared, from every pixel to the nearest `true` one
/// (`f64::INFINITY` everywhere when there is none): the exact transform of Felzenszwalb and
/// Huttenlocher (2012), a lower envelope of parabolas along the columns and then along the rows,
/// O(width x height).
pub fn squared_distance(mask: &[bool], width: usize, height: usize) -> Vec<f64> {
    assert_eq!(mask.len(), width * height, "the mask is width x height");
    let mut d: Vec<f64> = mask.iter().map(|&m| if m { 0.0 } else { f64::INFINITY }).collect();
    let n = width.max(height);
    let (mut f, mut out, mut v, mut z) = (vec![0.0; n], vec![0.0; n], vec![0usize; n], vec![0.0; n + 1]);
    for x in 0..width {
        for y in 0..height {
            f[y] = d[y * width + x];
        }
        envelope(&f[..height], &mut out[..height], &mut v, &mut z);
        for y in 0..height {
            d[y * width + x] = out[y];
        }
    }
    for y in 0..height {
        let row = &mut d[y * width..(y + 1) * width];
        f[..width].copy_from_slice(row);
        envelope(&f[..width], row, &mut v, &mut z);
    }
    d
}

/// One dimension of the transform: `out[q] = min_p (q - p)^2 + f[p]`. `v` and `z` are scratch of
/// at least `f.len()` and `f.len() + 1`.
fn envelope(f: &[f64], out: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    // The parabolas rooted at finite samples only: an infinite one never lies below.
    let mut k: isize = -1;
    for q in 0..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            if k < 0 {
                k = 0;
                v[0] = q;
                z[0] = f64::NEG_INFINITY;
                z[1] = f64::INFINITY;
                break;
            }
            let p = v[k as usize];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[k as usize] {
                k -= 1;
                continue;
            }
            k += 1;
            v[k as usize] = q;
            z[k as usize] = s;
            z[k as usize + 1] = f64::INFINITY;
            break;
        }
    }
    if k < 0 {
        out.fill(f64::INFINITY);
        return;
    }
    let mut j = 0usize;
    for (q, o) in out.iter_mut().enumerate() {
        while z[j + 1] < q as f64 {
            j += 1;
        }
        let p = v[j];
        let dq = q as f64 - p as f64;
        *o = dq * dq + f[p];
    }
}

/// The distances, in pixels, from every `true` pixel of `from` to the nearest `true` pixel of
/// `to` (whose squared distance transform is `to_sq`).
fn directed(from: &[bool], to_sq: &[f64]) -> Vec<f64> {
    from.iter().zip(to_sq).filter(|(m, _)| **m).map(|(_, d)| d.sqrt()).collect()
}

/// The accuracy of `ink` against `reference`, both `width` x `height` masks on one canvas of
/// `pixel_mm` millimetres a pixel. [`Accuracy::NONE`] when either has no pixel.
pub fn accuracy(ink: &[bool], reference: &[bool], width: usize, height: usize, pixel_mm: f64) -> Accuracy {
    if !ink.contains(&true) || !reference.contains(&true) {
        return Accuracy::NONE;
    }
    let to_ref = squared_distance(reference, width, height);
    let to_ink = squared_distance(ink, width, height);
    let a = directed(ink, &to_ref);
    let b = directed(reference, &to_ink);
    let within = |v: &[f64]| v.iter().filter(|d| **d * pixel_mm <= TOLERANCE_MM).count() as f64 / v.len() as f64;
    Accuracy {
        chamfer_mean_mm: 0.5 * (mean(&a) + mean(&b)) * pixel_mm,
        chamfer_p95_mm: quantile(&a, 0.95).max(quantile(&b, 0.95)) * pixel_mm,
        reference_covered: within(&b),
        ink_on_reference: within(&a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every pixel's squared distance to the nearest set one, by trying them all.
    fn brute(mask: &[bool], w: usize, h: usize) -> Vec<f64> {
        let set: Vec<(usize, usize)> = (0..w * h).filter(|i| mask[*i]).map(|i| (i % w, i / w)).collect();
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                set.iter()
                    .map(|&(a, b)| (x as f64 - a as f64).powi(2) + (y as f64 - b as f64).powi(2))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect()
    }

    #[test]
    fn the_transform_is_exact_against_trying_every_pixel() {
        // A fixed pseudo-random scatter on an odd-sized image, sparse and dense, and the empty one.
        let (w, h) = (37, 23);
        for density in [1u64, 5, 40] {
            let mut s = 0x9e37_79b9_7f4a_7c15u64 ^ density;
            let mask: Vec<bool> = (0..w * h)
                .map(|_| {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    s % 100 < density
                })
                .collect();
            assert_eq!(squared_distance(&mask, w, h), brute(&mask, w, h), "density {density} %");
        }
        assert!(squared_distance(&vec![false; w * h], w, h).iter().all(|d| d.is_infinite()));
    }

    #[test]
    fn a_drawing_on_its_reference_is_exact_and_a_shifted_one_is_off_by_the_shift() {
        let (w, h) = (200, 100);
        let line =
            |dy: usize| -> Vec<bool> { (0..w * h).map(|i| i / w == 50 + dy && (20..180).contains(&(i % w))).collect() };
        let a = accuracy(&line(0), &line(0), w, h, 0.25);
        assert_eq!(
            (a.chamfer_mean_mm, a.chamfer_p95_mm, a.reference_covered, a.ink_on_reference),
            (0.0, 0.0, 1.0, 1.0)
        );
        // 8 pixels of 0.25 mm: 2 mm off everywhere, so nothing within 1 mm.
        let b = accuracy(&line(8), &line(0), w, h, 0.25);
        assert_eq!(
            (b.chamfer_mean_mm, b.chamfer_p95_mm, b.reference_covered, b.ink_on_reference),
            (2.0, 2.0, 0.0, 0.0)
        );
        assert!(accuracy(&vec![false; w * h], &line(0), w, h, 0.25).chamfer_mean_mm.is_nan());
    }
}
