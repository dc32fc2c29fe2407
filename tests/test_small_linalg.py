"""The fitter's small dense linear algebra (``jaxcrash.fit.small_linalg``) against NumPy's
LAPACK: solves and symmetric eigendecompositions of 1 × 1 to 4 × 4 matrices as the fitter
meets them (scaled normal matrices, from well conditioned to rank deficient), under jit and
vmap; and the fitter's programs no longer call LAPACK."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from jaxcrash.fit import small_linalg


def _normal_matrices(n, count, seed):
    """Scaled normal matrices JᵀJ/(d dᵀ): unit diagonal, condition up to ~1e12."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        jacobian = rng.normal(size=(3 * n, n)) * 10.0 ** rng.uniform(-3, 3, n)
        if n > 1:  # the last column nearly parallel to the first: condition up to ~1e12
            jacobian[:, -1] = jacobian[:, 0] + 10.0 ** rng.uniform(-6, 0) * jacobian[:, -1]
        normal = jacobian.T @ jacobian
        scale = np.sqrt(np.diag(normal))
        out.append(normal / np.outer(scale, scale))
    return np.array(out)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_solve_matches_lapack(n):
    with jax.enable_x64(True):
        matrices = _normal_matrices(n, 200, seed=n) + 1e-3 * np.eye(n)
        rhs = np.random.default_rng(10 + n).normal(size=(200, n))
        found = np.asarray(jax.jit(jax.vmap(small_linalg.solve))(matrices, rhs))
    expected = np.linalg.solve(matrices, rhs[..., None])[..., 0]
    condition = np.linalg.cond(matrices)
    # Backward stable as LU with partial pivoting: the error is rounding times the condition.
    error = np.max(np.abs(found - expected), axis=1) / np.max(np.abs(expected), axis=1)
    assert np.all(error <= 1e-13 * np.maximum(condition, 1.0))


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_eigh_matches_lapack(n):
    with jax.enable_x64(True):
        matrices = _normal_matrices(n, 200, seed=20 + n)
        values, vectors = (np.asarray(x) for x in jax.jit(jax.vmap(small_linalg.eigh))(matrices))
    expected = np.linalg.eigvalsh(matrices)
    assert np.all(np.diff(values, axis=1) >= 0)  # ascending, as LAPACK's
    assert np.max(np.abs(values - expected)) < 1e-14 * n
    residual = np.einsum("bij,bjk->bik", matrices, vectors) - vectors * values[:, None, :]
    assert np.max(np.abs(residual)) < 1e-14 * n
    orthogonality = np.einsum("bji,bjk->bik", vectors, vectors) - np.eye(n)
    assert np.max(np.abs(orthogonality)) < 1e-14 * n


def test_eigh_of_degenerate_and_diagonal_matrices():
    with jax.enable_x64(True):
        for matrix in (np.eye(3), np.diag([3.0, 1.0, 2.0]), np.ones((2, 2)), np.zeros((4, 4))):
            values, vectors = (np.asarray(x) for x in small_linalg.eigh(matrix))
            assert values == pytest.approx(np.linalg.eigvalsh(matrix), abs=1e-15)
            assert np.allclose(matrix @ vectors, vectors * values, atol=1e-15)


def test_a_singular_solve_is_not_finite_as_lapacks():
    with jax.enable_x64(True):
        x = np.asarray(small_linalg.solve(np.zeros((2, 2)), np.ones(2)))
    assert not np.all(np.isfinite(x))


def test_the_fitters_solve_program_calls_no_lapack():
    from functools import partial

    from jaxcrash.fit import api
    from jaxcrash.fit.problem import Measured, solve
    from jaxcrash.models import get

    with jax.enable_x64(True):
        settings = api._settings_from({})
        for name in ("kelvin", "macmillan", "triangular"):
            model = get(name)
            t = np.arange(1024) * 1e-4
            structure, options = api._fit_settings(name, api._spec_of(name, settings, ""), settings, t)
            data = Measured(
                accel=np.zeros(1024),
                v0=np.float64(15.0),
                mass=np.float64(1500.0),
                peak=np.float64(1.0),
                dynamic_crush=np.float64(1.0),
                window=np.array([0.0, 0.1]),
                record_end=np.float64(0.1),
            )
            start = model.Params(*(1.0 for _ in model.Params._fields))
            text = jax.jit(partial(solve, structure)).lower(options, t, data, start).as_text().lower()
            assert "lapack" not in text, name
