#!/usr/bin/env bash
# jitter.sh: the realtime loop's wake-up latency beside cyclictest, on the same core, same script.
#
# Usage: bench/jitter.sh [SECONDS=20] [CORE=0]
# Installs rt-tests (cyclictest) with apt-get if it is missing (needs root), builds the release
# binaries, then on CORE, one after the other for SECONDS each:
#   1. cyclictest -m -p 80 -i 1000 -a CORE -t 1 (SCHED_FIFO 80, 1 ms absolute-time loop, memory
#      locked, /dev/cpu_dma_latency held at 0 as cyclictest does), histogram in us;
#   2. the simulator in realtime mode on the same core at the same priority (sim.process from the
#      config, overridden to CORE), with rt-control answering it on the other core; the sim records
#      its own wake-up latency (absolute clock_nanosleep, 1 kHz) in sim_summary.json, and
#      rt-control the latency from the state's stamp to its wake-up in rt_control_summary.json.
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

sed -e "s/^core = 0 .*/core = $core/" -e "s/^core = 1 .*/core = $other/" config/avatar.toml > "$out/avatar.toml"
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
print(f"sim (realtime loop)   p50 {s['p50']:7.1f} us  p99 {s['p99']:7.1f} us  max {s['max']:8.1f} us  ({s['count']} ticks)")
w = r["wakeup_latency_us"]
print(f"rt-control (state to wake-up) p50 {w['p50']:.1f} us  p99 {w['p99']:.1f} us  max {w['max']:.1f} us; cycle compute p50 {r['cycle_compute_us']['p50']:.1f} us  p99 {r['cycle_compute_us']['p99']:.1f} us")
print(f"sim alone             p50 {a['p50']:7.1f} us  p99 {a['p99']:7.1f} us  max {a['max']:8.1f} us  ({a['count']} ticks)")
ratio = s['p99'] / max(c['p99'], 1)
print(f"p99 ratio sim (with rt-control on the other core) / cyclictest: {ratio:.2f} (target <= 1.3)")
print(f"p99 ratio sim alone / cyclictest: {a['p99'] / max(c['p99'], 1):.2f}")
PY
