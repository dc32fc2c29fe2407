"""Signal layer, pulse metrics: the quantities the models are judged by, measured on a sampled
acceleration pulse a(t) of a vehicle that meets the obstacle at t = 0 with speed v0.

Pure JAX on arrays (jit-able, vmap-able over pulses, differentiable where the quantity is),
with the sign convention of ``jaxcrash.models`` (``_protocol``): v0 > 0 along the direction of
travel, a < 0 while the vehicle is decelerated, so a longitudinal accelerometer of a frontal
test (NHTSA XG, forward positive) is used as recorded. SI units in and out (s, m, m/s, m/s²).

Definitions (MODELS.md §3.1 and the Euro NCAP OLC protocol):

- v(t) = v0 + ∫₀ᵗ a, x(t) = ∫₀ᵗ v (trapezoid rule; v(0) = v0 and x(0) = 0 at t = 0 even when
  t = 0 falls between samples).
- t_X: first time after 0 at which v = 0 (dynamic crush); X = x(t_X). Undefined (NaN) for a
  vehicle at rest before the impact (v0 = 0, a struck vehicle) and one the pulse never stops.
- t_end: end of the pulse, the time of the velocity minimum (v then reaches its rebound
  value and the vehicle leaves; for a pulse that speeds the vehicle up along its axis, a
  struck vehicle pushed forward, the velocity maximum); rebound velocity v(t_end) ≤ 0 for a
  vehicle that stopped; ΔV = v(t_end) − v0;
  ε = −v(t_end)/v0; residual crush C = x(t_end).  When the velocity minimum falls on the last
  sample the record ends before the pulse does: ``pulse_complete`` is False and C and ε are NaN
  (they would be under-estimates).
- t_C = X/v0, the time centroid of the area under a(t) on [0, t_X] (MODELS.md); the ratio
  t_C/t_X decides whether a Kelvin model fits (< 2/π).
- peak: the most negative acceleration on [0, t_end] (the most positive for a pulse that
  speeds the vehicle up) and its time.
- mean acceleration: ΔV/t_end.
- OLC (occupant load criterion, Euro NCAP): a virtual occupant moves on at v0 until it has
  moved 65 mm relative to the vehicle (t1), then decelerates uniformly so that it has moved a
  further 235 mm when its velocity meets the vehicle's (t2); OLC = (v0 − v(t2))/(t2 − t1),
  reported positive; undefined for a vehicle at rest before the impact.

Quantities not reached by the record (no zero crossing of v, occupant never travels 300 mm)
are NaN rather than an exception, so a batch of pulses stays one array computation: nothing
here checks values, and a vmapped batch gives each member what a single call gives it. The
rules a pulse's quantities must obey are :func:`jaxcrash.signal.plausibility.violations`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ..models._numerics import as_inexact, safe_divide
from .filters import cumulative_integral

Array = jax.Array

#: OLC free-flight and restraint distances, m (Euro NCAP).
OLC_FREE_FLIGHT = 0.065
OLC_RESTRAINT = 0.235

#: Keys of :func:`pulse_metrics` and their units.
METRIC_UNITS: dict[str, str] = {
    "peak_accel": "m/s^2",
    "t_peak": "s",
    "t_dynamic_crush": "s",
    "dynamic_crush": "m",
    "t_end": "s",
    "rebound_velocity": "m/s",
    "delta_v": "m/s",
    "delta_v_record_end": "m/s",
    "restitution": "1",
    "residual_crush": "m",
    "centroid_time": "s",
    "centroid_ratio": "1",
    "mean_accel": "m/s^2",
    "olc": "m/s^2",
    "t_olc_free_flight": "s",
    "t_olc_end": "s",
    "pulse_complete": "bool",
}


def _value_at(time: Array, t: Array, y: Array) -> Array:
    """y at ``time`` by linear interpolation; NaN time stays NaN."""
    return jnp.where(jnp.isnan(time), jnp.nan, jnp.interp(jnp.nan_to_num(time), t, y))


def _first_reach(t: Array, y: Array, level: ArrayLike, allowed: Array, *, falling: bool) -> Array:
    """Time at which y first reaches ``level`` among the ``allowed`` samples (falling: y ≤ level,
    otherwise y ≥ level), interpolated linearly from the preceding sample; NaN if never."""
    level = jnp.asarray(level)
    hit = ((y <= level) if falling else (y >= level)) & allowed
    # The first hit as a minimum of indices: one plain reduction, which XLA vectorises (argmax
    # and any are two, the first over (value, index) pairs); 0 where nothing hits, as argmax.
    n = hit.shape[-1]
    first = jnp.min(jnp.where(hit, jnp.arange(n, dtype=jnp.int32), n))
    found = first < n
    i = jnp.where(found, first, 0)
    before = jnp.maximum(i - 1, 0)
    fraction = jnp.clip(safe_divide(level - y[before], y[i] - y[before]), 0.0, 1.0)
    fraction = jnp.where(i == before, 1.0, fraction)
    time = t[before] + fraction * (t[i] - t[before])
    return jnp.where(found, time, jnp.nan)


def kinematics(t: ArrayLike, a: ArrayLike, *, v0: ArrayLike) -> tuple[Array, Array]:
    """(v, x) of the pulse: v = v0 + ∫₀ᵗ a and x = ∫₀ᵗ v, anchored at t = 0.

    Args:
        t: increasing times (s), containing t = 0.
        a: acceleration (m/s²).
        v0: impact speed (m/s).

    Returns:
        (v in m/s, x in m) at ``t``, with v(0) = v0 and x(0) = 0.
    """
    t, a, v0 = as_inexact(t, a, v0)
    raw_v = cumulative_integral(t, a)
    v = v0 + raw_v - jnp.interp(0.0, t, raw_v)
    raw_x = cumulative_integral(t, v)
    return v, raw_x - jnp.interp(0.0, t, raw_x)


def olc(t: ArrayLike, v: ArrayLike, x: ArrayLike, *, v0: ArrayLike) -> tuple[Array, Array, Array]:
    """Euro NCAP occupant load criterion of a vehicle velocity v(t) and displacement x(t).

    Args:
        t: increasing times (s).
        v: vehicle velocity (m/s), from :func:`kinematics`.
        x: vehicle displacement (m), from :func:`kinematics`.
        v0: impact speed (m/s).

    Returns:
        (OLC in m/s², positive; t1, end of free flight; t2, end of the restraint phase), NaN
        where the record ends first.
    """
    t, v, x, v0 = as_inexact(t, v, x, v0)
    after_zero = t >= 0.0
    # Occupant displacement relative to the vehicle in free flight: v0·t − x(t).
    t1 = _first_reach(t, v0 * t - x, OLC_FREE_FLIGHT, after_zero, falling=False)
    x1 = _value_at(t1, t, x)
    # With uniform deceleration from v0 at t1 to v(t2) at t2, the occupant travels
    # (t2 − t1)(v0 + v(t2))/2 while the vehicle travels x(t2) − x(t1).
    relative = (t - t1) * (v0 + v) / 2.0 - (x - x1)
    later = after_zero & (t > jnp.nan_to_num(t1, nan=jnp.inf))
    t2 = _first_reach(t, relative, OLC_RESTRAINT, later, falling=False)
    value = safe_divide(v0 - _value_at(t2, t, v), t2 - t1)
    return jnp.where(jnp.isnan(t2), jnp.nan, value), t1, t2


def pulse_metrics(
    t: ArrayLike, a: ArrayLike, *, v0: ArrayLike, kinematics_: tuple[Array, Array] | None = None
) -> dict[str, Array]:
    """The pulse quantities of :data:`METRIC_UNITS` (see the module docstring for the definitions).

    1-D inputs; ``jax.vmap`` for batches.

    Args:
        t: increasing times (s), containing t = 0.
        a: acceleration (m/s²).
        v0: impact speed (m/s, > 0; 0 for a vehicle at rest before the impact).
        kinematics_: (v, x) from :func:`kinematics` when the caller has them already.

    Returns:
        One array per key of :data:`METRIC_UNITS`.
    """
    t, a, v0 = as_inexact(t, a, v0)
    v, x = kinematics(t, a, v0=v0) if kinematics_ is None else kinematics_
    after_zero = t >= 0.0
    # The pulse's direction: −1 where it slows the vehicle down (a barrier, a striking
    # vehicle), +1 where it speeds it up along its axis (a struck vehicle pushed forward).
    direction = jnp.where(v[-1] - v0 > 0.0, 1.0, -1.0)

    # Dynamic crush needs a moving vehicle that the pulse brings to rest.
    t_x = jnp.where(v0 > 0.0, _first_reach(t, v, jnp.zeros_like(v0), after_zero, falling=True), jnp.nan)
    crush = _value_at(t_x, t, x)

    i_end = jnp.argmax(jnp.where(after_zero, direction * (v - v0), -jnp.inf))
    t_end, v_end = t[i_end], v[i_end]
    complete = (i_end < t.shape[0] - 1) & ~jnp.isnan(t_x)

    in_pulse = after_zero & (t <= t_end)
    i_peak = jnp.argmax(jnp.where(in_pulse, direction * a, -jnp.inf))
    delta_v = v_end - v0
    centroid = crush / v0
    olc_value, t1, t2 = (jnp.where(v0 > 0.0, value, jnp.nan) for value in olc(t, v, x, v0=v0))
    return {
        "peak_accel": a[i_peak],
        "t_peak": t[i_peak],
        "t_dynamic_crush": t_x,
        "dynamic_crush": crush,
        "t_end": t_end,
        "rebound_velocity": v_end,
        "delta_v": delta_v,
        "delta_v_record_end": v[-1] - v0,
        "restitution": jnp.where(complete, -v_end / v0, jnp.nan),
        "residual_crush": jnp.where(complete, x[i_end], jnp.nan),
        "centroid_time": centroid,
        "centroid_ratio": centroid / t_x,
        "mean_accel": safe_divide(delta_v, t_end),
        "olc": olc_value,
        "t_olc_free_flight": t1,
        "t_olc_end": t2,
        "pulse_complete": complete,
    }


def detect_time_zero(t: ArrayLike, a: ArrayLike, threshold: ArrayLike) -> Array:
    """Time-zero detection, for records whose t = 0 is not first contact.

    The last time before |a| first exceeds ``threshold`` at which |a| was still below half of
    it, i.e. the foot of the rising pulse. NHTSA records define t = 0 as first contact;
    jaxcrash uses the record's t = 0 unless the user asks for detection.

    Args:
        t: increasing times (s).
        a: acceleration (m/s², filtered).
        threshold: the level (m/s²) that marks the pulse.

    Returns:
        The detected time zero (s), NaN if |a| never exceeds the threshold.
    """
    t, a, threshold = as_inexact(t, a, threshold)
    magnitude = jnp.abs(a)
    above = magnitude > threshold
    first_above = jnp.argmax(above)
    quiet = (magnitude < threshold / 2) & (jnp.arange(t.shape[0]) < first_above)
    # The last quiet sample before the first exceedance (index 0 if there is none).
    foot = jnp.max(jnp.where(quiet, jnp.arange(t.shape[0]), 0))
    return jnp.where(jnp.any(above), t[foot], jnp.nan)
