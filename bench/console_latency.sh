#!/usr/bin/env bash
# console_latency.sh: the operator console's latencies and its video under packet loss (issue 11):
# glass to glass p50/p95 at 0, 1, 3 and 5 % loss on loopback with FEC on and off, the freezes,
# framesDropped, FEC and retransmitted packets, packets lost; pen to robot p50/p99; feedback to
# plot p95. Targets: glass to glass p50 <= 60 ms and p95 <= 100 ms at 0 %; at 3 % no freeze
# longer than 200 ms with FEC and NACK; pen to robot p99 <= 20 ms; feedback to plot p95 <= 50 ms.
#
# Usage (as root: nftables drops the packets):
#   bench/console_latency.sh [SECONDS=20] [LOSSES=0,1,3,5] [FEC=on,off] [SIZE=1280x720] [PLAYOUT=0,0|none]
# PLAYOUT is console.playout_delay_ms (min,max; none: [], the browser's own jitter buffer).
# Installs nftables (and chromium, through tools/setup.sh) if missing, builds the release binaries,
# then runs tests/benches/console.rs: one `avatar console live --mode realtime` per row, about a
# minute each. The table goes to stdout, the rows to target/console-bench.json.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
if [ "$(id -u)" -ne 0 ]; then
  echo "console_latency.sh: needs root (nftables drops the video's packets on loopback)" >&2
  exit 1
fi
if ! command -v nft >/dev/null; then
  echo "installing nftables"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nftables) >/dev/null
fi
bash tools/setup.sh
cargo build --release -q --workspace --bins
cargo bench -q -p tests --bench console -- "${1:-20}" "${2:-0,1,3,5}" "${3:-on,off}" "${4:-1280x720}" "${5:-0,0}"
