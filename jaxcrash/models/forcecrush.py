"""Model layer: direct integration of a force–crush curve F(x), §3.3 (3.150)–(3.154).

A tabulated loading curve, piecewise linear between knots (crush x_k ≥ 0 increasing, force
F_k ≥ 0), stops a mass m arriving at V: in compression m ẍ = −F(x) until the dynamic crush X
where the absorbed energy W(X) = ∫₀ˣ F dx reaches ½mV² (W is piecewise quadratic, so X is
closed form); beyond the last knot the curve holds its last force. Restitution follows an
unloading line from X to zero force at the residual crush C (Fig. 3.26):

- straight (``unloading_stiffness`` = 0): from (X, F(X)) to (C, 0) with E_r = ε²·E_a, so
  X − C = 2ε²E_a/F(X) (3.28);
- McHenry's (``unloading_stiffness`` = k2 > 0): the force drops to k2(X − C) and unloads along k2
  to C = β(X − x0) (3.42), clipped to [0, X], as ``jaxcrash.models.mchenry``.

Either way the rebound is a linear spring about C, x = C + (X − C) cos ω_u(t − t_X). The
compression time is t(x) = ∫dx/v, v = √(V² − 2W(x)/m), integrated on x = X(1 − s²) (finite at
v = 0) by the trapezoid rule on :data:`TIME_SAMPLES` points, and x(t) read back by
interpolation; the seed's force-increment scheme (3.153) is that integral stepped in ΔF. The
response is then (x, v = ±√(…), a = −F/m). jit, vmap and grad work, with respect to the knot
forces too.

On the protocol (``Params``, ``response``, ``characteristics``, ``barrier_params``) but not in
the registry: its ``Params`` hold arrays (the knots), which the fitter's per-parameter
machinery does not take yet; ``jaxcrash.pair`` takes the module itself (:func:`pair_params`: two
curves in series at equal force). :func:`from_force_crush` builds the curve from a measured
F(x) (a load-cell barrier test's, ``jaxcrash.signal.force_crush``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ._errors import ModelError, ModelKind
from ._numerics import as_inexact
from ._protocol import Kinematics, assemble_characteristics, extend_beyond_contact, require_mass

NAME = "forcecrush"
NEEDS_MASS = True
PARAM_UNITS = {
    "crush": "m",
    "force": "N",
    "restitution": "1",
    "unloading_stiffness": "N/m",
    "beta": "1",
    "x0": "m",
}
#: Points of the compression-time integral t(x).
TIME_SAMPLES = 4097


class Params(NamedTuple):
    """The loading curve's knots ``crush`` (m, from 0, increasing) and ``force`` (N, ≥ 0), of
    one length K ≥ 2; the unloading: ``restitution`` ε for the straight line
    (``unloading_stiffness`` = 0), or McHenry's line of slope ``unloading_stiffness`` k2 (N/m) to
    C = ``beta``·(X − ``x0``) (``x0`` in m)."""

    crush: ArrayLike
    force: ArrayLike
    restitution: ArrayLike = 0.0
    unloading_stiffness: ArrayLike = 0.0
    beta: ArrayLike = 1.0
    x0: ArrayLike = 0.0


def _curve(params: Params) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """(knots x_k, forces F_k, slopes s_k, energies W_k = W(x_k)), the last segment extended flat
    far beyond the last knot."""
    x = jnp.asarray(params.crush)
    f = jnp.asarray(params.force, jnp.result_type(x, params.force, float))
    x = jnp.concatenate([x, x[-1:] + 1e3 * (x[-1:] - x[:1] + 1.0)])  # held at the last force
    f = jnp.concatenate([f, f[-1:]])
    widths = jnp.diff(x)
    slopes = jnp.diff(f) / widths
    energies = jnp.concatenate([jnp.zeros(1, f.dtype), jnp.cumsum(0.5 * (f[1:] + f[:-1]) * widths)])
    return x, f, slopes, energies


def _force_at(curve, crush: jax.Array) -> jax.Array:
    x, f, _, _ = curve
    return jnp.interp(crush, x, f)


def _energy_at(curve, crush: jax.Array) -> jax.Array:
    """W(x) = W_k + F_k u + s_k u²/2 on the segment holding x, u = x − x_k."""
    x, f, slopes, energies = curve
    k = jnp.clip(jnp.searchsorted(x, crush, side="right") - 1, 0, x.shape[0] - 2)
    u = crush - x[k]
    return energies[k] + f[k] * u + 0.5 * slopes[k] * u**2


def _dynamic_crush(curve, energy: jax.Array) -> jax.Array:
    """X with W(X) = E: on the segment where W crosses E, u = 2ΔE/(F_k + √(F_k² + 2 s_k ΔE))
    (the stable root of F_k u + s_k u²/2 = ΔE)."""
    x, f, slopes, energies = curve
    k = jnp.clip(jnp.searchsorted(energies, energy, side="right") - 1, 0, x.shape[0] - 2)
    rest = energy - energies[k]
    root = jnp.sqrt(jnp.maximum(f[k] ** 2 + 2.0 * slopes[k] * rest, 0.0))
    return x[k] + 2.0 * rest / (f[k] + root)


class _Phases(NamedTuple):
    crush: jax.Array
    residual: jax.Array
    omega_unload: jax.Array
    t_x: jax.Array
    t_end: jax.Array
    times: jax.Array  # t(x) on the compression grid
    grid: jax.Array  # x on it, increasing from 0 to X


def _phases(params: Params, v0: jax.Array, mass: jax.Array) -> _Phases:
    curve = _curve(params)
    absorbed = 0.5 * mass * v0**2
    crush = _dynamic_crush(curve, absorbed)
    # t(x) on x = X(1 − s²): dt = 2Xs ds/v, finite where v → 0 (s → 0).
    s = jnp.linspace(1.0, 0.0, TIME_SAMPLES, dtype=v0.dtype)
    grid = crush * (1.0 - s**2)
    speed_sq = jnp.maximum(v0**2 - 2.0 * _energy_at(curve, grid) / mass, 0.0)
    # Near s = 0, v ≈ s·√(2F(X)X/m): the integrand 2Xs/v tends to 2X/√(2F(X)X/m).
    limit = 2.0 * crush / jnp.sqrt(2.0 * _force_at(curve, crush) * crush / mass)
    integrand = jnp.where(s > 0, 2.0 * crush * s / jnp.sqrt(jnp.where(s > 0, speed_sq, 1.0)), limit)
    steps = 0.5 * (integrand[1:] + integrand[:-1]) * (s[:-1] - s[1:])
    times = jnp.concatenate([jnp.zeros(1, v0.dtype), jnp.cumsum(steps)])
    t_x = times[-1]
    peak_force = _force_at(curve, crush)
    mchenry = jnp.asarray(params.unloading_stiffness) > 0
    eps = jnp.asarray(params.restitution)
    straight_recovery = 2.0 * eps**2 * absorbed / peak_force  # X − C with E_r = ε²E_a
    mchenry_residual = jnp.clip(jnp.asarray(params.beta) * (crush - jnp.asarray(params.x0)), 0.0, crush)
    residual = jnp.where(mchenry, mchenry_residual, crush - straight_recovery)
    recovered = crush - residual
    stiffness = jnp.where(
        mchenry, params.unloading_stiffness, peak_force / jnp.where(recovered > 0, recovered, 1.0)
    )
    omega_unload = jnp.sqrt(stiffness / mass)
    rebound = jnp.where(recovered > 0, 0.5 * jnp.pi / omega_unload, 0.0)
    return _Phases(crush, residual, omega_unload, t_x, t_x + rebound, times, grid)


def response(params: Params, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None) -> Kinematics:
    """Compression along F(x) to t_X, then the unloading spring about C to t_end (module docstring).

    Args:
        params: the curve's knots and the unloading law.
        t: times (s).
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.

    Returns:
        (x, v, a) at ``t``.
    """
    mass, v0 = require_mass(NAME, mass), jnp.asarray(v0)
    curve = _curve(params)
    phases = _phases(params, v0, mass)

    def contact(tc: jax.Array) -> Kinematics:
        loading = tc <= phases.t_x
        x_load = jnp.interp(tc, phases.times, phases.grid)
        v_load = jnp.sqrt(jnp.maximum(v0**2 - 2.0 * _energy_at(curve, x_load) / mass, 0.0))
        a_load = -_force_at(curve, x_load) / mass
        spring = phases.crush - phases.residual
        phase = phases.omega_unload * (tc - phases.t_x)
        return (
            jnp.where(loading, x_load, phases.residual + spring * jnp.cos(phase)),
            jnp.where(loading, v_load, -spring * phases.omega_unload * jnp.sin(phase)),
            jnp.where(loading, a_load, -spring * phases.omega_unload**2 * jnp.cos(phase)),
        )

    return extend_beyond_contact(contact, t, phases.t_end)


def characteristics(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> dict[str, jax.Array]:
    """X from W(X) = ½mV², t_X from the compression integral, C and ε from the unloading law,
    the peak −max F/m over the compression (at the largest knot force reached, or at X).

    Args:
        params: the curve's knots and the unloading law.
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``).
    """
    mass, v0 = require_mass(NAME, mass), jnp.asarray(v0)
    curve = _curve(params)
    phases = _phases(params, v0, mass)
    x, f, _, _ = curve
    reached = jnp.where(x <= phases.crush, f, -jnp.inf)
    at_knot = jnp.argmax(reached)
    end_force = _force_at(curve, phases.crush)
    knot_wins = reached[at_knot] > end_force
    peak_force = jnp.where(knot_wins, reached[at_knot], end_force)
    t_peak = jnp.where(knot_wins, jnp.interp(x[at_knot], phases.grid, phases.times), phases.t_x)
    spring = phases.crush - phases.residual
    return assemble_characteristics(
        v0=v0,
        t_dynamic_crush=phases.t_x,
        dynamic_crush=phases.crush,
        t_end=phases.t_end,
        residual_crush=phases.residual,
        restitution=spring * phases.omega_unload / v0,
        peak_accel=-peak_force / mass,
        t_peak=t_peak,
    )


def _absorbed_at_force(curve, force: jax.Array) -> jax.Array:
    """The energy a non-decreasing curve has absorbed when its force reaches ``force``."""
    x, f, _, _ = curve
    return _energy_at(curve, jnp.interp(force, f, x))


def pair_params(
    params_a: Params, params_b: Params, *, mass_a: ArrayLike, mass_b: ArrayLike, closing_speed: ArrayLike
) -> Params:
    """Two vehicles' curves in series at equal force (§3.3; ``jaxcrash.pair``): at each force the
    crushes add, x(F) = x_A(F) + x_B(F), on the union of the two curves' knot forces; the pair
    unloads straight with ε² = (E_A ε_A² + E_B ε_B²)/(E_A + E_B) (3.30), E_i what each curve has
    absorbed at the pair's peak force, which the closing speed and m_c (3.17) set.

    Args:
        params_a: vehicle A's curve (straight unloading; forces non-decreasing in crush).
        params_b: vehicle B's.
        mass_a: A's mass (kg).
        mass_b: B's mass (kg).
        closing_speed: V_R (m/s).

    Returns:
        The series curve's Params, which the relative motion α = x_A − x_B follows.

    Raises:
        ModelError: concrete curves whose force falls somewhere (no one crush per force) or with
            McHenry's unloading (``ModelKind.INCONSISTENT_PAIR``).
    """
    for label, params in (("A", params_a), ("B", params_b)):
        forces, stiffness = jnp.asarray(params.force), jnp.asarray(params.unloading_stiffness)
        if isinstance(forces, jax.core.Tracer) or isinstance(stiffness, jax.core.Tracer):
            continue
        if bool(jnp.any(jnp.diff(forces) < 0)) or bool(stiffness > 0):
            raise ModelError(
                f"forcecrush pair: vehicle {label}'s curve must have forces non-decreasing in crush and the "
                "straight unloading: two curves in series share one force, so each needs one crush per force",
                ModelKind.INCONSISTENT_PAIR,
            )
    curve_a, curve_b = _curve(params_a), _curve(params_b)
    # The union of the two curves' knot forces, each knot's crush on both curves, added.
    levels = jnp.sort(jnp.concatenate([jnp.asarray(params_a.force), jnp.asarray(params_b.force)]))
    top = jnp.minimum(levels[-1], jnp.minimum(curve_a[1][-1], curve_b[1][-1]))
    levels = jnp.minimum(levels, top)
    crush = jnp.interp(levels, curve_a[1][:-1], curve_a[0][:-1]) + jnp.interp(
        levels, curve_b[1][:-1], curve_b[0][:-1]
    )
    series = Params(crush=crush, force=levels)
    mass_a, mass_b, speed = as_inexact(mass_a, mass_b, closing_speed)
    effective = mass_a * mass_b / (mass_a + mass_b)
    combined = _curve(series)
    peak = _force_at(combined, _dynamic_crush(combined, 0.5 * effective * speed**2))
    energy_a, energy_b = _absorbed_at_force(curve_a, peak), _absorbed_at_force(curve_b, peak)
    eps_a, eps_b = jnp.asarray(params_a.restitution), jnp.asarray(params_b.restitution)
    eps = jnp.sqrt((energy_a * eps_a**2 + energy_b * eps_b**2) / (energy_a + energy_b))
    return series._replace(restitution=eps)


def linear_params(stiffness: float, *, extent: float = 2.0, restitution: float = 0.0) -> Params:
    """A linear curve F = k·x (Campbell's spring, 3.3) over [0, extent], straight unloading.

    Args:
        stiffness: k (N/m).
        extent: the last knot (m).
        restitution: ε of the straight unloading.

    Returns:
        The Params.
    """
    return Params(
        crush=np.array([0.0, extent]), force=np.array([0.0, stiffness * extent]), restitution=restitution
    )


#: The representative barrier curve: Campbell's spring whose plastic pulse stops the vehicle in 70 ms.
BARRIER_T_DYNAMIC_CRUSH_S = 0.070


def barrier_params(*, v0: float, mass: float, restitution: float) -> Params:
    """A linear curve (k = m(π/2t_X)², t_X = 70 ms, as ``campbell.barrier_params``) with the
    straight unloading of restitution ε.

    Args:
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg).
        restitution: ε.

    Returns:
        The Params.
    """
    stiffness = mass * (0.5 * np.pi / BARRIER_T_DYNAMIC_CRUSH_S) ** 2
    return linear_params(stiffness, extent=4.0 * v0 * np.sqrt(mass / stiffness), restitution=restitution)


def from_force_crush(
    crush: ArrayLike, force: ArrayLike, *, knots: int = 25, restitution: float = 0.0
) -> Params:
    """The loading curve of a measured F(x) (e.g. ``jaxcrash.signal.force_crush`` of a load-cell
    barrier test): its compression branch (up to the largest crush), as the force's mean over
    ``knots`` − 1 equal bins of crush, at the bins' centres, from F = 0 at x = 0.

    Args:
        crush: the vehicle's crush (m) over the contact, in time order.
        force: the barrier force (N) at the same times.
        knots: the knots of the curve.
        restitution: ε of the straight unloading (e.g. the test's measured one).

    Returns:
        The Params.
    """
    crush, force = (np.asarray(value, float) for value in as_inexact(crush, force))
    loading = slice(0, int(np.argmax(crush)) + 1)
    x, f = crush[loading], np.maximum(force[loading], 0.0)
    edges = np.linspace(0.0, float(x.max()), knots)
    centres, means = [0.0], [0.0]
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (x >= lo) & (x <= hi)
        if inside.any():
            centres.append(0.5 * (lo + hi))
            means.append(float(np.mean(f[inside])))
    return Params(crush=np.asarray(centres), force=np.asarray(means), restitution=restitution)
