"""Real ArduSub SITL instances for the optional SITL test and ``benchmarks/sitl_run.py``: where the
binary is, a small sea-level scenario, the processes (each in its own folder, all stopped on the
way out) and an independent listener on each vehicle's second link.

The SITL is not part of this project: build ArduPilot's ``ardusub`` for the ``sitl`` board yourself
(``./waf configure --board sitl && ./waf sub``), then point ``ARDUSUB_SITL`` at
``build/sitl/bin/ardusub``.  Its defaults file is ``Tools/autotest/default_params/sub.parm`` of the
same tree, found from the binary's path, or named by ``ARDUPILOT_DEFAULTS``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import threading
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from live_helpers import water_grid
from missionplan.scenario import scenario_from_dict


def sitl_paths(binary: str | None = None, defaults: str | None = None) -> tuple[Path, Path] | None:
    """(ardusub binary, sub.parm): the ones given, else ``ARDUSUB_SITL`` and ``ARDUPILOT_DEFAULTS``
    (by default the sub.parm of the binary's own tree); None when either is not there."""
    binary = binary or os.environ.get("ARDUSUB_SITL")
    if not binary or not Path(binary).is_file() or not os.access(binary, os.X_OK):
        return None
    defaults = defaults or os.environ.get("ARDUPILOT_DEFAULTS")
    if not defaults:
        # <tree>/build/sitl/bin/ardusub -> <tree>/Tools/autotest/default_params/sub.parm
        tree = Path(binary).resolve().parents[3]
        defaults = tree / "Tools" / "autotest" / "default_params" / "sub.parm"
    return (Path(binary), Path(defaults)) if Path(defaults).is_file() else None


# A sea-level home (ArduPilot's autotest location off the Californian coast): at an inland home
# (CMAC, 584 m) the simulated sub cannot dive.
HOME = (33.810313, -118.393867)
SCENARIO = """
name = "sitl-small"
seed = 1
[origin]
lat = {lat}
lon = {lon}
[area]
polygon = [[0.0, 0.0], [0.0, {size}], [{size}, {size}], [{size}, 0.0]]
[value_map]
cell_size = 0.05
uniform = 0.5
[subregions]
nx = 2
ny = 2
[[vehicle_classes]]
name = "sub"
count = {n}
detection_radius_nmi = {radius}
speed_kn = 1.944          # 1 m/s: ArduSub drives at WPNAV_SPEED (100 cm/s) and skips DO_CHANGE_SPEED
depth_m = 3.0
endurance_nmi = 20.0
dwell_s = 5.0
firmware = "ardupilot"
vehicle_type = "submarine"
serves = "all"
[start]
position = [0.0, 0.0]
[planner]
safety_margin_nmi = 0.02
coverage_grid_nmi = 0.02
generations = 200
"""
GS_SYSTEM_ID = 255  # ArduSub's MAV_GCS_SYSID by default: its GCS failsafe listens for this one
LISTENER_SYSTEM_ID = 250  # the independent listener: not a GCS the failsafe counts
INSTANCE_BASE = 40  # SITL -I: ports 5760 + 10 * I; clear of instances started by hand (0, 1, ...)
# A 100 Ah battery (the default 3.3 Ah empties in a quarter of an hour of driving), and telemetry
# streams of 1-2 Hz on both links (MAV1_* is SERIAL0, MAV2_* SERIAL1): at --speedup 10 the
# default rates (up to 10 Hz of simulated time) come a hundred times a second per stream, all
# parsed in the process that must also keep up the heartbeat (and the SITL was seen to leave out
# messages, an ack, a MISSION_ITEM_REACHED, on both links, at those rates).
EXTRA_PARAMS = "BATT_CAPACITY 100000\n" + "".join(
    f"MAV{link}_{stream} {rate}\n" for link in (1, 2)
    for stream, rate in (("RAW_SENS", 0), ("EXT_STAT", 1), ("RC_CHAN", 0), ("RAW_CTRL", 0), ("POSITION", 2),
                         ("EXTRA1", 1), ("EXTRA2", 1), ("EXTRA3", 1)))

def scenario_for(n: int, home=HOME, *, size_nmi: float = 0.6, radius_nmi: float = 0.1):
    """``n`` submarines on a square of open water ``size_nmi`` a side whose corner is ``home``."""
    text = SCENARIO.format(lat=home[0], lon=home[1], n=n, size=size_nmi, radius=radius_nmi)
    return scenario_from_dict(tomllib.loads(text), "sitl-small.toml")


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# --- the SITL instances -------------------------------------------------------------------------------

class SitlFleet:
    """``n`` ardusub processes, each in its own folder; :meth:`stop` (and leaving the ``with``) ends them all."""

    def __init__(self, binary: str | Path, defaults: str | Path, n: int, *, speedup: float, home, folder: Path,
                 instance_base: int = INSTANCE_BASE):
        self.binary, self.defaults = Path(binary), Path(defaults)
        self.n, self.speedup, self.home = n, float(speedup), home
        self.folder = folder
        self.instance_base = instance_base
        self.gs_ports = [free_udp_port() for _ in range(n)]
        self.listen_ports = [free_udp_port() for _ in range(n)]
        self.procs: list[subprocess.Popen | None] = []
        self.killed_at: dict[int, float] = {}

    def __enter__(self) -> "SitlFleet":
        self.folder.mkdir(parents=True, exist_ok=True)
        extra = self.folder / "extra.parm"
        extra.write_text(EXTRA_PARAMS)
        try:
            for i in range(self.n):
                rundir = self.folder / f"inst{i}"
                rundir.mkdir(parents=True, exist_ok=True)
                args = [str(self.binary), "-w", "--model", "vectored", "--speedup", f"{self.speedup:g}",
                        f"-I{self.instance_base + i}", "--sysid", str(i + 1), "--sim-address=127.0.0.1",
                        "--defaults", f"{self.defaults},{extra}",
                        "--home", f"{self.home[0]},{self.home[1]},0,0",
                        "--serial0", f"udpclient:127.0.0.1:{self.gs_ports[i]}",
                        "--serial1", f"udpclient:127.0.0.1:{self.listen_ports[i]}"]
                log = open(rundir / "stdout.log", "wb")  # noqa: SIM115 - closed with the process
                self.procs.append(subprocess.Popen(args, cwd=rundir, stdout=log, stderr=subprocess.STDOUT,
                                                   stdin=subprocess.DEVNULL, start_new_session=True))
                log.close()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def connection(self, i: int) -> str:
        return f"udpin:127.0.0.1:{self.gs_ports[i]}"

    def kill(self, i: int) -> None:
        """The vehicle of instance ``i`` goes silent: its process is stopped."""
        proc = self.procs[i]
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            self.killed_at[i] = time.monotonic()
            try:
                proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5.0)

    def exited(self) -> list[tuple[int, int]]:
        """(instance, exit status) of every instance that ended without being stopped here."""
        return [(i, p.returncode) for i, p in enumerate(self.procs)
                if p is not None and p.poll() is not None and i not in self.killed_at]

    def stop(self) -> None:
        for proc in self.procs:
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        for i, proc in enumerate(self.procs):
            if proc is None:
                continue
            try:
                proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5.0)


# --- an independent listener -----------------------------------------------------------------------

@dataclass
class Heard:
    """What one vehicle said on the listener's link."""

    system_id: int
    fix: tuple | None = None  # (lat, lon, rel_alt_m, time_boot_s)
    armed: bool = False
    reached: list = field(default_factory=list)  # (wall t, seq, lat, lon, armed)
    track: list = field(default_factory=list)  # (wall t, lat, lon, rel_alt_m)
    texts: list = field(default_factory=list)  # (wall t, text)
    first_current: int | None = None  # the first MISSION_CURRENT seq while its mission was ACTIVE
    boot_s: list = field(default_factory=list)  # (wall t, vehicle's time since boot)
    battery: int | None = None


class Listener:
    """Reads each vehicle's second link (pymavlink, its own sockets) on a thread: positions, items
    reached, armed state, STATUSTEXT.  It says it is system 250 (a heartbeat a second, so a vehicle
    keeps talking to it), which ArduSub's GCS failsafe does not count."""

    def __init__(self, connections: dict[int, str]):
        from pymavlink import mavutil

        self.heard = {sid: Heard(sid) for sid in connections}
        self.conns = {sid: mavutil.mavlink_connection(c, source_system=LISTENER_SYSTEM_ID, source_component=191)
                      for sid, c in connections.items()}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="sitl-listener")

    def __enter__(self) -> "Listener":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=3.0)
        for c in self.conns.values():
            c.close()

    def _run(self) -> None:
        from pymavlink import mavutil

        last_beat, asked = 0.0, set()
        while not self._stop.is_set():
            now = time.monotonic()
            if now - last_beat >= 1.0:
                last_beat = now
                for sid, c in self.conns.items():
                    with contextlib.suppress(OSError):
                        c.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID,
                                             0, 0, 0)
                        if sid not in asked and getattr(c, "target_system", 0):
                            # positions five times a second of the vehicle's time on this link
                            c.mav.command_long_send(sid, 1, 511, 0, 33, 200_000, 0, 0, 0, 0, 0)
            got = False
            for sid, c in self.conns.items():
                for _ in range(200):
                    try:
                        msg = c.recv_msg()
                    except OSError:
                        msg = None
                    if msg is None:
                        break
                    got = True
                    if msg.get_srcSystem() == sid:
                        self._note(self.heard[sid], msg, asked)
            if not got:
                time.sleep(0.005)

    def _note(self, h: Heard, msg, asked: set) -> None:
        t = time.monotonic()
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            h.armed = bool(msg.base_mode & 128)
        elif kind == "GLOBAL_POSITION_INT":
            asked.add(h.system_id)
            h.fix = (msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1000.0, msg.time_boot_ms / 1000.0)
            h.track.append((t, h.fix[0], h.fix[1], h.fix[2]))
            h.boot_s.append((t, msg.time_boot_ms / 1000.0))
        elif kind == "MISSION_ITEM_REACHED" and h.fix is not None:
            h.reached.append((t, int(msg.seq), h.fix[0], h.fix[1], h.armed))
        elif kind == "MISSION_CURRENT" and h.first_current is None and getattr(msg, "mission_state", 0) == 3:
            h.first_current = int(msg.seq)
        elif kind == "STATUSTEXT":
            h.texts.append((t, msg.text))
        elif kind == "SYS_STATUS" and msg.battery_remaining >= 0:
            h.battery = int(msg.battery_remaining)

    def effective_speedup(self) -> float | None:
        """The vehicles' clock against ours, over the whole run (the SITL's speed on this machine)."""
        rates = []
        for h in self.heard.values():
            if len(h.boot_s) >= 2 and h.boot_s[-1][0] - h.boot_s[0][0] > 5.0:
                rates.append((h.boot_s[-1][1] - h.boot_s[0][1]) / (h.boot_s[-1][0] - h.boot_s[0][0]))
        return float(np.median(rates)) if rates else None


# --- judging ---------------------------------------------------------------------------------------

def judge(search, heard: dict[int, Heard], step_nmi: float = 0.01, tol_m: float = 15.0):
    """(share of a grid over the water within the detection radius of a position where a vehicle
    reported an item reached while armed, points reached by more than one vehicle, points never reached)."""
    grid = water_grid(search.water, step_nmi)
    covered = np.zeros(len(grid), dtype=bool)
    radius = float(np.min(search.radius))
    by_point: dict[int, set[int]] = {}
    tol_nmi = tol_m / 1852.0
    for h in heard.values():
        for _, _, lat, lon, armed in h.reached:
            if not armed:
                continue
            xy = search.frame.lonlat_to_xy_array(np.array([[lon, lat]]))[0]
            covered |= np.hypot(grid[:, 0] - xy[0], grid[:, 1] - xy[1]) <= radius
            d = np.hypot(search.points[:, 0] - xy[0], search.points[:, 1] - xy[1])
            j = int(np.argmin(d))
            if d[j] <= tol_nmi:
                by_point.setdefault(j, set()).add(h.system_id)
    twice = sorted(p for p, who in by_point.items() if len(who) > 1)
    never = sorted(set(range(search.n_points)) - set(by_point))
    return float(covered.mean()) if len(grid) else 1.0, twice, never


def track_visits(search, heard: dict[int, Heard], tol_m: float = 5.0) -> dict[int, set[int]]:
    """Detection point -> the system ids whose GLOBAL_POSITION_INT track came within ``tol_m`` of it
    (ArduSub counts a waypoint reached within WPNAV_RADIUS, 2 m; the track is sampled five times a
    second of its clock, 0.2 m apart at 1 m/s)."""
    out: dict[int, set[int]] = {}
    tol_nmi = tol_m / 1852.0
    for sid, h in heard.items():
        if not h.track:
            continue
        lonlat = np.array([[lon, lat] for _, lat, lon, _ in h.track])
        xy = search.frame.lonlat_to_xy_array(lonlat)
        for j, p in enumerate(search.points):
            if np.min(np.hypot(xy[:, 0] - p[0], xy[:, 1] - p[1])) <= tol_nmi:
                out.setdefault(j, set()).add(sid)
    return out
