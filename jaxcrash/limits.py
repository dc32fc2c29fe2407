"""Leaf module (any layer may use it): the ranges of physical inputs that jaxcrash accepts.

A value outside its range is an input error, not a result: a header mass of 0 or 1e300 kg, an
impact speed of 1e-300 km/h or an infinite mass would only produce meaningless numbers. The
ranges are wide on purpose (a moped to a laden truck, a bumper test to a high-speed crash);
SI units.
"""

from __future__ import annotations

import math

from .units import from_kmh

#: Vehicle mass, kg.
MASS_RANGE_KG = (50.0, 100_000.0)
#: Impact (closing) speed, m/s: 1 to 500 km/h.
SPEED_RANGE_MPS = (from_kmh(1.0), from_kmh(500.0))


def out_of_range(value: float, limits: tuple[float, float]) -> bool:
    """Whether ``value`` is not a finite number within ``limits`` (inclusive).

    Args:
        value: the value, in the unit of ``limits``.
        limits: (low, high), inclusive.

    Returns:
        True when ``value`` is NaN, infinite or outside the range.
    """
    return not (math.isfinite(value) and limits[0] <= value <= limits[1])


__all__ = ["MASS_RANGE_KG", "SPEED_RANGE_MPS", "out_of_range"]
