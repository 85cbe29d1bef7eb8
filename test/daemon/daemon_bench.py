#!/usr/bin/env python3
"""End-to-end latency of rackdetd (scan received -> message written, as the daemon measures
it) with N clients reading, and the daemon's peak memory (VmHWM).

    python3 test/daemon_bench.py BUILD_DIR/rackdetd --input replay:LOG?loop=1 [--config F]
           [--clients 4] [--seconds 20]
    python3 test/daemon_bench.py BUILD_DIR/rackdetd_fake --input fake:40   (loop overhead only)
"""
import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("daemon")
    ap.add_argument("--input", required=True)
    ap.add_argument("--config")
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=20.0)
    a = ap.parse_args()

    tmp = tempfile.mkdtemp(prefix="rackdetd-bench-")
    sock_path = os.path.join(tmp, "d.sock")
    args = [a.daemon, "--input", a.input, "--socket", sock_path, "--log-level", "warning"]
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
        stop = threading.Event()

        def reader(i):
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.connect(sock_path)
            f = s.makefile("rb")
            while not stop.is_set():
                line = f.readline()
                if not line:
                    return
                if b'"type":"detection"' in line:
                    counts[i] += 1

        threads = [threading.Thread(target=reader, args=(i,), daemon=True) for i in range(a.clients)]
        for t in threads:
            t.start()
        time.sleep(a.seconds)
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
        print(f"clients {a.clients}, {a.seconds:.0f} s: scans received {stats['scans_received']}, "
              f"processed {stats['scans_processed']}, dropped {stats['scans_dropped']}, "
              f"client drops {stats['client_messages_dropped']}, per-client detections {counts}")
        print(f"latency ms: p50 {lat['p50']:.3f}  p99 {lat['p99']:.3f}  max {lat['max']:.3f}  "
              f"(detector mean {stats['processing_ms']['mean']:.3f} ms)")
        print(f"peak memory (VmHWM): {int(hwm) / 1024:.1f} MiB")
    finally:
        proc.terminate()
        try:
            rc = proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
        print(f"daemon exit code after SIGTERM: {rc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
