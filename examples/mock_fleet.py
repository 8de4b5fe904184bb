"""Run a fleet of mock vehicles and time N concurrent uploads through plain pymavlink.

    python examples/mock_fleet.py --vehicles 16 --items 500 [--flavour px4] [--loss 0.05]
    python examples/mock_fleet.py --serve     # vehicles in a `sitl-mocks serve` process, CPU measured

Prints the wall time for all uploads together and the slowest single one, as the
vehicles measured them (MISSION_COUNT -> final MISSION_ACK).  With ``--serve`` the
vehicles run in their own process, so the ground stations here do not share its
interpreter, and the vehicle process's CPU time per item is printed.
"""

from __future__ import annotations

import argparse
import os
import re
import socket
import subprocess
import sys
import threading
import time

from pymavlink.dialects.v20 import common as mavlink2

from sitl_mocks import Faults, MockFleet


def upload(port: int, sysid: int, items: int, flavour: str, timeout: float = 60.0) -> int | None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.1)
    mav = mavlink2.MAVLink(None, 245, 190)
    addr = ("127.0.0.1", port)

    def send(msg) -> None:
        sock.sendto(msg.pack(mav), addr)
        mav.seq = (mav.seq + 1) % 256

    def item(seq: int):
        lat, lon, frame = -35.36 + (seq // 20) * 1e-4, 149.16 + (seq % 20) * 1e-4, 6
        if flavour == "ardupilot" and seq == 0:
            frame = 0  # home placeholder
        return mav.mission_item_int_encode(sysid, 1, seq, frame, 16, int(seq == 0), 1, 0, 0, 0, 0,
                                           int(lat * 1e7), int(lon * 1e7), -5.0, 0)

    try:
        send(mav.heartbeat_encode(6, 8, 0, 0, 4, 3))
        send(mav.mission_count_encode(sysid, 1, items, 0))
        deadline = time.monotonic() + timeout
        last = time.monotonic()
        while time.monotonic() < deadline:
            try:
                data, _ = sock.recvfrom(65535)
            except socket.timeout:
                if time.monotonic() - last > 1.0:
                    send(mav.mission_count_encode(sysid, 1, items, 0))
                    last = time.monotonic()
                continue
            for msg in mav.parse_buffer(data) or []:
                kind = msg.get_type()
                if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
                    send(item(msg.seq))
                    last = time.monotonic()
                elif kind == "MISSION_ACK" and msg.type != 13:  # INVALID_SEQUENCE: a late duplicate, ignore
                    return msg.type
        return None
    finally:
        sock.close()


def serve_and_measure(args: argparse.Namespace) -> None:
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mocks", "serve", "--vehicles", str(args.vehicles),
                             "--base-port", "0", "--flavour", args.flavour, "--loss", str(args.loss),
                             "--seed", str(args.seed), "--duration", "120"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        ports = [int(re.search(r":(\d+)$", proc.stdout.readline().strip()).group(1)) for _ in range(args.vehicles)]

        def cpu_s() -> float:
            fields = open(f"/proc/{proc.pid}/stat").read().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

        results: dict[int, int | None] = {}
        threads = [threading.Thread(target=lambda i=i, p=p: results.__setitem__(
            i, upload(p, i + 1, args.items, args.flavour))) for i, p in enumerate(ports)]
        cpu0, t0 = cpu_s(), time.monotonic()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall, cpu = time.monotonic() - t0, cpu_s() - cpu0
        accepted = sum(1 for r in results.values() if r == 0)
        print(f"{args.vehicles} vehicles x {args.items} items ({args.flavour}, loss {args.loss}, own process): "
              f"{accepted}/{args.vehicles} accepted in {wall:.2f} s wall; vehicle process CPU {cpu:.2f} s = "
              f"{cpu / (args.vehicles * args.items) * 1e6:.0f} us per item")
    finally:
        proc.terminate()
        proc.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=16)
    parser.add_argument("--items", type=int, default=500)
    parser.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot")
    parser.add_argument("--loss", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--serve", action="store_true", help="run the vehicles in a sitl-mocks serve process")
    args = parser.parse_args()
    if args.serve:
        serve_and_measure(args)
        return
    faults = Faults(loss_up=args.loss, loss_down=args.loss)
    with MockFleet(n=args.vehicles, flavour=args.flavour, faults=faults, seed=args.seed, rerequest_s=0.1) as fleet:
        results: dict[int, int | None] = {}
        threads = [threading.Thread(target=lambda v=v: results.__setitem__(
            v.system_id, upload(v.port, v.system_id, args.items, args.flavour))) for v in fleet]
        t0 = time.monotonic()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall = time.monotonic() - t0
        accepted = sum(1 for r in results.values() if r == 0)
        slowest = max((v.upload_log[-1]["duration_s"] for v in fleet if v.upload_log), default=float("nan"))
        held = min(len(v.mission_items()) for v in fleet)
        rerequests = sum(v.stats["rerequests"] for v in fleet)
        print(f"re-requests {rerequests}, items received {sum(v.stats['items_received'] for v in fleet)}")
        print(f"{args.vehicles} vehicles x {args.items} items ({args.flavour}, loss {args.loss}): "
              f"{accepted}/{args.vehicles} accepted in {wall:.2f} s wall, slowest upload {slowest:.2f} s, "
              f"fewest items held {held}")


if __name__ == "__main__":
    main()
