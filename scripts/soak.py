#!/usr/bin/env python3
"""Soak test of rackdetd: memory and descriptors over a long run under client churn.

Starts the daemon (path as the first argument) replaying a recording at maximum speed in a
loop (input "replay:LOG?rate=max&loop=1") with the real detector, and attaches four clients
for the whole run:

  healthy   subscribed to everything, reads all; its seq must strictly increase
  slow      small receive buffer, reads 4 KiB once a second (its queue overflows: drops)
  churn     connects, reads the hello, disconnects, five times a second
  stats     sends a stats request twice a second and waits for each reply

Every --interval seconds it samples the daemon's VmRSS (/proc/PID/status) and its open
descriptors (/proc/PID/fd). It prints the series, then the growth after the warm-up: the
median RSS (least descriptor count) of the last window against that of the first window
after the warm-up (windows of a minute, shorter for short runs), in percent. Exit status: 0 when the daemon
survived, stopped cleanly on SIGTERM, the clients saw what they should and neither RSS nor
descriptors grew by --max-growth percent (default 1) or more; 1 otherwise.

Python 3 standard library only. Example:
  python3 scripts/soak.py build/host-release/rackdetd --minutes 10 --nice 19
"""

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("daemon", help="the rackdetd binary, e.g. build/host-release/rackdetd")
    p.add_argument("--minutes", type=float, default=10.0, help="run time (default 10)")
    p.add_argument("--log", default=os.path.join(ROOT, "data/scans/dock-approach-rack-a-ust10lx.log.gz"),
                   help="the recording replayed in a loop")
    p.add_argument("--rate", default="max", help='replay rate: "max" (default) or a factor')
    p.add_argument("--models", default=os.path.join(ROOT, "models"), help="models directory")
    p.add_argument("--threads", type=int, default=1, help="detector threads (default 1: the machine is shared)")
    p.add_argument("--interval", type=float, default=5.0, help="seconds between samples (default 5)")
    p.add_argument("--warmup", type=float, default=60.0, help="seconds ignored at the start (default 60)")
    p.add_argument("--max-growth", type=float, default=1.0, help="failing growth in percent (default 1)")
    p.add_argument("--nice", type=int, default=0, help="niceness of the daemon (default 0)")
    p.add_argument("--every", type=float, default=30.0, help="print one sample per this many seconds (default 30)")
    return p.parse_args()


def connect(path, timeout=20.0):
    end = time.monotonic() + timeout
    while True:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            s.connect(path)
            return s
        except OSError:
            s.close()
            if time.monotonic() > end:
                raise
            time.sleep(0.05)


class Clients:
    """The four clients, each in a thread; problems are collected in `errors`."""

    def __init__(self, path):
        self.path = path
        self.stop = threading.Event()
        self.errors = []
        self.healthy_messages = 0
        self.healthy_last_seq = 0
        self.slow_bytes = 0
        self.churn_cycles = 0
        self.stats_replies = 0
        self.last_stats = None
        self.lock = threading.Lock()
        self.threads = [threading.Thread(target=f, daemon=True)
                        for f in (self.healthy, self.slow, self.churn, self.stats)]

    def start(self):
        for t in self.threads:
            t.start()

    def join(self):
        self.stop.set()
        for t in self.threads:
            t.join(timeout=10)

    def error(self, what):
        with self.lock:
            if len(self.errors) < 20:
                self.errors.append(what)

    def healthy(self):
        try:
            s = connect(self.path)
            s.settimeout(30)
            f = s.makefile("rb")
            while not self.stop.is_set():
                line = f.readline()
                if not line:
                    if not self.stop.is_set():
                        self.error("healthy: the daemon closed the connection")
                    return
                m = json.loads(line)
                if m.get("type") == "detection":
                    if m["seq"] <= self.healthy_last_seq:
                        self.error("healthy: seq %d after %d" % (m["seq"], self.healthy_last_seq))
                    self.healthy_last_seq = m["seq"]
                    self.healthy_messages += 1
            s.close()
        except Exception as e:  # noqa: BLE001 - any failure is a finding
            if not self.stop.is_set():
                self.error("healthy: %r" % e)

    def slow(self):
        try:
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            s.connect(self.path)
            s.settimeout(30)
            while not self.stop.wait(1.0):
                data = s.recv(4096)
                if not data:
                    self.error("slow: the daemon closed the connection")
                    return
                self.slow_bytes += len(data)
            s.close()
        except Exception as e:  # noqa: BLE001
            if not self.stop.is_set():
                self.error("slow: %r" % e)

    def churn(self):
        while not self.stop.wait(0.2):
            try:
                s = connect(self.path)
                s.settimeout(30)
                hello = s.makefile("rb").readline()
                if json.loads(hello).get("type") != "hello":
                    self.error("churn: first message is not a hello: %r" % hello[:80])
                s.close()
                self.churn_cycles += 1
            except Exception as e:  # noqa: BLE001
                if not self.stop.is_set():
                    self.error("churn: %r" % e)

    def stats(self):
        try:
            s = connect(self.path)
            s.settimeout(30)
            f = s.makefile("rb")
            s.sendall(b'{"request":"subscribe","types":[],"id":"q"}\n')
            n = 0
            while not self.stop.wait(0.5):
                n += 1
                s.sendall(('{"request":"stats","id":%d}\n' % n).encode())
                while True:
                    line = f.readline()
                    if not line:
                        self.error("stats: the daemon closed the connection")
                        return
                    m = json.loads(line)
                    if m.get("type") == "reply" and m.get("id") == n:
                        self.last_stats = m
                        self.stats_replies += 1
                        break
            s.close()
        except Exception as e:  # noqa: BLE001
            if not self.stop.is_set():
                self.error("stats: %r" % e)


def sample(pid):
    rss = None
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1])  # kB
    fds = len(os.listdir("/proc/%d/fd" % pid))
    return rss, fds


def growth(series, index, warmup_s, duration_s, aggregate):
    """`aggregate` of the last window against that of the first window after the warm-up,
    in percent (a minute each; a third of the remaining run when shorter)."""
    window = min(60.0, max((duration_s - warmup_s) / 3.0, 1.0))
    first = [s[index] for s in series if warmup_s <= s[0] < warmup_s + window]
    last = [s[index] for s in series if s[0] >= series[-1][0] - window]
    if not first or not last:
        return None, None, None
    base, final = aggregate(first), aggregate(last)
    return base, final, 100.0 * (final - base) / base


def main():
    a = parse_args()
    # A SIGTERM to the soak stops the daemon too (through the finally below).
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    duration = a.minutes * 60.0
    warmup = min(a.warmup, duration / 3.0)
    tmp = tempfile.mkdtemp(prefix="rackdet-soak-")
    sock = os.path.join(tmp, "d.sock")
    config = os.path.join(tmp, "soak.toml")
    with open(config, "w") as f:
        f.write('[input]\nuri = "replay:%s?rate=%s&loop=1"\n' % (os.path.abspath(a.log), a.rate))
        f.write('[output]\nsocket = "%s"\nstatus_interval_s = 1.0\nclient_queue = 64\n' % sock)
        f.write('[detector]\nmodels_dir = "%s"\nthreads = %d\n' % (os.path.abspath(a.models), a.threads))
        f.write('[log]\nlevel = "info"\n')
    log_path = os.path.join(tmp, "daemon.log")
    log = open(log_path, "w")
    nice = a.nice
    daemon = subprocess.Popen([a.daemon, "--config", config], stdout=log, stderr=subprocess.STDOUT,
                              preexec_fn=(lambda: os.nice(nice)) if nice else None)
    print("soak: %s, %s replayed at rate=%s, %.1f min, sampling every %.0f s (log %s)"
          % (a.daemon, os.path.basename(a.log), a.rate, a.minutes, a.interval, log_path), flush=True)
    clients = Clients(sock)
    ok = True
    series = []  # (t, rss_kb, fds, scans_received, processed, dropped, client drops)
    try:
        connect(sock).close()  # listening
        clients.start()
        t0 = time.monotonic()
        next_sample = t0
        while True:
            now = time.monotonic()
            if daemon.poll() is not None:
                print("soak: the daemon exited with %s" % daemon.returncode)
                ok = False
                break
            if now >= next_sample:
                rss, fds = sample(daemon.pid)
                st = clients.last_stats or {}
                series.append((now - t0, rss, fds, st.get("scans_received", 0), st.get("scans_processed", 0),
                               st.get("scans_dropped", 0), st.get("client_messages_dropped", 0)))
                next_sample += a.interval
                if now - t0 >= duration:
                    break
            time.sleep(max(0.0, min(next_sample - time.monotonic(), 1.0)))
    finally:
        clients.join()
        if daemon.poll() is None:
            daemon.send_signal(signal.SIGTERM)
            try:
                rc = daemon.wait(timeout=30)
            except subprocess.TimeoutExpired:
                daemon.kill()
                rc = daemon.wait()
            if rc != 0:
                print("soak: the daemon exited with %d after SIGTERM (expected 0)" % rc)
                ok = False
        log.close()

    print("\n%8s %10s %5s %10s %10s %10s %10s" % ("t [s]", "VmRSS[kB]", "fds", "received", "processed",
                                                  "dropped", "cl.drops"))
    shown = -1e9
    for i, s in enumerate(series):
        if s[0] - shown >= a.every - 1e-6 or i == len(series) - 1:
            print("%8.0f %10d %5d %10d %10d %10d %10d" % s)
            shown = s[0]
    if len(series) >= 2:
        # RSS: the median of each window (a sample may catch a transient allocation);
        # descriptors: the least (a sample may catch the churn client's connection), the
        # floor a leak raises.
        rss_base, rss_final, rss_growth = growth(series, 1, warmup, series[-1][0], statistics.median)
        fd_base, fd_final, fd_growth = growth(series, 2, warmup, series[-1][0], min)
        rss_all = [s[1] for s in series if s[0] >= warmup]
        print("\nafter the %.0f s warm-up: VmRSS %.0f -> %.0f kB (%+.2f %%; min %d, max %d, median %d), "
              "descriptors %d -> %d (%+.2f %%)"
              % (warmup, rss_base, rss_final, rss_growth, min(rss_all), max(rss_all),
                 statistics.median(rss_all), fd_base, fd_final, fd_growth))
        if rss_growth >= a.max_growth or fd_growth >= a.max_growth:
            print("soak: growth of %.2f %% (RSS) / %.2f %% (fds) is at least %.1f %%"
                  % (rss_growth, fd_growth, a.max_growth))
            ok = False
    else:
        ok = False
    print("clients: healthy %d detections (last seq %d), slow %d bytes, churn %d connections, %d stats replies"
          % (clients.healthy_messages, clients.healthy_last_seq, clients.slow_bytes, clients.churn_cycles,
             clients.stats_replies))
    if clients.errors:
        ok = False
        for e in clients.errors:
            print("client problem: %s" % e)
    if clients.healthy_messages == 0 or clients.stats_replies == 0 or clients.churn_cycles == 0:
        print("soak: a client got nothing")
        ok = False
    print("soak: %s" % ("PASS" if ok else "FAIL"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
