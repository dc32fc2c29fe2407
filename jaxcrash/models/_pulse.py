"""Model layer: what the prescribed-pulse models (§3.2, §3.2.4) share.

A pulse model prescribes a(t) on [0, T]; crush and velocity follow by integration from
x(0) = 0, v(0) = V. Its characteristics follow from the contact solution and two closed forms
per shape: the time of dynamic crush t_X (v(t_X) = 0) and the peak. Where the pulse is too weak
to stop the vehicle (|ΔV| < V, so ε < 0) there is no dynamic crush: t_X, X, C and t_C are NaN.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ._errors import ModelError, ModelKind
from ._protocol import Kinematics, assemble_characteristics

#: Relative tolerance of the pair conditions (a common T, m_a·P_a = m_b·P_b).
PAIR_TOLERANCE = 1e-9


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


def pair_peak(
    name: str,
    shared: dict[str, tuple[ArrayLike, ArrayLike]],
    peak_a: ArrayLike,
    peak_b: ArrayLike,
    *,
    mass_a: ArrayLike,
    mass_b: ArrayLike,
) -> jax.Array:
    """The peak P_a + P_b of the relative pulse α̈ = a_a − a_b of a two-vehicle impact (the
    derivations around 3.89–3.97): each vehicle's pulse has the same shape and duration, and
    action equals reaction, m_a·P_a = m_b·P_b.

    Args:
        name: the model's name, for the message.
        shared: each shape parameter both pulses must share (T, k_peak), as (vehicle A's,
            vehicle B's).
        peak_a: vehicle A's peak deceleration P_a (m/s², positive).
        peak_b: vehicle B's peak P_b (m/s², positive).
        mass_a: vehicle A's mass (kg).
        mass_b: vehicle B's mass (kg).

    Returns:
        P_a + P_b; NaN under tracing where the two pulses break a condition.

    Raises:
        ModelError: with concrete numbers, a condition broken (``ModelKind.INCONSISTENT_PAIR``).
    """
    force_a, force_b = jnp.asarray(mass_a) * jnp.asarray(peak_a), jnp.asarray(mass_b) * jnp.asarray(peak_b)
    consistent = pair_consistent(name, shared, forces=(force_a, force_b))
    return jnp.where(consistent, jnp.asarray(peak_a) + jnp.asarray(peak_b), jnp.nan)


def pair_consistent(
    name: str,
    shared: dict[str, tuple[ArrayLike, ArrayLike]],
    *,
    forces: tuple[ArrayLike, ArrayLike] | None = None,
) -> jax.Array:
    """Whether two vehicles' pulses agree on the parameters they must share and, given their
    peak forces, on action = reaction (m_a·P_a = m_b·P_b), to :data:`PAIR_TOLERANCE`.

    Args:
        name: the model's name, for the message.
        shared: each parameter both pulses must share, as (vehicle A's, vehicle B's).
        forces: the two peak forces m_a·P_a and m_b·P_b (N), or None where the pulses carry
            no amplitude of their own.

    Returns:
        A boolean scalar (traced: the caller turns a broken pair into NaN).

    Raises:
        ModelError: with concrete numbers, a condition broken (``ModelKind.INCONSISTENT_PAIR``).
    """

    def close(u: jax.Array, w: jax.Array) -> jax.Array:
        return jnp.abs(u - w) <= PAIR_TOLERANCE * jnp.maximum(jnp.abs(u), jnp.abs(w))

    checks = {key: close(jnp.asarray(a), jnp.asarray(b)) for key, (a, b) in shared.items()}
    if forces is not None:
        checks["momentum"] = close(jnp.asarray(forces[0]), jnp.asarray(forces[1]))
    if not any(isinstance(flag, jax.core.Tracer) for flag in checks.values()):
        broken = [key for key, flag in checks.items() if not bool(jnp.all(flag))]
        if broken:
            detail = ", ".join(
                "m_a·P_a ≠ m_b·P_b (action = reaction)" if key == "momentum" else f"{key}_a ≠ {key}_b"
                for key in broken
            )
            must = "have m_a·P_a = m_b·P_b" if forces is not None else "be one pulse"
            raise ModelError(
                f"{name} pair: the two vehicles' pulses must share their shape and duration and {must}; "
                f"here {detail}",
                ModelKind.INCONSISTENT_PAIR,
            )
    return jnp.all(jnp.stack([jnp.all(flag) for flag in checks.values()]))


def pulse_pair_params(name: str, params_class: Any) -> Callable[..., Any]:
    """The ``pair_params`` of a prescribed-pulse model whose ``Params`` are the peak P and the
    shape parameters (T, k_peak, …): :func:`pair_peak` with every field but P shared.

    Args:
        name: the model's name, for messages.
        params_class: the model's ``Params``.

    Returns:
        ``pair_params(params_a, params_b, *, mass_a, mass_b, closing_speed)``.
    """
    shape = [field for field in params_class._fields if field != "P"]

    def pair_params(
        params_a: Any, params_b: Any, *, mass_a: ArrayLike, mass_b: ArrayLike, closing_speed: ArrayLike
    ) -> Any:
        """Each vehicle's pulse of one shape and duration, with m_A·P_A = m_B·P_B (action =
        reaction; the derivations around 3.89–3.97): the relative motion is the pulse P_A + P_B
        of that shape at the closing speed.

        Args:
            params_a: vehicle A's parameters.
            params_b: vehicle B's parameters.
            mass_a: vehicle A's mass (kg).
            mass_b: vehicle B's mass (kg).
            closing_speed: the closing speed V_R = V_A − V_B (m/s).

        Raises:
            ModelError: concrete pulses of different shapes or durations, or peaks that break
                momentum (``ModelKind.INCONSISTENT_PAIR``; traced, the peak is NaN).

        Returns:
            The Params of the barrier element the relative motion α = x_A − x_B follows, met by
            the effective mass m_c (3.17) at V_R.
        """
        shared = {field: (getattr(params_a, field), getattr(params_b, field)) for field in shape}
        peak = pair_peak(name, shared, params_a.P, params_b.P, mass_a=mass_a, mass_b=mass_b)
        return params_class(P=peak, **{field: jnp.asarray(getattr(params_a, field)) for field in shape})

    return pair_params
