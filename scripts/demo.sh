#!/usr/bin/env bash
# README's first command: sets up (apt-get, host only), builds, and runs rackdet on a bundled
# recorded docking approach:
#   1. `rackdet replay`: the rack poses of every scan as JSON Lines (out/demo/poses.jsonl);
#   2. `rackdet render`: pictures of the approach with truth and detections (out/demo/*.svg);
#   3. `rackdetd` replaying the same recording as if live, its poses streamed over the UNIX
#      socket to `rackdet listen`, then stopped cleanly with SIGTERM.
#
#   scripts/demo.sh [--no-deps]
set -euo pipefail
cd "$(dirname "$0")/.."

[[ "${1:-}" == "--no-deps" ]] || bash scripts/install-deps.sh --host
cmake --preset host-release >/dev/null
cmake --build --preset host-release -j"$(nproc)" --target rackdet rackdetd

bin=build/host-release
log=data/scans/dock-approach-rack-a-tim571.log.gz
out=out/demo
mkdir -p "$out"

echo "=== the recording"
"$bin/rackdet" info "$log"

echo "=== rackdet replay: one JSON object per scan (first three shown)"
"$bin/rackdet" replay "$log" > "$out/poses.jsonl"
head -n 3 "$out/poses.jsonl"
echo "... $(wc -l < "$out/poses.jsonl") scans in $out/poses.jsonl"

echo "=== rackdet render: every 20th scan of the approach"
"$bin/rackdet" render "$log" --all-dir "$out" --every 20 --detect

echo "=== rackdetd: the same recording as if live, streamed to rackdet listen"
sock="$(mktemp -u /tmp/rackdetd-demo.XXXXXX.sock)"
"$bin/rackdetd" --config config/rackdetd.toml --input "replay:$log?rate=2" --socket "$sock" &
daemon=$!
trap 'kill -TERM $daemon 2>/dev/null || true' EXIT
for _ in $(seq 50); do [[ -S "$sock" ]] && break; sleep 0.1; done
"$bin/rackdet" listen --socket "$sock" --count 15
kill -TERM "$daemon"
wait "$daemon" && echo "rackdetd stopped cleanly (exit 0)"
trap - EXIT
echo "=== pictures: $out/scan_*.svg"
