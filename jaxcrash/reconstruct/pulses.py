"""Reconstruction layer: a pulse's peak P and duration T from the evidence of an impact, the
three methods of §3.2 (3.89)–(3.129) for the half-sine, haversine and triangle.

The evidence is along one axis (the vehicle's, or the line of a collinear two-vehicle impact):
the closing speed V (a barrier's impact speed; two vehicles' V_R = V_1 − V_2), the velocity
change |ΔV| of the relative motion (a barrier: the vehicle's own; two vehicles: |ΔV_1 − ΔV_2|),
and crushes. Every method returns the relative motion's pulse (:class:`Estimate`); with two
vehicles, :func:`vehicle_pulses` splits it into each vehicle's (one T, m_1·P_1 = m_2·P_2).

- Method 1, full frontal (3.89–3.97): the compression lasts T_c = 2X/V (the mutual crush X at
  the mean closing speed V/2) and the restitution T_r = 2(X − C)/(εV) (the crush recovered,
  X − C, at the mean rebound speed εV/2), with ε = |ΔV|/V − 1 (ΔV_c = ΔV/(1+ε) in compression,
  the erratum to 3.92); without a residual crush C, the seed's shortcut T_r = 0.4·T_c gives
  T = 2.8(1+ε)X/|ΔV| (3.97).
- Method 2, non-full frontal (3.99–3.104, 3.114, 3.125): a triangular crush of depth X over the
  damaged width L_d carries F_max = B·X·L_d/2 (3.101), so P = F_max/(m·cos PDOF) (3.103, with the
  mass the seed drops) along the PDOF, and T follows from P and ΔV by the shape.
- Method 3, common velocity (3.105–3.109, 3.115–3.118, 3.126–3.129): the shape puts common
  velocity at y = t_X/T from V/|ΔV| alone (cos πy = 1 − 2V/|ΔV| for the half-sine,
  y − sin(2πy)/2π = V/|ΔV| for the haversine, y = V/|ΔV| for the triangle, with the sign
  erratum of 3.128), and the mutual dynamic crush X_m at t_X gives T.

Then P from ΔV and T: πΔV/(2T) (3.98) for the half-sine, 2ΔV/T (3.113, 3.124) otherwise. The
triangle's peak is put at common velocity, kT = t_X, so k = V/|ΔV| = 1/(1+ε) in every method
(its velocity V − P·t²/(2kT) reaches 0 at t = kT exactly then). Pure JAX: jit, vmap and grad
work (Monte Carlo over uncertain evidence is one vmapped call).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ..models import ModelError, ModelKind, halfsine, haversine, triangular
from ..models._numerics import as_inexact, bracketed_root
from ..pair import reduction_factors

__all__ = [
    "SHAPES",
    "SHORTCUT_RESTITUTION_RATIO",
    "Estimate",
    "common_velocity_fraction",
    "crush_peak_force",
    "method_1",
    "method_2",
    "method_3",
    "vehicle_pulses",
]

#: The pulse shapes the methods estimate, by registry name.
SHAPES = ("halfsine", "haversine", "triangular")
#: T_r/T_c of method 1's shortcut without a residual crush (3.97: T = 1.4·T_c).
SHORTCUT_RESTITUTION_RATIO = 0.4


class Estimate(NamedTuple):
    """A pulse estimated from the evidence: the model's ``params`` (P > 0 and T in SI; the
    triangle's k_peak), the time of common velocity ``t_dynamic_crush`` (s) and ``inputs``, the
    evidence it used (SI, by name; a method's intermediate figures, as ``t_compression`` and
    ``t_restitution`` of method 1, among them)."""

    params: Any
    t_dynamic_crush: jax.Array
    inputs: dict[str, jax.Array]


def _require_shape(model: str) -> None:
    if model not in SHAPES:
        raise ModelError(
            f"pulse estimation (methods 1–3) is for the {', '.join(SHAPES)} pulses, not {model!r}",
            ModelKind.UNKNOWN_MODEL,
        )


def _params(model: str, speed_change: jax.Array, duration: jax.Array, closing_speed: jax.Array) -> Any:
    """The shape's pulse of velocity change |ΔV| over T (3.98, 3.113, 3.124); the triangle's
    peak at common velocity, k = V/|ΔV|."""
    if model == "halfsine":
        return halfsine.params_from_delta_v(speed_change, duration)
    if model == "haversine":
        return haversine.params_from_delta_v(speed_change, duration)
    return triangular.params_from_delta_v(speed_change, duration, closing_speed / speed_change)


def _restitution(closing_speed: jax.Array, speed_change: jax.Array) -> jax.Array:
    return speed_change / closing_speed - 1.0


def method_1(
    model: str,
    *,
    closing_speed: ArrayLike,
    delta_v: ArrayLike,
    mutual_crush: ArrayLike,
    residual_crush: ArrayLike | None = None,
) -> Estimate:
    """Method 1, full frontal (3.89–3.97): T = T_c + T_r from the mutual crush.

    Args:
        model: ``halfsine``, ``haversine`` or ``triangular``.
        closing_speed: V (m/s): a barrier's impact speed, or V_R of two vehicles.
        delta_v: the relative motion's velocity change ΔV (m/s, either sign).
        mutual_crush: the dynamic (mutual) crush X (m).
        residual_crush: the residual (mutual) crush C (m); None: the shortcut T_r = 0.4·T_c (3.97).

    Returns:
        The :class:`Estimate`; ``inputs`` holds ε, T_c and T_r.
    """
    _require_shape(model)
    speed, change, crush = as_inexact(closing_speed, delta_v, mutual_crush)
    change = jnp.abs(change)
    eps = _restitution(speed, change)
    t_compression = 2.0 * crush / speed  # (3.93), (3.95)
    if residual_crush is None:
        t_restitution = SHORTCUT_RESTITUTION_RATIO * t_compression  # (3.97)
    else:
        recovered = crush - jnp.asarray(residual_crush)
        t_restitution = 2.0 * recovered / (change - speed)  # (3.94), (3.96): 2(X − C)/(εV)
    duration = t_compression + t_restitution
    inputs = {
        "closing_speed": speed,
        "delta_v": change,
        "mutual_crush": crush,
        "restitution": eps,
        "t_compression": t_compression,
        "t_restitution": t_restitution,
    }
    if residual_crush is not None:
        inputs["residual_crush"] = jnp.asarray(residual_crush, speed.dtype)
    return Estimate(_params(model, change, duration, speed), t_compression, inputs)


def crush_peak_force(stiffness_B: ArrayLike, crush_depth: ArrayLike, damage_width: ArrayLike) -> jax.Array:
    """F_max = B·X·L_d/2 (3.101): the force of a triangular crush of depth X over the damaged
    width L_d, at B per unit width and crush.

    Args:
        stiffness_B: the crush coefficient B (N/m²).
        crush_depth: the greatest dynamic crush X (m).
        damage_width: the damaged width L_d (m).

    Returns:
        F_max (N).
    """
    B, depth, width = as_inexact(stiffness_B, crush_depth, damage_width)
    return 0.5 * B * depth * width


def method_2(
    model: str,
    *,
    delta_v: ArrayLike,
    peak_force: ArrayLike,
    mass: ArrayLike,
    pdof: ArrayLike = 0.0,
    closing_speed: ArrayLike | None = None,
) -> Estimate:
    """Method 2, non-full frontal (3.99–3.104, 3.114, 3.125): P = F_max/(m·cos PDOF) along the
    PDOF (3.103), T from P and ΔV.

    Args:
        model: ``halfsine``, ``haversine`` or ``triangular``.
        delta_v: the velocity change ΔV along the PDOF (m/s, either sign).
        peak_force: F_max (N), e.g. :func:`crush_peak_force`.
        mass: the mass it decelerates (kg): the vehicle's, or m_c for the relative motion.
        pdof: the principal direction of force from the vehicle's axis (rad).
        closing_speed: the speed V along the PDOF (m/s); needed for the triangle's peak
            k = V/|ΔV| and for t_X.

    Returns:
        The :class:`Estimate`; ``t_dynamic_crush`` is NaN without ``closing_speed``.
    """
    _require_shape(model)
    change, force, mass, angle = as_inexact(delta_v, peak_force, mass, pdof)
    change = jnp.abs(change)
    peak = force / (mass * jnp.cos(angle))  # (3.103)
    if model == "halfsine":
        duration = jnp.pi * change / (2.0 * peak)  # (3.104)
    else:
        duration = 2.0 * change / peak  # (3.114), (3.125)
    if closing_speed is None:
        if model == "triangular":
            raise ModelError(
                "method 2 for the triangle needs the closing speed: its peak sits at common "
                "velocity, k = V/|ΔV|",
                ModelKind.NO_SOLUTION,
            )
        speed = jnp.full_like(change, jnp.nan)
    else:
        speed = jnp.asarray(closing_speed, change.dtype)
    params = _params(model, change, duration, speed)
    inputs = {"delta_v": change, "peak_force": force, "mass": mass, "pdof": angle, "closing_speed": speed}
    y = common_velocity_fraction(model, closing_speed=speed, delta_v=change)
    return Estimate(params, y * duration, inputs)


def common_velocity_fraction(model: str, *, closing_speed: ArrayLike, delta_v: ArrayLike) -> jax.Array:
    """y = t_X/T of the shape at closing speed V and velocity change |ΔV| (3.107, 3.117, 3.128):
    cos πy = 1 − 2V/|ΔV|; y − sin(2πy)/2π = V/|ΔV|; y = V/|ΔV|. NaN where |ΔV| < V (the
    pulse does not bring the motion to common velocity).

    Args:
        model: ``halfsine``, ``haversine`` or ``triangular``.
        closing_speed: V (m/s).
        delta_v: ΔV (m/s, either sign).

    Returns:
        y, in (0, 1].
    """
    _require_shape(model)
    speed, change = as_inexact(closing_speed, delta_v)
    ratio = speed / jnp.abs(change)
    stops = (ratio > 0.0) & (ratio <= 1.0)
    safe = jnp.where(stops, ratio, 0.5)
    if model == "halfsine":
        y = jnp.arccos(1.0 - 2.0 * safe) / jnp.pi
    elif model == "haversine":

        def balance(y: jax.Array, target: jax.Array) -> jax.Array:
            return y - jnp.sin(2.0 * jnp.pi * y) / (2.0 * jnp.pi) - target

        y = bracketed_root(balance, jnp.zeros_like(safe), jnp.ones_like(safe), safe)
    else:
        y = safe
    return jnp.where(stops, y, jnp.nan)


def method_3(
    model: str, *, closing_speed: ArrayLike, delta_v: ArrayLike, mutual_crush: ArrayLike
) -> Estimate:
    """Method 3, common velocity (3.105–3.109, 3.115–3.118, 3.126–3.129): y = t_X/T from the
    shape (:func:`common_velocity_fraction`), then T = X_m/D(y), D the relative displacement per
    unit T at t_X: V·y − (|ΔV|/2)(y − sin(πy)/π) for the half-sine (3.108),
    V·y − (|ΔV|/4π²)(2π²y² − 1 + cos 2πy) for the haversine (3.118), V·y − |ΔV|·y²/3 for the
    triangle (3.129).

    Args:
        model: ``halfsine``, ``haversine`` or ``triangular``.
        closing_speed: V (m/s): a barrier's impact speed, or V_R of two vehicles.
        delta_v: the relative motion's velocity change ΔV (m/s, either sign).
        mutual_crush: the mutual dynamic crush X_m (m).

    Returns:
        The :class:`Estimate` (NaN where |ΔV| < V); ``inputs`` holds y.
    """
    _require_shape(model)
    speed, change, crush = as_inexact(closing_speed, delta_v, mutual_crush)
    change = jnp.abs(change)
    y = common_velocity_fraction(model, closing_speed=speed, delta_v=change)
    if model == "halfsine":
        per_duration = speed * y - 0.5 * change * (y - jnp.sin(jnp.pi * y) / jnp.pi)
    elif model == "haversine":
        shape = 2.0 * jnp.pi**2 * y**2 - 1.0 + jnp.cos(2.0 * jnp.pi * y)
        per_duration = speed * y - change * shape / (4.0 * jnp.pi**2)
    else:
        per_duration = speed * y - change * y**2 / 3.0
    duration = crush / per_duration
    inputs = {
        "closing_speed": speed,
        "delta_v": change,
        "mutual_crush": crush,
        "common_velocity_fraction": y,
    }
    return Estimate(_params(model, change, duration, speed), y * duration, inputs)


def vehicle_pulses(estimate: Estimate, *, mass_a: ArrayLike, mass_b: ArrayLike) -> tuple[Any, Any]:
    """Each vehicle's pulse of a two-vehicle estimate: one T (and shape), P_A = g_A·P and
    P_B = g_B·P with g_A = m_B/(m_A + m_B), g_B = m_A/(m_A + m_B) (3.23), so that
    m_A·P_A = m_B·P_B and P_A + P_B = P (the pair form of ``jaxcrash.pair``).

    Args:
        estimate: the relative motion's :class:`Estimate`.
        mass_a: vehicle A's mass (kg).
        mass_b: vehicle B's mass (kg).

    Returns:
        (A's Params, B's Params).
    """
    params = estimate.params
    _, g_a, g_b = reduction_factors(*as_inexact(mass_a, mass_b))
    return params._replace(P=params.P * g_a), params._replace(P=params.P * g_b)
