"""Macmillan power-curve model: the vehicle constants (3.136–3.147) against their definitions."""

import math

import jax
import numpy as np
import pytest
from conftest import MASS, SPEED

from jaxcrash.models import macmillan

PULSES = [(1.0, 0.1, 0.3), (1.5, 0.09, 0.15), (1.9, 0.12, 0.05), (1.2, 0.08, 0.6), (1.05, 0.11, 0.01)]


@pytest.mark.parametrize("beta,T,eps", PULSES)
def test_constants_round_trip(beta, T, eps):
    params = macmillan.Params(beta, T, eps)
    constants = macmillan.to_constants(params, v0=SPEED, mass=MASS)
    back = macmillan.from_constants(constants, v0=SPEED, mass=MASS)
    np.testing.assert_allclose(back, params, rtol=1e-9)
    fixed = macmillan.from_constants(constants, v0=SPEED, mass=MASS, beta=beta)
    np.testing.assert_allclose(fixed, params, rtol=1e-9)


@pytest.mark.parametrize("beta,T,eps", PULSES)
def test_constants_satisfy_their_definitions(beta, T, eps):
    params = macmillan.Params(beta, T, eps)
    beta0, K, K_r = (float(v) for v in macmillan.to_constants(params, v0=SPEED, mass=MASS))
    np.testing.assert_allclose(beta0 - (beta0 - 1) * eps, beta, rtol=1e-12)  # (3.136)
    np.testing.assert_allclose(K * T**2, MASS * (1 + eps) * (beta + 1) * (beta + 2), rtol=1e-12)  # (3.139)
    f_av = float(macmillan.average_force(params, v0=SPEED, mass=MASS))
    np.testing.assert_allclose(math.exp(-f_av / K_r), eps, rtol=1e-12)  # (3.141)
    ch = macmillan.characteristics(params, v0=SPEED, mass=MASS)
    f_max = float(macmillan.peak_force(params, v0=SPEED, mass=MASS))
    np.testing.assert_allclose(f_max, -MASS * float(ch["peak_accel"]), rtol=1e-12)
    shape = beta**beta / (beta + 1) ** (beta + 1)
    c = (1 + eps) * (beta + 1) * (beta + 2)
    np.testing.assert_allclose(f_max, K * T * SPEED * shape, rtol=1e-12)
    np.testing.assert_allclose(f_max, SPEED * shape * math.sqrt(K * MASS * c), rtol=1e-12)
    np.testing.assert_allclose(
        f_max, K_r * math.log(1 / eps) * (beta + 2) * (beta / (beta + 1)) ** beta, rtol=1e-12
    )  # (3.147)
    # (3.146): C·K/K_r from the residual crush alone.
    residual = float(ch["residual_crush"])
    rhs = math.log(1 / eps) * (beta + 1) * (beta + 2) * (2 * (1 + eps) - (beta + 3) * eps) / (beta + 3)
    np.testing.assert_allclose(residual * K / K_r, rhs, rtol=1e-12)


def test_residual_crush_vanishes_at_the_upper_bound_of_beta():
    """1 ≤ β < 2/ε − 1 keeps C > 0 (3.135)."""
    eps = 0.5
    at_bound = macmillan.characteristics(macmillan.Params(2 / eps - 1, 0.1, eps), v0=SPEED)
    np.testing.assert_allclose(at_bound["residual_crush"], 0.0, atol=1e-14)
    inside = macmillan.characteristics(macmillan.Params(2 / eps - 1.1, 0.1, eps), v0=SPEED)
    assert float(inside["residual_crush"]) > 0


def test_peak_time():
    """t_m = T/(β + 1) (3.143), where the jerk is zero."""
    params = macmillan.Params(1.7, 0.1, 0.2)
    t_m = float(macmillan.characteristics(params, v0=SPEED)["t_peak"])
    jerk = jax.grad(lambda t: macmillan.response(params, t, v0=SPEED)[2])(t_m)
    assert abs(float(jerk)) < 1e-8 * SPEED / 0.1**2
    np.testing.assert_allclose(t_m, 0.1 / 2.7, rtol=1e-14)
