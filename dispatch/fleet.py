"""The fleet file: which vehicle is reached over which MAVLink link, as which system id.

```toml
[gcs]
system_id = 255                          # optional: the ground-station identity we send as
[vehicles.uuv1]
connection = "udpout:127.0.0.1:14560"    # udpin:, udpout:, tcp:, tcpin:
system_id = 1
component_id = 1                         # optional
signing_key = "00ff…"                    # optional, 32 bytes as 64 hex digits
max_mission_items = 1312                 # optional, for a vehicle that stores more (or less) than its
max_fence_vertices = 168                 # firmware's usual (as a scenario class may say): see
max_rally_points = 100                   # dispatch.capacity
```

Vehicle names become file names (``dispatch download``), so they follow the
scenario's rule for names (:func:`missionplan.scenario.check_name`).

Several vehicles may share one ``udpin``/``tcpin`` listening port; they are
told apart by system id, so two vehicles on one link with one system id are
rejected here.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from missionplan.errors import UserInputError, missing_key, near_miss, read_user_text, unknown_key


class FleetFileError(UserInputError):
    """A fleet file (or a fleet built in Python) is invalid."""


GCS_DEFAULT_SYSID = 255
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
SCHEMES = ("udpin", "udpout", "tcp", "tcpin")


@dataclass(frozen=True, slots=True)
class Endpoint:
    """A parsed connection string: ``scheme:host:port``."""

    scheme: str
    host: str
    port: int

    @property
    def listens(self) -> bool:
        return self.scheme in ("udpin", "tcpin")

    def __str__(self) -> str:
        return f"{self.scheme}:{self.host}:{self.port}"


@dataclass(frozen=True, slots=True)
class VehicleLink:
    """How to reach one vehicle."""

    name: str
    connection: str
    system_id: int
    component_id: int = 1
    signing_key: bytes | None = None
    max_mission_items: int | None = None  # None: the firmware's usual (see dispatch.capacity)
    max_fence_vertices: int | None = None
    max_rally_points: int | None = None

    @property
    def endpoint(self) -> Endpoint:
        return parse_connection(self.connection)


@dataclass(frozen=True, slots=True)
class Fleet:
    vehicles: tuple[VehicleLink, ...]
    gcs_system_id: int = GCS_DEFAULT_SYSID
    source: str | None = None  # the file it came from, for messages

    def __post_init__(self) -> None:
        check_fleet(self)

    @classmethod
    def of(cls, vehicles, *, gcs_system_id: int = GCS_DEFAULT_SYSID) -> "Fleet":
        """From ``{name: (connection, system_id)}`` or VehicleLinks, e.g. a MockFleet's vehicles:
        ``Fleet.of({f"uuv{v.system_id}": (v.connection, v.system_id) for v in mocks})``."""
        if isinstance(vehicles, dict):
            vehicles = [VehicleLink(name, conn, sysid) for name, (conn, sysid) in vehicles.items()]
        return cls(tuple(vehicles), gcs_system_id)

    def by_name(self) -> dict[str, VehicleLink]:
        return {v.name: v for v in self.vehicles}

    def names(self) -> list[str]:
        return [v.name for v in self.vehicles]

    def only(self, names: list[str] | None) -> "Fleet":
        """The sub-fleet of ``names`` (all when None), rejecting unknown names."""
        if not names:
            return self
        known = self.by_name()
        missing = [n for n in names if n not in known]
        if missing:
            raise FleetFileError(f"no vehicle named {', '.join(missing)} (the fleet has {', '.join(known)})",
                                 file=self.source, key="--only")
        return Fleet(tuple(known[n] for n in names), self.gcs_system_id, self.source)

    def without(self, names) -> "Fleet":
        """The fleet less the vehicles named (e.g. those a plan leaves idle)."""
        drop = set(names)
        if not drop & set(self.by_name()):
            return self
        return Fleet(tuple(v for v in self.vehicles if v.name not in drop), self.gcs_system_id, self.source)


def parse_connection(text: str, *, file: object = None, key: str | None = None) -> Endpoint:
    """``udpin:HOST:PORT`` and friends, as pymavlink spells them; ``udp:`` is refused as ambiguous."""
    if not isinstance(text, str):
        raise FleetFileError("connection must be a string like \"udpout:127.0.0.1:14560\"", file=file, key=key)
    parts = text.split(":")
    scheme = parts[0].lower() if parts else ""
    if scheme == "udp":
        raise FleetFileError(f"'{text}': the legacy 'udp:' prefix is ambiguous (it listens in pymavlink but "
                             "sends in other tools); write 'udpin:' to listen or 'udpout:' to send",
                             file=file, key=key)
    if scheme not in SCHEMES:
        raise FleetFileError(f"'{text}': unknown connection type '{scheme}' (use one of "
                             f"{', '.join(s + ':' for s in SCHEMES)})", file=file, key=key)
    if len(parts) != 3 or not parts[1]:
        raise FleetFileError(f"'{text}': expected {scheme}:HOST:PORT", file=file, key=key)
    try:
        port = int(parts[2])
    except ValueError:
        port = -1
    if not 0 < port < 65536:
        raise FleetFileError(f"'{text}': port must be a number 1..65535", file=file, key=key)
    return Endpoint(scheme, parts[1], port)


def _int_in(value: object, lo: int, hi: int, *, file: object, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise FleetFileError(f"must be an integer {lo}..{hi}, got {value!r}", file=file, key=key)
    return value


def parse_signing_key(value: object, *, file: object = None, key: str | None = None) -> bytes:
    if not isinstance(value, str):
        raise FleetFileError("signing_key must be a string of 64 hex digits", file=file, key=key)
    try:
        raw = bytes.fromhex(value)
    except ValueError:
        raise FleetFileError("signing_key must be 64 hex digits (32 bytes)", file=file, key=key) from None
    if len(raw) != 32:
        raise FleetFileError(f"signing_key must be 32 bytes (64 hex digits), got {len(raw)} bytes",
                             file=file, key=key)
    return raw


_TOP_KEYS = {"gcs", "vehicles", "operations"}  # [operations]: dispatch run's thresholds (dispatch.live.settings)
_GCS_KEYS = {"system_id"}
CAPACITY_KEYS = ("max_mission_items", "max_fence_vertices", "max_rally_points")
_VEHICLE_KEYS = {"connection", "system_id", "component_id", "signing_key", *CAPACITY_KEYS}
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def check_vehicle_name(name: object, *, file: object = None) -> str:
    """A vehicle name is a file name: the scenario's rule (1-64 letters, digits, '-' and '_', no device names)."""
    from missionplan.errors import ScenarioError
    from missionplan.scenario import check_name

    shown = name if isinstance(name, str) and _BARE_KEY.fullmatch(name) else f'"{name}"'  # as TOML quotes it
    try:
        return check_name(name, key=f"vehicles.{shown}")
    except ScenarioError as exc:
        raise FleetFileError(exc.problem, file=file, key=exc.key) from None


def check_keys(keys, allowed, *, file, prefix, required=()) -> None:
    """A table's keys (the fleet file's tables and its [operations]): a required key first (naming a
    near miss among the unknown keys), then any unknown key."""
    extra = sorted(set(keys) - allowed)
    for name in required:
        if name not in keys:
            raise FleetFileError(missing_key(name, extra), file=file, key=prefix.rstrip(".") or None)
    if extra:
        raise FleetFileError(unknown_key(extra[0], allowed), file=file, key=f"{prefix}{extra[0]}")


def fleet_from_dict(data: dict, *, source: object = None) -> Fleet:
    file = None if source is None else str(source)
    # No [vehicles] at all is explained below; a misspelled one is a missing key naming the typo.
    misspelled = "vehicles" not in data and near_miss("vehicles", set(data) - _TOP_KEYS)
    check_keys(data, _TOP_KEYS, file=file, prefix="", required=("vehicles",) if misspelled else ())
    gcs = data.get("gcs", {})
    if not isinstance(gcs, dict):
        raise FleetFileError("must be a table", file=file, key="gcs")
    check_keys(gcs, _GCS_KEYS, file=file, prefix="gcs.")
    gcs_sysid = _int_in(gcs.get("system_id", GCS_DEFAULT_SYSID), 1, 255, file=file, key="gcs.system_id")
    vehicles = data.get("vehicles")
    if not isinstance(vehicles, dict) or not vehicles:
        raise FleetFileError("the fleet file names no vehicles (add a [vehicles.NAME] table)", file=file,
                             key="vehicles")
    links: list[VehicleLink] = []
    for name, table in vehicles.items():
        check_vehicle_name(name, file=file)
        prefix = f"vehicles.{name}."
        if not isinstance(table, dict):
            raise FleetFileError("must be a table", file=file, key=f"vehicles.{name}")
        check_keys(table, _VEHICLE_KEYS, file=file, prefix=prefix, required=("connection", "system_id"))
        parse_connection(table["connection"], file=file, key=prefix + "connection")
        sysid = _int_in(table["system_id"], 1, 255, file=file, key=prefix + "system_id")
        compid = _int_in(table.get("component_id", 1), 0, 255, file=file, key=prefix + "component_id")
        key = table.get("signing_key")
        key_bytes = None if key is None else parse_signing_key(key, file=file, key=prefix + "signing_key")
        limits = {k: _int_in(table[k], 0, 65535, file=file, key=prefix + k) for k in CAPACITY_KEYS if k in table}
        links.append(VehicleLink(str(name), table["connection"], sysid, compid, key_bytes, **limits))
    return Fleet(tuple(links), gcs_sysid, file)


def check_fleet(fleet: Fleet) -> None:
    """Rules that hold however the fleet was built: unique names, unambiguous (link, sysid) pairs."""
    file = fleet.source
    seen_names: set[str] = set()
    by_link: dict[Endpoint, dict[int, str]] = {}
    keys_by_link: dict[Endpoint, bytes | None] = {}
    for v in fleet.vehicles:
        check_vehicle_name(v.name, file=file)
        key = f"vehicles.{v.name}"
        if v.name in seen_names:
            raise FleetFileError("vehicle listed twice", file=file, key=key)
        seen_names.add(v.name)
        ep = parse_connection(v.connection, file=file, key=key + ".connection")
        if v.system_id == fleet.gcs_system_id:
            raise FleetFileError(f"system id {v.system_id} is the ground station's own (gcs.system_id)",
                                 file=file, key=key + ".system_id")
        on_link = by_link.setdefault(ep, {})
        if v.system_id in on_link:
            raise FleetFileError(f"system id {v.system_id} is already used by {on_link[v.system_id]} on "
                                 f"{ep}: vehicles sharing a link must have distinct system ids",
                                 file=file, key=key + ".system_id")
        on_link[v.system_id] = v.name
        if ep in keys_by_link and keys_by_link[ep] != v.signing_key:
            raise FleetFileError(f"vehicles sharing {ep} must use the same signing_key (one link, one key)",
                                 file=file, key=key + ".signing_key")
        keys_by_link[ep] = v.signing_key


def read_fleet_toml(path: str | Path) -> dict:
    """The parsed TOML of a fleet file, read once for both its vehicles and its ``[operations]``
    table; a missing, unreadable, non-UTF-8 or malformed file is one :class:`FleetFileError`."""
    path = Path(path)
    text = read_user_text(path, FleetFileError, "fleet file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FleetFileError(f"not valid TOML: {exc}", file=path) from None


def load_fleet(path: str | Path) -> Fleet:
    """Read and check a fleet TOML file (raises :class:`FleetFileError`)."""
    return fleet_from_dict(read_fleet_toml(path), source=path)


def check_fleet_matches_plan(fleet: Fleet, plan_names: list[str], *, plan_source: object = None) -> None:
    """Every vehicle of the fleet file must be a vehicle of the plan."""
    unknown = [v.name for v in fleet.vehicles if v.name not in plan_names]
    if unknown:
        where = f" in {plan_source}" if plan_source else ""
        raise FleetFileError(f"the plan{where} has no vehicle {unknown[0]} (it has {', '.join(plan_names)})",
                             file=fleet.source, key=f"vehicles.{unknown[0]}")
