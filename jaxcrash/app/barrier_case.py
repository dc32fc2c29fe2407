"""Application layer: the default rigid-barrier case, evaluated with every model.

A 1500 kg car hits a rigid barrier at 56 km/h and rebounds with restitution 0.15, so
ΔV = −V(1 + ε) ≈ −1.15·V. :meth:`DemoCase.model_params` turns these targets into one
``Params`` per model of :data:`jaxcrash.models.MODELS` with each model's ``barrier_params``, each
with a duration that gives a realistic pulse (75–110 ms, peaks of 35–55 g); :func:`run_demo`
evaluates them on one time grid. SI throughout; g and km/h belong to the report and CLI layers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import numpy as np

from ..models import MODELS
from ..units import from_kmh

TIME_GRID_END_S = 0.150
TIME_GRID_SAMPLES = 1501


@dataclass(frozen=True)
class DemoCase:
    """Vehicle-to-rigid-barrier impact: mass (kg), impact speed (m/s) and target restitution."""

    mass_kg: float = 1500.0
    speed_mps: float = from_kmh(56.0)
    restitution: float = 0.15

    @property
    def delta_v_mps(self) -> float:
        """Target velocity change ΔV = −V(1 + ε) (m/s, negative)."""
        return -self.speed_mps * (1.0 + self.restitution)

    def model_params(self) -> dict[str, Any]:
        """One ``Params`` per model in :data:`MODELS`, in its order, matching this case's targets.

        Each model's ``barrier_params`` (the model protocol) builds a representative pulse;
        every model except Campbell (plastic, ΔV = −V) reproduces the target restitution.
        """
        return {
            name: model.barrier_params(v0=self.speed_mps, mass=self.mass_kg, restitution=self.restitution)
            for name, model in MODELS.items()
        }


@dataclass(frozen=True)
class ModelRun:
    """One model on the demo grid: its parameters (SI floats), kinematics and characteristics."""

    params: NamedTuple
    crush_m: np.ndarray
    velocity_mps: np.ndarray
    accel_mps2: np.ndarray
    characteristics: dict[str, float]


@dataclass(frozen=True)
class DemoResult:
    """Every model of a :class:`DemoCase` on the common time grid ``time_s``."""

    case: DemoCase
    time_s: np.ndarray
    runs: dict[str, ModelRun]


def _as_floats(params: Any) -> NamedTuple:
    return type(params)(*(float(value) for value in params))


def run_demo(case: DemoCase = DemoCase()) -> DemoResult:
    """Evaluates every model's ``response`` (jit-compiled) and ``characteristics`` for ``case``.

    Args:
        case: The impact to evaluate (default: the 1500 kg, 56 km/h case).

    Returns:
        Every model's crush, velocity, acceleration and characteristics on the time grid.
    """
    time_s = np.linspace(0.0, TIME_GRID_END_S, TIME_GRID_SAMPLES)
    runs = {}
    for name, params in case.model_params().items():
        model = MODELS[name]
        crush, velocity, accel = jax.jit(model.response)(params, time_s, v0=case.speed_mps, mass=case.mass_kg)
        characteristics = jax.jit(model.characteristics)(params, v0=case.speed_mps, mass=case.mass_kg)
        runs[name] = ModelRun(
            params=_as_floats(params),
            crush_m=np.asarray(crush),
            velocity_mps=np.asarray(velocity),
            accel_mps2=np.asarray(accel),
            characteristics={key: float(value) for key, value in characteristics.items()},
        )
    return DemoResult(case=case, time_s=time_s, runs=runs)
