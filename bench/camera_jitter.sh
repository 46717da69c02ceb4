#!/usr/bin/env bash
# camera_jitter.sh: what the camera process costs the torque loop in realtime (issue 10's target:
# rt-control's wake-up p99 against cyclictest no worse with the camera than without).
#
# Usage: bench/camera_jitter.sh [SHAPE=line] [CYCLICTEST_SECONDS=15]
# Installs rt-tests (cyclictest) with apt-get if it is missing (needs root), builds the release
# binaries, then, one after the other: cyclictest on rt-control's core (control.process.core,
# SCHED_FIFO 80, 1 ms, memory locked); `avatar draw SHAPE --mode realtime --no-video`; the same
# with the camera process; cyclictest again. Prints rt-control's wake-up p50/p99/max in each run,
# the ratio of its p99 to the cyclictest p99 (the mean of the two cyclictest runs), and the
# camera's frames, skipped frames and render/encode times. On this non-RT hypervisor only ratios
# within one run of the script mean anything.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
shape=${1:-line}
secs=${2:-15}
if ! command -v cyclictest >/dev/null; then
  echo "installing rt-tests (cyclictest)"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq rt-tests) >/dev/null
fi
cargo build --release -q --workspace
core=$(awk '/^\[control.process\]/{f=1} f&&/^core/{print $3; exit}' config/avatar.toml)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cyclic() {
  cyclictest -m -p 80 -i 1000 -a "$core" -t 1 -D "$secs" -q -h 10000 > "$out/cyclictest-$1.txt"
}
cyclic a
target/release/avatar draw "$shape" --mode realtime --no-video --out "$out/novideo" > "$out/novideo.log" 2>&1
target/release/avatar draw "$shape" --mode realtime --out "$out/video" > "$out/video.log" 2>&1
cyclic b
python3 - "$out" <<'PY'
import json, sys, os
out = sys.argv[1]
def cyclic_p99(path):
    counts = {}
    for line in open(path):
        parts = line.split()
        if not line.startswith('#') and len(parts) >= 2 and parts[0].isdigit():
            counts[int(parts[0])] = int(parts[1])
    total, seen = sum(counts.values()), 0
    for us in sorted(counts):
        seen += counts[us]
        if seen >= 0.99 * total:
            return us
    return 0
c = [cyclic_p99(os.path.join(out, f"cyclictest-{k}.txt")) for k in "ab"]
ref = max(sum(c) / 2, 1)
print(f"cyclictest p99 on rt-control's core: {c[0]} us before, {c[1]} us after")
for run in ["novideo", "video"]:
    r = json.load(open(os.path.join(out, run, "rt_control_summary.json")))
    w = r["wakeup_latency_us"]
    print(f"{run:8s} rt-control wake-up p50 {w['p50']:6.1f} us  p99 {w['p99']:7.1f} us  max {w['max']:8.1f} us  ratio p99/cyclictest {w['p99'] / ref:.2f}")
    cam = os.path.join(out, run, "camera_summary.json")
    if os.path.exists(cam):
        s = json.load(open(cam))
        print(f"         camera {s['frames']} frames, {s['skipped_frames']} skipped, render p50/p99 {s['render_ms']['p50']:.2f}/{s['render_ms']['p99']:.2f} ms, encode p50/p99 {s['encode_ms']['p50']:.2f}/{s['encode_ms']['p99']:.2f} ms, {s['video_kbit_s']:.0f} kbit/s")
    m = json.load(open(os.path.join(out, run, "metrics.json")))
    print(f"         outcome {m['outcome']['status']}, lost commands {m['lost_commands']}, ink coverage {m['ink_coverage']}")
PY
