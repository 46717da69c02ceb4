#!/usr/bin/env bash
# soak.sh: realtime drawings back to back for a given time, as a deployment would run them.
#
# Usage: bench/soak.sh [MINUTES=30] [CAMERA=st] [OUT=target/soak]
# Builds the release binaries, then until MINUTES have passed runs
#   target/release/avatar draw SHAPE --mode realtime --camera CAMERA --out OUT/run-N
# cycling through the four reference shapes and the committed human-speed recordings
# (tests/fixtures/recordings). While each run goes, it samples the resident memory of every process
# of the run once a second from /proc, split into its private part (RssAnon: the heap, stacks; a
# leak shows here) and its shared-memory part (RssShmem: the iceoryx2 segments, which grow as a
# reader first touches their pages, up to their fixed size). At the end it prints, over all runs:
#   - runs, how each ended (metrics.json's outcome.status) and every stop's cause;
#   - commands lost per 10 000 ticks (metrics.json lost_commands over the simulated ticks);
#   - per process (sim, rt-control, planner, tablet-io, avatar): private and shared resident
#     memory at the start and at the end of the soak (first and last sample of that process in the
#     first and last run), and the largest growth of each within one run, from its 5th sample (once
#     the process is ready) to its last, kB.
# Each completed run's folder is removed once its figures are read (the last one is kept), so that
# a 30-minute soak does not fill the disk; a run that did not complete keeps its folder. Exit status 1 if any run did not complete.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
minutes=${1:-30}
camera=${2:-st}
out=${3:-target/soak}
cargo build --release -q --workspace
mkdir -p "$out"
rm -rf "$out"/run-* "$out"/mem.tsv "$out"/runs.tsv
sources=(line square triangle circle)
for f in tests/fixtures/recordings/*.txt; do sources+=("$f"); done
deadline=$(( $(date +%s) + minutes * 60 ))
n=0
while [ "$(date +%s)" -lt "$deadline" ]; do
  src=${sources[$(( n % ${#sources[@]} ))]}
  dir="$out/run-$n"
  target/release/avatar draw "$src" --mode realtime --camera "$camera" --out "$dir" > "$out/last.log" 2>&1 &
  sup=$!
  # Resident memory of the supervisor and its children, once a second, while the run lasts.
  while kill -0 "$sup" 2>/dev/null; do
    for pid in "$sup" $(cat /proc/"$sup"/task/*/children 2>/dev/null); do
      name=$(cat /proc/"$pid"/comm 2>/dev/null) || continue
      rss=$(awk '/^RssAnon/ {a=$2} /^RssShmem/ {s=$2} END {if (a != "") print a "\t" s}' /proc/"$pid"/status 2>/dev/null) || continue
      [ -n "$rss" ] && printf '%s\t%s\t%s\n' "$n" "$name" "$rss" >> "$out/mem.tsv"
    done
    sleep 1
  done
  wait "$sup" || true
  python3 - "$dir" "$n" "$src" >> "$out/runs.tsv" <<'EOF'
import json, sys
d, n, src = sys.argv[1:]
try:
    m = json.load(open(f"{d}/metrics.json"))
    s = json.load(open(f"{d}/sim_summary.json"))
    o = m.get("outcome", {})
    print(f"{n}\t{src}\t{o.get('status', '?')}\t{m.get('lost_commands', 0)}\t{s.get('ticks', 0)}\t{o.get('cause', '')}")
except Exception as e:
    print(f"{n}\t{src}\tno-metrics\t0\t0\t{e}")
EOF
  # Keep the last run and every run that did not complete (its logs say why); drop the rest.
  prev=$(( n - 1 ))
  if [ "$n" -gt 0 ] && grep -q "^$prev	[^	]*	completed	" "$out/runs.tsv"; then rm -rf "$out/run-$prev"; fi
  n=$(( n + 1 ))
done
python3 - "$out" "$minutes" <<'EOF'
import sys, collections
out, minutes = sys.argv[1], sys.argv[2]
runs = [l.rstrip("\n").split("\t") for l in open(f"{out}/runs.tsv")]
status = collections.Counter(r[2] for r in runs)
lost = sum(int(r[3]) for r in runs)
ticks = sum(int(r[4]) for r in runs)
print(f"soak: {len(runs)} realtime runs in {minutes} min: " + ", ".join(f"{k} {v}" for k, v in status.items()))
for r in runs:
    if r[2] != "completed":
        print(f"  run {r[0]} ({r[1]}): {r[2]}: {r[5]}")
print(f"  commands lost: {lost} of {ticks} ticks = {1e4 * lost / max(ticks, 1):.1f} per 10 000")
mem = collections.defaultdict(lambda: collections.defaultdict(list))
for l in open(f"{out}/mem.tsv"):
    n, name, anon, shmem = l.split("\t")
    mem[name][int(n)].append((int(anon), int(shmem)))
for name, by_run in sorted(mem.items()):
    first, last = min(by_run), max(by_run)
    def growth(i):
        return max(v[-1][i] - v[min(4, len(v) - 1)][i] for v in by_run.values())
    print(f"  {name}: private {by_run[first][0][0]} kB at the start, {by_run[last][-1][0]} kB at the end, "
          f"largest growth within a run {growth(0)} kB; shared {by_run[first][0][1]} -> {by_run[last][-1][1]} kB, "
          f"largest growth within a run {growth(1)} kB")
sys.exit(0 if status.get("completed", 0) == len(runs) else 1)
EOF
