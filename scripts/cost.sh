#!/usr/bin/env bash
# Instructions and heap allocations per scan, counted by valgrind (callgrind, DHAT); see
# scripts/cost.py for how start-up is removed and what is counted.
#   scripts/cost.sh [--build DIR] [--scans N] [--warmup W] [--no-allocs] [--per-scan]
#                   [--max-detect-allocs A] [--max-tracker-allocs A] LOG...
#   scripts/cost.sh --daemon [--build DIR] [--scans N] [--live scip2|cola-a] [--max-daemon-allocs A] LOG...
set -euo pipefail
exec python3 "$(dirname "$0")/cost.py" "$@"
