"""Application layer: fit cases — a TOML file naming a measured test, its channel(s), filter,
fit window and models — and the pulse the fitting demo uses when no real test is at hand.

A case file (``fits/<case>.toml``)::

    title = "NHTSA 10146, 2018 Camry, full frontal 57 km/h: rear-seat crossmembers"
    [test]
    path = "nhtsa/v10146"          # under the data root (JAXCRASH_DATA, default ../shared/data),
                                   # or absolute, or relative to the case file ("./...")
    channels = [93, 94]            # averaged
    cfc = 60                       # or "none"
    [fit]
    models = ["kelvin", "macmillan", "halfsine", "haversine", "triangular", "campbell"]
    window_s = [0.0, 0.15]         # optional; default 0 to 1.3·t_end
    loss = "linear"                # optional
    [output]                       # relative to the case file
    json = "v10146-crossmembers.json"
    plot = "v10146-crossmembers.png"

Unknown keys are errors (a typo is never silently ignored); every problem raises
:class:`CaseError`, one line ``"<file>: <where>: <problem>"`` naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..fit import FitError, fittable_models
from ..fit.objectives import DEFAULT_OBJECTIVE, OBJECTIVES
from ..fit.objectives import weights as residual_weights
from ..fit.problem import LOSSES
from ..models import FITTABLE, FREE_FORM, PAIR_ELEMENTS, mchenry
from ..signal import Pulse, cfc_filter, kinematics, pulse_metrics
from ..units import STANDARD_GRAVITY
from .barrier_case import DemoCase
from .inputs import (
    InputFileError,
    Problem,
    check_keys,
    integer,
    load_toml,
    resolve_data_path,
    string,
    table_of,
    vector,
)


class CaseError(InputFileError):
    """A case file that cannot be used; ``str()`` is ``"<file>: <problem>"``."""


@dataclass(frozen=True)
class FitCase:
    """A parsed case file; paths resolved (data under the data root, outputs beside the case)."""

    path: Path
    title: str
    data: Path
    channels: tuple[int, ...]
    cfc: int | None
    models: tuple[str, ...]
    window_s: tuple[float, float] | None
    loss: str
    objective: str
    weights: dict[str, float] | None
    json_path: Path | None
    plot_path: Path | None


TOP_KEYS = ("title", "test", "fit", "output")
TEST_KEYS = ("path", "channels", "cfc")
FIT_KEYS = ("models", "window_s", "loss", "objective", "weights")
OUTPUT_KEYS = ("json", "plot")
CFC_CLASSES = (60, 180, 600, 1000)


def load_case(path: str | Path) -> FitCase:
    """Reads and checks a case file (see the module docstring).

    Args:
        path: the case file.

    Returns:
        The parsed :class:`FitCase`.

    Raises:
        CaseError: naming the key, for a missing or unknown key or a value of the wrong type or
        range.
    """
    return load_toml(path, CaseError, "case", _load)


def _load(path: Path, document: dict) -> FitCase:
    check_keys(document, TOP_KEYS, "top level")
    title = string(document["title"], "title") if "title" in document else path.stem
    if "test" not in document:
        raise Problem('needs a [test] table with path = "..." and channels = [...]')
    test = table_of(document["test"], "[test]")
    check_keys(test, TEST_KEYS, "[test]")
    if "path" not in test:
        raise Problem('[test]: path = "..." (the measured test) is required')
    data = resolve_data_path(string(test["path"], "[test] path"), path.parent)
    channels = test.get("channels")
    if not (isinstance(channels, list) and channels):
        raise Problem(f"[test] channels must be a non-empty list of curve numbers, got {channels!r}")
    channels = tuple(integer(c, f"[test] channels[{i}]") for i, c in enumerate(channels))
    cfc = test.get("cfc", 60)
    if cfc == "none":
        cfc = None
    elif isinstance(cfc, bool) or cfc not in CFC_CLASSES:
        raise Problem(f'[test] cfc must be 60, 180, 600, 1000 or "none", got {cfc!r}')

    fit = table_of(document.get("fit", {}), "[fit]")
    check_keys(fit, FIT_KEYS, "[fit]")
    models = fit.get("models", "all")
    if models == "all":
        models = fittable_models()
    if not (isinstance(models, list) and models and all(isinstance(m, str) for m in models)):
        raise Problem(f'[fit] models must be "all" or a non-empty list of model names, got {models!r}')
    unknown = [m for m in models if m not in FITTABLE]
    if unknown:
        raise Problem(
            f"[fit] models: unknown or not fittable {unknown[0]!r}; "
            f"choose from {', '.join([*fittable_models(), *FREE_FORM])} "
            f"(two vehicles: also {', '.join(PAIR_ELEMENTS)})"
        )
    window = None
    if "window_s" in fit:
        t0, t1 = vector(fit["window_s"], "[fit] window_s")
        if not t0 < t1:
            raise Problem(f"[fit] window_s = [{t0:g}, {t1:g}]: the start must be before the end")
        window = (t0, t1)
    loss = fit.get("loss", "linear")
    if loss not in LOSSES:
        raise Problem(f"[fit] loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    objective = fit.get("objective", DEFAULT_OBJECTIVE)
    if objective not in OBJECTIVES:
        raise Problem(f"[fit] objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    weights = None
    if "weights" in fit:
        weights = dict(table_of(fit["weights"], "[fit] weights"))
        try:
            residual_weights(objective, weights)
        except FitError as error:
            raise Problem(f"[fit] weights: {error}") from None

    output = table_of(document.get("output", {}), "[output]")
    check_keys(output, OUTPUT_KEYS, "[output]")
    outputs = {
        key: path.parent / string(output[key], f"[output] {key}") for key in OUTPUT_KEYS if key in output
    }
    return FitCase(
        path=path,
        title=title,
        data=data,
        channels=channels,
        cfc=cfc,
        models=tuple(models),
        window_s=window,
        loss=loss,
        objective=objective,
        weights=weights,
        json_path=outputs.get("json"),
        plot_path=outputs.get("plot"),
    )


# --- the demo's stand-in for a measured pulse -------------------------------------------

#: The synthetic test: the McHenry bilinear front of the model-comparison case (``DemoCase``:
#: 1500 kg at 56 km/h, restitution 0.15) — a model jaxcrash does not fit, so every fitted model
#: is judged against a shape that is not its own — plus 1 g of white noise, sampled at 10 kHz
#: from −20 ms, CFC 60 filtered like a real channel.
SYNTHETIC_CASE = DemoCase()
SYNTHETIC_NOISE_G = 1.0


def synthetic_pulse(seed: int = 2026) -> Pulse:
    """A clearly labelled synthetic crash pulse (see ``SYNTHETIC_CASE``).

    Args:
        seed: the noise generator's seed.

    Returns:
        The conditioned :class:`~jaxcrash.signal.Pulse`.
    """
    case = SYNTHETIC_CASE
    # NumPy arrays into the JAX functions (typed loosely here: they take any array).
    t: Any = np.arange(-0.020, 0.200, 1e-4)
    params: Any = case.model_params()["mchenry"]
    _, _, a = mchenry.response(params, t, v0=case.speed_mps, mass=case.mass_kg)
    noise = np.random.default_rng(seed).normal(scale=SYNTHETIC_NOISE_G * STANDARD_GRAVITY, size=t.size)
    raw: Any = np.asarray(a) + noise
    filtered: Any = np.asarray(cfc_filter(raw, 1e4, 60))
    velocity, crush = (np.asarray(q) for q in kinematics(t, filtered, v0=case.speed_mps))
    metrics = {
        k: (bool(v) if k == "pulse_complete" else float(v))
        for k, v in pulse_metrics(t, filtered, v0=case.speed_mps).items()
    }
    return Pulse(
        test_id="SYNTHETIC (McHenry bilinear front + 1 g noise, not a real test)",
        channels=(1,),
        names=("synthetic McHenry pulse",),
        sources=("jaxcrash.app.fit_cases.synthetic_pulse",),
        vehicle_number=1,
        mass_kg=case.mass_kg,
        impact_speed_mps=case.speed_mps,
        sample_rate_hz=1e4,
        cfc=60,
        standard="j211",
        time_zero_s=0.0,
        bias_mps2=0.0,
        time_s=t,
        raw_accel_mps2=raw,
        accel_mps2=filtered,
        velocity_mps=velocity,
        displacement_m=crush,
        metrics=metrics,
    )


#: The demo's real test, as in ``fits/v10146-crossmembers.toml``: NHTSA 10146 under the data
#: root, the mean of the rear-seat crossmembers (curves 93, 94), CFC 60.
DEMO_TEST = ("nhtsa/v10146", (93, 94), 60)


__all__ = [
    "CaseError",
    "DEMO_TEST",
    "FitCase",
    "load_case",
    "synthetic_pulse",
    "SYNTHETIC_CASE",
    "SYNTHETIC_NOISE_G",
]
