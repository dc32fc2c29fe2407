"""Report layer, measured data: the text and JSON of ``jaxcrash info`` (a test's header and
channel table) and ``jaxcrash pulse`` (a conditioned pulse's metrics), and the pulse plot.

JSON keys carry their unit (``_s``, ``_m``, ``_mps``, ``_kmh``, ``_g``, ``_kg``, ``_n``,
``_ns``, ``_hz``); unitless keys (``restitution``, ``centroid_ratio``) are ratios. NaN (a
quantity the record does not reach) and a quantity the pulse's plausibility check
(:attr:`jaxcrash.signal.Pulse.check`) leaves undefined are written as ``null``; the text shows
them as "—" below a ``warning:`` line per finding.
"""

from __future__ import annotations

import argparse
import math
import sys
import textwrap
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..io import Channel, CrushProfile, Test, read_test
from ..units import STANDARD_GRAVITY, from_kmh, to_g, to_kmh

if TYPE_CHECKING:  # the signal layer (JAX) and matplotlib load only for `pulse`: `info` starts fast
    from matplotlib.figure import Figure

    from ..pair.measured import MeasuredPair
    from ..signal import BarrierForce, Pulse

from .inputs import UsageError
from .outputs import (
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


def _text(value: Any, fmt: str = "{:.1f}") -> str:
    return (
        "—" if value is None or (isinstance(value, float) and not math.isfinite(value)) else fmt.format(value)
    )


# ----------------------------------------------------------------------------------- info


def _barrier(test: Test) -> Any:
    """The test's barrier record (EV5 BARRIER, in its ``source``), ``None`` where it has none."""
    return test.source.get("barrier")


def _primary(channel: Channel) -> bool:
    """Whether a channel is its sensor's primary record (EV5 CHSTAT ``P``)."""
    return str(channel.source.get("chstat", "")).upper() == "P"


def info_document(test: Test) -> dict[str, Any]:
    """The header of ``test`` and its channel table, SI with units in the keys.

    What only some formats have (performer, test type, barrier, a vehicle's make and model
    codes, a channel's CHSTAT) comes from the records' ``source`` and is empty or ``None``
    where the format has none.

    Args:
        test: The test read.

    Returns:
        The JSON document of the test's header, vehicles and channels.
    """
    source, barrier = test.source, _barrier(test)
    return {
        "jaxcrash_version": __version__,
        "test": test.test_id,
        "title": test.title,
        "date": test.date.isoformat() if test.date else None,
        "performer": source.get("performer", ""),
        "test_type": source.get("test_type", ""),
        "configuration": source.get("configuration", ""),
        "closing_speed_mps": json_number(test.closing_speed_mps),
        "closing_speed_kmh": json_number(
            None if test.closing_speed_mps is None else to_kmh(test.closing_speed_mps)
        ),
        "impact_angle_deg": json_number(test.impact_angle_deg),
        "offset_m": json_number(source.get("offset_m")),
        "total_curves": source.get("total_curves", len(test.channels)),
        "barrier": None
        if barrier is None
        else {
            "rigidity": barrier.rigidity,
            "shape": barrier.shape,
            "angle_deg": json_number(barrier.angle_deg),
            "comment": barrier.comment,
        },
        "vehicles": [
            {
                "number": v.number,
                "year": v.source.get("year"),
                "make_code": v.source.get("make", ""),
                "model_code": v.source.get("model", ""),
                "body": v.source.get("body", ""),
                "vin": v.source.get("vin", ""),
                "test_mass_kg": json_number(v.test_mass_kg),
                "curb_mass_kg": json_number(v.source.get("curb_mass_kg")),
                "speed_mps": json_number(v.speed_mps),
                "speed_kmh": json_number(None if v.speed_mps is None else to_kmh(v.speed_mps)),
                "wheelbase_m": json_number(v.wheelbase_m),
                "length_m": json_number(v.length_m),
                "width_m": json_number(v.width_m),
                "crush_distance_m": json_number(v.source.get("crush_distance_m")),
                "crush_profile": _crush_profile(v.crush_profile),
            }
            for v in test.vehicles
        ],
        "channels": [
            {
                "curve": ch.curve,
                "vehicle": ch.vehicle_number,
                "sensor_type": ch.sensor_type,
                "location": ch.location,
                "attachment": ch.attachment,
                "axis": ch.axis,
                "unit": ch.original_unit,
                "sample_rate_hz": ch.sample_rate_hz,
                "samples": ch.n_samples,
                "t_start_s": ch.t_start_s,
                "status": ch.status,
                "primary": _primary(ch),
                "valid_until_s": json_number(ch.valid_until_s),
                "has_file": ch.file is not None,
                "name": ch.name,
            }
            for ch in test.channels
        ],
    }


def _crush_profile(profile: CrushProfile | None) -> dict[str, Any] | None:
    """The JSON of a measured crush profile (SI), or None."""
    if profile is None:
        return None
    return {
        "depths_m": [json_number(depth) for depth in profile.depths_m],
        "width_m": json_number(profile.width_m),
        "offset_m": json_number(profile.offset_m),
        "vdi": profile.vdi,
    }


def info_text(test: Test) -> str:
    """A readable summary of ``test``: test, vehicles (mass, speed), channel table.

    Args:
        test: The test read.

    Returns:
        The summary, several lines.
    """
    lines = [f"Test {test.test_id}: {test.title}"]
    source, barrier = test.source, _barrier(test)
    test_type, configuration = source.get("test_type", ""), source.get("configuration", "")
    details = [
        test.date.isoformat() if test.date else None,
        source.get("performer", ""),
        f"type {test_type}" if test_type else None,
        f"configuration {configuration}" if configuration else None,
    ]
    lines.append("  " + ", ".join(d for d in details if d))
    if test.closing_speed_mps is not None:
        lines.append(
            f"  closing speed {to_kmh(test.closing_speed_mps):.2f} km/h, "
            f"impact angle {_text(test.impact_angle_deg, '{:g}')} deg"
        )
    if barrier is not None:
        lines.append(f"  barrier: {barrier.rigidity} {barrier.shape} {barrier.comment}".rstrip())
    for v in test.vehicles:
        speed = "—" if v.speed_mps is None else f"{to_kmh(v.speed_mps):.2f} km/h"
        year, make, model, body = (v.source.get(k) for k in ("year", "make", "model", "body"))
        lines.append(
            f"Vehicle {v.number}: {year or ''} make {make or ''} model {model or ''} {body or ''}, "
            f"test mass {_text(v.test_mass_kg, '{:.0f}')} kg, speed {speed}"
        )
        profile = v.crush_profile
        if profile is not None:

            def mm(value: float | None) -> str:
                return "—" if value is None else f"{value * 1e3:.0f}"

            lines.append(
                f"  crush profile [mm]: {' '.join(mm(d) for d in profile.depths_m)} over "
                f"{mm(profile.width_m)} mm, offset {mm(profile.offset_m)} mm"
                + (f", VDI {profile.vdi}" if profile.vdi else "")
            )
    with_files = sum(ch.file is not None for ch in test.channels)
    lines.append(f"Channels: {len(test.channels)} listed, {with_files} with data files")
    header = (
        f"{'curve':>5}  {'veh':>3}  {'sensor':<6}  {'location':<8}  {'axis':<4}  "
        f"{'unit':<5}  {'rate_hz':>7}  {'samples':>7}  {'status':<6}  {'file':<4}  name"
    )
    lines += [header, "-" * len(header)]
    for ch in test.channels:
        status = ch.status + (
            f" <{ch.valid_until_s * 1e3:g}ms"
            if ch.valid_until_s is not None and math.isfinite(ch.valid_until_s)
            else ""
        )
        lines.append(
            f"{ch.curve:>5}  {ch.vehicle_number:>3}  {ch.sensor_type:<6}  {ch.location:<8}  "
            f"{ch.axis:<4}  {ch.original_unit:<5}  {ch.sample_rate_hz:>7.0f}  {ch.n_samples:>7}  "
            f"{status:<6}  {'yes' if ch.file else 'no':<4}  {ch.name}"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------- pulse

#: (JSON key, metric, conversion) of each metric in :func:`pulse_document`, in order.
_METRIC_FIELDS = (
    ("peak_accel_g", "peak_accel", to_g),
    ("time_of_peak_s", "t_peak", None),
    ("delta_v_mps", "delta_v", None),
    ("delta_v_kmh", "delta_v", to_kmh),
    ("delta_v_record_end_mps", "delta_v_record_end", None),
    ("t_dynamic_crush_s", "t_dynamic_crush", None),
    ("dynamic_crush_m", "dynamic_crush", None),
    ("t_end_s", "t_end", None),
    ("rebound_velocity_mps", "rebound_velocity", None),
    ("restitution", "restitution", None),
    ("residual_crush_m", "residual_crush", None),
    ("centroid_time_s", "centroid_time", None),
    ("centroid_ratio", "centroid_ratio", None),
    ("mean_accel_g", "mean_accel", to_g),
    ("olc_g", "olc", to_g),
    ("t_olc_free_flight_s", "t_olc_free_flight", None),
    ("t_olc_end_s", "t_olc_end", None),
)
#: How the text names each metric that can be undefined.
_LABELS = {
    "peak_accel": "peak",
    "t_peak": "t_peak",
    "delta_v": "ΔV",
    "t_dynamic_crush": "t_X",
    "dynamic_crush": "X",
    "t_end": "t_end",
    "rebound_velocity": "rebound",
    "restitution": "ε",
    "residual_crush": "C",
    "centroid_time": "t_C",
    "centroid_ratio": "t_C/t_X",
    "mean_accel": "mean acceleration",
    "olc": "OLC",
    "t_olc_free_flight": "t1",
    "t_olc_end": "t2",
}


def pulse_document(pulse: Pulse, barrier: BarrierForce | None = None) -> dict[str, Any]:
    """The metrics of ``pulse`` (and of the barrier force, when there is one) as JSON. A metric
    its plausibility check leaves undefined (:attr:`Pulse.check`) is ``null`` and listed under
    ``undefined``; ``warnings`` holds the findings, one line each.

    Args:
        pulse: The conditioned pulse.
        barrier: The barrier's summed load-cell force, or None.

    Returns:
        The JSON document of the pulse's metrics (and the barrier's, under ``barrier``).
    """
    check = pulse.check
    m = check.shown(pulse.metrics)
    document = {
        "jaxcrash_version": __version__,
        "test": pulse.test_id,
        "channels": list(pulse.channels),
        "channel_names": list(pulse.names),
        "vehicle": pulse.vehicle_number,
        "sample_rate_hz": pulse.sample_rate_hz,
        "cfc": pulse.cfc,
        "filter_standard": pulse.standard,
        "time_zero_s": pulse.time_zero_s,
        "bias_removed_g": to_g(pulse.bias_mps2),
        "impact_speed_mps": pulse.impact_speed_mps,
        "impact_speed_kmh": to_kmh(pulse.impact_speed_mps),
        "mass_kg": json_number(pulse.mass_kg),
        **{
            key: json_number(m[metric] if convert is None else convert(m[metric]))
            for key, metric, convert in _METRIC_FIELDS
        },
        "pulse_complete": m["pulse_complete"],
        "warnings": list(check.findings),
        "undefined": [key for key, metric, _ in _METRIC_FIELDS if metric in check.undefined],
    }
    if barrier is not None:
        # The impulse to t_end means nothing where t_end does not.
        impulse = (
            math.nan
            if "t_end" in check.undefined
            else barrier.impulse_ns(m["t_end"] + pulse.time_zero_s, pulse.time_zero_s)
        )
        mass = math.nan if pulse.mass_kg is None else pulse.mass_kg
        document["barrier"] = {
            "load_cells": len(barrier.channels),
            "cfc": barrier.cfc,
            "peak_force_n": barrier.peak_force_n,
            "time_of_peak_force_s": barrier.t_peak_s - pulse.time_zero_s,
            "impulse_to_t_end_ns": json_number(impulse),
            "impulse_over_mass_mps": json_number(impulse / mass),
            "mass_times_peak_accel_n": json_number(-mass * m["peak_accel"]),
        }
    return document


def pulse_text(pulse: Pulse, barrier: BarrierForce | None = None) -> str:
    """A readable summary of :func:`pulse_document`: undefined metrics as "—", each finding of
    the plausibility check as a ``warning:`` line.

    Args:
        pulse: The conditioned pulse.
        barrier: The barrier's summed load-cell force, or None.

    Returns:
        The summary, several lines.
    """
    check = pulse.check
    m = check.shown(pulse.metrics)
    cfc = "unfiltered" if pulse.cfc is None else f"CFC {pulse.cfc} ({pulse.standard})"

    def cell(key: str, convert=lambda value: value * 1e3, fmt: str = "{:.1f}") -> str:
        return _text(convert(m[key]), fmt)

    def g(key: str) -> str:
        return cell(key, to_g, "{:.2f}")

    def kmh(key: str) -> str:
        return cell(key, to_kmh, "{:.2f}")

    lines = [
        f"Test {pulse.test_id}, vehicle {pulse.vehicle_number}, curve(s) "
        + ", ".join(str(c) for c in pulse.channels)
        + f": {' + '.join(pulse.names)}",
        (
            f"  {pulse.sample_rate_hz:g} Hz, {cfc}, bias {to_g(pulse.bias_mps2):+.3f} g removed, "
            f"t0 shift {pulse.time_zero_s * 1e3:.1f} ms"
        ),
        f"  impact speed {to_kmh(pulse.impact_speed_mps):.2f} km/h, mass {_text(pulse.mass_kg, '{:.0f}')} kg",
        f"  peak acceleration   {g('peak_accel'):>8} g    at {cell('t_peak')} ms",
        (
            f"  delta-V             {kmh('delta_v'):>8} km/h "
            f"(to t_end; {kmh('delta_v_record_end')} km/h to the record end)"
        ),
        f"  dynamic crush X     {cell('dynamic_crush'):>8} mm   at t_X = {cell('t_dynamic_crush')} ms",
        f"  end of pulse t_end  {cell('t_end'):>8} ms   rebound {kmh('rebound_velocity')} km/h",
        (
            f"  residual crush C    {cell('residual_crush'):>8} mm   "
            f"restitution {_text(m['restitution'], '{:.3f}')}"
        ),
        (
            f"  centroid time t_C   {cell('centroid_time'):>8} ms   "
            f"t_C/t_X = {_text(m['centroid_ratio'], '{:.3f}')}"
        ),
        f"  mean acceleration   {g('mean_accel'):>8} g",
        (
            f"  OLC                 {g('olc'):>8} g    "
            f"(t1 {cell('t_olc_free_flight')} ms, t2 {cell('t_olc_end')} ms)"
        ),
    ]
    lines += [f"  warning: {finding}" for finding in check.findings]
    if check.undefined:
        lines.append(
            "  undefined (shown as —): "
            + ", ".join(label for key, label in _LABELS.items() if key in check.undefined)
        )
    if barrier is not None:
        doc = pulse_document(pulse, barrier)["barrier"]
        lines.append(
            f"  barrier: {doc['load_cells']} load cells, peak force {doc['peak_force_n'] / 1e3:.1f} kN "
            f"at {doc['time_of_peak_force_s'] * 1e3:.1f} ms"
        )
        if pulse.mass_kg is not None:
            over_mass = _text(
                None if doc["impulse_over_mass_mps"] is None else to_kmh(doc["impulse_over_mass_mps"]),
                "{:.2f}",
            )
            force = _text(
                None if doc["mass_times_peak_accel_n"] is None else doc["mass_times_peak_accel_n"] / 1e3
            )
            lines.append(
                f"           impulse/mass {over_mass} km/h "
                f"(vs |ΔV| {_text(-to_kmh(m['delta_v']), '{:.2f}')}), "
                f"m·|peak a| {force} kN"
            )
    return "\n".join(lines)


def plot_pulse(pulse: Pulse, barrier: BarrierForce | None = None) -> Figure:
    """The report figure: raw and filtered acceleration (g), velocity (km/h) and displacement
    (mm) against time (ms), with the peak, t_X/X, t_end/C, ΔV and the OLC phases marked; with a
    load-cell barrier also the barrier force beside m·a and the force–crush curve F(x). Metrics
    the plausibility check leaves undefined are not marked; its findings head the figure.

    Args:
        pulse: The conditioned pulse.
        barrier: The barrier's summed load-cell force, or None (three panels, not four).

    Returns:
        The figure (not written).
    """
    from matplotlib.figure import Figure

    from ..signal import force_crush

    check = pulse.check
    m = check.shown(pulse.metrics)
    t_ms = pulse.time_s * 1e3
    rows = 4 if barrier is not None else 3
    figure = Figure(figsize=(8.5, 3.0 * rows + 1.0), dpi=130, layout="constrained")
    axes = figure.subplots(rows, 1)
    accel, velocity, crush = axes[:3]
    cfc = "unfiltered" if pulse.cfc is None else f"CFC {pulse.cfc}"

    accel.plot(t_ms, to_g(pulse.raw_accel_mps2), color="0.75", linewidth=0.6, label="raw (bias removed)")
    accel.plot(t_ms, to_g(pulse.accel_mps2), color="C0", linewidth=1.5, label=cfc)
    if math.isfinite(m["peak_accel"]):
        accel.plot(
            m["t_peak"] * 1e3,
            to_g(m["peak_accel"]),
            "v",
            color="C3",
            label=f"peak {to_g(m['peak_accel']):.1f} g at {m['t_peak'] * 1e3:.1f} ms",
        )
    if math.isfinite(m["mean_accel"]):
        accel.axhline(
            to_g(m["mean_accel"]),
            color="C2",
            linestyle=":",
            linewidth=1.0,
            label=f"mean to t_end {to_g(m['mean_accel']):.1f} g",
        )
    if barrier is not None and pulse.mass_kg is not None:
        accel.plot(
            (barrier.time_s - pulse.time_zero_s) * 1e3,
            -barrier.force_n / (pulse.mass_kg * STANDARD_GRAVITY),
            color="C1",
            linewidth=1.0,
            label="−F_barrier / m",
        )
    accel.set_ylabel("Acceleration [g]")

    velocity.plot(t_ms, to_kmh(pulse.velocity_mps), color="C0", linewidth=1.5)
    velocity.axhline(to_kmh(pulse.impact_speed_mps), color="0.5", linestyle="--", linewidth=0.8)
    if math.isfinite(m["t_end"]) and math.isfinite(m["delta_v"]):  # at the velocity minimum
        velocity.plot(
            m["t_end"] * 1e3,
            to_kmh(pulse.metrics["rebound_velocity"]),
            "o",
            color="C3",
            label=f"t_end {m['t_end'] * 1e3:.1f} ms, ΔV {to_kmh(m['delta_v']):.1f} km/h",
        )
    if math.isfinite(m["olc"]):
        for key in ("t_olc_free_flight", "t_olc_end"):
            velocity.axvline(m[key] * 1e3, color="C4", linestyle=":", linewidth=1.0)
        t1, t2 = m["t_olc_free_flight"], m["t_olc_end"]
        velocity.plot(
            [t1 * 1e3, t2 * 1e3],
            [to_kmh(pulse.impact_speed_mps), to_kmh(pulse.impact_speed_mps - m["olc"] * (t2 - t1))],
            color="C4",
            linewidth=1.2,
            label=f"OLC occupant, {to_g(m['olc']):.1f} g",
        )
    velocity.set_ylabel("Velocity [km/h]")

    crush.plot(t_ms, pulse.displacement_m * 1e3, color="C0", linewidth=1.5)
    if math.isfinite(m["dynamic_crush"]):
        crush.plot(
            m["t_dynamic_crush"] * 1e3,
            m["dynamic_crush"] * 1e3,
            "o",
            color="C3",
            label=f"X = {m['dynamic_crush'] * 1e3:.0f} mm at t_X = {m['t_dynamic_crush'] * 1e3:.1f} ms",
        )
    if math.isfinite(m["residual_crush"]):
        crush.plot(
            m["t_end"] * 1e3,
            m["residual_crush"] * 1e3,
            "s",
            color="C2",
            label=f"C = {m['residual_crush'] * 1e3:.0f} mm at t_end, ε = {m['restitution']:.3f}",
        )
    # Displacement is crush only for a vehicle the pulse brings to rest (not a struck vehicle,
    # nor one still moving on after the impact).
    stops = math.isfinite(m["dynamic_crush"])
    crush.set_ylabel("Displacement (crush) [mm]" if stops else "Displacement [mm] (does not stop)")
    crush.set_xlabel("Time after first contact [ms]")

    span = max(pulse.metrics["t_end"] * 1.6, 0.05) * 1e3
    shown = (t_ms >= max(t_ms[0], -10.0)) & (t_ms <= min(t_ms[-1], span))
    for ax, series in (
        (accel, to_g(pulse.raw_accel_mps2)),
        (velocity, to_kmh(pulse.velocity_mps)),
        (crush, pulse.displacement_m * 1e3),
    ):
        low, high = float(np.min(series[shown])), float(np.max(series[shown]))
        margin = 0.06 * (high - low) or 1.0
        ax.set_ylim(low - margin, high + margin)
        ax.set_xlim(max(t_ms[0], -10.0), min(t_ms[-1], span))
        ax.axhline(0.0, color="0.3", linewidth=0.7)
        ax.axvline(0.0, color="0.3", linewidth=0.7)
        ax.grid(True, color="0.88")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="best")

    if barrier is not None:
        x, f = force_crush(pulse, barrier)
        axes[3].plot(x * 1e3, f / 1e3, color="C1", linewidth=1.2)
        axes[3].set_xlabel("Crush x [mm]")
        axes[3].set_ylabel("Barrier force F [kN]")
        axes[3].set_title(
            f"Force–crush F(x), {len(barrier.channels)} load cells summed, "
            + ("unfiltered" if barrier.cfc is None else f"CFC {barrier.cfc}"),
            fontsize=10,
        )
        axes[3].grid(True, color="0.88")

    warnings = "".join("\n" + textwrap.fill(f"warning: {finding}", 110) for finding in check.findings)
    figure.suptitle(
        f"Test {pulse.test_id}, curves {', '.join(map(str, pulse.channels))} ({cfc}): "
        f"{to_kmh(pulse.impact_speed_mps):.1f} km/h, {_text(pulse.mass_kg, '{:.0f}')} kg{warnings}",
        fontsize=12 if not warnings else 9,
    )
    return figure


# --------------------------------------------------------------------------- the command


def pair_document(pulses: Sequence[Pulse], measured: MeasuredPair) -> dict[str, Any]:
    """The JSON document of a two-vehicle test: each vehicle's :func:`pulse_document` under
    ``vehicles`` (its own axes) and the pair's numbers under ``pair`` (vehicle 1's frame, said
    under ``frame``).

    Args:
        pulses: the two vehicles' conditioned pulses, vehicle 1 first.
        measured: their :func:`jaxcrash.pair.measured.measure`.

    Returns:
        The document.
    """
    return {
        "jaxcrash_version": __version__,
        "test": pulses[0].test_id,
        "vehicles": [pulse_document(pulse) for pulse in pulses],
        "frame": {
            "convention": measured.convention,
            "heading_deg": [0.0, measured.heading_deg],
            "heading_source": measured.heading_source,
            "approach": "vehicle 1 into vehicle 2" if measured.sense > 0 else "vehicle 2 into vehicle 1",
        },
        "pair": {
            "closing_speed_mps": json_number(measured.closing_speed_mps),
            "closing_speed_kmh": json_number(to_kmh(measured.closing_speed_mps)),
            "delta_v_mps": [json_number(measured.delta_v_1_mps), json_number(measured.delta_v_2_mps)],
            "relative_delta_v_mps": json_number(measured.relative_delta_v_mps),
            "mutual_crush_m": json_number(measured.mutual_crush_m),
            "t_common_velocity_s": json_number(measured.t_common_velocity_s),
            "restitution": json_number(measured.restitution),
            "momentum_residual": json_number(measured.momentum_residual),
            "notes": list(measured.notes),
        },
    }


def pair_text(pulses: Sequence[Pulse], measured: MeasuredPair) -> str:
    """A readable summary of :func:`pair_document`: each vehicle's :func:`pulse_text`, then the
    pair in vehicle 1's frame.

    Args:
        pulses: the two vehicles' pulses.
        measured: their pair.

    Returns:
        The text.
    """

    def number(value: float, fmt: str) -> str:
        return "—" if not math.isfinite(value) else fmt.format(value)

    lines = [pulse_text(pulse) for pulse in pulses]
    lines += [
        f"Pair, in {measured.convention}:",
        f"  closing speed V_R     {number(to_kmh(measured.closing_speed_mps), '{:.2f}'):>8} km/h",
        f"  delta-V 1 / 2         {number(to_kmh(measured.delta_v_1_mps), '{:.2f}'):>8} / "
        f"{number(to_kmh(measured.delta_v_2_mps), '{:.2f}')} km/h   relative "
        f"{number(to_kmh(measured.relative_delta_v_mps), '{:.2f}')} km/h",
        f"  mutual crush          {number(measured.mutual_crush_m * 1e3, '{:.0f}'):>8} mm   "
        f"at common velocity t = {number(measured.t_common_velocity_s * 1e3, '{:.1f}')} ms",
        f"  restitution (pair)    {number(measured.restitution, '{:.3f}'):>8}",
        f"  momentum residual     {number(measured.momentum_residual, '{:+.3f}'):>8}   "
        "(m1·ΔV1 + m2·ΔV2)/(m1·|ΔV1|)",
    ]
    lines += [f"  note: {note}" for note in measured.notes]
    return "\n".join(lines)


def plot_pair(pulses: Sequence[Pulse], measured: MeasuredPair) -> Figure:
    """Both pulses (each in its own axes), both velocities in vehicle 1's frame and the relative
    displacement α = x1 − x2 against time.

    Args:
        pulses: the two vehicles' pulses.
        measured: their pair.

    Returns:
        The figure.
    """
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8.5, 9.0), dpi=130, layout="constrained")
    accel, velocity, gap = figure.subplots(3, 1, sharex=True)
    for index, pulse in enumerate(pulses):
        label = f"vehicle {pulse.vehicle_number}, curves {', '.join(map(str, pulse.channels))}"
        accel.plot(pulse.time_s * 1e3, to_g(pulse.accel_mps2), color=f"C{index}", linewidth=1.2, label=label)
    velocity.plot(pulses[0].time_s * 1e3, to_kmh(pulses[0].velocity_mps), color="C0", label="vehicle 1")
    velocity.plot(measured.time_s * 1e3, to_kmh(measured.velocity_2_mps), color="C1", label="vehicle 2")
    gap.plot(measured.time_s * 1e3, measured.relative_displacement_m * 1e3, color="C2")
    if math.isfinite(measured.mutual_crush_m):
        gap.plot(
            measured.t_common_velocity_s * 1e3,
            measured.mutual_crush_m * 1e3,
            "o",
            color="C3",
            label=f"mutual crush {measured.mutual_crush_m * 1e3:.0f} mm",
        )
        gap.legend(fontsize=8)
    accel.set_ylabel("Acceleration, own axes [g]")
    velocity.set_ylabel("Velocity, vehicle 1's frame [km/h]")
    gap.set_ylabel("Relative displacement α = x1 − x2 [mm]")
    gap.set_xlabel("Time after first contact [ms]")
    for axes in (accel, velocity, gap):
        axes.grid(True, color="0.88")
    accel.legend(fontsize=8)
    velocity.legend(fontsize=8)
    figure.suptitle(f"Test {pulses[0].test_id}: two vehicles; {measured.convention}", fontsize=9)
    return figure


def vehicle_groups(traces: Sequence[Any], args: argparse.Namespace) -> list[list[Any]]:
    """The traces grouped by vehicle, in vehicle order: one group (a vehicle's channels,
    averaged) or two (a vehicle-to-vehicle test), with the options that fit that case.

    Args:
        traces: the traces of the channels asked for.
        args: the parsed command line (``--speed-kmh``, ``--mass-kg``, ``--heading-deg``).

    Returns:
        One list of traces per vehicle.

    Raises:
        UsageError: channels of more than two vehicles; one vehicle's speed or mass given
            with two vehicles' channels, or a heading with one vehicle's.
    """
    by_vehicle: dict[int, list[Any]] = {}
    for trace in traces:
        by_vehicle.setdefault(trace.vehicle_number, []).append(trace)
    if len(by_vehicle) > 2:
        raise UsageError(
            f"--channel: curves of {len(by_vehicle)} vehicles ({', '.join(map(str, sorted(by_vehicle)))}); "
            "give one vehicle's channels, or two vehicles' of a vehicle-to-vehicle test"
        )
    if len(by_vehicle) == 2 and (args.speed_kmh is not None or args.mass_kg is not None):
        raise UsageError(
            "--speed-kmh and --mass-kg set one vehicle's; with two vehicles' channels each comes "
            "from the header"
        )
    if len(by_vehicle) == 1 and args.heading_deg is not None:
        raise UsageError("--heading-deg needs the channels of two vehicles")
    return [by_vehicle[number] for number in sorted(by_vehicle)]


def _run_two_vehicles(args: argparse.Namespace, test: Any, groups: list, cfc: int | None, plot) -> int:
    """``jaxcrash pulse`` with the channels of two vehicles: each conditioned on its own, then
    the pair in vehicle 1's frame."""
    from ..pair.measured import measure
    from ..signal import condition

    pulses = [
        condition(
            group,
            cfc=cfc,
            standard=args.standard,
            time_zero=args.time_zero,
            remove_pre_impact_bias=not args.no_bias,
        )
        for group in groups
    ]
    measured = measure(
        *pulses,
        heading_deg=args.heading_deg,
        impact_angle_deg=test.impact_angle_deg,
        header_closing_speed_mps=test.closing_speed_mps,
    )
    show(json_text(pair_document(pulses, measured)) if args.json else pair_text(pulses, measured))
    if plot is not None:
        write_all([(plot, lambda: png(plot_pair(pulses, measured)))], sys.stderr if args.json else sys.stdout)
    return 0


def run_info(args: argparse.Namespace) -> int:
    """``jaxcrash info``: prints the summary of a test (its JSON document with ``--json``).

    Args:
        args: The parsed command line (``path``, ``json``).

    Returns:
        The exit status, 0.

    Raises:
        DataError: The test cannot be read.
    """
    test = read_test(args.path)
    show(json_text(info_document(test)) if args.json else info_text(test))
    return 0


def speed_mps(args: argparse.Namespace) -> float | None:
    """The impact speed given on the command line, in m/s.

    Args:
        args: The parsed command line (``speed_kmh``).

    Returns:
        ``--speed-kmh`` in m/s, or None when it was not given.
    """
    return None if args.speed_kmh is None else from_kmh(args.speed_kmh)


def run_pulse(args: argparse.Namespace) -> int:
    """``jaxcrash pulse``: conditions one channel or the mean of several, prints the pulse
    metrics (JSON with ``--json``) and, with ``--plot``, writes the pulse plot.

    Args:
        args: The parsed command line (``path``, ``channel``, ``cfc``, ``standard``,
            ``time_zero``, ``no_bias``, ``speed_kmh``, ``mass_kg``, ``plot``, ``json``).

    Returns:
        The exit status, 0.

    Raises:
        OutputPathError: The plot cannot or must not be written.
        DataError: The test cannot be read or the pulse cannot be conditioned.
    """
    from ..signal import barrier_force, barrier_traces, condition

    plot = optional(args.plot, "--plot", ".png")
    check_outputs(given(plot), protected(*test_inputs(args.path)))
    test = read_test(args.path)
    traces = [test.trace(curve) for curve in args.channel]
    cfc = None if args.cfc == "none" else int(args.cfc)
    groups = vehicle_groups(traces, args)
    if len(groups) == 2:
        return _run_two_vehicles(args, test, groups, cfc, plot)
    # The barrier's load cells belong to a barrier test's vehicle; skip them for a struck car.
    # Their files are read in a thread while the pulse's program compiles (XLA releases
    # Python's lock): a full-width barrier has some 170 of them.
    with ThreadPoolExecutor(max_workers=1) as reader:
        cells = reader.submit(barrier_traces, test) if _barrier(test) is not None else None
        pulse = condition(
            traces,
            cfc=cfc,
            standard=args.standard,
            time_zero=args.time_zero,
            remove_pre_impact_bias=not args.no_bias,
            impact_speed_mps=speed_mps(args),
            mass_kg=args.mass_kg,
        )
        barrier = (
            None
            if cells is None
            else barrier_force(test, cfc=cfc, standard=args.standard, traces=cells.result())
        )
    show(json_text(pulse_document(pulse, barrier)) if args.json else pulse_text(pulse, barrier))
    if plot is not None:
        write_all([(plot, lambda: png(plot_pulse(pulse, barrier)))], sys.stderr if args.json else sys.stdout)
    return 0
