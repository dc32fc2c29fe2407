"""Fitting layer, what a fit minimises: the weights of its acceleration, velocity, crush and
end-value residuals (``problem``: each scaled so that a 1 % error of the velocity, relative to
the impact speed, or of the crush, relative to the measured dynamic crush, weighs as much as an
acceleration error of 1 % of the measured peak; the end values — ΔV at the window's end and the
peak crush X — weigh as their whole series would with every sample off by their error), by
preset or explicitly.

- ``pulse``: the acceleration alone — the shape a filter or a rating compares;
- ``kinematics``: the velocity and crush series and the end values — ΔV, X and t_X, what a
  reconstruction uses;
- ``joint``: all four.

:data:`DEFAULT_OBJECTIVE` is chosen by the study in ``fits/README.md`` ("Objectives").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

from .errors import FitError, FitKind

__all__ = ["DEFAULT_OBJECTIVE", "OBJECTIVES", "Weights", "weights"]


class Weights(NamedTuple):
    """The weights of the acceleration, velocity, crush and end-value residuals (≥ 0, not all 0)."""

    accel: float
    velocity: float
    crush: float
    end_values: float


#: The end values' weight in the presets: at 1 a Kelvin element on test 10146 trades 7 % of ΔV
#: for its pulse shape; at 3 every model whose form allows it keeps ΔV and X within 2.5 %.
END_VALUE_WEIGHT = 3.0
#: The presets, by name.
OBJECTIVES: dict[str, Weights] = {
    "pulse": Weights(1.0, 0.0, 0.0, 0.0),
    "kinematics": Weights(0.0, 1.0, 1.0, END_VALUE_WEIGHT),
    "joint": Weights(1.0, 1.0, 1.0, END_VALUE_WEIGHT),
}
#: The objective of a fit that names none.
DEFAULT_OBJECTIVE = "joint"


def weights(objective: str | None = None, overrides: Mapping[str, float] | None = None) -> Weights:
    """The weights of a preset, some of them replaced.

    Args:
        objective: a name of :data:`OBJECTIVES` (None: :data:`DEFAULT_OBJECTIVE`).
        overrides: residual name ("accel", "velocity", "crush", "end_values") → weight.

    Returns:
        The :class:`Weights`.

    Raises:
        FitError: an unknown objective or residual, a weight that is negative or not finite, or
            every weight 0 (``FitKind.SETUP``).
    """
    name = DEFAULT_OBJECTIVE if objective is None else objective
    if name not in OBJECTIVES:
        raise FitError(f"unknown objective {name!r}; choose one of {', '.join(OBJECTIVES)}", FitKind.SETUP)
    chosen = OBJECTIVES[name]._asdict()
    for key, value in (overrides or {}).items():
        if key not in chosen:
            raise FitError(
                f"unknown residual {key!r} in weights; choose from {', '.join(chosen)}", FitKind.SETUP
            )
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        if not (math.isfinite(number) and number >= 0):
            raise FitError(f"weight of {key} must be a finite number ≥ 0, got {value!r}", FitKind.SETUP)
        chosen[key] = number
    if not any(chosen.values()):
        raise FitError("every residual's weight is 0: nothing to fit", FitKind.SETUP)
    return Weights(**chosen)
