"""The end of a live operation: what each vehicle searched, the coverage, every re-plan, the times.

``OperationReport.write("report.json")`` writes the JSON and, beside it, ``report.png`` and
``report.html`` (drawn by :mod:`missionplan.maps`, as a plan's maps are): each vehicle's searched
points and its path through the items it reached (ending where it was lost, for a lost one), and
the points left unsearched.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from missionplan.atomic import write_text_atomic

from ..report import strangers_note


@dataclass(frozen=True)
class VehicleOutcome:
    name: str
    status: str
    reason: str
    points_searched: tuple[int, ...]
    items_reached: int
    travelled_nmi: float
    missions: int  # versions sent (the plan's included)
    lost_at: tuple | None  # (unix time, lat, lon)
    strangers: int = 0  # datagrams its udpout: link ignored, from addresses other than the vehicle's


@dataclass(frozen=True)
class OperationReport:
    scenario: str
    plan_dir: str
    started: float | None
    ended: float | None
    complete: bool
    end_reason: str
    points: int
    searched: int
    water_fraction: float
    unsearched: tuple[int, ...]
    uncovered_nmi2: float  # water only unsearched points cover
    vehicles: tuple[VehicleOutcome, ...]
    replans: tuple[dict, ...]
    uncovered_geojson: dict | None = None
    # the vehicles idle in the plan that the run followed: which re-plan called each in (None: not
    # called in), the items and points of the mission it was sent then, and where it ended
    stand_ins: tuple[dict, ...] = ()

    @property
    def seconds(self) -> float:
        return (self.ended - self.started) if self.started is not None and self.ended is not None else 0.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["seconds"] = round(self.seconds, 3)
        d["points_fraction"] = round(self.searched / self.points, 6) if self.points else 1.0
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n"

    def write(self, path: str | Path, search=None, books=None) -> Path:
        """The JSON at ``path``; with the plan (``search``) and the ledger's books, the map beside it."""
        path = Path(path)
        write_text_atomic(path, self.to_json())
        if search is not None and books is not None:
            write_map(self, search, books, path.with_suffix(".png"))
        return path

    def lines(self) -> list[str]:
        out = [f"{self.searched} of {self.points} detection points searched "
               f"({100 * self.water_fraction:.1f}% of the water); {self.end_reason}"]
        for v in self.vehicles:
            out.append(f"  {v.name}: {v.status}{' (' + v.reason + ')' if v.reason and v.status == 'lost' else ''}, "
                       f"{len(v.points_searched)} points, {v.items_reached} items reached, "
                       f"{v.travelled_nmi:.1f} nmi, {v.missions} mission(s){strangers_note(v.strangers)}")
        for r in self.replans:
            out.append(f"  re-plan {r['replan']}: {r['reason']}: {r.get('summary', '')}")
        for s in self.stand_ins:
            if s["called_in_by_replan"] is None:
                out.append(f"  {s['vehicle']} (idle in the plan): not called in; {s['reason']}")
            else:
                out.append(f"  {s['vehicle']} (idle in the plan): called in as a stand-in by re-plan "
                           f"{s['called_in_by_replan']} with {s['items']} items ({s['points']} points); {s['status']}")
        if self.uncovered_nmi2 > 0:
            out.append(f"  {self.uncovered_nmi2:.1f} nmi^2 of water covered only by unsearched points")
        return out


def build_report(op) -> OperationReport:
    ledger, search = op.ledger, op.search
    unsearched = tuple(ledger.unsearched())
    left = set(unsearched)
    others = [p for p in range(search.n_points) if p not in left]
    uncovered = search.water_only_in(unsearched, others) if unsearched else None
    vehicles = []
    strangers = op.strangers()
    for name, book in ledger.books.items():
        vehicles.append(VehicleOutcome(name, book.status, book.reason,
                                       tuple(sorted(p for p, v in ledger.searched.items() if v == name)),
                                       book.reached, round(book.odometer_nmi, 3), len(book.versions),
                                       tuple(book.lost_at) if book.lost_at else None,
                                       strangers.get(name, 0)))
    replans = []
    for r in ledger.replans:
        fin = r["finished"]
        entry = {k: v for k, v in r.items() if k != "finished"}
        if fin is not None:
            entry.update(ok=fin.ok, seconds=fin.seconds, routes={v: list(p) for v, p in fin.routes},
                         remaining_h=dict(fin.remaining_h), longest_h=round(fin.longest_h, 4),
                         unassigned=list(fin.unassigned), uncovered_nmi2=fin.uncovered_nmi2, notes=list(fin.notes),
                         error=fin.reason)
            entry["summary"] = (f"{sum(len(p) for _, p in fin.routes)} points over {len(fin.routes)} vehicles, "
                                f"longest remaining {fin.longest_h:.1f} h, {fin.seconds:.2f} s"
                                if fin.ok else f"failed: {fin.reason}")
        replans.append(entry)
    stand_ins = []
    for name in sorted(ledger.standby):
        book, replan = ledger.books[name], ledger.called_in(name)
        first = book.versions[min(book.versions)] if replan is not None else None
        stand_ins.append({"vehicle": name, "called_in_by_replan": replan,
                          "items": len(first.mission.items) if first else 0,
                          "points": sum(1 for p in first.item_points if p is not None) if first else 0,
                          "status": book.status, "reason": book.reason})
    geo = None
    if uncovered is not None and not uncovered.is_empty:
        import shapely
        from shapely.geometry import mapping

        lonlat = shapely.transform(uncovered, search.frame.xy_to_lonlat_array)
        geo = json.loads(json.dumps(mapping(lonlat)))  # tuples to lists
    ended = op.ended
    return OperationReport(
        scenario=search.name, plan_dir=op.plan_label, started=ledger.t_start, ended=ledger.t_last,
        complete=bool(ended.complete) if ended else ledger.complete, end_reason=ended.reason if ended else "running",
        points=search.n_points, searched=len(ledger.searched),
        water_fraction=round(search.covered_fraction(ledger.searched), 6), unsearched=unsearched,
        uncovered_nmi2=round(float(uncovered.area), 3) if uncovered is not None else 0.0,
        vehicles=tuple(vehicles), replans=tuple(replans), uncovered_geojson=geo, stand_ins=tuple(stand_ins))


def flown_scene(report: OperationReport, search, books):
    """What was flown as a :class:`missionplan.maps.MapScene`: each vehicle's path through the items
    it reached, its searched points in its colour, and the points left ("not searched")."""
    import shapely

    from missionplan.maps.scene import MapScene, VehicleTrack, Waypoints

    frame = search.frame
    x0, y0, x1, y1 = search.area.bounds
    segment = max(x1 - x0, y1 - y0) / 64  # long local edges drawn where they run

    def lonlat(geom):
        return shapely.transform(shapely.segmentize(geom, segment), frame.xy_to_lonlat_array)

    def track(name, cls, flown, points, nmi, hours) -> VehicleTrack:
        k = len(flown)
        wps = Waypoints(flown, np.arange(k), ("NAV_WAYPOINT",) * k, np.full(k, np.nan), ("reached",) * k, np.zeros(k))
        return VehicleTrack(name, cls.name if cls else "-", cls.serves if cls else "", cls.firmware if cls else "",
                            flown, wps, False, points, nmi, hours)

    owner = np.full(search.n_points, -1, dtype=np.int64)
    tracks = []
    for k, v in enumerate(report.vehicles):
        cls = search.vehicle(v.name).vehicle_class
        owner[list(v.points_searched)] = k
        flown = np.array([[lon, lat] for lat, lon in books[v.name].path], dtype=float).reshape(-1, 2)
        hours = v.travelled_nmi / cls.speed_kn + len(v.points_searched) * cls.dwell_s / 3600.0
        tracks.append(track(f"{v.name} ({v.status})", cls, flown, len(v.points_searched), v.travelled_nmi, hours))
    if report.unsearched:
        owner[list(report.unsearched)] = len(tracks)
        tracks.append(track("not searched", None, np.empty((0, 2)), len(report.unsearched), 0.0, 0.0))
    starts: dict[tuple, list[str]] = {}
    for v in search.vehicles:
        starts.setdefault(tuple(np.round(frame.xy_to_lonlat_array(v.start)[0], 7)), []).append(v.name)
    lost = ", ".join(v.name for v in report.vehicles if v.status == "lost") or "none"
    return MapScene(
        name=search.name, title=f"{search.name}: what was searched",
        subtitle=(f"{report.searched} of {report.points} detection points, {100 * report.water_fraction:.1f}% of the "
                  f"water; {len(report.replans)} re-plan(s); lost: {lost}"),
        origin=(search.origin.lat, search.origin.lon), area=lonlat(search.area),
        obstacles=tuple((f"obstacle{i + 1}", lonlat(o)) for i, o in enumerate(search.obstacles)), regions={},
        points=search.lonlat, radius_nmi=np.asarray(search.radius), value_class=tuple(search.value_class),
        owner=owner, starts=tuple((tuple(names), np.array(key)) for key, names in starts.items()),
        tracks=tuple(tracks))


def write_map(report: OperationReport, search, books, path: Path) -> None:
    """``path`` (.png) and the interactive map beside it (.html), drawn as the plan's maps are."""
    from missionplan.maps import html, png

    scene = flown_scene(report, search, books)
    png.save_png(scene, path)
    html.save_html(scene, path.with_suffix(".html"))
