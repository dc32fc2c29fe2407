"""Report layer, two-vehicle contour runs: the JSON and text of ``jaxcrash simulate`` (one run, or
one row per value of a ``[sweep]``), the run plot (top view, pulses, contact force and PDOF) and
the sweep plot (ΔV against the swept value).

JSON keys carry their unit (``_s``, ``_m``, ``_mps``, ``_kmh``, ``_g``, ``_kg``, ``_radps``,
``_deg``, ``_N``, ``_J``); vectors are in the global frame (x, y; angles anticlockwise from x)
unless the key says otherwise. NaN (a quantity the run does not reach) is written as ``null``.

Per vehicle: ΔV (the CG velocity change from t = 0 to the end of the impact — the sample after
the last contact — or to the end of the run while still in contact: ``separated`` is then false), Δω, the peak
of the CG acceleration's magnitude (unfiltered, as computed — the contact of discrete nodes makes
it spiky — and after the CFC 60 filter of a measured vehicle pulse), the largest dynamic crush
(max over nodes of the largest spring deflection) and residual crush (its permanent part). The
PDOF (``pdof_deg``) is the direction of the force of A on B at the peak contact force, global
frame; per vehicle ``force_direction_deg`` is the direction of the force on that vehicle at
the same instant in its own frame (anticlockwise from its forward axis: 180 pushes it straight
back, as in a frontal impact; 90 pushes it to its left).

Energy (``energy``, J at the end of the run): ``absorbed_J`` the work done on the structures in
compression (``CollisionRun.absorbed_energy``), ``recovered_J`` the work they gave back,
``stored_J`` what the springs still hold; absorbed − recovered − stored is what the crush
dissipated.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..contour import CollisionRun, Scenario, deformed_contour, point_acceleration
from ..contour.collision import energy_error
from ..signal import cfc_filter
from ..units import STANDARD_GRAVITY, to_kmh
from .outputs import (
    Input,
    check_outputs,
    given,
    json_number,
    json_text,
    optional,
    png,
    protected,
    show,
    test_inputs,
    write_all,
)
from .scenarios import ScenarioFile, sweep_row

if TYPE_CHECKING:  # matplotlib loads only when a plot is drawn: the commands start faster
    from matplotlib.figure import Figure


def _angle_deg(vector) -> float:
    return math.degrees(math.atan2(float(vector[1]), float(vector[0])))


def _wrap_deg(angle: float) -> float:
    """Angle in (−180, 180]."""
    wrapped = (angle + 180.0) % 360.0 - 180.0
    return 180.0 if wrapped == -180.0 else wrapped


def _cfc60_peak(acceleration, time) -> float:
    """Peak magnitude (g) of the CG acceleration (T, 2) after the SAE J211 CFC 60 filter of each
    component (as a measured vehicle pulse is reported); NaN if the run is too short to filter."""
    if len(time) < 16:
        return math.nan
    rate = 1.0 / float(time[1] - time[0])
    filtered = np.asarray(cfc_filter(np.asarray(acceleration).T, rate, 60))
    return float(np.max(np.linalg.norm(filtered, axis=0)) / STANDARD_GRAVITY)


def run_summary(
    scenario_file: ScenarioFile, run: CollisionRun, scenario: Scenario | None = None
) -> dict[str, Any]:
    """The per-run part of the document.

    Args:
        scenario_file: the parsed file.
        run: one run (no leading batch axis).
        scenario: the run's Scenario (default: the file's).

    Returns:
        The JSON-ready summary.
    """
    sc = scenario if scenario is not None else scenario_file.scenario
    arrays = {name: np.asarray(value) for name, value in run._asdict().items() if value is not None}
    force = arrays["contact_force"]
    magnitude = np.linalg.norm(force, axis=-1)
    peak = int(np.argmax(magnitude))
    touched = bool(magnitude[peak] > 0.0)
    separated = bool(np.isfinite(arrays["end_time"]))
    vehicles = []
    for index, (name, vehicle, initial) in enumerate(
        zip(scenario_file.names, (sc.vehicle_a, sc.vehicle_b), (sc.initial_a, sc.initial_b))
    ):
        delta_v = arrays["delta_v"][index]
        accel = np.linalg.norm(arrays["acceleration"][:, index], axis=-1)  # |a_CG| in any frame
        filtered = _cfc60_peak(arrays["acceleration"][:, index], arrays["time"])
        on_this = (-1.0 if index == 0 else 1.0) * force[peak]
        heading = arrays["heading"][peak, index]
        vehicles.append(
            {
                "name": name,
                "mass_kg": float(vehicle.mass),
                "yaw_inertia_kgm2": float(vehicle.yaw_inertia),
                "initial_speed_kmh": float(to_kmh(np.linalg.norm(np.asarray(initial.velocity)))),
                "delta_v_mps": [float(delta_v[0]), float(delta_v[1])],
                "delta_v_kmh": float(to_kmh(np.linalg.norm(delta_v))),
                "delta_omega_radps": float(arrays["delta_omega"][index]),
                "peak_acceleration_g": float(np.max(accel) / STANDARD_GRAVITY),
                "time_of_peak_acceleration_s": float(arrays["time"][int(np.argmax(accel))]),
                "peak_acceleration_cfc60_g": json_number(filtered),
                "max_crush_m": float(np.max(arrays["max_deflection"][index])),
                "residual_crush_m": float(np.max(arrays["residual_crush"][index])),
                "force_direction_deg": json_number(
                    _wrap_deg(_angle_deg(on_this) - math.degrees(heading)) if touched else None
                ),
            }
        )
    kinetic = arrays["kinetic_energy"]
    energy = {
        "initial_kinetic_J": float(np.sum(kinetic[0])),
        "final_kinetic_J": float(np.sum(kinetic[-1])),
        "absorbed_J": float(arrays["absorbed_energy"][-1]),
        "recovered_J": float(arrays["recovered_energy"][-1]),
        "contact_friction_J": float(arrays["friction_energy"][-1]),
        "tyres_J": float(np.sum(arrays["tyre_energy"][-1])),
        "stored_J": float(arrays["stored_energy"][-1]),
        "balance_error_J": float(np.asarray(energy_error(run))[-1]),
    }
    return {
        "end_time_s": json_number(arrays["end_time"]),
        "separated": separated,
        "vehicles": vehicles,
        "pdof_deg": json_number(math.degrees(arrays["pdof"][peak]) if touched else None),
        "peak_contact_force_N": float(magnitude[peak]),
        "time_of_peak_contact_force_s": json_number(arrays["time"][peak] if touched else None),
        "energy": energy,
    }


def _header(scenario_file: ScenarioFile) -> dict[str, Any]:
    return {
        "jaxcrash_version": __version__,
        "scenario": str(scenario_file.path),
        "title": scenario_file.title,
        "dt_s": scenario_file.dt_s,
        "steps": scenario_file.steps,
        "duration_s": scenario_file.duration_s,
        "contact_friction": None,  # filled below
    }


def simulate_document(scenario_file: ScenarioFile, run: CollisionRun) -> dict[str, Any]:
    """The JSON document of one run.

    Args:
        scenario_file: the parsed file.
        run: its run.

    Returns:
        The document.
    """
    document = _header(scenario_file)
    document["contact_friction"] = float(scenario_file.scenario.contact_friction)
    document.update(run_summary(scenario_file, run))
    return document


def sweep_document(scenario_file: ScenarioFile, batch: CollisionRun) -> dict[str, Any]:
    """The JSON document of a sweep: ``sweep`` (vehicle, parameter, values) and ``rows``, one per
    value, each keyed by the parameter's own name and holding :func:`run_summary`.

    Args:
        scenario_file: the parsed file (with a [sweep]).
        batch: :func:`~jaxcrash.app.scenarios.run_sweep`'s batch.

    Returns:
        The document.
    """
    sweep = scenario_file.sweep
    if sweep is None:
        raise ValueError(f"{scenario_file.path} has no [sweep] table")
    document = _header(scenario_file)
    document.pop("contact_friction")
    if sweep.parameter != "contact_friction":
        document["contact_friction"] = float(scenario_file.scenario.contact_friction)
    document["sweep"] = {
        "vehicle": sweep.vehicle,
        "parameter": sweep.parameter,
        "values": [float(v) for v in sweep.values],
    }
    rows = []
    for index, value in enumerate(sweep.values):
        sc = sweep_row(sweep.scenarios, index)
        rows.append(
            {sweep.parameter: float(value), **run_summary(scenario_file, sweep_row(batch, index), sc)}
        )
    document["rows"] = rows
    return document


# --------------------------------------------------------------------------------- text


def _fmt(value, fmt: str) -> str:
    return "—" if value is None else fmt.format(value)


def simulate_text(document: dict[str, Any]) -> str:
    """A short table of one run.

    Args:
        document: :func:`simulate_document`'s.

    Returns:
        The text.
    """
    lines = [
        document["title"],
        f"dt {document['dt_s'] * 1e6:.0f} µs × {document['steps']} steps "
        f"({document['duration_s'] * 1e3:.1f} ms), "
        f"contact friction {document['contact_friction']:g}: " + _ending(document),
    ]
    lines.append(
        f"{'vehicle':<10}{'mass':>8}{'v0':>8}{'ΔV':>8}{'ΔVx':>8}{'ΔVy':>8}{'Δω':>9}{'peak':>7}"
        f"{'CFC60':>7}{'crush':>8}{'resid.':>8}"
    )
    lines.append(
        f"{'':<10}{'[kg]':>8}{'[km/h]':>8}{'[km/h]':>8}{'[km/h]':>8}{'[km/h]':>8}{'[deg/s]':>9}{'[g]':>7}"
        f"{'[g]':>7}{'[mm]':>8}{'[mm]':>8}"
    )
    for v in document["vehicles"]:
        lines.append(
            f"{v['name']:<10}{v['mass_kg']:>8.0f}{v['initial_speed_kmh']:>8.1f}{v['delta_v_kmh']:>8.1f}"
            f"{to_kmh(v['delta_v_mps'][0]):>8.1f}{to_kmh(v['delta_v_mps'][1]):>8.1f}"
            f"{math.degrees(v['delta_omega_radps']):>9.1f}{v['peak_acceleration_g']:>7.1f}"
            f"{_fmt(v['peak_acceleration_cfc60_g'], '{:.1f}'):>7}{v['max_crush_m'] * 1e3:>8.0f}"
            f"{v['residual_crush_m'] * 1e3:>8.0f}"
        )
    if document["time_of_peak_contact_force_s"] is None:
        lines.append("no contact")
    else:
        lines.append(
            f"peak contact force {document['peak_contact_force_N'] / 1e3:.1f} kN at "
            f"{document['time_of_peak_contact_force_s'] * 1e3:.1f} ms, PDOF {document['pdof_deg']:.1f}° "
            "(force on B, global frame)"
        )
    e = document["energy"]
    lines.append(
        f"energy [kJ]: initial {e['initial_kinetic_J'] / 1e3:.1f}, final {e['final_kinetic_J'] / 1e3:.1f}, "
        f"absorbed {e['absorbed_J'] / 1e3:.1f}, recovered {e['recovered_J'] / 1e3:.1f}, "
        f"contact friction {e['contact_friction_J'] / 1e3:.1f}, tyres {e['tyres_J'] / 1e3:.1f}, "
        f"stored {e['stored_J'] / 1e3:.1f}; balance error {e['balance_error_J']:.3g} J"
    )
    return "\n".join(lines)


def _ending(document) -> str:
    if document["separated"]:
        return f"impact over at {document['end_time_s'] * 1e3:.1f} ms"
    return "NOT separated at the end of the run (ΔV not final: lengthen duration_s)"


def sweep_text(document: dict[str, Any]) -> str:
    """One line per swept value.

    Args:
        document: :func:`sweep_document`'s.

    Returns:
        The text.
    """
    sweep = document["sweep"]
    parameter = sweep["parameter"] + (f" ({sweep['vehicle']})" if sweep["vehicle"] else "")
    names = [v["name"] for v in document["rows"][0]["vehicles"]]
    lines = [
        document["title"],
        f"dt {document['dt_s'] * 1e6:.0f} µs × {document['steps']} steps "
        f"({document['duration_s'] * 1e3:.1f} ms); "
        f"sweep of {parameter}, {len(document['rows'])} runs",
    ]
    head = f"{sweep['parameter']:>16}"
    units = f"{'':>16}"
    for name in names:
        head += f"{'ΔV ' + name:>10}{'Δω ' + name:>10}{'peak ' + name:>9}{'crush ' + name:>10}"
        units += f"{'[km/h]':>10}{'[deg/s]':>10}{'[g]':>9}{'[mm]':>10}"
    head += f"{'PDOF':>8}{'F max':>9}{'end':>8}"
    units += f"{'[deg]':>8}{'[kN]':>9}{'[ms]':>8}"
    lines += [head, units]
    for row in document["rows"]:
        line = f"{row[sweep['parameter']]:>16.4g}"
        for v in row["vehicles"]:
            line += (
                f"{v['delta_v_kmh']:>10.1f}{math.degrees(v['delta_omega_radps']):>10.1f}"
                f"{v['peak_acceleration_g']:>9.1f}{v['max_crush_m'] * 1e3:>10.0f}"
            )
        end = _fmt(row["end_time_s"] * 1e3 if row["separated"] else None, "{:.1f}")
        line += f"{_fmt(row['pdof_deg'], '{:.1f}'):>8}{row['peak_contact_force_N'] / 1e3:>9.1f}{end:>8}"
        lines.append(line)
    if not all(row["separated"] for row in document["rows"]):
        lines.append(
            "— in the end column: not separated at the end of the run (ΔV not final: lengthen duration_s)"
        )
    return "\n".join(lines)


# -------------------------------------------------------------------------------- plots


COLOURS = ("C0", "C3")


def _instants(run_arrays, count: int = 5) -> list[int]:
    """Sample indices for the top view: t = 0 and evenly spaced to the end of the impact (or of
    the run)."""
    time, end = run_arrays["time"], run_arrays["end_time"]
    last = int(np.argmin(np.abs(time - end))) if np.isfinite(end) else len(time) - 1
    return sorted(set(np.linspace(0, last, count).round().astype(int).tolist()))


def plot_simulation(scenario_file: ScenarioFile, run: CollisionRun, document: dict | None = None) -> Figure:
    """PNG of one run (needs ``record_nodes=True``): top view with the CG trajectories and the
    deformed contours at several instants; the CG pulses in each vehicle's frame (g); the contact
    force (kN) and the PDOF (deg).

    Args:
        scenario_file: the parsed file.
        run: its run, with node histories.
        document: its :func:`simulate_document` (computed when None).

    Returns:
        The figure.
    """
    from matplotlib.figure import Figure

    sc = scenario_file.scenario
    document = document or simulate_document(scenario_file, run)
    arrays = {name: np.asarray(value) for name, value in run._asdict().items() if value is not None}
    time_ms = arrays["time"] * 1e3
    figure = Figure(figsize=(13.0, 9.0), dpi=110, layout="constrained")
    grid = figure.add_gridspec(2, 3, height_ratios=(1.5, 1.0))
    top = figure.add_subplot(grid[0, :])
    pulses = figure.add_subplot(grid[1, 0])
    force_axes = figure.add_subplot(grid[1, 1], sharex=pulses)
    pdof_axes = figure.add_subplot(grid[1, 2], sharex=pulses)

    instants = _instants(arrays)
    vehicles = (sc.vehicle_a, sc.vehicle_b)
    for index, (name, vehicle, colour) in enumerate(zip(scenario_file.names, vehicles, COLOURS)):
        for rank, step in enumerate(instants):
            contour = np.asarray(deformed_contour(vehicle, run, index, step))
            closed = np.vstack([contour, contour[:1]])
            fade = 0.25 + 0.75 * rank / max(len(instants) - 1, 1)
            top.plot(
                closed[:, 0],
                closed[:, 1],
                color=colour,
                alpha=fade,
                linewidth=0.9 if rank else 0.7,
                linestyle="--" if rank == 0 else "-",
            )
        residual = np.asarray(deformed_contour(vehicle, run, index, None))
        closed = np.vstack([residual, residual[:1]])
        top.fill(closed[:, 0], closed[:, 1], color=colour, alpha=0.12)
        track = arrays["position"][:, index]
        top.plot(track[:, 0], track[:, 1], color=colour, linewidth=1.6, label=f"{name}: CG path")
        top.plot(track[instants, 0], track[instants, 1], "o", color=colour, markersize=3)
        heading = arrays["heading"][-1, index]
        top.annotate(
            "",
            xy=track[-1] + 0.6 * np.array([math.cos(heading), math.sin(heading)]),
            xytext=track[-1],
            arrowprops={"arrowstyle": "->", "color": colour},
        )
    centre = arrays["impact_centre"][arrays["in_contact"]]
    if len(centre):
        top.plot(centre[:, 0], centre[:, 1], ".", color="0.3", markersize=2, label="impact centre")
    top.set_aspect("equal", adjustable="datalim")
    top.margins(0.04)
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    labels = ", ".join(f"{time_ms[i]:.0f}" for i in instants)
    top.set_title(f"Top view: contours at t = {labels} ms (dashed: t = 0; shaded: residual)", fontsize=10)
    top.grid(True, color="0.9")
    top.legend(fontsize=8, loc="best")

    for index, (name, colour) in enumerate(zip(scenario_file.names, COLOURS)):
        local = np.asarray(point_acceleration(run, index, np.zeros(2))) / STANDARD_GRAVITY
        pulses.plot(time_ms, local[:, 0], color=colour, linewidth=1.3, label=f"{name} longitudinal (x)")
        pulses.plot(
            time_ms, local[:, 1], color=colour, linewidth=1.0, linestyle=":", label=f"{name} lateral (y)"
        )
    pulses.set_ylabel("CG acceleration [g] (vehicle frame)")
    pulses.legend(fontsize=7, loc="best", ncol=2)

    magnitude = np.linalg.norm(arrays["contact_force"], axis=-1)
    force_axes.plot(time_ms, magnitude / 1e3, color="0.2", linewidth=1.3)
    if document["time_of_peak_contact_force_s"] is not None:
        t_peak = document["time_of_peak_contact_force_s"] * 1e3
        force_axes.plot(
            t_peak,
            document["peak_contact_force_N"] / 1e3,
            "v",
            color="C1",
            label=f"peak {document['peak_contact_force_N'] / 1e3:.0f} kN at {t_peak:.1f} ms",
        )
        force_axes.legend(fontsize=8, loc="best")
    force_axes.set_ylabel("Contact force [kN]")
    force_axes.set_xlabel("Time [ms]")
    pulses.set_xlabel("Time [ms]")

    pdof = np.degrees(arrays["pdof"])
    pdof_axes.plot(time_ms, pdof, color="C2", linewidth=1.3)
    if np.any(np.isfinite(pdof)):  # at least ±5° shown, so rounding noise does not fill the axes
        low, high = float(np.nanmin(pdof)), float(np.nanmax(pdof))
        middle, half = 0.5 * (low + high), max(0.5 * (high - low) * 1.1, 5.0)
        pdof_axes.set_ylim(middle - half, middle + half)
    if document["pdof_deg"] is not None:
        pdof_axes.axhline(
            document["pdof_deg"],
            color="C1",
            linestyle=":",
            linewidth=1.0,
            label=f"at peak force {document['pdof_deg']:.1f}°",
        )
        pdof_axes.legend(fontsize=8, loc="best")
    pdof_axes.set_ylabel("PDOF [deg] (force on B, global)")
    pdof_axes.set_xlabel("Time [ms]")

    end = document["end_time_s"] if document["separated"] else arrays["time"][-1]
    for ax in (pulses, force_axes, pdof_axes):
        ax.set_xlim(0.0, min(time_ms[-1], 1.25 * end * 1e3) or time_ms[-1])
        ax.axhline(0.0, color="0.4", linewidth=0.6)
        ax.grid(True, color="0.9")
    summary = "; ".join(f"{v['name']} ΔV {v['delta_v_kmh']:.1f} km/h" for v in document["vehicles"])
    figure.suptitle(f"{scenario_file.title}\n{summary}; {_ending(document)}", fontsize=11)
    return figure


def plot_sweep(scenario_file: ScenarioFile, document: dict[str, Any]) -> Figure:
    """PNG of a sweep: each vehicle's ΔV (km/h) and peak CG acceleration (g) against the swept
    value; runs that had not separated by the end are hollow.

    Args:
        scenario_file: the parsed file.
        document: its :func:`sweep_document`.

    Returns:
        The figure.
    """
    from matplotlib.figure import Figure

    sweep = document["sweep"]
    values = np.array(sweep["values"])
    figure = Figure(figsize=(8.5, 7.0), dpi=110, layout="constrained")
    dv_axes, peak_axes = figure.subplots(2, 1, sharex=True)
    separated = np.array([row["separated"] for row in document["rows"]])
    for index, colour in enumerate(COLOURS):
        name = document["rows"][0]["vehicles"][index]["name"]
        dv = np.array([row["vehicles"][index]["delta_v_kmh"] for row in document["rows"]])
        peak = np.array([row["vehicles"][index]["peak_acceleration_g"] for row in document["rows"]])
        for ax, series in ((dv_axes, dv), (peak_axes, peak)):
            ax.plot(values, series, color=colour, linewidth=1.3, label=name)
            ax.plot(values[separated], series[separated], "o", color=colour, markersize=3)
            if not separated.all():
                ax.plot(
                    values[~separated],
                    series[~separated],
                    "o",
                    markerfacecolor="none",
                    color=colour,
                    markersize=4,
                )
    dv_axes.set_ylabel("ΔV [km/h]")
    peak_axes.set_ylabel("Peak CG acceleration [g]")
    target = f" of {sweep['vehicle']}" if sweep["vehicle"] else ""
    peak_axes.set_xlabel(f"{sweep['parameter']}{target}")
    for ax in (dv_axes, peak_axes):
        ax.grid(True, color="0.9")
        ax.legend(fontsize=8, loc="best")
    note = "" if separated.all() else " (hollow: not separated by the end)"
    figure.suptitle(f"{scenario_file.title}\n{len(values)} runs{note}", fontsize=11)
    return figure


# --------------------------------------------------------------------------- the command


def run_simulate(args: argparse.Namespace) -> int:
    """The ``jaxcrash simulate`` command.

    Args:
        args: the parsed command line (``scenario``, ``plot``, ``json``).

    Returns:
        The exit status (0).
    """
    from ..contour import ContourError
    from .scenarios import ScenarioError, load_scenario, run_scenario, run_sweep
    from .simulate import (
        plot_simulation,
        plot_sweep,
        simulate_document,
        simulate_text,
        sweep_document,
        sweep_text,
    )

    plot = optional(args.plot, "--plot", ".png")
    scenario_input = Input(Path(args.scenario), "the scenario file")
    check_outputs(given(plot), protected(scenario_input))
    scenario_file = load_scenario(args.scenario)
    tests = (source for path in scenario_file.tests for source in test_inputs(path))
    check_outputs(given(plot), protected(scenario_input, *tests))
    try:
        if scenario_file.sweep is not None:
            batch = run_sweep(scenario_file)
            document = sweep_document(scenario_file, batch)
            text = sweep_text(document)
            figure = lambda: plot_sweep(scenario_file, document)  # noqa: E731
        else:
            run = run_scenario(scenario_file, record_nodes=plot is not None)
            document = simulate_document(scenario_file, run)
            text = simulate_text(document)
            figure = lambda: plot_simulation(scenario_file, run, document)  # noqa: E731
    except ContourError as error:  # the loader checks first; kept as a backstop
        raise ScenarioError(args.scenario, str(error)) from None
    show(json_text(document) if args.json else text)
    if plot is not None:
        write_all([(plot, lambda: png(figure()))], sys.stderr if args.json else sys.stdout)
    return 0


# --------------------------------------------------------------------------- arguments


__all__ = [
    "plot_simulation",
    "plot_sweep",
    "run_summary",
    "simulate_document",
    "simulate_text",
    "sweep_document",
    "sweep_text",
]
