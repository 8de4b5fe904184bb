"""How large a plan the planner takes on: every size it checks before it starts, in one place.

Each limit is a named constant so that a faster planner can raise it here and nowhere else.
The figures were measured on this project's machine (2 cores, 24 GiB) by
``python benchmarks/planner_limits.py``, which prints them; the comments give the measurement
each limit rests on.  :mod:`missionplan.preflight` estimates a scenario's sizes from its
geometry (before any layout or routing) and refuses one beyond a limit with the estimate and
the limit, naming the key to change.
"""

from __future__ import annotations

# Detection points a plan may need (estimated from the water area, the detection radius and the
# coast length).  5,804 points (60 x 60 nmi at radius 0.5 nmi; estimated 5,663) were laid out and
# routed in 2.5 GB; the cost matrix grows with the square of the count: about 7 GB at 10,000.
MAX_DETECTION_POINTS = 10_000

# Samples of the coverage proof (a coverage_grid_nmi grid over the water plus the coasts at
# half that spacing).  2.6 million samples (400 x 400 nmi) took 0.44 GB; 25 million is more than
# the 0.25-nmi grid over the largest area the local frame allows (18 million).
MAX_COVERAGE_SAMPLES = 25_000_000

# Vertices of the sea area and the obstacles together, after simplification.  A real coastline
# has thousands; an area of 20,000 wiggling vertices took the layout 2 GB before its routing.
MAX_POLYGON_VERTICES = 20_000

# Memory the obstacle-avoiding cost matrix and the router may take (estimated from the number of
# route nodes, the corners of the inflated obstacles and the obstacle count: 3.15 GB estimated for
# a measured 2.48 GB at 5,804 points, 1.30 GB for 1.43 GB around 200 islets).  Half the machine:
# the rest is for the layout, the operating system and whatever else runs.
MAX_ROUTING_BYTES = 12 * 2**30

# Work of the cost matrix's segment tests: (segment, obstacle edge) tests for every pair whose
# bounding box meets an obstacle's (measured on sampled pairs).  2.5e7 a second of CPU here,
# wherever obstacles dominate (100 islets: 2.1e8 in 8.3 s; 200 islets: 1.4e9 in 56 s; a coast of
# 2,000 vertices: 3.2e8 in 12 s).  A real survey of 3,800 points, a 3,000-vertex coast and 81
# islands needs 5e10 (about half an hour); the limit is about an hour.
MAX_VISIBILITY_TESTS = 1e11
VISIBILITY_TESTS_PER_SECOND = 2.5e7

# Sub-regions of the value classification (nx * ny): each is clipped to the water one by one.
MAX_SUBREGIONS = 40_000

# Cells of the paper layout's stratified Poisson-disk grid (cells of poisson_grid_factor * r^2,
# visited one by one in Python): 250 for the irregular example at Table 2's factor of 2.3.
MAX_POISSON_CELLS = 1_000_000

# Vertices closer together than this fraction of the smallest detection radius are detail the
# plan cannot use: such a polygon is simplified (by Douglas-Peucker at this tolerance; also at
# most a tenth of the safety margin) and the plan says so.  At radius 5 nmi: 0.005 nmi, 9 m.
SIMPLIFY_TOLERANCE_OF_RADIUS = 1e-3

# Speeds: below 0.01 kn (5 mm/s) a mission time overflows nothing but means nothing either; the
# GA's times overflow to infinity near 1e-300 kn.  Above 1000 kn no vehicle this plans for goes.
MIN_SPEED_KN = 0.01
MAX_SPEED_KN = 1000.0

# A detection disc wider than anything the local frame holds (everything lies within 600 nmi
# of the origin) covers it all; a larger radius is a typo (metres for nautical miles, say).
MAX_DETECTION_RADIUS_NMI = 1200.0

# The GA's work, population x generations x points, at about 4e7 a second here (the paper's
# 120 x 3000 on 300 points: 2.4 s).  Without planner.time_limit_s, a plan estimated to take
# longer than this is refused.
MAX_GA_SECONDS = 24 * 3600.0
GA_GENE_STEPS_PER_SECOND = 4e7
