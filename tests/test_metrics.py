"""Signal layer: pulse metrics of sampled pulses against the models' closed forms and an
analytic OLC, plus the edge cases (record ending mid-pulse, a vehicle that never stops)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxcrash.models import halfsine, kelvin, triangular
from jaxcrash.signal import METRIC_UNITS, detect_time_zero, kinematics, olc, pulse_metrics
from jaxcrash.units import STANDARD_GRAVITY

FS = 100_000.0
T = np.arange(-0.010, 0.200, 1.0 / FS)
V0 = 15.6

CASES = [
    ("kelvin", kelvin, kelvin.Params(k=8.0e5, c=1.2e4), 1500.0),
    ("halfsine", halfsine, halfsine.Params(P=400.0, T=0.09), None),
    ("triangular", triangular, triangular.Params(P=420.0, T=0.1, k_peak=0.4), None),
]


@pytest.mark.parametrize("name, model, params, mass", CASES, ids=[c[0] for c in CASES])
def test_metrics_of_sampled_model_match_its_closed_forms(name, model, params, mass):
    _, _, a = model.response(params, T, v0=V0, mass=mass)
    expected = model.characteristics(params, v0=V0, mass=mass)
    got = pulse_metrics(T, a, v0=V0)
    dt = 1.0 / FS
    for key, tolerance in [("t_dynamic_crush", 2 * dt), ("t_peak", dt)]:
        assert float(got[key]) == pytest.approx(float(expected[key]), abs=tolerance), key
    for key in (
        "dynamic_crush",
        "residual_crush",
        "delta_v",
        "centroid_time",
        "centroid_ratio",
        "peak_accel",
        "restitution",
    ):
        assert float(got[key]) == pytest.approx(float(expected[key]), rel=2e-3, abs=1e-6), key
    # The velocity minimum is the end of contact (a = 0 after it; within a sample or two).
    assert float(got["t_end"]) == pytest.approx(float(expected["t_end"]), abs=3 * dt)
    assert bool(got["pulse_complete"])
    assert float(got["mean_accel"]) == pytest.approx(
        float(expected["delta_v"]) / float(expected["t_end"]), rel=5e-3
    )


def test_keys_and_units_agree():
    _, _, a = halfsine.response(halfsine.Params(P=400.0, T=0.09), T, v0=V0)
    assert set(pulse_metrics(T, a, v0=V0)) == set(METRIC_UNITS)


def test_olc_of_constant_deceleration_matches_closed_form():
    # a = −A until the vehicle stops. Free flight ends when A·t1²/2 = 65 mm; then the relative
    # velocity falls linearly from A·t1 to 0 over Δ with area 235 mm, so Δ = 0.47/(A·t1), and
    # OLC = A·t2/Δ.
    decel, v0 = 20 * STANDARD_GRAVITY, 30.0
    t = np.arange(-0.01, 0.3, 1e-5)
    a = np.where((t >= 0) & (t < v0 / decel), -decel, 0.0)
    t1 = math.sqrt(2 * 0.065 / decel)
    span = 2 * 0.235 / (decel * t1)
    value, got_t1, got_t2 = olc(t, *kinematics(t, a, v0=v0), v0=v0)
    assert float(got_t1) == pytest.approx(t1, abs=2e-5)
    assert float(got_t2) == pytest.approx(t1 + span, abs=2e-5)
    assert float(value) == pytest.approx(decel * (t1 + span) / span, rel=1e-3)


def test_record_ending_mid_pulse_gives_nan_residual_crush():
    params = halfsine.Params(P=400.0, T=0.09)
    short = T[T < 0.07]
    _, _, a = halfsine.response(params, short, v0=V0)
    got = pulse_metrics(short, a, v0=V0)
    assert not bool(got["pulse_complete"])
    assert math.isnan(float(got["residual_crush"])) and math.isnan(float(got["restitution"]))
    assert float(got["dynamic_crush"]) == pytest.approx(
        float(halfsine.characteristics(params, v0=V0)["dynamic_crush"]), rel=2e-3
    )


def test_vehicle_that_never_stops_has_no_dynamic_crush():
    _, _, a = halfsine.response(halfsine.Params(P=100.0, T=0.09), T, v0=V0)  # ΔV 5.7 < 15.6 m/s
    got = pulse_metrics(T, a, v0=V0)
    assert math.isnan(float(got["t_dynamic_crush"])) and math.isnan(float(got["dynamic_crush"]))
    assert not bool(got["pulse_complete"])
    assert float(got["delta_v"]) == pytest.approx(-2 * 100.0 * 0.09 / math.pi, rel=1e-3)


def test_jit_and_vmap_over_pulses():
    peaks = jnp.array([300.0, 400.0, 500.0])
    pulses = jax.vmap(lambda p: halfsine.response(halfsine.Params(P=p, T=0.09), T, v0=V0)[2])(peaks)
    batched = jax.jit(jax.vmap(lambda a: pulse_metrics(T, a, v0=V0)))(pulses)
    for i in range(3):
        one = pulse_metrics(T, pulses[i], v0=V0)
        for key in METRIC_UNITS:
            np.testing.assert_allclose(batched[key][i], one[key], rtol=1e-12, equal_nan=True)


def test_gradient_of_dynamic_crush_with_respect_to_peak():
    def crush(p):
        _, _, a = halfsine.response(halfsine.Params(P=p, T=0.09), T, v0=V0)
        return pulse_metrics(T, a, v0=V0)["dynamic_crush"]

    p, h = 400.0, 1e-3
    finite_difference = (crush(p + h) - crush(p - h)) / (2 * h)
    assert float(jax.grad(crush)(p)) == pytest.approx(float(finite_difference), rel=1e-4)


def test_detect_time_zero_finds_the_foot_of_a_late_pulse():
    start = 0.0123
    t = np.arange(-0.02, 0.2, 1e-4)
    _, _, a = halfsine.response(halfsine.Params(P=400.0, T=0.09), t - start, v0=V0)
    noise = np.random.default_rng(0).normal(scale=0.05 * STANDARD_GRAVITY, size=t.size)
    found = float(detect_time_zero(t, np.asarray(a) + noise, STANDARD_GRAVITY))
    assert found == pytest.approx(start, abs=3e-4)
    assert math.isnan(float(detect_time_zero(t, noise, STANDARD_GRAVITY)))
