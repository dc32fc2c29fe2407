"""Model layer: the haversine pulse, §3.2.2, eqs. (3.110)–(3.118).

a = −P·sin²(πt/T) on [0, T] (3.110, P > 0 the peak deceleration),
v = V − (P/4π)(2πt − T·sin(2πt/T)) (3.111), x = Vt − Pt²/4 − (PT²/8π²)(cos(2πt/T) − 1) (3.112),
|ΔV| = PT/2 (3.113). Pure JAX; sign convention in ``jaxcrash.models._protocol``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ._numerics import as_inexact, bracketed_root
from ._protocol import Kinematics, extend_beyond_contact
from ._pulse import pulse_characteristics, pulse_pair_params, stops_vehicle

NAME = "haversine"
NEEDS_MASS = False
PARAM_UNITS = {"P": "m/s^2", "T": "s"}


class Params(NamedTuple):
    """Peak deceleration P (m/s², positive) and pulse duration T (s)."""

    P: ArrayLike
    T: ArrayLike


def _contact(P: jax.Array, T: jax.Array, v0: jax.Array) -> Callable[[jax.Array], Kinematics]:
    def contact(tc: jax.Array) -> Kinematics:
        phase = 2.0 * jnp.pi * tc / T
        return (
            v0 * tc - P * tc**2 / 4.0 - P * T**2 / (8.0 * jnp.pi**2) * (jnp.cos(phase) - 1.0),
            v0 - P / (4.0 * jnp.pi) * (2.0 * jnp.pi * tc - T * jnp.sin(phase)),
            -P * jnp.sin(0.5 * phase) ** 2,
        )

    return contact


def response(params: Params, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None) -> Kinematics:
    """Crush, velocity and acceleration (3.110–3.112).

    Args:
        params: peak P and duration T.
        t: times (s).
        v0: impact speed V (m/s).
        mass: not used.

    Returns:
        (x, v, a) at ``t``.
    """
    T = jnp.asarray(params.T)
    return extend_beyond_contact(_contact(jnp.asarray(params.P), T, jnp.asarray(v0)), t, T)


def speed_change(params: Params) -> jax.Array:
    """|ΔV| = PT/2 (3.113).

    Args:
        params: peak P and duration T.

    Returns:
        The velocity change magnitude (m/s).
    """
    return 0.5 * jnp.asarray(params.P) * params.T


def _velocity_fraction(y: jax.Array, target: jax.Array) -> jax.Array:
    """y − sin(2πy)/(2π) − target: zero at y = t_X/T where target = 2V/(PT) (v = 0 in 3.111)."""
    return y - jnp.sin(2.0 * jnp.pi * y) / (2.0 * jnp.pi) - target


def characteristics(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """t_X solved from (3.111) with v = 0 (bounded, monotone on [0, T]); peak −P at T/2.

    Args:
        params: peak P and duration T.
        v0: impact speed V (m/s).
        mass: not used.

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``).
    """
    P, T, v0 = jnp.asarray(params.P), jnp.asarray(params.T), jnp.asarray(v0)
    dv = speed_change(params)
    target = jnp.where(stops_vehicle(dv, v0), v0 / dv, 0.5)
    y = bracketed_root(_velocity_fraction, jnp.zeros_like(target), jnp.ones_like(target), target)
    return pulse_characteristics(
        _contact(P, T, v0),
        v0=v0,
        duration=T,
        speed_change=dv,
        t_dynamic_crush=y * T,
        peak_accel=-P,
        t_peak=0.5 * T,
    )


def params_from_delta_v(delta_v: ArrayLike, duration: ArrayLike) -> Params:
    """P = 2|ΔV|/T (3.113) for a velocity change ΔV (either sign) over duration T.

    Args:
        delta_v: velocity change ΔV (m/s).
        duration: pulse duration T (s).

    Returns:
        The Params, in the common floating dtype of the inputs.
    """
    delta_v, duration = as_inexact(delta_v, duration)
    return Params(P=2.0 * jnp.abs(delta_v) / duration, T=duration)


#: Duration of the representative barrier pulse.
BARRIER_T_S = 0.090


def barrier_params(*, v0: float, mass: float, restitution: float) -> Params:
    """A representative rigid-barrier pulse: ΔV = −V(1 + ε) over 90 ms (3.113).

    Args:
        v0: impact speed V (m/s).
        mass: not used.
        restitution: ε.

    Returns:
        The Params.
    """
    return params_from_delta_v(-v0 * (1.0 + restitution), BARRIER_T_S)


#: Physical domain of each parameter, for the fitter's smooth reparametrisation.
BOUNDS = {"P": (0.0, math.inf), "T": (0.0, math.inf)}


def initial_params(
    measured: Mapping[str, ArrayLike], *, v0: ArrayLike, mass: ArrayLike | None = None
) -> Params:
    """A start for fitting: the pulse of the measured ΔV over the measured duration t_end (3.113).

    Args:
        measured: the measured pulse's quantities (``delta_v``, ``t_end``).
        v0: not used.
        mass: not used.

    Returns:
        The Params.
    """
    return params_from_delta_v(measured["delta_v"], measured["t_end"])


pair_params = pulse_pair_params(NAME, Params)
