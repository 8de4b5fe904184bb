"""Link and vehicle faults, injected on demand and reproducible from a seed.

Decisions are keyed on the packet's content rather than drawn one after another,
so that the k-th copy of a given message (say MISSION_REQUEST seq 17) is dropped
or kept the same way in every run with the same seed, however the heartbeats and
timers happen to interleave with it on a given machine.  The key comes from the
vehicle's numpy Generator, so one fleet seed gives one fault pattern.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

UP = b"up"  # ground station -> vehicle
DOWN = b"dn"  # vehicle -> ground station

_MAX_TRACKED_KEYS = 200_000


@dataclass(frozen=True, slots=True)
class Faults:
    """What goes wrong on one vehicle's link, or with the vehicle itself.

    Probabilities are per packet.  ``loss_up`` drops packets from the ground
    station, ``loss_down`` packets to it; ``duplicate``, ``reorder``, ``delay_s``
    and ``jitter_s`` act in both directions.  ``reorder`` holds a packet back by
    ``reorder_hold_s`` so that later ones overtake it.

    ``reboot_after_items``: after that many items of one upload the vehicle
    reboots once (the transfer is forgotten, it is silent for
    ``reboot_downtime_s``).  ``silent``: it sends and hears nothing.
    ``silent_after_items``: it goes silent after that many items of an upload.
    ``refuse``: every upload is answered with this MAV_MISSION_RESULT at
    MISSION_COUNT.  ``boot_no_space_s``: like a freshly started SITL, uploads get
    MAV_MISSION_NO_SPACE for that long after boot.
    """

    loss_up: float = 0.0
    loss_down: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    reboot_after_items: int | None = None
    silent: bool = False
    refuse: int | None = None
    reboot_downtime_s: float = 1.0
    silent_after_items: int | None = None
    boot_no_space_s: float = 0.0
    reorder_hold_s: float = 0.05

    def __post_init__(self) -> None:
        for name in ("loss_up", "loss_down", "duplicate", "reorder"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"Faults.{name} must be a probability in [0, 1], got {value!r}")
        for name in ("delay_s", "jitter_s", "reboot_downtime_s", "boot_no_space_s", "reorder_hold_s"):
            value = getattr(self, name)
            if not value >= 0.0:
                raise ValueError(f"Faults.{name} must be >= 0 seconds, got {value!r}")
        for name in ("reboot_after_items", "silent_after_items"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or value < 0):
                raise ValueError(f"Faults.{name} must be a non-negative int or None, got {value!r}")
        if self.refuse is not None and not (isinstance(self.refuse, int) and 0 <= self.refuse <= 255):
            raise ValueError(f"Faults.refuse must be a MAV_MISSION_RESULT int or None, got {self.refuse!r}")

    @property
    def shapes_packets(self) -> bool:
        """True when packets may be dropped, copied, held back or delayed."""
        return bool(
            self.loss_up or self.loss_down or self.duplicate or self.reorder or self.delay_s or self.jitter_s
        )


def packet_identity(packet: bytes) -> bytes:
    """Message id and payload of a MAVLink 1 or 2 frame, without sequence number or signature."""
    if len(packet) >= 10 and packet[0] == 0xFD:
        length = packet[1]
        return packet[7:10] + packet[10 : 10 + length]
    if len(packet) >= 6 and packet[0] == 0xFE:
        length = packet[1]
        return packet[5:6] + packet[6 : 6 + length]
    return packet


class FaultInjector:
    """Turns each packet into the list of delays (in seconds) at which copies of it go out.

    An empty list means the packet is lost; two entries mean it was duplicated.
    """

    def __init__(self, faults: Faults, key: bytes) -> None:
        self.faults = faults
        self._key = key
        self._occurrences: dict[bytes, int] = {}

    def _uniforms(self, direction: bytes, packet: bytes) -> tuple[float, float, float, float, float]:
        identity = direction + packet_identity(packet)
        seen = self._occurrences.get(identity, 0)
        if len(self._occurrences) > _MAX_TRACKED_KEYS:
            self._occurrences.clear()
        self._occurrences[identity] = seen + 1
        digest = hashlib.blake2b(identity + struct.pack("<Q", seen), key=self._key, digest_size=20).digest()
        return tuple(v / 4294967296.0 for v in struct.unpack("<5I", digest))  # type: ignore[return-value]

    def plan(self, direction: bytes, packet: bytes) -> list[float]:
        f = self.faults
        if not f.shapes_packets:
            return [0.0]
        u_loss, u_dup, u_reorder, u_jitter, u_jitter2 = self._uniforms(direction, packet)
        loss = f.loss_up if direction == UP else f.loss_down
        if u_loss < loss:
            return []
        delay = f.delay_s + f.jitter_s * u_jitter
        if u_reorder < f.reorder:
            delay += f.reorder_hold_s
        copies = [delay]
        if u_dup < f.duplicate:
            copies.append(f.delay_s + f.jitter_s * u_jitter2)
        return copies
