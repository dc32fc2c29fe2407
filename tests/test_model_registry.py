"""The model contract in one place: a model is one module plus one registry entry. A throwaway
model — a linearly decaying pulse, a = −P(1 − t/T) on [0, T] — registered for the test only is
picked up by ``jaxcrash compare``, ``jaxcrash fit --model all`` and the fit report without any
per-model code, and its numbers are its own closed forms (ΔV = −PT/2; v(t_X) = 0 at
t_X = T − √(T² − 2TV/P); X = x(t_X))."""

from __future__ import annotations

import json
import math
import types
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
import pytest
from cli_contract import run

import jaxcrash
from jaxcrash import models
from jaxcrash.models import MODELS
from jaxcrash.models._protocol import extend_beyond_contact
from jaxcrash.models._pulse import pulse_characteristics

BARRIER_T_S = 0.08


class Params(NamedTuple):
    P: object
    T: object


def _contact(params, v0):
    P, T = params.P, params.T
    return lambda tc: (
        v0 * tc - P * (tc**2 / 2 - tc**3 / (6 * T)),
        v0 - P * (tc - tc**2 / (2 * T)),
        -P * (1 - tc / T),
    )


def _t_dynamic_crush(P, T, v0):
    return T - jnp.sqrt(jnp.maximum(T**2 - 2 * T * v0 / P, 0.0))


def _response(params, t, *, v0, mass=None):
    return extend_beyond_contact(_contact(params, v0), jnp.asarray(t), params.T)


def _characteristics(params, *, v0, mass=None):
    P, T = params.P, params.T
    return pulse_characteristics(
        _contact(params, v0),
        v0=v0,
        duration=T,
        speed_change=P * T / 2,
        t_dynamic_crush=_t_dynamic_crush(P, T, v0),
        peak_accel=-P,
        t_peak=0.0 * T,
    )


def _barrier_params(*, v0, mass, restitution):
    return Params(P=2 * v0 * (1.0 + restitution) / BARRIER_T_S, T=BARRIER_T_S)


def _initial_params(measured, *, v0, mass=None):
    return Params(P=-2 * measured["delta_v"] / measured["t_end"], T=measured["t_end"])


DECAY = types.SimpleNamespace(
    NAME="decay",
    NEEDS_MASS=False,
    Params=Params,
    PARAM_UNITS={"P": "m/s^2", "T": "s"},
    response=_response,
    characteristics=_characteristics,
    barrier_params=_barrier_params,
    BOUNDS={"P": (0.0, math.inf), "T": (0.0, math.inf)},
    initial_params=_initial_params,
)


@pytest.fixture
def registered():
    # The one registry line a new model needs, undone after the test.
    models.register(DECAY, fittable=True)
    yield
    del MODELS["decay"]
    models.FITTABLE.discard("decay")


def test_register_checks_the_protocol():
    incomplete = types.SimpleNamespace(**{k: v for k, v in vars(DECAY).items() if k != "initial_params"})
    with pytest.raises(TypeError, match="initial_params"):
        models.register(incomplete, fittable=True)
    wrong_bounds = types.SimpleNamespace(**{**vars(DECAY), "BOUNDS": {"P": (0.0, 1.0)}})
    with pytest.raises(TypeError, match="BOUNDS"):
        models.register(wrong_bounds, fittable=True)


def test_compare_takes_up_a_new_model(capsys, tmp_path, registered):
    status, out, err = run(capsys, "compare", "--plot", tmp_path / "c.png", "--json", tmp_path / "c.json")
    assert status == 0, err
    assert any(line.startswith("decay") for line in out.splitlines())
    decay = json.loads((tmp_path / "c.json").read_text())["models"]["decay"]
    v0, T = 56 / 3.6, BARRIER_T_S
    P = 2 * v0 * 1.15 / T
    t_x = T - math.sqrt(T**2 - 2 * T * v0 / P)
    assert decay["params"]["P"]["value"] == pytest.approx(P)
    assert decay["characteristics"]["restitution"] == pytest.approx(0.15)
    assert decay["characteristics"]["t_dynamic_crush_s"] == pytest.approx(t_x)
    assert decay["characteristics"]["dynamic_crush_m"] == pytest.approx(
        v0 * t_x - P * (t_x**2 / 2 - t_x**3 / (6 * T))
    )


def test_fit_all_takes_up_a_new_model(capsys, tmp_path, registered):
    # A measured decaying pulse, 42 g falling to 0 over 90 ms from 56 km/h (ε ≈ 0.21); the new
    # model recovers it.
    t = np.arange(-0.01, 0.2, 1e-4)
    accel_g = np.where((t >= 0) & (t <= 0.09), -42.0 * (1 - t / 0.09), 0.0)
    csv = tmp_path / "sled.csv"
    csv.write_text("time (s),a (g)\n" + "\n".join(f"{a:.6f},{b:.6f}" for a, b in zip(t, accel_g)) + "\n")
    status, out, err = run(capsys, "fit", csv, "--channel", 1, "--speed-kmh", 56, "--cfc", "none", "--json")
    document = json.loads(out)
    assert "decay" in document["fits"], err
    fit = document["fits"]["decay"]
    assert fit["converged"], fit["reason"]
    # 1 %: the measured velocity integrates the jump at t = 0 by the trapezoid rule.
    assert fit["params"]["P"] == pytest.approx(42 * 9.80665, rel=1e-2)
    assert fit["params"]["T"] == pytest.approx(0.09, rel=1e-2)


def test_fit_batch_takes_up_a_new_model(registered):
    # Three decaying pulses of known peaks and durations (ΔV = PT/2: ε 0.15 to 0.22 from
    # 56 km/h, so each is a plausible barrier pulse), fitted in one batch by the new model.
    t = np.arange(0.0, 0.2, 2e-4)
    peaks, durations = np.array([450.0, 420.0, 380.0]), np.array([0.08, 0.09, 0.1])
    accel = np.where(t <= durations[:, None], -peaks[:, None] * (1 - t / durations[:, None]), 0.0)
    batch = jaxcrash.fit_batch(t, accel, v0=56 / 3.6, model="decay")
    assert np.all(batch.converged)
    np.testing.assert_allclose(batch.params["P"], peaks, rtol=1e-2)
    np.testing.assert_allclose(batch.params["T"], durations, rtol=1e-2)
