"""Model layer: Macmillan's power-curve pulse, §3.2.4, eqs. (3.130)–(3.149).

With τ = t/T, a = −(c·V/T)·τ(1 − τ)^β and c = (1 + ε)(β + 1)(β + 2) (3.130), for
1 ≤ β < 2/ε − 1 (the upper bound keeps C > 0); velocity (3.133), crush (3.134), residual crush
(3.135) and peak (3.143) in closed form, t_X by a bounded root solve of v(t_X) = 0.
The vehicle constants (structural index β0, crushing modulus K, impact resistance factor K_r,
3.136–3.142) describe the same pulse for a given mass and speed: :func:`to_constants`,
:func:`from_constants`. Pure JAX; sign convention in ``jaxcrash.models._protocol``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ._errors import ModelError, ModelKind
from ._numerics import as_inexact, bracketed_root, safe_power
from ._protocol import Kinematics, assemble_characteristics, extend_beyond_contact
from ._pulse import pair_consistent

NAME = "macmillan"
NEEDS_MASS = False
PARAM_UNITS = {"beta": "1", "T": "s", "eps": "1"}


class Params(NamedTuple):
    """Shape exponent β (≥ 1), pulse duration T (s), restitution ε (0 < ε < 1)."""

    beta: ArrayLike
    T: ArrayLike
    eps: ArrayLike


class Constants(NamedTuple):
    """Vehicle constants: structural index β0 (3.136), crushing modulus K in N/m (3.139),
    impact resistance factor K_r in N (3.142)."""

    beta0: ArrayLike
    K: ArrayLike
    K_r: ArrayLike


def _arrays(params: Params) -> tuple[jax.Array, jax.Array, jax.Array]:
    return jnp.asarray(params.beta), jnp.asarray(params.T), jnp.asarray(params.eps)


def shape_factor(params: Params) -> jax.Array:
    """c = (1 + ε)(β + 1)(β + 2) (3.130).

    Args:
        params: β, T and ε.

    Returns:
        The shape factor c.
    """
    beta, _, eps = _arrays(params)
    return (1.0 + eps) * (beta + 1.0) * (beta + 2.0)


def _velocity_fraction(tau: jax.Array, beta: jax.Array, eps: jax.Array) -> jax.Array:
    """v/V (3.133)."""
    return (1.0 + eps) * (1.0 + (beta + 1.0) * tau) * safe_power(1.0 - tau, beta + 1.0) - eps


def _contact(params: Params, v0: jax.Array) -> Callable[[jax.Array], Kinematics]:
    beta, T, eps = _arrays(params)
    c = shape_factor(params)

    def contact(tc: jax.Array) -> Kinematics:
        tau = tc / T
        rest = 1.0 - tau
        crush = (1.0 + eps) * (2.0 - (2.0 + (beta + 1.0) * tau) * safe_power(rest, beta + 2.0)) / (beta + 3.0)
        return (
            v0 * T * (crush - eps * tau),  # (3.134)
            v0 * _velocity_fraction(tau, beta, eps),  # (3.133)
            -c * v0 / T * tau * safe_power(rest, beta),  # (3.130)
        )

    return contact


def response(params: Params, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None) -> Kinematics:
    """Crush, velocity and acceleration (3.130, 3.133, 3.134).

    Args:
        params: β, T and ε.
        t: times (s).
        v0: impact speed V (m/s).
        mass: not used.

    Returns:
        (x, v, a) at ``t``.
    """
    return extend_beyond_contact(_contact(params, jnp.asarray(v0)), t, params.T)


def peak_magnitude(params: Params, v0: ArrayLike) -> jax.Array:
    """|a|max = (1 + ε)(β + 2)·V·β^β/(T(β + 1)^β), at t_m = T/(β + 1) (3.143).

    Args:
        params: β, T and ε.
        v0: impact speed V (m/s).

    Returns:
        The peak deceleration magnitude (m/s²).
    """
    beta, T, eps = _arrays(params)
    return (1.0 + eps) * (beta + 2.0) * v0 * beta**beta / (T * (beta + 1.0) ** beta)


def characteristics(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """C (3.135) and the peak (3.143) in closed form; t_X from v(t_X) = 0 (3.133), solved on [0, T].

    Args:
        params: β, T and ε.
        v0: impact speed V (m/s).
        mass: not used.

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``).
    """
    v0 = jnp.asarray(v0)
    beta, T, eps = jnp.broadcast_arrays(*_arrays(params))
    tau_x = bracketed_root(_velocity_fraction, jnp.zeros_like(T), jnp.ones_like(T), beta, eps)
    t_x = tau_x * T
    crush, _, _ = _contact(params, v0)(t_x)
    return assemble_characteristics(
        v0=v0,
        t_dynamic_crush=t_x,
        dynamic_crush=crush,
        t_end=T,
        residual_crush=v0 * T * (2.0 * (1.0 + eps) / (beta + 3.0) - eps),
        restitution=eps,
        peak_accel=-peak_magnitude(params, v0),
        t_peak=T / (beta + 1.0),
    )


def to_constants(params: Params, *, v0: ArrayLike, mass: ArrayLike) -> Constants:
    """β0 from β = β0 − (β0 − 1)ε (3.136), K = m·c/T² (3.139), K_r = mV(1+ε)/(T·ln(1/ε)) (3.142).

    Args:
        params: β, T and ε.
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg).

    Returns:
        The vehicle constants (β0, K in N/m, K_r in N).
    """
    beta, T, eps = _arrays(params)
    mass = jnp.asarray(mass)
    return Constants(
        beta0=(beta - eps) / (1.0 - eps),
        K=mass * shape_factor(params) / T**2,
        K_r=mass * v0 * (1.0 + eps) / (T * jnp.log(1.0 / eps)),
    )


def _structural_index(beta0: jax.Array, eps: jax.Array) -> jax.Array:
    return beta0 - (beta0 - 1.0) * eps  # (3.136)


def from_constants(
    constants: Constants, *, v0: ArrayLike, mass: ArrayLike, beta: ArrayLike | None = None
) -> Params:
    """The pulse (β, T, ε) of a vehicle with the given constants at mass m and speed V.

    T = mV(1+ε)/(K_r ln(1/ε)) (3.142) and K·T² = m(1+ε)(β+1)(β+2) (3.139) give one equation in
    ε, increasing in ε on (0, 1), solved on log ε. β = β0 − (β0 − 1)ε (3.136), unless ``beta``
    is given, which holds β fixed and ignores ``constants.beta0``.

    Args:
        constants: β0, K (N/m) and K_r (N).
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg).
        beta: a fixed shape exponent β in place of β(ε) from β0.

    Returns:
        The Params.
    """
    beta0, K, K_r = (jnp.asarray(value) for value in constants)
    fixed = beta is not None
    beta_or_beta0 = jnp.asarray(beta if fixed else beta0)

    def index(eps: jax.Array, beta_or_beta0: jax.Array) -> jax.Array:
        return beta_or_beta0 + 0.0 * eps if fixed else _structural_index(beta_or_beta0, eps)

    def balance(
        log_eps: jax.Array,
        beta_or_beta0: jax.Array,
        K: jax.Array,
        K_r: jax.Array,
        v0: jax.Array,
        mass: jax.Array,
    ) -> jax.Array:
        eps = jnp.exp(log_eps)
        b = index(eps, beta_or_beta0)
        return (
            jnp.log(K * mass * v0**2 * (1.0 + eps))
            - 2.0 * jnp.log(K_r * -log_eps)
            - jnp.log((b + 1.0) * (b + 2.0))
        )

    args = jnp.broadcast_arrays(*as_inexact(beta_or_beta0, K, K_r, v0, mass))
    log_eps = bracketed_root(balance, jnp.full_like(args[0], -30.0), jnp.full_like(args[0], -1e-6), *args)
    eps = jnp.exp(log_eps)
    return Params(beta=index(eps, beta_or_beta0), T=mass * v0 * (1.0 + eps) / (K_r * -log_eps), eps=eps)


def average_force(params: Params, *, v0: ArrayLike, mass: ArrayLike) -> jax.Array:
    """F_av = mV(1 + ε)/T (3.140).

    Args:
        params: β, T and ε.
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg).

    Returns:
        The average force (N).
    """
    _, T, eps = _arrays(params)
    return jnp.asarray(mass) * v0 * (1.0 + eps) / T


def peak_force(params: Params, *, v0: ArrayLike, mass: ArrayLike) -> jax.Array:
    """F_max = m·|a|max (3.143, 3.147).

    Args:
        params: β, T and ε.
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg).

    Returns:
        The peak force (N).
    """
    return jnp.asarray(mass) * peak_magnitude(params, v0)


#: Duration and structural index β0 ≈ 2 of the representative barrier pulse.
BARRIER_T_S = 0.080
BARRIER_BETA0 = 2.0


def barrier_params(*, v0: float, mass: float, restitution: float) -> Params:
    """A representative rigid-barrier pulse of restitution ε over 80 ms, β = β0 − (β0 − 1)ε (3.136).

    Args:
        v0: impact speed (m/s), not used.
        mass: not used.
        restitution: ε.

    Returns:
        The Params.
    """
    beta = BARRIER_BETA0 - (BARRIER_BETA0 - 1.0) * restitution
    return Params(beta=beta, T=BARRIER_T_S, eps=restitution)


def pair_params(
    params_a: Params | Constants,
    params_b: Params | Constants,
    *,
    mass_a: ArrayLike,
    mass_b: ArrayLike,
    closing_speed: ArrayLike,
) -> Params:
    """The pulse of the relative motion α = x_A − x_B of a two-vehicle impact, met by the
    effective mass m_c (3.17) at V_R.

    Given each vehicle's constants (β0, K, K_r), the two-vehicle system (3.144)–(3.148):
    :func:`jaxcrash.models.macmillan_pair.pair_pulse`. Given two pulses, they must be one
    (β, T, ε): a Macmillan pulse carries no amplitude of its own, so each vehicle's follows from
    V_R and the masses (the pulse at g_A·V_R and g_B·V_R, each vehicle's speed relative to the
    centre of mass), and momentum holds by construction.

    Args:
        params_a: vehicle A's :class:`Constants` or :class:`Params`.
        params_b: vehicle B's, of the same kind.
        mass_a: vehicle A's mass (kg).
        mass_b: vehicle B's mass (kg).
        closing_speed: V_R (m/s).

    Returns:
        The relative motion's Params (β_c, T_c, ε_c).

    Raises:
        ModelError: constants for one vehicle and a pulse for the other, or concrete pulses that
            differ (``ModelKind.INCONSISTENT_PAIR``; traced, the pulse is NaN).
    """
    from . import macmillan_pair  # builds on this module's Constants and Params

    if isinstance(params_a, Constants) and isinstance(params_b, Constants):
        return macmillan_pair.pair_pulse(
            params_a, params_b, mass_a=mass_a, mass_b=mass_b, closing_speed=closing_speed
        )
    if isinstance(params_a, Constants) or isinstance(params_b, Constants):
        raise ModelError(
            "macmillan pair: give both vehicles' constants (β0, K, K_r) or both pulses (β, T, ε), "
            "not one of each",
            ModelKind.INCONSISTENT_PAIR,
        )
    shared = {field: (getattr(params_a, field), getattr(params_b, field)) for field in Params._fields}
    consistent = pair_consistent(NAME, shared)
    return Params(*(jnp.where(consistent, jnp.asarray(value), jnp.nan) for value in params_a))


#: Physical domain of each parameter, for the fitter's smooth reparametrisation (the upper
#: bound β < 2/ε − 1 is not imposed: beyond it C < 0, still a valid pulse shape).
BOUNDS = {"beta": (1.0, math.inf), "T": (0.0, math.inf), "eps": (0.0, 1.0)}


#: How far above its bound β = 1 a start is kept: a start on the bound of the open domain
#: (1, ∞) has no reparametrised value (log 0), and the fitter refuses it.
START_BETA_MARGIN = 0.01


def initial_params(
    measured: Mapping[str, ArrayLike], *, v0: ArrayLike, mass: ArrayLike | None = None
) -> Params:
    """A start for fitting from the measured restitution ε, duration t_end = T and residual crush C.

    β from C = V·T(2(1 + ε)/(β + 3) − ε) (3.135), kept in [1.01, 0.99(2/ε − 1)] (strictly inside
    the domain β > 1, and C > 0); without a measured ε or C (the record ends first) ε = 0.1 and
    β from the peak time T/(β + 1) (3.143).

    Args:
        measured: the measured pulse's quantities (``t_end``, ``restitution``,
            ``residual_crush``, ``t_peak``).
        v0: impact speed V (m/s).
        mass: not used.

    Returns:
        The Params.
    """
    T = jnp.asarray(measured["t_end"])
    measured_eps = jnp.asarray(measured["restitution"])
    eps = jnp.clip(jnp.where(jnp.isfinite(measured_eps), measured_eps, 0.1), 0.01, 0.9)
    crush_fraction = measured["residual_crush"] / (v0 * T)
    from_crush = 2.0 * (1.0 + eps) / (crush_fraction + eps) - 3.0
    from_peak = T / measured["t_peak"] - 1.0
    beta = jnp.where(jnp.isfinite(from_crush), from_crush, from_peak)
    beta = jnp.clip(jnp.nan_to_num(beta, nan=1.5), 1.0 + START_BETA_MARGIN, 0.99 * (2.0 / eps - 1.0))
    return Params(beta=beta, T=T, eps=eps)


#: Units of :func:`extra_quantities`.
EXTRA_UNITS = {"beta0": "1", "K": "N/m", "K_r": "N"}


def extra_quantities(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """The vehicle constants β0, K, K_r (3.136–3.142) of the pulse; NaN without a mass.

    Args:
        params: β, T and ε.
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), or None.

    Returns:
        ``beta0``, ``K`` (N/m) and ``K_r`` (N).
    """
    if mass is None:
        beta, T, eps = _arrays(params)
        nan = jnp.full_like(jnp.asarray(T, float), jnp.nan)
        return {"beta0": (beta - eps) / (1.0 - eps), "K": nan, "K_r": nan}
    return {
        key: jnp.asarray(value) for key, value in to_constants(params, v0=v0, mass=mass)._asdict().items()
    }
