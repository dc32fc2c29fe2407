"""Model layer: McHenry's bilinear loading/unloading model, §3.1.2, eqs. (3.35)–(3.48).

The front loads along k1 up to the dynamic crush X, the force then drops and unloads along
k2 = γ²k1 to zero at the residual crush C (Ea = k1X²/2, Er = k2(X − C)²/2). The coefficients
follow from Campbell's A, B and the two shape constants γ, β (:func:`coefficients`); C and X
are tied by C = βX − A/B (3.42) and the restitution by ε = Γ/X + ρ (3.35).

As a barrier model (the protocol's ``Params``/``response``/``characteristics``): a mass m at
speed V on the loading spring reaches X = V/ω1 at t_X = π/(2ω1), ω1 = √(k1/m); it then rebounds
on the unloading spring about C, ω2 = γω1, leaving at −εV after a quarter period π/(2ω2).
Not fittable: β and x0 shape a barrier pulse only as one residual crush β(X − x0).
Pure JAX; sign convention in ``jaxcrash.models._protocol``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ._protocol import (
    Kinematics,
    assemble_characteristics,
    extend_beyond_contact,
    require_mass,
)

NAME = "mchenry"
NEEDS_MASS = True
PARAM_UNITS = {"k1": "N/m", "gamma": "1", "beta": "1", "x0": "m"}


class Coefficients(NamedTuple):
    """Loading and unloading slopes k1, k2 and the restitution line ε = Γ/X + ρ (3.35)."""

    k1: jax.Array
    k2: jax.Array
    Gamma: jax.Array
    rho: jax.Array


def coefficients(A: ArrayLike, B: ArrayLike, gamma: ArrayLike, beta: ArrayLike) -> Coefficients:
    """k1 = β²B (3.44), k2 = γ²β²B (3.48), Γ = (A/B)γ (3.40), ρ = (1 − β)γ (3.47).

    A and B are per unit width, so k1 and k2 are too (multiply by the width for the vehicle).

    Args:
        A: Campbell's crush coefficient A (N/m).
        B: Campbell's crush coefficient B (N/m²).
        gamma: γ, the restitution at vanishing residual crush (3.37).
        beta: β, the slope of C against X (3.43).

    Returns:
        The coefficients k1, k2 (N/m² per unit width), Γ (m) and ρ.
    """
    A, B, gamma, beta = (jnp.asarray(value) for value in (A, B, gamma, beta))
    k1 = beta**2 * B
    return Coefficients(k1=k1, k2=gamma**2 * k1, Gamma=A / B * gamma, rho=(1.0 - beta) * gamma)


def dynamic_crush(residual_crush: ArrayLike, A: ArrayLike, B: ArrayLike, beta: ArrayLike) -> jax.Array:
    """X(C) = (C + A/B)/β, inverting (3.42).

    Args:
        residual_crush: C (m).
        A: crush coefficient A (N/m).
        B: crush coefficient B (N/m²).
        beta: β (3.43).

    Returns:
        The dynamic crush X (m).
    """
    return (jnp.asarray(residual_crush) + jnp.asarray(A) / jnp.asarray(B)) / jnp.asarray(beta)


def residual_crush(dynamic: ArrayLike, A: ArrayLike, B: ArrayLike, beta: ArrayLike) -> jax.Array:
    """C(X) = βX − A/B (3.42), i.e. X·√(k1/B) − A/B.

    Args:
        dynamic: dynamic crush X (m).
        A: crush coefficient A (N/m).
        B: crush coefficient B (N/m²).
        beta: β (3.43).

    Returns:
        The residual crush C (m).
    """
    return jnp.asarray(beta) * jnp.asarray(dynamic) - jnp.asarray(A) / jnp.asarray(B)


def restitution(dynamic: ArrayLike, Gamma: ArrayLike, rho: ArrayLike) -> jax.Array:
    """ε(X) = Γ/X + ρ (3.35).

    Args:
        dynamic: dynamic crush X (m).
        Gamma: Γ (m).
        rho: ρ.

    Returns:
        The restitution ε.
    """
    return jnp.asarray(Gamma) / jnp.asarray(dynamic) + jnp.asarray(rho)


class Params(NamedTuple):
    """Loading stiffness k1 (N/m, whole front), γ = √(k2/k1) (3.37), the C–X slope β (3.43) and
    the dynamic crush x0 (m) at which permanent crush begins, X0 = A/(βB) (3.45)."""

    k1: ArrayLike
    gamma: ArrayLike
    beta: ArrayLike
    x0: ArrayLike


def params_from_coefficients(
    A: ArrayLike, B: ArrayLike, gamma: ArrayLike, beta: ArrayLike, width: ArrayLike = 1.0
) -> Params:
    """Barrier-model Params from Campbell's A, B (per unit width), γ, β and the crushed width (3.44, 3.45).

    Args:
        A: crush coefficient A (N/m).
        B: crush coefficient B (N/m²).
        gamma: γ (3.37).
        beta: β (3.43).
        width: crushed width (m).

    Returns:
        The Params, k1 = β²B·width and x0 = A/(βB).
    """
    coeffs = coefficients(A, B, gamma, beta)
    A, B, beta = jnp.asarray(A), jnp.asarray(B), jnp.asarray(beta)
    return Params(k1=coeffs.k1 * width, gamma=jnp.asarray(gamma), beta=beta, x0=A / (beta * B))


class _Phases(NamedTuple):
    omega_load: jax.Array
    omega_unload: jax.Array
    crush: jax.Array
    residual: jax.Array
    t_x: jax.Array
    t_end: jax.Array


def _phases(params: Params, v0: jax.Array, mass: jax.Array) -> _Phases:
    k1, gamma, beta, x0 = (jnp.asarray(value) for value in params)
    omega_load = jnp.sqrt(k1 / mass)
    omega_unload = gamma * omega_load
    crush = v0 / omega_load
    residual = jnp.clip(beta * (crush - x0), 0.0, crush)  # (3.42), C ≥ 0 below X0
    t_x = 0.5 * jnp.pi / omega_load
    return _Phases(omega_load, omega_unload, crush, residual, t_x, t_x + 0.5 * jnp.pi / omega_unload)


def response(params: Params, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None) -> Kinematics:
    """Loading x = (V/ω1) sin ω1t to t_X; unloading x = C + (X − C) cos ω2(t − t_X) to t_end (3.42).

    Args:
        params: k1, γ, β and x0.
        t: times (s).
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.

    Returns:
        (x, v, a) at ``t``.
    """
    v0 = jnp.asarray(v0)
    omega_load, omega_unload, crush, residual, t_x, t_end = _phases(params, v0, require_mass(NAME, mass))

    def contact(tc: jax.Array) -> Kinematics:
        loading = tc <= t_x
        load_phase = omega_load * tc
        unload_phase = omega_unload * (tc - t_x)
        spring = crush - residual
        return (
            jnp.where(loading, crush * jnp.sin(load_phase), residual + spring * jnp.cos(unload_phase)),
            jnp.where(loading, v0 * jnp.cos(load_phase), -spring * omega_unload * jnp.sin(unload_phase)),
            jnp.where(
                loading,
                -v0 * omega_load * jnp.sin(load_phase),
                -spring * omega_unload**2 * jnp.cos(unload_phase),
            ),
        )

    return extend_beyond_contact(contact, t, t_end)


def characteristics(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """X = V/ω1, t_X = π/(2ω1), C (3.42), ε = γ(1 − C/X) (3.36); the peak −Vω1 is at t_X.

    Args:
        params: k1, γ, β and x0.
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``).
    """
    v0 = jnp.asarray(v0)
    omega_load, _, crush, residual, t_x, t_end = _phases(params, v0, require_mass(NAME, mass))
    return assemble_characteristics(
        v0=v0,
        t_dynamic_crush=t_x,
        dynamic_crush=crush,
        t_end=t_end,
        residual_crush=residual,
        restitution=jnp.asarray(params.gamma) * (1.0 - residual / crush),
        peak_accel=-v0 * omega_load,
        t_peak=t_x,
    )


#: The representative barrier pulse: the chapter's defaults γ ≈ 0.6–0.8, β ≈ 1; its rebound on
#: the softer unloading spring lasts t_X/γ, so t_X = 48 ms ends contact at 108 ms.
BARRIER_GAMMA = 0.8
BARRIER_BETA = 1.0
BARRIER_T_DYNAMIC_CRUSH_S = 0.048


def barrier_params(*, v0: float, mass: float, restitution: float) -> Params:
    """A representative rigid-barrier pulse of restitution ε: k1 = m·ω1² with t_X = π/(2ω1).

    x0 follows from ε = γ(1 − C/X) (3.36) with C = β(X − x0) (3.42).

    Args:
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg).
        restitution: ε, at most γ = 0.8.

    Returns:
        The Params.
    """
    omega_load = 0.5 * math.pi / BARRIER_T_DYNAMIC_CRUSH_S
    dynamic_crush = v0 / omega_load
    residual_fraction = 1.0 - restitution / BARRIER_GAMMA  # C/X
    x0 = dynamic_crush * (1.0 - residual_fraction / BARRIER_BETA)
    return Params(k1=mass * omega_load**2, gamma=BARRIER_GAMMA, beta=BARRIER_BETA, x0=x0)


def pair_params(
    params_a: Params, params_b: Params, *, mass_a: ArrayLike, mass_b: ArrayLike, closing_speed: ArrayLike
) -> Params:
    """Two bilinear fronts in series. Both carry one force: the pair loads on k1_c = k1_A k1_B/(k1_A
    + k1_B) to X_c = V_R/ω1 (ω1 = √(k1_c/m_c)), where each front has crushed X_i = F_max/k1_i
    and keeps its residual C_i = β_i(X_i − x0_i) (3.42, clipped to [0, X_i]); each then unloads
    on its k2_i = γ_i² k1_i (3.38) about C_i, so the pair unloads on k2_c (in series) about
    C_A + C_B. As a barrier element: γ_c = √(k2_c/k1_c), and β = 1 with x0 = X_c − C_c gives
    that residual crush.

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
    mass_c = jnp.asarray(mass_a) * mass_b / (jnp.asarray(mass_a) + mass_b)
    (k1_a, gamma_a, beta_a, x0_a), (k1_b, gamma_b, beta_b, x0_b) = (
        tuple(jnp.asarray(value) for value in params) for params in (params_a, params_b)
    )
    k1_c = k1_a * k1_b / (k1_a + k1_b)
    k2_a, k2_b = gamma_a**2 * k1_a, gamma_b**2 * k1_b
    k2_c = k2_a * k2_b / (k2_a + k2_b)
    crush_c = jnp.asarray(closing_speed) / jnp.sqrt(k1_c / mass_c)
    peak_force = k1_c * crush_c
    crush_a, crush_b = peak_force / k1_a, peak_force / k1_b
    residual_a = jnp.clip(beta_a * (crush_a - x0_a), 0.0, crush_a)
    residual_c = residual_a + jnp.clip(beta_b * (crush_b - x0_b), 0.0, crush_b)
    return Params(k1=k1_c, gamma=jnp.sqrt(k2_c / k1_c), beta=jnp.ones_like(crush_c), x0=crush_c - residual_c)
