#!/usr/bin/env bash
# lockstep.sh: how much faster than real time the simulator runs in lockstep with a controller in
# another process (the iceoryx2 round trip each tick: state out, event, command back, event).
#
# Usage: bench/lockstep.sh [SECONDS_OF_SIMULATED_TIME=5] [RUNS=5]
# Builds the release binaries, then RUNS times: starts `sim` (lockstep, the shipped config, so
# SCHED_FIFO on core 0 where permitted) and the `hold_controller` example (joint impedance on both
# arms, SCHED_OTHER), and reads the sim's wall time from its sim_summary.json. Prints each run and
# the median speed-up (simulated time / wall time).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
secs=${1:-5}
runs=${2:-5}
cargo build --release -q -p sim --bins --examples
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
ratios=()
for i in $(seq 1 "$runs"); do
  id="bench-lockstep-$$-$i"
  target/release/sim --run-id "$id" --duration-s "$secs" --out "$out/$i" > "$out/$i.log" &
  sim=$!
  sleep 0.3
  target/release/examples/hold_controller "$id" > /dev/null
  wait "$sim"
  wall=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['wall_time_s'])" "$out/$i/sim_summary.json")
  lost=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['arms'][0]['lost_commands'])" "$out/$i/sim_summary.json")
  ratio=$(python3 -c "print(f'{$secs / $wall:.1f}')")
  echo "run $i: $secs s simulated in $wall s wall: ${ratio}x real time, lost commands $lost"
  ratios+=("$ratio")
done
printf '%s\n' "${ratios[@]}" | sort -n | awk '{a[NR]=$1} END {print "median: " a[int((NR+1)/2)] "x real time"}'
