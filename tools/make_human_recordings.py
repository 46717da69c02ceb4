#!/usr/bin/env python3
"""Writes the committed human-speed tablet recordings (tests/fixtures/recordings/*.txt).

Each is a 200 Hz `avatar tablet recording v1` (the rate of a Wacom pen) of strokes at a person's
speed, not the reference shapes' 3 cm/s (REFERENCE.md section 13: handwriting peaks around
10-20 cm/s, fast sketching and scribbles go past 30 cm/s with reversals several times a second).
Strokes between via points follow minimum-jerk profiles (Flash and Hogan 1985), the usual model of
a person's point-to-point hand movement, so each stroke's speed is bell-shaped; the peak speed
named in a file's header is that of its fastest stroke. A "sharp corner" joins two strokes with no
slow-down, harder than a person draws it.

Tablet coordinates: x in [0, 1] along the tablet's width (the paper's 0.42 m long edge), y in
[0, 1] along its height (0.297 m). Buttons: 2 = in range (hovering), 3 = in range and touching.

Run: python3 tools/make_human_recordings.py  (no dependencies beyond Python 3)
"""

import math
import os
import random

RATE_HZ = 200.0
W, H = 0.42, 0.297  # the paper the tablet maps onto, m
OUT = os.path.join(os.path.dirname(__file__), "..", "tests", "fixtures", "recordings")


def min_jerk(s):
    return 10 * s**3 - 15 * s**4 + 6 * s**5


class Rec:
    def __init__(self, name, note):
        self.name, self.note = name, note
        self.samples = []  # (t, x_m, y_m, pressure, down)
        self.t = 0.0
        self.pos = (0.5 * W, 0.5 * H)
        self.peak = 0.0

    def _emit(self, x, y, p, down):
        self.samples.append((self.t, x, y, p, down))
        self.t += 1.0 / RATE_HZ

    def hover(self, seconds, to=None):
        """Pen in range, up; moves to `to` (m) with a minimum-jerk profile if given."""
        start = self.pos
        end = to or start
        n = max(1, int(round(seconds * RATE_HZ)))
        for k in range(n):
            s = min_jerk(k / n)
            self._emit(start[0] + s * (end[0] - start[0]), start[1] + s * (end[1] - start[1]), 0.0, False)
        self.pos = end

    def stroke(self, to, peak_m_s, pressure=0.5):
        """Pen down, a minimum-jerk stroke from here to `to` (m) peaking at `peak_m_s`."""
        d = math.dist(self.pos, to)
        duration = max(1.875 * d / peak_m_s, 1.0 / RATE_HZ)
        n = max(1, int(round(duration * RATE_HZ)))
        start = self.pos
        for k in range(n):
            s = min_jerk(k / n)
            self._emit(start[0] + s * (to[0] - start[0]), start[1] + s * (to[1] - start[1]), pressure, True)
        self.pos = to
        self.peak = max(self.peak, 1.875 * d / (n / RATE_HZ))

    def press(self, seconds, pressure=0.5):
        n = max(1, int(round(seconds * RATE_HZ)))
        for _ in range(n):
            self._emit(self.pos[0], self.pos[1], pressure, True)

    def path(self, points_fn, duration, pressure_fn=lambda s: 0.5):
        """Pen down along a parametric path `points_fn(s)`, s in [0, 1], over `duration` s."""
        n = int(round(duration * RATE_HZ))
        prev = None
        for k in range(n + 1):
            s = k / n
            x, y = points_fn(s)
            if prev is not None:
                self.peak = max(self.peak, math.dist(prev, (x, y)) * RATE_HZ)
            prev = (x, y)
            self._emit(x, y, pressure_fn(s), True)
        self.pos = prev

    def write(self):
        os.makedirs(OUT, exist_ok=True)
        path = os.path.join(OUT, self.name + ".txt")
        with open(path, "w") as f:
            f.write("# avatar tablet recording v1\n")
            f.write(f"# {self.name}: {self.note}\n")
            f.write(f"# peak pen speed {self.peak:.3f} m/s; written by tools/make_human_recordings.py\n")
            f.write("# t_s x y pressure altitude_rad azimuth_rad buttons\n")
            for t, x, y, p, down in self.samples:
                f.write(f"{t:.3f} {x / W:.5f} {y / H:.5f} {p:.3f} 1.3000 0.5000 {3 if down else 2}\n")
        print(f"{path}: {len(self.samples)} samples, {self.t:.2f} s, peak {self.peak:.3f} m/s")


def zigzag(name, peak, n=8, amp=0.06, pitch=0.012):
    r = Rec(name, f"{n} zig-zag strokes of {amp * 100:.0f} cm, sharp reversals, minimum-jerk strokes")
    x0, y0 = 0.12, 0.09
    r.hover(0.5)
    r.hover(0.3, (x0, y0))
    for i in range(n):
        r.stroke((x0 + pitch * (i + 1), y0 + (amp if i % 2 == 0 else 0.0)), peak)
    r.hover(0.3, (r.pos[0] + 0.02, r.pos[1] + 0.02))
    r.hover(0.5)
    return r


def zigzag_sharp(name, speed, n=8, amp=0.06, pitch=0.012):
    """Constant speed with instant reversals: no human slows down this little."""
    r = Rec(name, f"{n} zig-zag strokes at a constant {speed} m/s with instant reversals (sharp corners)")
    x0, y0 = 0.12, 0.09
    r.hover(0.5)
    r.hover(0.3, (x0, y0))
    pts = [(x0 + pitch * i, y0 + (amp if i % 2 else 0.0)) for i in range(n + 1)]
    seg = [math.dist(pts[i], pts[i + 1]) for i in range(n)]
    total = sum(seg)

    def at(s):
        d = s * total
        for i in range(n):
            if d <= seg[i] or i == n - 1:
                f = min(d / seg[i], 1.0)
                return (pts[i][0] + f * (pts[i + 1][0] - pts[i][0]), pts[i][1] + f * (pts[i + 1][1] - pts[i][1]))
            d -= seg[i]
        return pts[-1]

    r.path(at, total / speed)
    r.hover(0.5)
    return r


def scribble(name, seed=3):
    rnd = random.Random(seed)
    r = Rec(name, "a dense scribble: 24 minimum-jerk strokes of 2-7 cm in random directions, no pen lift")
    c = (0.5 * W, 0.5 * H)
    r.hover(0.5)
    r.hover(0.3, c)
    for _ in range(24):
        a = rnd.uniform(0, 2 * math.pi)
        d = rnd.uniform(0.02, 0.07)
        to = (min(max(r.pos[0] + d * math.cos(a), c[0] - 0.08), c[0] + 0.08),
              min(max(r.pos[1] + d * math.sin(a), c[1] - 0.06), c[1] + 0.06))
        r.stroke(to, rnd.uniform(0.25, 0.45))
    r.hover(0.5)
    return r


def corners(name, peak=0.2):
    r = Rec(name, "a five-pointed star drawn in one stroke: ten sharp corners, 0.2 m/s strokes")
    c = (0.5 * W, 0.5 * H)
    pts = [(c[0] + 0.06 * math.sin(2 * math.pi * k * 2 / 5), c[1] + 0.06 * math.cos(2 * math.pi * k * 2 / 5))
           for k in range(6)]
    r.hover(0.5)
    r.hover(0.3, pts[0])
    for p in pts[1:]:
        r.stroke(p, peak)
    r.hover(0.5)
    return r


def taps(name):
    r = Rec(name, "twelve quick taps (pen down 60 ms each), 3 cm apart, hovering quickly between them")
    r.hover(0.5)
    r.hover(0.3, (0.12, 0.10))
    for i in range(12):
        r.press(0.06)
        r.hover(0.15, (0.12 + 0.03 * ((i + 1) % 6), 0.10 + 0.04 * ((i + 1) // 6)))
    r.hover(0.5)
    return r


def long_hold(name):
    r = Rec(name, "the pen pressed still for 3 s, then a 6 cm stroke at 0.15 m/s, then held again 2 s")
    r.hover(0.5)
    r.hover(0.3, (0.15, 0.12))
    r.press(3.0, pressure=0.7)
    r.stroke((0.21, 0.12), 0.15)
    r.press(2.0, pressure=0.3)
    r.hover(0.5)
    return r


def signature(name, duration=2.0):
    r = Rec(name, "a fast signature-like stroke: loops and reversals from a sum of sinusoids, 2 s")
    c = (0.5 * W, 0.5 * H)

    def at(s):
        t = s * duration
        x = c[0] - 0.08 + 0.16 * s + 0.012 * math.sin(2 * math.pi * 3.1 * t) + 0.006 * math.sin(2 * math.pi * 5.3 * t)
        y = c[1] + 0.02 * math.sin(2 * math.pi * 2.4 * t + 0.5) + 0.008 * math.cos(2 * math.pi * 4.7 * t)
        return (x, y)

    r.hover(0.5)
    r.hover(0.3, at(0.0))
    r.path(at, duration, pressure_fn=lambda s: 0.35 + 0.3 * math.sin(math.pi * s))
    r.hover(0.5)
    return r


def fast_circle(name, diameter=0.12, duration=1.2):
    r = Rec(name, f"a circle of {diameter * 100:.0f} cm in {duration} s, constant speed")
    c = (0.5 * W, 0.5 * H)

    def at(s):
        a = 2 * math.pi * s
        return (c[0] + 0.5 * diameter * math.cos(a), c[1] + 0.5 * diameter * math.sin(a))

    r.hover(0.5)
    r.hover(0.3, at(0.0))
    r.path(at, duration)
    r.hover(0.5)
    return r


def fast_line(name, length=0.084, speed=0.28):
    r = Rec(name, f"a straight {length * 100:.1f} cm stroke at a constant {speed} m/s")
    a = (0.5 * W - 0.5 * length, 0.5 * H)
    r.hover(0.5)
    r.hover(0.3, a)
    r.path(lambda s: (a[0] + s * length, a[1]), length / speed)
    r.hover(0.5)
    return r


if __name__ == "__main__":
    for rec in [
        zigzag("zigzag_0_3", 0.3),
        zigzag("zigzag_0_5", 0.5),
        zigzag_sharp("zigzag_sharp_0_3", 0.3),
        scribble("scribble"),
        corners("star_corners"),
        taps("quick_taps"),
        long_hold("long_hold"),
        signature("signature"),
        fast_circle("circle_fast"),
        fast_line("line_fast"),
    ]:
        rec.write()
