//! Compares `study::hu` with OpenCV on the fixtures written by `tools/make_hu_fixtures.py`
//! (`fixtures/hu/*.png` and `fixtures/hu/opencv.json`).
//!
//! Every moment, Hu invariant and distance must agree with OpenCV's to [`REL`] relative:
//! `|a - b| <= REL * max(|a|, |b|)`. There is no absolute floor: values that OpenCV gives as
//! exactly 0 must come out exactly 0 here as well, and the tiny values of symmetric shapes
//! (e.g. h7 around 1e-20) are held to the same relative bound. That works because `study::hu`
//! evaluates OpenCV's own floating-point expressions on exact raw moments, so it reproduces even
//! OpenCV's rounding noise (the measured differences are 0; run with `--nocapture` to see them).
//!
//! The one place where OpenCV disagrees with itself is `cv2.matchShapes` given images: it takes
//! non-binary moments, which OpenCV's PyPI builds compute with Intel IPP, rounding differently
//! from `cv2.moments(img, binaryImage=True)`. See `distances_match_opencv` for how that is handled.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use serde_json::Value;
use study::hu::{Moments, ShapeDistance, hu_invariants, match_shapes, moments_binary, shape_distances};

/// Relative tolerance against OpenCV.
const REL: f64 = 1e-9;

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures").join("hu")
}

fn load_json() -> Result<Value, String> {
    let path = fixture_dir().join("opencv.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// An 8-bit grayscale image, row-major.
struct Gray {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
}

fn read_png(name: &str) -> Result<Gray, String> {
    let path = fixture_dir().join(name);
    let file = File::open(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut reader = png::Decoder::new(BufReader::new(file)).read_info().map_err(|e| format!("{name}: {e}"))?;
    let size = reader.output_buffer_size().ok_or_else(|| format!("{name}: image too large"))?;
    let mut pixels = vec![0; size];
    let info = reader.next_frame(&mut pixels).map_err(|e| format!("{name}: {e}"))?;
    if (info.color_type, info.bit_depth) != (png::ColorType::Grayscale, png::BitDepth::Eight) {
        return Err(format!("{name}: {:?} {:?}, expected 8-bit grayscale", info.color_type, info.bit_depth));
    }
    let (width, height) = (info.width as usize, info.height as usize);
    if info.line_size != width {
        return Err(format!("{name}: line size {} for width {width}", info.line_size));
    }
    pixels.truncate(width * height);
    Ok(Gray { width, height, pixels })
}

fn num(v: &Value, what: &str) -> Result<f64, String> {
    v.as_f64().ok_or_else(|| format!("{what}: not a number: {v}"))
}

fn field<'a>(v: &'a Value, key: &str) -> Result<&'a Value, String> {
    v.get(key).ok_or_else(|| format!("missing `{key}` in {}", truncate(v)))
}

fn truncate(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 120 { format!("{}...", &s[..120]) } else { s }
}

fn hu_array(v: &Value, what: &str) -> Result<[f64; 7], String> {
    let a = v.as_array().ok_or_else(|| format!("{what}: not an array"))?;
    if a.len() != 7 {
        return Err(format!("{what}: {} values", a.len()));
    }
    let mut out = [0.0; 7];
    for (o, x) in out.iter_mut().zip(a) {
        *o = num(x, what)?;
    }
    Ok(out)
}

/// The fields of `Moments` with OpenCV's names.
fn moment_fields(m: &Moments) -> [(&'static str, f64); 24] {
    [
        ("m00", m.m00),
        ("m10", m.m10),
        ("m01", m.m01),
        ("m20", m.m20),
        ("m11", m.m11),
        ("m02", m.m02),
        ("m30", m.m30),
        ("m21", m.m21),
        ("m12", m.m12),
        ("m03", m.m03),
        ("mu20", m.mu20),
        ("mu11", m.mu11),
        ("mu02", m.mu02),
        ("mu30", m.mu30),
        ("mu21", m.mu21),
        ("mu12", m.mu12),
        ("mu03", m.mu03),
        ("nu20", m.nu20),
        ("nu11", m.nu11),
        ("nu02", m.nu02),
        ("nu30", m.nu30),
        ("nu21", m.nu21),
        ("nu12", m.nu12),
        ("nu03", m.nu03),
    ]
}

/// `|a - b| / max(|a|, |b|)`, 0 when `a == b` (so also for two zeros of either sign).
fn rel_diff(a: f64, b: f64) -> f64 {
    if a == b { 0.0 } else { (a - b).abs() / a.abs().max(b.abs()) }
}

fn close(a: f64, b: f64) -> bool {
    rel_diff(a, b) <= REL
}

/// Worst relative difference seen per quantity, with where it was seen.
#[derive(Default)]
struct Worst(BTreeMap<String, (f64, String)>);

impl Worst {
    fn record(&mut self, quantity: &str, diff: f64, at: &str) {
        let e = self.0.entry(quantity.to_string()).or_insert((0.0, String::new()));
        if diff > e.0 || e.1.is_empty() {
            *e = (diff, at.to_string());
        }
    }
    fn print(&self, title: &str) {
        eprintln!("{title}");
        for (q, (d, at)) in &self.0 {
            eprintln!("  {q:<28} {d:9.2e}  ({at})");
        }
    }
}

/// Checks `ours` against OpenCV's value and records the difference.
fn check(errors: &mut Vec<String>, worst: &mut Worst, quantity: &str, at: &str, ours: f64, opencv: f64) {
    let d = rel_diff(ours, opencv);
    worst.record(quantity, d, at);
    if d.is_nan() || d > REL {
        errors.push(format!("{at}: {quantity} = {ours:e}, OpenCV {opencv:e} (relative difference {d:.2e})"));
    }
}

fn finish(errors: Vec<String>) -> Result<(), String> {
    if errors.is_empty() { Ok(()) } else { Err(format!("{} mismatches:\n{}", errors.len(), errors.join("\n"))) }
}

#[test]
fn moments_and_hu_match_opencv() -> Result<(), String> {
    let doc = load_json()?;
    eprintln!("fixture: OpenCV {}, NumPy {}", field(&doc, "opencv_version")?, field(&doc, "numpy_version")?);
    let images = field(&doc, "images")?.as_array().ok_or("`images` is not an array")?;
    let (mut errors, mut worst) = (Vec::new(), Worst::default());
    let mut sizes = Vec::new();
    for rec in images {
        let name = field(rec, "file")?.as_str().ok_or("`file` is not a string")?;
        let img = read_png(name)?;
        let (w, h) = (num(field(rec, "width")?, "width")?, num(field(rec, "height")?, "height")?);
        if (img.width as f64, img.height as f64) != (w, h) {
            return Err(format!("{name}: PNG is {} x {}, fixture says {w} x {h}", img.width, img.height));
        }
        sizes.push((img.width, img.height));
        let m = moments_binary(&img.pixels, img.width, img.height);

        let expected = field(rec, "moments")?;
        let exact = field(rec, "exact_raw")?;
        for (key, ours) in moment_fields(&m) {
            check(&mut errors, &mut worst, key, name, ours, num(field(expected, key)?, key)?);
            if key.starts_with('m') && !key.starts_with("mu") {
                // Raw moments are integers, exact here and (below 2^53) in OpenCV.
                let v = field(exact, key)?.as_u64().ok_or_else(|| format!("{name}: exact {key} not a u64"))?;
                if v >= 1 << 53 || ours != v as f64 {
                    errors.push(format!("{name}: {key} = {ours}, exact {v}"));
                }
            }
        }
        let hu = hu_invariants(&m);
        let hu_cv = hu_array(field(rec, "hu")?, "hu")?;
        for i in 0..7 {
            check(&mut errors, &mut worst, &format!("h{}", i + 1), name, hu[i], hu_cv[i]);
        }
        // Not asserted: how far OpenCV's non-binary (IPP) path is from its binary path.
        let hu_nb = hu_array(field(rec, "hu_nonbinary_path")?, "hu_nonbinary_path")?;
        for i in 0..7 {
            worst.record(&format!("[info] h{} vs IPP path", i + 1), rel_diff(hu[i], hu_nb[i]), name);
        }
    }
    worst.print("worst relative differences against cv2.moments(img, True) / cv2.HuMoments:");
    // The fixture must cover what it claims to.
    if images.len() < 12 || !sizes.contains(&(1680, 1188)) || !sizes.contains(&(64, 48)) {
        errors.push(format!("fixture lacks the expected images: sizes {sizes:?}"));
    }
    finish(errors)
}

/// Distances. `pairs[].from_hu` is matchcontours.cpp applied to the binary-path Hu invariants, the
/// invariants this crate reproduces; `pairs[].opencv` is `cv2.matchShapes` on the 0/1 images,
/// whose moments come from OpenCV's non-binary (IPP) path. We require, to `REL`:
/// 1. our distances (from our invariants) = `from_hu`;
/// 2. our `match_shapes` on OpenCV's own image-path invariants = `cv2.matchShapes` (the formulas);
/// 3. our distances = `cv2.matchShapes`, except on pairs where OpenCV's two paths already differ
///    from each other by more than `REL` (no implementation can be within `REL` of both); those
///    are reported, and covered by 1 and 2.
#[test]
fn distances_match_opencv() -> Result<(), String> {
    let doc = load_json()?;
    let mut hu_ours = BTreeMap::new();
    let mut hu_nb = BTreeMap::new();
    for rec in field(&doc, "images")?.as_array().ok_or("`images` is not an array")? {
        let name = field(rec, "file")?.as_str().ok_or("`file` is not a string")?.to_string();
        let img = read_png(&name)?;
        hu_ours.insert(name.clone(), hu_invariants(&moments_binary(&img.pixels, img.width, img.height)));
        hu_nb.insert(name, hu_array(field(rec, "hu_nonbinary_path")?, "hu_nonbinary_path")?);
    }
    let (mut errors, mut worst) = (Vec::new(), Worst::default());
    let mut exempt = Vec::new();
    let pairs = field(&doc, "pairs")?.as_array().ok_or("`pairs` is not an array")?;
    for p in pairs {
        let a = field(p, "a")?.as_str().ok_or("`a` is not a string")?;
        let b = field(p, "b")?.as_str().ok_or("`b` is not a string")?;
        let at = format!("{a} / {b}");
        let (ha, hb) = (hu_ours.get(a).ok_or(format!("no image {a}"))?, hu_ours.get(b).ok_or(format!("no image {b}"))?);
        let ours = shape_distances(ha, hb);
        for (k, method) in [ShapeDistance::I1, ShapeDistance::I2, ShapeDistance::I3].into_iter().enumerate() {
            let key = ["I1", "I2", "I3"][k];
            let from_hu = num(field(field(p, "from_hu")?, key)?, key)?;
            let opencv = num(field(field(p, "opencv")?, key)?, key)?;
            check(&mut errors, &mut worst, &format!("{key} vs from_hu"), &at, ours[k], from_hu);
            let formula = match_shapes(&hu_nb[a], &hu_nb[b], method);
            check(&mut errors, &mut worst, &format!("{key} formula on IPP-path hu"), &at, formula, opencv);
            let gap = rel_diff(from_hu, opencv);
            if gap > REL {
                exempt.push(format!("{at} {key}: OpenCV's paths differ by {gap:.2e}"));
                worst.record(&format!("[info] {key} vs cv2.matchShapes, exempt"), rel_diff(ours[k], opencv), &at);
            } else {
                check(&mut errors, &mut worst, &format!("{key} vs cv2.matchShapes"), &at, ours[k], opencv);
            }
        }
    }
    worst.print("worst relative differences of the distances:");
    eprintln!("pairs exempt from check 3: {exempt:#?}");
    // Keep the exemption rare: it is for OpenCV's own inconsistency, not a place to hide errors.
    if exempt.len() > 3 {
        errors.push(format!("too many exemptions: {exempt:?}"));
    }
    if pairs.len() < 12 {
        errors.push(format!("only {} pairs", pairs.len()));
    }
    finish(errors)
}

/// The comparison can fail: an image shifted by one column keeps its central moments and
/// invariants but not its spatial moments, and one extra pixel changes the invariants.
#[test]
fn wrong_images_are_detected() -> Result<(), String> {
    let doc = load_json()?;
    let images = field(&doc, "images")?.as_array().ok_or("`images` is not an array")?;
    let find = |name: &str| images.iter().find(|r| r.get("file").and_then(Value::as_str) == Some(name));

    // Shift by one column: pad each row with a zero on the left.
    let name = "triangle_3px_200x150.png";
    let rec = find(name).ok_or(format!("no {name} in the fixture"))?;
    let img = read_png(name)?;
    let mut shifted = Vec::with_capacity((img.width + 1) * img.height);
    for row in img.pixels.chunks(img.width) {
        shifted.push(0);
        shifted.extend_from_slice(row);
    }
    let m = moments_binary(&shifted, img.width + 1, img.height);
    let expected = field(rec, "moments")?;
    for (key, ours) in moment_fields(&m) {
        let cv = num(field(expected, key)?, key)?;
        let should_match = !matches!(key, "m10" | "m20" | "m11" | "m30" | "m21" | "m12");
        if close(ours, cv) != should_match {
            return Err(format!("shifted {name}: {key} = {ours:e} vs OpenCV {cv:e}, expected match: {should_match}"));
        }
    }
    let hu_cv = hu_array(field(rec, "hu")?, "hu")?;
    let hu = hu_invariants(&m);
    if !(0..7).all(|i| close(hu[i], hu_cv[i])) {
        return Err(format!("shifted {name}: Hu {hu:?} vs OpenCV {hu_cv:?}"));
    }

    // One extra pixel in a corner of the star image.
    let name = "star_256.png";
    let rec = find(name).ok_or(format!("no {name} in the fixture"))?;
    let mut img = read_png(name)?;
    img.pixels[0] = 255;
    let hu = hu_invariants(&moments_binary(&img.pixels, img.width, img.height));
    let hu_cv = hu_array(field(rec, "hu")?, "hu")?;
    let matching = (0..7).filter(|&i| close(hu[i], hu_cv[i])).count();
    if matching != 0 {
        return Err(format!("{name} plus one pixel: {matching} of 7 invariants still match OpenCV's"));
    }
    Ok(())
}
