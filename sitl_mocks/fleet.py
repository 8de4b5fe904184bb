"""A fleet of mock vehicles on consecutive ports and system ids, served by one loop thread."""

from __future__ import annotations

import os
import socket
from typing import Any

import numpy as np

from .faults import Faults
from .loop import EventLoop
from .vehicle import RENAMED, MockVehicle, refuse_renamed


def _free_consecutive_ports(n: int, host: str) -> list[socket.socket]:
    """Bind n UDP sockets on consecutive ports chosen by the OS (base_port=0)."""
    for _ in range(50):
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind((host, 0))
        base = probe.getsockname()[1]
        probe.close()
        if base + n > 65535:
            continue
        taken: list[socket.socket] = []
        try:
            for port in range(base, base + n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                taken.append(s)
                s.bind((host, port))
        except OSError:
            for s in taken:
                s.close()
            continue
        return taken
    raise OSError(f"could not find {n} consecutive free UDP ports on {host}")


class MockFleet:
    """N mock vehicles on ports P, P+1, ... with system ids S, S+1, ...

    ``base_port=0`` picks free ephemeral ports (consecutive, so they can be
    printed as a range).  ``seed`` gives every vehicle its own numpy Generator
    (SeedSequence.spawn), so faults and uids are reproducible per vehicle.
    ``per_vehicle_faults`` maps a vehicle index to Faults that replace ``faults``.
    Extra keyword arguments go to every :class:`MockVehicle`.
    """

    def __init__(
        self,
        n: int = 4,
        base_port: int = 0,
        system_id_base: int = 1,
        flavour: str = "ardupilot",
        mav_type: int = 12,
        faults: Faults | None = None,
        seed: int = 1,
        store_dir: str | os.PathLike | None = None,
        signing_key: bytes | str | None = None,
        per_vehicle_faults: dict[int, Faults] | None = None,
        host: str = "127.0.0.1",
        **vehicle_options: Any,
    ) -> None:
        refuse_renamed("MockFleet", {k: v for k, v in vehicle_options.items() if k in RENAMED})
        if n < 1:
            raise ValueError(f"a fleet needs at least one vehicle, got n={n}")
        if not 1 <= system_id_base <= 255 or system_id_base + n - 1 > 255:
            raise ValueError(f"system ids {system_id_base}..{system_id_base + n - 1} do not fit in 1..255")
        if base_port and base_port + n - 1 > 65535:
            raise ValueError(f"ports {base_port}..{base_port + n - 1} do not fit in 1..65535")
        per_vehicle_faults = dict(per_vehicle_faults or {})
        for index in per_vehicle_faults:
            if not 0 <= index < n:
                raise ValueError(f"per_vehicle_faults index {index} is not a vehicle of this fleet (0..{n - 1})")
        self.loop = EventLoop(name="mock-fleet")
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n)]
        ports = list(range(base_port, base_port + n))
        if base_port == 0:
            reserved = _free_consecutive_ports(n, host)
            ports = [s.getsockname()[1] for s in reserved]
            for s in reserved:
                s.close()  # released right before the vehicles bind them
        self.vehicles: list[MockVehicle] = []
        try:
            for index in range(n):
                self.vehicles.append(MockVehicle(
                    system_id=system_id_base + index, port=ports[index], flavour=flavour, mav_type=mav_type,
                    faults=per_vehicle_faults.get(index, faults), store_dir=store_dir, signing_key=signing_key,
                    host=host, rng=rngs[index], loop=self.loop, **vehicle_options))
        except BaseException:
            for vehicle in self.vehicles:
                vehicle._link.sock.close()
            self.loop.stop()
            raise
        self._started = False

    @property
    def connections(self) -> list[str]:
        return [v.connection for v in self.vehicles]

    def __len__(self) -> int:
        return len(self.vehicles)

    def __iter__(self):
        return iter(self.vehicles)

    def __getitem__(self, index: int) -> MockVehicle:
        return self.vehicles[index]

    def start(self) -> "MockFleet":
        if not self._started:
            self.loop.start()
            for vehicle in self.vehicles:
                vehicle.start()
            self._started = True
        return self

    def stop(self) -> None:
        for vehicle in self.vehicles:
            vehicle.stop()
        self.loop.stop()

    close = stop

    def __enter__(self) -> "MockFleet":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
