#!/usr/bin/env bash
# The sanitizer builds: scripts/sanitize.sh [asan|tsan|all]   (default: all)
#
#   asan  the whole GoogleTest suite built and run with AddressSanitizer (leaks included)
#         and UndefinedBehaviorSanitizer (fatal: -fno-sanitize-recover=all), preset host-asan
#   tsan  the tests that run threads (thread pool, matcher, detector, trainer, ICP, k-d tree,
#         sensor input, daemon, CLI) with ThreadSanitizer, preset host-tsan
#
# Every rackdet binary is instrumented, the daemon and the CLI the tests start included, so
# a finding in a child process fails the test through its exit code. Exits non-zero on any
# build error, test failure or sanitizer report.
#
# Environment: RACKDET_ASAN_BUILD_DIR / RACKDET_TSAN_BUILD_DIR put a build somewhere other
# than the presets' build/host-asan and build/host-tsan; JOBS sets the parallelism (nproc).
#
# Excluded, in the test presets' filter (CMakePresets.json), and why:
#   DaemonTest.ClientThatNeverReadsDoesNotStallOthers,
#   DaemonFaultTest.SigpipeIsIgnoredAClosedStderrAndClosedClientsDoNotKillIt
# Each needs the test's own reading client to keep pace with the fake daemon's stream
# (200 Hz x 20 detections into an 8-message queue; 100 Hz x 50 into 4). A reader that falls
# behind loses its oldest queued messages, its stats reply among them (docs/protocol.md,
# "Slow clients"), and the test fails on "lost messages" or a missing reply. Instrumented,
# reader and daemon are several times slower and on the shared 2-core machine the reader
# does not keep up: no sanitizer report is involved, both pass in the Release build.
#
# OpenCV is linked but rackdet calls none of it (no cv::parallel_for_, no OpenCV thread pool
# starts), so TSan needs no cv::setNumThreads(0) and no suppressions; the Debian libraries
# are not instrumented, which ASan and UBSan do not need.
set -euo pipefail
cd "$(dirname "$0")/.."

mode="${1:-all}"
case "$mode" in
  asan) presets=(host-asan) ;;
  tsan) presets=(host-tsan) ;;
  all) presets=(host-asan host-tsan) ;;
  *) echo "usage: $0 [asan|tsan|all]" >&2; exit 2 ;;
esac
jobs="${JOBS:-$(nproc)}"

build_dir() {
  case "$1" in
    host-asan) echo "${RACKDET_ASAN_BUILD_DIR:-$PWD/build/host-asan}" ;;
    host-tsan) echo "${RACKDET_TSAN_BUILD_DIR:-$PWD/build/host-tsan}" ;;
  esac
}

# TSan of GCC 12 (and clang 14) maps its shadow at fixed addresses; kernels with more than
# 28 bits of mmap randomisation (vm.mmap_rnd_bits, 32 on some newer kernels) can put a
# library there and TSan dies with "FATAL: ThreadSanitizer: unexpected memory mapping".
# Running without ASLR (setarch -R, inherited by the child processes) avoids it without
# root; on 28 bits (this machine, Debian 12's default) nothing is needed.
tsan_wrapper=()
rnd_bits="$(cat /proc/sys/vm/mmap_rnd_bits 2>/dev/null || echo 0)"
if [[ "$rnd_bits" -gt 28 ]]; then
  tsan_wrapper=(setarch "$(uname -m)" -R)
  echo "=== vm.mmap_rnd_bits=${rnd_bits} > 28: running the TSan tests under setarch -R"
fi

# TSan builds only the test binaries its preset runs (the label filter of the host-tsan test
# preset names the same list); their add_dependencies bring rackdetd, rackdetd_fake, rackdet.
tsan_targets=(thread_pool_test template_matcher_test detector_test cascade_trainer_test icp_test
  kdtree_test sensor_input_test daemon_test daemon_fault_test rackdet_cli_tests)

status=0
for preset in "${presets[@]}"; do
  dir="$(build_dir "$preset")"
  preset_dir="$PWD/build/${preset}"
  preset_dir_existed=0
  [[ -e "$preset_dir" ]] && preset_dir_existed=1
  start=$SECONDS
  echo "=== ${preset}: configure and build in ${dir}"
  cmake --preset "$preset" -B "$dir" >/dev/null
  targets=()
  [[ "$preset" == host-tsan ]] && targets=(--target "${tsan_targets[@]}")
  cmake --build "$dir" -j"$jobs" "${targets[@]}"
  echo "=== ${preset}: built in $((SECONDS - start)) s; tests"
  wrapper=()
  [[ "$preset" == host-tsan ]] && wrapper=("${tsan_wrapper[@]}")
  # --test-dir: the preset's filter and environment (ASAN_OPTIONS, ...) on our build dir.
  if ! "${wrapper[@]}" ctest --preset "$preset" --test-dir "$dir" -j"$jobs"; then
    echo "=== ${preset}: FAILED" >&2
    status=1
  fi
  # CTest 3.25 still writes Testing/ under the preset's binaryDir; do not leave it behind.
  if [[ "$dir" != "$preset_dir" && $preset_dir_existed -eq 0 ]]; then rm -rf "$preset_dir"; fi
  echo "=== ${preset}: $((SECONDS - start)) s in all"
done
exit $status
