"""Model layer: what the prescribed-pulse models (§3.2, §3.2.4) share.

A pulse model prescribes a(t) on [0, T]; crush and velocity follow by integration from
x(0) = 0, v(0) = V. Its characteristics follow from the contact solution and two closed forms
per shape: the time of dynamic crush t_X (v(t_X) = 0) and the peak. Where the pulse is too weak
to stop the vehicle (|ΔV| < V, so ε < 0) there is no dynamic crush: t_X, X, C and t_C are NaN.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from ._protocol import Kinematics, assemble_characteristics


def stops_vehicle(speed_change: jax.Array, v0: jax.Array) -> jax.Array:
    """Whether a pulse of velocity change magnitude |ΔV| brings the vehicle to rest (|ΔV| ≥ V).

    Args:
        speed_change: |ΔV| (m/s).
        v0: impact speed V (m/s).

    Returns:
        A boolean array.
    """
    return speed_change >= v0


def pulse_characteristics(
    contact: Callable[[jax.Array], Kinematics],
    *,
    v0: jax.Array,
    duration: jax.Array,
    speed_change: jax.Array,
    t_dynamic_crush: jax.Array,
    peak_accel: jax.Array,
    t_peak: jax.Array,
) -> dict[str, jax.Array]:
    """Characteristics of a pulse of duration T and velocity change magnitude |ΔV| = speed_change.

    Args:
        contact: (x, v, a) of the in-contact solution at times 0 ≤ tc ≤ T.
        v0: impact speed V (m/s).
        duration: pulse duration T (s).
        speed_change: |ΔV| (m/s).
        t_dynamic_crush: t_X (s), where the pulse stops the vehicle.
        peak_accel: the extreme (negative) acceleration (m/s²).
        t_peak: its time (s).

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``), with ε = |ΔV|/V − 1; t_X, X, C
        and t_C NaN where the pulse does not stop the vehicle.
    """
    stops = stops_vehicle(speed_change, v0)
    t_x = jnp.where(stops, t_dynamic_crush, duration)
    crush, _, _ = contact(t_x)
    residual, _, _ = contact(duration)
    undefined = jnp.where(stops, 0.0, jnp.nan)
    return assemble_characteristics(
        v0=v0,
        t_dynamic_crush=t_x + undefined,
        dynamic_crush=crush + undefined,
        t_end=duration,
        residual_crush=residual + undefined,
        restitution=speed_change / v0 - 1.0,
        peak_accel=peak_accel,
        t_peak=t_peak,
    )
