"""Model layer, numerical helpers: branch-safe elementary functions and a bounded root finder.

Pure JAX, no I/O. Every helper keeps values *and* gradients finite on the branch that is not
selected (the "double where" pattern), so models built from them can be differentiated
everywhere in their valid domain.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
from jax import lax
from jax.typing import ArrayLike

Array = jax.Array


def as_inexact(*values: ArrayLike) -> list[Array]:
    """The values as arrays of one floating dtype.

    Args:
        *values: arrays or numbers.

    Returns:
        The values as arrays of their common floating dtype, integers promoted to the default
        float (float32 stays float32, whatever jax_enable_x64 says).
    """
    dtype = jnp.result_type(*values, float)
    return [jnp.asarray(value, dtype) for value in values]


def safe_sqrt(x: Array) -> Array:
    """√x for x > 0 and 0 elsewhere, with a finite (zero) gradient where x ≤ 0.

    Args:
        x: the radicand.

    Returns:
        √x, or 0.
    """
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1.0)), 0.0)


def safe_power(base: Array, exponent: Array) -> Array:
    """base**exponent for base > 0 and 0 where base ≤ 0; gradients finite in both arguments.

    Args:
        base: the base.
        exponent: the exponent.

    Returns:
        base**exponent, or 0.
    """
    positive = base > 0
    return jnp.where(positive, jnp.where(positive, base, 1.0) ** exponent, 0.0)


def safe_divide(numerator: Array, denominator: Array) -> Array:
    """numerator/denominator, and 0 where the denominator is 0 (gradients stay finite).

    Args:
        numerator: the dividend.
        denominator: the divisor.

    Returns:
        The quotient, or 0.
    """
    nonzero = denominator != 0
    return jnp.where(nonzero, numerator / jnp.where(nonzero, denominator, 1.0), 0.0)


def polynomial(coefficients: Sequence[float], z: Array) -> Array:
    """Σ coefficients[n]·zⁿ by Horner's rule (a short, fixed series: unrolled at trace time).

    Args:
        coefficients: the series' coefficients, lowest order first.
        z: the argument.

    Returns:
        The polynomial's value at z.
    """
    result = jnp.zeros_like(z) + coefficients[-1]
    for coefficient in reversed(coefficients[:-1]):
        result = result * z + coefficient
    return result


def bracketed_root(
    f: Callable[..., Array],
    lo: ArrayLike,
    hi: ArrayLike,
    *args: Array,
    iterations: int = 64,
) -> Array:
    """Root of a function that changes sign once on [lo, hi], elementwise.

    Bisection runs a fixed number of steps (static shape, jit- and vmap-friendly) on values
    with gradients stopped; one Newton step from the bracketed root then carries the
    implicit-function derivative dx/dθ = −(∂f/∂θ)/(∂f/∂x), so the root is differentiable with
    respect to ``args`` without differentiating through the loop.

    Args:
        f: ``f(x, *args)``, elementwise in x.
        lo: lower end of the bracket.
        hi: upper end of the bracket.
        *args: the parameters of ``f``, broadcast with the bracket.
        iterations: bisection steps.

    Returns:
        The root, shaped like the broadcast bracket and arguments.
    """
    dtype = jnp.result_type(lo, hi, *args, float)
    shape = jnp.broadcast_shapes(*(jnp.shape(value) for value in (lo, hi, *args)))
    low, high = (jnp.broadcast_to(jnp.asarray(bound, dtype), shape) for bound in (lo, hi))
    frozen = [lax.stop_gradient(a) for a in args]
    f_lo = f(lax.stop_gradient(low), *frozen)

    def bisect(_: jax.Array, bracket: tuple[Array, Array]) -> tuple[Array, Array]:
        a, b = bracket
        mid = 0.5 * (a + b)
        same_sign_as_lo = jnp.sign(f(mid, *frozen)) == jnp.sign(f_lo)
        return jnp.where(same_sign_as_lo, mid, a), jnp.where(same_sign_as_lo, b, mid)

    a, b = lax.fori_loop(0, iterations, bisect, (lax.stop_gradient(low), lax.stop_gradient(high)))
    x0 = 0.5 * (a + b)
    value, slope = jax.jvp(lambda x: f(x, *args), (x0,), (jnp.ones_like(x0),))
    # At a double root (slope 0) the derivative is unbounded: keep the bracketed value there.
    return jnp.clip(x0 - safe_divide(value, slope), lax.stop_gradient(low), lax.stop_gradient(high))
