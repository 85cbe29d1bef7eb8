#!/usr/bin/env bash
# Installs every build and test dependency of rackdet on Debian 12, for the host (amd64)
# and for the i.MX6Q cross build (armhf, Debian multiarch). Run as root; idempotent.
#
#   scripts/install-deps.sh            host and armhf
#   scripts/install-deps.sh --host     host only
set -euo pipefail

want_armhf=1
[[ "${1:-}" == "--host" ]] && want_armhf=0

SUDO=""
[[ $(id -u) -ne 0 ]] && SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive

# Libraries that exist for both architectures (DEVELOPERS.md: these install side by side).
multiarch_libs=(
  libgtest-dev libgmock-dev liblz4-dev libsystemd-dev libtomlplusplus-dev
  zlib1g-dev libbz2-dev
)
# libcli11-dev (header-only, Architecture: all) serves the armhf build as well.
host_pkgs=(
  build-essential cmake ninja-build pkg-config git file dpkg-dev
  clang libclang-rt-14-dev
  libeigen3-dev libflann-dev libbenchmark-dev libcli11-dev
  nlohmann-json3-dev  # header-only, Architecture: all: serves the armhf build too
  libopencv-core-dev libopencv-imgproc-dev  # test/bench/opencv_bench.cc only
  socat python3 systemd
  valgrind  # scripts/cost.sh: the steady-state allocation check of scripts/test.sh
)

if [[ $want_armhf -eq 1 ]] && ! dpkg --print-foreign-architectures | grep -qx armhf; then
  $SUDO dpkg --add-architecture armhf
fi
$SUDO apt-get update -qq

pkgs=("${host_pkgs[@]}" "${multiarch_libs[@]}")
if [[ $want_armhf -eq 1 ]]; then
  pkgs+=(g++-arm-linux-gnueabihf qemu-user-static)
  for p in "${multiarch_libs[@]}"; do pkgs+=("$p:armhf"); done
fi
$SUDO apt-get install -y -qq --no-remove "${pkgs[@]}"
