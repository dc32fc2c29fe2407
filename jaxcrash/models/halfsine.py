"""Model layer: the half-sine pulse, §3.2.1, eqs. (3.86)–(3.108).

a = −P·sin(πt/T) on [0, T] (3.86, with P > 0 the peak deceleration; the seed writes P signed),
v = V − (PT/π)(1 − cos(πt/T)) (3.87), x = Vt − (PT/π)(t − (T/π)·sin(πt/T)) (3.88),
|ΔV| = 2PT/π (3.98). Pure JAX; sign convention in ``jaxcrash.models._protocol``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ._numerics import as_inexact
from ._protocol import Kinematics, extend_beyond_contact
from ._pulse import pulse_characteristics, pulse_pair_params, stops_vehicle

NAME = "halfsine"
NEEDS_MASS = False
PARAM_UNITS = {"P": "m/s^2", "T": "s"}


class Params(NamedTuple):
    """Peak deceleration P (m/s², positive) and pulse duration T (s)."""

    P: ArrayLike
    T: ArrayLike


def _contact(P: jax.Array, T: jax.Array, v0: jax.Array) -> Callable[[jax.Array], Kinematics]:
    def contact(tc: jax.Array) -> Kinematics:
        phase = jnp.pi * tc / T
        return (
            v0 * tc - P * T / jnp.pi * (tc - T / jnp.pi * jnp.sin(phase)),
            v0 - P * T / jnp.pi * (1.0 - jnp.cos(phase)),
            -P * jnp.sin(phase),
        )

    return contact


def response(params: Params, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None) -> Kinematics:
    """Crush, velocity and acceleration (3.86–3.88).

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
    """|ΔV| = 2PT/π (3.98).

    Args:
        params: peak P and duration T.

    Returns:
        The velocity change magnitude (m/s).
    """
    return 2.0 * jnp.asarray(params.P) * params.T / jnp.pi


def characteristics(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """t_X from cos(πt_X/T) = 1 − πV/(PT) (v(t_X) = 0 in 3.87); peak −P at T/2.

    Args:
        params: peak P and duration T.
        v0: impact speed V (m/s).
        mass: not used.

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``).
    """
    P, T, v0 = jnp.asarray(params.P), jnp.asarray(params.T), jnp.asarray(v0)
    dv = speed_change(params)
    cosine = 1.0 - jnp.pi * v0 / (P * T)
    # cosine = −1 is a stop exactly at T (ε = 0), where t_X has an infinite slope: keep T there.
    inside = stops_vehicle(dv, v0) & (cosine > -1.0)
    t_x = jnp.where(inside, T / jnp.pi * jnp.arccos(jnp.where(inside, cosine, 0.0)), T)
    return pulse_characteristics(
        _contact(P, T, v0),
        v0=v0,
        duration=T,
        speed_change=dv,
        t_dynamic_crush=t_x,
        peak_accel=-P,
        t_peak=0.5 * T,
    )


def params_from_delta_v(delta_v: ArrayLike, duration: ArrayLike) -> Params:
    """P = π|ΔV|/(2T) (3.98) for a velocity change ΔV (either sign) over duration T.

    Args:
        delta_v: velocity change ΔV (m/s).
        duration: pulse duration T (s).

    Returns:
        The Params, in the common floating dtype of the inputs.
    """
    delta_v, duration = as_inexact(delta_v, duration)
    return Params(P=jnp.pi * jnp.abs(delta_v) / (2.0 * duration), T=duration)


#: Duration of the representative barrier pulse.
BARRIER_T_S = 0.080


def barrier_params(*, v0: float, mass: float, restitution: float) -> Params:
    """A representative rigid-barrier pulse: ΔV = −V(1 + ε) over 80 ms (3.98).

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
    """A start for fitting: the pulse of the measured ΔV over the measured duration t_end (3.98).

    Args:
        measured: the measured pulse's quantities (``delta_v``, ``t_end``).
        v0: not used.
        mass: not used.

    Returns:
        The Params.
    """
    return params_from_delta_v(measured["delta_v"], measured["t_end"])


pair_params = pulse_pair_params(NAME, Params)
