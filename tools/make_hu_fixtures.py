#!/usr/bin/env python3
"""Write the OpenCV reference fixtures for the `study` crate's `hu` module.

Draws a set of binary test images deterministically (fixed numpy seed, OpenCV drawing
functions), saves each as an 8-bit grayscale PNG and records, per image, what OpenCV computes
for it: `cv2.moments(img, binaryImage=True)` (spatial, central and normalised central moments)
and `cv2.HuMoments`; and, for a list of image pairs, the three `cv2.matchShapes` distances
(CONTOURS_MATCH_I1, I2, I3). The Rust test `tests/hu_opencv.rs` reads the PNGs, recomputes
everything and compares.

Notes on OpenCV's semantics that the fixture relies on (checked against OpenCV's
modules/imgproc/src/moments.cpp and matchcontours.cpp, and asserted below at run time):

* `cv2.matchShapes(img_a, img_b, method, 0)` on images calls `moments(img)` *without* the binary
  flag, so pixel values act as weights. Normalised moments are not invariant to a scaling of
  the weights (nu_pq scales by c^(-(p+q)/2)), so a 0/255 image gives different Hu invariants
  from the 0/1 image. We therefore give matchShapes the 0/1 images, which makes its moments
  the binarised ones, and we also recompute the three distances by hand from the recorded Hu
  arrays (`from_hu`) as a cross-check of the formulas.
* The raw moments of a binary image are integers; OpenCV sums them exactly in this fixture's
  size range (all below 2^53), which the script asserts against exact Python integer sums
  (`exact_raw`).

Usage (from anywhere; paths are relative to this script):

    python3 -m venv target/venv && target/venv/bin/pip install -r tools/requirements-study.txt
    target/venv/bin/python tools/make_hu_fixtures.py [--out DIR]

`--out` defaults to `../study/fixtures/hu` relative to this script (the `study` crate's fixtures).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
from pathlib import Path

import cv2
import numpy as np

SEED = 20240917
MOMENT_KEYS = [
    "m00", "m10", "m01", "m20", "m11", "m02", "m30", "m21", "m12", "m03",
    "mu20", "mu11", "mu02", "mu30", "mu21", "mu12", "mu03",
    "nu20", "nu11", "nu02", "nu30", "nu21", "nu12", "nu03",
]
RAW_ORDERS = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3)]
METHODS = {"I1": cv2.CONTOURS_MATCH_I1, "I2": cv2.CONTOURS_MATCH_I2, "I3": cv2.CONTOURS_MATCH_I3}
INK = 255


def polygon(n: int, radius: float, centre: tuple[float, float], angle_deg: float = 0.0,
            star: bool = False) -> np.ndarray:
    """Vertices of a regular n-gon (or n-pointed star, inner radius 0.4 R), as int32 points."""
    pts = []
    k = 2 * n if star else n
    for i in range(k):
        r = radius * (0.4 if star and i % 2 else 1.0)
        a = math.radians(angle_deg) + 2 * math.pi * i / k - math.pi / 2
        pts.append((centre[0] + r * math.cos(a), centre[1] + r * math.sin(a)))
    return np.round(np.array(pts)).astype(np.int32).reshape(-1, 1, 2)


def spiral(centre: tuple[float, float], turns: float, pitch: float, steps: int) -> np.ndarray:
    """Archimedean spiral r = pitch * theta / (2 pi), as int32 polyline points."""
    t = np.linspace(0.0, 2 * math.pi * turns, steps)
    r = pitch * t / (2 * math.pi)
    pts = np.stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)], axis=1)
    return np.round(pts).astype(np.int32).reshape(-1, 1, 2)


def blank(w: int, h: int) -> np.ndarray:
    return np.zeros((h, w), np.uint8)


def make_images(rng: np.random.Generator) -> list[tuple[str, str, np.ndarray]]:
    """(file name, description, image) triples, in a fixed order."""
    out = []

    img = blank(64, 48)
    cv2.polylines(img, [np.array([[12, 8], [44, 8], [44, 40], [12, 40]], np.int32)], True, INK, 1)
    out.append(("square_64x48.png", "square outline, 1 px, smallest image", img))
    square = img

    out.append(("square_rot90_48x64.png", "square_64x48 rotated by 90 degrees (np.rot90, exact)",
                np.ascontiguousarray(np.rot90(square))))

    img = blank(128, 96)
    cv2.polylines(img, [np.array([[24, 16], [88, 16], [88, 80], [24, 80]], np.int32)], True, INK, 2)
    out.append(("square_x2_128x96.png", "square_64x48 scaled by 2, 2 px stroke", img))

    img = blank(200, 150)
    cv2.fillPoly(img, [np.array([[20, 130], [180, 120], [70, 15]], np.int32)], INK)
    out.append(("triangle_filled_200x150.png", "filled scalene triangle", img))

    img = blank(200, 150)
    cv2.polylines(img, [np.array([[20, 130], [180, 120], [70, 15]], np.int32)], True, INK, 3)
    out.append(("triangle_3px_200x150.png", "outline of the same triangle, 3 px", img))

    img = blank(256, 256)
    cv2.polylines(img, [polygon(5, 100, (128, 128), star=True)], True, INK, 2)
    out.append(("star_256.png", "five-pointed star outline, 2 px", img))

    img = blank(400, 400)
    cv2.polylines(img, [polygon(5, 150, (200, 210), angle_deg=30, star=True)], True, INK, 3)
    out.append(("star_rot30_x1.5_400.png", "the star rotated by 30 degrees, scaled 1.5, 3 px", img))

    img = blank(160, 120)
    cv2.circle(img, (80, 60), 45, INK, 1)
    out.append(("circle_1px_160x120.png", "circle r=45, 1 px", img))

    img = blank(160, 120)
    cv2.circle(img, (70, 64), 30, INK, 4)
    out.append(("circle_4px_160x120.png", "circle r=30, 4 px, off-centre", img))

    img = blank(320, 240)
    cv2.polylines(img, [spiral((160, 120), 4.5, 24, 900)], False, INK, 3)
    out.append(("spiral_3px_320x240.png", "Archimedean spiral, 4.5 turns, 3 px", img))

    # The project's canvas: a thin-line drawing on 1680 x 1188.
    img = blank(1680, 1188)
    cv2.polylines(img, [spiral((560, 600), 6, 60, 3000)], False, INK, 1)
    cv2.polylines(img, [polygon(5, 300, (1250, 560), angle_deg=12, star=True)], True, INK, 2)
    walk = np.cumsum(rng.normal(0.0, 9.0, size=(400, 2)), axis=0) + np.array([300.0, 1000.0])
    walk = np.clip(walk, 0, [1679, 1187])
    cv2.polylines(img, [np.round(walk).astype(np.int32).reshape(-1, 1, 2)], False, INK, 1)
    out.append(("canvas_drawing_1680x1188.png", "canvas-size thin-line drawing: spiral, star, random walk", img))

    # Small shape far from the origin: OpenCV's central-moment formula cancels most here.
    img = blank(1680, 1188)
    cv2.polylines(img, [polygon(3, 14, (1601, 1117), angle_deg=7)], True, INK, 1)
    out.append(("canvas_small_far_1680x1188.png", "small triangle near the far corner of the canvas", img))

    out.append(("empty_64x48.png", "empty image (m00 = 0)", blank(64, 48)))

    img = blank(64, 48)
    img[17, 29] = INK
    out.append(("single_pixel_64x48.png", "one pixel at x=29, y=17", img))

    # Ink of varying intensity, as before binarisation: values 1..200 on an irregular blob.
    img = blank(100, 80)
    mask = blank(100, 80)
    cv2.ellipse(mask, (45, 40), (30, 18), 25, 0, 360, 1, -1)
    cv2.line(mask, (60, 10), (95, 70), 1, 2)
    values = rng.integers(1, 201, size=mask.shape, dtype=np.uint8)
    img = np.where(mask > 0, values, 0).astype(np.uint8)
    out.append(("graylevels_1to200_100x80.png", "blob with values 1..200 (tests binarisation)", img))

    # An irregular random blob (no symmetry at all).
    img = blank(90, 70)
    pts = rng.integers([5, 5], [85, 65], size=(9, 2)).astype(np.int32)
    cv2.fillPoly(img, [cv2.convexHull(pts)], INK)
    cv2.line(img, (10, 60), (80, 8), INK, 4)
    out.append(("blob_90x70.png", "random convex hull plus a 4 px bar", img))

    return out


PAIRS = [
    ("square_64x48.png", "square_rot90_48x64.png"),
    ("square_64x48.png", "square_x2_128x96.png"),
    ("triangle_filled_200x150.png", "triangle_3px_200x150.png"),
    ("star_256.png", "star_rot30_x1.5_400.png"),
    ("circle_1px_160x120.png", "circle_4px_160x120.png"),
    ("square_64x48.png", "circle_1px_160x120.png"),
    ("star_256.png", "canvas_drawing_1680x1188.png"),
    ("spiral_3px_320x240.png", "canvas_drawing_1680x1188.png"),
    ("canvas_small_far_1680x1188.png", "triangle_filled_200x150.png"),
    ("graylevels_1to200_100x80.png", "blob_90x70.png"),
    ("blob_90x70.png", "blob_90x70.png"),
    ("blob_90x70.png", "spiral_3px_320x240.png"),
    ("empty_64x48.png", "empty_64x48.png"),
    ("empty_64x48.png", "square_64x48.png"),
    ("single_pixel_64x48.png", "empty_64x48.png"),
    ("single_pixel_64x48.png", "star_256.png"),
]


def exact_raw(img: np.ndarray) -> dict[str, int]:
    ys, xs = np.nonzero(img)
    xs = [int(v) for v in xs]
    ys = [int(v) for v in ys]
    return {f"m{p}{q}": sum(x**p * y**q for x, y in zip(xs, ys)) for p, q in RAW_ORDERS}


def match_from_hu(ha: list[float], hb: list[float], method: str) -> float:
    """matchcontours.cpp, transcribed: skip unless both |h| > 1e-5; DBL_MAX if only one is all-zero."""
    eps = 1.0e-5
    result = 0.0
    any_a = any(abs(v) > 0 for v in ha)
    any_b = any(abs(v) > 0 for v in hb)
    for a, b in zip(ha, hb):
        ama, amb = abs(a), abs(b)
        sma = (a > 0) - (a < 0)
        smb = (b > 0) - (b < 0)
        if ama > eps and amb > eps:
            la = sma * math.log10(ama)
            lb = smb * math.log10(amb)
            if method == "I1":
                result += abs(-1.0 / la + 1.0 / lb)
            elif method == "I2":
                result += abs(-la + lb)
            else:
                result = max(result, abs((la - lb) / la))
    if any_a != any_b:
        result = sys.float_info.max
    return result


def main() -> None:
    here = Path(__file__).resolve().parent
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=here.parent / "study" / "fixtures" / "hu",
                        help="output directory (default: ../study/fixtures/hu relative to this script)")
    args = parser.parse_args()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    rng = np.random.default_rng(SEED)
    images = make_images(rng)
    binary = {}
    records = []
    for name, description, img in images:
        assert img.dtype == np.uint8 and img.ndim == 2
        ok = cv2.imwrite(str(out / name), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        assert ok, name
        back = cv2.imread(str(out / name), cv2.IMREAD_UNCHANGED)
        assert back is not None and back.dtype == np.uint8 and np.array_equal(back, img), name

        m = cv2.moments(img, binaryImage=True)
        raw = exact_raw(img)
        for key, value in raw.items():
            assert m[key] == float(value), (name, key, m[key], value)
        hu = cv2.HuMoments(m).ravel()
        bin01 = (img > 0).astype(np.uint8)
        # What matchShapes computes for this image: the non-binary moments of the 0/1 image.
        # They equal the binary moments in exact arithmetic, but OpenCV routes non-binary 8-bit
        # images to another implementation (IPP's ippiMoments64f_8u_C1R in the PyPI wheels),
        # which rounds differently, so record its Hu invariants too.
        hu_nonbinary = cv2.HuMoments(cv2.moments(bin01)).ravel()
        binary[name] = bin01
        records.append({
            "file": name,
            "description": description,
            "width": int(img.shape[1]),
            "height": int(img.shape[0]),
            "exact_raw": raw,
            "moments": {k: float(m[k]) for k in MOMENT_KEYS},
            "hu": [float(v) for v in hu],
            "hu_nonbinary_path": [float(v) for v in hu_nonbinary],
        })

    hu_by_name = {r["file"]: r["hu"] for r in records}
    hu_nb_by_name = {r["file"]: r["hu_nonbinary_path"] for r in records}
    pairs = []
    for a, b in PAIRS:
        opencv = {k: float(cv2.matchShapes(binary[a], binary[b], v, 0.0)) for k, v in METHODS.items()}
        from_hu = {k: match_from_hu(hu_by_name[a], hu_by_name[b], k) for k in METHODS}
        # The transcription of matchcontours.cpp reproduces cv2.matchShapes exactly when fed the
        # same (non-binary path) Hu invariants.
        for k in METHODS:
            assert match_from_hu(hu_nb_by_name[a], hu_nb_by_name[b], k) == opencv[k], (a, b, k)
        pairs.append({"a": a, "b": b, "opencv": opencv, "from_hu": from_hu})

    doc = {
        "generator": "tools/make_hu_fixtures.py",
        "seed": SEED,
        "opencv_version": cv2.__version__,
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "moments_call": "cv2.moments(img, binaryImage=True)",
        "match_shapes_call": "cv2.matchShapes((img > 0).astype(np.uint8), ..., method, 0.0)",
        "notes": [
            "moments/hu: cv2.moments(img, binaryImage=True) and cv2.HuMoments of it (tiled integer sums, "
            "then completeMomentState in double).",
            "hu_nonbinary_path: cv2.HuMoments(cv2.moments((img > 0).astype(np.uint8))), the moments that "
            "cv2.matchShapes computes for an image; OpenCV sends non-binary 8-bit images to IPP, which "
            "rounds differently (relative differences around 1e-11).",
            "pairs.opencv: cv2.matchShapes on the 0/1 images; pairs.from_hu: the same formulas "
            "(matchcontours.cpp) applied by hand to the binary-path Hu invariants `hu`.",
        ],
        "images": records,
        "pairs": pairs,
    }
    with open(out / "opencv.json", "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1, allow_nan=False)
        f.write("\n")
    total = sum(p.stat().st_size for p in out.iterdir() if p.is_file())
    print(f"wrote {len(records)} images, {len(pairs)} pairs, {total} bytes to {out}")


if __name__ == "__main__":
    main()
