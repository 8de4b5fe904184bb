"""The whole planning pipeline: scenario -> layout -> routes -> missions, and its outputs.

:func:`plan` runs the stages and returns a :class:`Plan`; :meth:`Plan.write`
writes the output folder atomically (a failed run leaves nothing behind and an
existing folder is replaced whole, never half-overwritten).
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np

from .atomic import atomic_output_dir, check_replaceable_dir, safe_child
from .frame import geodesic_length_nmi
from .frozen import FrozenMap
from .geometry import polygon_parts
from .mission import Mission
from .progress import Heartbeat, Progress, note
from .scenario import Scenario, Vehicle
from .searchplan import ITEMS_FILE, SearchPlan

if TYPE_CHECKING:  # imported for the annotations only: the router loads numba, and plan() imports it when run
    from .layout import Layout
    from .routing import RoutingResult, VehicleRoute


IDLE_NOTE = "idle: no points assigned"


@dataclass(frozen=True, eq=False)
class VehiclePlan:
    """One vehicle's share of the plan: its route and the mission built from it (compared by identity).
    An idle vehicle (the router gave it no points: the longest mission is shorter without it) has
    no mission (None) and gets no mission files."""

    vehicle: Vehicle
    route: VehicleRoute
    mission: Mission | None

    @property
    def name(self) -> str:
        return self.vehicle.name

    @property
    def idle(self) -> bool:
        return self.mission is None

    @property
    def detection_points(self) -> int:
        return len(self.route.order)

    @property
    def path_nmi(self) -> float:
        return float(self.route.length_nmi)

    @property
    def mission_time_h(self) -> float:
        return float(self.route.time_h)

    @property
    def feasible(self) -> bool:
        return bool(self.route.feasible)


@dataclass(frozen=True, eq=False)
class Plan:
    """The result of :func:`plan`.  Frozen through and through; compared and hashed by identity
    (it holds the layout's and the routes' arrays, see :mod:`missionplan.frozen`)."""

    scenario: Scenario
    layout: Layout
    routing: RoutingResult
    vehicles: tuple[VehiclePlan, ...]
    seed: int
    seconds: Mapping[str, float] = field(default_factory=FrozenMap)  # per stage
    notes: tuple[str, ...] = ()  # what the planner changed to make the plan fit (simplified polygons, fences)

    def __post_init__(self) -> None:
        object.__setattr__(self, "vehicles", tuple(self.vehicles))
        object.__setattr__(self, "seconds", FrozenMap(self.seconds))
        object.__setattr__(self, "notes", tuple(self.notes))

    def vehicle(self, name: str) -> VehiclePlan:
        for v in self.vehicles:
            if v.name == name:
                return v
        raise KeyError(name)

    @property
    def longest_path_nmi(self) -> float:
        return max(v.path_nmi for v in self.vehicles)

    @property
    def total_path_nmi(self) -> float:
        return sum(v.path_nmi for v in self.vehicles)

    @property
    def path_std_nmi(self) -> float:
        return float(np.std([v.path_nmi for v in self.vehicles]))

    @property
    def longest_mission_time_h(self) -> float:
        return max(v.mission_time_h for v in self.vehicles)

    def summary(self) -> dict:
        cov = self.layout.coverage
        return {
            "scenario": self.scenario.name,
            "detection_points": int(len(self.layout.points)),
            "layout_method": self.layout.method,
            "routing_method": self.scenario.planner.routing,
            "vehicles": [
                {
                    "name": v.name,
                    "class": v.vehicle.vehicle_class.name,
                    "detection_radius_nmi": v.vehicle.vehicle_class.detection_radius_nmi,
                    "firmware": v.vehicle.vehicle_class.firmware,
                    "detection_points": v.detection_points,
                    "idle": v.idle,
                    **({"note": IDLE_NOTE} if v.idle else {}),
                    "mission_items": 0 if v.mission is None else len(v.mission.items),
                    "path_nmi": round(v.path_nmi, 3),
                    "mission_time_h": round(v.mission_time_h, 4),
                    "endurance_nmi": _json_number(v.vehicle.vehicle_class.endurance_nmi),
                    "feasible": v.feasible,
                    "files": {} if v.idle else {"plan": f"{v.name}.plan", "waypoints": f"{v.name}.waypoints"},
                }
                for v in self.vehicles
            ],
            "longest_path_nmi": round(self.longest_path_nmi, 3),
            "total_path_nmi": round(self.total_path_nmi, 3),
            "path_std_nmi": round(self.path_std_nmi, 3),
            "longest_mission_time_h": round(self.longest_mission_time_h, 4),
            "coverage": {"fraction": cov.fraction, "verified": bool(cov.verified), "samples": int(cov.samples),
                         "left_out_nmi2": round(float(getattr(cov, "left_out_nmi2", 0.0)), 6)},
            "seed": self.seed,
            "seconds": {k: round(v, 3) for k, v in self.seconds.items()},
            "notes": list(self.notes),
        }

    def write(self, out_dir: str | Path, *, plots: bool = True, quiet: bool = True) -> Path:
        """Writes every output file into ``out_dir`` (atomically) and returns its path.
        Unless ``quiet``, says so on stderr (the plots take a few seconds)."""
        from . import files

        out_dir = Path(out_dir)
        check_output_dir(out_dir)
        t0 = time.perf_counter()
        what = "the mission files" + (" and plots" if plots else "")
        note(f"writing {what} ...", quiet=quiet)
        beat = contextlib.nullcontext() if quiet else Heartbeat(lambda s: note(f"writing {what}: {s:.0f} s"))
        with beat, atomic_output_dir(out_dir) as tmp:
            for v in self.vehicles:
                if v.mission is None:
                    continue  # idle: nothing to upload
                files.write_plan(v.mission, safe_child(tmp, f"{v.name}.plan"))
                files.write_wpl(v.mission, safe_child(tmp, f"{v.name}.waypoints"))
            (tmp / "plan.geojson").write_text(json.dumps(self.geojson(), indent=1))
            (tmp / ITEMS_FILE).write_text(SearchPlan.from_plan(self).to_json())
            if plots:
                from .maps import write_plan_maps

                write_plan_maps(self, tmp)
            seconds = dict(self.seconds)
            seconds["write"] = time.perf_counter() - t0
            summary = self.summary()
            summary["seconds"] = {k: round(v, 3) for k, v in seconds.items()}
            (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        return out_dir

    def geojson(self) -> dict:
        """The whole plan as one GeoJSON FeatureCollection in WGS84 (what plan.geojson holds)."""
        from .files.geojson import feature, feature_collection

        frame = self.scenario.frame
        sc = self.scenario

        def ring(poly):
            return frame.xy_to_lonlat_array(np.asarray(poly.exterior.coords)).tolist()

        feats = [feature({"type": "Polygon", "coordinates": [ring(sc.area.polygon)]}, kind="area", name=sc.name)]
        for obs in sc.obstacles:
            feats.append(feature({"type": "Polygon", "coordinates": [ring(obs.polygon)]}, kind="obstacle", name=obs.name))
        for cell in self.layout.regions.cells:
            for poly in polygon_parts(cell.water):
                rings = [ring(poly)] + [frame.xy_to_lonlat_array(np.asarray(r.coords)).tolist() for r in poly.interiors]
                feats.append(feature({"type": "Polygon", "coordinates": rings}, kind="region",
                                     value_class=cell.value_class, mean_value=round(cell.mean_value, 6),
                                     ix=cell.ix, iy=cell.iy))
        owner = {}
        for v in self.vehicles:
            for i in v.route.order:
                owner[int(i)] = v
        lonlat = frame.xy_to_lonlat_array(self.layout.points)
        for i, (lon, lat) in enumerate(lonlat):
            v = owner.get(i)
            feats.append(feature({"type": "Point", "coordinates": [lon, lat]}, kind="detection", index=i,
                                 vehicle=v.name if v else None,
                                 **{"class": v.vehicle.vehicle_class.name if v else None},
                                 value_class=self.layout.value_class[i],
                                 radius_nmi=float(self.layout.radius[i])))
        for v in self.vehicles:
            path = frame.xy_to_lonlat_array(v.route.path_xy)
            if v.idle:
                feats.append(feature({"type": "Point", "coordinates": path[0].tolist()}, kind="start", vehicle=v.name,
                                     idle=True, note=IDLE_NOTE))
                continue
            feats.append(feature({"type": "LineString", "coordinates": path.tolist()}, kind="route", vehicle=v.name,
                                 path_nmi=round(v.path_nmi, 3)))
            for (lon, lat), kind in zip(path, v.route.kinds):
                if kind == "detour":
                    feats.append(feature({"type": "Point", "coordinates": [lon, lat]}, kind="detour", vehicle=v.name))
            feats.append(feature({"type": "Point", "coordinates": path[0].tolist()}, kind="start", vehicle=v.name))
        return feature_collection(feats)


# What a plan output folder holds; Plan.write replaces only a folder of these (see check_output_dir).
OUTPUT_NAMES = ("summary.json", "plan.geojson", ITEMS_FILE, "plan.png", "plan.html", "convergence.png")
OUTPUT_SUFFIXES = (".plan", ".waypoints")


def is_plan_output_file(rel: str) -> bool:
    """Whether ``rel`` (a path relative to a plan output folder) is a file Plan.write writes."""
    return rel in OUTPUT_NAMES or ("/" not in rel and Path(rel).suffix in OUTPUT_SUFFIXES)


def check_output_dir(out_dir: str | Path) -> None:
    """Refuses an output path that is neither missing, empty, nor an earlier plan output."""
    check_replaceable_dir(out_dir, what="a plan output", marker="summary.json", allowed=is_plan_output_file)


def _json_number(x: float):
    return None if not math.isfinite(x) else x


def plan(
    scenario: Scenario,
    *,
    seed: int | None = None,
    quiet: bool = True,
    progress: Callable[[int, int, str], None] | None = None,
    executor=None,
) -> Plan:
    """Runs layout -> routing -> missions.  ``seed`` overrides the scenario's seed.  ``executor``
    (any ``concurrent.futures``-like executor, Dask's ``Client.get_executor()`` too) runs the
    router's starts of its sub-problems; without one, several starts run on local processes.

    First the preflight (:mod:`missionplan.preflight`) sizes the plan and refuses one the planner or
    the vehicles cannot take; a simplified polygon or geofence is reported on stderr and in ``notes``.
    """
    note(f"planning {scenario.name} ...", quiet=quiet)  # before the imports (numba): a busy machine takes seconds
    from .capacity import check_mission_fits
    from .fence import check_routes_inside
    from .layout import make_layout
    from .missions import build_mission
    from .preflight import fit_fences, preflight
    from .routing import prepare_routing, route_scenario

    seed = scenario.seed if seed is None else int(seed)
    seconds: dict[str, float] = {}
    t = time.perf_counter()
    pre = preflight(scenario)
    scenario = pre.scenario
    for text in pre.notes:
        note(f"note: {text}", quiet=False)
    seconds["preflight"] = time.perf_counter() - t
    # The routing kernels compile (first run after an install) or load in the background while the layout runs.
    kernels = prepare_routing(scenario.planner, report=None if quiet else note, background=True)
    t = time.perf_counter()
    with contextlib.nullcontext() if quiet else Heartbeat(lambda s: note(f"laying out detection points: {s:.0f} s")):
        layout = make_layout(scenario, seed=seed, regions=pre.regions)
    seconds["layout"] = time.perf_counter() - t
    left = layout.coverage.left_out_nmi2
    note(f"layout: {len(layout.points)} detection points ({layout.method}), coverage "
         f"{100 * layout.coverage.fraction:.2f}% verified"
         + (f" ({left:.3g} nmi^2 no vehicle can search left out, planner.min_coverage allowing)" if left else "")
         + f" in {seconds['layout']:.1f}s", quiet=quiet)

    t = time.perf_counter()
    kernels.wait()
    seconds["kernels"] = time.perf_counter() - t  # what the layout left of the kernels' compile or load

    if progress is None and not quiet:
        bar = Progress("routing", 1)

        def progress(done, total, text=""):
            bar.total = max(1, total)
            bar.update(done, text)

    t = time.perf_counter()
    routing = route_scenario(scenario, layout, seed=seed, progress=progress, executor=executor)
    seconds["routing"] = time.perf_counter() - t

    t = time.perf_counter()
    by_name = {r.name: r for r in routing.routes}
    fences, fence_notes = fit_fences(scenario, {name: r.path_xy for name, r in by_name.items()})  # idle: its start
    fence_of = {name: f for names, f in fences for name in names}
    vehicles = []
    for v in scenario.vehicles:
        route = by_name[v.name]
        if route.idle:
            vehicles.append(VehiclePlan(v, route, None))
            continue
        fence = fence_of[v.name]
        check_routes_inside(fence, [(v.name, route.path_xy)])
        mission = build_mission(scenario, v, route.path_xy, route.kinds, fence=(fence.polygons, fence.circles))
        check_mission_fits(scenario, v, mission)
        vehicles.append(VehiclePlan(v, route, mission))
    for text in fence_notes:
        note(f"note: {text}", quiet=False)
    seconds["missions"] = time.perf_counter() - t
    result = Plan(scenario, layout, routing, tuple(vehicles), seed, seconds, pre.notes + tuple(fence_notes))
    note(f"routing: longest path {result.longest_path_nmi:.1f} nmi, total {result.total_path_nmi:.1f} nmi, "
         f"longest mission {result.longest_mission_time_h:.2f} h ({seconds['routing']:.1f}s)", quiet=quiet)
    idle = [v.name for v in vehicles if v.idle]
    if idle:
        note(f"routing: {len(idle)} vehicle(s) left idle at their start (no points assigned: the longest mission "
             f"is shorter without them; planner.use_every_vehicle = true gives each a point): {', '.join(idle)}",
             quiet=quiet)
    for v in vehicles:
        if not v.feasible:
            note(f"warning: {v.name}'s route ({v.path_nmi:.1f} nmi) exceeds its endurance "
                 f"({v.vehicle.vehicle_class.endurance_nmi:g} nmi)", quiet=False)
    return result


def exported_path_nmi(mission: Mission, start_lonlat: tuple[float, float] | None = None) -> float:
    """Geodesic length of a mission's positional waypoints (from the home/start), in nmi."""
    pts = []
    if mission.home is not None:
        pts.append((mission.home[1], mission.home[0]))
    elif start_lonlat is not None:
        pts.append(start_lonlat)
    for item in mission.items:
        if item.has_position and (item.x or item.y):
            pts.append((item.y, item.x))
    return geodesic_length_nmi(pts)
