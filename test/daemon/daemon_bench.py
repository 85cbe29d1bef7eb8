#!/usr/bin/env python3
"""Latency of rackdetd with N clients reading, its CPU use (% of one core, from
/proc/PID/stat over the measured seconds) and its peak memory (VmHWM).

Two latencies:
  * the daemon's own (stats latency_ms): scan received complete -> message written;
  * end to end from the sensor (with a live input, e.g. --emulate): the scan's stamp (the
    host time of its first beam, CLOCK_REALTIME) -> the client's receipt of the detection
    (time.time() right after the line is read). It includes the sweep, the transport, the
    decoding, the detector, the socket and the client's own wake-up.

    python3 test/daemon/daemon_bench.py BUILD_DIR/rackdetd --config F \\
           --emulate scip2 --log LOG [--rate 40] [--clients 4] [--seconds 20]
    python3 test/daemon/daemon_bench.py BUILD_DIR/rackdetd --input replay:LOG?loop=1 [--config F]
    python3 test/daemon/daemon_bench.py BUILD_DIR/rackdetd_fake --input fake:40   (loop overhead only)

--emulate runs `rackdet emulate` (next to the daemon, or --rackdet PATH) on a free port and
points the daemon at it. A replay keeps the recorded stamps, so it has no end-to-end figure.
"""
import argparse
import json
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time


def percentile(values, q):
    """The q-quantile (0..1) by linear interpolation; nan when empty."""
    if not values:
        return float("nan")
    s = sorted(values)
    pos = q * (len(s) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (pos - lo)


def cpu_seconds(pid):
    """User + system CPU time of a process so far [s], from /proc/PID/stat (fields 14, 15)."""
    with open(f"/proc/{pid}/stat") as f:
        # The command name (field 2) may hold spaces: split after its closing parenthesis.
        fields = f.read().rsplit(")", 1)[1].split()
    ticks = int(fields[11]) + int(fields[12])
    return ticks / os.sysconf("SC_CLK_TCK")


def start_emulator(a):
    """`rackdet emulate` on a free port; (process, input URI)."""
    rackdet = a.rackdet or os.path.join(os.path.dirname(os.path.abspath(a.daemon)), "rackdet")
    args = [rackdet, "emulate", "--protocol", a.emulate, "--log", a.log, "--port", "0", "--loop"]
    if a.rate:
        args += ["--rate", str(a.rate)]
    emu = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    line = emu.stdout.readline()
    m = re.search(r"sensor on (127\.0\.0\.1:\d+)", line)
    if not m:
        emu.kill()
        raise SystemExit(f"rackdet emulate did not start: {line!r}")
    # Keep reading its output so that it never blocks on a full pipe.
    threading.Thread(target=lambda: [None for _ in emu.stdout], daemon=True).start()
    return emu, f"{a.emulate}://{m.group(1)}"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("daemon")
    ap.add_argument("--input", help="the daemon's input URI (or --emulate)")
    ap.add_argument("--emulate", choices=["scip2", "cola-a"], help="serve --log as a live sensor")
    ap.add_argument("--log", help="the recording --emulate serves")
    ap.add_argument("--rate", type=float, help="--emulate: scans per second (default: the log's)")
    ap.add_argument("--rackdet", help="--emulate: the rackdet binary (default: next to the daemon)")
    ap.add_argument("--config")
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--warmup", type=float, default=2.0, help="[s] not counted at the start")
    a = ap.parse_args()
    if bool(a.input) == bool(a.emulate) or (a.emulate and not a.log):
        ap.error("give --input URI, or --emulate PROTOCOL with --log LOG")

    emu = None
    input_uri = a.input
    if a.emulate:
        emu, input_uri = start_emulator(a)
    live = not input_uri.startswith(("replay:", "fake:"))
    tmp = tempfile.mkdtemp(prefix="rackdetd-bench-")
    sock_path = os.path.join(tmp, "d.sock")
    args = [a.daemon, "--input", input_uri, "--socket", sock_path, "--log-level", "warning"]
    if a.config:
        args += ["--config", a.config]
    proc = subprocess.Popen(args)
    try:
        deadline = time.time() + 60
        while not os.path.exists(sock_path):
            if time.time() > deadline or proc.poll() is not None:
                print("daemon did not start", file=sys.stderr)
                return 1
            time.sleep(0.05)
        counts = [0] * a.clients
        e2e_ms = [[] for _ in range(a.clients)]  # per client: receipt - stamp [ms]
        stop = threading.Event()
        count_from = time.time() + a.warmup

        def reader(i):
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.connect(sock_path)
            f = s.makefile("rb")
            while not stop.is_set():
                line = f.readline()
                received = time.time()
                if not line:
                    return
                if b'"type":"detection"' not in line:
                    continue
                counts[i] += 1
                if live and received >= count_from:
                    stamp = json.loads(line)["stamp"]
                    e2e_ms[i].append((received - stamp) * 1e3)

        threads = [threading.Thread(target=reader, args=(i,), daemon=True) for i in range(a.clients)]
        for t in threads:
            t.start()
        time.sleep(a.warmup)
        cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
        time.sleep(a.seconds)
        cpu_percent = 100.0 * (cpu_seconds(proc.pid) - cpu0) / (time.monotonic() - wall0)
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.connect(sock_path)
        f = s.makefile("rwb")
        f.write(b'{"request":"stats","id":"bench"}\n')
        f.flush()
        stats = None
        for line in f:
            m = json.loads(line)
            if m.get("type") == "reply" and m.get("id") == "bench":
                stats = m
                break
        with open(f"/proc/{proc.pid}/status") as st:
            hwm = next(l for l in st if l.startswith("VmHWM")).split()[1]
        stop.set()
        lat = stats["latency_ms"]
        print(f"input {input_uri}, clients {a.clients}, {a.seconds:.0f} s: scans received "
              f"{stats['scans_received']}, processed {stats['scans_processed']}, dropped "
              f"{stats['scans_dropped']}, client drops {stats['client_messages_dropped']}, "
              f"per-client detections {counts}")
        print(f"daemon latency ms (received -> written): p50 {lat['p50']:.3f}  p99 {lat['p99']:.3f}  "
              f"max {lat['max']:.3f}  (detector mean {stats['processing_ms']['mean']:.3f} ms)")
        if live:
            every = [v for per in e2e_ms for v in per]
            print(f"end to end ms (first beam's stamp -> client's receipt), {len(every)} receipts: "
                  f"p50 {percentile(every, 0.5):.3f}  p99 {percentile(every, 0.99):.3f}  "
                  f"max {max(every) if every else float('nan'):.3f}")
            medians = [statistics.median(per) for per in e2e_ms if per]
            print("  per-client p50: " + ", ".join(f"{m:.3f}" for m in medians))
        print(f"daemon CPU over the {a.seconds:.0f} s after warm-up: {cpu_percent:.2f} % of one core")
        print(f"peak memory (VmHWM): {int(hwm) / 1024:.1f} MiB")
    finally:
        proc.terminate()
        try:
            rc = proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
        print(f"daemon exit code after SIGTERM: {rc}")
        if emu:
            emu.terminate()
            emu.wait(timeout=10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
