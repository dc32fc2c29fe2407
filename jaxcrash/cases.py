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

Problems raise :class:`CaseError` whose message names the file and the problem.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .demo import DemoCase
from .fit import fittable_models
from .inputs import read_toml, resolve_data_path
from .models import mchenry
from .signal import Pulse, cfc_filter, kinematics, pulse_metrics
from .units import STANDARD_GRAVITY



class CaseError(ValueError):
    """A case file that cannot be used; ``str()`` is ``"<file>: <problem>"``."""

    def __init__(self, path, problem: str):
        super().__init__(f"{path}: {problem}")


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
    json_path: Path | None
    plot_path: Path | None


def load_case(path) -> FitCase:
    """Reads and checks a case file (see the module docstring)."""
    path = Path(path)
    document = read_toml(path, CaseError, "case")
    test = document.get("test")
    if not isinstance(test, dict) or "path" not in test:
        raise CaseError(path, "needs a [test] table with path = \"...\"")
    channels = test.get("channels")
    if not (isinstance(channels, list) and channels and all(isinstance(c, int) for c in channels)):
        raise CaseError(path, "[test] channels must be a non-empty list of curve numbers")
    cfc = test.get("cfc", 60)
    if cfc == "none":
        cfc = None
    elif cfc not in (60, 180, 600, 1000):
        raise CaseError(path, f"[test] cfc must be 60, 180, 600, 1000 or \"none\", got {cfc!r}")
    fit = document.get("fit", {})
    models = fit.get("models", fittable_models())
    if models == "all":
        models = fittable_models()
    unknown = [m for m in models if m not in fittable_models()]
    if unknown or not models:
        raise CaseError(path, f"[fit] models: unknown or not fittable {unknown}; choose from {fittable_models()}")
    window = fit.get("window_s")
    if window is not None:
        if not (isinstance(window, list) and len(window) == 2 and all(isinstance(w, (int, float)) for w in window)):
            raise CaseError(path, "[fit] window_s must be [t0, t1] in seconds")
        window = (float(window[0]), float(window[1]))
    output = document.get("output", {})
    return FitCase(
        path=path, title=str(document.get("title", path.stem)),
        data=resolve_data_path(str(test["path"]), path.parent), channels=tuple(channels), cfc=cfc,
        models=tuple(models), window_s=window, loss=str(fit.get("loss", "linear")),
        json_path=path.parent / output["json"] if "json" in output else None,
        plot_path=path.parent / output["plot"] if "plot" in output else None)


# --- the demo's stand-in for a measured pulse -------------------------------------------

#: The synthetic test: the McHenry bilinear front of the model-comparison case (``DemoCase``:
#: 1500 kg at 56 km/h, restitution 0.15) — a model jaxcrash does not fit, so every fitted model
#: is judged against a shape that is not its own — plus 1 g of white noise, sampled at 10 kHz
#: from −20 ms, CFC 60 filtered like a real channel.
SYNTHETIC_CASE = DemoCase()
SYNTHETIC_NOISE_G = 1.0


def synthetic_pulse(seed: int = 2026) -> Pulse:
    """A clearly labelled synthetic crash pulse (see ``SYNTHETIC_CASE``)."""
    case = SYNTHETIC_CASE
    t = np.arange(-0.020, 0.200, 1e-4)
    _, _, a = mchenry.response(case.model_params()["mchenry"], t, v0=case.speed_mps, mass=case.mass_kg)
    noise = np.random.default_rng(seed).normal(scale=SYNTHETIC_NOISE_G * STANDARD_GRAVITY, size=t.size)
    raw = np.asarray(a) + noise
    filtered = np.asarray(cfc_filter(raw, 1e4, 60))
    velocity, crush = (np.asarray(q) for q in kinematics(t, filtered, v0=case.speed_mps))
    metrics = {k: (bool(v) if k == "pulse_complete" else float(v))
               for k, v in pulse_metrics(t, filtered, v0=case.speed_mps).items()}
    return Pulse(test_id="SYNTHETIC (McHenry bilinear front + 1 g noise, not a real test)", channels=(1,),
                 names=("synthetic McHenry pulse",), sources=("jaxcrash.cases.synthetic_pulse",),
                 vehicle_number=1, mass_kg=case.mass_kg, impact_speed_mps=case.speed_mps,
                 sample_rate_hz=1e4, cfc=60, standard="j211", time_zero_s=0.0, bias_mps2=0.0,
                 time_s=t, raw_accel_mps2=raw, accel_mps2=filtered, velocity_mps=velocity,
                 displacement_m=crush, metrics=metrics)


#: The demo's real test, as in ``fits/v10146-crossmembers.toml``: NHTSA 10146 under the data
#: root, the mean of the rear-seat crossmembers (curves 93, 94), CFC 60.
DEMO_TEST = ("nhtsa/v10146", (93, 94), 60)


__all__ = ["CaseError", "DEMO_TEST", "FitCase", "load_case", "synthetic_pulse",
           "SYNTHETIC_CASE", "SYNTHETIC_NOISE_G"]
