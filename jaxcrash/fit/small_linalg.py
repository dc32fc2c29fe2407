"""Fitting layer, dense linear algebra of the fitter's small matrices (p × p, p the number of
free parameters, at most a handful) in plain JAX operations: a linear solve by Gaussian
elimination with partial pivoting and a symmetric eigendecomposition by cyclic Jacobi
rotations.

Why not ``jnp.linalg``: its solve and eigh lower to LAPACK calls, and the first lowering of a
LAPACK call in a process imports SciPy's linear algebra (0.35–0.4 s here, holding Python's
lock) to find the routines; a kept program that calls LAPACK pays the same on loading. For
2 × 2 to 4 × 4 matrices the unrolled elimination and a few Jacobi sweeps are as exact, and
under ``vmap`` they run as plain vector operations over the batch instead of one LAPACK call
per matrix. ``tests/test_small_linalg.py`` checks both against NumPy's LAPACK.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

Array = jax.Array

#: Jacobi sweeps: each about squares the off-diagonal remainder, so six take a 4 × 4 matrix from
#: O(1) to below float64 rounding; two more cost little and leave a margin.
JACOBI_SWEEPS = 8


def solve(a: Array, b: Array) -> Array:
    """x with a·x = b, by Gaussian elimination with partial pivoting (as LAPACK's getrf/getrs),
    unrolled over the static size n.

    Args:
        a: (n, n).
        b: (n,).

    Returns:
        (n,); inf or NaN where ``a`` is singular, as ``jnp.linalg.solve``.
    """
    n = a.shape[-1]
    augmented = jnp.concatenate([a, b[:, None]], axis=1)
    for k in range(n - 1):
        pivot = k + jnp.argmax(jnp.abs(augmented[k:, k]))
        row_k, row_pivot = augmented[k], augmented[pivot]
        augmented = augmented.at[pivot].set(row_k).at[k].set(row_pivot)
        factors = augmented[k + 1 :, k] / augmented[k, k]
        augmented = augmented.at[k + 1 :].add(-factors[:, None] * augmented[k])
    x = jnp.zeros(n, augmented.dtype)
    for k in reversed(range(n)):
        x = x.at[k].set((augmented[k, n] - augmented[k, k + 1 : n] @ x[k + 1 :]) / augmented[k, k])
    return x


def _rotate(pair: tuple[int, int], state: tuple[Array, Array]) -> tuple[Array, Array]:
    """One Jacobi rotation zeroing a[p, q] (Golub & Van Loan, Algorithm 8.5.1)."""
    p, q = pair
    a, vectors = state
    off = a[p, q]
    tiny = jnp.finfo(a.dtype).tiny
    rotating = jnp.abs(off) > tiny
    theta = (a[q, q] - a[p, p]) / (2.0 * jnp.where(rotating, off, 1.0))
    tangent = jnp.where(rotating, jnp.sign(theta) / (jnp.abs(theta) + jnp.sqrt(theta**2 + 1.0)), 0.0)
    tangent = jnp.where(rotating & (theta == 0.0), 1.0, tangent)
    cosine = 1.0 / jnp.sqrt(tangent**2 + 1.0)
    sine = tangent * cosine
    rotation = jnp.eye(a.shape[0], dtype=a.dtype)
    rotation = rotation.at[p, p].set(cosine).at[q, q].set(cosine).at[p, q].set(sine).at[q, p].set(-sine)
    a = rotation.T @ a @ rotation
    return 0.5 * (a + a.T), vectors @ rotation


def eigh(a: Array) -> tuple[Array, Array]:
    """Eigenvalues (ascending) and eigenvectors (columns) of a symmetric matrix, by cyclic
    Jacobi rotations (as ``jnp.linalg.eigh``; the vectors' signs may differ).

    Args:
        a: (n, n), symmetric.

    Returns:
        (eigenvalues (n,), vectors (n, n)).
    """
    n = a.shape[-1]
    pairs = [(p, q) for p in range(n) for q in range(p + 1, n)]

    def sweep(_: Array, state: tuple[Array, Array]) -> tuple[Array, Array]:
        for pair in pairs:
            state = _rotate(pair, state)
        return state

    diagonal, vectors = lax.fori_loop(0, JACOBI_SWEEPS, sweep, (a, jnp.eye(n, dtype=a.dtype)))
    values = jnp.diagonal(diagonal)
    order = jnp.argsort(values)
    return values[order], vectors[:, order]
