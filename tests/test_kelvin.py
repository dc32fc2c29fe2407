"""Kelvin spring–damper: the smooth form against the seed's three textbook branches, continuity
of values and gradients across ζ = 1, identification (3.77–3.79) round trips and its errors."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import MASS, SPEED, kelvin_params

from jaxcrash.models import ModelError, ModelKind, kelvin

OMEGA = 25.0
T = np.linspace(0.0, 0.2, 41)


def textbook(zeta, omega, v0, t):
    """(3.56)–(3.58) for ζ < 1, (3.63)–(3.65) for ζ = 1, hyperbolic forms for ζ > 1 (no contact end)."""
    decay = np.exp(-zeta * omega * t)
    if zeta < 1:
        wd = omega * np.sqrt(1 - zeta**2)
        x = v0 * decay * np.sin(wd * t) / wd
        v = v0 * decay * (np.cos(wd * t) - zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))
        a = (
            v0
            * omega
            * decay
            * (-2 * zeta * np.cos(wd * t) + (2 * zeta**2 - 1) / np.sqrt(1 - zeta**2) * np.sin(wd * t))
        )
    elif zeta == 1:
        x = v0 * t * decay
        v = v0 * decay * (1 - omega * t)
        a = v0 * omega * decay * (omega * t - 2)
    else:
        wh = omega * np.sqrt(zeta**2 - 1)
        x = v0 * decay * np.sinh(wh * t) / wh
        v = v0 * decay * (np.cosh(wh * t) - zeta * omega * np.sinh(wh * t) / wh)
        a = (
            v0
            * decay
            * (-2 * zeta * omega * np.cosh(wh * t) + (2 * zeta**2 - 1) * omega**2 * np.sinh(wh * t) / wh)
        )
    return x, v, a


@pytest.mark.parametrize("zeta", [0.05, 0.3, 0.999, 1.0, 1.001, 2.0, 6.0])
def test_smooth_form_matches_the_textbook_branches(zeta):
    ch = kelvin.characteristics(kelvin_params(zeta, OMEGA), v0=SPEED, mass=MASS)
    t = T[float(ch["t_end"]) > T]
    got = kelvin.response(kelvin_params(zeta, OMEGA), jnp.asarray(t), v0=SPEED, mass=MASS)
    for value, reference in zip(got, textbook(zeta, OMEGA, SPEED, t)):
        np.testing.assert_allclose(value, reference, rtol=1e-9, atol=1e-9 * np.abs(reference).max())


def test_critical_damping_values_of_the_seed():
    """(3.66): ω·t_X = 1, ω·t_f = 2, ε = e^(−2) at ζ = 1."""
    ch = kelvin.characteristics(kelvin_params(1.0, OMEGA), v0=SPEED, mass=MASS)
    np.testing.assert_allclose(OMEGA * ch["t_dynamic_crush"], 1.0, rtol=1e-13)
    np.testing.assert_allclose(OMEGA * ch["t_end"], 2.0, rtol=1e-13)
    np.testing.assert_allclose(ch["restitution"], math.exp(-2.0), rtol=1e-13)
    np.testing.assert_allclose(ch["centroid_ratio"], math.exp(-1.0), rtol=1e-13)


def test_restitution_falls_monotonically_with_damping():
    """Erratum of MODELS.md: ε goes from 1 (ζ = 0) through e^(−2) (ζ = 1) to 0; underdamped
    means e^(−2) < ε ≤ 1 (the seed's "0 ≤ ε < 0.135" is wrong)."""
    zetas = np.concatenate([np.linspace(1e-6, 0.999, 200), np.linspace(1.001, 50.0, 200)])
    eps = np.asarray(kelvin.restitution_of(jnp.asarray(zetas)))
    assert np.all(np.diff(eps) < 0)
    assert np.all(eps[zetas < 1] > math.exp(-2.0)) and np.all(eps[zetas > 1] < math.exp(-2.0))
    np.testing.assert_allclose(kelvin.restitution_of(1e-9), 1.0, atol=1e-8)


def _features(zeta):
    """Response at fixed times and every characteristic, as one vector, as a function of ζ."""
    params = kelvin_params(zeta, OMEGA)
    x, v, a = kelvin.response(params, jnp.asarray([0.0, 0.01, 0.03, 0.05, 0.07]), v0=SPEED, mass=MASS)
    ch = kelvin.characteristics(params, v0=SPEED, mass=MASS)
    return jnp.concatenate([x, v, a, jnp.stack([ch[k] for k in ch if k not in ("t_peak", "peak_accel")])])


def test_continuity_across_critical_damping_for_values_and_gradients():
    features = jax.jit(_features)
    jacobian = jax.jit(jax.jacfwd(_features))
    at_one = np.asarray(features(1.0))
    slope_at_one = np.asarray(jacobian(1.0))
    assert np.all(np.isfinite(at_one)) and np.all(np.isfinite(slope_at_one))
    for delta in (1e-3, 1e-6, 1e-9):
        for side in (1.0 - delta, 1.0 + delta):
            # Values follow the tangent at ζ = 1 to second order, gradients are continuous.
            remainder = np.asarray(features(side)) - at_one - (side - 1.0) * slope_at_one
            assert np.all(np.abs(remainder) <= (10 * delta**2 + 1e-14) * (np.abs(at_one) + 1e-9))
            change = np.asarray(jacobian(side)) - slope_at_one
            assert np.all(np.abs(change) <= 30 * delta * (np.abs(slope_at_one) + 1e-6))
    # The derivative at ζ = 1 is the central difference across it.
    h = 1e-5
    np.testing.assert_allclose(
        slope_at_one, (features(1 + h) - features(1 - h)) / (2 * h), rtol=1e-6, atol=1e-9
    )


def test_gradients_in_k_and_c_at_critical_damping():
    params = kelvin_params(1.0, OMEGA)

    def final_speed(k, c):
        return kelvin.characteristics(kelvin.Params(k, c), v0=SPEED, mass=MASS)["delta_v"]

    grads = jax.grad(final_speed, argnums=(0, 1))(params.k, params.c)
    h = 1e-6
    fd_k = (final_speed(params.k * (1 + h), params.c) - final_speed(params.k * (1 - h), params.c)) / (
        2 * h * params.k
    )
    fd_c = (final_speed(params.k, params.c * (1 + h)) - final_speed(params.k, params.c * (1 - h))) / (
        2 * h * params.c
    )
    np.testing.assert_allclose(grads, (fd_k, fd_c), rtol=1e-6)


@pytest.mark.parametrize("zeta", [0.01, 0.2, 0.5, 0.9, 1.0, 1.3, 3.0, 20.0])
def test_identification_round_trip(zeta):
    """params → (t_C, t_X) → identify (3.77–3.79) → the same params."""
    params = kelvin_params(zeta, OMEGA)
    ch = kelvin.characteristics(params, v0=SPEED, mass=MASS)
    found = kelvin.identify(ch["centroid_time"], ch["t_dynamic_crush"], MASS)
    np.testing.assert_allclose(found.k, params.k, rtol=1e-9)
    np.testing.assert_allclose(found.c, params.c, rtol=1e-9)


def test_identification_matches_the_seed_formulas_when_underdamped():
    """f = φ/(2π t_X s), k = 4π²f²m, c = 4πfζm with φ = arccos ζ, s = √(1 − ζ²)."""
    zeta, t_x = 0.4, 0.06
    phi, s = math.acos(zeta), math.sqrt(1 - zeta**2)
    ratio = s / phi * math.exp(-zeta * phi / s)
    found = kelvin.identify(ratio * t_x, t_x, MASS)
    f = phi / (2 * math.pi * t_x * s)
    np.testing.assert_allclose(found.k, 4 * math.pi**2 * f**2 * MASS, rtol=1e-9)
    np.testing.assert_allclose(found.c, 4 * math.pi * f * zeta * MASS, rtol=1e-9)


def test_identification_near_the_undamped_edge():
    """Test 10146 gives t_C/t_X ≈ 0.635, just below 2/π: a lightly damped solution exists."""
    found = kelvin.identify(0.635 * 0.07, 0.07, MASS)
    zeta = float(kelvin.damping_ratio(found, MASS))
    assert 0 < zeta < 0.02
    ch = kelvin.characteristics(found, v0=SPEED, mass=MASS)
    np.testing.assert_allclose(ch["centroid_ratio"], 0.635, rtol=1e-9)


@pytest.mark.parametrize("ratio", [2 / math.pi, 0.64, 0.9, 0.0, -0.1])
def test_identification_without_kelvin_solution_raises(ratio):
    with pytest.raises(ValueError, match="no Kelvin solution"):
        kelvin.identify(ratio * 0.07, 0.07, MASS)


def test_no_kelvin_solution_is_a_model_error_with_a_kind():
    with pytest.raises(ModelError, match="no Kelvin solution") as raised:
        kelvin.identify(0.9 * 0.07, 0.07, MASS)
    assert raised.value.kind is ModelKind.NO_SOLUTION
    with pytest.raises(ModelError, match="no Kelvin solution") as raised:
        kelvin.params_from_restitution(1.2, 0.1, MASS)
    assert raised.value.kind is ModelKind.NO_SOLUTION


def test_identify_traced_gives_nan_outside_the_range():
    found = jax.jit(kelvin.identify_traced)(jnp.array([0.5, 0.7]) * 0.07, 0.07, MASS)
    assert np.isfinite(found.k[0]) and np.isnan(found.k[1])


@pytest.mark.parametrize("eps", [0.05, math.exp(-2.0), 0.3, 0.8])
def test_params_from_restitution(eps):
    params = kelvin.params_from_restitution(eps, 0.1, MASS)
    ch = kelvin.characteristics(params, v0=SPEED, mass=MASS)
    np.testing.assert_allclose(ch["restitution"], eps, rtol=1e-10)
    np.testing.assert_allclose(ch["t_end"], 0.1, rtol=1e-10)


def test_peak_time_switches_to_contact_start_at_half_critical_damping():
    """For ζ ≥ 1/2 the largest deceleration is the jump a(0) = −cV/m; below, it is interior."""
    for zeta, interior in ((0.3, True), (0.49, True), (0.5, False), (0.8, False), (2.0, False)):
        params = kelvin_params(zeta, OMEGA)
        ch = kelvin.characteristics(params, v0=SPEED, mass=MASS)
        assert (float(ch["t_peak"]) > 0) is interior
        if not interior:
            np.testing.assert_allclose(ch["peak_accel"], -params.c * SPEED / MASS, rtol=1e-12)


def test_effective_params_of_two_vehicles():
    """Two identical Kelvin fronts in series: k_c = k/2, c_c = c/2 (3.80–3.85); with m_c = m/2 the
    pair has the single vehicle's ω and ζ."""
    params = kelvin_params(0.4, OMEGA)
    pair = kelvin.effective_params(params, params)
    m_c = kelvin.effective_mass(MASS, MASS)
    np.testing.assert_allclose(
        kelvin.natural_frequency(pair, m_c), kelvin.natural_frequency(params, MASS), rtol=1e-14
    )
    np.testing.assert_allclose(kelvin.damping_ratio(pair, m_c), 0.4, rtol=1e-14)


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.3, 0.999, 1.0, 1.001, 2.0, 6.0])
@pytest.mark.parametrize(("n", "dt"), [(1, 1e-4), (2, 1e-4), (7, 3e-3), (2001, 1e-4), (4097, 5e-5)])
def test_response_on_a_grid_is_the_response_at_its_samples(zeta, n, dt):
    """Transition matrices (Φ(jBΔt)·L·g(iΔt)) against the closed form at every sample, and
    against the textbook branches inside contact (an independent oracle)."""
    params = kelvin_params(zeta, OMEGA)
    t = np.arange(n) * dt
    got = jax.jit(lambda p: kelvin.response_on_grid(p, n, dt, v0=SPEED, mass=MASS))(params)
    for value, reference in zip(got, kelvin.response(params, jnp.asarray(t), v0=SPEED, mass=MASS)):
        np.testing.assert_allclose(value, reference, rtol=1e-12, atol=1e-12 * np.abs(reference).max())
    inside = t < float(kelvin.characteristics(params, v0=SPEED, mass=MASS)["t_end"])
    for value, reference in zip(got, textbook(zeta, OMEGA, SPEED, t[inside])):
        np.testing.assert_allclose(np.asarray(value)[inside], reference, rtol=1e-9, atol=1e-9 * SPEED)


def test_response_on_a_grid_differentiates_like_the_response():
    t = jnp.arange(2001) * 1e-4

    def on_grid(kc):
        return jnp.stack(kelvin.response_on_grid(kelvin.Params(*kc), 2001, 1e-4, v0=SPEED, mass=MASS))

    def closed_form(kc):
        return jnp.stack(kelvin.response(kelvin.Params(*kc), t, v0=SPEED, mass=MASS))

    for zeta in (0.2, 1.0, 3.0):
        params = kelvin_params(zeta, OMEGA)
        kc = jnp.stack(params)
        got, expected = jax.jacfwd(on_grid)(kc), jax.jacfwd(closed_form)(kc)
        # A sample exactly at t_end (ζ = 1 here: t_end = 2/ω = 0.08 s) sits on the contact's
        # kink, where a's derivative is one-sided and the two forms take different sides.
        t_end = float(kelvin.characteristics(params, v0=SPEED, mass=MASS)["t_end"])
        smooth = ~np.isclose(np.asarray(t), t_end, rtol=0.0, atol=1e-12)
        for j in range(2):
            scale = np.abs(expected[..., j]).max()
            np.testing.assert_allclose(got[:, smooth, j], expected[:, smooth, j], atol=1e-11 * scale)


def test_sampled_response_falls_back_to_the_response():
    from jaxcrash.models import halfsine
    from jaxcrash.models._protocol import sampled_response

    params = halfsine.Params(P=300.0, T=0.08)
    got = sampled_response(halfsine, params, 1001, 2e-4, v0=SPEED)
    expected = halfsine.response(params, jnp.arange(1001) * 2e-4, v0=SPEED)
    for value, reference in zip(got, expected):
        np.testing.assert_array_equal(value, reference)
