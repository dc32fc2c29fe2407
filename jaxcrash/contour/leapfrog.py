"""Contour layer: the rigid-body integrator shared by the barrier and the collision runs, MODELS.md §3.4.

Step (6) of the contour model updates each reference body by the impulse theorems over Δt (3.161),
Δv = (Δt/m)·ΣF, Δω = (Δt/J)·ΣM. Both run types take it as one kick–drift–kick leapfrog step
(second order, symplectic: the energy of conservative forces is kept to O(Δt²) with no drift) on
the same named state, :class:`Motion`, for one body (``Body`` fields of shapes (2,) and ()) or a
stack of them (leading axes, e.g. (2, 2) and (2,) for the two vehicles of a collision).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike


class Body(NamedTuple):
    """A reference body's state, global frame (x, y; heading and yaw anticlockwise): position of
    the CG (2,) m, heading rad, velocity (2,) m/s, yaw_rate rad/s."""

    position: jax.Array
    heading: jax.Array
    velocity: jax.Array
    yaw_rate: jax.Array


def body(
    position: ArrayLike | Sequence[float] = (0.0, 0.0),
    heading: ArrayLike = 0.0,
    velocity: ArrayLike | Sequence[float] = (0.0, 0.0),
    yaw_rate: ArrayLike = 0.0,
    *,
    dtype: Any = None,
) -> Body:
    """A :class:`Body` from plain numbers.

    Args:
        position: the CG (2,), m.
        heading: rad, anticlockwise from x.
        velocity: the CG's (2,), m/s.
        yaw_rate: rad/s.
        dtype: the arrays' dtype (default: JAX's default float).

    Returns:
        The body.
    """
    dtype = dtype or jnp.asarray(0.0).dtype
    return Body(
        jnp.asarray(position, dtype),
        jnp.asarray(heading, dtype),
        jnp.asarray(velocity, dtype),
        jnp.asarray(yaw_rate, dtype),
    )


class Motion(NamedTuple):
    """The integrator's state: the body (or bodies) and the accelerations of the last force
    evaluation (acceleration like ``body.velocity``, yaw_acceleration like ``body.yaw_rate``)."""

    body: Body
    acceleration: jax.Array
    yaw_acceleration: jax.Array


def leapfrog(
    motion: Motion,
    loads: Callable[[Body], tuple[jax.Array, jax.Array, Any]],
    *,
    dt: ArrayLike,
    mass: ArrayLike,
    yaw_inertia: ArrayLike,
) -> tuple[Motion, Any]:
    """One kick–drift–kick step of (3.161): half a kick, a drift over Δt, the loads at the moved
    body (which carries the half-step velocities, for forces that depend on them: friction,
    tyres), half a kick.

    Args:
        motion: the state.
        loads: ``loads(body)`` returns (force, moment, aux).
        dt: the step (s).
        mass: kg, the shape of ``body.yaw_rate``.
        yaw_inertia: kg·m², the shape of ``body.yaw_rate``.

    Returns:
        (the new Motion, aux).
    """
    b = motion.body
    half_v = b.velocity + 0.5 * dt * motion.acceleration
    half_w = b.yaw_rate + 0.5 * dt * motion.yaw_acceleration
    moved = Body(b.position + dt * half_v, b.heading + dt * half_w, half_v, half_w)
    force, moment, aux = loads(moved)
    acceleration = force / jnp.asarray(mass)[..., None]
    yaw_acceleration = moment / yaw_inertia
    new = moved._replace(
        velocity=half_v + 0.5 * dt * acceleration, yaw_rate=half_w + 0.5 * dt * yaw_acceleration
    )
    return Motion(new, acceleration, yaw_acceleration), aux


def kinetic_energy(b: Body, mass: ArrayLike, yaw_inertia: ArrayLike) -> jax.Array:
    """½m|v|² + ½Jω² of each body.

    Args:
        b: the body (or a stack).
        mass: kg.
        yaw_inertia: kg·m².

    Returns:
        J, the shape of ``b.yaw_rate``.
    """
    mass, yaw_inertia = jnp.asarray(mass), jnp.asarray(yaw_inertia)
    return 0.5 * mass * jnp.sum(b.velocity**2, axis=-1) + 0.5 * yaw_inertia * b.yaw_rate**2


def energy_error(run: Any) -> jax.Array:
    """The energy balance's error at each sample of a barrier or collision run: its
    ``energy_total`` (kinetic energy plus all the energy the run books as having left the
    bodies) minus that at t = 0. Zero to O(Δt²) (tested).

    Args:
        run: a ``BarrierRun`` or ``CollisionRun``.

    Returns:
        (T,) J.
    """
    total = run.energy_total
    return total - total[..., :1]


__all__ = ["Body", "Motion", "body", "energy_error", "kinetic_energy", "leapfrog"]
