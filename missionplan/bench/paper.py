"""The paper's published figures that the bench compares with.

Ji, Shi, Feng, Ji, Xu, Sensors 2026, 26(16), 5195 (doi:10.3390/s26165195): Tables 3-5 (one
vehicle, radius 5 nmi), the four-vehicle runs of Sections 4.1-4.3 and Table 6 (15 extended
instances, mean and standard deviation over five runs), with the scenario geometry and the
Table 2 settings.  Lengths are nautical miles.  ``time_saving_vs_single`` is the paper's
"completion time reduced by" figure, 1 - longest four-vehicle path / single-vehicle path.

The figures live in one data file shipped with the package (``missionplan/data/paper_reference.json``),
so an installed copy has them; the tests check them against their own copy.
"""

from __future__ import annotations

import json
from importlib import resources

SOURCE = "Ji et al., Sensors 2026, 26(16), 5195, doi:10.3390/s26165195"
REFERENCE_FILE = "paper_reference.json"


def load_paper_figures() -> dict:
    """The parsed reference file (a fresh dict on every call)."""
    return json.loads(resources.files("missionplan").joinpath("data", REFERENCE_FILE).read_text(encoding="utf-8"))


PAPER = load_paper_figures()
