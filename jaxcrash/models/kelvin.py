"""Model layer: the Kelvin spring–damper, §3.1.3, eqs. (3.49)–(3.85).

m ẍ + c ẋ + k x = 0, x(0) = 0, ẋ(0) = V (3.49), in contact until the force returns to zero at
t_f = 2·t_X (3.72). One smooth form serves every damping regime (MODELS.md §3.1.3): with
σ = c/(2m) and q = k/m − σ²,

    x = V e^(−σt) S,   v = V e^(−σt) (K − σS),   a = V e^(−σt) (−2σK + (σ² − q) S),

S = sin(√q t)/√q, K = cos(√q t), continued analytically through q = 0 (ζ = 1) by their series
and to sinh/cosh for q < 0. This is (3.56)–(3.58) for ζ < 1 and (3.63)–(3.65) at ζ = 1, and it
keeps values and gradients finite on both sides of critical damping.
Pure JAX; sign convention in ``jaxcrash.models._protocol``.

Range checks: :func:`identify` (t_C/t_X in (0, 2/π)) and :func:`params_from_restitution`
(ε in (0, 1)) are the entry points that check their inputs, eagerly, on concrete values, and raise
:class:`~jaxcrash.models.ModelError` (``ModelKind.NO_SOLUTION``); they refuse traced inputs.
Under ``jit``/``vmap`` use :func:`identify_traced`, which returns NaN for a member without a
Kelvin solution (``initial_params`` does), so a batch never passes a bad member silently as a
number.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import kelvin_series
from ._errors import ModelError, ModelKind
from ._numerics import as_inexact, bracketed_root, polynomial
from ._protocol import (
    Kinematics,
    assemble_characteristics,
    extend_beyond_contact,
    linear_grid_states,
    require_mass,
)
from .campbell import effective_mass, series_stiffness

NAME = "kelvin"
NEEDS_MASS = True
PARAM_UNITS = {"k": "N/m", "c": "N*s/m"}

#: Largest t_C/t_X a Kelvin pulse can have (the undamped limit, ζ → 0).
MAX_CENTROID_RATIO = 2.0 / math.pi

# Taylor coefficients in z = q·t² of S/t and K, and in r = q/σ² of σ·t_X = atan(√r)/√r.
# The S, K series serve |z| < 1e-3 (truncation below z⁴/8! ≈ 3e-17); beyond it the closed
# forms lose at most ~eps/|z| ≈ 2e-13 to cancellation in their parameter derivatives.
_S_SERIES = [(-1.0) ** n / math.factorial(2 * n + 1) for n in range(4)]
_K_SERIES = [(-1.0) ** n / math.factorial(2 * n) for n in range(4)]
_TX_SERIES = [(-1.0) ** n / (2 * n + 1) for n in range(9)]
_SERIES_LIMIT_Z = 1e-3
_SERIES_LIMIT_R = 0.01


class Params(NamedTuple):
    """Spring stiffness k (N/m) and damping coefficient c (N·s/m) of the whole front (3.49)."""

    k: ArrayLike
    c: ArrayLike


def _sigma_omega_sq(params: Params, mass: jax.Array) -> tuple[jax.Array, jax.Array]:
    return jnp.asarray(params.c) / (2.0 * mass), jnp.asarray(params.k) / mass


def _basis(q: jax.Array, t: jax.Array) -> tuple[jax.Array, jax.Array]:
    """S(t) = sin(√q t)/√q and K(t) = cos(√q t), entire in q (series near q·t² = 0).

    For q < 0 they are sinh(u)/√−q and cosh(u), u = √−q·t, both from one exp(u); the fitter
    evaluates this per sample and per Jacobian column, so each branch computes only what it
    needs (every branch of ``jnp.where`` is evaluated)."""
    z = q * t**2
    near_zero = jnp.abs(z) < _SERIES_LIMIT_Z
    oscillating = q > 0
    root = jnp.sqrt(jnp.where(near_zero, 1.0, jnp.abs(q)))
    u = root * t
    growth = jnp.exp(jnp.where(oscillating | near_zero, 0.0, u))
    angle = jnp.where(oscillating & ~near_zero, u, 0.0)
    s_far = jnp.where(oscillating, jnp.sin(angle), 0.5 * (growth - 1.0 / growth)) / root
    k_far = jnp.where(oscillating, jnp.cos(angle), 0.5 * (growth + 1.0 / growth))
    s = jnp.where(near_zero, t * polynomial(_S_SERIES, z), s_far)
    k = jnp.where(near_zero, polynomial(_K_SERIES, z), k_far)
    return s, k


def _t_dynamic_crush(sigma: jax.Array, omega_sq: jax.Array) -> jax.Array:
    """t_X (3.70) in every regime, with q = ω² − σ²: atan2(√q, σ)/√q, 1/σ at q = 0, and
    artanh(√−q/σ)/√−q = ln((σ + √−q)/ω)/√−q (the log form keeps heavy damping accurate)."""
    q = omega_sq - sigma**2
    sigma_safe = jnp.where(sigma > 0, sigma, 1.0)
    r = q / sigma_safe**2
    near_zero = (sigma > 0) & (jnp.abs(r) < _SERIES_LIMIT_R)
    oscillating = (q > 0) & ~near_zero
    decaying = (q < 0) & ~near_zero
    root_pos = jnp.sqrt(jnp.where(oscillating, q, 1.0))
    root_neg = jnp.sqrt(jnp.where(decaying, -q, 1.0))
    omega = jnp.sqrt(jnp.where(decaying, omega_sq, 1.0))
    return jnp.where(
        near_zero,
        polynomial(_TX_SERIES, r) / sigma_safe,
        jnp.where(
            oscillating,
            jnp.arctan2(root_pos, sigma) / root_pos,
            jnp.log((sigma_safe + root_neg) / omega) / root_neg,
        ),
    )


def _contact(v0: jax.Array, sigma: jax.Array, q: jax.Array) -> Callable[[jax.Array], Kinematics]:
    def contact(tc: jax.Array) -> Kinematics:
        s, k = _basis(q, tc)
        decay = v0 * jnp.exp(-sigma * tc)
        return decay * s, decay * (k - sigma * s), decay * (-2.0 * sigma * k + (sigma**2 - q) * s)

    return contact


def response(params: Params, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None) -> Kinematics:
    """Crush, velocity, acceleration (3.56–3.58, 3.63–3.65 in one form); free flight after t_f.

    Args:
        params: stiffness k and damping c.
        t: times (s).
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.

    Returns:
        (x, v, a) at ``t``; contact ends at t_f = 2·t_X (3.72).
    """
    sigma, omega_sq = _sigma_omega_sq(params, require_mass(NAME, mass))
    t_end = 2.0 * _t_dynamic_crush(sigma, omega_sq)  # (3.72)
    return extend_beyond_contact(_contact(jnp.asarray(v0), sigma, omega_sq - sigma**2), t, t_end)


def response_on_grid(
    params: Params,
    n: int,
    dt: ArrayLike,
    *,
    v0: ArrayLike,
    mass: ArrayLike | None = None,
    t: ArrayLike | None = None,
) -> Kinematics:
    """:func:`response` at t_k = k·dt, k < n, or at times ``t`` dt apart, by transition matrices
    (same values to rounding).

    The state (x, v) of (3.49) advances by Φ(τ) = e^(−στ)·(K·I + S·M), M = [[σ, 1], [−ω², −σ]]
    (S, K at τ, every damping regime); a = −(k x + c v)/m in contact (3.49), 0 after.

    Args:
        params: stiffness k and damping c.
        n: the number of samples (static).
        dt: the sample step (s).
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.
        t: the samples' times (s), t_0 + k·dt to rounding (None: k·dt).

    Returns:
        (x, v, a), each of shape (n,).
    """
    mass = require_mass(NAME, mass)
    sigma, omega_sq = _sigma_omega_sq(params, mass)
    q = omega_sq - sigma**2

    def modes(tau: jax.Array) -> jax.Array:
        s, k = _basis(q, tau)
        return jnp.exp(-sigma * tau) * jnp.stack([k, s])

    generator = jnp.stack([jnp.stack([sigma, jnp.ones_like(sigma)]), jnp.stack([-omega_sq, -sigma])])
    start = jnp.stack([jnp.zeros_like(sigma), jnp.asarray(v0, sigma.dtype)])
    t_end = 2.0 * _t_dynamic_crush(sigma, omega_sq)  # (3.72)
    x, v, in_contact = linear_grid_states(modes, generator, start, n, dt, t_end, t)
    return x, v, jnp.where(in_contact, -(jnp.asarray(params.k) * x + jnp.asarray(params.c) * v) / mass, 0.0)


def _peak_time(sigma: jax.Array, q: jax.Array) -> jax.Array:
    """Time of the extreme acceleration.

    The jerk vanishes where √q·t = 3·atan2(√q, σ) − π (the argument of (σ + i√q)³), which lies
    inside the pulse only for ζ < 1/2 (q > 3σ²); otherwise |a| is largest at t = 0, where the
    Kelvin pulse jumps to −cV/m.
    """
    interior = q > 3.0 * sigma**2
    root = jnp.sqrt(jnp.where(interior, q, 1.0))
    return jnp.where(interior, (3.0 * jnp.arctan2(root, sigma) - jnp.pi) / root, 0.0)


def characteristics(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """t_X (3.70), X (3.69), t_f = 2t_X (3.72), ε = e^(−2σt_X) (3.62), C (3.75), t_C (3.71).

    Args:
        params: stiffness k and damping c.
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``).
    """
    v0 = jnp.asarray(v0)
    sigma, omega_sq = _sigma_omega_sq(params, require_mass(NAME, mass))
    q = omega_sq - sigma**2
    omega = jnp.sqrt(omega_sq)
    t_x = _t_dynamic_crush(sigma, omega_sq)
    t_f = 2.0 * t_x
    decay_x = jnp.exp(-sigma * t_x)
    restitution = decay_x**2
    t_peak = _peak_time(sigma, q)
    _, _, peak = _contact(v0, sigma, q)(t_peak)
    return assemble_characteristics(
        v0=v0,
        t_dynamic_crush=t_x,
        dynamic_crush=v0 / omega * decay_x,
        t_end=t_f,
        residual_crush=2.0 * sigma * v0 / omega**2 * restitution,
        restitution=restitution,
        peak_accel=peak,
        t_peak=t_peak,
    )


def damping_ratio(params: Params, mass: ArrayLike) -> jax.Array:
    """ζ = c/(2mω) (3.50).

    Args:
        params: stiffness k and damping c.
        mass: vehicle mass m (kg).

    Returns:
        The damping ratio ζ = c/(2√(km)).
    """
    return jnp.asarray(params.c) / (2.0 * jnp.sqrt(jnp.asarray(params.k) * mass))


def natural_frequency(params: Params, mass: ArrayLike) -> jax.Array:
    """f = ω/2π (3.50).

    Args:
        params: stiffness k and damping c.
        mass: vehicle mass m (kg).

    Returns:
        The undamped natural frequency f = √(k/m)/(2π) (Hz).
    """
    return jnp.sqrt(jnp.asarray(params.k) / mass) / (2.0 * jnp.pi)


def _unit_t_dynamic_crush(zeta: jax.Array) -> jax.Array:
    """ω·t_X as a function of ζ alone (ω = 1)."""
    return _t_dynamic_crush(zeta, jnp.ones_like(zeta))


def centroid_ratio(zeta: ArrayLike) -> jax.Array:
    """t_C/t_X as a function of ζ (3.77): 2/π at ζ = 0, e^(−1) at ζ = 1, → 0 as ζ → ∞.

    Args:
        zeta: damping ratio ζ ≥ 0.

    Returns:
        The centroid ratio t_C/t_X.
    """
    zeta = jnp.asarray(zeta)
    unit_t_x = _unit_t_dynamic_crush(zeta)
    return jnp.exp(-zeta * unit_t_x) / unit_t_x


def restitution_of(zeta: ArrayLike) -> jax.Array:
    """ε = e^(−2ζωt_X) (3.62) as a function of ζ: 1 at ζ = 0, e^(−2) at ζ = 1, → 0 as ζ → ∞.

    Args:
        zeta: damping ratio ζ ≥ 0.

    Returns:
        The restitution ε.
    """
    zeta = jnp.asarray(zeta)
    return jnp.exp(-2.0 * zeta * _unit_t_dynamic_crush(zeta))


# ζ is searched on log ζ in this range (ζ from 8e-7 to 1100).
_LOG_ZETA_LIMIT = (-14.0, 7.0)


def _zeta_solving(function: Callable[[jax.Array], jax.Array], target: jax.Array) -> jax.Array:
    log_zeta = bracketed_root(
        lambda u, y: jnp.log(function(jnp.exp(u))) - jnp.log(y), *_LOG_ZETA_LIMIT, target
    )
    return jnp.exp(log_zeta)


def _params_from(zeta: jax.Array, unit_time: jax.Array, time: ArrayLike, mass: ArrayLike) -> Params:
    omega = unit_time / time
    mass = jnp.asarray(mass)
    return Params(k=mass * omega**2, c=2.0 * zeta * mass * omega)


def _check_range(name: str, value: ArrayLike, low: float, high: float, what: str) -> None:
    """The eager range check of :func:`identify` and :func:`params_from_restitution`.

    It needs concrete values (``np.asarray`` refuses a tracer): under jit or vmap call the
    traced twins, which return NaN where this raises.
    """
    value = np.asarray(value)
    if np.any(~((value > low) & (value < high))):
        raise ModelError(f"{name} = {value} has no Kelvin solution: {what}", ModelKind.NO_SOLUTION)


def identify(t_centroid: ArrayLike, t_dynamic_crush: ArrayLike, mass: ArrayLike) -> Params:
    """Kelvin k and c from a measured pulse's centroid time t_C and time of dynamic crush t_X.

    Solves t_C/t_X = (s/φ)·e^(−ζφ/s) for ζ (3.77, continued to ζ > 1), then
    f = φ/(2π t_X s) (3.78), k = 4π²f²m, c = 4πfζm (3.79). A ratio of 2/π or more (the
    undamped limit) has no Kelvin solution and raises; nothing is clamped. For traced inputs
    use :func:`identify_traced`, which returns NaN instead of raising.

    Args:
        t_centroid: centroid time t_C (s).
        t_dynamic_crush: time of dynamic crush t_X (s).
        mass: vehicle mass m (kg).

    Returns:
        The Params (k, c).

    Raises:
        ModelError: t_C/t_X outside (0, 2/π) (``ModelKind.NO_SOLUTION``, a ValueError).
    """
    ratio = np.asarray(t_centroid) / np.asarray(t_dynamic_crush)
    _check_range(
        "t_C/t_X",
        ratio,
        float(centroid_ratio(math.exp(_LOG_ZETA_LIMIT[1]))),
        MAX_CENTROID_RATIO,
        f"a Kelvin pulse has 0 < t_C/t_X < 2/π = {MAX_CENTROID_RATIO:.4f} (undamped limit)",
    )
    return identify_traced(t_centroid, t_dynamic_crush, mass)


@jax.jit
def identify_traced(t_centroid: ArrayLike, t_dynamic_crush: ArrayLike, mass: ArrayLike) -> Params:
    """:func:`identify` without the range check (jit-able); NaN where no Kelvin solution exists (3.77–3.79).

    Args:
        t_centroid: centroid time t_C (s).
        t_dynamic_crush: time of dynamic crush t_X (s).
        mass: vehicle mass m (kg).

    Returns:
        The Params (k, c), NaN where t_C/t_X is outside (0, 2/π).
    """
    t_dynamic_crush = jnp.asarray(t_dynamic_crush)
    ratio = t_centroid / t_dynamic_crush
    valid = (ratio > 0) & (ratio < MAX_CENTROID_RATIO)
    zeta = _zeta_solving(centroid_ratio, jnp.where(valid, ratio, 0.5))
    found = _params_from(zeta, _unit_t_dynamic_crush(zeta), t_dynamic_crush, mass)
    return Params(*(jnp.where(valid, value, jnp.nan) for value in found))


def params_from_restitution(restitution: ArrayLike, t_end: ArrayLike, mass: ArrayLike) -> Params:
    """Kelvin k and c giving restitution ε (0 < ε < 1, 3.62) and contact duration t_f (3.72).

    Args:
        restitution: ε, concrete, strictly between 0 and 1.
        t_end: contact duration t_f (s).
        mass: vehicle mass m (kg).

    Returns:
        The Params (k, c).

    Raises:
        ModelError: ε outside (0, 1) (``ModelKind.NO_SOLUTION``, a ValueError).
    """
    _check_range("restitution", restitution, 0.0, 1.0, "a Kelvin pulse has 0 < ε < 1")
    return _params_from_restitution(restitution, t_end, mass)


@jax.jit
def _params_from_restitution(restitution: ArrayLike, t_end: ArrayLike, mass: ArrayLike) -> Params:
    restitution, t_end = as_inexact(restitution, t_end)
    zeta = _zeta_solving(restitution_of, restitution)
    return _params_from(zeta, 2.0 * _unit_t_dynamic_crush(zeta), t_end, mass)


def effective_params(first: Params, second: Params) -> Params:
    """Series combination of two vehicles' fronts: k_c, c_c (3.80–3.85).

    Use it with m_c from :func:`jaxcrash.models.campbell.effective_mass`. Exact only when
    c1/k1 = c2/k2.

    Args:
        first: the first vehicle's k and c.
        second: the second vehicle's k and c.

    Returns:
        The Params of the pair.
    """
    return Params(k=series_stiffness(first.k, second.k), c=series_stiffness(first.c, second.c))


#: Kelvin's pulse jumps to its peak at t = 0, so the representative barrier pulse gets a long
#: contact (110 ms) to keep that peak near 55 g at 56 km/h.
BARRIER_T_END_S = 0.110


def barrier_params(*, v0: float, mass: float, restitution: float) -> Params:
    """A representative rigid-barrier pulse of restitution ε over 110 ms (3.62, 3.72).

    Args:
        v0: impact speed (m/s), not used.
        mass: vehicle mass m (kg).
        restitution: ε, strictly between 0 and 1.

    Returns:
        The Params.
    """
    return params_from_restitution(restitution, BARRIER_T_END_S, mass)


#: Physical domain of each parameter, for the fitter's smooth reparametrisation.
#: What the Kelvin element's form cannot follow, by the quantity it shows in (a fit's report
#: names it when that quantity is the largest discrepancy).
LIMITATIONS = {
    "t_dynamic_crush": "Kelvin's pulse starts with a jump to −cV/m and peaks at once; the measured pulse "
    "starts at 0 and builds up, so a Kelvin element with the measured X and ε stops the car late",
    "peak_accel": "Kelvin's pulse starts with a jump to −cV/m; the measured pulse starts at 0",
    "t_peak": "Kelvin's pulse peaks at or near contact (its jump to −cV/m); the measured pulse peaks later",
    "residual_crush": "Kelvin's spring returns all its crush but what the damper holds at separation",
}

BOUNDS = {"k": (0.0, math.inf), "c": (0.0, math.inf)}


def initial_params(
    measured: Mapping[str, ArrayLike], *, v0: ArrayLike, mass: ArrayLike | None = None
) -> Params:
    """A start for fitting: :func:`identify` from the measured t_C/t_X (3.77–3.79), traced-safe.

    That is used when the ratio lies inside the Kelvin range with a margin
    (t_C/t_X < 0.98·2/π); otherwise (a pulse as peaked as a half-sine or more, e.g. test 10146
    at 0.636) the Kelvin pulse with the measured restitution and duration (3.62, 3.72), ε kept
    in [0.02, 0.9].

    Args:
        measured: the measured pulse's quantities (``centroid_time``, ``t_dynamic_crush``,
            ``restitution``, ``t_end``).
        v0: not used.
        mass: vehicle mass m (kg), required.

    Returns:
        The Params.
    """
    mass = require_mass(NAME, mass)
    t_c, t_x = jnp.asarray(measured["centroid_time"]), jnp.asarray(measured["t_dynamic_crush"])
    inside = t_c / t_x < 0.98 * MAX_CENTROID_RATIO
    identified = identify_traced(jnp.where(inside, t_c, 0.5 * t_x), t_x, mass)
    eps = jnp.clip(jnp.nan_to_num(jnp.asarray(measured["restitution"]), nan=0.15), 0.02, 0.9)
    fallback = _params_from_restitution(eps, measured["t_end"], mass)
    return Params(*(jnp.where(inside, a, b) for a, b in zip(identified, fallback)))


#: Units of :func:`extra_quantities`.
EXTRA_UNITS = {"damping_ratio": "1", "natural_frequency": "Hz"}


def extra_quantities(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """Damping ratio ζ = c/(2√(km)) and undamped natural frequency f = √(k/m)/(2π) (3.50).

    Args:
        params: stiffness k and damping c.
        v0: not used.
        mass: vehicle mass m (kg), required.

    Returns:
        ``damping_ratio`` and ``natural_frequency`` (Hz).
    """
    mass = require_mass(NAME, mass)
    return {
        "damping_ratio": damping_ratio(params, mass),
        "natural_frequency": natural_frequency(params, mass),
    }


__all__ = [
    "NAME",
    "NEEDS_MASS",
    "PARAM_UNITS",
    "MAX_CENTROID_RATIO",
    "Params",
    "response",
    "characteristics",
    "damping_ratio",
    "natural_frequency",
    "centroid_ratio",
    "restitution_of",
    "identify",
    "identify_traced",
    "params_from_restitution",
    "effective_params",
    "effective_mass",
    "BARRIER_T_END_S",
    "barrier_params",
    "BOUNDS",
    "initial_params",
    "EXTRA_UNITS",
    "extra_quantities",
]


#: The element ``jaxcrash.pair`` drives with :func:`pair_params`: two Kelvin fronts in series.
PAIR_ELEMENT = kelvin_series


def pair_params(
    params_a: Params, params_b: Params, *, mass_a: ArrayLike, mass_b: ArrayLike, closing_speed: ArrayLike
) -> kelvin_series.Params:
    """Two Kelvin fronts in series, exactly (:mod:`jaxcrash.models.kelvin_series`): for
    c_A/k_A = c_B/k_B the Kelvin element of k_c = k_A k_B/(k_A + k_B), c_c = c_A c_B/(c_A + c_B)
    (3.80–3.85), otherwise a three-parameter element.

    Args:
        params_a: vehicle A's parameters.
        params_b: vehicle B's parameters.
        mass_a: vehicle A's mass (kg).
        mass_b: vehicle B's mass (kg).
        closing_speed: the closing speed V_R = V_A − V_B (m/s).

    Returns:
        The series element's Params, which the relative motion α = x_A − x_B follows, met by
        the effective mass m_c (3.17) at V_R.
    """
    return kelvin_series.Params(k_a=params_a.k, c_a=params_a.c, k_b=params_b.k, c_b=params_b.c)
