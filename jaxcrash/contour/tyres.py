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

Pure JAX (jit, vmap, grad); dtype follows the inputs. Construction checks concrete values and
raises :class:`ContourError` with a one-line message; traced values skip the checks that need
them.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .geometry import rotate
from .vehicle import ContourError, concrete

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
        return self.wheels.shape[-2]


# --------------------------------------------------------------------------- validation


def _check_shapes(tyres: Tyres) -> None:
    """Shapes are static, so this runs under jit too."""
    shape = jnp.shape(tyres.wheels)
    if len(shape) != 2 or shape[1] != 2:
        raise ContourError(f"wheels must have shape (w, 2), got {shape}")
    for name in ("normal_load", "mu", "braking"):
        got = jnp.shape(getattr(tyres, name))
        if got != (shape[0],):
            raise ContourError(f"{name} needs one value per wheel ({shape[0]}), got shape {got}")


def validate_tyres(tyres: Tyres) -> Tyres:
    """Check tyres made by hand: shapes (w, 2) and (w,); with concrete values also finite
    positions, normal loads ≥ 0, μ ≥ 0 and braking shares in [0, 1]. Returns them unchanged."""
    _check_shapes(tyres)
    if not concrete(tyres):
        return tyres
    if not np.all(np.isfinite(np.asarray(tyres.wheels))):
        raise ContourError("wheel positions must be finite")
    load = np.asarray(tyres.normal_load, dtype=float)
    if not np.all(np.isfinite(load) & (load >= 0.0)):
        raise ContourError(
            f"normal loads must be finite and >= 0 at every wheel, smallest is {float(load.min())!r} N"
        )
    mu = np.asarray(tyres.mu, dtype=float)
    if not np.all(np.isfinite(mu) & (mu >= 0.0)):
        raise ContourError(f"mu must be finite and >= 0 at every wheel, smallest is {float(mu.min())!r}")
    braking = np.asarray(tyres.braking, dtype=float)
    if not np.all((braking >= 0.0) & (braking <= 1.0)):
        raise ContourError(
            f"braking shares must lie in [0, 1] at every wheel, got range [{float(braking.min())!r}, {float(braking.max())!r}]"
        )
    return tyres


def _positive(name: str, value) -> None:
    if concrete(value):
        number = float(value)
        if not np.isfinite(number) or number <= 0.0:
            raise ContourError(f"{name} must be positive and finite, got {number!r}")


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

    Concrete inputs are checked (``ContourError``): positive mass, track and g, the CG strictly
    between the axles, μ ≥ 0, braking in [0, 1]. Built with jnp, so it is differentiable in every
    argument (e.g. a fit of μ); traced values skip the checks that need them.
    """
    mu, braking, axles = jnp.asarray(mu), jnp.asarray(braking), jnp.asarray(axles)
    if axles.shape != (2,):
        raise ContourError(f"axles must be (front, rear) distances behind the front, got shape {axles.shape}")
    _positive("mass", mass)
    _positive("track", track)
    _positive("g", g)
    if concrete(cg_from_front, axles):
        front, rear, cg = float(axles[0]), float(axles[1]), float(cg_from_front)
        if not (np.isfinite(front) and np.isfinite(rear) and np.isfinite(cg) and front < cg < rear):
            raise ContourError(
                f"the CG ({cg!r} m behind the front) must lie strictly between the axles ({front!r}, {rear!r}) m"
            )
    for name, value in (("mu", mu), ("braking", braking)):
        if value.shape not in ((), (4,)):
            raise ContourError(
                f"{name} must be a scalar or one value per wheel (4,), got shape {value.shape}"
            )
    values = [jnp.asarray(value) for value in (mass, cg_from_front, axles, track, mu, braking, g)]
    dtype = jnp.result_type(*values, 0.0)  # floating, else the inputs' type
    mass, cg, axles, track, mu, braking, g = (value.astype(dtype) for value in values)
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


def no_tyres(dtype=float) -> Tyres:
    """Tyres that exert nothing: four wheels at the CG with no load and μ = 0.

    Four wheels rather than none so that the pytree has the same shapes as
    :func:`tyres_at_axles`: a run, a ``lax.scan`` or a vmap over scenes with and without tyre
    forces traces once. :func:`tyre_forces` returns exact zeros (force, moment and power) and
    finite (zero) gradients for it."""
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
    module docstring; |F| ≤ P, F·u ≤ 0."""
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
    """Velocity of each wheel's contact point in the vehicle frame (w, 2), m/s: Rᵀ(θ)v + ω ẑ × r."""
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
    Shapes are checked always, a concrete ``slip_speed`` must be positive (``ContourError``).
    """
    _check_shapes(tyres)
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
    "no_tyres",
    "tyre_forces",
    "tyres_at_axles",
    "validate_tyres",
]
