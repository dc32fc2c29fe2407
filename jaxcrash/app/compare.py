"""Report layer: tables, JSON documents and comparison plots of model results.

Results arrive in SI (``jaxcrash.models`` characteristics, :class:`jaxcrash.app.barrier_case.DemoResult`);
this layer is where times become ms, crush mm, accelerations g and speeds km/h, and it labels
every number with its unit. Figures are returned, not written:
the command line writes every output of a command at once (:mod:`jaxcrash.app.outputs`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from .. import __version__
from ..models import CHARACTERISTIC_UNITS, MODELS
from ..units import to_g, to_kmh
from .barrier_case import DemoCase, DemoResult, run_demo
from .outputs import (
    Output,
    check_outputs,
    given,
    json_content,
    optional,
    png,
    protected,
    write_all,
)

if TYPE_CHECKING:  # matplotlib loads only when a plot is drawn: the commands start faster
    from matplotlib.figure import Figure


def _to_ms(seconds: Any) -> Any:
    """Seconds (a number or an array) in ms."""
    return 1e3 * seconds


def _to_mm(metres: Any) -> Any:
    """Metres (a number or an array) in mm."""
    return 1e3 * metres


def _unchanged(value: float) -> float:
    return value


#: Table columns: header with unit, characteristic key, conversion from SI, number format.
_TABLE_COLUMNS: tuple[tuple[str, str, Callable[[float], float], str], ...] = (
    ("t_X [ms]", "t_dynamic_crush", _to_ms, "{:.1f}"),
    ("X [mm]", "dynamic_crush", _to_mm, "{:.0f}"),
    ("t_end [ms]", "t_end", _to_ms, "{:.1f}"),
    ("C [mm]", "residual_crush", _to_mm, "{:.0f}"),
    ("eps [-]", "restitution", _unchanged, "{:.3f}"),
    ("t_C [ms]", "centroid_time", _to_ms, "{:.1f}"),
    ("t_C/t_X [-]", "centroid_ratio", _unchanged, "{:.3f}"),
    ("peak [g]", "peak_accel", to_g, "{:.1f}"),
    ("t_peak [ms]", "t_peak", _to_ms, "{:.1f}"),
    ("dV [km/h]", "delta_v", to_kmh, "{:.1f}"),
)


def characteristics_table(rows: Mapping[str, Mapping[str, Any]]) -> str:
    """A fixed-width table, one row per model name, of SI characteristics dicts.

    Columns: t_X, X (dynamic crush), t_end, C (residual crush), ε, t_C, t_C/t_X, peak
    acceleration and ΔV, in ms, mm, g and km/h as their headers say; signs follow the model
    layer's convention (peak and ΔV are negative).

    Args:
        rows: Each model's characteristics (SI), by model name.

    Returns:
        The table: a header line, a rule and one line per model.
    """
    name_header = "model"
    cells = [
        [fmt.format(convert(float(characteristics[key]))) for _, key, convert, fmt in _TABLE_COLUMNS]
        for characteristics in rows.values()
    ]
    name_width = max([len(name_header), *(len(name) for name in rows)])
    widths = [
        max([len(header), *(len(row[column]) for row in cells)])
        for column, (header, *_) in enumerate(_TABLE_COLUMNS)
    ]

    def line(name: str, values: list[str]) -> str:
        return "  ".join(
            [name.ljust(name_width), *(value.rjust(width) for value, width in zip(values, widths))]
        )

    header = line(name_header, [header for header, *_ in _TABLE_COLUMNS])
    body = [line(name, row) for name, row in zip(rows, cells)]
    return "\n".join([header, "-" * len(header), *body])


#: Key suffix and conversion from SI for each unit of CHARACTERISTIC_UNITS in the JSON document.
_JSON_UNITS: dict[str, tuple[str, Callable[[float], float]]] = {
    "s": ("_s", _unchanged),
    "m": ("_m", _unchanged),
    "1": ("", _unchanged),
    "m/s^2": ("_g", to_g),
    "m/s": ("_mps", _unchanged),
}


def json_document(result: DemoResult) -> dict[str, Any]:
    """The case, and each model's parameters and characteristics, with units in the keys.

    Characteristics are keyed like ``t_dynamic_crush_s``, ``dynamic_crush_m``, ``peak_accel_g``,
    ``delta_v_mps`` (unitless ones bare); parameters as ``{"value": ..., "unit": ...}`` in SI.

    Args:
        result: The models evaluated on the case.

    Returns:
        The JSON document: jaxcrash's version, the case and the models.
    """
    models = {}
    for name, run in result.runs.items():
        characteristics = {}
        for key, value in run.characteristics.items():
            suffix, convert = _JSON_UNITS[CHARACTERISTIC_UNITS[key]]
            characteristics[key + suffix] = convert(value)
        units = MODELS[name].PARAM_UNITS
        params = {
            field: {"value": value, "unit": units[field]} for field, value in run.params._asdict().items()
        }
        models[name] = {"params": params, "characteristics": characteristics}
    case = result.case
    return {
        "jaxcrash_version": __version__,
        "case": {"mass_kg": case.mass_kg, "speed_mps": case.speed_mps, "restitution": case.restitution},
        "models": models,
    }


def plot_comparison(result: DemoResult) -> Figure:
    """A figure of acceleration (g), velocity (km/h) and crush (mm) against time (ms).

    One line per model: solid for the lumped-mass models (the pulse follows from the structure,
    so they need the mass), dashed for the prescribed pulses; a dot marks each dynamic crush.

    Args:
        result: The models evaluated on the case.

    Returns:
        The figure, three panels sharing the time axis (not written).
    """
    from matplotlib.figure import Figure

    case = result.case
    time_ms = _to_ms(result.time_s)
    figure = Figure(figsize=(8.0, 10.0), dpi=150, layout="constrained")
    accel_axes, velocity_axes, crush_axes = figure.subplots(3, 1, sharex=True)
    for index, (name, run) in enumerate(result.runs.items()):
        color = f"C{index}"
        style = {"color": color, "linestyle": "-" if MODELS[name].NEEDS_MASS else "--", "linewidth": 1.6}
        accel_axes.plot(time_ms, to_g(run.accel_mps2), label=name, **style)
        velocity_axes.plot(time_ms, to_kmh(run.velocity_mps), **style)
        crush_axes.plot(time_ms, _to_mm(run.crush_m), **style)
        crush_axes.plot(
            _to_ms(run.characteristics["t_dynamic_crush"]),
            _to_mm(run.characteristics["dynamic_crush"]),
            marker="o",
            markersize=4,
            color=color,
        )

    accel_axes.set_ylabel("Acceleration [g]")
    velocity_axes.set_ylabel("Velocity [km/h]")
    crush_axes.set_ylabel("Crush (displacement) [mm]")
    crush_axes.set_xlabel("Time [ms]")
    crush_axes.set_xlim(time_ms[0], time_ms[-1])
    for axes in (accel_axes, velocity_axes, crush_axes):
        axes.axhline(0.0, color="0.3", linewidth=0.8)
        axes.grid(True, which="major", color="0.85")
        axes.tick_params(labelsize=10)
        axes.yaxis.label.set_size(11)
    crush_axes.xaxis.label.set_size(11)

    figure.suptitle(
        f"Rigid-barrier impact: {case.mass_kg:.0f} kg at {to_kmh(case.speed_mps):.0f} km/h, "
        f"target restitution {case.restitution:.2f}",
        fontsize=13,
    )
    accel_axes.legend(
        loc="lower right",
        ncols=2,
        fontsize=10,
        title="solid: lumped mass, dashed: prescribed pulse",
        title_fontsize=9,
    )
    crush_axes.text(
        0.99,
        0.06,
        "● dynamic crush X at t_X",
        transform=crush_axes.transAxes,
        ha="right",
        fontsize=9,
        bbox={"facecolor": "white", "edgecolor": "none"},
    )

    return figure


# --------------------------------------------------------------------------- the command


def run_compare(args: argparse.Namespace) -> int:
    """``jaxcrash compare``: every model on the default rigid-barrier case; prints the table and
    writes the plot (and, on request, the JSON document).

    Args:
        args: The parsed command line (``plot``, ``json``).

    Returns:
        The exit status, 0.

    Raises:
        OutputPathError: An output cannot or must not be written.
    """
    plot, json_output = Output(args.plot, "--plot", ".png"), optional(args.json, "--json", ".json")
    check_outputs(given(plot, json_output), protected())

    case = DemoCase()
    result = run_demo(case)
    print(
        f"Rigid barrier: {case.mass_kg:.0f} kg at {to_kmh(case.speed_mps):.1f} km/h, "
        f"target restitution {case.restitution:.2f} (dV = {to_kmh(case.delta_v_mps):.1f} km/h)"
    )
    print(characteristics_table({name: run.characteristics for name, run in result.runs.items()}))
    files = [(plot, lambda: png(plot_comparison(result)))]
    if json_output is not None:
        files.append((json_output, lambda: json_content(json_document(result))))
    write_all(files, sys.stdout)
    return 0
