#!/usr/bin/env python3
"""Embree (PyPI embreex) against the planner's parry3d occlusion: same triangles, same segments.

Reads the file written by the planner's example (format in planner/examples/export_rays.rs):

    cargo run --release -p planner --example export_rays -- rays.bin --time
    python3 tools/embree_compare.py rays.bin [--core 1] [--write-fixture planner/tests/fixtures/embree_occlusion.json]

bench/embree.sh runs both, on the same core. Needs tools/requirements-embree.txt.

Embree side: per arm configuration one embreex scene (rtcore_scene.EmbreeScene, embreex's default
flags = RTC_SCENE_FLAG_ROBUST, Embree's watertight mode) holding one TriangleMesh with all links'
world-frame f32 triangles. Every segment (from, to) becomes the ray origin = from, direction =
(to - from) / |to - from| (computed in f64 from the f32 endpoints, then rounded to f32), tnear 0,
tfar = |to - from| (f32): blocked = Embree reports the ray occluded.

What is timed (single thread; the script pins itself to --core before numpy and Embree start, so
TBB sizes its pool to that one CPU; the ray queries run in the calling thread anyway):
  * "batch": scene.run(origins, directions, dists=tfar, query='OCCLUDED') on all segments of a
    configuration. embreex's run() is a C loop calling rtcOccluded1 once per ray (no packets or
    streams), so this IS Embree's single-ray occlusion, called from C.
  * "per call": the same, one run() per ray from a Python loop (length-1 arrays). Dominated by the
    interpreter and run()'s per-call set-up (argument checks, output allocation), not by Embree;
    reported because it is the only way embreex offers one ray at a time.
  * "batch, robust=False": the batch path in Embree's default (non-watertight, faster) mode, for
    reference; the agreement check uses the robust scene.
Each timing is the median of --repeats runs per configuration (after one warm-up run, which also
builds the BVH); throughput = all segments / sum over configurations of the medians. The parry
throughputs are read from the export file's header (NaN there if export_rays ran without --time).

Agreement: Embree's answer against parry's segment_blocked and blocked_from for every segment. For
each disagreement the script gives its margin: the smallest distance, in metres, from the segment
to any triangle edge or from either endpoint to any triangle (f64, against the exported f32
triangles). A disagreement with a margin below GRAZING_TOLERANCE_M is a grazing case, decided by
f32 rounding; any other makes the script print DISAGREE and exit 1.

--write-fixture PATH writes FIXTURE_SEGMENTS_PER_CONFIG segments per configuration (all
disagreements first, the rest drawn with numpy's default_rng(FIXTURE_SEED)) with Embree's answer,
the arm's q and a checksum of the posed triangles, as JSON for planner/tests/embree.rs.
"""
import argparse
import importlib.metadata
import json
import math
import os
import statistics
import struct
import sys
import time
from pathlib import Path

GENERATOR = "tools/embree_compare.py"
MAGIC = b"AVEMBRAY"
END_MAGIC = b"AVEMBEND"
FORMAT_VERSION = 1
N_JOINTS = 7
# Same value and reasoning as planner/tests/embree.rs (GRAZING_TOLERANCE_M).
GRAZING_TOLERANCE_M = 1e-6
FIXTURE_SEGMENTS_PER_CONFIG = 5000
FIXTURE_SEED = 20260507
SHOW_DISAGREEMENTS = 20  # the largest margins are printed


class ExportError(Exception):
    """The export file is malformed; the message names the file and the field."""


class Reader:
    """Sequential little-endian reader over the export file's bytes, with named fields."""

    def __init__(self, path, data):
        self.path = path
        self.data = data
        self.offset = 0

    def take(self, n_bytes, field):
        """The next n_bytes bytes, for the field named `field`; ExportError if the file ends first."""
        end = self.offset + n_bytes
        if end > len(self.data):
            raise ExportError(
                f"{self.path}: truncated: field {field} needs {n_bytes} bytes at offset {self.offset}, "
                f"the file has {len(self.data) - self.offset} left (of {len(self.data)})"
            )
        chunk = self.data[self.offset:end]
        self.offset = end
        return chunk

    def u32(self, field):
        """The next little-endian u32."""
        return struct.unpack("<I", self.take(4, field))[0]

    def f64(self, field):
        """The next little-endian f64."""
        return struct.unpack("<d", self.take(8, field))[0]

    def array(self, np, dtype, shape, field):
        """The next prod(shape) values of `dtype` as a read-only numpy array of that shape."""
        count = math.prod(shape)
        a = np.frombuffer(self.take(count * np.dtype(dtype).itemsize, field), dtype=dtype)
        return a.reshape(shape)


def read_export(path, np):
    """The export file as a dict; raises ExportError naming the field on any inconsistency."""
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise ExportError(f"{path}: cannot read: {e}") from e
    r = Reader(path, data)
    magic = r.take(len(MAGIC), "magic")
    if magic != MAGIC:
        raise ExportError(f"{path}: field magic is {magic!r}, expected {MAGIC!r} (not an export_rays file)")
    version = r.u32("version")
    if version != FORMAT_VERSION:
        raise ExportError(f"{path}: field version is {version}, this script reads {FORMAT_VERSION}")
    counts = {}
    for name in ("configs", "triangles", "origins_per_config", "ends_per_origin"):
        counts[name] = r.u32(name)
        if not 0 < counts[name] < 1 << 24:
            raise ExportError(f"{path}: field {name} = {counts[name]} is out of range")
    n_c, n_t, n_o, n_e = (counts[k] for k in ("configs", "triangles", "origins_per_config", "ends_per_origin"))
    graze = r.u32("graze")
    if graze > 1:
        raise ExportError(f"{path}: field graze is {graze}, expected 0 or 1")
    out = {
        "graze": bool(graze),
        "parry_segment_rays_per_s": r.f64("parry_segment_rays_per_s"),
        "parry_grouped_rays_per_s": r.f64("parry_grouped_rays_per_s"),
        "triangle_link": r.array(np, "<u2", (n_t,), "triangle_link"),
        "origins_per_config": n_o,
        "ends_per_origin": n_e,
        "configs": [],
    }
    for c in range(n_c):
        cfg = {
            "q_rad": r.array(np, "<f8", (N_JOINTS,), f"config {c} q_rad"),
            "triangles_w_m": r.array(np, "<f4", (n_t, 3, 3), f"config {c} triangles_w_m"),
            "origins_w_m": r.array(np, "<f4", (n_o, 3), f"config {c} origins_w_m"),
            "ends_w_m": r.array(np, "<f4", (n_o * n_e, 3), f"config {c} ends_w_m"),
            "parry_segment_blocked": r.array(np, "u1", (n_o * n_e,), f"config {c} parry_segment_blocked"),
            "parry_grouped_blocked": r.array(np, "u1", (n_o * n_e,), f"config {c} parry_grouped_blocked"),
        }
        for k in ("q_rad", "triangles_w_m", "origins_w_m", "ends_w_m"):
            if not np.all(np.isfinite(cfg[k])):
                raise ExportError(f"{path}: field config {c} {k} has non-finite values")
        for k in ("parry_segment_blocked", "parry_grouped_blocked"):
            if cfg[k].max(initial=0) > 1:
                raise ExportError(f"{path}: field config {c} {k} holds values other than 0 and 1")
        out["configs"].append(cfg)
    end = r.take(len(END_MAGIC), "end magic")
    if end != END_MAGIC:
        raise ExportError(f"{path}: field end magic is {end!r}, expected {END_MAGIC!r} (counts and data disagree)")
    if r.offset != len(data):
        raise ExportError(f"{path}: {len(data) - r.offset} unexpected bytes after the end magic")
    return out


def rays(np, cfg, n_e):
    """Embree's rays for one configuration: f32 origins, unit directions and tfar, segment order."""
    origins = np.repeat(cfg["origins_w_m"].astype(np.float64), n_e, axis=0)
    d = cfg["ends_w_m"].astype(np.float64) - origins
    length = np.linalg.norm(d, axis=1)
    if np.any(length <= 0.0):
        raise ExportError("a segment has zero length (export_rays never writes one)")
    directions = (d / length[:, None]).astype(np.float32)
    return np.ascontiguousarray(origins, dtype=np.float32), directions, length.astype(np.float32)


def build_scene(np, rtcs, TriangleMesh, triangles, robust):
    """One scene holding all triangles (T, 3, 3) as one f32 triangle mesh; committed on first run()."""
    scene = rtcs.EmbreeScene(robust=robust)
    TriangleMesh(scene, np.ascontiguousarray(triangles, dtype=np.float32))
    return scene


def occluded(scene, o, d, tfar):
    """Embree's answer per ray: True if occluded. run() returns 0 for occluded, -1 otherwise."""
    return scene.run(o, d, dists=tfar, query="OCCLUDED") == 0


def time_batch(scene, o, d, tfar, repeats):
    """Median seconds of one run() over all rays (after a warm-up, which commits the scene)."""
    occluded(scene, o, d, tfar)
    times = []
    for _ in range(repeats):
        t = time.perf_counter_ns()
        scene.run(o, d, dists=tfar, query="OCCLUDED")
        times.append((time.perf_counter_ns() - t) * 1e-9)
    return statistics.median(times)


def time_per_call(np, scene, o, d, tfar, repeats):
    """Median seconds of one run() per ray from Python, and the answers of the last pass."""
    views = [(o[i:i + 1], d[i:i + 1], tfar[i:i + 1]) for i in range(len(o))]
    run = scene.run
    times = []
    answers = np.zeros(len(o), dtype=bool)
    for _ in range(repeats):
        t = time.perf_counter_ns()
        for oi, di, fi in views:
            run(oi, di, dists=fi, query="OCCLUDED")
        times.append((time.perf_counter_ns() - t) * 1e-9)
    for i, (oi, di, fi) in enumerate(views):
        answers[i] = run(oi, di, dists=fi, query="OCCLUDED")[0] == 0
    return statistics.median(times), answers


def segment_edge_distance(np, p, q, a, b):
    """Distance from segment p-q (3,) to each segment a-b (M, 3), m (closest points, clamped)."""
    d1 = q - p
    d2 = b - a
    r = p - a
    aa = d1 @ d1
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = r @ d1
    bb = d2 @ d1
    denom = aa * e - bb * bb
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-300, np.clip((bb * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (bb * s + f) / e
        lo, hi = t < 0.0, t > 1.0
        s = np.where(lo, np.clip(-c / aa, 0.0, 1.0), np.where(hi, np.clip((bb - c) / aa, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm((p + s[:, None] * d1) - (a + t[:, None] * d2), axis=1)


def point_segment_distance(np, p, a, b):
    """Distance from point p (3,) to each segment a-b (M, 3), m."""
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def point_triangle_distance(np, p, tri):
    """Distance from point p (3,) to each triangle (M, 3, 3), m."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    nn = np.linalg.norm(n, axis=1)
    edges = np.minimum.reduce([point_segment_distance(np, p, a, b), point_segment_distance(np, p, b, c),
                               point_segment_distance(np, p, c, a)])
    with np.errstate(divide="ignore", invalid="ignore"):
        n_hat = n / nn[:, None]
        h = np.einsum("ij,ij->i", p - a, n_hat)
        x = p - h[:, None] * n_hat
        inside = ((np.einsum("ij,ij->i", np.cross(b - a, x - a), n) >= 0)
                  & (np.einsum("ij,ij->i", np.cross(c - b, x - b), n) >= 0)
                  & (np.einsum("ij,ij->i", np.cross(a - c, x - c), n) >= 0) & (nn > 0))
    return np.where(inside, np.abs(h), edges)


def margin(np, p, q, tri):
    """(margin m, what, triangle index): the segment's distance to the nearest triangle edge, or an
    endpoint's to the nearest triangle, whichever is smaller. Small = a fragile decision."""
    t64 = tri.astype(np.float64)
    a, b, c = t64[:, 0], t64[:, 1], t64[:, 2]
    edge = np.minimum.reduce([segment_edge_distance(np, p, q, a, b), segment_edge_distance(np, p, q, b, c),
                              segment_edge_distance(np, p, q, c, a)])
    ends = [("edge", edge), ("from", point_triangle_distance(np, p, t64)), ("to", point_triangle_distance(np, q, t64))]
    best = min(((float(v.min()), what, int(v.argmin())) for what, v in ends), key=lambda x: x[0])
    return best


def mrays(n, seconds):
    """Throughput in millions of rays per second."""
    return n / seconds * 1e-6


def fmt(x, digits=9):
    """Shortest-enough decimal for an f32 value: 9 significant digits round-trip any f32."""
    return f"{float(x):.{digits}g}"


def write_fixture(np, path, export, embree_blocked, disagreeing, versions):
    """The committed fixture for planner/tests/embree.rs (one segment per line)."""
    rng = np.random.default_rng(FIXTURE_SEED)
    n_e = export["ends_per_origin"]
    lines = []
    lines.append("{")
    lines.append(f'  "generator": {json.dumps(GENERATOR)},')
    lines.append('  "source": "planner/examples/export_rays.rs, format version 1",')
    lines.append('  "description": "Per drawing-arm configuration: q (rad), the camera origins (world, m) and '
                 'segments [origin index, to x, to y, to z (world, m, f32 values), Embree blocked 0/1]; '
                 'Embree: rtcOccluded1 on a robust scene, tnear 0, tfar = |to - from|. triangles and '
                 'vertex_sum_w_m (sum of every triangle vertex, world, m) check that the arm is posed '
                 'as it was for Embree.",')
    for k, v in versions.items():
        lines.append(f"  {json.dumps(k)}: {json.dumps(v)},")
    lines.append(f'  "grazing_tolerance_m": {GRAZING_TOLERANCE_M!r},')
    lines.append('  "configs": [')
    for c, cfg in enumerate(export["configs"]):
        n = len(cfg["ends_w_m"])
        must = np.flatnonzero(disagreeing[c])[:FIXTURE_SEGMENTS_PER_CONFIG]
        rest = np.setdiff1d(np.arange(n), must)
        more = min(len(rest), FIXTURE_SEGMENTS_PER_CONFIG - len(must))
        pick = np.sort(np.concatenate([must, rng.choice(rest, more, replace=False)]))
        tri = cfg["triangles_w_m"].astype(np.float64)
        vsum = tri.reshape(-1, 3).sum(axis=0)
        lines.append("    {")
        lines.append(f'      "q_rad": [{", ".join(repr(float(x)) for x in cfg["q_rad"])}],')
        lines.append(f'      "triangles": {len(tri)},')
        lines.append(f'      "vertex_sum_w_m": [{", ".join(repr(float(x)) for x in vsum)}],')
        origins = ", ".join(f"[{', '.join(fmt(x) for x in o)}]" for o in cfg["origins_w_m"])
        lines.append(f'      "origins_w_m": [{origins}],')
        lines.append('      "segments": [')
        seg_lines = []
        for i in pick:
            to = cfg["ends_w_m"][i]
            seg_lines.append(f"        [{i // n_e}, {fmt(to[0])}, {fmt(to[1])}, {fmt(to[2])}, {int(embree_blocked[c][i])}]")
        lines.append(",\n".join(seg_lines))
        lines.append("      ]")
        lines.append("    }" + ("," if c + 1 < len(export["configs"]) else ""))
    lines.append("  ]")
    lines.append("}")
    text = "\n".join(lines) + "\n"
    json.loads(text)  # well-formed, or fail here rather than in the Rust test
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(text)
    return len(text)


def main():
    """Reads the export, runs and times Embree, compares, prints the summary, writes the fixture."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("export", help="file written by planner/examples/export_rays.rs")
    ap.add_argument("--core", type=int, default=1, help="CPU to pin to (default 1; -1: leave the affinity alone)")
    ap.add_argument("--repeats", type=int, default=15, help="timed batch runs per configuration (default 15)")
    ap.add_argument("--call-repeats", type=int, default=3, help="timed per-call passes per configuration (default 3)")
    ap.add_argument("--write-fixture", metavar="PATH", help="write the JSON fixture for planner/tests/embree.rs")
    args = ap.parse_args()
    if args.repeats < 1 or args.call_repeats < 1:
        ap.error("--repeats and --call-repeats must be >= 1")

    # Pin before numpy and Embree start threads: TBB sizes its pool from this affinity mask.
    if args.core >= 0:
        try:
            os.sched_setaffinity(0, {args.core})
        except OSError as e:
            sys.exit(f"embree_compare: cannot pin to core {args.core}: {e}")
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        import numpy as np
        from embreex import rtcore as rtc
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh
    except ImportError as e:
        sys.exit(f"embree_compare: {e}; install tools/requirements-embree.txt (bench/embree.sh does)")

    try:
        export = read_export(args.export, np)
    except ExportError as e:
        sys.exit(f"embree_compare: {e}")
    versions = {
        "embree_version": repr(rtc.EmbreeDevice()).split(":")[-1].strip(),
        "embreex_version": importlib.metadata.version("embreex"),
        "numpy_version": np.__version__,
    }
    n_e = export["ends_per_origin"]
    configs = export["configs"]
    n_tri = len(export["triangle_link"])
    n_total = sum(len(c["ends_w_m"]) for c in configs)
    print(f"Embree {versions['embree_version']} via embreex {versions['embreex_version']}, numpy "
          f"{versions['numpy_version']}, Python {sys.version.split()[0]}; affinity {sorted(os.sched_getaffinity(0))}")
    print(f"{args.export}: {len(configs)} configurations, {n_tri} triangles, {n_total} segments"
          + (" (export_rays --graze: a stress test, not the planner's distribution)" if export["graze"] else ""))
    if args.write_fixture and export["graze"]:
        sys.exit(f"embree_compare: {args.export} was written with --graze; the fixture needs the planner's "
                 "distribution (export_rays without --graze)")

    t_batch = t_fast = t_call = 0.0
    embree_blocked, disagreeing = [], []
    worst = []  # (margin m, config, segment, nearest feature, triangle, Embree, segment_blocked, blocked_from)
    fast_differs = call_differs = 0
    threads = None
    for c, cfg in enumerate(configs):
        o, d, tfar = rays(np, cfg, n_e)
        scene = build_scene(np, rtcs, TriangleMesh, cfg["triangles_w_m"], robust=True)
        tb = time_batch(scene, o, d, tfar, args.repeats)
        threads = len(os.listdir("/proc/self/task"))
        hit = occluded(scene, o, d, tfar)
        tc, hit_call = time_per_call(np, scene, o, d, tfar, args.call_repeats)
        call_differs += int(np.count_nonzero(hit_call != hit))
        fast = build_scene(np, rtcs, TriangleMesh, cfg["triangles_w_m"], robust=False)
        tf = time_batch(fast, o, d, tfar, args.repeats)
        fast_differs += int(np.count_nonzero(occluded(fast, o, d, tfar) != hit))
        t_batch, t_call, t_fast = t_batch + tb, t_call + tc, t_fast + tf
        seg = cfg["parry_segment_blocked"].astype(bool)
        grp = cfg["parry_grouped_blocked"].astype(bool)
        bad = (seg != hit) | (grp != hit)
        embree_blocked.append(hit)
        disagreeing.append(bad)
        for i in np.flatnonzero(bad):
            p = cfg["origins_w_m"][i // n_e].astype(np.float64)
            q = cfg["ends_w_m"][i].astype(np.float64)
            m, what, tri = margin(np, p, q, cfg["triangles_w_m"])
            worst.append((m, c, int(i), what, tri, bool(hit[i]), bool(seg[i]), bool(grp[i])))
        print(f"  config {c}: {int(hit.sum())} of {len(hit)} blocked ({100 * hit.mean():.1f} %), "
              f"{int(bad.sum())} disagreements; batch {mrays(len(o), tb):.2f} Mrays/s, per call "
              f"{mrays(len(o), tc):.3f} Mrays/s, batch robust=False {mrays(len(o), tf):.2f} Mrays/s")
    print(f"  threads in this process after the scenes were built: {threads} (TBB sizes its pool from the affinity)")

    worst.sort(reverse=True)
    links = export["triangle_link"]
    real = [w for w in worst if w[0] >= GRAZING_TOLERANCE_M]
    for m, c, i, what, tri, emb, seg, grp in worst[:SHOW_DISAGREEMENTS]:
        print(f"  disagreement config {c} segment {i}: Embree {int(emb)}, parry segment_blocked {int(seg)} / "
              f"blocked_from {int(grp)}; margin {m:.2e} m ({what}, triangle {tri}, link {links[tri]} of "
              "ArmOcclusion::links, distal first)")
    if len(worst) > SHOW_DISAGREEMENTS:
        print(f"  ... and {len(worst) - SHOW_DISAGREEMENTS} more with smaller margins")

    seg_rate = export["parry_segment_rays_per_s"]
    grp_rate = export["parry_grouped_rays_per_s"]
    e_batch, e_call, e_fast = mrays(n_total, t_batch), mrays(n_total, t_call), mrays(n_total, t_fast)
    blocked = sum(int(h.sum()) for h in embree_blocked)
    print()
    print(f"summary: {n_total} segments ({100 * blocked / n_total:.1f} % blocked for Embree), {n_tri} triangles; "
          f"queries in the calling thread, affinity {sorted(os.sched_getaffinity(0))}, {threads} threads; medians")
    print(f"  Embree batch    run(..., query='OCCLUDED'), rtcOccluded1 per ray from C, robust  {e_batch:8.2f} Mrays/s")
    print(f"  Embree batch    same, robust=False (not watertight)                              {e_fast:8.2f} Mrays/s"
          f"   ({fast_differs} answers differ from robust)")
    print(f"  Embree per call one run() per ray from Python (interpreter-bound), robust         {e_call:8.3f} Mrays/s"
          f"   ({call_differs} answers differ from batch)")
    if math.isnan(seg_rate) or math.isnan(grp_rate):
        print("  parry: not timed (run export_rays with --time)")
    else:
        print(f"  parry segment_blocked                                                            "
              f"{seg_rate * 1e-6:8.2f} Mrays/s")
        groups = f"({len(configs) * export['origins_per_config']} origins x {n_e} ends)"
        print(f"  parry prepare_origin + blocked_from {groups:<45}{grp_rate * 1e-6:8.2f} Mrays/s")
        print(f"  ratio Embree batch (robust) / parry segment_blocked: {e_batch / (seg_rate * 1e-6):.2f}; "
              f"/ parry grouped: {e_batch / (grp_rate * 1e-6):.2f}; Embree robust=False / parry grouped: "
              f"{e_fast / (grp_rate * 1e-6):.2f}")
    print(f"  agreement: {n_total - len(worst)} of {n_total} segments agree; {len(worst)} disagreements, "
          f"{len(worst) - len(real)} of them grazing (margin < {GRAZING_TOLERANCE_M:g} m)"
          + (f", largest margin {worst[0][0]:.2e} m" if worst else ""))
    if real:
        print(f"DISAGREE: {len(real)} disagreements with a margin >= {GRAZING_TOLERANCE_M:g} m: the meshes, the poses "
              "or a query is wrong", file=sys.stderr)
        if args.write_fixture:
            print(f"not writing {args.write_fixture}", file=sys.stderr)
        sys.exit(1)
    if args.write_fixture:
        size = write_fixture(np, args.write_fixture, export, embree_blocked, disagreeing, versions)
        print(f"wrote {args.write_fixture} ({size} bytes, {FIXTURE_SEGMENTS_PER_CONFIG} segments per configuration)")


if __name__ == "__main__":
    main()
