//! The drawing-accuracy measures rank drawings as a person would (issue 25).
//!
//! The test set: the square, the triangle and the circle as the study frames them (a 297 x 420 mm
//! sheet on a canvas of 0.25 mm pixels, a 0.8 mm pen), each drawn
//! - complete, with a hand's wobble of 0.3 mm;
//! - with a gap (3 % and 12 % of the path left out);
//! - with an overshoot past the end, a flick 30 degrees outwards (4 mm and 15 mm);
//! - shifted on the sheet (2 mm and 6 mm);
//! - scaled about its centre (3 % and 10 %).
//!
//! A person ranks the complete drawing above every defective one, and a small defect above a large
//! one of the same kind; they do not agree on how a gap compares to a shift, so no such pair is
//! asserted. The chamfer mean orders every pair strictly; no other measure orders one the wrong
//! way; each defect shows in the measure it should (a gap in the reference's coverage, an
//! overshoot in the ink's precision, a shift or a scale in both).
//!
//! The same set shows where the Hu distances disagree. They cannot see a shift at all (the
//! invariants are translation invariant), which this test asserts; they see a change of scale only
//! through the pen's width, which does not scale; and the test prints the I2 of every drawing, so
//! the README's table of where Hu orders a pair the wrong way can be checked against it.

use study::accuracy::{Accuracy, accuracy};
use study::hu::{hu_invariants, moments_binary_by, shape_distances};

const PIXEL_MM: f64 = 0.25;
const W: usize = 1188; // 297 mm
const H: usize = 1680; // 420 mm
const PEN_MM: f64 = 0.8;

/// A path on the sheet in millimetres, as a function of its parameter 0..=1.
type Path = Box<dyn Fn(f64) -> [f64; 2]>;

fn polygon(corners: Vec<[f64; 2]>) -> Path {
    Box::new(move |t: f64| {
        let n = corners.len();
        let lens: Vec<f64> = (0..n)
            .map(|i| {
                let (a, b) = (corners[i], corners[(i + 1) % n]);
                ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
            })
            .collect();
        let mut s = t.clamp(0.0, 1.0) * lens.iter().sum::<f64>();
        for i in 0..n {
            if s <= lens[i] || i == n - 1 {
                let (a, b) = (corners[i], corners[(i + 1) % n]);
                let u = (s / lens[i]).min(1.0);
                return [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])];
            }
            s -= lens[i];
        }
        unreachable!()
    })
}

const C: [f64; 2] = [148.5, 210.0];

fn shape(name: &str) -> Path {
    match name {
        "square" => polygon(vec![
            [C[0] - 60.0, C[1] - 60.0],
            [C[0] + 60.0, C[1] - 60.0],
            [C[0] + 60.0, C[1] + 60.0],
            [C[0] - 60.0, C[1] + 60.0],
        ]),
        "triangle" => {
            let r = 70.0;
            polygon(
                (0..3)
                    .map(|k| {
                        let a = -std::f64::consts::FRAC_PI_2 + k as f64 * 2.0 * std::f64::consts::PI / 3.0;
                        [C[0] + r * a.cos(), C[1] + r * a.sin()]
                    })
                    .collect(),
            )
        }
        _ => Box::new(|t: f64| {
            let a = t * 2.0 * std::f64::consts::PI;
            [C[0] + 60.0 * a.cos(), C[1] + 60.0 * a.sin()]
        }),
    }
}

/// Inks discs of the pen's width along `points` (mm) on a fresh canvas.
fn ink(points: impl Iterator<Item = [f64; 2]>) -> Vec<bool> {
    let mut m = vec![false; W * H];
    let r = PEN_MM / 2.0 / PIXEL_MM;
    for p in points {
        let (cx, cy) = (p[0] / PIXEL_MM, p[1] / PIXEL_MM);
        for row in (cy - r).floor().max(0.0) as usize..((cy + r).ceil() as usize).min(H) {
            for col in (cx - r).floor().max(0.0) as usize..((cx + r).ceil() as usize).min(W) {
                let (dx, dy) = (col as f64 + 0.5 - cx, row as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    m[row * W + col] = true;
                }
            }
        }
    }
    m
}

/// Samples of the path a tenth of a pixel apart, over the parameter range `t0..t1`.
fn samples(path: &Path, t0: f64, t1: f64) -> Vec<[f64; 2]> {
    let n = 40_000;
    (0..=n).map(|i| path(t0 + (t1 - t0) * i as f64 / n as f64)).collect()
}

#[derive(Clone, Copy, Debug)]
enum Defect {
    Complete,
    Gap(f64),
    Overshoot(f64),
    Shift(f64),
    Scale(f64),
}

fn drawing(name: &str, d: Defect) -> Vec<bool> {
    let path = shape(name);
    // The hand's wobble: 0.3 mm across the path, 7 waves along it.
    let wobble = |t: f64, p: [f64; 2]| {
        let w = 0.3 * (t * 7.0 * 2.0 * std::f64::consts::PI).sin();
        [p[0] + w * 0.6, p[1] + w * 0.8]
    };
    let base = |t0: f64, t1: f64| {
        samples(&path, t0, t1).into_iter().enumerate().map(move |(i, p)| (t0 + (t1 - t0) * i as f64 / 40_000.0, p))
    };
    let pts: Vec<[f64; 2]> = match d {
        Defect::Complete => base(0.0, 1.0).map(|(t, p)| wobble(t, p)).collect(),
        // The gap in the middle of the path (a square's second side, a circle's far side).
        Defect::Gap(f) => base(0.0, 0.5 - f / 2.0).chain(base(0.5 + f / 2.0, 1.0)).map(|(t, p)| wobble(t, p)).collect(),
        Defect::Overshoot(mm) => {
            let mut v: Vec<[f64; 2]> = base(0.0, 1.0).map(|(t, p)| wobble(t, p)).collect();
            // Past the end along the last direction.
            let (a, b) = (path(0.999), path(1.0));
            let l = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            let t = [(b[0] - a[0]) / l, (b[1] - a[1]) / l];
            // A flick: 30 degrees off the last direction, away from the shape's centre (a tangent
            // to the circle would stay within a millimetre of it for 11 mm).
            let out = if (b[0] - C[0]) * -t[1] + (b[1] - C[1]) * t[0] >= 0.0 { [-t[1], t[0]] } else { [t[1], -t[0]] };
            let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
            let dir = [c * t[0] + s * out[0], c * t[1] + s * out[1]];
            v.extend((0..=400).map(|i| {
                let s = mm * i as f64 / 400.0;
                [b[0] + s * dir[0], b[1] + s * dir[1]]
            }));
            v
        }
        Defect::Shift(mm) => base(0.0, 1.0).map(|(t, p)| wobble(t, p)).map(|p| [p[0] + mm, p[1]]).collect(),
        Defect::Scale(f) => base(0.0, 1.0)
            .map(|(t, p)| wobble(t, p))
            .map(|p| [C[0] + (1.0 + f) * (p[0] - C[0]), C[1] + (1.0 + f) * (p[1] - C[1])])
            .collect(),
    };
    ink(pts.into_iter())
}

fn hu_i2(a: &[bool], b: &[bool]) -> f64 {
    let h = |m: &[bool]| hu_invariants(&moments_binary_by(W, H, |x, y| m[y * W + x]));
    shape_distances(&h(a), &h(b))[1]
}

#[test]
fn the_accuracy_measures_rank_the_test_drawings_as_a_person_would_and_hu_cannot_see_a_shift() {
    let defects = [
        Defect::Gap(0.03),
        Defect::Gap(0.12),
        Defect::Overshoot(4.0),
        Defect::Overshoot(15.0),
        Defect::Shift(2.0),
        Defect::Shift(6.0),
        Defect::Scale(0.03),
        Defect::Scale(0.10),
    ];
    for name in ["square", "triangle", "circle"] {
        let reference = ink(samples(&shape(name), 0.0, 1.0).into_iter());
        let measure = |d: Defect| -> (Accuracy, f64) {
            let m = drawing(name, d);
            (accuracy(&m, &reference, W, H, PIXEL_MM), hu_i2(&m, &reference))
        };
        let complete = measure(Defect::Complete);
        let results: Vec<(Defect, Accuracy, f64)> = defects
            .iter()
            .map(|&d| {
                let (a, i2) = measure(d);
                (d, a, i2)
            })
            .collect();
        println!(
            "{name}: {:<16} chamfer {:.3} / p95 {:.3} mm, covered {:.3}, on reference {:.3}, I2 {:.6}",
            "complete",
            complete.0.chamfer_mean_mm,
            complete.0.chamfer_p95_mm,
            complete.0.reference_covered,
            complete.0.ink_on_reference,
            complete.1
        );
        for (d, a, i2) in &results {
            println!(
                "{name}: {:<16} chamfer {:.3} / p95 {:.3} mm, covered {:.3}, on reference {:.3}, I2 {:.6}",
                format!("{d:?}"),
                a.chamfer_mean_mm,
                a.chamfer_p95_mm,
                a.reference_covered,
                a.ink_on_reference,
                i2
            );
        }
        // The pairs a person orders: (better, worse).
        let mut pairs: Vec<(String, Accuracy, String, Accuracy)> =
            results.iter().map(|(d, a, _)| ("complete".to_string(), complete.0, format!("{d:?}"), *a)).collect();
        for k in (0..results.len()).step_by(2) {
            pairs.push((
                format!("{:?}", results[k].0),
                results[k].1,
                format!("{:?}", results[k + 1].0),
                results[k + 1].1,
            ));
        }
        for (bn, b, wn, w) in &pairs {
            let at = format!("{name}: {bn} against {wn}");
            assert!(
                b.chamfer_mean_mm < w.chamfer_mean_mm,
                "{at}: chamfer mean {} !< {}",
                b.chamfer_mean_mm,
                w.chamfer_mean_mm
            );
            assert!(
                b.chamfer_p95_mm <= w.chamfer_p95_mm,
                "{at}: chamfer p95 {} > {}",
                b.chamfer_p95_mm,
                w.chamfer_p95_mm
            );
            assert!(
                b.reference_covered >= w.reference_covered,
                "{at}: coverage {} < {}",
                b.reference_covered,
                w.reference_covered
            );
            assert!(
                b.ink_on_reference >= w.ink_on_reference,
                "{at}: precision {} < {}",
                b.ink_on_reference,
                w.ink_on_reference
            );
        }
        assert!(
            complete.0.chamfer_mean_mm < 0.1
                && complete.0.reference_covered == 1.0
                && complete.0.ink_on_reference == 1.0,
            "{name}: complete {:?}",
            complete.0
        );
        for (d, a, i2) in &results {
            let at = format!("{name} {d:?}: {a:?}");
            match d {
                Defect::Gap(_) => assert!(a.reference_covered < 1.0 && a.ink_on_reference == 1.0, "{at}"),
                Defect::Overshoot(_) => assert!(a.ink_on_reference < 1.0 && a.reference_covered == 1.0, "{at}"),
                Defect::Shift(_) | Defect::Scale(_) => {
                    assert!(a.reference_covered < 0.9 && a.ink_on_reference < 0.9, "{at}")
                }
                Defect::Complete => {}
            }
            // Hu sees no shift: the moments of a drawing moved by whole pixels are the same.
            if let Defect::Shift(_) = d {
                assert!(
                    (i2 - complete.1).abs() <= 1e-9 * complete.1.max(1e-12),
                    "{at}: I2 {i2} against complete {}",
                    complete.1
                );
            }
        }
    }
}
