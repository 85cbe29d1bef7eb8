#!/usr/bin/env bash
# Builds the libFuzzer targets (test/fuzz/*_fuzz.cc, clang++ with -fsanitize=fuzzer,address,
# undefined), assembles each target's seed corpus in the build directory, and runs every
# target over its corpus and then for a bounded time. Exits non-zero on any finding (a
# crash, a sanitizer report, a leak, a timeout, an out-of-memory), and prints per target the
# executions, the corpus size, the coverage and the findings.
#
#   scripts/fuzz.sh --time 20                     the CI setting: 20 s per target
#   scripts/fuzz.sh --time 600 --only scan_log    a long local run of one target
#
# Options:
#   --time S         fuzzing time per target [s] (default 20), after the corpus replay
#   --only A[,B]     only these targets (scan_log, rosbag_reader, carmen_reader, scip2, cola_a,
#                    config, protocol, rack_model, reference_io, cascade_io, detector;
#                    "_fuzz" optional)
#   --build-dir DIR  build and work directory (default build/fuzz)
#   --no-build       use the binaries already in the build directory
#   -j N             build jobs (default 2)
#
# Everything is written below the build directory: seeds/<target> (re-made each run),
# corpus/<target> (kept between runs, grows), artifacts/<target> (crash-*, leak-*,
# timeout-*, oom-* inputs), logs/<target>.log (libFuzzer's output). The seeds from
# ../shared/data/real are used when ../shared is present, and skipped with a note otherwise.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
fuzz_time=20
only=""
build_dir="$root/build/fuzz"
do_build=1
jobs=2

while [[ $# -gt 0 ]]; do
  case "$1" in
    --time) fuzz_time="$2"; shift 2 ;;
    --only) only="$2"; shift 2 ;;
    --build-dir) build_dir="$2"; shift 2 ;;
    --no-build) do_build=0; shift ;;
    -j) jobs="$2"; shift 2 ;;
    -h|--help) sed -n '2,23p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "fuzz.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$fuzz_time" =~ ^[0-9]+$ ]] || { echo "fuzz.sh: --time needs whole seconds" >&2; exit 2; }
mkdir -p "$build_dir"
build_dir=$(cd "$build_dir" && pwd)
shared="$root/../shared/data/real"

# target, -max_len [bytes]: long enough for a whole seed of the format, short enough to
# keep the executions fast (text logs are cut at line boundaries to fit).
targets=(scan_log rosbag_reader carmen_reader scip2 cola_a config protocol rack_model
  reference_io cascade_io detector)
declare -A max_len=(
  [scan_log]=262144 [rosbag_reader]=65536 [carmen_reader]=65536 [scip2]=16384
  [cola_a]=32768 [config]=8192 [protocol]=4096 [rack_model]=4096 [reference_io]=65536
  [cascade_io]=32768 [detector]=8192)
declare -A feeds=(
  [scan_log]="native scan log, plain (istream) and gzip (path)"
  [rosbag_reader]="ROS 1 bag, indexed and sequential"
  [carmen_reader]="CARMEN log, plain and gzip"
  [scip2]="SCIP 2.0 byte stream: ReplyParser, PP, MD/GD, ToScan"
  [cola_a]="CoLa-A byte stream: TelegramParser, LMDscandata, ToScan"
  [config]="rackdetd TOML configuration"
  [protocol]="socket request lines and JSON"
  [rack_model]="models/*.rack"
  [reference_io]="models/*.refs (+ write/read round trip)"
  [cascade_io]="models/*.cascade (+ evaluate, round trip)"
  [detector]="scans (1..100000 beams, any angles and ranges) through Detector::Detect")

selected=()
if [[ -n "$only" ]]; then
  IFS=',' read -r -a wanted <<< "$only"
  for w in "${wanted[@]}"; do
    w=${w%_fuzz}
    [[ -n "${max_len[$w]:-}" ]] || { echo "fuzz.sh: unknown target '$w' (known: ${targets[*]})" >&2; exit 2; }
    selected+=("$w")
  done
else
  selected=("${targets[@]}")
fi

# --- (a) configure and build with clang++.
if [[ $do_build -eq 1 ]]; then
  cxx=""
  for c in clang++-14 clang++; do
    if command -v "$c" >/dev/null; then cxx=$(command -v "$c"); break; fi
  done
  [[ -n "$cxx" ]] || { echo "fuzz.sh: clang++ not found (Debian: apt-get install clang-14 libclang-rt-14-dev)" >&2; exit 1; }
  echo "=== fuzz: configure $build_dir ($cxx)"
  # RelWithDebInfo at -O1 and without NDEBUG: fast enough, assertions on, usable stacks.
  cmake -S "$root" -B "$build_dir" -DCMAKE_CXX_COMPILER="$cxx" -DRACKDET_BUILD_FUZZERS=ON \
    -DRACKDET_BUILD_TESTS=OFF -DRACKDET_BUILD_BENCHMARKS=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" >/dev/null
  echo "=== fuzz: build"
  cmake --build "$build_dir" -j"$jobs" --target rackdet_fuzzers
fi

# --- (b) seed corpora, re-made from the tree (and ../shared) on every run.
seeds="$build_dir/seeds"
rm -rf "$seeds"
mkdir -p "$seeds"
for t in "${targets[@]}"; do
  mkdir -p "$seeds/$t"
  # Hand-made seeds, and the inputs of earlier findings (each has its regression test).
  for d in "$root/test/fuzz/seeds/$t" "$root/test/fuzz/regressions/$t"; do
    if [[ -d "$d" ]]; then find "$d" -type f -exec cp {} "$seeds/$t/" \;; fi
  done
done
"$build_dir/rackdet_fuzz_seeds" "$seeds"

# cut_lines IN BYTES: the first BYTES of a text (or gzip) file, ending at a line boundary.
cut_lines() {
  { zcat -f "$1" 2>/dev/null || true; } | head -c "$2" | head -n -1 || true
}

for f in "$root"/data/scans/*.log.gz; do
  name=$(basename "$f" .log.gz)
  cp "$f" "$seeds/scan_log/$name.log.gz"
  cut_lines "$f" 16384 > "$seeds/scan_log/$name-16k.log"
done
for name in dock-approach-rack-a-tim571 dock-approach-rack-b-ust10lx; do
  cut_lines "$root/data/scans/$name.log.gz" 250000 > "$seeds/scan_log/$name-250k.log"
  gzip -c "$seeds/scan_log/$name-16k.log" > "$seeds/scan_log/$name-16k.log.gz"
done

for f in "$root"/data/scans/real/*.bag; do
  head -c "${max_len[rosbag_reader]}" "$f" > "$seeds/rosbag_reader/$(basename "$f" .bag)-head.bag"
done

for f in "$root"/config/*.toml; do cp "$f" "$seeds/config/"; done
sed 's|^uri = .*|uri = "scip2://192.168.0.10:10940"|' "$root/config/rackdetd.toml" > "$seeds/config/rackdetd-scip2.toml"
sed 's|^uri = .*|uri = "cola-a://10.0.0.3:2112"|; s|^mode = .*|mode = 0o640|' "$root/config/rackdetd.toml" > "$seeds/config/rackdetd-cola.toml"
sed 's|^resolution = .*|resolution = 0.05|; s|^heading_step_deg = .*|heading_step_deg = 1.0|; s|^racks = .*|racks = ["rack-a"]|' \
  "$root/config/rackdetd.toml" > "$seeds/config/rackdetd-stages.toml"

grep -o '{"request"[^`]*}' "$root/docs/protocol.md" > "$seeds/protocol/protocol-md-examples" || true

cp "$root"/models/*.rack "$seeds/rack_model/"
cp "$root"/models/*.cascade "$seeds/cascade_io/"
for f in "$root"/models/*.refs; do
  cp "$f" "$seeds/reference_io/"
  # The same views with at most 20 points each: whole files within -max_len.
  awk '$1 == "view" { left = ($6 > 20 ? 20 : $6); $6 = left; print; next }
       $1 == "p" { if (left > 0) { print; left-- } next }
       { print }' "$f" > "$seeds/reference_io/$(basename "$f" .refs)-20.refs"
done

if [[ -d "$shared" ]]; then
  for f in "$shared"/*.log.gz; do
    name=$(basename "$f" .log.gz)
    cut_lines "$f" 60000 > "$seeds/carmen_reader/$name-60k.log"
    cut_lines "$f" 8000 | gzip -c > "$seeds/carmen_reader/$name-8k.log.gz"
  done
  for f in "$shared"/*.bag; do
    head -c "${max_len[rosbag_reader]}" "$f" > "$seeds/rosbag_reader/shared-$(basename "$f" .bag)-head.bag"
  done
  samples="$shared/protocol-samples"
  if [[ -d "$samples" ]]; then
    for f in "$samples"/scip_*; do cp "$f" "$seeds/scip2/"; done
    cat "$samples"/scip_* > "$seeds/scip2/all-samples"
    for f in "$samples"/tim5xx_*; do
      cp "$f" "$seeds/cola_a/"
      { printf '\002'; tr -d '\n' < "$f"; printf '\003'; } > "$seeds/cola_a/$(basename "$f" .txt)-framed"
    done
  fi
else
  echo "=== fuzz: $shared is absent: its seeds (CARMEN logs, bags, SCIP/CoLa-A captures) are skipped"
fi

echo "=== fuzz: seeds"
for t in "${selected[@]}"; do
  printf '  %-14s %4d files %8d bytes\n' "$t" "$(find "$seeds/$t" -type f | wc -l)" \
    "$(find "$seeds/$t" -type f -printf '%s\n' | awk '{ s += $1 } END { print s + 0 }')"
done

# --- (c) run: each target replays its corpus and seeds, then fuzzes for --time seconds.
mkdir -p "$build_dir/logs"
failed=0
summary=()
for t in "${selected[@]}"; do
  bin="$build_dir/${t}_fuzz"
  [[ -x "$bin" ]] || { echo "fuzz.sh: $bin is missing (run without --no-build)" >&2; exit 1; }
  corpus="$build_dir/corpus/$t"
  artifacts="$build_dir/artifacts/$t"
  log="$build_dir/logs/$t.log"
  mkdir -p "$corpus" "$artifacts"
  stamp="$build_dir/logs/$t.start"
  touch "$stamp"
  echo "=== fuzz: $t (${feeds[$t]}): corpus replay, then ${fuzz_time} s"
  rc=0
  # The first directory receives the new inputs; the seeds are only read.
  "$bin" -max_len="${max_len[$t]}" -rss_limit_mb=2048 -timeout=10 -max_total_time="$fuzz_time" \
    -print_final_stats=1 -artifact_prefix="$artifacts/" "$corpus" "$seeds/$t" > "$log" 2>&1 || rc=$?
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | awk '{ print $2 }')
  units=$(grep -o 'corp: [0-9]*' "$log" | tail -1 | awk '{ print $2 }')
  files=$(find "$corpus" -type f | wc -l)
  new_inputs=$(find "$artifacts" -type f -newer "$stamp" | sort)
  found=$(printf '%s' "$new_inputs" | grep -c . || true)
  rm -f "$stamp"
  if [[ $rc -ne 0 || $found -ne 0 ]]; then
    failed=1
    [[ $found -eq 0 ]] && found=1  # libFuzzer failed without writing an input: still a finding
    echo "--- $t: FINDING (libFuzzer exit $rc); the end of $log:"
    grep -E 'ERROR|SUMMARY|runtime error|fuzz finding|Test unit written|uncaught|terminate' "$log" | head -20 || true
    tail -n 30 "$log"
    echo "--- inputs: ${new_inputs:-none written}"
  fi
  summary+=("$(printf '%-14s %12s %8s %8s %6s %9s' "$t" "${execs:-?}" "${units:-?}" "$files" "${cov:-?}" "$found")")
done

echo "=== fuzz: results (executions: corpus replay + ${fuzz_time} s; corpus: libFuzzer's units / files in corpus/<target>)"
printf '%-14s %12s %8s %8s %6s %9s\n' target executions units files cov findings
for line in "${summary[@]}"; do echo "$line"; done
if [[ $failed -ne 0 ]]; then
  echo "=== fuzz: FINDINGS: inputs in $build_dir/artifacts/<target>/, logs in $build_dir/logs/" >&2
  exit 1
fi
echo "=== fuzz: no findings"
