"""The default backend: our own protocol engine over pymavlink's MAVLink 2 codec."""

from __future__ import annotations

import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink2

from .fleet import Fleet, VehicleLink
from .protocol import MissionClient
from .transport import MAV_CMD_REQUEST_MESSAGE, Hub

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
# ArduPilot answers item requests in any order, so a read-back keeps this many in flight (as
# MAVProxy does); PX4 aborts a download on an out-of-order request and gets one at a time.
ARDUPILOT_DOWNLOAD_WINDOW = 5
MSG_ID_SYSTEM_TIME = 2


@dataclass(frozen=True, slots=True)
class Heartbeat:
    autopilot: int
    vehicle_type: int
    component_id: int


class PymavlinkVehicle:
    """One vehicle's transfers (the interface both backends implement)."""

    def __init__(self, hub: Hub, link: VehicleLink, *, timeout: float, retries: int, adaptive: bool,
                 deadline: float | None = None):
        self.link = link
        self.channel = hub.channel(link)
        self.client = MissionClient(self.channel, timeout=timeout, retries=retries, adaptive=adaptive,
                                    deadline=deadline)

    @property
    def link_error(self) -> str | None:
        return self.channel.link.error

    # Transfers are jobs (generators, see dispatch.jobs): call them with ``yield from``.
    def wait_heartbeat(self, timeout: float):
        seen = yield from self.channel.wait_heartbeat(timeout)
        if seen is None:
            return None
        return Heartbeat(seen.autopilot, seen.vehicle_type, seen.compid)

    def signing_problem(self) -> str | None:
        """Why this vehicle and we do not understand each other under MAVLink 2 signing, if that is it."""
        link = self.channel.link
        sysid = self.link.system_id
        unsigned, bad = link.refused.get(sysid, (0, 0))
        if bad:
            return (f"{bad} frames from system {sysid} arrived with a bad signature: the vehicle signs with "
                    "another key than the fleet file's signing_key")
        if unsigned:
            return (f"{unsigned} frames from system {sysid} arrived unsigned, and the fleet file gives it a "
                    "signing_key: the vehicle does not sign (remove the key, or set up signing on the vehicle)")
        if link.signing_key is None and sysid in link.signed_senders:
            return ("the vehicle signs its frames (MAVLink 2 signing) and the fleet file gives it no "
                    "signing_key, so it ignores ours")
        return None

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

    def uptime(self, timeout: float):
        """Job: seconds since the vehicle booted, from its telemetry's time_boot_ms (asking for SYSTEM_TIME,
        which ArduPilot and PX4 send on request, when none was heard); None if it does not say in time."""
        deadline = time.monotonic() + timeout
        asked = False
        while True:
            seen = self.channel.heartbeat()
            now = time.monotonic()
            if seen is not None and seen.booted_at is not None:
                return now - seen.booted_at
            if now >= deadline:
                return None
            if not asked:
                asked = True
                self.channel.send(mavlink2.MAVLink_command_long_message(
                    self.link.system_id, self.link.component_id, MAV_CMD_REQUEST_MESSAGE, 0, MSG_ID_SYSTEM_TIME,
                    0, 0, 0, 0, 0, 0))
            yield min(0.02, deadline - now)  # the boot clock is noted by the hub: poll

    def expect_readback(self, on: bool) -> None:
        """With a read-back to follow, a lost final MISSION_ACK is worth only two nudges."""
        self.client.ack_retries = min(2, self.client.retries) if on else self.client.retries

    def upload(self, items, mission_type, progress=None):
        return (yield from self.client.upload(items, mission_type, progress))

    def download(self, mission_type, progress=None, expected: int | None = None):
        seen = self.channel.heartbeat()
        ardupilot = seen is not None and seen.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
        window = ARDUPILOT_DOWNLOAD_WINDOW if ardupilot else 1
        return (yield from self.client.download(mission_type, progress, window=window, expected=expected))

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
    def timer_value(self) -> float:
        """How long the vehicle's transfers now wait for an answer."""
        return self.client.timer.value

    @property
    def bytes_sent(self) -> int:
        return self.channel.bytes_sent

    @property
    def strangers(self) -> int:
        """Datagrams its ``udpout:`` link ignored: from addresses other than the vehicle's."""
        return self.channel.link.stranger_datagrams

    @property
    def bytes_received(self) -> int:
        return self.channel.bytes_received


class PymavlinkSession:
    """All links of one fleet; every vehicle's job runs on the one loop that reads them."""

    name = "pymavlink"
    threaded = False

    def __init__(self, fleet: Fleet, *, timeout: float = 1.5, retries: int = 5, adaptive: bool = False,
                 deadline: float | None = None):
        self.fleet = fleet
        self.opts = dict(timeout=timeout, retries=retries, adaptive=adaptive, deadline=deadline)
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
