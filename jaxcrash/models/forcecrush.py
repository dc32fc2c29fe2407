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

Two forms of one curve, which every function here takes:

- :class:`Curve`: any knots (arrays) and either unloading law — a measured F(x)
  (:func:`from_force_crush`; ``jaxcrash.reconstruct.curves.from_barrier_test`` reads it from a
  load-cell barrier test), a linear spring (:func:`linear_params`), two curves in series
  (:func:`pair_params`);
- :class:`Params`, the fitted form on the registry (``jaxcrash fit --model forcecrush``):
  :data:`KNOTS` forces at equally spaced crushes from 0 to ``extent``, straight unloading of
  restitution ε — a free-form F(x) of scalar parameters, so the fitter's bounds, starts,
  errors and reports treat each knot like any model's parameter. Its fits carry a smoothness
  penalty (:func:`penalty`): a free curve follows the pulse's oscillations with knots that
  alternate high and low.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ..units import STANDARD_GRAVITY
from ._errors import ModelError, ModelKind
from ._numerics import as_inexact
from ._protocol import (
    CHARACTERISTIC_UNITS,
    Kinematics,
    assemble_characteristics,
    extend_beyond_contact,
    require_mass,
)

NAME = "forcecrush"
NEEDS_MASS = True
#: Knots of the fitted form :class:`Params` (equally spaced from 0 to ``extent``).
KNOTS = 9
#: The fitted form's knot forces, by field name.
FORCE_FIELDS = tuple(f"force_{k}" for k in range(KNOTS))
PARAM_UNITS = {"extent": "m", **dict.fromkeys(FORCE_FIELDS, "N"), "restitution": "1"}
#: The fitted form's domain: a positive extent and forces, 0 < ε < 1.
BOUNDS = {
    "extent": (0.0, math.inf),
    **dict.fromkeys(FORCE_FIELDS, (0.0, math.inf)),
    "restitution": (0.0, 1.0),
}
#: The unit of each :class:`Curve` field.
CURVE_UNITS = {
    "crush": "m",
    "force": "N",
    "restitution": "1",
    "unloading_stiffness": "N/m",
    "beta": "1",
    "x0": "m",
}
#: The fitter's default weight w_p of :func:`penalty` (``jaxcrash.fit``'s ``penalty_weight``):
#: a bend F_{k−1} − 2F_k + F_{k+1} = m·g at one knot costs as much as a 1 g misfit at w_p² = 9
#: samples (on test 10146 it costs the fit 0.56 g of RMSE against none and keeps the knots
#: from alternating; README, "Force–crush curves").
PENALTY_WEIGHT = 3.0
#: Points of the compression-time integral t(x).
TIME_SAMPLES = 4097


class Curve(NamedTuple):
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


class Params(NamedTuple):
    """The fitted form: forces ``force_k`` (N) at the crushes k·``extent``/(KNOTS − 1) (m),
    the curve held at ``force_8`` beyond ``extent``, and the straight unloading's ``restitution``."""

    extent: ArrayLike
    force_0: ArrayLike
    force_1: ArrayLike
    force_2: ArrayLike
    force_3: ArrayLike
    force_4: ArrayLike
    force_5: ArrayLike
    force_6: ArrayLike
    force_7: ArrayLike
    force_8: ArrayLike
    restitution: ArrayLike


def as_curve(params: Params | Curve) -> Curve:
    """The :class:`Curve` of either form.

    Args:
        params: a :class:`Curve` (returned as it is) or the fitted form :class:`Params`.

    Returns:
        The Curve: the knots k·extent/(KNOTS − 1) with their forces, straight unloading.
    """
    if isinstance(params, Curve):
        return params
    forces = jnp.stack(as_inexact(*(getattr(params, field) for field in FORCE_FIELDS)))
    extent = jnp.asarray(params.extent, forces.dtype)
    return Curve(
        crush=extent * jnp.linspace(0.0, 1.0, KNOTS, dtype=forces.dtype),
        force=forces,
        restitution=params.restitution,
    )


def _curve(params: Params | Curve) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """(knots x_k, forces F_k, slopes s_k, energies W_k = W(x_k)), the last segment extended flat
    far beyond the last knot."""
    params = as_curve(params)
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


def _unloading(params: Curve, crush: jax.Array, force: jax.Array, energy: jax.Array):
    """(residual crush C, compliance 1/k of the unloading line) of a curve unloaded from
    (``crush``, ``force``) having absorbed ``energy``: McHenry's line (3.42) or the straight one
    with E_r = ε²E_a (3.28)."""
    mchenry = jnp.asarray(params.unloading_stiffness) > 0
    straight_recovery = 2.0 * jnp.asarray(params.restitution) ** 2 * energy / force
    mchenry_residual = jnp.clip(jnp.asarray(params.beta) * (crush - jnp.asarray(params.x0)), 0.0, crush)
    residual = jnp.where(mchenry, mchenry_residual, crush - straight_recovery)
    stiffness = jnp.where(mchenry, params.unloading_stiffness, 1.0)
    compliance = jnp.where(mchenry, 1.0 / stiffness, straight_recovery / force)
    return residual, compliance


class _Phases(NamedTuple):
    crush: jax.Array
    residual: jax.Array
    omega_unload: jax.Array
    t_x: jax.Array
    t_end: jax.Array
    times: jax.Array  # t(x) on the compression grid
    grid: jax.Array  # x on it, increasing from 0 to X


def _phases(params: Params | Curve, v0: jax.Array, mass: jax.Array) -> _Phases:
    params = as_curve(params)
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
    residual, compliance = _unloading(params, crush, _force_at(curve, crush), absorbed)
    recovered = crush - residual
    stiffness = 1.0 / jnp.where(compliance > 0, compliance, 1.0)
    omega_unload = jnp.sqrt(stiffness / mass)
    rebound = jnp.where(recovered > 0, 0.5 * jnp.pi / omega_unload, 0.0)
    return _Phases(crush, residual, omega_unload, t_x, t_x + rebound, times, grid)


@jax.jit  # one program per eager call, not op-by-op compiles of its many small steps
def response(
    params: Params | Curve, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None
) -> Kinematics:
    """Compression along F(x) to t_X, then the unloading spring about C to t_end (module docstring).

    Args:
        params: the curve (either form).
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


@jax.jit  # as response (a jitted dict comes back sorted: characteristics restores the order)
def _characteristics(params: Params | Curve, v0: ArrayLike, mass: ArrayLike) -> dict[str, jax.Array]:
    mass, v0 = jnp.asarray(mass), jnp.asarray(v0)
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


def characteristics(
    params: Params | Curve, *, v0: ArrayLike, mass: ArrayLike | None = None
) -> dict[str, jax.Array]:
    """X from W(X) = ½mV², t_X from the compression integral, C and ε from the unloading law,
    the peak −max F/m over the compression (at the largest knot force reached, or at X).

    Args:
        params: the curve (either form).
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.

    Returns:
        The characteristics (keys of ``CHARACTERISTIC_UNITS``).
    """
    found = _characteristics(params, v0, require_mass(NAME, mass))
    return {key: found[key] for key in CHARACTERISTIC_UNITS}


def _absorbed_at_force(curve, force: jax.Array) -> jax.Array:
    """The energy a non-decreasing curve has absorbed when its force reaches ``force``."""
    x, f, _, _ = curve
    return _energy_at(curve, jnp.interp(force, f, x))


def pair_params(
    params_a: Params | Curve,
    params_b: Params | Curve,
    *,
    mass_a: ArrayLike,
    mass_b: ArrayLike,
    closing_speed: ArrayLike,
) -> Curve:
    """Two vehicles' curves in series at equal force (§3.3; ``jaxcrash.pair``): at each force the
    crushes add, x(F) = x_A(F) + x_B(F), on the union of the two curves' knot forces. At the
    pair's peak force F_p (which the closing speed and m_c (3.17) set) each vehicle has crushed
    X_i and unloads along its own line (straight with E_r = ε_i²E_i, or McHenry's to
    C_i = β_i(X_i − x0_i)); at equal force their compliances add, so the pair unloads along one
    line of slope 1/(1/k_A + 1/k_B) to C_A + C_B. Both straight, this is the straight unloading
    with ε² = (E_A ε_A² + E_B ε_B²)/(E_A + E_B) (3.30), which the Curve carries as its
    ``restitution``.

    Args:
        params_a: vehicle A's curve (either form; forces non-decreasing in crush).
        params_b: vehicle B's.
        mass_a: A's mass (kg).
        mass_b: B's mass (kg).
        closing_speed: V_R (m/s).

    Returns:
        The series Curve, which the relative motion α = x_A − x_B follows.

    Raises:
        ModelError: concrete curves whose force falls somewhere (no one crush per force;
            ``ModelKind.INCONSISTENT_PAIR``).
    """
    params_a, params_b = as_curve(params_a), as_curve(params_b)
    for label, params in (("A", params_a), ("B", params_b)):
        forces = jnp.asarray(params.force)
        if not isinstance(forces, jax.core.Tracer) and bool(jnp.any(jnp.diff(forces) < 0)):
            raise ModelError(
                f"forcecrush pair: vehicle {label}'s curve must have forces non-decreasing in crush: "
                "two curves in series share one force, so each needs one crush per force",
                ModelKind.INCONSISTENT_PAIR,
            )
    curve_a, curve_b = _curve(params_a), _curve(params_b)
    # The union of the two curves' knot forces, each knot's crush on both curves, added.
    levels = jnp.sort(jnp.concatenate([jnp.asarray(curve_a[1][:-1]), jnp.asarray(curve_b[1][:-1])]))
    top = jnp.minimum(curve_a[1][-1], curve_b[1][-1])
    levels = jnp.minimum(levels, top)

    def crush_at(curve, force):
        return jnp.interp(force, curve[1][:-1], curve[0][:-1])

    crush = crush_at(curve_a, levels) + crush_at(curve_b, levels)
    mass_a, mass_b, speed = as_inexact(mass_a, mass_b, closing_speed)
    effective = mass_a * mass_b / (mass_a + mass_b)
    combined = _curve(Curve(crush=crush, force=levels))
    mutual = _dynamic_crush(combined, 0.5 * effective * speed**2)
    peak = _force_at(combined, mutual)
    crush_a, crush_b = crush_at(curve_a, peak), crush_at(curve_b, peak)
    energy_a, energy_b = _energy_at(curve_a, crush_a), _energy_at(curve_b, crush_b)
    residual_a, compliance_a = _unloading(params_a, crush_a, peak, energy_a)
    residual_b, compliance_b = _unloading(params_b, crush_b, peak, energy_b)
    compliance = compliance_a + compliance_b
    eps_a, eps_b = jnp.asarray(params_a.restitution), jnp.asarray(params_b.restitution)
    eps = jnp.sqrt((energy_a * eps_a**2 + energy_b * eps_b**2) / (energy_a + energy_b))
    return Curve(
        crush=crush,
        force=levels,
        restitution=eps,
        # No recovery at all (two plastic straight unloadings) is the straight law at ε = 0.
        unloading_stiffness=jnp.where(compliance > 0, 1.0 / jnp.where(compliance > 0, compliance, 1.0), 0.0),
        beta=jnp.ones_like(peak),
        x0=mutual - residual_a - residual_b,
    )


def linear_params(stiffness: float, *, extent: float = 2.0, restitution: float = 0.0) -> Curve:
    """A linear curve F = k·x (Campbell's spring, 3.3) over [0, extent], straight unloading.

    Args:
        stiffness: k (N/m).
        extent: the last knot (m).
        restitution: ε of the straight unloading.

    Returns:
        The Curve.
    """
    return Curve(
        crush=np.array([0.0, extent]), force=np.array([0.0, stiffness * extent]), restitution=restitution
    )


#: The representative barrier curve: Campbell's spring whose plastic pulse stops the vehicle in 70 ms.
BARRIER_T_DYNAMIC_CRUSH_S = 0.070


def barrier_params(*, v0: float, mass: float, restitution: float) -> Params:
    """The fitted form of a curve F = F0 + k·x with Campbell's barrier stiffness
    (k = m(π/2t_X)², t_X = 70 ms, as ``campbell.barrier_params``) and an initial force F0 of a
    tenth of that spring's peak (a barrier test's load cells show one), with the straight
    unloading of restitution ε; its knots span 1.25 × the spring's crush, so the dynamic crush
    falls inside the last segment.

    Args:
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg).
        restitution: ε.

    Returns:
        The Params.
    """
    stiffness = mass * (0.5 * np.pi / BARRIER_T_DYNAMIC_CRUSH_S) ** 2
    spring_crush = v0 * math.sqrt(mass / stiffness)
    extent = 1.25 * spring_crush
    forces = stiffness * (0.1 * spring_crush + extent * np.linspace(0.0, 1.0, KNOTS))
    return Params._make([extent, *(float(force) for force in forces), restitution])


def initial_params(
    measured: Mapping[str, ArrayLike], *, v0: ArrayLike, mass: ArrayLike | None = None
) -> Params:
    """A start for fitting: knots over 1.1 × the measured X, forces rising linearly from ½ to
    3/2 of the mean force ½mV²/X that stops the vehicle there, the measured ε (traced-safe).

    The measured end of the pulse gives X ≈ V·t_end/2 when the record never shows the vehicle
    stop; an undefined ε starts at 0.1.

    Args:
        measured: the measured pulse's quantities (``dynamic_crush``, ``t_end``, ``restitution``).
        v0: impact speed V (m/s).
        mass: vehicle mass m (kg), required.

    Returns:
        The Params.
    """
    mass, v0 = require_mass(NAME, mass), jnp.asarray(v0)
    crush = jnp.asarray(measured["dynamic_crush"])
    crush = jnp.where(jnp.isfinite(crush) & (crush > 0), crush, 0.5 * v0 * jnp.asarray(measured["t_end"]))
    mean_force = 0.5 * mass * v0**2 / crush
    forces = mean_force * (0.5 + jnp.linspace(0.0, 1.0, KNOTS, dtype=mean_force.dtype))
    eps = jnp.asarray(measured["restitution"])
    eps = jnp.where(jnp.isfinite(eps), jnp.clip(eps, 0.02, 0.9), 0.1)
    return Params._make([1.1 * crush, *(forces[k] for k in range(KNOTS)), eps])


def penalty(params: Params, *, v0: ArrayLike, mass: ArrayLike | None = None) -> jax.Array:
    """The smoothness penalty of the fitted form, as residuals the fitter adds to the pulse's
    (g, like an acceleration residual) with the weight w_p (:data:`PENALTY_WEIGHT` by default):
    (F_{k−1} − 2F_k + F_{k+1})/(m·g) at each inner knot, a discrete second derivative of F(x) —
    a prior that the curve bends only where the pulse says so.

    Args:
        params: the fitted form.
        v0: impact speed (m/s), not used.
        mass: vehicle mass m (kg), required.

    Returns:
        KNOTS − 2 residuals (g).
    """
    mass = require_mass(NAME, mass)
    forces = jnp.stack(as_inexact(*(getattr(params, field) for field in FORCE_FIELDS)))
    bends = forces[:-2] - 2.0 * forces[1:-1] + forces[2:]
    return bends / (mass * STANDARD_GRAVITY)


def from_force_crush(
    crush: ArrayLike, force: ArrayLike, *, knots: int = 25, restitution: float = 0.0
) -> Curve:
    """The loading curve of a measured F(x) (e.g. ``jaxcrash.signal.force_crush`` of a load-cell
    barrier test): its compression branch (up to the largest crush), as the force's mean over
    ``knots`` − 1 equal bins of crush, at the bins' centres, from F = 0 at x = 0.

    Args:
        crush: the vehicle's crush (m) over the contact, in time order.
        force: the barrier force (N) at the same times.
        knots: the knots of the curve.
        restitution: ε of the straight unloading (e.g. the test's measured one).

    Returns:
        The Curve.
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
    return Curve(crush=np.asarray(centres), force=np.asarray(means), restitution=restitution)
