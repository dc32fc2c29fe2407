"""Model layer: Macmillan's two-vehicle system, §3.2.4, eqs. (3.144)–(3.149) (MODELS.md rebuilds
them from the definitions).

Each vehicle is described by its constants (β0, K, K_r; :class:`macmillan.Constants`), and its
F(x) in the collision is the one it shows against a barrier at the same residual crush; action
equals reaction, so both reach one peak force F_max. From one vehicle's residual crush C_A:

1. its restitution ε_A from (3.146), C·K/K_r = ln(1/ε)(β+1)(β+2)[2(1+ε) − (β+3)ε]/(β+3) with
   β = β0 − (β0 − 1)ε (3.136);
2. the peak force F_max = K_r·ln(1/ε)·(β+2)·(β/(β+1))^β (3.147), and the barrier-equivalent
   speed V_A = √(C K_r ln(1/ε) / (m (1+ε)(2(1+ε)/(β+3) − ε)));
3. the other vehicle's ε_B from the same F_max (3.147), then its crush C_B (3.146) and V_B;
4. the pair (ε_c, β_c, V_R) from (3.148), with C_c = C_A + C_B, m_c = m_A m_B/(m_A + m_B) and
   K_c = K_A K_B/(K_A + K_B): F_max = C_c K_c β_c^β_c (β_c+3)/((β_c+1)^(β_c+1)(2 − ε_c(β_c+1))),
   ½m_A V_A²(1−ε_A²) + ½m_B V_B²(1−ε_B²) = ½m_c V_R²(1−ε_c²) and
   F_max = V_R β_c^β_c/(β_c+1)^(β_c+1)·√(K_c m_c (1+ε_c)(β_c+1)(β_c+2)).

:func:`from_crush` runs these; :func:`from_closing_speed` finds the C_A whose V_R is the given
closing speed (V_R grows with C_A); :func:`pair_pulse` is the relative motion's pulse
(β_c, T_c, ε_c), with K_c T_c² = m_c(1+ε_c)(β_c+1)(β_c+2) (3.139 for the pair), which
``jaxcrash.pair`` drives. Oblique impacts take each vehicle's constants for its
impact direction from the elliptical polar pattern, :func:`directional` (3.149, erratum in
MODELS.md). Roots by bracketed bisection with an implicit-function step (``_numerics``):
jit, vmap and grad work. Pure JAX.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ._numerics import as_inexact, bracketed_root
from .macmillan import Constants, Params

#: The bracket of log ε for the restitution roots: ε from e^−30 to 1 − 1e−9.
LOG_EPS_RANGE = (-30.0, -1e-9)
#: The bracket of the pair's structural index β_c.
BETA_RANGE = (1.0, 20.0)
#: The bracket of log C_A (m) searched by :func:`from_closing_speed`: 0.1 mm to 10 m.
LOG_CRUSH_RANGE = (-9.2, 2.3)


class PairReconstruction(NamedTuple):
    """A two-vehicle impact reconstructed by (3.144)–(3.148): each vehicle's residual crush (m),
    restitution, structural index and barrier-equivalent speed (m/s); the common peak force
    (N); the pair's restitution, structural index, closing speed V_R (m/s), residual mutual
    crush C_c (m), effective mass (kg) and crushing modulus K_c (N/m)."""

    crush_a: jax.Array
    crush_b: jax.Array
    eps_a: jax.Array
    eps_b: jax.Array
    beta_a: jax.Array
    beta_b: jax.Array
    speed_a: jax.Array
    speed_b: jax.Array
    peak_force: jax.Array
    eps_c: jax.Array
    beta_c: jax.Array
    closing_speed: jax.Array
    crush_c: jax.Array
    mass_c: jax.Array
    K_c: jax.Array


def _index(beta0: jax.Array, eps: jax.Array) -> jax.Array:
    return beta0 - (beta0 - 1.0) * eps  # (3.136)


def _crush_ratio(eps: jax.Array, beta: jax.Array) -> jax.Array:
    """C·K/K_r of (3.146)."""
    return (
        jnp.log(1.0 / eps)
        * (beta + 1.0)
        * (beta + 2.0)
        * (2.0 * (1.0 + eps) - (beta + 3.0) * eps)
        / (beta + 3.0)
    )


def _peak_ratio(eps: jax.Array, beta: jax.Array) -> jax.Array:
    """F_max/K_r of (3.147)."""
    return jnp.log(1.0 / eps) * (beta + 2.0) * (beta / (beta + 1.0)) ** beta


def _log_eps_root(balance, *args: jax.Array) -> jax.Array:
    shape = jnp.broadcast_shapes(*(jnp.shape(a) for a in args))
    lo, hi = (jnp.full(shape, bound, jnp.result_type(*args, float)) for bound in LOG_EPS_RANGE)
    return bracketed_root(balance, lo, hi, *args)


def restitution_from_crush(crush: ArrayLike, constants: Constants) -> jax.Array:
    """ε of a vehicle of these constants whose residual crush is C (3.146, 3.136).

    Args:
        crush: residual crush C (m).
        constants: β0, K (N/m), K_r (N).

    Returns:
        ε.
    """

    def balance(log_eps, beta0, target):
        eps = jnp.exp(log_eps)
        return jnp.log(_crush_ratio(eps, _index(beta0, eps))) - target

    crush, beta0, K, K_r = as_inexact(crush, *constants)
    return jnp.exp(_log_eps_root(balance, beta0, jnp.log(crush * K / K_r)))


def restitution_from_peak_force(peak_force: ArrayLike, constants: Constants) -> jax.Array:
    """ε of a vehicle of these constants whose peak force is F_max (3.147, 3.136).

    Args:
        peak_force: F_max (N).
        constants: β0, K (N/m), K_r (N).

    Returns:
        ε.
    """

    def balance(log_eps, beta0, target):
        eps = jnp.exp(log_eps)
        return jnp.log(_peak_ratio(eps, _index(beta0, eps))) - target

    peak_force, beta0, _, K_r = as_inexact(peak_force, *constants)
    return jnp.exp(_log_eps_root(balance, beta0, jnp.log(peak_force / K_r)))


def barrier_equivalent_speed(
    crush: ArrayLike, constants: Constants, *, mass: ArrayLike
) -> tuple[jax.Array, jax.Array]:
    """A vehicle's restitution and barrier-equivalent speed from its residual crush C (3.146,
    3.136): ε from C·K/K_r, then V = √(C K_r ln(1/ε)/(m (1+ε)(2(1+ε)/(β+3) − ε))) (3.135, 3.142).

    Args:
        crush: residual crush C (m).
        constants: β0, K (N/m), K_r (N).
        mass: the vehicle's mass (kg).

    Returns:
        (ε, V in m/s).
    """
    crush, mass = as_inexact(crush, mass)
    constants = Constants(*as_inexact(*constants))
    eps = restitution_from_crush(crush, constants)
    return eps, _vehicle(crush, eps, constants, mass)[2]


def _vehicle(crush, eps, constants, mass):
    """(β, F_max, barrier-equivalent speed) of a vehicle at its crush and ε."""
    beta0, _, K_r = constants
    beta = _index(beta0, eps)
    denominator = mass * (1.0 + eps) * (2.0 * (1.0 + eps) / (beta + 3.0) - eps)
    return beta, K_r * _peak_ratio(eps, beta), jnp.sqrt(crush * K_r * jnp.log(1.0 / eps) / denominator)


def from_crush(
    crush_a: ArrayLike,
    constants_a: Constants,
    constants_b: Constants,
    *,
    mass_a: ArrayLike,
    mass_b: ArrayLike,
) -> PairReconstruction:
    """The impact of vehicles A and B reconstructed from A's residual crush (3.144–3.148).

    Args:
        crush_a: vehicle A's residual crush C_A (m).
        constants_a: A's β0, K (N/m), K_r (N).
        constants_b: B's.
        mass_a: A's mass (kg).
        mass_b: B's mass (kg).

    Returns:
        The :class:`PairReconstruction`.
    """
    crush_a, mass_a, mass_b = as_inexact(crush_a, mass_a, mass_b)
    beta0_a, K_a, K_r_a = as_inexact(*constants_a)
    beta0_b, K_b, K_r_b = as_inexact(*constants_b)
    eps_a = restitution_from_crush(crush_a, Constants(beta0_a, K_a, K_r_a))
    beta_a, peak, speed_a = _vehicle(crush_a, eps_a, (beta0_a, K_a, K_r_a), mass_a)
    eps_b = restitution_from_peak_force(peak, Constants(beta0_b, K_b, K_r_b))
    beta_b = _index(beta0_b, eps_b)
    crush_b = K_r_b * _crush_ratio(eps_b, beta_b) / K_b
    _, _, speed_b = _vehicle(crush_b, eps_b, (beta0_b, K_b, K_r_b), mass_b)

    mass_c = mass_a * mass_b / (mass_a + mass_b)
    K_c = K_a * K_b / (K_a + K_b)
    crush_c = crush_a + crush_b
    dissipated = 0.5 * mass_a * speed_a**2 * (1.0 - eps_a**2) + 0.5 * mass_b * speed_b**2 * (1.0 - eps_b**2)

    def pair_eps(beta, crush_c, K_c, peak):  # (3.148), first equation
        shape = beta**beta * (beta + 3.0) / (beta + 1.0) ** (beta + 1.0)
        return (2.0 - crush_c * K_c * shape / peak) / (beta + 1.0)

    def pair_speed(beta, eps, K_c, mass_c, peak):  # (3.148), third equation
        shape = beta**beta / (beta + 1.0) ** (beta + 1.0)
        return peak / (shape * jnp.sqrt(K_c * mass_c * (1.0 + eps) * (beta + 1.0) * (beta + 2.0)))

    def energy_balance(beta, crush_c, K_c, mass_c, peak, dissipated):  # second equation
        eps = pair_eps(beta, crush_c, K_c, peak)
        speed = pair_speed(beta, eps, K_c, mass_c, peak)
        return jnp.log(0.5 * mass_c * speed**2 * (1.0 - eps**2)) - jnp.log(dissipated)

    args = (crush_c, K_c, mass_c, peak, dissipated)
    shape = jnp.broadcast_shapes(*(jnp.shape(a) for a in args))
    lo, hi = (jnp.full(shape, bound, crush_c.dtype) for bound in BETA_RANGE)
    beta_c = bracketed_root(energy_balance, lo, hi, *args)
    eps_c = pair_eps(beta_c, crush_c, K_c, peak)
    return PairReconstruction(
        crush_a=crush_a,
        crush_b=crush_b,
        eps_a=eps_a,
        eps_b=eps_b,
        beta_a=beta_a,
        beta_b=beta_b,
        speed_a=speed_a,
        speed_b=speed_b,
        peak_force=peak,
        eps_c=eps_c,
        beta_c=beta_c,
        closing_speed=pair_speed(beta_c, eps_c, K_c, mass_c, peak),
        crush_c=crush_c,
        mass_c=mass_c,
        K_c=K_c,
    )


def from_closing_speed(
    closing_speed: ArrayLike,
    constants_a: Constants,
    constants_b: Constants,
    *,
    mass_a: ArrayLike,
    mass_b: ArrayLike,
) -> PairReconstruction:
    """The impact reconstructed from its closing speed V_R: the C_A whose :func:`from_crush`
    gives V_R (the seed's iteration on C_A, solved as a bracketed root in log C_A).

    Args:
        closing_speed: V_R (m/s).
        constants_a: A's β0, K (N/m), K_r (N).
        constants_b: B's.
        mass_a: A's mass (kg).
        mass_b: B's mass (kg).

    Returns:
        The :class:`PairReconstruction`.
    """
    closing_speed, mass_a, mass_b = as_inexact(closing_speed, mass_a, mass_b)
    flat_a, flat_b = as_inexact(*constants_a), as_inexact(*constants_b)

    def balance(log_crush, speed, mass_a, mass_b, *flat):
        found = from_crush(
            jnp.exp(log_crush), Constants(*flat[:3]), Constants(*flat[3:]), mass_a=mass_a, mass_b=mass_b
        )
        return jnp.log(found.closing_speed) - jnp.log(speed)

    args = (closing_speed, mass_a, mass_b, *flat_a, *flat_b)
    shape = jnp.broadcast_shapes(*(jnp.shape(a) for a in args))
    lo, hi = (jnp.full(shape, bound, closing_speed.dtype) for bound in LOG_CRUSH_RANGE)
    log_crush = bracketed_root(balance, lo, hi, *args)
    return from_crush(
        jnp.exp(log_crush), Constants(*flat_a), Constants(*flat_b), mass_a=mass_a, mass_b=mass_b
    )


def pair_pulse(
    constants_a: Constants,
    constants_b: Constants,
    *,
    mass_a: ArrayLike,
    mass_b: ArrayLike,
    closing_speed: ArrayLike,
) -> Params:
    """The Macmillan pulse of the relative motion α = x_A − x_B of two vehicles closing at V_R:
    β_c and ε_c from (3.148) (:func:`from_closing_speed`) and T_c from K_c T_c² = m_c c_c
    (3.139 with m_c, K_c), so that m_c met at V_R by this pulse reaches the pair's F_max, C_c
    and dissipated energy.

    Args:
        constants_a: A's β0, K (N/m), K_r (N).
        constants_b: B's.
        mass_a: A's mass (kg).
        mass_b: B's mass (kg).
        closing_speed: V_R (m/s).

    Returns:
        The pair's :class:`~jaxcrash.models.macmillan.Params` (β_c, T_c, ε_c).
    """
    found = from_closing_speed(closing_speed, constants_a, constants_b, mass_a=mass_a, mass_b=mass_b)
    beta, eps = found.beta_c, found.eps_c
    duration = jnp.sqrt(found.mass_c * (1.0 + eps) * (beta + 1.0) * (beta + 2.0) / found.K_c)
    return Params(beta=beta, T=duration, eps=eps)


def directional(angle: ArrayLike, front: ArrayLike, side: ArrayLike, rear: ArrayLike) -> jax.Array:
    """A vehicle constant (β0, K or K_r) for an impact at ``angle`` from the elliptical polar
    pattern (3.149, corrected): K(θ) = K_f K_l/√(K_l² cos²θ + K_f² sin²θ) for 0–90°, and with
    K_p for the rear in place of K_f for 90–180°, so that K(0°) = K_f, K(90°) = K_l and
    K(180°) = K_p.

    Args:
        angle: the impact direction θ from straight ahead (rad), either side.
        front: the constant head-on (θ = 0).
        side: at θ = 90°.
        rear: at θ = 180°.

    Returns:
        The constant at θ.
    """
    angle, front, side, rear = as_inexact(angle, front, side, rear)
    theta = jnp.abs(jnp.remainder(angle + jnp.pi, 2.0 * jnp.pi) - jnp.pi)  # folded to [0, π]
    end = jnp.where(theta <= 0.5 * jnp.pi, front, rear)
    return end * side / jnp.sqrt(side**2 * jnp.cos(theta) ** 2 + end**2 * jnp.sin(theta) ** 2)
