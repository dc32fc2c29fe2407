"""Model layer: two Kelvin fronts in series, the exact element of a two-vehicle Kelvin impact
(§3.1.3, the extension of 3.80–3.85 to unequal c/k).

Each front is a spring k_i and a damper c_i in parallel; in series they meet at a massless
joint, so both carry one force F = k_A u_A + c_A u̇_A = k_B u_B + c_B u̇_B with u_A + u_B = x.
A mass m driven by that element (the barrier form; ``jaxcrash.pair`` uses it for the relative
motion with the effective mass) is the linear three-state system z = (x, ẋ, u_A):

    u̇_A = (k_B (x − u_A) + c_B ẋ − k_A u_A)/(c_A + c_B),   m ẍ = −F,

from x = u_A = 0, ẋ = V, solved exactly as z(t) = exp(M t)·z(0). Contact ends when the force
returns to zero (the fronts cannot pull). Where c_A/k_A = c_B/k_B the joint's mode is not
excited and the element is the Kelvin one of k_c = k_A k_B/(k_A + k_B), c_c = c_A c_B/(c_A + c_B)
(3.80–3.85); otherwise it is a three-parameter element.

Registered as a pair element (``jaxcrash.models.PAIR_ELEMENTS``): fitted to both vehicles'
traces (``jaxcrash.pair.joint``) it finds each front's k and c where the records identify them.
They do where c_A/k_A ≠ c_B/k_B: the contact force's transfer function
(k_A + c_A s)(k_B + c_B s)/((k_A + k_B) + (c_A + c_B)s) has four free coefficients. It is
symmetric in the two fronts, so which front is which vehicle's is not in the accelerations.
Where the ratios are equal only the series k_c and c_c are (``extra_quantities``, which the
records determine in either case).
Pure JAX; sign convention in ``jaxcrash.models._protocol``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax
from jax.typing import ArrayLike

from . import kelvin
from ._numerics import bracketed_root
from ._protocol import Kinematics, assemble_characteristics, extend_beyond_contact, require_mass

NAME = "kelvin_series"
NEEDS_MASS = True
PARAM_UNITS = {"k_a": "N/m", "c_a": "N*s/m", "k_b": "N/m", "c_b": "N*s/m"}
#: Samples of the coarse search that brackets the element's events (common velocity, end of
#: contact, peak force) before each is refined to machine precision.
SEARCH_SAMPLES = 256


class Params(NamedTuple):
    """The two fronts: stiffness and damping of A, then of B."""

    k_a: ArrayLike
    c_a: ArrayLike
    k_b: ArrayLike
    c_b: ArrayLike


def _system(params: Params, mass: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(M, f): ż = M z and F = f·z for z = (x, ẋ, u_A)."""
    k_a, c_a, k_b, c_b = (jnp.asarray(value) for value in params)
    damping = c_a + c_b
    joint = jnp.stack([k_b, c_b, -(k_a + k_b)]) / damping  # u̇_A
    force = jnp.stack([jnp.zeros_like(k_a), jnp.zeros_like(k_a), k_a]) + c_a * joint
    zero, one = jnp.zeros_like(k_a), jnp.ones_like(k_a)
    matrix = jnp.stack([jnp.stack([zero, one, zero]), -force / mass, joint])
    return matrix, force


#: Taylor terms of exp(M t / 2^j), with j chosen so that ‖M t‖/2^j ≤ :data:`SCALED_NORM`.
TAYLOR_TERMS = 12
SCALED_NORM = 0.05
#: The most squarings: a fixed count, masked beyond j, so that reverse mode differentiates the
#: loop (enough for ‖M t‖ up to 0.05·2^30 ≈ 5e7, as :data:`MAX_POWER_STEPS` below).
MAX_SQUARINGS = 30


def _exponential(generator: jax.Array) -> jax.Array:
    """exp(G) of a 3×3 matrix by scaling and squaring: exp(G/2^j) from its Taylor series
    (error below 1e-25 relative at ‖G/2^j‖ ≤ 0.05), squared j times. One small program (JAX's
    ``expm`` evaluates several Padé orders at every call site, which made this element's
    program compile for seconds)."""
    norm = jnp.max(jnp.sum(jnp.abs(generator), axis=-1))
    squarings = jnp.clip(jnp.ceil(jnp.log2(jnp.maximum(norm, 1e-300) / SCALED_NORM)), 0.0, MAX_SQUARINGS)
    scaled = generator / 2.0**squarings

    def taylor(order: jax.Array, carry: tuple[jax.Array, jax.Array]) -> tuple[jax.Array, jax.Array]:
        term, total = carry
        term = term @ scaled / order.astype(scaled.dtype)
        return term, total + term

    identity = jnp.eye(3, dtype=generator.dtype)
    _, total = lax.fori_loop(1, TAYLOR_TERMS + 1, taylor, (identity, identity))  # a loop: a small program
    return lax.fori_loop(
        0, MAX_SQUARINGS, lambda j, square: jnp.where(j < squarings, square @ square, square), total
    )


def _state(matrix: jax.Array, v0: jax.Array, t: jax.Array) -> jax.Array:
    """z(t) = exp(M t)·(0, V, 0) at scalar t."""
    return _exponential(matrix * t)[:, 1] * v0


#: z at many times: t = h·(n + r) with h = max t/2^K, n an integer up to 2^K and 0 ≤ r < 1,
#: so exp(M t)·z0 = Π_k exp(M h 2^k)^(bit k of n) · exp(M h r)·z0: the powers once for all
#: times, then per time :data:`REMAINDER_TERMS` Taylor terms and the products, each a
#: matrix–vector one (per-time matrix exponentials cost six times as much, mostly in the fit's
#: forward-mode Jacobian). K is the fewest halvings that bring ‖M h‖ to :data:`STEP_NORM` (as
#: few squarings as the scaling-and-squaring of exp(M·max t) would do, so rounding grows no
#: more), at most :data:`MAX_POWER_STEPS` (‖M·max t‖ up to 1e8: dampers down to ~1e-3 N·s/m).
STEP_NORM = 0.1
REMAINDER_TERMS = 10
MAX_POWER_STEPS = 30


def _states(matrix: jax.Array, v0: jax.Array, t: jax.Array) -> jax.Array:
    """z at every t ≥ 0 (any shape), on the last axis."""
    flat = jnp.ravel(t)
    horizon = jnp.maximum(jnp.max(flat), jnp.finfo(flat.dtype).tiny)
    norm = jnp.max(jnp.sum(jnp.abs(matrix), axis=-1)) * horizon
    halvings = jnp.clip(jnp.ceil(jnp.log2(jnp.maximum(norm, 1e-300) / STEP_NORM)), 0.0, MAX_POWER_STEPS)
    step = horizon / 2.0**halvings
    whole = jnp.minimum(jnp.floor(flat / step), 2.0**halvings)
    remainder = flat - whole * step
    first = _exponential(matrix * step)
    _, powers = lax.scan(lambda power, _: (power @ power, power), first, None, length=MAX_POWER_STEPS + 1)

    term = jnp.zeros((flat.size, 3), matrix.dtype).at[:, 1].set(v0)
    z = term
    for order in range(1, REMAINDER_TERMS + 1):
        term = (term @ matrix.T) * (remainder[:, None] / order)
        z = z + term
    count = whole.astype(jnp.int32)  # at most 2^MAX_POWER_STEPS

    def times_power(k: jax.Array, z: jax.Array) -> jax.Array:
        return jnp.where((((count >> k) & 1) == 1)[:, None], z @ powers[k].T, z)

    z = lax.fori_loop(0, MAX_POWER_STEPS + 1, times_power, z)
    return z.reshape(*jnp.shape(t), 3)


def _approximate_end(params: Params, mass: jax.Array) -> jax.Array:
    """The end of contact of the Kelvin element of the series k and c (3.80–3.85), exact for
    equal c/k: the scale of the event search."""
    k_a, c_a, k_b, c_b = (jnp.asarray(value) for value in params)
    k, c = k_a * k_b / (k_a + k_b), c_a * c_b / (c_a + c_b)
    sigma, q = c / (2.0 * mass), k / mass - (c / (2.0 * mass)) ** 2
    root = jnp.sqrt(jnp.abs(q))
    overdamped = jnp.arctanh(jnp.minimum(root / sigma, 1.0 - 1e-12))
    t_x = jnp.where(q > 0, jnp.arctan2(root, sigma), overdamped) / root
    return 2.0 * jnp.where(jnp.abs(q) * t_x**2 < 1e-12, 1.0 / sigma, t_x)


def _first_fall(values: jax.Array, grid: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(lo, hi, found): the first interval of the grid where ``values`` falls to ≤ 0."""
    falls = values[1:] <= 0.0
    index = jnp.argmax(falls)
    return grid[index], grid[index + 1], jnp.any(falls)


#: Bisection steps of each event's refinement: its bracket is one step of the search grid, and
#: 2⁻⁴⁰ of that is far below a femtosecond.
ROOT_ITERATIONS = 40


def _end_of_contact(params: Params, v0: jax.Array, mass: jax.Array) -> tuple[jax.Array, ...]:
    """(t_f, M, f, grid, states): the end of contact F = 0, bracketed on a grid to four times the
    series Kelvin end and refined (NaN where it is not on the grid), and the grid's states."""
    matrix, force = _system(params, mass)
    grid = jnp.linspace(0.0, 4.0 * _approximate_end(params, mass), SEARCH_SAMPLES)
    states = _states(matrix, v0, grid)

    def contact_force(t: jax.Array) -> jax.Array:
        return force @ _state(matrix, v0, t)

    lo, hi, ends = _first_fall(states @ force, grid)
    t_f = jnp.where(ends, bracketed_root(contact_force, lo, hi, iterations=ROOT_ITERATIONS), jnp.nan)
    return t_f, matrix, force, grid, states


def _events(params: Params, v0: jax.Array, mass: jax.Array) -> tuple[jax.Array, ...]:
    """(t_X, t_f, t_peak, M, f): common velocity ẋ = 0, end of contact F = 0
    (:func:`_end_of_contact`) and the largest force, each refined from the grid."""
    t_f, matrix, force, grid, states = _end_of_contact(params, v0, mass)

    def velocity(t: jax.Array) -> jax.Array:
        return _state(matrix, v0, t)[1]

    def force_rate(t: jax.Array) -> jax.Array:
        return force @ (matrix @ _state(matrix, v0, t))

    lo, hi, stops = _first_fall(states[:, 1], grid)
    t_x = jnp.where(stops, bracketed_root(velocity, lo, hi, iterations=ROOT_ITERATIONS), jnp.nan)
    # The largest force: at first contact (the dampers' jump) unless the force first rises,
    # then where dF/dt falls through 0 next to the grid's largest (within its first step
    # where the force rises only briefly).
    forces = states @ force
    best = jnp.argmax(jnp.where(grid <= t_f, forces, -jnp.inf))
    rises = force_rate(grid[0]) > 0.0
    lo = grid[jnp.maximum(best - 1, 0)]
    hi = grid[jnp.minimum(best + 1, SEARCH_SAMPLES - 1)]
    t_peak = jnp.where(rises, bracketed_root(force_rate, lo, hi, iterations=ROOT_ITERATIONS), 0.0)
    return t_x, t_f, t_peak, matrix, force


def response(params: Params, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None) -> Kinematics:
    """x, ẋ from z(t) = exp(M t)·z(0) and ẍ = −F/m while the force is positive; then free.

    Args:
        params: the two fronts' k and c.
        t: times (s).
        v0: impact speed V (m/s).
        mass: the mass m the element stops (kg), required.

    Returns:
        (x, v, a) at ``t``.
    """
    mass, v0 = require_mass(NAME, mass), jnp.asarray(v0)
    t_f, matrix, force, _, _ = _end_of_contact(params, v0, mass)

    def contact(tc: jax.Array) -> Kinematics:
        z = _states(matrix, v0, tc)
        return z[..., 0], z[..., 1], -(z @ force) / mass

    return extend_beyond_contact(contact, t, t_f)


def characteristics(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """t_X (ẋ = 0), X = x(t_X), t_f (F = 0), C = x(t_f), ε = −ẋ(t_f)/V and the peak, from the
    exact solution (NaN where the element never stops the mass).

    Args:
        params: the two fronts' k and c.
        v0: impact speed V (m/s).
        mass: the mass m (kg), required.

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``).
    """
    mass, v0 = require_mass(NAME, mass), jnp.asarray(v0)
    t_x, t_f, t_peak, matrix, force = _events(params, v0, mass)
    at_x, at_f, at_peak = (_state(matrix, v0, time) for time in (t_x, t_f, t_peak))
    return assemble_characteristics(
        v0=v0,
        t_dynamic_crush=t_x,
        dynamic_crush=at_x[0],
        t_end=t_f,
        residual_crush=at_f[0],
        restitution=-at_f[1] / v0,
        peak_accel=-(force @ at_peak) / mass,
        t_peak=t_peak,
    )


def barrier_params(*, v0: float, mass: float, restitution: float) -> Params:
    """Two equal fronts whose series element is the representative Kelvin barrier pulse
    (``kelvin.barrier_params``): each front 2k, 2c.

    Args:
        v0: impact speed (m/s).
        mass: the mass the element stops (kg).
        restitution: ε.

    Returns:
        The Params.
    """
    single = kelvin.barrier_params(v0=v0, mass=mass, restitution=restitution)
    return Params(k_a=2.0 * single.k, c_a=2.0 * single.c, k_b=2.0 * single.k, c_b=2.0 * single.c)


#: Each parameter's domain, for the fitter's reparametrisation.
BOUNDS = {"k_a": (0.0, math.inf), "c_a": (0.0, math.inf), "k_b": (0.0, math.inf), "c_b": (0.0, math.inf)}
#: c_A/k_A over c_B/k_B at the fitting start: unequal, so that the joint's mode is excited and
#: the fit can tell the fronts apart (at equal ratios it cannot).
START_RATIO = 4.0


def initial_params(
    measured: Mapping[str, ArrayLike], *, v0: ArrayLike, mass: ArrayLike | None = None
) -> Params:
    """A start for fitting: the Kelvin start's k and c (``kelvin.initial_params``) as two fronts
    of stiffness 2k each and dampers in the ratio :data:`START_RATIO`, in series c.

    Args:
        measured: the measured pulse's quantities (as ``kelvin.initial_params``).
        v0: impact speed V (m/s).
        mass: the mass the element stops (kg), required.

    Returns:
        The Params (front a with the larger c/k).
    """
    k, c = kelvin.initial_params(measured, v0=v0, mass=require_mass(NAME, mass))
    return Params(k_a=2.0 * k, c_a=c * (1.0 + START_RATIO), k_b=2.0 * k, c_b=c * (1.0 + 1.0 / START_RATIO))


#: Units of :func:`extra_quantities`.
EXTRA_UNITS = {"k_series": "N/m", "c_series": "N*s/m"}


def extra_quantities(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """The element as one spring–damper over times short against its joint's relaxation, which
    the records determine whatever the fronts: with F = Z(s)·x,
    Z(s) = (k_A + c_A s)(k_B + c_B s)/((k_A + k_B) + (c_A + c_B)s) = c_c s + k_series + O(1/s),
    c_c = c_A c_B/(c_A + c_B) and k_series = (k_A c_B² + k_B c_A²)/(c_A + c_B)²; at
    c_A/k_A = c_B/k_B they are the Kelvin element's k_c = k_A k_B/(k_A + k_B) and c_c (3.80–3.85).

    Args:
        params: the two fronts' k and c.
        v0: not used.
        mass: not used.

    Returns:
        ``k_series`` (N/m) and ``c_series`` (N·s/m).
    """
    k_a, c_a, k_b, c_b = (jnp.asarray(value) for value in params)
    damping = c_a + c_b
    return {"k_series": (k_a * c_b**2 + k_b * c_a**2) / damping**2, "c_series": c_a * c_b / damping}


#: The model this element contains (at c_A/k_A = c_B/k_B): a joint fit tests against it
#: whether the records tell the fronts apart (``jaxcrash.pair.joint.NestedTest``).
NESTED_MODEL = "kelvin"
#: What a joint fit of this element says beside its numbers (``jaxcrash.pair.joint``).
PAIR_FIT_NOTE = (
    "kelvin_series: fronts a and b are told apart by their c/k (a starts with the larger); which "
    "front is which vehicle's is not in the accelerations (the element is symmetric in its fronts)"
)
