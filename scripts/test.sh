#!/usr/bin/env bash
# The test command README.md gives: installs the dependencies (unless --no-deps), builds and
# runs the whole suite for the host, then cross-builds for the i.MX6Q (armhf) and runs the
# same suite under qemu-arm-static. Exits non-zero if anything fails.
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

echo "=== armhf binaries"
file build/armhf/rackdet | grep -q 'ARM' || { echo "build/armhf/rackdet is not an ARM ELF" >&2; exit 1; }
file build/armhf/rackdet
