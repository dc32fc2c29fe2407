"""Fitting layer, bounds by smooth reparametrisation: each physical parameter p with domain
(low, high) is the image of an unconstrained unknown z, so the solvers never leave the domain
and need no projection.

- (0, ∞):      p = s·exp(z)                 (log scale: relative steps, any magnitude)
- (low, ∞):    p = low + s·exp(z)           (e.g. Macmillan's β ≥ 1)
- (low, high): p = low + (high − low)·σ(z)  (σ the logistic function; e.g. 0 < ε < 1)
- (−∞, ∞):     p = s·z

with s the magnitude of the start, so z starts near 0 whatever the units. Derivatives dp/dz
map covariances of z to covariances of p (the delta method, exact to first order).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

Array = jax.Array


def kind_of(low: float, high: float) -> str:
    """Which of the four maps above the domain (low, high) takes: "interval", "lower",
    "upper" or "free" (the static part of a bound; the values themselves are traced).

    Args:
        low: The lower bound (may be -inf).
        high: The upper bound (may be inf).

    Returns:
        The kind of map: "interval", "lower", "upper" or "free".
    """
    finite_low, finite_high = math.isfinite(low), math.isfinite(high)
    if finite_low and finite_high:
        return "interval"
    if finite_low:
        return "lower"
    if finite_high:
        return "upper"
    return "free"


class Bijection(NamedTuple):
    """p ↔ z for one parameter: ``kind`` (static, :func:`kind_of`) and the bounds ``low``,
    ``high`` (numbers or traced arrays; an infinite side is never used)."""

    kind: str
    low: Array
    high: Array

    def scale_of(self, start: Array) -> Array:
        """The scale s for a start value (1 for intervals).

        Args:
            start: The start value of the parameter.

        Returns:
            The scale s: the start's distance from the finite bound, or its magnitude when
            free (at least 1e-300); ones for an interval.
        """
        if self.kind == "lower":
            return jnp.maximum(jnp.abs(start - self.low), 1e-300)
        if self.kind == "upper":
            return jnp.maximum(jnp.abs(self.high - start), 1e-300)
        if self.kind == "free":
            return jnp.maximum(jnp.abs(start), 1e-300)
        return jnp.ones_like(start)

    def to_z(self, p: Array, scale: Array) -> Array:
        """The unconstrained unknown z of a physical value p (the inverse of :meth:`to_p`).

        Args:
            p: The physical value, inside the domain.
            scale: The scale s (:meth:`scale_of`).

        Returns:
            The unknown z.
        """
        if self.kind == "lower":
            return jnp.log((p - self.low) / scale)
        if self.kind == "upper":
            return jnp.log((self.high - p) / scale)
        if self.kind == "free":
            return p / scale
        u = (p - self.low) / (self.high - self.low)
        return jnp.log(u) - jnp.log1p(-u)

    def to_p(self, z: Array, scale: Array) -> Array:
        """The physical value p of an unconstrained unknown z (the maps of the module).

        Args:
            z: The unknown.
            scale: The scale s (:meth:`scale_of`).

        Returns:
            The physical value p, inside the domain.
        """
        if self.kind == "lower":
            return self.low + scale * jnp.exp(z)
        if self.kind == "upper":
            return self.high - scale * jnp.exp(z)
        if self.kind == "free":
            return scale * z
        return self.low + (self.high - self.low) * jax.nn.sigmoid(z)

    def clip_inside(self, p: Array) -> Array:
        """p moved just inside the domain (by 1e-6 of the interval, or of the bound's size).

        Args:
            p: The physical value.

        Returns:
            p clipped to lie strictly inside the domain (unchanged when free).
        """
        if self.kind == "interval":
            margin = 1e-6 * (self.high - self.low)
            return jnp.clip(p, self.low + margin, self.high - margin)
        if self.kind == "lower":
            return jnp.maximum(p, self.low + 1e-6 * jnp.maximum(jnp.abs(self.low), 1.0))
        if self.kind == "upper":
            return jnp.minimum(p, self.high - 1e-6 * jnp.maximum(jnp.abs(self.high), 1.0))
        return p
