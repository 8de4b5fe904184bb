"""Units. Local coordinates are nautical miles (x east, y north); speeds are knots."""

METERS_PER_NMI = 1852.0  # international nautical mile, exact
SECONDS_PER_HOUR = 3600.0


def knots_to_mps(knots: float) -> float:
    return knots * METERS_PER_NMI / SECONDS_PER_HOUR
