#!/usr/bin/env bash
# The test command README.md gives: installs the dependencies (unless --no-deps), builds and
# runs the whole suite for the host, checks that Detect allocates nothing in steady state
# (scripts/cost.sh under valgrind), then cross-builds for the i.MX6Q (armhf) and runs the
# same suite under qemu-arm-static; regresses the ARM build's replay of data/scans against the
# host's (rackdet regress); builds and checks the Debian packages and the installed CMake
# package; runs the suite under the sanitizers and every fuzz target for a bounded time.
# Exits non-zero if anything fails.
set -euo pipefail
cd "$(dirname "$0")/.."

deps=1
for a in "$@"; do [[ "$a" == "--no-deps" ]] && deps=0; done
[[ $deps -eq 1 ]] && bash scripts/install-deps.sh

jobs=$(nproc)
for preset in host-release armhf; do
  echo "=== ${preset}: configure and build"
  cmake --preset "$preset" >/dev/null
  cmake --build --preset "$preset" -j"$jobs"
  echo "=== ${preset}: tests"
  ctest --preset "$preset" -j"$jobs"
done

# Detector::Detect allocates nothing in steady state (after 10 scans): a count by valgrind's
# DHAT, not a time, so it is stable on a loaded machine. 25 scans of one log, about a minute.
echo "=== steady-state allocations in Detector::Detect (must be 0)"
bash scripts/cost.sh --build build/host-release --scans 25 --no-stages --max-detect-allocs 0 \
  data/scans/dock-approach-rack-a-tim571.log.gz data/scans/look-alike-tim571.log.gz
echo "=== steady-state allocations in Tracker::Process (must be 0)"
bash scripts/cost.sh --build build/host-release --scans 25 --no-stages --max-tracker-allocs 0 \
  --replay-arg=--track data/scans/docking/docking-run-rack-a-tim571.log.gz
# The daemon from scan in to message out: beyond the message itself and the clock's status
# and log lines, nothing allocates per scan (measured -0.04 to +0.09 a scan, differencing two
# runs; one allocation a scan anywhere in the pipeline would be 1.0).
echo "=== the daemon's allocations per scan outside its messages (at most 0.5)"
bash scripts/cost.sh --daemon --build build/host-release --scans 120 --warmup 40 \
  --max-daemon-allocs 0.5 data/scans/dock-approach-rack-a-ust10lx.log.gz

# The ARM build must detect what the host build detects: the same racks on the same scans,
# poses within 0.1 mm and 0.01 deg (rackdet regress's defaults), over the whole regression
# set. The host's replay is the golden file the ARM build is regressed against.
echo "=== armhf vs host: rackdet regress of data/scans"
build/host-release/rackdet replay data/scans/*.log.gz > build/replay-host.jsonl
qemu-arm-static build/armhf/rackdet regress --golden build/replay-host.jsonl data/scans/*.log.gz

echo "=== armhf binaries"
file build/armhf/rackdet | grep -q 'ARM' || { echo "build/armhf/rackdet is not an ARM ELF" >&2; exit 1; }
file build/armhf/rackdet

# Debian packages for both, the installed CMake package used by an outside project, and (as
# root) dpkg -i / --check-config / dpkg --purge leaving nothing behind.
echo "=== packages"
bash scripts/package.sh

# The whole suite under AddressSanitizer + UndefinedBehaviorSanitizer, the threaded tests
# under ThreadSanitizer.
echo "=== sanitizers"
bash scripts/sanitize.sh all

# Every input surface's libFuzzer target over its seed corpus, then 20 s of fuzzing each.
echo "=== fuzzing"
bash scripts/fuzz.sh --time 20
