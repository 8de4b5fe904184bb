"""The mavsdk backend: MAVSDK 4.x native ``mission_raw`` drives the protocol.

Each vehicle gets its own ``Mavsdk`` instance on a ``raw://`` connection and
the :class:`~dispatch.transport.Hub` carries its bytes: MAVSDK sees only its
own vehicle's messages (so vehicles may share a listening port), and the bytes
each way are counted as with the pymavlink backend.

What MAVSDK cannot do, the bridge does:

* signing: MAVSDK does not sign, so with a ``signing_key`` the hub signs every
  frame MAVSDK sends (with the link's key, link id and clock) and hands MAVSDK
  the vehicle's frames, already checked, without their signatures;
* retries: MAVSDK keeps its own count (``--timeout`` goes to
  ``mavsdk_set_timeout_s``; its retry count is fixed) and reports none, so
  ``retries`` counts what the bridge saw it send again (the same item, item
  request or MISSION_COUNT twice in one transfer);
* empty uploads: ``mission_raw`` refuses to upload nothing, so clearing a fence
  or rally points (count 0) is our own protocol engine's exchange.

``--adaptive`` needs the pymavlink backend: MAVSDK's timeout is one fixed value.
"""

from __future__ import annotations

import ctypes
import threading
import time

from missionplan.errors import InternalError
from missionplan.mission import WireItem

from .backend_pymavlink import PymavlinkSession, PymavlinkVehicle
from .codec import decode_datagram
from .fleet import Fleet, FleetFileError, GCS_COMPONENT_ID, VehicleLink
from .protocol import TransferError, mission_type_name

_NO_SPACE_TEXT = ("refused with TOO_MANY_MISSION_ITEMS (MAV_MISSION_NO_SPACE): either it cannot hold that many "
                  "items, or it has just booted and its mission storage is not ready yet - wait and upload again")


_quiet = False


def _quiet_log(level, message, file, line) -> bool:
    # MAVSDK's own log lines on stderr would drown dispatch's; keep only warnings and errors, and drop
    # the one it prints while a raw:// connection has no subscriber yet.
    return int(level) < 2 or "Sending message failed" in message


def _import():
    global _quiet
    import mavsdk
    from mavsdk.plugins.mission_raw import mission_raw

    if not _quiet:
        mavsdk.log_subscribe(_quiet_log)
        _quiet = True
    return mavsdk, mission_raw


def _transfer_error(exc, what: str, count: int | None = None) -> TransferError:
    _, mr = _import()
    result = getattr(exc, "result", None)
    R = mr.MissionRawResult
    name = result.name if result is not None else str(exc)
    if result == R.TOO_MANY_MISSION_ITEMS:
        return TransferError(f"{what}: {_NO_SPACE_TEXT}", "no_space")
    if result == R.UNSUPPORTED:
        return TransferError(f"{what}: vehicle answered UNSUPPORTED (MAVSDK)", "unsupported")
    if result in (R.TIMEOUT, R.NO_SYSTEM):
        return TransferError(f"{what}: {name} (MAVSDK gave up after its retries)", "timeout")
    return TransferError(f"{what}: {name} (MAVSDK)", "nack")


def _to_sdk(items: list[WireItem], mr):
    return [mr.MissionItem(seq=i.seq, frame=i.frame, command=i.command, current=i.current,
                           autocontinue=i.autocontinue, param1=i.param1, param2=i.param2, param3=i.param3,
                           param4=i.param4, x=int(i.x), y=int(i.y), z=i.z, mission_type=i.mission_type)
            for i in items]


def _from_sdk(items) -> list[WireItem]:
    return [WireItem(seq=i.seq, frame=i.frame, command=i.command, current=i.current, autocontinue=i.autocontinue,
                     param1=i.param1, param2=i.param2, param3=i.param3, param4=i.param4, x=i.x, y=i.y, z=i.z,
                     mission_type=i.mission_type) for i in items]


# What MAVSDK sends once per transfer unless it retries.
_REPEATABLE = frozenset({"MISSION_ITEM_INT", "MISSION_REQUEST_INT", "MISSION_COUNT"})


class MavsdkVehicle(PymavlinkVehicle):
    """Heartbeat and clash bookkeeping from the hub; transfers by MAVSDK."""

    def __init__(self, hub, link: VehicleLink, *, timeout: float, retries: int, adaptive: bool,
                 deadline: float | None = None):
        # MAVSDK's own transfers end after its fixed retries; ``deadline`` bounds ours (heartbeat, clear)
        super().__init__(hub, link, timeout=timeout, retries=retries, adaptive=adaptive, deadline=deadline)
        mavsdk, self._mr = _import()
        self._sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_manual(hub.gcs_sysid, GCS_COMPONENT_ID, True))
        lib = self._sdk._lib
        lib.mavsdk_set_timeout_s.argtypes = [ctypes.c_void_p, ctypes.c_double]
        lib.mavsdk_set_timeout_s.restype = None
        lib.mavsdk_set_timeout_s(self._sdk._handle, float(timeout))
        result = self._sdk.add_any_connection("raw://")
        if int(result) != 0 and getattr(result, "name", "") != "SUCCESS":
            raise InternalError(f"MAVSDK refused a raw connection: {result}")
        self._sent: set[tuple] = set()  # (message, mission type, seq) sent in this transfer
        self._resent = 0
        self._raw_handle = self._sdk.subscribe_raw_bytes_to_be_sent(self._from_sdk)
        self.channel.raw_sink = self._sdk.pass_received_raw_bytes
        self._system = None
        self._plugin = None
        self._timeout = timeout

    def _from_sdk(self, data: bytes) -> None:
        """MAVSDK's bytes for the vehicle (on MAVSDK's thread): count repeats, send."""
        for msg in decode_datagram(data) or ():
            mtype = msg.get_type()
            if mtype in _REPEATABLE:
                key = (mtype, getattr(msg, "mission_type", 0), getattr(msg, "seq", -1))
                if key in self._sent:
                    self._resent += 1
                self._sent.add(key)
        self.channel.send_raw(data)  # signed there on a signed link

    def _own_empty_upload(self, mission_type):
        """Job: MISSION_COUNT 0 by our own protocol engine, MAVSDK looking on (it refuses empty uploads)."""
        self.channel.drain()
        self.channel.tap = True
        try:
            return (yield from super().upload([], mission_type))
        finally:
            self.channel.tap = False

    def _mission(self):
        if self._plugin is None:
            deadline = time.monotonic() + max(3.0, 2 * self._timeout)
            while self._system is None and time.monotonic() < deadline:
                for s in self._sdk.get_systems():
                    if s.get_system_id() == self.link.system_id:
                        self._system = s
                        break
                else:
                    time.sleep(0.05)
            if self._system is None:
                raise TransferError(f"MAVSDK did not discover system {self.link.system_id} (it needs a heartbeat "
                                    "from component 1)", "timeout")
            self._plugin = self._mr.MissionRaw(self._system)
        return self._plugin

    def upload(self, items, mission_type, progress=None):
        if not items:
            return (yield from self._own_empty_upload(mission_type))
        return self._blocking_upload(items, mission_type, progress)

    def _blocking_upload(self, items, mission_type, progress=None):
        plugin = self._mission()
        self._sent.clear()
        what = f"{mission_type_name(mission_type)} upload"
        fn = {0: plugin.upload_mission, 1: plugin.upload_geofence, 2: plugin.upload_rally_points}[int(mission_type)]
        if progress is not None:
            progress(what, 0, len(items))
        try:
            fn(_to_sdk(items, self._mr))
        except self._mr.MissionRawError as exc:
            raise _transfer_error(exc, what) from None
        if progress is not None:
            progress(what, len(items), len(items))
        return len(items)

    def download(self, mission_type, progress=None, expected: int | None = None):  # MAVSDK reads all
        return self._blocking_download(mission_type, progress)
        yield  # a job that never waits: MAVSDK blocks this thread

    def _blocking_download(self, mission_type, progress=None):
        plugin = self._mission()
        self._sent.clear()
        what = f"{mission_type_name(mission_type)} download"
        fn = {0: plugin.download_mission, 1: plugin.download_geofence, 2: plugin.download_rallypoints}[
            int(mission_type)]
        try:
            got = fn()
        except self._mr.MissionRawError as exc:
            if exc.result == self._mr.MissionRawResult.NO_MISSION_AVAILABLE:
                return []
            raise _transfer_error(exc, what) from None
        return _from_sdk(got)

    def clear(self, mission_type):
        if int(mission_type) != 0:
            # mission_raw clears only the mission; an empty upload clears fence and rally.
            yield from self._own_empty_upload(mission_type)
            return
        self._blocking_clear()

    def _blocking_clear(self):
        try:
            self._mission().clear_mission()
        except self._mr.MissionRawError as exc:
            raise _transfer_error(exc, "mission clear") from None

    def set_current(self, seq: int):
        return self._blocking_set_current(seq)
        yield  # a job that never waits: MAVSDK blocks this thread

    def _blocking_set_current(self, seq: int):
        try:
            self._mission().set_current_mission_item(seq)
        except self._mr.MissionRawError as exc:
            raise _transfer_error(exc, f"set current item {seq}") from None

    def start(self, first: int, last: int):
        return self._blocking_start(first, last)
        yield  # a job that never waits: MAVSDK blocks this thread

    def _blocking_start(self, first: int, last: int):
        try:
            self._mission().start_mission()
        except self._mr.MissionRawError as exc:
            raise _transfer_error(exc, "mission start") from None

    @property
    def retries(self) -> int:
        return self._resent + self.client.stats.retries

    def close(self) -> None:
        self.channel.raw_sink = None
        self._sdk.destroy()


class MavsdkSession(PymavlinkSession):
    name = "mavsdk"
    threaded = True

    def __init__(self, fleet: Fleet, *, timeout: float = 1.5, retries: int = 5, adaptive: bool = False,
                 deadline: float | None = None):
        if adaptive:
            raise FleetFileError("MAVSDK's timeout is one fixed value; the adaptive timer needs "
                                 "--backend pymavlink", key="--adaptive")
        _import()
        super().__init__(fleet, timeout=timeout, retries=retries, adaptive=adaptive, deadline=deadline)
        self._vehicles: list[MavsdkVehicle] = []
        self._lock = threading.Lock()

    def vehicle(self, link: VehicleLink) -> MavsdkVehicle:
        v = MavsdkVehicle(self.hub, link, **self.opts)
        with self._lock:
            self._vehicles.append(v)
        return v

    def run(self, jobs):
        """One thread per vehicle: MAVSDK's calls block."""
        from concurrent.futures import ThreadPoolExecutor

        from .jobs import run_threaded

        with ThreadPoolExecutor(max_workers=max(1, len(jobs)), thread_name_prefix="dispatch-mavsdk") as pool:
            futures = [pool.submit(run_threaded, v.channel, gen) for v, gen in jobs]
            return [f.result() for f in futures]

    def __exit__(self, *exc) -> None:
        for v in self._vehicles:
            v.close()
        super().__exit__(*exc)
