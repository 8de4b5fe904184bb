"""The default backend: our own protocol engine over pymavlink's MAVLink 2 codec."""

from __future__ import annotations

import time
from dataclasses import dataclass

from .fleet import Fleet, VehicleLink
from .protocol import MissionClient
from .transport import Hub

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
# ArduPilot answers item requests in any order, so a read-back keeps this many in flight (as
# MAVProxy does); PX4 aborts a download on an out-of-order request and gets one at a time.
ARDUPILOT_DOWNLOAD_WINDOW = 5


@dataclass(frozen=True, slots=True)
class Heartbeat:
    autopilot: int
    vehicle_type: int
    component_id: int


class PymavlinkVehicle:
    """One vehicle's transfers (the interface both backends implement)."""

    def __init__(self, hub: Hub, link: VehicleLink, *, timeout: float, retries: int, adaptive: bool):
        self.link = link
        self.channel = hub.channel(link)
        self.client = MissionClient(self.channel, timeout=timeout, retries=retries, adaptive=adaptive)

    @property
    def link_error(self) -> str | None:
        return self.channel.link.error

    # Transfers are jobs (generators, see dispatch.jobs): call them with ``yield from``.
    def wait_heartbeat(self, timeout: float):
        seen = yield from self.channel.wait_heartbeat(timeout)
        if seen is None:
            return None
        return Heartbeat(seen.autopilot, seen.vehicle_type, seen.compid)

    def heard_systems(self) -> list[int]:
        return self.channel.other_systems()

    def clash(self) -> str | None:
        """Two senders answering as this vehicle's system id on its link, if heard."""
        seen = self.channel.heartbeat()
        if seen is None:
            return None
        addrs = seen.clash_addresses(time.monotonic())
        if len(addrs) > 1:
            shown = ", ".join(f"{a[0]}:{a[1]}" if isinstance(a, tuple) else str(a) for a in addrs)
            return (f"system id clash: {len(addrs)} vehicles answer as system {self.link.system_id} on "
                    f"{self.link.connection} (from {shown}); cannot tell which one holds the mission")
        return None

    def wait_clash(self, timeout: float):
        """Job: on a listening link, give a second sender with this system id a heartbeat period to show."""
        if not self.link.endpoint.listens:
            return None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            clash = self.clash()
            if clash:
                return clash
            yield 0.05
        return self.clash()

    def reboots(self) -> int:
        seen = self.channel.heartbeat()
        return seen.reboots if seen is not None else 0

    def wait_reboot(self, since: int, timeout: float):
        """Job: True once the vehicle's clock shows a restart after ``since`` reboots were counted."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.reboots() > since:
                return True
            yield 0.05
        return self.reboots() > since

    def expect_readback(self, on: bool) -> None:
        """With a read-back to follow, a lost final MISSION_ACK is worth only two nudges."""
        self.client.ack_retries = min(2, self.client.retries) if on else self.client.retries

    def upload(self, items, mission_type, progress=None):
        return (yield from self.client.upload(items, mission_type, progress))

    def download(self, mission_type, progress=None):
        seen = self.channel.heartbeat()
        ardupilot = seen is not None and seen.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
        window = ARDUPILOT_DOWNLOAD_WINDOW if ardupilot else 1
        return (yield from self.client.download(mission_type, progress, window=window))

    def clear(self, mission_type):
        yield from self.client.clear(mission_type)

    def set_current(self, seq: int):
        yield from self.client.set_current(seq)

    def start(self, first: int, last: int):
        yield from self.client.start(first, last)

    @property
    def retries(self) -> int:
        return self.client.stats.retries

    @property
    def bytes_sent(self) -> int:
        return self.channel.bytes_sent

    @property
    def bytes_received(self) -> int:
        return self.channel.bytes_received


class PymavlinkSession:
    """All links of one fleet; every vehicle's job runs on the one loop that reads them."""

    name = "pymavlink"
    threaded = False

    def __init__(self, fleet: Fleet, *, timeout: float = 1.5, retries: int = 5, adaptive: bool = False):
        self.fleet = fleet
        self.opts = dict(timeout=timeout, retries=retries, adaptive=adaptive)
        self.hub = Hub(fleet.gcs_system_id)

    def __enter__(self) -> "PymavlinkSession":
        if self.threaded:
            self.hub.start()
        return self

    def run(self, jobs):
        """Runs ``[(vehicle, job)]`` to completion; returns their results (JobFailed for a crash)."""
        from .jobs import run_jobs

        return run_jobs(self.hub, [(v.channel, gen) for v, gen in jobs])

    def __exit__(self, *exc) -> None:
        self.hub.close()

    def vehicle(self, link: VehicleLink) -> PymavlinkVehicle:
        return PymavlinkVehicle(self.hub, link, **self.opts)

    def systems_by_link(self) -> dict[str, dict[int, tuple]]:
        """Every system heard, by connection: sysid -> (addresses...)."""
        out = {}
        for ep, link in self.hub.links.items():
            out[str(ep)] = {s: tuple(seen.addresses) for s, seen in link.seen.items()}
        return out
