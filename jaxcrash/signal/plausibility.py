"""Signal layer, plausibility: whether a pulse's quantities can belong to a vehicle that struck
an obstacle at v0, so that a number the input makes meaningless is reported as what it is (a
finding, an undefined quantity) and never as a result.

For a vehicle stopped by a barrier and rebounding (MODELS.md, 3.62 and 3.76), ΔV = v(t_end) − v0
= −v0(1 + ε) with 0 ≤ ε ≤ 1, so v0 ≤ |ΔV| ≤ 2·v0; the residual crush C = x(t_end) ≥ 0 (the
front cannot end longer than it began); and a crash pulse decelerates (ΔV < 0). ε, C, X, t_X
and the OLC scale with the impact speed v0 while ΔV, t_end and the peak do not, so a quantity
that breaks these rules points at a wrong input: the impact speed, the channel's sign or axis,
or the channel itself.

- :func:`violations`: the rules as pure JAX on a dict of pulse quantities (the keys of
  ``pulse_metrics`` or of a model's ``characteristics``), jit- and vmap-able; NaN (a quantity
  the record does not reach) breaks no rule. The fitter applies them to fitted models.
- :func:`pulse_check`: the findings on a measured pulse's metrics, one line each, and the
  metrics that they leave undefined.

Where the checks run: :func:`violations` never raises; it returns one flag per rule and per
member, so a vmapped batch (``fit_batch``) marks exactly the members a single run marks, by the
same rule names. :func:`pulse_check` is the one eager entry point for a measured pulse (Python
floats, after ``condition``; ``Pulse.check`` calls it), and reports findings, not exceptions:
what a finding leaves undefined is shown as undefined, the rest of the report stands.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import jax
import numpy as np

from ..units import to_kmh
from .metrics import METRIC_UNITS

Array = jax.Array
#: A pulse quantity as :func:`violations` takes it: a JAX array (traced or not), a NumPy array
#: or a NumPy scalar; not a Python float, whose ``~`` is not a logical not.
Quantity = Any

#: ε may leave [0, 1] by this much before it counts (integration and rounding of a recorded
#: pulse at ε ≈ 0 or 1).
RESTITUTION_TOLERANCE = 0.01
#: C may be negative by this fraction of the dynamic crush X before it counts.
CRUSH_TOLERANCE = 0.01
#: A pulse whose |ΔV| is below this fraction of v0 does not decelerate the vehicle at all
#: (a sign-flipped channel's ΔV is the noise before its rise, a few mm/s).
MIN_DELTA_V_FRACTION = 0.01

#: The rules of :func:`violations` that make the pulse, as given, meaningless to fit: the
#: impact speed, the sign or the channel must be corrected first. Not ``residual_crush``: a
#: measured C is x at the velocity minimum, which noise on the rebound plateau can put long
#: after the end of contact, so C < 0 alone does not prove the input wrong.
INCONSISTENT = ("no_deceleration", "restitution", "delta_v")

#: Metrics that scale with the impact speed: undefined when the speed is inconsistent with
#: the pulse (v = v0 + ∫a, x = ∫v).
SPEED_DEPENDENT = frozenset(
    {
        "t_dynamic_crush",
        "dynamic_crush",
        "rebound_velocity",
        "restitution",
        "residual_crush",
        "centroid_time",
        "centroid_ratio",
        "olc",
        "t_olc_free_flight",
        "t_olc_end",
    }
)
#: Metrics of the end of the pulse: undefined when the record ends first.
END_DEPENDENT = frozenset(
    {"t_end", "rebound_velocity", "delta_v", "restitution", "residual_crush", "mean_accel"}
)
#: Metrics that need the vehicle to stop (v = 0 at t_X).
STOP_DEPENDENT = frozenset(
    {
        "t_dynamic_crush",
        "dynamic_crush",
        "rebound_velocity",
        "restitution",
        "residual_crush",
        "centroid_time",
        "centroid_ratio",
    }
)
#: Metrics undefined for a vehicle at rest before the impact (a struck vehicle).
AT_REST_UNDEFINED = STOP_DEPENDENT | {"olc", "t_olc_free_flight", "t_olc_end"}
#: Every metric that describes the pulse (all but the plain integral to the record end).
PULSE_DEPENDENT = frozenset(METRIC_UNITS) - {"delta_v_record_end", "pulse_complete"}


def violations(quantities: Mapping[str, Quantity], v0: Quantity) -> dict[str, Quantity]:
    """The rules broken by the pulse quantities of a vehicle that struck at ``v0``.

    - ``no_deceleration``: ΔV ≥ −1 % of v0 (or NaN): the pulse does not slow the vehicle;
    - ``restitution``: ε outside [0, 1] (3.62);
    - ``residual_crush``: C < 0 (beyond 1 % of X);
    - ``delta_v``: |ΔV| > 2·v0, more than any rebound allows (ΔV = −v0(1 + ε), 3.76).

    Operators only, so the same rules run on traced arrays and on NumPy scalars (not on
    Python floats, whose ``~`` is not a logical not).

    Args:
        quantities: ``delta_v``, ``restitution``, ``residual_crush``, ``dynamic_crush`` (SI),
            e.g. ``pulse_metrics`` or a model's ``characteristics``.
        v0: impact speed (m/s, > 0; 0 for a vehicle at rest before the impact, which breaks
            no rule: its ΔV, peak and timing are measured, and what needs it to stop is NaN).

    Returns:
        One boolean (array) per rule, True where the rule is broken.
    """
    delta_v, eps = quantities["delta_v"], quantities["restitution"]
    crush, dynamic = quantities["residual_crush"], quantities["dynamic_crush"]
    moving = v0 > 0  # a vehicle at rest before the impact (struck) obeys none of these
    return {
        "no_deceleration": ~(delta_v < -MIN_DELTA_V_FRACTION * v0) & moving,
        "restitution": (eps < -RESTITUTION_TOLERANCE) | (eps > 1.0 + RESTITUTION_TOLERANCE),
        "residual_crush": crush < -CRUSH_TOLERANCE * abs(dynamic),
        "delta_v": (-delta_v > (2.0 + RESTITUTION_TOLERANCE) * v0) & moving,
    }


class PulseCheck(NamedTuple):
    """What :func:`pulse_check` found: ``findings`` (one line each: the quantity, its numbers,
    the likely cause), ``rules`` (the name of each finding's rule: those of :func:`violations`,
    ``"record_end"``, ``"never_stops"``, ``"at_rest"``) and ``undefined`` (the metric keys they leave without
    a meaningful value)."""

    findings: tuple[str, ...]
    rules: tuple[str, ...]
    undefined: frozenset[str]

    @property
    def inconsistent(self) -> tuple[str, ...]:
        """The findings that make the input itself wrong (see :data:`INCONSISTENT`)."""
        return tuple(text for text, rule in zip(self.findings, self.rules) if rule in INCONSISTENT)

    def shown(self, metrics: Mapping[str, Any]) -> dict[str, Any]:
        """``metrics`` with every undefined one replaced by NaN, for reports.

        Args:
            metrics: the pulse metrics.

        Returns:
            A copy, NaN for each key in ``undefined``.
        """
        return {key: (math.nan if key in self.undefined else value) for key, value in metrics.items()}


def _speed(value: float) -> str:
    return f"{value:.3g} m/s ({to_kmh(value):.3g} km/h)"


def pulse_check(metrics: Mapping[str, Any], *, v0: float, record_end_s: float) -> PulseCheck:
    """Findings on a measured pulse's metrics; none for a plausible barrier pulse.

    See the module docstring for the rules.

    Args:
        metrics: ``pulse_metrics`` of the pulse, as floats.
        v0: impact speed (m/s).
        record_end_s: the time of the record's last sample (s).

    Returns:
        The :class:`PulseCheck`.
    """
    scalars = {key: np.float64(value) for key, value in metrics.items()}
    broken = {rule: bool(flag) for rule, flag in violations(scalars, np.float64(v0)).items()}
    delta_v, eps = metrics["delta_v"], metrics["restitution"]
    impact = f"the impact speed ({to_kmh(v0):.3g} km/h) is likely wrong"
    found: list[tuple[str, str, frozenset[str]]] = []

    def finding(rule: str, undefined: frozenset[str], *parts: str) -> None:
        found.append((rule, "".join(parts), undefined))

    if broken["no_deceleration"]:  # everything else would only repeat it
        finding(
            "no_deceleration",
            PULSE_DEPENDENT,
            f"ΔV = {_speed(delta_v)}: the pulse never decelerates the vehicle (|ΔV| under ",
            f"{MIN_DELTA_V_FRACTION:.0%} of v0 = {_speed(v0)}); the channel's sign or axis is likely ",
            "wrong, or it is not the vehicle's longitudinal acceleration",
        )
        return _check(found)
    if metrics["t_end"] >= record_end_s:
        finding(
            "record_end",
            END_DEPENDENT,
            "the record ends before the pulse does (the velocity still falls at its last sample, ",
            f"{record_end_s * 1e3:.1f} ms): t_end, ΔV, C and ε are undefined (ΔV to the record end, ",
            f"{_speed(delta_v)}, is a lower bound)",
        )
    if not v0 > 0:
        finding(
            "at_rest",
            AT_REST_UNDEFINED,
            "the vehicle was at rest before the impact (a struck vehicle): its ΔV, peak and timing ",
            "are measured, but t_X, X, t_C, C, ε and the OLC describe a vehicle that is brought to ",
            "rest and are undefined",
        )
    elif math.isnan(metrics["t_dynamic_crush"]):
        finding(
            "never_stops",
            STOP_DEPENDENT,
            f"the velocity never reaches zero (its minimum is {_speed(metrics['rebound_velocity'])} ",
            f"at {metrics['t_end'] * 1e3:.1f} ms): the vehicle does not stop, so t_X, X, t_C, C and ε ",
            "are undefined; the impact speed may be too high, or this is not a barrier pulse",
        )
    if broken["restitution"]:
        finding(
            "restitution",
            SPEED_DEPENDENT,
            f"restitution ε = {eps:.4g} is outside [0, 1] (ΔV = {_speed(delta_v)} against v0 = ",
            f"{_speed(v0)}): ",
            "a rebound faster than the impact is impossible; "
            if eps > 1
            else "the vehicle still moves forward after the pulse; ",
            impact,
        )
    elif broken["delta_v"]:  # with ε defined, the same fact as ε > 1
        finding(
            "delta_v",
            SPEED_DEPENDENT,
            f"|ΔV| = {_speed(-delta_v)} exceeds 2·v0 = {_speed(2 * v0)}, more than any rebound ",
            f"allows: {impact}, or the channel (its unit or range) is",
        )
    if broken["residual_crush"]:
        finding(
            "residual_crush",
            frozenset({"residual_crush"}),
            f"residual crush C = {metrics['residual_crush'] * 1e3:.0f} mm is negative (dynamic crush ",
            f"X = {metrics['dynamic_crush'] * 1e3:.0f} mm): the vehicle would leave the barrier ",
            f"longer than it met it; {impact}, or the time zero, or the velocity minimum (at ",
            f"{metrics['t_end'] * 1e3:.1f} ms) is noise long after the end of contact",
        )
    return _check(found)


def _check(found: list[tuple[str, str, frozenset[str]]]) -> PulseCheck:
    return PulseCheck(
        findings=tuple(text for _, text, _ in found),
        rules=tuple(rule for rule, _, _ in found),
        undefined=frozenset().union(*(keys for _, _, keys in found)),
    )


__all__ = [
    "CRUSH_TOLERANCE",
    "INCONSISTENT",
    "MIN_DELTA_V_FRACTION",
    "RESTITUTION_TOLERANCE",
    "PulseCheck",
    "pulse_check",
    "violations",
]
