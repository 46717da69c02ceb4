#!/usr/bin/env bash
# fci.sh: the Franka Control Interface path against the shared-memory path, side by side in one
# run of this script, on this machine.
#
# Usage: bench/fci.sh [RUNS=2] [OUT=target/bench-fci]
# Builds the release binaries, then RUNS times, alternating:
#   avatar draw circle --mode realtime --camera st           both arms over iceoryx2 (the shipped config)
#   the same with [sim] fci = true, [arms.*] robot = "fci"   both arms over FCI on loopback, served
#                                                           by the simulator, driven by rt-control
# and prints per run and path, from sim_summary.json and metrics.json: each arm's round trip (the
# simulator's clock, from a state's send to the arrival of the command answering it; over iceoryx2
# to the command's send stamp, the same CLOCK_MONOTONIC) p50/p99/max, commands lost per 10 000
# (lost / (on time + lost)), late commands, and the drawing's tracking RMS and force RMS.
# Last, if tests/tests/fci.rs has made its venv (franky-control 2.0.0, libfranka 0.21.2), the real
# libfranka's JointMotion against `sim --fci`: its round trip as the simulator measured it.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
runs=${1:-2}
out=${2:-target/bench-fci}
cargo build --release -q --workspace
mkdir -p "$out"
out=$(cd "$out" && pwd)
shm="$out/shm.toml"
fci="$out/fci.toml"
sed -e "s#\"\.\./robot-model#\"$root/robot-model#g" config/avatar.toml > "$shm"
python3 - "$shm" "$fci" <<'EOF'
import sys
s = open(sys.argv[1]).read()
for a, b in [('fci = false ', 'fci = true  '),
             ('robot = "sim"\naddress = "127.0.0.1"', 'robot = "fci"\naddress = "127.0.0.1"'),
             ('robot = "sim"\naddress = "127.0.0.2"', 'robot = "fci"\naddress = "127.0.0.2"')]:
    assert a in s, a
    s = s.replace(a, b, 1)
open(sys.argv[2], 'w').write(s)
EOF
report() {
  python3 - "$1" "$2" <<'EOF'
import json, sys
d, label = sys.argv[1], sys.argv[2]
s = json.load(open(f"{d}/sim_summary.json"))
m = json.load(open(f"{d}/metrics.json"))
for a in s["arms"]:
    r = a["round_trip_us"]
    n = a["commands_on_time"] + a["lost_commands"]
    per = 1e4 * a["lost_commands"] / n if n else float("nan")
    print(f"{label:4s} {a['arm']:8s} {a['transport']:8s} round trip p50 {r['p50']:7.1f} p99 {r['p99']:7.1f} max {r['max']:8.1f} us"
          f" ({r['count']}); lost {a['lost_commands']} = {per:.2f} per 10 000, late {a['commands_late']}; end {a['mode']}")
print(f"{label:4s} drawing: tracking RMS {m['tracking_rms_mm']:.3f} mm, force RMS {m['force_rms_n']:.3f} N,"
      f" ink {100 * m['ink_coverage']:.1f} %, caught-up ticks {s['caught_up_ticks']}")
EOF
}
for i in $(seq 1 "$runs"); do
  for path in shm fci; do
    dir="$out/$path-$i"
    rm -rf "$dir"
    target/release/avatar draw circle --mode realtime --camera st --config "$out/$path.toml" --out "$dir" > "$dir.log" 2>&1 \
      || { echo "run $path-$i failed: $dir.log"; tail -5 "$dir.log"; exit 1; }
    report "$dir" "$path"
  done
done
venv=target/tmp/franky-venv
if [ -x "$venv/bin/python" ]; then
  dir="$out/franky"
  rm -rf "$dir" && mkdir -p "$dir"
  AVATAR_RUN_ID="bench-fci-$$" target/release/sim --config "$shm" --out "$dir" --mode realtime --controller none \
    --fci 127.0.0.1 > "$dir/sim.log" 2>&1 &
  sim=$!
  sleep 1
  "$venv/bin/python" tests/fci/franky_motion.py 127.0.0.1 | tee "$dir/franky.json"
  kill -INT "$sim"
  wait "$sim" || true
  python3 - "$dir" <<'EOF'
import json, sys
a = json.load(open(f"{sys.argv[1]}/sim_summary.json"))["arms"][0]
r = a["round_trip_us"]
print(f"libfranka 0.21.2 (franky JointMotion x2): round trip p50 {r['p50']:.1f} p99 {r['p99']:.1f} max {r['max']:.1f} us ({r['count']}); lost {a['lost_commands']}, late {a['commands_late']}")
EOF
else
  echo "no $venv: run cargo test -p tests --test fci first to compare with the real libfranka"
fi
