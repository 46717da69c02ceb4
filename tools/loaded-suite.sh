#!/usr/bin/env bash
# The suite checked for flakiness: the README's test command (what .ci/run runs) from a clean
# clone of this checkout's HEAD, RUNS times in a row (default 3), with the machine loaded by
# stress-ng on every core at nice 10 the whole time. The first run builds from cold; the later
# ones reuse its target/. Prints each run's exit status, time and test counts; exits non-zero if
# any run failed. Each run's output stays in the printed folder.
#
#     bash tools/loaded-suite.sh [RUNS]
set -euo pipefail
runs=${1:-3}
repo=$(cd "$(dirname "$0")/.." && pwd)
bash "$repo/tools/setup.sh"
work=$(mktemp -d "${TMPDIR:-/tmp}/avatar-loaded.XXXXXX")
git clone -q "$repo" "$work/clone"
echo "loaded suite: $runs runs of $(git -C "$work/clone" log -1 --format='%h %s' | cut -c1-72) in $work"
nice -n 10 stress-ng --cpu 0 --quiet &
stress=$!
trap 'kill "$stress" 2>/dev/null || true; wait "$stress" 2>/dev/null || true' EXIT
any_failed=0
for i in $(seq 1 "$runs"); do
  t0=$(date +%s)
  rc=0
  (cd "$work/clone" && bash tools/setup.sh && cargo test --workspace --no-fail-fast) >"$work/run$i.log" 2>&1 || rc=$?
  [ "$rc" = 0 ] || any_failed=1
  count() { grep -Eo "[0-9]+ $1" "$work/run$i.log" | awk '{s += $1} END {print s + 0}'; }
  t=$(( $(date +%s) - t0 ))
  echo "run $i: exit $rc after $((t / 60)) min $((t % 60)) s: $(count passed) passed, $(count failed) failed, $(count ignored) ignored (log $work/run$i.log)"
done
exit "$any_failed"
