#!/usr/bin/env bash
# embree.sh: the planner's parry3d occlusion beside Embree (PyPI embreex), same meshes, same
# segments, same core, one run.
#
# The question it answers: how fast is our occlusion query (planner::ArmOcclusion, one parry3d
# TriMesh + BVH per link) against a production ray tracer's single-ray occlusion, and do the two
# agree? planner/examples/export_rays.rs poses the drawing arm in 4 configurations (the bench's
# occluded scene, pen on the paper centre, and 3 more pen positions on the paper), draws 64 camera
# positions around the camera arm's start pose and 1024 ends per camera (the 32 x 32 canvas grid,
# every 4th replaced by a point within 2 cm of an arm vertex): 65 536 segments, ~31 % blocked.
# It times parry on them (segment_blocked per segment, and prepare_origin + blocked_from grouped
# by camera as the planner does) and writes triangles, segments, answers and throughputs to
# target/embree-bench/rays.bin. tools/embree_compare.py builds one Embree scene per configuration
# from the same world-frame f32 triangles, times rtcOccluded1 on every segment, checks agreement
# and prints the summary: Embree and parry Mrays/s and their ratios.
#
# Usage:   bench/embree.sh [ARGS FOR tools/embree_compare.py]   (from any directory)
#          e.g. bench/embree.sh --write-fixture planner/tests/fixtures/embree_occlusion.json
#          regenerates the fixture of planner/tests/embree.rs (only when meshes or scene change).
# Needs:   cargo; python3 (3.11: the pinned wheels) with venv; network access to PyPI the first
#          time (tools/requirements-embree.txt into target/embree-venv, reused afterwards; the
#          requirements are installed again only when that file changes).
# Cost:    ~5 s the first time (venv, two wheels of 15 MB), an incremental build of planner's
#          examples, then ~6 s of parry timing and ~3 s of Embree timing, both on core 1.
#
# Single thread on both sides: each program runs under taskset -c $core, and pins itself there too
# (avatar_core::bench::pin; os.sched_setaffinity before numpy and Embree load). Embree's TBB pool
# sizes itself from that affinity mask (the script prints the process's thread count: 1), and the
# ray queries run in the calling thread anyway. Times are medians (parry: 15 batches of ~40 ms per
# configuration; Embree: 15 runs per configuration); throughput = segments / sum of the medians.
# The machine is shared: with a load average above ~1 rerun before quoting numbers.
#
# What "Embree batch" and "Embree per call" mean: embreex's scene.run(..., query='OCCLUDED') is a
# C loop calling rtcOccluded1 once per ray (no packets or streams), so "batch" is Embree's
# single-ray occlusion called from C, the number to compare; "per call" is one run() per ray from
# a Python loop and measures the interpreter, not Embree.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
core=1
if (( $(nproc --all) < 2 )); then
  core=0
fi
out="$repo/target/embree-bench"
venv="$repo/target/embree-venv"
requirements="$repo/tools/requirements-embree.txt"
python="${PYTHON:-python3}"
pin=()
if command -v taskset >/dev/null; then
  pin=(taskset -c "$core")
else
  echo "taskset not found: relying on the programs' own pinning to core $core"
fi
mkdir -p "$out"

if [[ ! -x "$venv/bin/python" ]]; then
  echo "creating $venv"
  "$python" -m venv "$venv"
fi
if ! cmp -s "$requirements" "$venv/requirements-embree.txt"; then
  echo "installing $(grep -v '^#' "$requirements" | tr '\n' ' ')into $venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check --only-binary=:all: -r "$requirements"
  cp "$requirements" "$venv/requirements-embree.txt"
fi

nice -n 10 cargo build --release --quiet -p planner --examples
cpu=$(grep -m1 '^model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')
echo "machine: $cpu, $(nproc --all) CPUs, Linux $(uname -r); load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "== parry (planner::ArmOcclusion), core $core"
"${pin[@]}" target/release/examples/export_rays "$out/rays.bin" --time
echo
echo "== Embree (embreex), core $core"
OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 "${pin[@]}" "$venv/bin/python" tools/embree_compare.py "$out/rays.bin" \
  --core "$core" "$@"
