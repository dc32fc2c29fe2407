"""Model layer: Campbell's linear mass–spring barrier model, §3.1.1, eqs. (3.1)–(3.34).

The vehicle of mass m meets the barrier through a linear spring k and crushes plastically:
m ẍ + k x = 0 (3.3) while it loads, no rebound (ε = 0), contact ends at the dynamic crush.
Also the helpers of the section: stiffness from the crush coefficients A, B and the width L,
from the speed–crush line V = b1·C + b0, the two-vehicle effective mass and stiffness, and the
restitution of a pair. Pure JAX; sign convention in ``jaxcrash.models._protocol``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ._protocol import (
    Kinematics,
    assemble_characteristics,
    extend_beyond_contact,
    linear_grid_states,
    require_mass,
)

NAME = "campbell"
NEEDS_MASS = True
PARAM_UNITS = {"k": "N/m"}


class Params(NamedTuple):
    """Barrier stiffness of the whole front, k = B·L (3.4)."""

    k: ArrayLike


def _omega(params: Params, mass: ArrayLike) -> jax.Array:
    return jnp.sqrt(jnp.asarray(params.k) / mass)  # (3.5)


def response(params: Params, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None) -> Kinematics:
    """x = (V/ω) sin ωt, v = V cos ωt, a = −Vω sin ωt until t_X = π/(2ω) (3.7), then at rest.

    Args:
        params: the stiffness k.
        t: times (s).
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.

    Returns:
        (x, v, a) at ``t``.
    """
    omega = _omega(params, require_mass(NAME, mass))
    v0 = jnp.asarray(v0)

    def contact(tc: jax.Array) -> Kinematics:
        phase = omega * tc
        return v0 / omega * jnp.sin(phase), v0 * jnp.cos(phase), -v0 * omega * jnp.sin(phase)

    return extend_beyond_contact(contact, t, 0.5 * jnp.pi / omega)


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
    (same values to rounding): the modes cos ωτ and sin(ωτ)/ω, M = [[0, 1], [−ω², 0]];
    a = −ω²x in contact.

    Args:
        params: the stiffness k.
        n: the number of samples (static).
        dt: the sample step (s).
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.
        t: the samples' times (s), t_0 + k·dt to rounding (None: k·dt).

    Returns:
        (x, v, a), each of shape (n,).
    """
    omega = _omega(params, require_mass(NAME, mass))

    def modes(tau: jax.Array) -> jax.Array:
        return jnp.stack([jnp.cos(omega * tau), jnp.sin(omega * tau) / omega])

    zero = jnp.zeros_like(omega)
    generator = jnp.stack([jnp.stack([zero, jnp.ones_like(omega)]), jnp.stack([-(omega**2), zero])])
    start = jnp.stack([zero, jnp.asarray(v0, omega.dtype)])
    x, v, in_contact = linear_grid_states(modes, generator, start, n, dt, 0.5 * jnp.pi / omega, t)
    return x, v, jnp.where(in_contact, -(omega**2) * x, 0.0)


def characteristics(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """X = V/ω (3.8), t_X = π/(2ω) (3.26), t_C = 1/ω (3.10), C = X and ε = 0 (plastic).

    Args:
        params: the stiffness k.
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``).
    """
    omega = _omega(params, require_mass(NAME, mass))
    v0 = jnp.asarray(v0)
    t_x = 0.5 * jnp.pi / omega
    crush = v0 / omega
    return assemble_characteristics(
        v0=v0,
        t_dynamic_crush=t_x,
        dynamic_crush=crush,
        t_end=t_x,
        residual_crush=crush,
        restitution=jnp.zeros_like(crush),
        peak_accel=-v0 * omega,
        t_peak=t_x,
    )


def stiffness(B: ArrayLike, width: ArrayLike) -> jax.Array:
    """k = B·L (3.4).

    Args:
        B: crush coefficient (N/m², force per unit width per unit crush).
        width: crushed width L (m).

    Returns:
        The stiffness k (N/m).
    """
    return jnp.asarray(B) * width


def params_from_coefficients(B: ArrayLike, width: ArrayLike) -> Params:
    """Params from the crush coefficient B and the crushed width L (3.4).

    Args:
        B: crush coefficient (N/m²).
        width: crushed width L (m).

    Returns:
        ``Params(k=B·L)``.
    """
    return Params(k=stiffness(B, width))


def params_from_speed_line(b1: ArrayLike, mass: ArrayLike) -> Params:
    """Params from the slope of V = b1·C + b0 (3.11): ω = b1 (3.12), so k = m·b1².

    Args:
        b1: slope of the speed–crush line (1/s).
        mass: vehicle mass m (kg).

    Returns:
        ``Params(k=m·b1²)``.
    """
    return Params(k=jnp.asarray(mass) * jnp.asarray(b1) ** 2)


def coefficients_from_speed_line(
    b0: ArrayLike, b1: ArrayLike, mass: ArrayLike, width: ArrayLike
) -> tuple[jax.Array, jax.Array]:
    """(A, B) = ((m/L)·b0·b1, (m/L)·b1²) (3.15).

    Args:
        b0: no-damage speed of the speed–crush line (m/s).
        b1: its slope (1/s).
        mass: vehicle mass m (kg).
        width: crushed width L (m).

    Returns:
        (A in N/m, B in N/m²).
    """
    b1 = jnp.asarray(b1)
    per_width = jnp.asarray(mass) / jnp.asarray(width)
    return per_width * b0 * b1, per_width * b1**2


def no_damage_energy(A: ArrayLike, B: ArrayLike) -> jax.Array:
    """G = A²/(2B) (3.2), the energy per unit width absorbed without residual crush.

    Args:
        A: crush coefficient A (N/m).
        B: crush coefficient B (N/m²).

    Returns:
        G (J/m).
    """
    return jnp.asarray(A) ** 2 / (2.0 * jnp.asarray(B))


def absorbed_energy(A: ArrayLike, B: ArrayLike, crush_profile: ArrayLike, width: ArrayLike) -> jax.Array:
    """Ea = ∫₀ᴸ (G + A·C + B·C²/2) dl (3.16) for a crush profile linear between evenly spaced
    points across L, integrated exactly: each of the n − 1 strips of width h = L/(n − 1) adds
    h·[G + A(C_i + C_i+1)/2 + B(C_i² + C_i·C_i+1 + C_i+1²)/6].

    Args:
        A: crush coefficient A (N/m).
        B: crush coefficient B (N/m²).
        crush_profile: residual crushes C (m), evenly spaced across the width on the last axis
            (at least 2; NaN beyond a profile's last point, so profiles of 2 to 6 points stack).
        width: crushed width L (m).

    Returns:
        The absorbed energy Ea (J).
    """
    crush = jnp.asarray(crush_profile)
    valid = jnp.isfinite(crush)  # a profile padded with NaN beyond its last point
    measured = jnp.where(valid, crush, 0.0)
    left, right = measured[..., :-1], measured[..., 1:]
    strip = jnp.asarray(width) / (jnp.sum(valid, axis=-1) - 1)
    per_width = (
        jnp.asarray(no_damage_energy(A, B))[..., None]
        + jnp.asarray(A)[..., None] * 0.5 * (left + right)
        + jnp.asarray(B)[..., None] * (left**2 + left * right + right**2) / 6.0
    )
    return strip * jnp.sum(jnp.where(valid[..., :-1] & valid[..., 1:], per_width, 0.0), axis=-1)


def effective_mass(m1: ArrayLike, m2: ArrayLike) -> jax.Array:
    """m_c = m1·m2/(m1 + m2) (3.17).

    Args:
        m1: mass of the first vehicle (kg).
        m2: mass of the second vehicle (kg).

    Returns:
        The effective mass m_c (kg).
    """
    return jnp.asarray(m1) * m2 / (jnp.asarray(m1) + m2)


def series_stiffness(k1: ArrayLike, k2: ArrayLike) -> jax.Array:
    """k_c = k1·k2/(k1 + k2) (3.18): two springs in series (also c_c for dampers, 3.81).

    Args:
        k1: first stiffness (or damping coefficient).
        k2: second stiffness (or damping coefficient).

    Returns:
        The series combination, in their unit.
    """
    return jnp.asarray(k1) * k2 / (jnp.asarray(k1) + k2)


def mass_reduction_factors(m1: ArrayLike, m2: ArrayLike) -> tuple[jax.Array, jax.Array]:
    """(g1, g2) = (m2, m1)/(m1 + m2) (3.23); ẍ1 = g1·α̈ and ẍ2 = −g2·α̈ for α = x1 − x2.

    Args:
        m1: mass of the first vehicle (kg).
        m2: mass of the second vehicle (kg).

    Returns:
        (g1, g2).
    """
    m1, m2 = jnp.asarray(m1), jnp.asarray(m2)
    total = m1 + m2
    return m2 / total, m1 / total


def two_vehicle_t_dynamic_crush(k1: ArrayLike, k2: ArrayLike, m1: ArrayLike, m2: ArrayLike) -> jax.Array:
    """t_X = (π/2)·√(m_c/k_c) (3.24), the time of common velocity of a two-vehicle impact.

    Args:
        k1: stiffness of the first vehicle (N/m).
        k2: stiffness of the second vehicle (N/m).
        m1: mass of the first vehicle (kg).
        m2: mass of the second vehicle (kg).

    Returns:
        t_X (s).
    """
    return 0.5 * jnp.pi * jnp.sqrt(effective_mass(m1, m2) / series_stiffness(k1, k2))


def pair_restitution(Ea1: ArrayLike, eps1: ArrayLike, Ea2: ArrayLike, eps2: ArrayLike) -> jax.Array:
    """ε of a pair from each vehicle's absorbed energy and restitution (3.30).

    Args:
        Ea1: energy absorbed by the first vehicle (J).
        eps1: its restitution.
        Ea2: energy absorbed by the second vehicle (J).
        eps2: its restitution.

    Returns:
        ε² = (Ea1ε1² + Ea2ε2²)/(Ea1 + Ea2), square-rooted.
    """
    return jnp.sqrt((Ea1 * jnp.asarray(eps1) ** 2 + Ea2 * jnp.asarray(eps2) ** 2) / (jnp.asarray(Ea1) + Ea2))


def pair_restitution_linear(k1: ArrayLike, eps1: ArrayLike, k2: ArrayLike, eps2: ArrayLike) -> jax.Array:
    """ε of a pair of linear springs at equal force (3.32): ε² = (k2ε1² + k1ε2²)/(k1 + k2).

    Args:
        k1: stiffness of the first vehicle (N/m).
        eps1: its restitution.
        k2: stiffness of the second vehicle (N/m).
        eps2: its restitution.

    Returns:
        The pair's restitution ε.
    """
    return jnp.sqrt((k2 * jnp.asarray(eps1) ** 2 + k1 * jnp.asarray(eps2) ** 2) / (jnp.asarray(k1) + k2))


def equivalent_test_speed(ees: ArrayLike, restitution: ArrayLike) -> jax.Array:
    """ETS = EES/√(1 − ε²) (3.34).

    Args:
        ees: energy-equivalent speed (m/s).
        restitution: ε.

    Returns:
        The equivalent test speed (m/s).
    """
    return jnp.asarray(ees) / jnp.sqrt(1.0 - jnp.asarray(restitution) ** 2)


#: The plastic front of the representative barrier pulse reaches its dynamic crush at 70 ms.
BARRIER_T_DYNAMIC_CRUSH_S = 0.070


def barrier_params(*, v0: float, mass: float, restitution: float) -> Params:
    """A representative rigid-barrier pulse, 70 ms to dynamic crush: k = m·ω² with t_X = π/(2ω) (3.26).

    Args:
        v0: impact speed (m/s), not used.
        mass: vehicle mass m (kg).
        restitution: ignored: Campbell is plastic (ε = 0) whatever it asks.

    Returns:
        The Params.
    """
    omega = 0.5 * math.pi / BARRIER_T_DYNAMIC_CRUSH_S
    return Params(k=mass * omega**2)


#: Physical domain of each parameter, for the fitter's smooth reparametrisation.
#: What Campbell's spring cannot follow, by the quantity it shows in (a fit's report names it
#: when that quantity is the largest discrepancy).
LIMITATIONS = {
    "delta_v": "Campbell's spring is plastic (ε = 0): its ΔV is −V, it cannot rebound",
    "restitution": "Campbell's spring is plastic (ε = 0): it cannot rebound",
    "residual_crush": "Campbell's spring is plastic: its residual crush is its dynamic crush",
}

BOUNDS = {"k": (0.0, math.inf)}


def initial_params(
    measured: Mapping[str, ArrayLike], *, v0: ArrayLike, mass: ArrayLike | None = None
) -> Params:
    """A start for fitting: the spring whose quarter period is the measured t_X, k = m(π/(2 t_X))² (3.26).

    The measured end of the pulse stands in for t_X when the velocity never reaches zero in the
    record (for the plastic spring t_end = t_X).

    Args:
        measured: the measured pulse's quantities (``t_dynamic_crush``, ``t_end``).
        v0: impact speed (m/s), not used.
        mass: vehicle mass m (kg), required.

    Returns:
        The Params.
    """
    mass = require_mass(NAME, mass)
    t_x = jnp.asarray(measured["t_dynamic_crush"])
    t_x = jnp.where(jnp.isfinite(t_x), t_x, measured["t_end"])
    return Params(k=mass * (jnp.pi / (2.0 * t_x)) ** 2)


def pair_params(
    params_a: Params, params_b: Params, *, mass_a: ArrayLike, mass_b: ArrayLike, closing_speed: ArrayLike
) -> Params:
    """A two-vehicle impact's relative motion α = (V_R/ω_c) sin ω_c t (3.19–3.21): the two
    fronts' springs in series, k_c = k_A·k_B/(k_A + k_B) (3.18); plastic, as each front.

    Args:
        params_a: vehicle A's parameters.
        params_b: vehicle B's parameters.
        mass_a: vehicle A's mass (kg).
        mass_b: vehicle B's mass (kg).
        closing_speed: the closing speed V_R = V_A − V_B (m/s).

    Returns:
        The Params of the barrier element the relative motion α = x_A − x_B follows, met by the
        effective mass m_c (3.17) at V_R.
    """
    return Params(k=series_stiffness(params_a.k, params_b.k))
