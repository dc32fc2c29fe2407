"""Measured pulse of NHTSA test 10146 (2018 Camry, 57.09 km/h into a rigid load-cell barrier):
the physics the record must obey — ΔV, barrier impulse against momentum, barrier force against
m·a — checked on our conditioned channels. The data come from the data root; missing data
fails."""

from __future__ import annotations

import math

import numpy as np
import pytest
from data_root import nhtsa_test_dir

from jaxcrash.io import read_ev5
from jaxcrash.signal import barrier_force, condition, force_crush
from jaxcrash.units import to_kmh

MASS = 1719.0


@pytest.fixture(scope="module")
def camry():
    return read_ev5(nhtsa_test_dir(10146))


@pytest.fixture(scope="module")
def crossmembers(camry):
    """The mean of the left and right rear-seat crossmembers (curves 93, 94), CFC 60."""
    return condition([camry.trace(93), camry.trace(94)], cfc=60)


@pytest.fixture(scope="module")
def barrier(camry):
    return barrier_force(camry, cfc=60)


@pytest.mark.parametrize("curve", [93, 94])
def test_delta_v_of_each_crossmember(camry, curve):
    pulse = condition(camry.trace(curve), cfc=60)
    assert pulse.impact_speed_mps == pytest.approx(57.09 / 3.6)
    assert pulse.mass_kg == MASS
    for key in ("delta_v", "delta_v_record_end"):
        assert -67.0 < to_kmh(pulse.metrics[key]) < -63.0, key
    # Rebound: ΔV exceeds the impact speed by the rebound speed.
    assert pulse.metrics["delta_v"] == pytest.approx(
        pulse.metrics["rebound_velocity"] - pulse.impact_speed_mps
    )


def test_barrier_impulse_over_mass_matches_delta_v(crossmembers, barrier):
    t_end = crossmembers.metrics["t_end"]
    impulse = barrier.impulse_ns(t_end)
    assert impulse / MASS == pytest.approx(-crossmembers.metrics["delta_v"], rel=0.05)


def test_peak_barrier_force_matches_mass_times_peak_acceleration(crossmembers, barrier):
    assert barrier.recorded_sign in (-1.0, 1.0)
    assert len(barrier.channels) > 100
    assert barrier.peak_force_n == pytest.approx(-MASS * crossmembers.metrics["peak_accel"], rel=0.05)


def test_pulse_quantities_are_those_of_a_frontal_ncap_test(crossmembers):
    m = crossmembers.metrics
    assert m["pulse_complete"]
    # Dynamic crush is bounded by the static crush (518 mm) plus the spring-back; the
    # velocity crosses zero after the peak and the pulse ends after t_X.
    assert 0.518 < m["dynamic_crush"] < 0.9
    assert m["t_peak"] < m["t_dynamic_crush"] < m["t_end"] < 0.2
    assert 0 < m["residual_crush"] < m["dynamic_crush"]
    assert 0.05 < m["restitution"] < 0.3
    # Identity of MODELS.md: t_C = X/v0; and the ratio sits near the Kelvin limit 2/π.
    assert m["centroid_time"] * crossmembers.impact_speed_mps == pytest.approx(m["dynamic_crush"])
    assert m["centroid_ratio"] == pytest.approx(2 / math.pi, abs=0.02)
    # Centroid of the area under a(t) on [0, t_X], computed directly.
    t, a = crossmembers.time_s, crossmembers.accel_mps2
    inside = (t >= 0) & (t <= m["t_dynamic_crush"])
    centroid = np.trapezoid(t[inside] * a[inside], t[inside]) / np.trapezoid(a[inside], t[inside])
    assert centroid == pytest.approx(m["centroid_time"], rel=0.01)
    assert 15 * 9.80665 < m["olc"] < 40 * 9.80665


def test_force_crush_curve(crossmembers, barrier):
    x, f = force_crush(crossmembers, barrier)
    assert x.max() == pytest.approx(crossmembers.metrics["dynamic_crush"], rel=1e-3)
    assert f.max() == pytest.approx(barrier.peak_force_n)  # the peak falls inside the contact
    loading = np.arange(x.size) <= np.argmax(x)
    assert np.all(np.diff(x[loading]) >= 0)  # crush grows until t_X
    # Energy: the barrier's work over the loading phase against the kinetic energy. Looser
    # than the momentum check: the rear-seat crossmember's displacement is not that of every
    # part of the car the barrier pushes on (the engine block stops earlier), which weights
    # the force differently; measured 1.15 here.
    work = np.trapezoid(f[loading], x[loading])
    kinetic = 0.5 * MASS * crossmembers.impact_speed_mps**2
    assert 1.0 < work / kinetic < 1.25


def test_shortened_engine_record(camry, crossmembers):
    pulse = condition(camry.trace(96), cfc=60)
    assert pulse.time_s[-1] == pytest.approx(0.0669)  # "No valid data after 67 ms"
    # The engine block meets the barrier first: it stops sooner and harder than the
    # passenger compartment, within the valid part of its record.
    m, body = pulse.metrics, crossmembers.metrics
    assert m["pulse_complete"] and m["t_end"] < 0.067
    assert m["t_dynamic_crush"] < body["t_dynamic_crush"]
    assert m["peak_accel"] < 2 * body["peak_accel"]


def test_redundant_sensors_agree(camry, crossmembers):
    redundant = condition([camry.trace(99), camry.trace(100)], cfc=60)
    assert redundant.metrics["delta_v"] == pytest.approx(crossmembers.metrics["delta_v"], rel=0.02)
    assert redundant.metrics["dynamic_crush"] == pytest.approx(
        crossmembers.metrics["dynamic_crush"], rel=0.03
    )
