"""Model layer: the triangular pulse, §3.2.3, eqs. (3.119)–(3.129).

a = −P·t/(kT) for t ≤ kT and −P·(T − t)/(T(1 − k)) for kT < t ≤ T (3.119), with the peak at the
fraction 0 < k < 1 of the duration (the seed prints 0 < k < T) and P > 0 its deceleration;
velocity (3.120, 3.122) and crush (3.121, 3.123) by integration; |ΔV| = PT/2 (3.124).
The residual crush C = VT − PT²(2 − k)/6 is non-negative, i.e. the pulse is physical for a
barrier, only for ε ≤ (1 + k)/(2 − k) (half-sine and haversine: ε ≤ 1).
Pure JAX; sign convention in ``jaxcrash.models._protocol``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ._numerics import as_inexact, safe_sqrt
from ._protocol import Kinematics, extend_beyond_contact
from ._pulse import pulse_characteristics, pulse_pair_params

NAME = "triangular"
NEEDS_MASS = False
PARAM_UNITS = {"P": "m/s^2", "T": "s", "k_peak": "1"}


class Params(NamedTuple):
    """Peak deceleration P (m/s², positive), duration T (s), peak time as a fraction of T."""

    P: ArrayLike
    T: ArrayLike
    k_peak: ArrayLike


def _arrays(params: Params) -> tuple[jax.Array, jax.Array, jax.Array]:
    return jnp.asarray(params.P), jnp.asarray(params.T), jnp.asarray(params.k_peak)


def _contact(params: Params, v0: jax.Array) -> Callable[[jax.Array], Kinematics]:
    P, T, k = _arrays(params)

    def contact(tc: jax.Array) -> Kinematics:
        rising = tc <= k * T
        x_rise = v0 * tc - P * tc**3 / (6.0 * k * T)
        v_rise = v0 - P * tc**2 / (2.0 * k * T)
        a_rise = -P * tc / (k * T)
        x_fall = v0 * tc - P / (2.0 * (1.0 - k)) * (
            tc**2 - tc**3 / (3.0 * T) - k * T * tc + (k * T) ** 2 / 3.0
        )
        v_fall = v0 - P / (T * (1.0 - k)) * (T * tc - 0.5 * tc**2) + P * k * T / (2.0 * (1.0 - k))
        a_fall = -P * (T - tc) / (T * (1.0 - k))
        return (
            jnp.where(rising, x_rise, x_fall),
            jnp.where(rising, v_rise, v_fall),
            jnp.where(rising, a_rise, a_fall),
        )

    return contact


def response(params: Params, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None) -> Kinematics:
    """Crush, velocity and acceleration (3.119–3.123).

    Args:
        params: peak P, duration T and peak fraction k.
        t: times (s).
        v0: impact speed V (m/s).
        mass: not used.

    Returns:
        (x, v, a) at ``t``.
    """
    return extend_beyond_contact(_contact(params, jnp.asarray(v0)), t, params.T)


def speed_change(params: Params) -> jax.Array:
    """|ΔV| = PT/2 (3.124).

    Args:
        params: peak P, duration T and peak fraction k.

    Returns:
        The velocity change magnitude (m/s).
    """
    return 0.5 * jnp.asarray(params.P) * params.T


def characteristics(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """t_X in closed form from v(t_X) = 0 (3.120, 3.122), and the peak −P at kT (3.119).

    t_X = √(2kTV/P) on the rising edge, else T − √(2T(1−k)(PT/2 − V)/P).

    Args:
        params: peak P, duration T and peak fraction k.
        v0: impact speed V (m/s).
        mass: not used.

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``).
    """
    P, T, k = _arrays(params)
    v0 = jnp.asarray(v0)
    stops_while_rising = v0 <= 0.5 * P * k * T
    t_rise = safe_sqrt(2.0 * k * T * v0 / P)
    t_fall = T - safe_sqrt(2.0 * T * (1.0 - k) * (0.5 * P * T - v0) / P)
    return pulse_characteristics(
        _contact(params, v0),
        v0=v0,
        duration=T,
        speed_change=speed_change(params),
        t_dynamic_crush=jnp.where(stops_while_rising, t_rise, t_fall),
        peak_accel=-P,
        t_peak=k * T,
    )


def params_from_delta_v(delta_v: ArrayLike, duration: ArrayLike, k_peak: ArrayLike = 0.5) -> Params:
    """P = 2|ΔV|/T (3.124) for a velocity change ΔV (either sign) over duration T.

    Args:
        delta_v: velocity change ΔV (m/s).
        duration: pulse duration T (s).
        k_peak: peak time as a fraction of T.

    Returns:
        The Params, broadcast to one shape and the common floating dtype of the inputs.
    """
    delta_v, duration, k_peak = jnp.broadcast_arrays(*as_inexact(delta_v, duration, k_peak))
    return Params(P=2.0 * jnp.abs(delta_v) / duration, T=duration, k_peak=k_peak)


#: Duration and peak position of the representative barrier pulse.
BARRIER_T_S = 0.090
BARRIER_K_PEAK = 0.4


def barrier_params(*, v0: float, mass: float, restitution: float) -> Params:
    """A representative rigid-barrier pulse: ΔV = −V(1 + ε) over 90 ms, peak at 0.4·T (3.124).

    Args:
        v0: impact speed V (m/s).
        mass: not used.
        restitution: ε.

    Returns:
        The Params.
    """
    return params_from_delta_v(-v0 * (1.0 + restitution), BARRIER_T_S, BARRIER_K_PEAK)


#: Physical domain of each parameter, for the fitter's smooth reparametrisation.
BOUNDS = {"P": (0.0, math.inf), "T": (0.0, math.inf), "k_peak": (0.0, 1.0)}


def initial_params(
    measured: Mapping[str, ArrayLike], *, v0: ArrayLike, mass: ArrayLike | None = None
) -> Params:
    """A start for fitting: the triangle of the measured ΔV over the measured duration t_end (3.124).

    It peaks at the measured t_peak, k_peak kept inside [0.05, 0.95].

    Args:
        measured: the measured pulse's quantities (``delta_v``, ``t_end``, ``t_peak``).
        v0: not used.
        mass: not used.

    Returns:
        The Params.
    """
    k_peak = jnp.clip(jnp.asarray(measured["t_peak"]) / jnp.asarray(measured["t_end"]), 0.05, 0.95)
    return params_from_delta_v(measured["delta_v"], measured["t_end"], k_peak)


pair_params = pulse_pair_params(NAME, Params)
