"""Vehicle-to-vehicle tests, one vehicle at a time: a struck vehicle at rest is a valid input
(``condition``, the pulse metrics, ``jaxcrash pulse``): its ΔV, peak and timing are measured and
what needs the vehicle to stop is undefined with a note, not an error. The tests are labelled
synthetic EV5 files whose two vehicles' pulses come from ``jaxcrash.pair`` (a haversine pair:
momentum exact), so the oracle is the pair model's ΔV and peaks."""

from __future__ import annotations

import json
import math

import jax
import numpy as np
import pytest
from cli_contract import run
from test_ev5 import make_spec, write_ev5

from jaxcrash import pair
from jaxcrash.io import read_ev5
from jaxcrash.models import haversine
from jaxcrash.signal import condition
from jaxcrash.units import STANDARD_GRAVITY

N, NFP = 3000, -200


def _vtv_test(folder, *, rear_end=False):
    """A two-vehicle EV5 test (vehicle 2 at rest, struck by vehicle 1) and the pair's numbers.

    Head-on, B faces A and is pushed backward along its own axis (its XG reads −a_B); struck
    from behind (``rear_end``) it is pushed forward (+a_B)."""
    spec = make_spec(n_vehicles=2, n=N, nfp=NFP, barrier=False)
    spec["test"] = 12345
    speed = spec["vehicles"][0]["speed_kmh"] / 3.6
    mass_a, mass_b = spec["vehicles"][0]["mass"], spec["vehicles"][1]["mass"]
    t = (np.arange(N) + NFP) / spec["rate"]
    params_a = haversine.Params(P=300.0, T=0.09)
    params_b = params_a._replace(P=300.0 * mass_a / mass_b)
    with jax.enable_x64(True):
        (_, _, a_a), (_, _, a_b) = pair.response(
            "haversine", params_a, params_b, t, mass_a=mass_a, mass_b=mass_b, closing_speed=speed
        )
        found = pair.characteristics(
            "haversine", params_a, params_b, mass_a=mass_a, mass_b=mass_b, closing_speed=speed
        )
    sign_b = 1.0 if rear_end else -1.0
    spec["channels"][0]["values"] = [float(x) for x in np.asarray(a_a) / STANDARD_GRAVITY]
    spec["channels"][1]["values"] = [float(x) for x in sign_b * np.asarray(a_b) / STANDARD_GRAVITY]
    write_ev5(folder, spec)
    return read_ev5(folder), {key: float(value) for key, value in found.items()}, sign_b


@pytest.mark.parametrize("rear_end", [False, True])
def test_a_struck_vehicle_at_rest_has_its_delta_v_peak_and_timing_and_nothing_that_needs_a_stop(
    tmp_path, rear_end
):
    test, found, sign_b = _vtv_test(tmp_path / "gen", rear_end=rear_end)
    pulse = condition(test.trace(2), cfc=None)
    assert pulse.impact_speed_mps == 0.0
    m = pulse.metrics
    # In B's own frame its ΔV and peak are the pair's, signed by which way it was pushed.
    assert m["delta_v"] == pytest.approx(sign_b * found["delta_v_b"], rel=1e-3)
    assert m["peak_accel"] == pytest.approx(sign_b * found["peak_accel_b"], rel=1e-3)
    assert m["t_end"] == pytest.approx(found["t_end"], abs=2e-4)
    assert m["t_peak"] == pytest.approx(found["t_end"] / 2, abs=2e-4)  # the haversine's middle
    check = pulse.check
    assert check.rules == ("at_rest",) and "at rest before the impact" in check.findings[0]
    shown = check.shown(m)
    for key in ("t_dynamic_crush", "dynamic_crush", "residual_crush", "restitution", "olc", "centroid_ratio"):
        assert math.isnan(shown[key]), key
    assert not check.inconsistent  # a finding, not a wrong input


def test_the_striking_vehicle_of_the_same_test_has_the_pairs_delta_v(tmp_path):
    test, found, _ = _vtv_test(tmp_path / "gen")
    pulse = condition(test.trace(1), cfc=None)
    assert pulse.metrics["delta_v"] == pytest.approx(found["delta_v_a"], rel=1e-3)
    # Momentum between the two vehicles' own records (B's axis faces A's).
    struck = condition(test.trace(2), cfc=None)
    mass_a, mass_b = test.vehicles[0].test_mass_kg, test.vehicles[1].test_mass_kg
    momentum = mass_a * pulse.metrics["delta_v"] - mass_b * struck.metrics["delta_v"]
    assert abs(momentum) < 1e-3 * mass_a * abs(pulse.metrics["delta_v"])


def test_pulse_on_the_struck_vehicle_reports_it_with_nulls_and_the_note(capsys, tmp_path):
    _vtv_test(tmp_path / "gen")
    path = str(tmp_path / "gen")
    status, out, err = run(capsys, "pulse", path, "--channel", "2", "--cfc", "none", "--json")
    assert status == 0, err
    document = json.loads(out)
    assert document["impact_speed_kmh"] == 0.0
    assert document["delta_v_mps"] < 0 and document["peak_accel_g"] < 0
    for key in ("dynamic_crush_m", "residual_crush_m", "restitution"):
        assert document[key] is None, key
    assert any("at rest before the impact" in line for line in document["warnings"])
    status, out, err = run(capsys, "pulse", path, "--channel", "2", "--cfc", "none")
    assert status == 0, err
    assert "at rest before the impact" in out + err
