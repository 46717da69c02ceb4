#!/usr/bin/env python3
"""A strip of a run's camera frames at 0, 25, 50, 75 and 100 % of the drawing, for the README.

    target/venv/bin/python tools/frame_strip.py OUT.png LABEL=RUN_DIR [LABEL=RUN_DIR ...]

Each RUN_DIR is an `avatar draw` run folder after `avatar export video RUN_DIR` (its camera.mp4)
and with its metrics.json. The drawing runs from `teleoperation_start_s` for `completion_time_s`;
the video's frames are the camera's, one per frame period from the run's start (a lockstep run
skips none: `video.skipped_frames` 0), so the frame shown at a time t is the one at t x fps. Each
row is one run: its label, then its five frames at a third of their size, each with its share of
the drawing. Decoding is OpenCV's (its bundled FFmpeg), a reader no one here wrote.
"""

import json
import sys

import cv2
import numpy as np

SHARES = [0.0, 0.25, 0.5, 0.75, 1.0]
SCALE = 1 / 3
LABEL_W = 150


def frames_at(run_dir):
    m = json.load(open(f"{run_dir}/metrics.json"))
    cap = cv2.VideoCapture(f"{run_dir}/camera.mp4")
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    t0, dur = m["teleoperation_start_s"], m["completion_time_s"]
    want = [min(n - 1, round((t0 + s * dur) * fps)) for s in SHARES]
    out, k = {}, 0
    while len(out) < len(set(want)):
        ok, img = cap.read()
        if not ok:
            raise SystemExit(f"{run_dir}/camera.mp4: ends at frame {k} of {n}, before frame {max(want)}")
        if k in want:
            out[k] = img
        k += 1
    return [out[i] for i in want], m


def main():
    if len(sys.argv) < 3 or any("=" not in a for a in sys.argv[2:]):
        raise SystemExit(__doc__)
    rows = []
    for arg in sys.argv[2:]:
        label, run = arg.split("=", 1)
        frames, m = frames_at(run)
        cells = []
        for share, img in zip(SHARES, frames):
            small = cv2.resize(img, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_AREA)
            cv2.putText(small, f"{share * 100:.0f} %", (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 3)
            cv2.putText(small, f"{share * 100:.0f} %", (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (20, 20, 20), 1)
            cells.append(small)
        h = cells[0].shape[0]
        side = np.full((h, LABEL_W, 3), 255, np.uint8)
        v = m["view"]
        lines = [label, f"sheet {v['sheet_share']['mean'] * 100:.0f} %",
                 f"ink {v['px_per_mm_ink']['mean']:.2f} px/mm", f"legible {v['legible_ink_fraction']['mean'] * 100:.0f} %"]
        for i, t in enumerate(lines):
            cv2.putText(side, t, (6, 30 + 28 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.55 if i else 0.65, (0, 0, 0), 2 if i == 0 else 1)
        gap = np.full((h, 4, 3), 255, np.uint8)
        row = [side]
        for c in cells:
            row += [c, gap]
        rows.append(np.hstack(row[:-1]))
        rows.append(np.full((4, rows[-1].shape[1], 3), 255, np.uint8))
    strip = np.vstack(rows[:-1])
    cv2.imwrite(sys.argv[1], strip)
    print(f"{sys.argv[1]}: {strip.shape[1]} x {strip.shape[0]}, opencv {cv2.__version__}")


if __name__ == "__main__":
    main()
