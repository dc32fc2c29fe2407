"""Report layer, fits: the comparison table and JSON of ``jaxcrash fit`` / ``jaxcrash demo``,
and the plot that overlays measured and fitted acceleration, velocity and crush with the
acceleration residuals. Units: the table's columns say them (ms, mm, g, km/h); the JSON keys
carry them (``_s``, ``_m``, ``_g``, ``_mps``); parameters are SI with ``param_units``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from . import __version__
from .fit import FitResult
from .signal import Pulse, violations
from .units import to_g, to_kmh

_COLUMNS = (
    ("model", 11), ("conv", 5), ("iter", 5), ("RMSE [g]", 9), ("R2 [-]", 7), ("ISO18571", 9),
    ("t_X [ms]", 9), ("X [mm]", 7), ("C [mm]", 7), ("eps [-]", 8), ("peak [g]", 9), ("dV [km/h]", 10),
)


def _cell(value: float, fmt: str) -> str:
    return "—" if not math.isfinite(value) else fmt.format(value)


#: The table cells a broken plausibility rule (``signal.violations``) leaves without meaning.
_UNDEFINED_BY_RULE = {
    "no_deceleration": ("t_dynamic_crush", "dynamic_crush", "residual_crush", "restitution", "delta_v"),
    "restitution": ("restitution", "residual_crush"),
    "residual_crush": ("residual_crush",),
    "delta_v": ("restitution", "delta_v"),
}


def _plausible(derived: dict[str, float], v0: float) -> dict[str, float]:
    """A fit's characteristics with those a broken rule makes meaningless set to NaN ("—"); the
    fit's reason says which rule and why."""
    broken = violations({key: np.float64(value) for key, value in derived.items()}, np.float64(v0))
    undefined = {key for rule, flag in broken.items() if flag for key in _UNDEFINED_BY_RULE[rule]}
    return {key: (math.nan if key in undefined else value) for key, value in derived.items()}


def fit_table(results: dict[str, FitResult], pulse: Pulse | None = None) -> str:
    """One row per model (and a ``measured`` row from the pulse's own metrics), "—" where a
    plausibility rule leaves a quantity undefined (a fitted ε outside [0, 1] is not a result)."""
    header = "  ".join(name.rjust(width) if i else name.ljust(width) for i, (name, width) in enumerate(_COLUMNS))
    lines = [header, "-" * len(header)]

    def row(name, conv, iterations, rmse, r2, iso, d):
        cells = [name, conv, iterations, _cell(rmse, "{:.3f}"), _cell(r2, "{:.4f}"), _cell(iso, "{:.3f}"),
                 _cell(d["t_dynamic_crush"] * 1e3, "{:.1f}"), _cell(d["dynamic_crush"] * 1e3, "{:.0f}"),
                 _cell(d["residual_crush"] * 1e3, "{:.0f}"), _cell(d["restitution"], "{:.3f}"),
                 _cell(to_g(d["peak_accel"]), "{:.1f}"), _cell(to_kmh(d["delta_v"]), "{:.1f}")]
        lines.append("  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, (_, w)) in enumerate(zip(cells, _COLUMNS))))

    if pulse is not None:
        row("measured", "", "", math.nan, math.nan, math.nan, pulse.check.shown(pulse.metrics))
    for name, result in results.items():
        derived = _plausible({key: value for key, (value, _) in result.derived.items()}, result.v0_mps)
        row(name, "yes" if result.converged else "NO", str(result.iterations), result.rmse_g, result.r_squared,
            result.iso18571.overall if result.iso18571 is not None else math.nan, derived)
    return "\n".join(lines)


def fits_document(results: dict[str, FitResult], pulse: Pulse, *, title: str = "") -> dict[str, Any]:
    """JSON of one or more fits to one pulse: the test, the measured metrics (NaN where the
    pulse's plausibility check leaves them undefined, its findings under ``warnings``) and each
    fit's :meth:`FitResult.as_dict`."""
    check = pulse.check
    measured = check.shown(pulse.metrics)
    return {
        "jaxcrash_version": __version__,
        "title": title,
        "test": pulse.test_id,
        "channels": list(pulse.channels),
        "cfc": pulse.cfc,
        "impact_speed_mps": pulse.impact_speed_mps,
        "mass_kg": pulse.mass_kg,
        "measured": {"peak_accel_g": to_g(measured["peak_accel"]), "delta_v_mps": measured["delta_v"],
                     "t_dynamic_crush_s": measured["t_dynamic_crush"],
                     "dynamic_crush_m": measured["dynamic_crush"],
                     "t_end_s": measured["t_end"],
                     "residual_crush_m": measured["residual_crush"],
                     "restitution": measured["restitution"],
                     "centroid_time_s": measured["centroid_time"],
                     "warnings": list(check.findings)},
        "fits": {name: result.as_dict() for name, result in results.items()},
    }


def plot_fits(results: dict[str, FitResult], pulse: Pulse, *, title: str = "") -> Figure:
    """A figure: measured (black) and fitted (colours) acceleration (g) with the residuals below it,
    velocity (km/h) and crush (mm) against time (ms); the fit window shaded."""
    figure = Figure(figsize=(9.0, 12.0), dpi=120, layout="constrained")
    accel, residual, velocity, crush = figure.subplots(4, 1, sharex=True,
                                                       gridspec_kw={"height_ratios": [3, 1.4, 2, 2]})
    t_ms = pulse.time_s * 1e3
    accel.plot(t_ms, to_g(pulse.raw_accel_mps2), color="0.8", linewidth=0.5, label="measured, raw")
    accel.plot(t_ms, to_g(pulse.accel_mps2), color="black", linewidth=1.6,
               label="measured" + ("" if pulse.cfc is None else f", CFC {pulse.cfc}"))
    velocity.plot(t_ms, to_kmh(pulse.velocity_mps), color="black", linewidth=1.6)
    crush.plot(t_ms, pulse.displacement_m * 1e3, color="black", linewidth=1.6)
    window = None
    for index, (name, result) in enumerate(results.items()):
        color = f"C{index}"
        x, v, a = result.fitted
        label = f"{name}: RMSE {result.rmse_g:.2f} g" + (
            f", ISO {result.iso18571.overall:.2f}" if result.iso18571 is not None else "") + (
            "" if result.converged else " (NOT converged)")
        accel.plot(t_ms, to_g(a), color=color, linewidth=1.3, label=label)
        inside = (result.time_s >= result.window_s[0]) & (result.time_s <= result.window_s[1])
        residual.plot(t_ms[inside], to_g(a - pulse.accel_mps2)[inside], color=color, linewidth=0.9)
        velocity.plot(t_ms, to_kmh(v), color=color, linewidth=1.2)
        crush.plot(t_ms, x * 1e3, color=color, linewidth=1.2)
        window = result.window_s
    span_end = (window[1] if window else pulse.time_s[-1]) * 1e3
    for axes in (accel, residual, velocity, crush):
        if window:
            axes.axvspan(window[0] * 1e3, window[1] * 1e3, color="0.95", zorder=0)
        axes.axhline(0.0, color="0.4", linewidth=0.6)
        axes.grid(True, color="0.88")
        axes.set_xlim(max(t_ms[0], -10.0), min(t_ms[-1], span_end * 1.15))
    shown = (t_ms >= -10.0) & (t_ms <= span_end * 1.15)
    low, high = float(np.min(to_g(pulse.accel_mps2)[shown])), float(np.max(to_g(pulse.accel_mps2)[shown]))
    accel.set_ylim(low - 0.25 * (high - low), high + 0.25 * (high - low))
    crush_shown = pulse.displacement_m[shown] * 1e3
    crush.set_ylim(min(-20.0, float(crush_shown.min())), 1.15 * float(crush_shown.max()))
    accel.set_ylabel("Acceleration [g]")
    residual.set_ylabel("Fit − measured [g]")
    velocity.set_ylabel("Velocity [km/h]")
    crush.set_ylabel("Crush [mm]")
    crush.set_xlabel("Time after first contact [ms] (shaded: fit window)")
    accel.legend(fontsize=8, loc="lower right")
    heading = title or f"Test {pulse.test_id}, curves {', '.join(map(str, pulse.channels))}"
    mass = "" if pulse.mass_kg is None else f", {pulse.mass_kg:.0f} kg"
    figure.suptitle(f"{heading}\n{to_kmh(pulse.impact_speed_mps):.1f} km/h{mass}", fontsize=11)
    return figure
