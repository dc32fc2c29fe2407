"""Fitting layer, robust losses: each replaces a residual r by r̃ with ½r̃² = ρ(r), so the
problem stays a sum of squares for Levenberg–Marquardt (f the knee, in g, traced):

- linear:  ρ = r²/2 (least squares);
- soft-L1: ρ = f²(√(1 + (r/f)²) − 1), r̃ = r·√(2/(√(1 + u) + 1)), u = (r/f)²;
- Cauchy:  ρ = f²·ln(1 + (r/f)²)/2,   r̃ = r·√(ln(1 + u)/u).

A loss is a static part of the compiled fit (its kind); the knee is data, so a new knee
does not recompile. The names in ``LOSSES_BY_NAME`` stand for the instances.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

Array = jax.Array


class Loss:
    """A robust loss ρ written as residuals r̃ (½r̃² = ρ(r)); ``name`` is what
    ``FitResult.loss`` reports."""

    name: str

    def __call__(self, r: Array, knee: Array) -> Array:
        """Args: residuals r and the knee f (same units). Returns: r̃."""
        raise NotImplementedError


@dataclass(frozen=True)
class Linear(Loss):
    """Least squares: r̃ = r."""

    name: str = "linear"

    def __call__(self, r, knee):
        return r


@dataclass(frozen=True)
class SoftL1(Loss):
    """Soft-L1: quadratic below the knee, linear beyond it."""

    name: str = "soft_l1"

    def __call__(self, r, knee):
        u = (r / knee) ** 2
        return r * jnp.sqrt(2.0 / (jnp.sqrt(1.0 + u) + 1.0))


@dataclass(frozen=True)
class Cauchy(Loss):
    """Cauchy: logarithmic beyond the knee."""

    name: str = "cauchy"

    def __call__(self, r, knee):
        u = (r / knee) ** 2
        small = u < 1e-8  # log1p(u)/u → 1 − u/2 as u → 0; the double where keeps gradients finite
        return r * jnp.sqrt(jnp.where(small, 1.0 - 0.5 * u, jnp.log1p(u) / jnp.where(small, 1.0, u)))


LOSSES_BY_NAME = {loss.name: loss for loss in (Linear(), SoftL1(), Cauchy())}
