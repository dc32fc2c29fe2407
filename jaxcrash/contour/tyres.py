"""Contour layer: tyre–road forces of a contour vehicle, MODELS.md §3.4 (the F_b, h_b of eq. 3.161).

Step (6) of the contour model updates each reference body by the impulse theorems (3.161),

    Δv = (Δt/m)·(R + Σ_q F_b,q),   Δω = (Δt/J)·(R × h + Σ_q h_b,q × F_b,q),

with F_b,q the road's force on wheel q and h_b,q its lever arm about the CG. This module gives
Σ F_b (global frame), Σ h_b × F_b and the power the tyres dissipate, from the friction ("adherence")
circle of Brach & Brach (2005): a wheel's force never exceeds μN.

Kinematics. A rigid body in the plane: heading θ (anticlockwise from the global x axis), CG
velocity v (global), yaw rate ω. Wheel q touches the road at r_q in the vehicle frame (x forward,
y left, CG at the origin); its contact point moves at, in the vehicle frame,

    u_q = Rᵀ(θ)·v + ω ẑ × r_q = (Rᵀv)_x − ω r_y,  (Rᵀv)_y + ω r_x.

Wheel force (one wheel, vehicle frame, capacity P = μN, braked share b ∈ [0, 1]). The crash-phase
assumption: slip angles are large, so every wheel slides sideways; a braked wheel also slides
along. The braked share acts like a locked wheel, against the sliding velocity; the rolling
share takes what the friction circle leaves, sideways only (a free-rolling wheel carries no
longitudinal force):

    F_b = −b·P·u/q,                                    q = √(u_x² + u_y² + v_s²),
    F_r = −(√(P² − F_b,x²) − |F_b,y|)·u_y/√(u_y² + v_s²)·ŷ,
    F   = F_b + F_r.

√(P² − F_b,x²) − |F_b,y| ≥ 0 is the longest lateral extension of F_b that stays in the circle,
so |F| ≤ P always, with equality (as v_s → 0) while the wheel slides sideways or is locked.
Limits: b = 1 gives F_r = 0 as v_s → 0, i.e. pure sliding friction F = −P·u/|u| (locked
wheel); b = 0 gives F = −P·sign(u_y)·ŷ (free rolling wheel sliding sideways); a wheel running
straight (u_y = 0) feels −b·P along x only (b is the share of the circle demanded as braking);
a wheel sliding broadside (u_x = 0) feels −P·sign(u_y)·ŷ whatever b.

Why not put the braked share along the wheel's x axis, F_x = −bP·sign(u_x), F_y = −√(P² − F_x²)·
sign(u_y)? At b = 1 that leaves only a longitudinal force, whatever the sliding direction: a
locked wheel sliding mostly sideways would feel μN backwards and nothing sideways, not Coulomb
friction. The two agree whenever u_y = 0 or u_x = 0.

Regularisation. The slip speed v_s (default 0.05 m/s) rounds sign(·) and u/|u| off below it: a
vehicle at rest feels no force, the force is smooth (its gradients are finite at u = 0) and
tends to the Coulomb law as v_s → 0. In P² − F_b,x² = P²((1 − b²)u_x² + u_y² + v_s²)/q² the
argument stays positive, so no square root meets zero.

Sums (vectorised over wheels by broadcasting, no Python loop): the force is rotated to the
global frame, F = R(θ)·Σ F_q; the moment about the CG is Σ r_q × F_q (a 2D cross product, the
same in either frame); the power dissipated is −Σ F_q·u_q ≥ 0 (each wheel's force opposes its
own slip components), which equals −(F·v + M·ω) by rigid-body kinematics.

Pure JAX (jit, vmap, grad); dtype follows the inputs. Shapes are checked eagerly (they are
static); the values (finite wheel positions, loads >= 0, μ >= 0, braking shares in [0, 1], a
positive mass, track and g, the CG between the axles) are the traced checks of
``jaxcrash.contour.checks``: enforced at once for concrete inputs (``ContourError``, kind
``TYRES``, one line), left in the trace for ``checks.checked`` / ``checks.checked_vmap`` otherwise.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .checks import ContourError, ContourKind, concrete, enforce, require, require_each
from .geometry import rotate

#: Standard gravity, m/s² (as ``jaxcrash.units``; repeated so this layer needs no import from above).
G = 9.80665

#: Default slip speed v_s of the regularisation, m/s.
SLIP_SPEED = 0.05


class Tyres(NamedTuple):
    """The wheels of one vehicle (a JAX pytree; every field an array, SI units).

    wheels (w, 2) contact points in the vehicle frame (m, CG at the origin, x forward, y left);
    normal_load (w,) N; mu (w,) the tyre–road friction coefficient; braking (w,) in [0, 1], the
    share of the friction circle demanded as braking (1 a locked wheel, 0 free rolling).
    """

    wheels: jax.Array
    normal_load: jax.Array
    mu: jax.Array
    braking: jax.Array

    @property
    def n_wheels(self) -> int:
        """The number of wheels."""
        return int(self.wheels.shape[-2])


# --------------------------------------------------------------------------- validation


def check_tyre_shapes(tyres: Tyres, *, lead: int = 0) -> None:
    """The structural checks of tyres: wheels (w, 2), one load, μ and braking share per wheel.
    Shapes are static, so this runs under jit and vmap too.

    Args:
        tyres: the tyres; with ``lead`` leading batch axes on every field.
        lead: the number of leading batch axes (2 for a stacked (A, B) pair).

    Raises:
        ContourError: kind ``SHAPE``.
    """
    shape = tuple(jnp.shape(tyres.wheels))[lead:]
    if len(shape) != 2 or shape[1] != 2:
        raise ContourError(f"wheels must have shape (w, 2), got {shape}", ContourKind.SHAPE)
    for name in ("normal_load", "mu", "braking"):
        got = tuple(jnp.shape(getattr(tyres, name)))[lead:]
        if got != (shape[0],):
            raise ContourError(
                f"{name} needs one value per wheel ({shape[0]}), got shape {got}", ContourKind.SHAPE
            )


#: The value checks of one vehicle's tyres, in order (kind, message); :func:`_tyre_facts` gives
#: each one's (ok, values).
_TYRE_RULES = (
    (ContourKind.TYRES, "wheel positions must be finite"),
    (ContourKind.TYRES, "normal loads must be finite and >= 0 at every wheel, smallest is {!r} N"),
    (ContourKind.TYRES, "mu must be finite and >= 0 at every wheel, smallest is {!r}"),
    (ContourKind.TYRES, "braking shares must lie in [0, 1] at every wheel, got range [{!r}, {!r}]"),
)


def _tyre_facts(t: Tyres) -> list[tuple[jax.Array, tuple[jax.Array, ...]]]:
    def nonnegative(x):
        return jnp.all(jnp.isfinite(x) & (x >= 0.0))

    return [
        (jnp.all(jnp.isfinite(t.wheels)), ()),
        (nonnegative(t.normal_load), (jnp.min(t.normal_load),)),
        (nonnegative(t.mu), (jnp.min(t.mu),)),
        (jnp.all((t.braking >= 0.0) & (t.braking <= 1.0)), (jnp.min(t.braking), jnp.max(t.braking))),
    ]


def tyre_checks(tyres: Tyres) -> None:
    """The value checks of one vehicle's tyres, traced (``checks.require``).

    Args:
        tyres: the tyres (concrete or traced).
    """
    for (kind, message), (ok, values) in zip(_TYRE_RULES, _tyre_facts(tyres)):
        require(ok, kind, message, *values)


def tyre_pair_checks(tyres: Tyres) -> None:
    """The value checks of the stacked (A, B) tyres, vmapped over the vehicle axis; a failure
    names the first vehicle at fault.

    Args:
        tyres: both vehicles' tyres, every field with a leading axis of 2.
    """
    facts = jax.vmap(_tyre_facts)(tyres)
    for (kind, message), (ok, values) in zip(_TYRE_RULES, facts):
        require_each(ok, kind, message, *values)


def validate_tyres(tyres: Tyres) -> Tyres:
    """Check tyres made by hand: shapes (w, 2) and (w,), then finite positions, normal loads
    >= 0, μ >= 0 and braking shares in [0, 1] (traced checks, enforced for concrete values).

    Args:
        tyres: the tyres.

    Returns:
        The tyres, unchanged.

    Raises:
        ContourError: the first check that fails.
    """
    check_tyre_shapes(tyres)
    enforce(tyre_checks, tyres)
    return tyres


def _positive(name: str, value) -> None:
    """A scalar setting (not a state): a Python check when concrete, else a traced one."""
    if concrete(value):
        number = float(value)
        if not np.isfinite(number) or number <= 0.0:
            raise ContourError(f"{name} must be positive and finite, got {number!r}", ContourKind.TYRES)
    else:
        require(
            jnp.isfinite(value) & (value > 0.0),
            ContourKind.TYRES,
            f"{name} must be positive, got {{!r}}",
            value,
        )


def _axle_checks(mass, cg_from_front, axles, track, g) -> None:
    """The value checks of :func:`tyres_at_axles`' arguments, traced."""
    for name, value in (("mass", mass), ("track", track), ("g", g)):
        require(
            jnp.isfinite(value) & (value > 0.0),
            ContourKind.TYRES,
            f"{name} must be positive and finite, got {{!r}}",
            value,
        )
    front, rear = axles[0], axles[1]
    between = jnp.isfinite(front) & jnp.isfinite(rear) & jnp.isfinite(cg_from_front)
    require(
        between & (front < cg_from_front) & (cg_from_front < rear),
        ContourKind.TYRES,
        "the CG ({!r} m behind the front) must lie strictly between the axles ({!r}, {!r}) m",
        cg_from_front,
        front,
        rear,
    )


# --------------------------------------------------------------------------- construction


def tyres_at_axles(
    *,
    mass: ArrayLike,
    cg_from_front: ArrayLike,
    axles: ArrayLike,
    track: ArrayLike,
    mu: ArrayLike = 0.8,
    braking: ArrayLike = 0.0,
    g: ArrayLike = G,
) -> Tyres:
    """Four wheels on two axles with static loads: front-left, front-right, rear-left, rear-right.

    ``axles``: distances (m) of the front and rear axle behind the vehicle front, as in
    ``vehicle_from_dimensions``; the CG lies ``cg_from_front`` behind the front, so the wheels sit
    at x = cg_from_front − axles[i], y = ±track/2. Static loads by the lever rule about the CG,
    with a = CG behind the front axle and b = rear axle behind the CG: the front axle carries
    m·g·b/(a + b), the rear m·g·a/(a + b) (they sum to m·g and have no moment about the CG),
    split equally left/right. ``mu`` and ``braking``: scalars or one value per wheel (4,).

    Built with jnp, so it is differentiable in every argument (e.g. a fit of μ). Checked: shapes
    eagerly; positive mass, track and g, the CG strictly between the axles, μ ≥ 0, braking in
    [0, 1] as traced checks (enforced at once for concrete values, see ``jaxcrash.contour.checks``).

    Args:
        mass: kg.
        cg_from_front: the CG's distance behind the front, m.
        axles: (front, rear) distances behind the front, m.
        track: m.
        mu: tyre–road μ, a scalar or (4,).
        braking: braking shares in [0, 1], a scalar or (4,).
        g: m/s².

    Returns:
        The four wheels' tyres.

    Raises:
        ContourError: the first check that fails (``SHAPE`` or ``TYRES``).
    """
    mu, braking, axles = jnp.asarray(mu), jnp.asarray(braking), jnp.asarray(axles)
    if axles.shape != (2,):
        raise ContourError(
            f"axles must be (front, rear) distances behind the front, got shape {axles.shape}",
            ContourKind.SHAPE,
        )
    for name, value in (("mu", mu), ("braking", braking)):
        if value.shape not in ((), (4,)):
            raise ContourError(
                f"{name} must be a scalar or one value per wheel (4,), got shape {value.shape}",
                ContourKind.SHAPE,
            )
    values = [jnp.asarray(value) for value in (mass, cg_from_front, axles, track, mu, braking, g)]
    dtype = jnp.result_type(*values, 0.0)  # floating, else the inputs' type
    mass, cg, axles, track, mu, braking, g = (value.astype(dtype) for value in values)
    enforce(_axle_checks, mass, cg, axles, track, g)
    a = cg - axles[0]
    b = axles[1] - cg
    x = jnp.stack([a, a, -b, -b])
    y = 0.5 * track * jnp.array([1.0, -1.0, 1.0, -1.0], dtype)
    axle_load = mass * g / (a + b) * jnp.stack([b, a])
    tyres = Tyres(
        wheels=jnp.stack([x, y], axis=-1),
        normal_load=0.5 * jnp.repeat(axle_load, 2),
        mu=jnp.broadcast_to(mu, (4,)),
        braking=jnp.broadcast_to(braking, (4,)),
    )
    return validate_tyres(tyres)


def no_tyres(dtype: Any = float) -> Tyres:
    """Tyres that exert nothing: four wheels at the CG with no load and μ = 0.

    Four wheels rather than none so that the pytree has the same shapes as
    :func:`tyres_at_axles`: a run, a ``lax.scan`` or a vmap over scenes with and without tyre
    forces traces once. :func:`tyre_forces` returns exact zeros (force, moment and power) and
    finite (zero) gradients for it.

    Args:
        dtype: the arrays' dtype.

    Returns:
        The tyres.
    """
    zeros = jnp.zeros(4, dtype)
    return Tyres(wheels=jnp.zeros((4, 2), dtype), normal_load=zeros, mu=zeros, braking=zeros)


# --------------------------------------------------------------------------- forces


def friction_circle_force(
    slip_velocity: ArrayLike, capacity: ArrayLike, braking: ArrayLike, slip_speed: ArrayLike = SLIP_SPEED
) -> jax.Array:
    """The road's force on one wheel (..., 2), vehicle frame, N; broadcasts over leading axes.

    ``slip_velocity`` (..., 2): the contact point's velocity u in the vehicle frame (m/s);
    ``capacity`` P = μN (N); ``braking`` b ∈ [0, 1]; ``slip_speed`` v_s > 0 (m/s). The
    braked share −b·P·u/q (locked-wheel sliding) plus the rest of the circle sideways, see the
    module docstring; |F| ≤ P, F·u ≤ 0.

    Args:
        slip_velocity: u (..., 2), m/s.
        capacity: P = μN, N.
        braking: b ∈ [0, 1].
        slip_speed: v_s > 0, m/s.

    Returns:
        (..., 2) N.
    """
    u = jnp.asarray(slip_velocity)
    u = u.astype(jnp.result_type(u, 0.0))
    ux, uy = u[..., 0], u[..., 1]
    vs2 = jnp.asarray(slip_speed, u.dtype) ** 2
    q = jnp.sqrt(ux**2 + uy**2 + vs2)
    r = jnp.sqrt(uy**2 + vs2)
    braked = braking * capacity / q
    fbx, fby = -braked * ux, -braked * uy
    # √(P² − F_b,x²) − |F_b,y|, with P² − F_b,x² = P²((1 − b²)u_x² + u_y² + v_s²)/q² > 0.
    room = capacity * jnp.sqrt((1.0 - braking**2) * ux**2 + uy**2 + vs2) / q - jnp.abs(fby)
    fy = fby - jnp.maximum(room, 0.0) * uy / r  # room ≥ 0 up to rounding
    return jnp.stack([fbx, fy], axis=-1)


def contact_velocities(
    tyres: Tyres, velocity: ArrayLike, yaw_rate: ArrayLike, heading: ArrayLike
) -> jax.Array:
    """Velocity of each wheel's contact point in the vehicle frame: Rᵀ(θ)v + ω ẑ × r.

    Args:
        tyres: the wheels.
        velocity: the CG's (2,), global, m/s.
        yaw_rate: rad/s.
        heading: rad.

    Returns:
        (w, 2) m/s.
    """
    local = rotate(-jnp.asarray(heading), jnp.asarray(velocity))
    r = tyres.wheels
    return local + yaw_rate * jnp.stack([-r[:, 1], r[:, 0]], axis=-1)


def tyre_forces(
    tyres: Tyres,
    velocity: ArrayLike,
    yaw_rate: ArrayLike,
    heading: ArrayLike,
    *,
    slip_speed: ArrayLike = SLIP_SPEED,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The road's loads on the vehicle: (force (2,) global N, moment about the CG N·m, power W).

    ``velocity`` (2,) CG velocity in the global frame (m/s), ``yaw_rate`` ω (rad/s), ``heading``
    θ (rad). Per wheel, :func:`friction_circle_force` at the contact-point velocity
    (:func:`contact_velocities`) with capacity μN; force R(θ)·Σ F_q, moment Σ r_q × F_q (the
    Σ h_b × F_b of eq. 3.161), power −Σ F_q·u_q ≥ 0 dissipated. Pure JAX: jit, vmap and grad
    (smooth everywhere for v_s > 0, finite gradients at rest); dtype follows the inputs.
    Shapes are checked always, ``slip_speed`` must be positive (``ContourError``).

    Args:
        tyres: the wheels.
        velocity: the CG's (2,), global, m/s.
        yaw_rate: rad/s.
        heading: rad.
        slip_speed: v_s, m/s.

    Returns:
        (force (2,) N, moment N·m, power W).
    """
    check_tyre_shapes(tyres)
    _positive("slip_speed", slip_speed)
    return _tyre_forces(tyres, velocity, yaw_rate, heading, slip_speed=slip_speed)


@jax.jit
def _tyre_forces(tyres, velocity, yaw_rate, heading, *, slip_speed):
    values = [jnp.asarray(value) for value in (*tyres, velocity, yaw_rate, heading)]
    dtype = jnp.result_type(*values, 0.0)  # floating, else the inputs' type
    wheels, load, mu, braking, velocity, yaw_rate, heading = (value.astype(dtype) for value in values)
    tyres = Tyres(wheels, load, mu, braking)
    u = contact_velocities(tyres, velocity, yaw_rate, heading)
    force = friction_circle_force(u, mu * load, braking, jnp.asarray(slip_speed, dtype))
    moment = jnp.sum(wheels[:, 0] * force[:, 1] - wheels[:, 1] * force[:, 0])
    power = -jnp.sum(force * u)
    return rotate(heading, jnp.sum(force, axis=0)), moment, power


__all__ = [
    "SLIP_SPEED",
    "G",
    "Tyres",
    "contact_velocities",
    "friction_circle_force",
    "check_tyre_shapes",
    "no_tyres",
    "tyre_checks",
    "tyre_forces",
    "tyres_at_axles",
    "validate_tyres",
]
