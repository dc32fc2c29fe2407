"""Each model's closed forms against independent numerical integration, and the identities of
MODELS.md (ΔV, X, C, ε, t_X, t_C) between ``response`` and ``characteristics``."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import oracles
import pytest
from scipy.integrate import quad

from jaxcrash.models import campbell, kelvin, mchenry


@functools.cache
def jitted_response(model):
    return jax.jit(model.response)


@functools.cache
def jitted_characteristics(model):
    return jax.jit(model.characteristics)


def evaluate(case, t):
    model, _, params, v0, mass = case
    return [np.asarray(q) for q in jitted_response(model)(params, jnp.asarray(t, float), v0=v0, mass=mass)]


def characteristics_of(case):
    model, _, params, v0, mass = case
    return {
        key: float(value) for key, value in jitted_characteristics(model)(params, v0=v0, mass=mass).items()
    }


def sample_times(ch, count=61):
    return np.linspace(0.0, 1.4 * ch["t_end"], count)


def scales(case, ch):
    return ch["dynamic_crush"] if np.isfinite(ch["dynamic_crush"]) else case[3] * ch["t_end"], case[3]


def test_velocity_and_crush_integrate_the_acceleration(case):
    ch = characteristics_of(case)
    t = sample_times(ch)
    x, v, _ = evaluate(case, t)

    def acceleration(time):
        return float(evaluate(case, np.array(time))[2])

    breakpoints = [ch[key] for key in ("t_dynamic_crush", "t_peak", "t_end") if np.isfinite(ch[key])]
    x_ref, v_ref = oracles.integrate_acceleration(acceleration, case[3], breakpoints, t)
    crush_scale, speed_scale = scales(case, ch)
    np.testing.assert_allclose(v, v_ref, rtol=0, atol=1e-9 * speed_scale)
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-9 * crush_scale)


ODE_CASES = [c for c in __import__("conftest").CASES if c[0] in (campbell, kelvin, mchenry)]


@pytest.mark.parametrize("ode_case", ODE_CASES, ids=[f"{c[0].NAME}[{c[1]}]" for c in ODE_CASES])
def test_lumped_models_solve_their_equation_of_motion(ode_case):
    """Kelvin (3.49), Campbell (3.3) and McHenry's bilinear spring integrated by SciPy."""
    model, _, params, v0, mass = ode_case
    ch = characteristics_of(ode_case)
    t = sample_times(ch)
    if model is kelvin:
        (x_ref, v_ref), t_end = oracles.kelvin_ode(params.k, params.c, mass, v0, t)
    elif model is campbell:
        (x_ref, v_ref), t_end = oracles.campbell_ode(params.k, mass, v0, t)
    else:
        crush = v0 * np.sqrt(mass / params.k1)
        residual = np.clip(params.beta * (crush - params.x0), 0.0, crush)  # the constitutive law (3.42)
        (x_ref, v_ref), t_end = oracles.mchenry_ode(
            params.k1, params.gamma**2 * params.k1, residual, mass, v0, t
        )
    x, v, _ = evaluate(ode_case, t)
    np.testing.assert_allclose(ch["t_end"], t_end, rtol=1e-9)
    np.testing.assert_allclose(v, v_ref, rtol=0, atol=1e-8 * v0)
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-8 * ch["dynamic_crush"])


def test_characteristics_identities(case):
    """v(t_X) = 0 at the maximum of x, X = x(t_X), C = x(t_end), ε = −v(t_end)/V, ΔV = v(t_end) − V,
    and ΔV equals the impulse ∫a dt."""
    ch = characteristics_of(case)
    v0 = case[3]
    t_x, t_end = ch["t_dynamic_crush"], ch["t_end"]
    (x_x, x_end), (v_x, v_end), _ = evaluate(case, np.array([t_x, t_end]))
    crush_scale, _ = scales(case, ch)
    assert abs(v_x) < 1e-9 * v0
    np.testing.assert_allclose(x_x, ch["dynamic_crush"], rtol=1e-10)
    np.testing.assert_allclose(x_end, ch["residual_crush"], rtol=1e-10, atol=1e-12 * crush_scale)
    np.testing.assert_allclose(-v_end / v0, ch["restitution"], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(v_end - v0, ch["delta_v"], rtol=1e-10)
    impulse, _ = quad(
        lambda s: float(evaluate(case, np.array(s))[2]),
        0.0,
        t_end,
        points=[ch["t_peak"], t_x],
        epsabs=1e-11,
        limit=200,
    )
    np.testing.assert_allclose(impulse, ch["delta_v"], rtol=1e-8)
    dense = np.linspace(0.0, t_end, 20001)
    x, _, _ = evaluate(case, dense)
    assert x.max() <= ch["dynamic_crush"] * (1 + 1e-12)


def test_centroid_time_is_the_time_centroid_of_the_pulse(case):
    """t_C = X/V equals ∫t·a dt / ∫a dt on [0, t_X] (MODELS.md conventions)."""
    ch = characteristics_of(case)
    t_x = ch["t_dynamic_crush"]

    def accel(s):
        return float(evaluate(case, np.array(s))[2])

    points = [p for p in (ch["t_peak"],) if 0 < p < t_x]
    moment, _ = quad(lambda s: s * accel(s), 0.0, t_x, points=points or None, epsabs=1e-12, limit=200)
    area, _ = quad(accel, 0.0, t_x, points=points or None, epsabs=1e-12, limit=200)
    np.testing.assert_allclose(moment / area, ch["centroid_time"], rtol=1e-8)
    np.testing.assert_allclose(ch["centroid_time"] / t_x, ch["centroid_ratio"], rtol=1e-12)


def test_peak_is_the_extreme_of_the_pulse(case):
    ch = characteristics_of(case)
    dense = np.linspace(0.0, ch["t_end"], 40001)
    _, _, a = evaluate(case, dense)
    (_, _, a_peak) = evaluate(case, np.array([ch["t_peak"]]))
    np.testing.assert_allclose(a_peak[0], ch["peak_accel"], rtol=1e-10)
    assert a.min() >= ch["peak_accel"] * (1 + 1e-9)
    np.testing.assert_allclose(a.min(), ch["peak_accel"], rtol=1e-5)


def test_free_motion_outside_contact(case):
    """Before contact the vehicle approaches at V; after t_end it leaves at v(t_end), a = 0."""
    ch = characteristics_of(case)
    v0, t_end = case[3], ch["t_end"]
    before = np.array([-0.05, -0.01])
    x, v, a = evaluate(case, before)
    np.testing.assert_allclose(x, v0 * before, rtol=1e-12)
    np.testing.assert_allclose(v, v0, rtol=1e-12)
    assert np.all(a == 0)
    after = t_end + np.array([1e-4, 0.02, 0.5])
    x, v, a = evaluate(case, after)
    assert np.all(a == 0)
    np.testing.assert_allclose(v, ch["delta_v"] + v0, rtol=1e-10, atol=1e-12 * v0)
    np.testing.assert_allclose(x, ch["residual_crush"] + (ch["delta_v"] + v0) * (after - t_end), rtol=1e-10)
