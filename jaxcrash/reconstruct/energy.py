"""Reconstruction layer: crush → energy → speed (§3.1.1, 3.1–3.34, 3.146, 3.154).

A measured residual crush profile (2 to 6 depths evenly spaced across the crushed width L, as
NHTSA's DPD1–DPD6 over LENCNT) and a stiffness give the energy the structure absorbed, (3.16)
integrated exactly for a profile linear between its points (``campbell.absorbed_energy``); the
energy gives the energy-equivalent speed EES = √(2E/m), and with a restitution the equivalent
test speed ETS = EES/√(1 − ε²) (3.34), ε taken from the speed itself by the correlation (3.154)
when not known. Two vehicles share their absorbed energies: ½ m_c V_R² (1 − ε²) = E_A + E_B
gives the closing speed along the PDOF, and each vehicle's ΔV follows by its mass reduction
factor, momentum kept exactly.

The stiffness comes as Campbell's speed–crush line V = b0 + b1·C (3.11) with A = (m/L) b0 b1,
B = (m/L) b1², G = A²/(2B) = (m/L) b0²/2 (3.15): from one barrier test (its speed, mass and crush
profile, b0 assumed: :data:`DEFAULT_NO_DAMAGE_SPEED`), or fitted over several (least squares).
For a profile that is not uniform, b1 is the one whose absorbed energy is the test's kinetic
energy (the mean of (b0 + b1 C)² over the width equals V²), so a test gives back its own
speed exactly; for a uniform crush it is (V − b0)/C.

McHenry's residual-crush route (3.41–3.47) gives the same energy as Campbell's by
construction (3.41), and Macmillan's C → ε → V is ``macmillan_pair.barrier_equivalent_speed``
(3.146). Pure JAX where numbers are traced; the profile's cleaning (:func:`measured_profile`)
is Python, on concrete data, before any of it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.typing import ArrayLike

from ..models import campbell
from ..models._numerics import as_inexact
from ..pair import reduction_factors
from .errors import ReconstructionError, ReconstructionKind

__all__ = [
    "DEFAULT_NO_DAMAGE_SPEED",
    "ETS_ITERATIONS",
    "RESTITUTION_SPEED_RANGE",
    "MeasuredProfile",
    "PairSpeeds",
    "SpeedLine",
    "SpeedLineFit",
    "closing_speed_from_energy",
    "correlated_restitution",
    "energy_equivalent_speed",
    "equivalent_test_speed",
    "iterated_test_speed",
    "measured_profile",
    "restitution_at_speed",
    "speed_line_from_barrier",
    "speed_line_regression",
]

#: b0, the speed below which a barrier impact leaves no residual crush: 8 km/h (2.22 m/s), the
#: usual assumption for passenger cars when one barrier test gives the line (override it).
DEFAULT_NO_DAMAGE_SPEED = 8.0 / 3.6
#: Speeds (m/s) where jaxcrash uses the restitution correlation (3.154): it is fitted to
#: barrier tests at low speed (0.60 at rest, 0.24 at 5 m/s, 0.09 at 10 m/s) and falls towards
#: 0 faster than tests do beyond full-frontal test speeds (0.010 at 56 km/h, where test 10146
#: measured 0.16); the seed gives no range, so jaxcrash takes it up to 56 km/h and refuses it
#: beyond.
RESTITUTION_SPEED_RANGE = (0.0, 56.0 / 3.6)
#: Fixed-point steps of ETS = EES/√(1 − ε(ETS)²): ε(V) ≤ 0.6 and |dε/dV| ≤ 0.15 s/m make it a
#: contraction that settles to machine precision well within these.
ETS_ITERATIONS = 40


class MeasuredProfile(NamedTuple):
    """A crush profile ready to integrate: ``depths_m`` evenly spaced across ``width_m`` (SI),
    and ``notes``, what cleaning did (points missing, negative depths set to 0)."""

    depths_m: np.ndarray
    width_m: float
    notes: tuple[str, ...]


def measured_profile(
    depths: Sequence[float | None], width: float | None, *, source: str = "crush profile"
) -> MeasuredProfile:
    """Cleans a measured crush profile (Python, concrete): the points up to the last measured
    one, evenly spaced across the width; a missing point linearly interpolated from its
    neighbours (a missing end point takes the nearest measured depth); a negative depth (an
    outward bulge, which absorbs no energy) set to 0. Each such change is noted.

    Args:
        depths: the crush depths (m) as measured, ``None`` where not measured.
        width: the crushed width L (m).
        source: what the profile is, for messages (e.g. ``"test 10146 vehicle 1"``).

    Returns:
        The :class:`MeasuredProfile`.

    Raises:
        ReconstructionError: fewer than 2 measured points, or a width that is missing or not
            positive (``ReconstructionKind.PROFILE``).
    """
    listed = list(depths)
    while listed and listed[-1] is None:
        listed.pop()
    measured = [(i, float(d)) for i, d in enumerate(listed) if d is not None and math.isfinite(d)]
    if len(measured) < 2:
        raise ReconstructionError(
            f"{source}: {len(measured)} measured crush depth(s); a profile needs at least 2",
            ReconstructionKind.PROFILE,
        )
    if width is None or not (math.isfinite(width) and width > 0):
        raise ReconstructionError(
            f"{source}: the crushed width must be positive, got {width!r}", ReconstructionKind.PROFILE
        )
    notes = []
    positions, values = zip(*measured)
    missing = [i + 1 for i in range(len(listed)) if i not in positions]
    filled = np.interp(np.arange(len(listed)), positions, values)
    if missing:
        notes.append(f"{source}: point(s) {', '.join(map(str, missing))} not measured, interpolated")
    negative = [i + 1 for i, value in enumerate(filled) if value < 0]
    if negative:
        notes.append(
            f"{source}: negative depth at point(s) {', '.join(map(str, negative))} set to 0 "
            "(an outward bulge absorbs no energy)"
        )
    return MeasuredProfile(np.maximum(filled, 0.0), float(width), tuple(notes))


class SpeedLine(NamedTuple):
    """Campbell's speed–crush line V = b0 + b1·C (3.11) of a vehicle of mass m over a crushed
    width L, and its crush coefficients (3.15): ``b0`` (m/s), ``b1`` (1/s), ``A`` (N/m), ``B``
    (N/m²), ``G`` (J/m)."""

    b0: jax.Array
    b1: jax.Array
    A: jax.Array
    B: jax.Array
    G: jax.Array


def _speed_line(b0: jax.Array, b1: jax.Array, mass: jax.Array, width: jax.Array) -> SpeedLine:
    A, B = campbell.coefficients_from_speed_line(b0, b1, mass, width)
    return SpeedLine(b0, b1, A, B, campbell.no_damage_energy(A, B))


def _profile_moments(depths: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The width-means ⟨C⟩ and ⟨C²⟩ of a profile linear between evenly spaced points."""
    left, right = depths[..., :-1], depths[..., 1:]
    mean = jnp.mean(0.5 * (left + right), axis=-1)
    mean_square = jnp.mean((left**2 + left * right + right**2) / 3.0, axis=-1)
    return mean, mean_square


def speed_line_from_barrier(
    *,
    speed: ArrayLike,
    mass: ArrayLike,
    depths: ArrayLike,
    width: ArrayLike,
    no_damage_speed: ArrayLike = DEFAULT_NO_DAMAGE_SPEED,
) -> SpeedLine:
    """The speed–crush line of a full-frontal rigid-barrier test: b0 given, b1 the positive root
    of ⟨(b0 + b1 C)²⟩ = V², i.e. ⟨C²⟩b1² + 2b0⟨C⟩b1 + b0² − V² = 0, so that the profile's
    absorbed energy (3.16) is ½mV² (module docstring); (V − b0)/C for a uniform crush.

    Args:
        speed: the test's impact speed V (m/s).
        mass: the test mass m (kg).
        depths: its residual crush profile (m), evenly spaced across the width (last axis).
        width: the crushed width L (m).
        no_damage_speed: b0 (m/s), :data:`DEFAULT_NO_DAMAGE_SPEED` unless known.

    Returns:
        The :class:`SpeedLine` (for that mass and width).
    """
    speed, mass, width, b0 = as_inexact(speed, mass, width, no_damage_speed)
    mean, mean_square = _profile_moments(jnp.asarray(depths, speed.dtype))
    b1 = (-b0 * mean + jnp.sqrt((b0 * mean) ** 2 + mean_square * (speed**2 - b0**2))) / mean_square
    return _speed_line(b0, b1, mass, width)


class SpeedLineFit(NamedTuple):
    """The least-squares line V = b0 + b1·C over several tests: the line's b0 and b1 with their
    standard errors (b0's 0 where it was held), the residual standard deviation (m/s) and the
    number of tests."""

    b0: float
    b1: float
    b0_stderr: float
    b1_stderr: float
    residual_sd: float
    n_tests: int


def speed_line_regression(
    speeds: Sequence[float], crushes: Sequence[float], *, no_damage_speed: float | None = None
) -> SpeedLineFit:
    """Fits V = b0 + b1·C (3.11) to several tests of one vehicle (their impact speeds and mean
    residual crushes), by ordinary least squares; with ``no_damage_speed`` b0 is held there and
    b1 alone is fitted. Errors from σ²(XᵀX)⁻¹, σ² the residual variance.

    Args:
        speeds: the tests' impact speeds (m/s).
        crushes: their mean residual crushes (m).
        no_damage_speed: a b0 to hold (m/s), or None to fit it.

    Returns:
        The :class:`SpeedLineFit`.

    Raises:
        ReconstructionError: fewer tests than the line's free parameters plus one
            (``ReconstructionKind.STIFFNESS``).
    """
    v, c = np.asarray(speeds, float), np.asarray(crushes, float)
    held = no_damage_speed is not None
    free = 1 if held else 2
    if v.shape != c.shape or v.size < free + 1:
        raise ReconstructionError(
            f"a speed–crush regression with {'b0 held' if held else 'b0 and b1 free'} needs at least "
            f"{free + 1} tests of one speed and crush each, got {v.size} speeds and {c.size} crushes",
            ReconstructionKind.STIFFNESS,
        )
    design = c[:, None] if held else np.column_stack([np.ones_like(c), c])
    target = v - (no_damage_speed or 0.0)
    solution, *_ = np.linalg.lstsq(design, target, rcond=None)
    residuals = target - design @ solution
    variance = float(residuals @ residuals) / (v.size - free)
    covariance = variance * np.linalg.inv(design.T @ design)
    errors = np.sqrt(np.diag(covariance))
    if no_damage_speed is not None:
        return SpeedLineFit(
            float(no_damage_speed), float(solution[0]), 0.0, float(errors[0]), math.sqrt(variance), v.size
        )
    return SpeedLineFit(
        float(solution[0]),
        float(solution[1]),
        float(errors[0]),
        float(errors[1]),
        math.sqrt(variance),
        v.size,
    )


def energy_equivalent_speed(energy: ArrayLike, mass: ArrayLike) -> jax.Array:
    """EES = √(2E/m), the barrier speed at which the vehicle would absorb E.

    Args:
        energy: the absorbed energy E (J).
        mass: the vehicle's mass m (kg).

    Returns:
        EES (m/s).
    """
    energy, mass = as_inexact(energy, mass)
    return jnp.sqrt(2.0 * energy / mass)


def _antonetti(speed: jax.Array) -> jax.Array:
    """The formula of (3.154), at any speed."""
    return 0.5992 * jnp.exp(-0.2508 * speed + 0.01934 * speed**2 - 0.001279 * speed**3)


def _in_range(speed: Any) -> Any:
    low, high = RESTITUTION_SPEED_RANGE
    return (speed >= low) & (speed <= high)


def correlated_restitution(speed: ArrayLike) -> jax.Array:
    """ε(V) of (3.154) (:func:`restitution_at_speed`) for traced speeds: NaN outside
    :data:`RESTITUTION_SPEED_RANGE`, no error.

    Args:
        speed: the barrier impact speed V (m/s).

    Returns:
        ε, or NaN.
    """
    (speed,) = as_inexact(speed)
    return jnp.where(_in_range(speed), _antonetti(speed), jnp.nan)


def iterated_test_speed(ees: ArrayLike) -> jax.Array:
    """ETS = EES/√(1 − ε(ETS)²) with ε from (3.154), by :data:`ETS_ITERATIONS` fixed-point steps,
    for traced numbers: NaN where the ETS lies outside :data:`RESTITUTION_SPEED_RANGE`.

    Args:
        ees: the energy-equivalent speed (m/s).

    Returns:
        ETS (m/s), or NaN.
    """
    speed = _fixed_point(*as_inexact(ees))
    return jnp.where(_in_range(speed), speed, jnp.nan)


def _fixed_point(ees: jax.Array) -> jax.Array:
    """The fixed point of V = EES/√(1 − ε(V)²) on the formula of (3.154), any speed."""

    def step(_: int, speed: jax.Array) -> jax.Array:
        return ees / jnp.sqrt(1.0 - _antonetti(speed) ** 2)

    return lax.fori_loop(0, ETS_ITERATIONS, step, ees)


def _require_in_range(speed: jax.Array) -> None:
    """A concrete speed outside the correlation's range is an error."""
    if isinstance(speed, jax.core.Tracer):
        return
    values = np.asarray(speed)
    if np.any(~np.asarray(_in_range(values))):
        raise ReconstructionError(
            "the restitution correlation (3.154) holds for barrier speeds up to "
            f"{RESTITUTION_SPEED_RANGE[1] * 3.6:.0f} km/h; got {np.nanmax(values) * 3.6:.1f} km/h: "
            "give the restitution",
            ReconstructionKind.OUT_OF_RANGE,
        )


def restitution_at_speed(speed: ArrayLike) -> jax.Array:
    """ε(V) = 0.5992·exp(−0.2508V + 0.01934V² − 0.001279V³), V in m/s (3.154; Antonetti 1998),
    a barrier-test correlation for low speeds (:data:`RESTITUTION_SPEED_RANGE`).

    Args:
        speed: the barrier impact speed V (m/s).

    Returns:
        ε; NaN outside :data:`RESTITUTION_SPEED_RANGE` under tracing.

    Raises:
        ReconstructionError: a concrete speed outside the range (``ReconstructionKind.OUT_OF_RANGE``).
    """
    (speed,) = as_inexact(speed)
    _require_in_range(speed)
    return correlated_restitution(speed)


def equivalent_test_speed(ees: ArrayLike, restitution: ArrayLike | None = None) -> jax.Array:
    """ETS = EES/√(1 − ε²) (3.34), with ε given or, when None, ε(ETS) from (3.154)
    (:func:`iterated_test_speed`; the result must lie in its range).

    Args:
        ees: the energy-equivalent speed (m/s).
        restitution: ε in [0, 1), or None for the correlation.

    Returns:
        ETS (m/s).

    Raises:
        ReconstructionError: a concrete ε outside [0, 1), or an ETS outside the correlation's
            range (``ReconstructionKind.OUT_OF_RANGE``).
    """
    (ees,) = as_inexact(ees)
    if restitution is not None:
        (eps,) = as_inexact(restitution)
        if not isinstance(eps, jax.core.Tracer) and np.any(~((np.asarray(eps) >= 0) & (np.asarray(eps) < 1))):
            raise ReconstructionError(
                f"a restitution must lie in [0, 1), got {np.asarray(eps)!r}", ReconstructionKind.OUT_OF_RANGE
            )
        return campbell.equivalent_test_speed(ees, eps)
    speed = _fixed_point(ees)
    _require_in_range(speed)
    return jnp.where(_in_range(speed), speed, jnp.nan)


class PairSpeeds(NamedTuple):
    """A two-vehicle impact from its absorbed energy: the closing speed V_R along the PDOF and
    each vehicle's ΔV along it (m/s; A's negative, B's positive: A runs into B), with
    m_A ΔV_A + m_B ΔV_B = 0, and their components along each vehicle's axis (cos PDOF_i)."""

    closing_speed: jax.Array
    delta_v_a: jax.Array
    delta_v_b: jax.Array
    delta_v_a_axial: jax.Array
    delta_v_b_axial: jax.Array


def closing_speed_from_energy(
    energy: ArrayLike,
    *,
    mass_a: ArrayLike,
    mass_b: ArrayLike,
    restitution: ArrayLike,
    pdof_a: ArrayLike = 0.0,
    pdof_b: ArrayLike = 0.0,
) -> PairSpeeds:
    """V_R = √(2E/(m_c(1 − ε²))) from the energy both vehicles absorbed, E = E_A + E_B
    (½ m_c V_R² (1 − ε²) is what the relative motion loses, 3.17, 3.28), and ΔV_A = −g_A(1+ε)V_R,
    ΔV_B = g_B(1+ε)V_R (3.23) along the PDOF, collinear (no yaw: the impulse through both
    centres of mass).

    Args:
        energy: E_A + E_B (J).
        mass_a: vehicle A's mass (kg).
        mass_b: vehicle B's mass (kg).
        restitution: the pair's ε in [0, 1).
        pdof_a: the PDOF from A's axis (rad), for A's axial ΔV.
        pdof_b: from B's axis (rad).

    Returns:
        The :class:`PairSpeeds`.
    """
    energy, mass_a, mass_b, eps, pdof_a, pdof_b = as_inexact(
        energy, mass_a, mass_b, restitution, pdof_a, pdof_b
    )
    effective, g_a, g_b = reduction_factors(mass_a, mass_b)
    closing = jnp.sqrt(2.0 * energy / (effective * (1.0 - eps**2)))
    delta_a, delta_b = -g_a * (1.0 + eps) * closing, g_b * (1.0 + eps) * closing
    return PairSpeeds(closing, delta_a, delta_b, delta_a * jnp.cos(pdof_a), delta_b * jnp.cos(pdof_b))
