"""Wall time of a 16-vehicle x 500-item upload (verified by read-back), beside one vehicle's, same run.

    python benchmarks/upload_fleet.py                      # loss-free and 10 % loss; zero and SITL-like latency
    python benchmarks/upload_fleet.py --delay-ms 0 --loss 0 --repeat 5

The mock vehicles (sitl_mocks.MockFleet) run in a child process, as real
vehicles are separate machines: in one process they would share the
uploader's interpreter lock, and the number would measure the mocks.  After
every upload the child is asked what each vehicle holds, and that is compared
with the plan here (count, commands, degE7 positions), independently of
dispatch's own read-back.  Each figure is the median of ``--repeat`` runs.

Two link latencies by default.  0 ms: loopback as fast as the two processes
can go, where every message costs CPU on both sides and nothing else, so sixteen
uploads cost sixteen times the CPU of one: the "CPU floor" column is the least
wall time that CPU allows on this machine's cores ((uploader + mocks CPU) /
cores, or the busier side alone), whatever the uploader's concurrency.  1.5 ms
each way: the pace of a real ArduSub SITL on loopback (300 items in about 1.0 s,
docs/firmware-notes.md §6), where a vehicle, not the
CPU, sets the pace, as with every real vehicle and radio.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import sys
import time

import numpy as np

from dispatch import Fleet, VehicleLink, upload_fleet
from missionplan.mission import Autopilot, Mission, MissionItem


def _serve(n: int, sysid_base: int, loss: float, delay_s: float, seed: int, conn) -> None:
    from sitl_mocks import Faults, MockFleet

    faults = Faults(loss_up=loss, loss_down=loss, delay_s=delay_s)
    with MockFleet(n=n, system_id_base=sysid_base, faults=faults, seed=seed) as fleet:
        conn.send([(v.connection, v.system_id) for v in fleet.vehicles])
        while True:
            request = conn.recv()
            if request is None:
                return
            if request == "cpu":
                conn.send(time.process_time())
                continue
            conn.send([[(i["seq"], i["command"], i["x"], i["y"]) for i in fleet.vehicles[k - sysid_base]
                        .mission_items(0)] for k in request])


def make_mission(n_items: int, rng: np.random.Generator) -> Mission:
    lat0, lon0 = 20.0 + rng.uniform(-1, 1), 115.0 + rng.uniform(-1, 1)
    items = tuple(MissionItem(command=16, frame=3, param1=float(i % 3), x=lat0 + (i // 25) * 1e-3,
                              y=lon0 + (i % 25) * 1.1e-3, z=-float(5 + i % 50)) for i in range(n_items))
    return Mission(items=items, home=(lat0, lon0, 0.0), autopilot=Autopilot.ARDUPILOT)


def _holds(got: list[tuple], mission: Mission) -> bool:
    if len(got) != len(mission.items) + 1:  # ArduPilot: home at seq 0
        return False
    return all(g[0] == k + 1 and g[1] == int(m.command) and g[2] == round(m.x * 1e7) and g[3] == round(m.y * 1e7)
               for k, (g, m) in enumerate(zip(got[1:], mission.items)))


class Mocks:
    """The mock vehicles, spread over ``processes`` child processes."""

    def __init__(self, n: int, processes: int, loss: float, delay_s: float, seed: int):
        sizes = [n // processes + (1 if k < n % processes else 0) for k in range(processes)]
        self.children, self.links, self.owner = [], [], {}
        base = 1
        for k, size in enumerate(s for s in sizes if s):
            a, b = mp.Pipe()
            child = mp.Process(target=_serve, args=(size, base, loss, delay_s, seed + k, b), daemon=True)
            child.start()
            self.children.append((child, a))
            base += size
        for child, a in self.children:
            for conn_str, sysid in a.recv():
                self.links.append((conn_str, sysid))
                self.owner[sysid] = a

    def held(self, sysids: list[int]) -> list[list[tuple]]:
        out = {}
        for _, a in self.children:
            mine = [s for s in sysids if self.owner[s] is a]
            if mine:
                a.send(mine)
                out.update(zip(mine, a.recv()))
        return [out[s] for s in sysids]

    def cpu(self) -> float:
        """CPU seconds the mock processes have used so far."""
        total = 0.0
        for _, a in self.children:
            a.send("cpu")
            total += a.recv()
        return total

    def close(self) -> None:
        for child, a in self.children:
            a.send(None)
            child.join(timeout=10)


def measure(links: list[tuple[str, int]], mocks: Mocks, n_items: int, rng, *, adaptive: bool, retries: int,
            backend: str) -> tuple[float, float, float, int, int]:
    """One upload of every vehicle in ``links``: (wall s, uploader CPU s, mocks CPU s, verified, confirmed)."""
    fleet = Fleet(tuple(VehicleLink(f"uuv{k + 1}", c, s) for k, (c, s) in enumerate(links)))
    missions = {v.name: make_mission(n_items, rng) for v in fleet.vehicles}
    mock_cpu0 = mocks.cpu()
    t0, c0 = time.perf_counter(), time.process_time()
    report = upload_fleet(missions, fleet, adaptive=adaptive, retries=retries, backend=backend,
                          heartbeat_timeout=10.0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    mock_cpu = mocks.cpu() - mock_cpu0
    held = mocks.held([s for _, s in links])
    confirmed = sum(1 for v, got in zip(fleet.vehicles, held) if _holds(got, missions[v.name]))
    verified = sum(1 for v in report.vehicles if v.ok)
    for v in report.failed():
        print(f"    {v.line()}", file=sys.stderr)
    # a vehicle reported verified must hold its plan
    assert all(_holds(got, missions[v.name]) for v, got, r in zip(fleet.vehicles, held, report.vehicles) if r.ok)
    return wall, cpu, mock_cpu, verified, confirmed


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vehicles", type=int, default=16)
    p.add_argument("--items", type=int, default=500)
    p.add_argument("--loss", type=float, nargs="*", default=[0.0, 0.1], help="loss each way, one row per value")
    p.add_argument("--delay-ms", type=float, nargs="*", default=[0.0, 1.5],
                   help="mock link delay per direction, one row per value")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--retries", type=int, default=10)
    p.add_argument("--fixed-timeout", action="store_true", help="QGC's fixed 1.5 s timeout instead of adaptive")
    p.add_argument("--backend", default="pymavlink", choices=("pymavlink", "mavsdk"))
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--mock-processes", type=int, default=1,
                   help="spread the mock vehicles over this many processes (each is one Python thread)")
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    adaptive = not args.fixed_timeout and args.backend == "pymavlink"  # MAVSDK's timeout is fixed
    cores = os.cpu_count() or 1
    print(f"# {args.vehicles} vehicles x {args.items} items, verified by read-back; backend {args.backend}, "
          f"{'adaptive' if adaptive else 'fixed 1.5 s'} timeout, {args.retries} retries; mocks in "
          f"{args.mock_processes} process(es); {cores} cores; median of {args.repeat}")
    print(f"{'delay ms':>8} {'loss':>5} {'1 vehicle s':>12} {f'{args.vehicles} vehicles s':>13} {'ratio':>6} "
          f"{'verified':>9} {'confirmed':>9} {'uploader CPU s':>14} {'mocks CPU s':>11} {'CPU floor s':>11}")
    for delay_ms in args.delay_ms:
        for loss in args.loss:
            mocks = Mocks(args.vehicles, args.mock_processes, loss, delay_ms / 1000, args.seed)
            try:
                links = mocks.links
                rows = []
                for _ in range(args.repeat):
                    t1 = measure(links[:1], mocks, args.items, rng, adaptive=adaptive, retries=args.retries,
                                 backend=args.backend)[0]
                    rows.append((t1,) + measure(links, mocks, args.items, rng, adaptive=adaptive,
                                                retries=args.retries, backend=args.backend))
                t1, tn, cpu, mock_cpu = (statistics.median(r[k] for r in rows) for k in range(4))
                floor = max(cpu, mock_cpu, (cpu + mock_cpu) / cores)
                print(f"{delay_ms:8g} {loss:5.2f} {t1:12.2f} {tn:13.2f} {tn / t1:6.2f} "
                      f"{min(r[4] for r in rows):>5}/{args.vehicles:<3} {min(r[5] for r in rows):>5}/{args.vehicles:<3} "
                      f"{cpu:14.2f} {mock_cpu:11.2f} {floor:11.2f}", flush=True)
            finally:
                mocks.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
