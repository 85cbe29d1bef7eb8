#!/usr/bin/env python3
"""Compares two `rackdet replay` outputs (JSON Lines) scan by scan: the same racks on the
same scans, poses equal within a tolerance. Used to prove the armhf build detects what the
host build detects.

    compare_replays.py HOST.jsonl ARMHF.jsonl [--pos-mm 0.1] [--yaw-deg 0.01]
"""
import argparse
import json
import math
import sys


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--pos-mm", type=float, default=0.1)
    ap.add_argument("--yaw-deg", type=float, default=0.01)
    args = ap.parse_args()
    with open(args.a) as fa, open(args.b) as fb:
        a = [json.loads(line) for line in fa]
        b = [json.loads(line) for line in fb]
    problems = []
    if len(a) != len(b):
        problems.append(f"{len(a)} scans in {args.a}, {len(b)} in {args.b}")
    max_pos = max_yaw = 0.0
    detections = 0
    for i, (x, y) in enumerate(zip(a, b)):
        where = f"{x.get('source', '?')} scan {x.get('scan', i)}"
        if x["stamp"] != y["stamp"]:
            problems.append(f"{where}: stamps {x['stamp']} and {y['stamp']}")
        dx, dy = x["detections"], y["detections"]
        if [d["rack"] for d in dx] != [d["rack"] for d in dy]:
            problems.append(f"{where}: racks {[d['rack'] for d in dx]} and {[d['rack'] for d in dy]}")
            continue
        for d, e in zip(dx, dy):
            detections += 1
            pos = 1000.0 * math.hypot(d["x"] - e["x"], d["y"] - e["y"])
            yaw = math.degrees(abs(math.remainder(d["yaw"] - e["yaw"], 2 * math.pi)))
            max_pos, max_yaw = max(max_pos, pos), max(max_yaw, yaw)
            if pos > args.pos_mm or yaw > args.yaw_deg:
                problems.append(f"{where}: {d['rack']} differs by {pos:.4f} mm, {yaw:.5f} deg")
    print(f"compared {min(len(a), len(b))} scans, {detections} detections: "
          f"largest difference {max_pos:.3g} mm, {max_yaw:.3g} deg")
    for p in problems[:20]:
        print("  " + p)
    if problems:
        print(f"{len(problems)} difference(s) beyond {args.pos_mm} mm / {args.yaw_deg} deg", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
