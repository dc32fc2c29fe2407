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


def _vtv_test(folder, *, rear_end=False, impact_angle_deg=None):
    """A two-vehicle EV5 test (vehicle 2 at rest, struck by vehicle 1) and the pair's numbers.

    Head-on, B faces A and is pushed backward along its own axis (its XG reads −a_B); struck
    from behind (``rear_end``) it is pushed forward (+a_B). The header's impact angle is the
    configuration's (0° frontal, 180° rear) unless ``impact_angle_deg`` says otherwise (``""``:
    none)."""
    spec = make_spec(n_vehicles=2, n=N, nfp=NFP, barrier=False)
    spec["test"] = 12345
    spec["impang"] = (180 if rear_end else 0) if impact_angle_deg is None else impact_angle_deg
    speed = spec["vehicles"][0]["speed_kmh"] / 3.6
    mass_a, mass_b = spec["vehicles"][0]["mass"], spec["vehicles"][1]["mass"]
    t = (np.arange(N) + NFP) / spec["rate"]
    # Peaks for a pair restitution of 0.2: ΔV_A = (1 + ε) V_R m_B/(m_A + m_B) = P_A T/2.
    duration = 0.09
    peak_a = 2.0 * 1.2 * speed * mass_b / (mass_a + mass_b) / duration
    params_a = haversine.Params(P=peak_a, T=duration)
    params_b = params_a._replace(P=peak_a * mass_a / mass_b)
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


# --------------------------------------------------------------------------- both vehicles at once


def _pair_json(capsys, path, *extra):
    status, out, err = run(
        capsys, "pulse", str(path), "--channel", "1", "--channel", "2", "--cfc", "none", "--json", *extra
    )
    assert status == 0, err
    return json.loads(out)


@pytest.mark.parametrize("rear_end", [False, True])
def test_pulse_with_both_vehicles_channels_reports_each_vehicle_and_the_pair(capsys, tmp_path, rear_end):
    test, found, _ = _vtv_test(tmp_path / "gen", rear_end=rear_end)
    document = _pair_json(capsys, tmp_path / "gen")
    first, second = document["vehicles"]
    assert (first["vehicle"], second["vehicle"]) == (1, 2)
    assert first["channels"] == [1] and second["channels"] == [2]
    assert second["impact_speed_mps"] == 0.0 and second["restitution"] is None
    assert first["mass_kg"] == test.vehicles[0].test_mass_kg
    frame = document["frame"]
    assert frame["heading_source"] == "header"
    assert frame["heading_deg"] == [0.0, 0.0 if rear_end else 180.0]
    pair_doc = document["pair"]
    # The oracle: the pair model that made the records (vehicle 1's frame is the model's).
    assert pair_doc["closing_speed_mps"] == pytest.approx(found["closing_speed"], rel=1e-9)
    assert pair_doc["delta_v_mps"][0] == pytest.approx(found["delta_v_a"], rel=1e-3)
    assert pair_doc["delta_v_mps"][1] == pytest.approx(found["delta_v_b"], rel=1e-3)
    assert pair_doc["relative_delta_v_mps"] == pytest.approx(
        found["delta_v_a"] - found["delta_v_b"], rel=1e-3
    )
    assert pair_doc["mutual_crush_m"] == pytest.approx(found["mutual_crush"], rel=1e-3)
    assert pair_doc["t_common_velocity_s"] == pytest.approx(found["t_common_velocity"], abs=2e-4)
    assert pair_doc["restitution"] == pytest.approx(found["restitution"], abs=5e-3)
    assert abs(pair_doc["momentum_residual"]) < 2e-3
    assert pair_doc["notes"] == []


def test_the_records_give_the_heading_where_the_header_gives_no_impact_angle(capsys, tmp_path):
    _, found, _ = _vtv_test(tmp_path / "gen", rear_end=True, impact_angle_deg="")
    document = _pair_json(capsys, tmp_path / "gen")
    assert document["frame"]["heading_source"] == "records"
    assert document["frame"]["heading_deg"][1] == 0.0
    assert document["pair"]["mutual_crush_m"] == pytest.approx(found["mutual_crush"], rel=1e-3)


def test_a_header_the_records_contradict_is_noted_and_the_user_can_override_it(capsys, tmp_path):
    _, found, _ = _vtv_test(tmp_path / "gen", rear_end=True, impact_angle_deg=0)  # says head-on
    document = _pair_json(capsys, tmp_path / "gen")
    assert any("the two pulses' signs say 0°" in note for note in document["pair"]["notes"])
    assert abs(document["pair"]["momentum_residual"]) > 1.0  # the wrong frame breaks momentum
    fixed = _pair_json(capsys, tmp_path / "gen", "--heading-deg", "0")
    assert fixed["frame"]["heading_source"] == "given"
    assert fixed["pair"]["notes"] == [] and abs(fixed["pair"]["momentum_residual"]) < 2e-3
    assert fixed["pair"]["mutual_crush_m"] == pytest.approx(found["mutual_crush"], rel=1e-3)


def test_the_pair_text_report_and_plot(capsys, tmp_path):
    _vtv_test(tmp_path / "gen")
    picture = tmp_path / "pair.png"
    status, out, err = run(
        capsys, "pulse", str(tmp_path / "gen"), "--channel", "1", "--channel", "2", "--plot", str(picture)
    )
    assert status == 0, err
    assert "Pair, in vehicle 1's line of travel" in out and "mutual crush" in out
    assert out.count("Test 12345") >= 2  # each vehicle's own report first
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (("--heading-deg", "90"), "not a near-collinear impact"),
        (("--speed-kmh", "50"), "--speed-kmh and --mass-kg"),
    ],
)
def test_two_vehicle_bad_input_is_one_line_and_exit_2(capsys, tmp_path, extra, message):
    _vtv_test(tmp_path / "gen")
    status, out, err = run(capsys, "pulse", str(tmp_path / "gen"), "--channel", "1", "--channel", "2", *extra)
    assert status == 2 and out == ""
    assert message in err and len(err.strip().splitlines()) == 1


def test_channels_of_three_vehicles_are_refused(capsys, tmp_path):
    from test_mme import make_spec as make_mme_spec
    from test_mme import write_mme

    spec = make_mme_spec(n_objects=3, n_channels=3)
    for number, channel in enumerate(spec["channels"], start=1):  # one accelerometer per object
        channel.update(obj=number, unit="g", rate=10_000.0, dt=1e-4, t0=-0.002, n=200)
        channel.update(code=f"{number}0VEHCLE0000ACXP", values=[0.0] * 200)
    root = write_mme(tmp_path / "three", spec)
    args = ["--channel", "1", "--channel", "2", "--channel", "3"]
    status, out, err = run(capsys, "pulse", str(root), *args)
    assert status == 2 and out == ""
    assert "curves of 3 vehicles (1, 2, 3)" in err and len(err.strip().splitlines()) == 1


def test_records_at_different_sample_rates_cannot_be_paired(tmp_path):
    from dataclasses import replace

    from jaxcrash.io import DataError
    from jaxcrash.pair.measured import measure

    test, _, _ = _vtv_test(tmp_path / "gen")
    second = test.trace(2)
    slower = replace(second, time_s=second.time_s * 2.0, sample_rate_hz=second.sample_rate_hz / 2.0)
    with pytest.raises(DataError, match="sampled at 10000 Hz and vehicle 2 at 5000 Hz"):
        measure(condition(test.trace(1), cfc=None), condition(slower, cfc=None))


def test_a_header_closing_speed_the_vehicles_speeds_do_not_give_is_noted(tmp_path):
    from jaxcrash.pair.measured import measure

    test, found, _ = _vtv_test(tmp_path / "gen")
    pulses = [condition(test.trace(curve), cfc=None) for curve in (1, 2)]
    agreeing = measure(*pulses, impact_angle_deg=0.0, header_closing_speed_mps=found["closing_speed"])
    assert agreeing.notes == ()
    measured = measure(*pulses, impact_angle_deg=0.0, header_closing_speed_mps=1.5 * found["closing_speed"])
    assert any("header's closing speed" in note for note in measured.notes)
    assert measured.closing_speed_mps == pytest.approx(found["closing_speed"])  # the vehicles' speeds rule


@pytest.mark.parametrize("command", ["pulse", "fit"])
def test_a_heading_with_one_vehicles_channels_is_refused(capsys, tmp_path, command):
    _vtv_test(tmp_path / "gen")
    status, out, err = run(capsys, command, str(tmp_path / "gen"), "--channel", "1", "--heading-deg", "180")
    assert status == 2 and out == ""
    assert "--heading-deg needs the channels of two vehicles" in err and len(err.strip().splitlines()) == 1
