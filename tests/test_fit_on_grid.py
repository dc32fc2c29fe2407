"""The fitter evaluates Kelvin's and Campbell's motion on a record's uniform grid (transition
matrices, the models' ``response_on_grid``) instead of their closed forms at every sample, where
the record's clock allows it (``problem.samples_on_grid``). The oracle is the same fit with the
grid switched off: the closed form at every sample, as before. Both must give the same fit to
rounding — on the real test 10146 (single fits) and on a synthetic batch with pre-impact
samples — and every other fit test runs on the grid too, against its own oracles."""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest
from data_root import nhtsa_test_dir

import jaxcrash
from jaxcrash.fit import problem
from jaxcrash.io import read_ev5
from jaxcrash.models import campbell
from jaxcrash.signal import condition
from jaxcrash.units import STANDARD_GRAVITY

#: How closely the two fits agree: rounding, amplified in the errors by the fit's conditioning
#: (Kelvin's c on test 10146 is known to ±80 %, and its error agrees to 1e-8).
RTOL = 1e-7


def _every_sample(monkeypatch):
    monkeypatch.setattr(problem, "samples_on_grid", lambda model_name, t: False)


def _numbers(document, prefix=""):
    """The numbers of a JSON-like document, by path (None for an undefined one)."""
    if isinstance(document, dict):
        return {
            k: v for key, value in document.items() for k, v in _numbers(value, f"{prefix}/{key}").items()
        }
    if isinstance(document, list | tuple):
        return {k: v for i, value in enumerate(document) for k, v in _numbers(value, f"{prefix}/{i}").items()}
    return {prefix: document}


def test_the_clock_decides_the_grid():
    t = -0.05 + np.arange(3500) * 1e-4
    assert problem.samples_on_grid("kelvin", t) and problem.samples_on_grid("campbell", t)
    assert problem.samples_on_grid("kelvin", np.round(t, 6))  # a text clock of whole µs at 10 kHz
    assert not problem.samples_on_grid("halfsine", t)  # no grid form
    # A clock a millionth of a step off its grid, or 25.6 kHz read to whole µs (2.5 % of a step).
    jitter = 1e-6 * 1e-4 * np.random.default_rng(0).standard_normal(t.size)
    assert not problem.samples_on_grid("kelvin", t + jitter)
    assert not problem.samples_on_grid("kelvin", np.round(np.arange(2000) / 25600.0, 6))
    assert not problem.samples_on_grid("kelvin", t[:1])
    assert not problem.samples_on_grid("kelvin", t[::-1])


@pytest.fixture(scope="module")
def crossmembers():
    camry = read_ev5(nhtsa_test_dir(10146))
    return condition([camry.trace(93), camry.trace(94)], cfc=60)


@pytest.mark.parametrize("model", ["kelvin", "campbell"])
def test_a_fit_on_the_grid_is_the_fit_at_every_sample(crossmembers, model, monkeypatch):
    assert problem.samples_on_grid(model, crossmembers.time_s)
    on_grid = jaxcrash.fit(crossmembers, model, multistart=False, rating=False)
    _every_sample(monkeypatch)
    every = jaxcrash.fit(crossmembers, model, multistart=False, rating=False)
    assert on_grid.converged and every.converged
    assert on_grid.iterations == every.iterations
    got, expected = _numbers(on_grid.as_dict()), _numbers(every.as_dict())
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        if isinstance(value, float):
            # A discrepancy of a fit from the measured pulse, in standard errors, cancels digits.
            absolute = 1e-6 if key.startswith("/discrepancy_sigma") else 1e-12
            assert got[key] == pytest.approx(value, rel=RTOL, abs=absolute), key
        else:
            assert got[key] == value, key
    for fitted, reference in zip(on_grid.fitted, every.fitted):
        np.testing.assert_allclose(fitted, reference, rtol=0, atol=RTOL * np.abs(reference).max())


def test_a_batch_on_the_grid_is_the_batch_at_every_sample(monkeypatch):
    """Campbell traces (the batch's programs compile in half Kelvin's time; Kelvin's solve is
    compared above) of a record that starts 10 ms before the impact (the impact sample a
    rounding away from 0), with noise, in float64."""
    rng = np.random.default_rng(3)
    n, m, mass, v0 = 40, 1500, 1500.0, 15.6
    t = np.arange(m) * 1e-4 - 0.01
    k = rng.uniform(5e5, 1.2e6, n)
    _, _, a = jax.vmap(lambda k: campbell.response(campbell.Params(k), t, v0=v0, mass=mass))(k)
    accel = np.asarray(a) + rng.normal(scale=0.5 * STANDARD_GRAVITY, size=(n, m))

    def fit():
        return jaxcrash.fit_batch(t, accel, v0=v0, mass=mass, model="campbell", dtype="float64")

    on_grid = fit()
    _every_sample(monkeypatch)
    every = fit()
    assert on_grid.converged.all() and every.converged.all()
    np.testing.assert_array_equal(on_grid.iterations, every.iterations)
    # An error that is rounding (Campbell's t_C/t_X is 2/π whatever k) compares against its value.
    for values, errors in (("params", "stderr"), ("derived", "derived_stderr")):
        for key, reference in getattr(every, values).items():
            scale = 1e-12 * float(np.abs(reference).max())
            for name in (values, errors):
                np.testing.assert_allclose(
                    getattr(on_grid, name)[key],
                    getattr(every, name)[key],
                    rtol=RTOL,
                    atol=scale,
                    err_msg=name,
                )
    for name in ("cost", "rmse_g", "r_squared", "variance_inflation"):
        np.testing.assert_allclose(getattr(on_grid, name), getattr(every, name), rtol=1e-9, err_msg=name)
    assert math.isclose(float(np.median(on_grid.params["k"] / k)), 1.0, rel_tol=0.01)
