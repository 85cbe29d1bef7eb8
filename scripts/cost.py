#!/usr/bin/env python3
"""Instructions and heap allocations per scan of `rackdet replay`, counted by valgrind.

Counts, not times, so they are stable on a loaded machine. For each log:

- instructions (callgrind): the replay of the log's first N scans less the replay of its
  first scan, over N - 1: the steady cost of one scan with start-up (loading the models,
  building the detector) removed. Start-up is the 1-scan replay's count less one scan's.
  Per stage: the inclusive cost of each stage's function, differenced the same way.
- allocations (DHAT): the replay of N scans less the replay of W + 1 scans, over N - W - 1:
  the steady state after a warm-up of W scans (default 10). Counted twice: every allocation
  of the replay (reading the log, writing JSON included), those made inside
  Detector::Detect (a call stack through it), and those inside Tracker::Process (with
  --replay-arg=--track; the tracker's calls of Detect included).

Usage:
  scripts/cost.sh [--build DIR] [--scans N] [--warmup W] [--no-allocs] [--no-stages] [--per-scan]
                  [--max-detect-allocs A] [--max-tracker-allocs A] [--json FILE] [-- REPLAY_ARGS...] LOG...

--per-scan also prints each scan's instructions (median, 95th percentile, maximum): callgrind
dumps its counts after every Detector::Detect (Tracker::Process with --track), so a dump is
one scan with its reading and writing; the worst case of data/scans/worst is measured so.

--max-detect-allocs A exits 1 when any log's steady-state allocations per scan inside
Detector::Detect exceed A (CI: 0); --max-tracker-allocs A the same for Tracker::Process. REPLAY_ARGS go to `rackdet replay` (e.g. --racks rack-a).

--daemon counts the daemon's allocations instead (DHAT only): `rackdetd` replays the W + 1
and N scan prefixes at rate=max with one detector thread and exit_on_end, no client
connected, differenced the same way, and sorted by where they are made: the detection
messages (encoding them), the periodic status and log lines (by the clock, not per scan),
and everything else from scan in to message out (the target: 0). --max-daemon-allocs A exits
1 when that last figure exceeds A. With --live PROTO the daemon reads the log from `rackdet
emulate` over SCIP 2.0 or CoLa-A instead (at 20 Hz, looping), in two runs of --live-seconds
differenced by the scans it received (the "scans" column).
"""
import argparse
import gzip
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

# Inclusive cost of these functions is reported per scan. Regexes over callgrind's
# demangled names; the first matching function of each stage counts (the stage's entry).
STAGES = [
    ("raster", r"rackdet::Rasterize\("),
    ("matcher", r"rackdet::TemplateMatcher::Match\("),
    ("merge", r"rackdet::MergeCandidates\("),
    ("cascade", r"rackdet::(RunCascadeStage|ClassifyRois|CascadeStage)\b|rackdet::HaarCascade::Evaluate\(rackdet::Window"),
    ("window cut", r"rackdet::ExtractWindow(SortedByX)?\("),
    ("icp", r"rackdet::MultiReferenceIcp::Refine\("),
    ("leg fit", r"rackdet::FitLegs\("),
    ("leg checks", r"rackdet::CheckLegs\("),
    ("range fit", r"rackdet::FitRanges\("),
    ("beam verifier", r"rackdet::ScoreBeams\("),
    ("detect", r"rackdet::Detector::Detect\("),
    ("tracker", r"rackdet::Tracker::Process\("),
    ("log reading", r"rackdet::\(anonymous namespace\)::\w+::Next\(\)"),
]


def read_lines(path):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        return f.readlines()


def scan_counts_of(log, args):
    """The log's lines, the scans counted (N: --scans, at most the log's) and the warm-up W."""
    lines = read_lines(log)
    total_scans = sum(1 for l in lines if l.startswith("scan "))
    n = total_scans if args.scans <= 0 else min(args.scans, total_scans)
    if n < 3:
        sys.exit(f"cost: {log} has fewer than 3 scans")
    return lines, n, min(args.warmup, n - 2)


def write_prefix(lines, scans, path):
    """The header and the first `scans` scans (with the lines that follow each) of a log."""
    seen = 0
    with open(path, "w") as out:
        for line in lines:
            if line.startswith("scan "):
                seen += 1
                if seen > scans:
                    break
            out.write(line)
    return min(seen, scans)


def run(cmd, **kw):
    p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, **kw)
    if p.returncode != 0:
        sys.exit(f"cost: {' '.join(cmd)} failed:\n{p.stderr[-2000:]}")


def callgrind(replay, out):
    run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}"] + replay)
    total = None
    with open(out) as f:
        for line in f:
            if line.startswith("summary:") or line.startswith("totals:"):
                total = int(line.split()[1])
    stages = {}
    text = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", out],
                          stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True).stdout
    rows = []
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+)\s+\([^)]*\)\s+\S*?:(.*)$", line)
        if m:
            rows.append((int(m.group(1).replace(",", "")), m.group(2)))
    for name, pattern in STAGES:
        rx = re.compile(pattern)
        stages[name] = next((cost for cost, fn in rows if rx.search(fn)), 0)
    return total, stages


def scan_counts(replay, out_dir):
    """Instructions of each scan: callgrind dumps its counts after every call of the scan's
    entry (Detector::Detect, or Tracker::Process with --track), so each dump holds one
    scan's work with the reading and writing around it; the first (start-up) is dropped."""
    entry = "rackdet::Tracker::Process*" if "--track" in replay else "rackdet::Detector::Detect*"
    out = os.path.join(out_dir, "scan.out")
    for name in os.listdir(out_dir):  # a previous log's dumps
        if name.startswith("scan.out"):
            os.remove(os.path.join(out_dir, name))
    run(["valgrind", "--tool=callgrind", f"--dump-after={entry}", f"--callgrind-out-file={out}"]
        + replay)
    counts = []
    k = 1
    while os.path.exists(f"{out}.{k}"):
        with open(f"{out}.{k}") as f:
            for line in f:
                if line.startswith("totals:") or line.startswith("summary:"):
                    counts.append(int(line.split()[1]))
                    break
        k += 1
    return counts[1:]


def dhat(replay, out):
    run(["valgrind", "--tool=dhat", "--num-callers=64", f"--dhat-out-file={out}"] + replay)
    with open(out) as f:
        d = json.load(f)
    frames = d["ftbl"]
    detect = {i for i, fr in enumerate(frames) if "rackdet::Detector::Detect(" in fr}
    tracker = {i for i, fr in enumerate(frames) if "rackdet::Tracker::Process(" in fr}
    total = sum(pp["tbk"] for pp in d["pps"])
    inside = sum(pp["tbk"] for pp in d["pps"] if any(f in detect for f in pp["fs"]))
    in_tracker = sum(pp["tbk"] for pp in d["pps"] if any(f in tracker for f in pp["fs"]))
    return total, inside, in_tracker


DAEMON_CONFIG = """[input]
uri = "replay:{log}?rate=max"
exit_on_end = true
[output]
socket = "{socket}"
[detector]
models_dir = "{models}"
threads = 1
"""


def daemon_dhat(rackdetd, config, out):
    """The daemon's allocations: (total, messages, status and log lines, the rest)."""
    run(["valgrind", "--tool=dhat", "--num-callers=64", f"--dhat-out-file={out}", rackdetd,
         "--config", config])
    return daemon_dhat_counts(out)


def daemon_dhat_counts(out):
    """daemon_dhat's counts from a DHAT output file."""
    with open(out) as f:
        d = json.load(f)
    frames = d["ftbl"]
    message = {i for i, fr in enumerate(frames)
               if re.search(r"rackdet::daemon::(Encode\w+(\[abi:cxx11\])?\(|ClientHub::Broadcast\()", fr)}
    lines = {i for i, fr in enumerate(frames)
             if re.search(r"rackdet::daemon::(DaemonStats::StatusLine|Logger::)", fr)}
    total = sum(pp["tbk"] for pp in d["pps"])
    in_message = sum(pp["tbk"] for pp in d["pps"] if any(f in message for f in pp["fs"]))
    in_lines = sum(pp["tbk"] for pp in d["pps"]
                   if any(f in lines for f in pp["fs"]) and not any(f in message for f in pp["fs"]))
    return total, in_message, in_lines, total - in_message - in_lines


LIVE_CONFIG = """[input]
uri = "{protocol}://127.0.0.1:{port}"
[output]
socket = "{socket}"
[detector]
models_dir = "{models}"
threads = 1
"""


def live_run(rackdet, rackdetd, log, protocol, seconds, tmp, models, out):
    """rackdetd under DHAT for `seconds` on `rackdet emulate` serving the log at 20 Hz:
    (daemon_dhat's counts, the scans the daemon received)."""
    emulate = subprocess.Popen([rackdet, "emulate", "--protocol", protocol, "--log", log,
                                "--port", "0", "--rate", "20", "--loop"],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        m = re.search(r"127\.0\.0\.1:(\d+)", emulate.stdout.readline())
        if not m:
            sys.exit("cost: rackdet emulate did not say its port")
        config = os.path.join(tmp, "live.toml")
        with open(config, "w") as f:
            f.write(LIVE_CONFIG.format(protocol=protocol, port=m.group(1),
                                       socket=os.path.join(tmp, "d.sock"), models=models))
        daemon = subprocess.Popen(["valgrind", "--tool=dhat", "--num-callers=64",
                                   f"--dhat-out-file={out}", rackdetd, "--config", config],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        time.sleep(seconds)
        daemon.terminate()
        _, err = daemon.communicate()
    finally:
        emulate.terminate()
        emulate.wait()
    m = re.search(r"stopped \(SIGTERM\): scans (\d+)", err)
    if not m:
        sys.exit(f"cost: rackdetd did not report its scans:\n{err[-2000:]}")
    return daemon_dhat_counts(out), int(m.group(1))


def daemon_main(args):
    rackdetd = os.path.join(args.build, "rackdetd")
    if not os.access(rackdetd, os.X_OK):
        sys.exit(f"cost: {rackdetd} not found (build first, or --build DIR)")
    models = os.path.abspath(args.models)
    failed = False
    print(f"{'log':<34} {'scans':>5} {'allocs/scan':>11} {'messages':>9} {'log lines':>9} {'the rest':>9}")
    with tempfile.TemporaryDirectory(prefix="rackdet-cost-") as tmp:
        for log in args.logs:
            if args.live:
                rackdet = os.path.join(args.build, "rackdet")
                short, n1 = live_run(rackdet, rackdetd, log, args.live, args.live_seconds[0], tmp,
                                     models, os.path.join(tmp, "live1.json"))
                long_, n2 = live_run(rackdet, rackdetd, log, args.live, args.live_seconds[1], tmp,
                                     models, os.path.join(tmp, "live2.json"))
                if n2 <= n1:
                    sys.exit(f"cost: the longer live run received no more scans ({n1}, {n2})")
                per = [(b - a) / (n2 - n1) for a, b in zip(short, long_)]
                print(f"{os.path.basename(log) + ' (' + args.live + ')':<34} {n2 - n1:>5}"
                      f" {per[0]:>11.2f} {per[1]:>9.2f} {per[2]:>9.2f} {per[3]:>9.2f}")
                if args.max_daemon_allocs is not None and per[3] > args.max_daemon_allocs:
                    failed = True
                continue
            lines, n, w = scan_counts_of(log, args)
            counts = {}
            for k in (w + 1, n):
                prefix = os.path.join(tmp, f"p{k}.scanlog")
                write_prefix(lines, k, prefix)
                config = os.path.join(tmp, f"c{k}.toml")
                with open(config, "w") as f:
                    f.write(DAEMON_CONFIG.format(log=prefix, socket=os.path.join(tmp, "d.sock"),
                                                 models=models))
                counts[k] = daemon_dhat(rackdetd, config, os.path.join(tmp, f"dh{k}.json"))
            per = [(b - a) / (n - w - 1) for a, b in zip(counts[w + 1], counts[n])]
            print(f"{os.path.basename(log):<34} {n:>5} {per[0]:>11.2f} {per[1]:>9.2f} {per[2]:>9.2f}"
                  f" {per[3]:>9.2f}")
            if args.max_daemon_allocs is not None and per[3] > args.max_daemon_allocs:
                failed = True
    if failed:
        print(f"cost: the daemon's allocations per scan outside its messages and log lines above "
              f"{args.max_daemon_allocs}", file=sys.stderr)
        return 1
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("logs", nargs="+", metavar="LOG")
    ap.add_argument("--build", default="build/host-release", help="build directory with rackdet")
    ap.add_argument("--scans", type=int, default=60, help="scans of each log to count (0: all)")
    ap.add_argument("--warmup", type=int, default=10, help="scans before allocations are steady")
    ap.add_argument("--no-allocs", action="store_true", help="instructions only (faster)")
    ap.add_argument("--no-stages", action="store_true", help="no per-stage breakdown")
    ap.add_argument("--per-scan", action="store_true",
                    help="also each scan's instructions: median, 95th percentile and maximum")
    ap.add_argument("--max-detect-allocs", type=float, default=None,
                    help="exit 1 if steady allocations per scan inside Detect exceed this")
    ap.add_argument("--max-tracker-allocs", type=float, default=None,
                    help="exit 1 if steady allocations per scan inside Tracker::Process exceed this")
    ap.add_argument("--json", help="also write the figures as JSON")
    ap.add_argument("--replay-arg", action="append", default=[], help="extra argument for rackdet replay")
    ap.add_argument("--daemon", action="store_true",
                    help="count the daemon's allocations per scan (rackdetd replaying each log)")
    ap.add_argument("--models", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                     "..", "models"),
                    help="with --daemon: the models directory (default: the source tree's)")
    ap.add_argument("--max-daemon-allocs", type=float, default=None,
                    help="with --daemon: exit 1 if the allocations per scan outside the messages "
                         "and log lines exceed this")
    ap.add_argument("--live", choices=["scip2", "cola-a"],
                    help="with --daemon: the log served live by `rackdet emulate` over this "
                         "protocol at 20 Hz, two runs (--live-seconds) differenced by the scans "
                         "received")
    ap.add_argument("--live-seconds", type=float, nargs=2, default=[12.0, 30.0],
                    metavar=("SHORT", "LONG"), help="with --live: the two runs' lengths [s]")
    args = ap.parse_args()
    if args.daemon:
        return daemon_main(args)
    rackdet = os.path.join(args.build, "rackdet")
    if not os.access(rackdet, os.X_OK):
        sys.exit(f"cost: {rackdet} not found (build first, or --build DIR)")

    results = []
    failed = False
    with tempfile.TemporaryDirectory(prefix="rackdet-cost-") as tmp:
        for log in args.logs:
            lines, n, w = scan_counts_of(log, args)
            paths = {}
            for k in sorted({1, w + 1, n}):
                paths[k] = os.path.join(tmp, f"p{k}.scanlog")
                write_prefix(lines, k, paths[k])

            def replay(k):
                return [rackdet, "replay", paths[k], "--threads", "1"] + args.replay_arg

            i1, s1 = callgrind(replay(1), os.path.join(tmp, "cg1.out"))
            i_n, s_n = callgrind(replay(n), os.path.join(tmp, "cgn.out"))
            per_scan = (i_n - i1) / (n - 1)
            row = {
                "log": os.path.basename(log), "scans": n,
                "instructions_per_scan": per_scan,
                "startup_instructions": i1 - per_scan,
                "stages_per_scan": {k: (s_n[k] - s1[k]) / (n - 1) for k in s_n},
            }
            if args.per_scan:
                counts = sorted(scan_counts(replay(n), tmp))
                if counts:
                    row["per_scan"] = {"scans": len(counts), "median": statistics.median(counts),
                                       "p95": counts[min(len(counts) - 1, int(0.95 * len(counts)))],
                                       "max": counts[-1]}
            if not args.no_allocs:
                a_w, d_w, t_w = dhat(replay(w + 1), os.path.join(tmp, "dh1.json"))
                a_n, d_n, t_n = dhat(replay(n), os.path.join(tmp, "dhn.json"))
                row["allocs_per_scan"] = (a_n - a_w) / (n - w - 1)
                row["detect_allocs_per_scan"] = (d_n - d_w) / (n - w - 1)
                row["tracker_allocs_per_scan"] = (t_n - t_w) / (n - w - 1)
                if args.max_detect_allocs is not None and row["detect_allocs_per_scan"] > args.max_detect_allocs:
                    failed = True
                if (args.max_tracker_allocs is not None
                        and row["tracker_allocs_per_scan"] > args.max_tracker_allocs):
                    failed = True
            results.append(row)
            print_row(row, args, first=len(results) == 1)
            sys.stdout.flush()
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    if failed:
        print(f"cost: steady-state allocations per scan inside Detector::Detect above "
              f"{args.max_detect_allocs}, or inside Tracker::Process above {args.max_tracker_allocs}",
              file=sys.stderr)
        return 1
    return 0


def print_row(row, args, first):
    if first:
        head = f"{'log':<34} {'scans':>5} {'instr/scan':>11} {'start-up':>11}"
        if not args.no_allocs:
            head += f" {'allocs/scan':>11} {'in Detect':>9} {'in Tracker':>10}"
        print(head)
    line = (f"{row['log']:<34} {row['scans']:>5} {row['instructions_per_scan'] / 1e6:>10.2f}M"
            f" {row['startup_instructions'] / 1e6:>10.1f}M")
    if "allocs_per_scan" in row:
        line += (f" {row['allocs_per_scan']:>11.1f} {row['detect_allocs_per_scan']:>9.1f}"
                 f" {row['tracker_allocs_per_scan']:>10.1f}")
    print(line)
    if "per_scan" in row:
        p = row["per_scan"]
        print(f"    per scan ({p['scans']} scans): median {p['median'] / 1e6:.2f}M, "
              f"95th percentile {p['p95'] / 1e6:.2f}M, max {p['max'] / 1e6:.2f}M")
    if not args.no_stages:
        parts = [f"{k} {v / 1e6:.3f}M" for k, v in row["stages_per_scan"].items() if v]
        print("    stages per scan (inclusive): " + ", ".join(parts))


if __name__ == "__main__":
    sys.exit(main())
