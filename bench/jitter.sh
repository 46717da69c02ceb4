#!/usr/bin/env bash
# jitter.sh: the realtime loop's wake-up latency beside cyclictest, on the same core, same script.
#
# Usage: bench/jitter.sh [SECONDS=20] [CORE=0]
# Installs rt-tests (cyclictest) with apt-get if it is missing (needs root), builds the release
# binaries, then on CORE, one after the other for SECONDS each:
#   1. cyclictest -m -p 80 -i 1000 -a CORE -t 1 (SCHED_FIFO 80, 1 ms absolute-time loop, memory
#      locked, /dev/cpu_dma_latency held at 0 as cyclictest does), histogram in us;
#   2. the stack in realtime mode: rt-control (the torque loop) on CORE at its configured priority,
#      the simulator on the other core. The simulator wakes on absolute clock_nanosleep deadlines
#      at 1 kHz and records how late it woke (sim_summary.json); rt-control, paced by the robot as
#      libfranka's callback is, sleeps until each state arrives and records how long after the
#      state was sent it woke (rt_control_summary.json): the wake-up on CORE that the loop's one
#      period budget depends on;
#   3. the simulator alone on the same core (no controller, the other core idle as it was for
#      cyclictest).
# Prints p50/p99/max of each and the ratios of the p99s to cyclictest's (issue 3's target: <= 1.3).
# On a hypervisor with a non-RT kernel both see multi-millisecond spikes; only the ratio means
# anything, and only within one run of this script.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
secs=${1:-20}
core=${2:-0}
other=$(( core == 0 ? 1 : 0 ))
if ! command -v cyclictest >/dev/null; then
  echo "installing rt-tests (cyclictest)"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq rt-tests) >/dev/null
fi
cargo build --release -q --workspace
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

cyclictest -m -p 80 -i 1000 -a "$core" -t 1 -D "$secs" -q -h 10000 > "$out/cyclictest.txt"
python3 - "$out/cyclictest.txt" > "$out/cyclic.json" <<'PY'
import json, sys
counts = {}
for line in open(sys.argv[1]):
    if line.startswith('#') or not line.strip():
        continue
    parts = line.split()
    if len(parts) >= 2 and parts[0].isdigit():
        counts[int(parts[0])] = int(parts[1])
total = sum(counts.values())
def pct(p):
    seen = 0
    for us in sorted(counts):
        seen += counts[us]
        if seen >= p * total:
            return us
    return max(counts) if counts else 0
mx = max((us for us, n in counts.items() if n), default=0)
for line in open(sys.argv[1]):
    if line.startswith('# Max Latencies'):
        mx = max(mx, int(line.split()[-1]))
print(json.dumps({"p50": pct(0.5), "p99": pct(0.99), "max": mx, "count": total}))
PY

# sim.process.core is the first "core = 0", control.process.core the "core = 1  # the torque loop".
sed -e "s/^core = 0 .*/core = $other/" -e "s/^core = 1 .*torque loop.*/core = $core/" config/avatar.toml > "$out/avatar.toml"
sed -i "s|\"../robot-model|\"$root/robot-model|" "$out/avatar.toml"
id="jitter-$$"
AVATAR_RUN_ID=$id target/release/sim --config "$out/avatar.toml" --mode realtime --duration-s "$secs" --out "$out/run" > "$out/sim.log" &
sim=$!
sleep 0.2
AVATAR_RUN_ID=$id target/release/rt-control --config "$out/avatar.toml" --mode realtime --out "$out/run" > "$out/rt.log" 2>&1 &
rtc=$!
wait "$sim"
kill -TERM "$rtc" 2>/dev/null || true
wait "$rtc" 2>/dev/null || true
head -1 "$out/sim.log"
# 3. the simulator alone (no controller: the other core idle, as it was for cyclictest).
AVATAR_RUN_ID="$id-alone" target/release/sim --config "$out/avatar.toml" --mode realtime --duration-s "$secs" \
  --controller none --out "$out/alone" > /dev/null
python3 - "$out/cyclic.json" "$out/run/sim_summary.json" "$out/run/rt_control_summary.json" "$out/alone/sim_summary.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
s = json.load(open(sys.argv[2]))["wakeup_latency_us"]
r = json.load(open(sys.argv[3]))
a = json.load(open(sys.argv[4]))["wakeup_latency_us"]
print(f"cyclictest            p50 {c['p50']:7.1f} us  p99 {c['p99']:7.1f} us  max {c['max']:8.1f} us  ({c['count']} loops)")
w = r["wakeup_latency_us"]
print(f"rt-control loop       p50 {w['p50']:7.1f} us  p99 {w['p99']:7.1f} us  max {w['max']:8.1f} us  (cycle compute p50 {r['cycle_compute_us']['p50']:.1f} us, p99 {r['cycle_compute_us']['p99']:.1f} us)")
print(f"sim (other core)      p50 {s['p50']:7.1f} us  p99 {s['p99']:7.1f} us  max {s['max']:8.1f} us  ({s['count']} ticks)")
print(f"sim alone (other core) p50 {a['p50']:6.1f} us  p99 {a['p99']:7.1f} us  max {a['max']:8.1f} us")
ratio = w['p99'] / max(c['p99'], 1)
print(f"p99 ratio rt-control loop / cyclictest, same core: {ratio:.2f} (target <= 1.3)")
PY
