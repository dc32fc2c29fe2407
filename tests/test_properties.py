"""Property-based tests (hypothesis): the MODELS.md identities hold across each model's valid
domain, not only at the hand-picked cases."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxcrash.models import campbell, halfsine, haversine, kelvin, macmillan, mchenry, triangular

SETTINGS = settings(max_examples=30, deadline=None, derandomize=True)
speeds = st.floats(3.0, 30.0)
masses = st.floats(800.0, 3000.0)
restitutions = st.floats(0.01, 0.8)
durations = st.floats(0.04, 0.2)


@functools.partial(jax.jit, static_argnums=0)
def evaluate(model, params, v0, mass):
    ch = model.characteristics(params, v0=v0, mass=mass)
    key_times = jnp.stack([ch["t_dynamic_crush"], ch["t_end"], ch["t_peak"]])
    grid = jnp.linspace(0.0, ch["t_end"], 4001)
    return (
        ch,
        model.response(params, key_times, v0=v0, mass=mass),
        model.response(params, grid, v0=v0, mass=mass),
    )


def check_identities(model, params, v0, mass):
    ch, (x_key, v_key, a_key), (x_grid, _, a_grid) = evaluate(model, params, v0, mass)
    ch = {k: float(v) for k, v in ch.items()}
    assert abs(float(v_key[0])) < 1e-8 * v0  # v(t_X) = 0
    np.testing.assert_allclose(float(x_key[0]), ch["dynamic_crush"], rtol=1e-9)
    assert float(jnp.max(x_grid)) <= ch["dynamic_crush"] * (1 + 1e-9)  # X is the maximum crush
    np.testing.assert_allclose(float(x_key[1]), ch["residual_crush"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(float(v_key[1]) - v0, ch["delta_v"], rtol=1e-9)
    np.testing.assert_allclose(ch["delta_v"], -v0 * (1 + ch["restitution"]), rtol=1e-12)
    assert 0.0 <= ch["restitution"] <= 1.0
    assert -1e-12 * ch["dynamic_crush"] <= ch["residual_crush"] <= ch["dynamic_crush"] * (1 + 1e-12)
    assert 0.0 < ch["t_dynamic_crush"] <= ch["t_end"] * (1 + 1e-12)
    np.testing.assert_allclose(float(a_key[2]), ch["peak_accel"], rtol=1e-9)
    assert float(jnp.min(a_grid)) >= ch["peak_accel"] * (1 + 1e-9)
    assert ch["centroid_ratio"] <= 2 / np.pi + 1e-9 or model is not kelvin


@SETTINGS
@given(st.floats(1e5, 5e6), speeds, masses)
def test_campbell(k, v0, mass):
    check_identities(campbell, campbell.Params(k), v0, mass)


@SETTINGS
@given(st.floats(1e5, 5e6), st.floats(0.2, 1.0), st.floats(0.8, 1.0), st.floats(0.0, 0.3), speeds, masses)
def test_mchenry(k1, gamma, beta, x0, v0, mass):
    check_identities(mchenry, mchenry.Params(k1, gamma, beta, x0), v0, mass)


@SETTINGS
@given(st.floats(0.01, 5.0), st.floats(10.0, 60.0), speeds, masses)
def test_kelvin(zeta, omega, v0, mass):
    check_identities(kelvin, kelvin.Params(mass * omega**2, 2 * zeta * mass * omega), v0, mass)


@SETTINGS
@given(restitutions, durations, speeds)
def test_halfsine(eps, T, v0):
    check_identities(halfsine, halfsine.params_from_delta_v(v0 * (1 + eps), T), v0, None)


@SETTINGS
@given(restitutions, durations, speeds)
def test_haversine(eps, T, v0):
    check_identities(haversine, haversine.params_from_delta_v(v0 * (1 + eps), T), v0, None)


@SETTINGS
@given(restitutions, durations, st.floats(0.05, 0.95), speeds)
def test_triangular(eps, T, k_peak, v0):
    eps = min(eps, (1 + k_peak) / (2 - k_peak))  # C ≥ 0 (3.123 at t = T)
    check_identities(triangular, triangular.params_from_delta_v(v0 * (1 + eps), T, k_peak), v0, None)


@SETTINGS
@given(restitutions, durations, st.floats(0.0, 1.0), speeds)
def test_macmillan(eps, T, beta_fraction, v0):
    beta = 1.0 + beta_fraction * (min(2.0 / eps - 1.0, 3.0) - 1.0)  # 1 ≤ β < 2/ε − 1
    check_identities(macmillan, macmillan.Params(beta, T, eps), v0, None)
