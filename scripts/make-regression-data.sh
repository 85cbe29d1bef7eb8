#!/usr/bin/env bash
# Regenerates the regression scan logs (data/scans/) with `rackdet simulate`.
#
#   scripts/make-regression-data.sh [RACKDET_BINARY] [OUT_DIR] [SEED_OFFSET]
#
# RACKDET_BINARY defaults to $RACKDET, else build/rackdet; OUT_DIR to data/scans. Every
# file is deterministic (fixed seeds): rerunning gives the same bytes. SEED_OFFSET (default
# 0) is added to every seed: a fresh set of the same scenes for a held-out check of choices
# made on data/scans (100 gives the set README.md reports as "held out"). SIM_ARGS in the
# environment is passed to every `rackdet simulate` (e.g. SIM_ARGS="--noise-sigma 0.005": the
# same scenes with half the range noise). It prints each command it runs, then the files and
# their total size, and fails above 14 MB.
#
# The set: dock-approach and under-rack for rack-a and rack-b, aisle, clutter-negative and
# look-alike (rack look-alikes, a few real racks among them), each with a SICK TiM571
# (15 Hz) and a Hokuyo UST-10LX (40 Hz); a few hundred scans each (a whole docking
# approach takes ~12 s: 180 TiM571 scans, 480 UST-10LX scans). Default
# noise; ranges in 1 mm steps, written with 4 decimals. In docking/: one continuous
# docking-run per rack and sensor (the staging pose to the lift pose, then 3 s standing
# still; 50 Hz wheel odometry, the sensor 0.25 m ahead of the base), for the tracker. In
# worst/: the forest scene per sensor, for the worst-case cost (scripts/cost.sh --per-scan).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
rackdet="${1:-${RACKDET:-$here/build/rackdet}}"
out="${2:-$here/data/scans}"
offset="${3:-0}"
read -r -a sim_args <<< "${SIM_ARGS:-}"

if [[ ! -x "$rackdet" ]]; then
  echo "make-regression-data: no rackdet binary at $rackdet (build it, or pass its path)" >&2
  exit 1
fi
mkdir -p "$out"
out="$(cd "$out" && pwd)"
rackdet="$(cd "$(dirname "$rackdet")" && pwd)/$(basename "$rackdet")"
# A relative models path: the command line is recorded in each file's header, and the
# files must not depend on where the checkout lives.
cd "$here"

run() {
  echo "+ $*"
  "$@" >/dev/null
}

# scenario rack sensor scans seed file
sim() {
  run "$rackdet" simulate --scenario "$1" --rack "$2" --sensor "$3" --scans "$4" --seed "$(($5 + offset))" \
    --models models --out "$out/$6" "${sim_args[@]}"
}

# rack sensor seed: a docking run, as long as it takes (until 3 s after the arrival)
docking() {
  mkdir -p "$out/docking"
  run "$rackdet" simulate --scenario docking-run --rack "$1" --sensor "$2" --seed "$(($3 + offset))" \
    --models models --out "$out/docking/docking-run-$1-$2.log.gz" "${sim_args[@]}"
}

for rack in rack-a rack-b; do
  sim dock-approach "$rack" tim571  300 11 "dock-approach-$rack-tim571.log.gz"
  sim dock-approach "$rack" ust10lx 480 12 "dock-approach-$rack-ust10lx.log.gz"
  sim under-rack    "$rack" tim571  200 21 "under-rack-$rack-tim571.log.gz"
  sim under-rack    "$rack" ust10lx 200 22 "under-rack-$rack-ust10lx.log.gz"
done
sim aisle            rack-a tim571  300 31 "aisle-tim571.log.gz"
sim aisle            rack-a ust10lx 300 32 "aisle-ust10lx.log.gz"
sim clutter-negative rack-a tim571  300 41 "clutter-negative-tim571.log.gz"
sim clutter-negative rack-a ust10lx 240 42 "clutter-negative-ust10lx.log.gz"
sim look-alike       rack-a tim571  300 61 "look-alike-tim571.log.gz"
sim look-alike       rack-a ust10lx 300 62 "look-alike-ust10lx.log.gz"

docking rack-a tim571  51
docking rack-a ust10lx 52
docking rack-b tim571  53
docking rack-b ust10lx 54

# In worst/: the forest, 'Embedded speed''s worst case for the cost of a scan (a grid of 200
# posts of the racks' leg shapes, racks among them); apart from the regression set's scenes.
mkdir -p "$out/worst"
sim forest rack-a tim571  100 71 "worst/forest-tim571.log.gz"
sim forest rack-a ust10lx 100 72 "worst/forest-ust10lx.log.gz"

ls -l "$out"/*.log.gz "$out"/docking/*.log.gz "$out"/worst/*.log.gz
total=$(cat "$out"/*.log.gz "$out"/docking/*.log.gz "$out"/worst/*.log.gz | wc -c)
echo "total: $total bytes in $out"
if (( total > 14 * 1024 * 1024 )); then
  echo "make-regression-data: the data set is over 14 MB" >&2
  exit 1
fi
