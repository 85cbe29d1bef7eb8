#!/usr/bin/env python3
"""Minimal rackdetd client (standard library only): prints each rack's pose and the robot's
pose in the rack frame (what a docking controller steers by). See docs/protocol.md.

    python3 docs/examples/client.py [/run/rackdet/rackdetd.sock] [--target rack-a]
"""
import json
import math
import socket
import sys


def main() -> int:
    args = sys.argv[1:]
    path = "/run/rackdet/rackdetd.sock"
    target = None
    if "--target" in args:
        i = args.index("--target")
        target = args[i + 1]
        del args[i:i + 2]
    if args:
        path = args[0]

    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.connect(path)
    stream = sock.makefile("rwb")

    def request(obj):
        stream.write((json.dumps(obj) + "\n").encode())
        stream.flush()

    if target:
        request({"request": "set_target", "rack": target, "id": "target"})

    for raw in stream:  # one JSON object per line
        msg = json.loads(raw)
        kind = msg["type"]
        if kind == "hello":
            print(f"rackdetd {msg['version']} protocol {msg['protocol']}, racks {msg['racks']}")
        elif kind == "detection":
            if not msg["detections"]:
                print(f"seq {msg['seq']}: no rack")
            for d in msg["detections"]:
                r = d["robot_in_rack"]
                print(f"seq {msg['seq']}: {d['rack']} at x={d['x']:.3f} y={d['y']:.3f} "
                      f"yaw={math.degrees(d['yaw']):.1f} deg (score {d['score']:.2f}); "
                      f"robot in rack x={r['x']:.3f} y={r['y']:.3f} yaw={math.degrees(r['yaw']):.1f} deg")
        elif kind == "reply" and not msg["ok"]:
            print(f"request {msg.get('id')} failed: {msg['error']}", file=sys.stderr)
        elif kind == "status" and msg["event"] == "shutdown":
            print("daemon stopping:", msg["reason"])
            return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
