"""Signal layer, measured pulses: from the readers' :class:`~jaxcrash.io.Trace` records to a
conditioned pulse (bias removed, CFC-filtered, integrated) with its metrics, and the barrier's
total force F(t) and force–crush curve F(x) of a load-cell barrier test.

This module joins the two rooms of the layer: it takes ``jaxcrash.io`` records and uses the
JAX functions of ``filters`` and ``metrics``; ``jaxcrash.io`` never imports it. Arrays it
returns are NumPy (float64), values SI. Problems with the data raise
:class:`~jaxcrash.io.DataError` naming the channel file; :func:`condition` is the one eager entry
point where a measured channel's checks run (kind, speed and mass ranges, record length, t = 0,
finiteness), before any JAX function sees it. A bad setting raises
:class:`~jaxcrash.signal.errors.SignalError`.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ..compilation import quick_jit
from ..io import DataError, Test, Trace
from ..limits import MASS_RANGE_KG, SPEED_RANGE_MPS, out_of_range
from ..units import STANDARD_GRAVITY, to_kmh
from .errors import SignalError, SignalKind
from .filters import apply_filter, debiased, filter_design, minimum_samples
from .metrics import detect_time_zero, kinematics, pulse_metrics
from .plausibility import PulseCheck, pulse_check

__all__ = ["BarrierForce", "Pulse", "barrier_force", "combine_traces", "condition", "force_crush", "measure"]

#: Pre-impact window whose mean is removed as the channel's bias, s.
BIAS_WINDOW = (-0.010, 0.0)
#: Default threshold of ``time_zero="detect"``: 1 g on the filtered signal.
TIME_ZERO_THRESHOLD = STANDARD_GRAVITY


def _name(trace: Trace) -> str:
    return os.path.basename(trace.source.split("!")[-1]) or f"curve {trace.channel}"


@dataclass(frozen=True)
class Pulse:
    """A conditioned acceleration pulse and its metrics (:data:`~jaxcrash.signal.METRIC_UNITS`).

    ``time_s`` is shifted so that t = 0 is first contact (``time_zero_s`` is the record time
    that became 0; 0 with the record's own time zero). ``raw_accel_mps2`` is the bias-removed,
    unfiltered signal (the mean of the channels when several are combined); ``accel_mps2`` the
    CFC-filtered one; velocity and displacement are integrated from it with v(0) = v0.
    """

    test_id: int | str | None
    channels: tuple[int, ...]
    names: tuple[str, ...]
    sources: tuple[str, ...]
    vehicle_number: int
    mass_kg: float | None
    impact_speed_mps: float
    sample_rate_hz: float
    cfc: int | None
    standard: str
    time_zero_s: float
    bias_mps2: float
    time_s: np.ndarray
    raw_accel_mps2: np.ndarray
    accel_mps2: np.ndarray
    velocity_mps: np.ndarray
    displacement_m: np.ndarray
    metrics: dict

    def at(self, time_s: float) -> float:
        """Filtered acceleration at a time, by linear interpolation.

        Args:
            time_s: the time (s, t = 0 at first contact).

        Returns:
            The acceleration (m/s²).
        """
        return float(np.interp(time_s, self.time_s, self.accel_mps2))

    @property
    def check(self) -> PulseCheck:
        """The plausibility of the metrics: findings and the metrics they leave undefined
        (:func:`~jaxcrash.signal.plausibility.pulse_check`)."""
        return pulse_check(self.metrics, v0=self.impact_speed_mps, record_end_s=float(self.time_s[-1]))


def combine_traces(traces: Sequence[Trace]) -> Trace:
    """The sample-by-sample mean of acceleration channels of one vehicle on one clock.

    For example the left and right rear-seat crossmembers; truncated to the part valid in all
    of them.

    Args:
        traces: the channels.

    Returns:
        The mean as one trace (the trace itself when there is one).

    Raises:
        SignalError: no traces (``SignalKind.SHAPE``).
        DataError: channels of different vehicles, quantities or clocks, or without valid data.
    """
    if not traces:
        raise SignalError("combine_traces needs at least one trace", SignalKind.SHAPE)
    traces = [_valid_part(trace) for trace in traces]
    first = traces[0]
    for other in traces[1:]:
        if other.vehicle_number != first.vehicle_number:
            raise DataError(
                _name(other),
                f"curve {other.channel} belongs to vehicle "
                f"{other.vehicle_number}, curve {first.channel} to vehicle "
                f"{first.vehicle_number}: they cannot be combined",
            )
        if other.quantity != first.quantity:
            raise DataError(
                _name(other),
                f"curve {other.channel} measures {other.quantity}, "
                f"curve {first.channel} {first.quantity}: they cannot be combined",
            )
    n = min(trace.time_s.size for trace in traces)
    for other in traces[1:]:
        if not np.allclose(other.time_s[:n], first.time_s[:n], rtol=0, atol=1e-9):
            raise DataError(
                _name(other),
                f"curve {other.channel} is not sampled on the clock "
                f"of curve {first.channel}; resample before combining",
            )
    if len(traces) == 1:
        return first
    values = np.mean([trace.values[:n] for trace in traces], axis=0)
    return dataclasses.replace(
        first,
        time_s=first.time_s[:n],
        values=values,
        name="mean of " + ", ".join(trace.name or f"curve {trace.channel}" for trace in traces),
        valid_until_s=None,
    )


def _valid_part(trace: Trace) -> Trace:
    mask = trace.valid_mask
    if not mask.any():
        raise DataError(_name(trace), f"curve {trace.channel} has no valid data")
    if mask.all():
        return trace
    return dataclasses.replace(
        trace, time_s=trace.time_s[mask], values=trace.values[mask], valid_until_s=None
    )


def _debias_filter(
    t: jax.Array, raw: jax.Array, coefficients: jax.Array | None, *, debias: bool, pad: int
) -> tuple[jax.Array, jax.Array]:
    """(bias-removed, then CFC-filtered) samples; traced."""
    biased = debiased(t, raw, BIAS_WINDOW) if debias else raw
    return biased, (biased if coefficients is None else apply_filter(biased, coefficients, pad, "reflect"))


#: :func:`_debias_filter` as one program (the barrier's summed load cells).
_debias_filter_program = quick_jit(_debias_filter, static_argnames=("debias", "pad"))


@partial(quick_jit, static_argnames=("debias", "pad", "detect"))
def _conditioned(
    t: jax.Array,
    raw: jax.Array,
    v0: jax.Array,
    coefficients: jax.Array | None,
    *,
    debias: bool,
    pad: int,
    detect: bool,
) -> tuple[Any, ...]:
    """A channel's conditioning after its checks, as one compiled program (eagerly, each of
    its few dozen operations would compile on its own): bias removal, the CFC filter
    (``coefficients`` None: none), time zero (``detect``: :func:`detect_time_zero`, else the
    record's), velocity, displacement and metrics.

    Returns:
        (bias-removed, filtered, time shift, velocity, displacement, metrics).
    """
    biased, filtered = _debias_filter(t, raw, coefficients, debias=debias, pad=pad)
    shift = detect_time_zero(t, filtered, TIME_ZERO_THRESHOLD) if detect else jnp.zeros((), t.dtype)
    return biased, filtered, shift, *_measured(t - shift, filtered, v0)


def _measured(t: jax.Array, accel: jax.Array, v0: jax.Array) -> tuple[Any, Any, dict[str, Any]]:
    velocity, displacement = kinematics(t, accel, v0=v0)
    return velocity, displacement, pulse_metrics(t, accel, v0=v0, kinematics_=(velocity, displacement))


_measure_program = quick_jit(_measured)


def measure(t: ArrayLike, accel: ArrayLike, *, v0: float) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Velocity, displacement and the metrics of a conditioned pulse given as arrays, computed
    as one compiled program (``signal.kinematics`` and ``signal.pulse_metrics``).

    Args:
        t: increasing times (s), containing t = 0.
        accel: acceleration (m/s²).
        v0: impact speed (m/s).

    Returns:
        (velocity in m/s, displacement in m, metrics as Python numbers).
    """
    velocity, displacement, metrics = jax.device_get(_measure_program(t, accel, v0))
    return np.asarray(velocity), np.asarray(displacement), _as_numbers(metrics)


def _as_numbers(metrics: dict[str, Any]) -> dict[str, Any]:
    """Metrics as Python floats (``pulse_complete`` a bool)."""
    return {key: (bool(value) if key == "pulse_complete" else float(value)) for key, value in metrics.items()}


def _filter_design(trace: Trace, n: int, cfc: int | None, standard: str) -> tuple[np.ndarray | None, int]:
    """The CFC design for ``n`` valid samples of ``trace`` (None, 0 without a filter)."""
    if cfc is None:
        return None, 0
    try:
        shortest = minimum_samples(cfc, trace.sample_rate_hz, standard)
    except ValueError as error:
        raise DataError(_name(trace), str(error)) from None
    if n < shortest:
        raise DataError(
            _name(trace),
            f"record too short for CFC {cfc}: {n} valid "
            f"samples at {trace.sample_rate_hz:g} Hz, need at least {shortest}",
        )
    coefficients, pad = filter_design(n, trace.sample_rate_hz, cfc, "reflect", None, standard)
    return np.asarray(coefficients), pad


def condition(
    traces: Trace | Sequence[Trace],
    *,
    cfc: int | None = 60,
    standard: str = "j211",
    remove_pre_impact_bias: bool = True,
    time_zero: str = "record",
    impact_speed_mps: float | None = None,
    mass_kg: float | None = None,
) -> Pulse:
    """Conditions one acceleration channel, or the mean of several, into a :class:`Pulse`.

    Steps: keep the valid part of each record; combine; remove the mean of the 10 ms before
    t = 0 as bias (skipped when the record starts at or after 0); CFC filter (``cfc=None``:
    none), phaseless with reflect start-up; optionally move t = 0 (``time_zero="detect"``:
    :func:`~jaxcrash.signal.detect_time_zero` at 1 g on the filtered signal); integrate and
    measure. The impact speed and mass default to those of the channel's vehicle; either,
    given or from the header, outside :mod:`jaxcrash.limits` raises :class:`DataError`.

    Args:
        traces: one acceleration channel, or several of one vehicle to average.
        cfc: the CFC class of the filter, or None for no filter.
        standard: ``"j211"`` or ``"iso6487"``.
        remove_pre_impact_bias: whether to remove the mean of the 10 ms before t = 0.
        time_zero: ``"record"`` or ``"detect"``.
        impact_speed_mps: the impact speed (m/s), default the header's.
        mass_kg: the vehicle mass (kg), default the header's.

    Returns:
        The conditioned :class:`Pulse`.

    Raises:
        SignalError: an unknown ``time_zero`` (``SignalKind.SETTING``).
        DataError: a channel that is not an acceleration, a missing or out-of-range speed or
            mass, a record too short for the filter or without t = 0, a signal that overflows.
    """
    traces = [traces] if isinstance(traces, Trace) else list(traces)
    combined = combine_traces(traces)
    name = _name(combined)
    if combined.quantity != "acceleration":
        raise DataError(
            name,
            f"curve {combined.channel} measures {combined.quantity} "
            f"({combined.original_unit}), not acceleration",
        )
    if time_zero not in ("record", "detect"):
        raise SignalError(f"time_zero must be 'record' or 'detect', got {time_zero!r}", SignalKind.SETTING)
    v0 = impact_speed_mps if impact_speed_mps is not None else combined.impact_speed_mps
    if v0 is None or not v0 >= 0:
        raise DataError(
            name,
            f"no impact speed for vehicle {combined.vehicle_number} (got {v0!r}); give it explicitly "
            "(0 for a vehicle at rest before the impact)",
        )
    if v0 != 0 and out_of_range(v0, SPEED_RANGE_MPS):  # 0: a struck vehicle, at rest
        low, high = (to_kmh(limit) for limit in SPEED_RANGE_MPS)
        raise DataError(
            name,
            f"impact speed {v0:g} m/s ({to_kmh(v0):g} km/h) is outside the accepted "
            f"range, {low:g} to {high:g} km/h",
        )
    mass = mass_kg if mass_kg is not None else combined.vehicle_mass_kg
    if mass is not None and out_of_range(mass, MASS_RANGE_KG):
        raise DataError(
            name,
            f"vehicle mass {mass:g} kg is outside the accepted range, "
            f"{MASS_RANGE_KG[0]:g} to {MASS_RANGE_KG[1]:g} kg",
        )

    t = np.asarray(combined.time_s, float)
    raw = np.asarray(combined.values, float)
    has_pre_impact = remove_pre_impact_bias and bool(np.any((t >= BIAS_WINDOW[0]) & (t < BIAS_WINDOW[1])))
    coefficients, pad = _filter_design(combined, raw.size, cfc, standard)
    outputs = _conditioned(
        t, raw, v0, coefficients, debias=has_pre_impact, pad=pad, detect=time_zero == "detect"
    )
    biased, filtered, shift, velocity, displacement, measured = jax.device_get(outputs)
    bias = float(np.mean(raw - biased)) if has_pre_impact else 0.0
    shift = float(shift)
    if not np.isfinite(shift):
        raise DataError(name, "time zero not found: |a| never exceeds 1 g")
    t = t - shift
    if not t[0] <= 0.0 < t[-1]:
        raise DataError(name, f"the record ({t[0]:g} to {t[-1]:g} s) does not contain t = 0")
    # Finite samples may still overflow here (the bias sum, the filter, the integrals): never
    # pass inf or NaN on as a metric.
    if not (math.isfinite(bias) and np.all(np.isfinite(filtered)) and np.all(np.isfinite(displacement))):
        raise DataError(
            name,
            f"curve {combined.channel}: the conditioned signal overflows (samples up to "
            f"{np.max(np.abs(raw)):g} {combined.unit}); check the channel's unit",
        )
    metrics = _as_numbers(measured)
    return Pulse(
        test_id=combined.test_id,
        channels=tuple(trace.channel for trace in traces),
        names=tuple(trace.name for trace in traces),
        sources=tuple(trace.source for trace in traces),
        vehicle_number=combined.vehicle_number,
        mass_kg=mass,
        impact_speed_mps=float(v0),
        sample_rate_hz=combined.sample_rate_hz,
        cfc=cfc,
        standard=standard,
        time_zero_s=shift,
        bias_mps2=bias,
        time_s=t,
        raw_accel_mps2=biased,
        accel_mps2=filtered,
        velocity_mps=velocity,
        displacement_m=displacement,
        metrics=metrics,
    )


@dataclass(frozen=True)
class BarrierForce:
    """Total barrier force F(t) (N, positive in compression): the sum of the barrier's
    load-cell channels (VEHNO = 0, unit N, axis X), each bias-removed, then CFC-filtered.

    Load cells record a signed force along the global X axis; which sign compression has is
    the lab's convention (in NHTSA's test 10146 compression is negative, the reaction on the
    vehicle). ``recorded_sign`` is the sign of the recorded sum over the impact, and
    ``force_n`` = ``recorded_sign`` × ΣFx, so that F ≥ 0 in compression whatever the lab
    chose; on the vehicle, F acts against its travel: m·a ≈ −F."""

    time_s: np.ndarray
    force_n: np.ndarray
    channels: tuple[int, ...]
    cfc: int | None
    recorded_sign: float

    @property
    def peak_force_n(self) -> float:
        """The largest compressive force (N)."""
        return float(np.max(self.force_n))

    @property
    def t_peak_s(self) -> float:
        """The time of the largest force (s)."""
        return float(self.time_s[np.argmax(self.force_n)])

    def impulse_ns(self, t_end_s: float | None = None, t_start_s: float = 0.0) -> float:
        """∫ F dt over a time span of the record, by the trapezoid rule.

        Args:
            t_end_s: the end (s, record time); default the end of the record.
            t_start_s: the start (s, record time).

        Returns:
            The impulse (N·s).
        """
        inside = (self.time_s >= t_start_s) & (self.time_s <= (np.inf if t_end_s is None else t_end_s))
        t, f = self.time_s[inside], self.force_n[inside]
        return float(np.sum(0.5 * np.diff(t) * (f[1:] + f[:-1])))


def barrier_traces(test: Test) -> list[Trace]:
    """The barrier's load-cell force records (vehicle 0, XG, with data), each cut to its valid
    part: what :func:`barrier_force` sums (read apart, e.g. in a thread while a pulse compiles).

    Args:
        test: the test.

    Returns:
        The force traces, in table order (empty for a test without load cells).

    Raises:
        DataError: a load cell's file cannot be read.
    """
    cells = [ch for ch in test.select(vehicle=0, axis="XG", available=True) if ch.sensor_type.upper() == "LC"]
    traces = [_valid_part(test.trace(ch.curve)) for ch in cells]
    return [trace for trace in traces if trace.quantity == "force"]


def barrier_force(
    test: Test, *, cfc: int | None = 60, standard: str = "j211", traces: Sequence[Trace] | None = None
) -> BarrierForce | None:
    """F(t) of a load-cell barrier test.

    Args:
        test: the test.
        cfc: the CFC class of the filter, or None for no filter.
        standard: ``"j211"`` or ``"iso6487"``.
        traces: its :func:`barrier_traces`, where already read.

    Returns:
        The :class:`BarrierForce`, or ``None`` when the test has no barrier force channels
        with data.

    Raises:
        DataError: load cells on different clocks, or records too short for the filter.
    """
    traces = barrier_traces(test) if traces is None else list(traces)
    if not traces:
        return None
    n = min(trace.time_s.size for trace in traces)
    t = traces[0].time_s[:n]
    for trace in traces:
        if not np.allclose(trace.time_s[:n], t, rtol=0, atol=1e-9):
            raise DataError(
                _name(trace),
                f"load cell curve {trace.channel} is not sampled on the clock of curve {traces[0].channel}",
            )
    # The bias of the sum is the sum of the biases: remove it once, from the total.
    total = np.sum([np.asarray(trace.values[:n], float) for trace in traces], axis=0)
    debias = bool(np.any((t >= BIAS_WINDOW[0]) & (t < BIAS_WINDOW[1])))
    coefficients, pad = _filter_design(traces[0], n, cfc, standard)
    _, filtered = jax.device_get(_debias_filter_program(t, total, coefficients, debias=debias, pad=pad))
    sign = -1.0 if np.sum(filtered[t >= 0.0]) < 0 else 1.0
    return BarrierForce(
        time_s=np.asarray(t, float),
        force_n=sign * filtered,
        channels=tuple(trace.channel for trace in traces),
        cfc=cfc,
        recorded_sign=sign,
    )


def force_crush(pulse: Pulse, barrier: BarrierForce) -> tuple[np.ndarray, np.ndarray]:
    """The measured force–crush curve F(x) over the contact (0 ≤ t ≤ t_end).

    Args:
        pulse: the vehicle's conditioned pulse.
        barrier: the barrier force of the same test, on the barrier's clock shifted by the
            pulse's time zero.

    Returns:
        (vehicle crush in m, barrier force in N) at the same times.
    """
    t_end = pulse.metrics["t_end"]
    t = barrier.time_s - pulse.time_zero_s
    inside = (t >= 0.0) & (t <= t_end)
    crush = np.interp(t[inside], pulse.time_s, pulse.displacement_m)
    return crush, barrier.force_n[inside]
