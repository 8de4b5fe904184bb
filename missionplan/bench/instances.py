"""The bench's instances: which scenario file, which group, which modes, and the paper's figures.

Groups:
- ``single``: Tables 3-5, one vehicle with radius 5 nmi everywhere (examples/paper/*-r5.toml),
  in four modes: the baseline, the paper's method, the paper's layout routed by this project's
  solver ("hybrid", which tells the layout's share from the GA's) and this project's default;
- ``four``: the four-vehicle runs of Sections 4.1-4.3 (examples/<area>.toml), paper, hybrid, default;
- ``extended``: Table 6's 15 instances (examples/extended/*.toml), paper and default.

``--instances paper`` selects ``single`` and ``four``; ``extended`` selects Table 6.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from ..errors import UserInputError
from .paper import PAPER

AREAS = ("circular", "rectangular", "irregular")
EXTENDED = ("C1", "C2", "C3", "C4", "C5", "R1", "R2", "R3", "R4", "R5", "I1", "I2", "I3", "I4", "I5")
SELECTIONS = ("paper", "extended", "all")


class BenchInputError(UserInputError):
    """A bench option or instance that cannot be used."""


@dataclass(frozen=True)
class BenchInstance:
    group: str
    name: str
    scenario_path: str
    modes: tuple[str, ...]
    paper: dict  # the paper's published figures for this instance

    @property
    def key(self) -> str:
        return f"{self.group}/{self.name}"


def default_examples_dir() -> Path:
    """The scenario files shipped with the package: ``missionplan/bench/scenarios``.

    In the repository that folder is a symbolic link to ``examples/`` (one copy of each file);
    a wheel, and so ``pip install .``, holds real copies of the files the bench reads."""
    return (Path(__file__).resolve().parent / "scenarios").resolve()


def bench_instances(selection: str = "all", examples_dir: str | Path | None = None,
                    only: Iterable[str] | None = None) -> tuple[BenchInstance, ...]:
    """The instances of ``selection`` ("paper", "extended" or "all"), optionally only the named ones."""
    if selection not in SELECTIONS:
        raise BenchInputError(f"--instances must be one of {', '.join(SELECTIONS)}, got {selection!r}")
    root = Path(examples_dir) if examples_dir is not None else default_examples_dir()
    out: list[BenchInstance] = []
    if selection in ("paper", "all"):
        for area in AREAS:
            out.append(BenchInstance("single", area, str(root / "paper" / f"{area}-r5.toml"),
                                     ("baseline", "paper", "hybrid", "default"), PAPER["results_single_vehicle"][area]))
        for area in AREAS:
            out.append(BenchInstance("four", area, str(root / f"{area}.toml"),
                                     ("paper", "hybrid", "default"), PAPER["results_four_vehicles"][area]))
    if selection in ("extended", "all"):
        for name in EXTENDED:
            out.append(BenchInstance("extended", name, str(root / "extended" / f"{name}.toml"),
                                     ("paper", "default"), PAPER["table6_mean_std"][name]))
    if only is not None:
        wanted = {w.strip() for w in only if w.strip()}
        known = {i.name for i in out}
        unknown = sorted(wanted - known)
        if unknown:
            raise BenchInputError(f"--only: no instance named {unknown[0]!r} in {selection!r} "
                                  f"(known: {', '.join(sorted(known))})")
        out = [i for i in out if i.name in wanted]
    for inst in out:
        if not Path(inst.scenario_path).is_file():
            where = "the --examples folder" if examples_dir is not None else "this installation of missionplan"
            raise BenchInputError(f"{inst.scenario_path}: scenario file not found in {where} "
                                  f"(give --examples DIR: a folder laid out like the repository's examples/)")
    return tuple(out)
