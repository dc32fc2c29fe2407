"""Joint fits of both vehicles' traces (``jaxcrash.pair.joint``, ``jaxcrash fit`` with two
vehicles' channels). Oracles: labelled synthetic vehicle-to-vehicle EV5 tests made by the pair
model (``jaxcrash.pair.response``) with known parameters and white noise; identical vehicles
head-on at 2V against the barrier fit at V; momentum; the noise level itself (the records'
part no pair explains is the noise)."""

from __future__ import annotations

import json
import math

import jax
import numpy as np
import pytest
from cli_contract import run
from test_ev5 import make_spec, write_ev5

from jaxcrash import pair
from jaxcrash.fit import fit
from jaxcrash.io import read_ev5
from jaxcrash.models import get as get_model
from jaxcrash.pair.joint import composite, fit_batch, fit_pair
from jaxcrash.pair.measured import measure
from jaxcrash.signal import condition
from jaxcrash.units import STANDARD_GRAVITY

N, NFP, RATE = 2000, -100, 10_000.0
NOISE_G = 0.3


def _pair_records(model, params_a, params_b, *, mass_a, mass_b, speed, noise_g=0.0, seed=1):
    """Both vehicles' accelerations in A's frame (the pair model's) on the record's times."""
    t = (np.arange(N) + NFP) / RATE
    with jax.enable_x64(True):
        (_, _, a_a), (_, _, a_b) = pair.response(
            model, params_a, params_b, t, mass_a=mass_a, mass_b=mass_b, closing_speed=speed
        )
        truth = pair.characteristics(
            model, params_a, params_b, mass_a=mass_a, mass_b=mass_b, closing_speed=speed
        )
    noise = np.random.default_rng(seed).normal(0.0, noise_g * STANDARD_GRAVITY, (2, N))
    return t, np.asarray(a_a) + noise[0], np.asarray(a_b) + noise[1], {k: float(v) for k, v in truth.items()}


def _write_head_on(folder, a_a, a_b, *, mass_a, mass_b, speed):
    """A head-on EV5 test: B faces A, so its own X axis reads −a_B."""
    spec = make_spec(n_vehicles=2, n=N, nfp=NFP, barrier=False)
    spec["test"] = 4242
    spec["vehicles"][0].update(mass=mass_a, speed_kmh=round(speed * 3.6, 6))
    spec["vehicles"][1].update(mass=mass_b)
    spec["channels"][0].update(
        values=[float(x) for x in a_a / STANDARD_GRAVITY], inivel=round(speed * 3.6, 6)
    )
    spec["channels"][1]["values"] = [float(x) for x in -a_b / STANDARD_GRAVITY]
    write_ev5(folder, spec)
    return read_ev5(folder)


KELVIN_A = get_model("kelvin").Params(k=1.2e6, c=1.8e4)
KELVIN_B = get_model("kelvin").Params(k=0.8e6, c=1.2e4)  # the same c/k: a Kelvin element
MASS_A, MASS_B, SPEED = 1600, 1100, 15.0


@pytest.fixture(scope="module")
def kelvin_test(tmp_path_factory):
    t, a_a, a_b, truth = _pair_records(
        "kelvin", KELVIN_A, KELVIN_B, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED, noise_g=NOISE_G
    )
    folder = tmp_path_factory.mktemp("vtv") / "kelvin"
    test = _write_head_on(folder, a_a, a_b, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED)
    pulses = [condition(test.trace(curve), cfc=None) for curve in (1, 2)]
    return folder, test, pulses, truth


def test_a_joint_kelvin_fit_recovers_the_series_element_within_its_errors(kelvin_test):
    _, test, pulses, truth = kelvin_test
    result = fit_pair(*pulses, "kelvin", impact_angle_deg=test.impact_angle_deg)
    assert result.converged, result.element.reason
    k_c = KELVIN_A.k * KELVIN_B.k / (KELVIN_A.k + KELVIN_B.k)
    c_c = KELVIN_A.c * KELVIN_B.c / (KELVIN_A.c + KELVIN_B.c)
    for name, true in (("k", k_c), ("c", c_c)):
        value, error = getattr(result.element.params, name), result.element.stderr[name]
        assert 0 < error < 0.05 * true
        assert abs(value - true) < 3.5 * error, (name, value, true, error)
    for key, true_key in (
        ("delta_v_a", "delta_v_a"),
        ("delta_v_b", "delta_v_b"),
        ("mutual_crush", "mutual_crush"),
    ):
        value, error = result.pair[key]
        assert abs(value - truth[true_key]) < 3.5 * error + 1e-9, key
    # Momentum is built in: exact for the fitted ΔVs.
    dv_a, dv_b = result.pair["delta_v_a"][0], result.pair["delta_v_b"][0]
    assert MASS_A * dv_a + MASS_B * dv_b == pytest.approx(0.0, abs=1e-9 * MASS_A * abs(dv_a))
    # What no pair explains is the noise: its RMS is the noise's σ, and each vehicle's RMSE too.
    assert result.momentum_rms_g == pytest.approx(NOISE_G, rel=0.1)
    assert result.rmse_g[0] == pytest.approx(NOISE_G, rel=0.1)
    assert result.rmse_g[1] == pytest.approx(NOISE_G, rel=0.1)


def test_a_joint_macmillan_fit_recovers_the_pair_of_two_vehicles_constants(tmp_path):
    """Records made by Macmillan's two-vehicle system (3.144–3.148) of two vehicles' constants:
    the joint fit finds the relative pulse (β_c, T_c, ε_c) and, at m_c, the pair's K_c."""
    from jaxcrash.models import macmillan, macmillan_pair

    constants_a = macmillan.Constants(beta0=2.0, K=2.96e6, K_r=1.59e5)
    constants_b = macmillan.Constants(beta0=1.6, K=5.3e6, K_r=2.07e5)
    t, a_a, a_b, truth = _pair_records(
        "macmillan", constants_a, constants_b, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED, noise_g=NOISE_G
    )
    first, second = _pulse_of(t, a_a, SPEED, MASS_A), _pulse_of(t, -a_b, 0.0, MASS_B, vehicle=2)
    result = fit_pair(first, second, "macmillan", heading_deg=180.0)
    assert result.converged, result.element.reason
    with jax.enable_x64(True):
        pulse = macmillan_pair.pair_pulse(
            constants_a, constants_b, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
        )
        solved = macmillan_pair.from_closing_speed(
            SPEED, constants_a, constants_b, mass_a=MASS_A, mass_b=MASS_B
        )
    for name, true in zip(pulse._fields, pulse):
        value, error = getattr(result.element.params, name), result.element.stderr[name]
        assert abs(value - float(true)) < 3.5 * error, (name, value, float(true), error)
    value, error = result.element.derived["K"]
    assert abs(value - float(solved.K_c)) < 3.5 * error
    for key in ("delta_v_a", "delta_v_b", "mutual_crush", "restitution"):
        value, error = result.pair[key]
        assert abs(value - truth[key]) < 3.5 * error + 1e-9, key


@pytest.mark.xdist_group("kelvin_series")  # one worker compiles its fit once for both
def test_each_vehicles_kelvin_front_is_recovered_where_their_c_over_k_differ():
    """Two Kelvin fronts of c/k 25 ms and 5 ms: the pair element ``kelvin_series`` finds each
    front's k and c (which front is which vehicle's the records cannot say: matched as a set)."""
    kelvin = get_model("kelvin")
    fronts = [kelvin.Params(k=1.2e6, c=3.0e4), kelvin.Params(k=0.8e6, c=4.0e3)]
    t, a_a, a_b, truth = _pair_records(
        "kelvin", *fronts, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED, noise_g=NOISE_G
    )
    first, second = _pulse_of(t, a_a, SPEED, MASS_A), _pulse_of(t, -a_b, 0.0, MASS_B, vehicle=2)
    # The JSON document of the command (no rating: its DTW compiles for seconds per length).
    document = fit_pair(first, second, "kelvin_series", heading_deg=180.0, rating=False).as_dict()
    assert document["converged"], document["reason"]
    params, errors = document["params"], document["stderr"]
    fitted = sorted(
        [
            (params[f"k_{front}"], params[f"c_{front}"], errors[f"k_{front}"], errors[f"c_{front}"])
            for front in "ab"
        ],
        key=lambda front: front[1] / front[0],
    )
    for (k, c, k_error, c_error), true in zip(fitted, sorted(fronts, key=lambda front: front.c / front.k)):
        for value, error, true_value in ((k, k_error, true.k), (c, c_error, true.c)):
            assert 0 < error < 0.1 * true_value
            assert abs(value - true_value) < 3.5 * error, (value, true_value, error)
    # Over short times the element is c_c ẋ + K x, K = (k_A c_B² + k_B c_A²)/(c_A + c_B)².
    (k_a, c_a), (k_b, c_b) = fronts
    short_time = {
        "k_series": (k_a * c_b**2 + k_b * c_a**2) / (c_a + c_b) ** 2,
        "c_series": c_a * c_b / (c_a + c_b),
    }
    for key, true in short_time.items():
        assert abs(document["derived"][key]["value"] - true) < 3.5 * document["derived"][key]["stderr"], key
    # One Kelvin element does not fit as well: the records tell the fronts apart.
    tested = document["pair"]["nested_test"]
    assert tested["model"] == "kelvin" and tested["determined"] and tested["p_value"] < 1e-6
    for key in ("delta_v_a", "delta_v_b", "mutual_crush", "restitution"):
        quantity = document["pair"]["quantities"][key]
        assert abs(quantity["value"] - truth[key]) < 3.5 * quantity["stderr"] + 1e-9, key
    assert any("which front is which vehicle's" in note for note in document["pair"]["notes"])


@pytest.mark.xdist_group("kelvin_series")  # one worker compiles its fit once for both
def test_fronts_of_one_c_over_k_give_the_series_element_and_say_the_fronts_are_undetermined(kelvin_test):
    """At equal c/k only the series k_c, c_c are in the records: the pair element's fit finds
    them, and its report says that the fronts themselves are not determined."""
    _, test, pulses, _ = kelvin_test
    # One start (the extra starts wander the flat valley to the same cost) and no rating: fast.
    result = fit_pair(
        *pulses, "kelvin_series", impact_angle_deg=test.impact_angle_deg, multistart=False, rating=False
    )
    assert result.converged, result.element.reason
    k_c = KELVIN_A.k * KELVIN_B.k / (KELVIN_A.k + KELVIN_B.k)
    c_c = KELVIN_A.c * KELVIN_B.c / (KELVIN_A.c + KELVIN_B.c)
    for key, true in (("k_series", k_c), ("c_series", c_c)):
        value, error = result.element.derived[key]
        assert 0 < error < 0.05 * true
        assert abs(value - true) < 3.5 * error, (key, value, true, error)
    # Its own errors need not show it (a far split of the fronts fits as well); the F-test
    # against one Kelvin element does, and the report says so.
    assert result.nested is not None and not result.nested.determined, result.nested
    assert "do not tell the two fronts apart" in result.report()
    assert result.as_dict()["pair"]["nested_test"]["determined"] is False


def test_identical_vehicles_head_on_at_2v_fit_as_the_barrier_fit_at_v():
    kelvin = get_model("kelvin")
    params, mass, speed = kelvin.Params(k=1.0e6, c=2.0e4), 1500.0, 14.0
    t = (np.arange(N) + NFP) / RATE
    with jax.enable_x64(True):
        _, _, barrier = kelvin.response(params, t, v0=speed, mass=mass)
    barrier = np.asarray(barrier)
    folder_pulse = _pulse_of(t, barrier, speed, mass)
    # Noise-free: the acceleration's least squares recover the element exactly (the velocity and
    # crush residuals would add the integration's discretisation).
    alone = fit(folder_pulse, "kelvin", rating=False, objective="pulse")
    first, second = _pulse_of(t, barrier, 2 * speed, mass), _pulse_of(t, -barrier, 0.0, mass, vehicle=2)
    together = fit_pair(first, second, "kelvin", heading_deg=0.0, rating=False, objective="pulse")
    assert together.element.params.k == pytest.approx(params.k / 2, rel=1e-6)  # identical springs in series
    assert together.element.params.c == pytest.approx(params.c / 2, rel=1e-6)
    for key, barrier_key in (("delta_v_a", "delta_v"), ("peak_accel_a", "peak_accel")):
        assert together.pair[key][0] == pytest.approx(alone.derived[barrier_key][0], rel=1e-6)
    assert together.pair["delta_v_b"][0] == pytest.approx(-alone.derived["delta_v"][0], rel=1e-6)
    assert together.pair["mutual_crush"][0] == pytest.approx(2 * alone.derived["dynamic_crush"][0], rel=1e-6)
    assert together.pair["restitution"][0] == pytest.approx(alone.derived["restitution"][0], rel=1e-6)
    assert together.pair["t_common_velocity"][0] == pytest.approx(
        alone.derived["t_dynamic_crush"][0], rel=1e-6
    )


def _pulse_of(t, accel, v0, mass, vehicle=1):
    """A conditioned pulse of a bare acceleration record (no filter, no bias removal)."""
    from jaxcrash.io import Trace

    trace = Trace(
        time_s=t,
        values=accel,
        quantity="acceleration",
        unit="m/s^2",
        test_id=1,
        vehicle_number=vehicle,
        vehicle_mass_kg=mass,
        impact_speed_mps=v0,
        initial_velocity_mps=v0,
        channel=vehicle,
        name=f"VEHICLE {vehicle} X",
        location="",
        attachment="",
        sensor_type="AC",
        axis="XG",
        original_unit="m/s^2",
        sample_rate_hz=RATE,
        status="AM",
    )
    return condition(trace, cfc=None, remove_pre_impact_bias=False)


@pytest.mark.parametrize("model", ["haversine", "halfsine", "triangular"])
def test_a_joint_pulse_fit_has_one_duration_and_momentum_balanced_peaks(tmp_path, model):
    module = get_model(model)
    duration = 0.08
    peak_a = 2.0 * 1.15 * SPEED * MASS_B / (MASS_A + MASS_B) / duration  # ε ≈ 0.15 for the haversine
    shape = {"k_peak": 0.4} if model == "triangular" else {}
    params_a = module.Params(P=peak_a, T=duration, **shape)
    params_b = params_a._replace(P=peak_a * MASS_A / MASS_B)
    t, a_a, a_b, truth = _pair_records(
        model, params_a, params_b, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED, noise_g=NOISE_G
    )
    test = _write_head_on(tmp_path / model, a_a, a_b, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED)
    pulses = [condition(test.trace(curve), cfc=None) for curve in (1, 2)]
    result = fit_pair(*pulses, model, impact_angle_deg=test.impact_angle_deg)
    params, errors = result.element.params, result.element.stderr
    assert abs(params.T - duration) < 3.5 * errors["T"]
    assert abs(params.P - (params_a.P + params_b.P)) < 3.5 * errors["P"]  # the relative pulse
    if shape:
        assert abs(params.k_peak - shape["k_peak"]) < 3.5 * errors["k_peak"]
    peak_a_fit, peak_b_fit = result.pair["peak_accel_a"][0], result.pair["peak_accel_b"][0]
    assert MASS_A * peak_a_fit == pytest.approx(-MASS_B * peak_b_fit, rel=1e-12)
    assert abs(result.pair["delta_v_a"][0] - truth["delta_v_a"]) < 3.5 * result.pair["delta_v_a"][1]


def test_the_composite_of_records_that_keep_momentum_is_the_relative_acceleration(tmp_path):
    t, a_a, a_b, _ = _pair_records("kelvin", KELVIN_A, KELVIN_B, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED)
    test = _write_head_on(tmp_path / "clean", a_a, a_b, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED)
    pulses = [condition(test.trace(curve), cfc=None, remove_pre_impact_bias=False) for curve in (1, 2)]
    measured = measure(*pulses, impact_angle_deg=test.impact_angle_deg)
    relative = composite(*pulses, measured)
    assert relative.impact_speed_mps == pytest.approx(SPEED)
    assert relative.mass_kg == pytest.approx(MASS_A * MASS_B / (MASS_A + MASS_B))
    # Records that keep momentum give ã = a_A − a_B, the relative motion's α̈ (EV5 rounds to
    # the written digits).
    scale = np.abs(a_a).max()
    assert np.allclose(relative.accel_mps2, np.interp(relative.time_s, t, a_a - a_b), atol=1e-5 * scale)
    assert relative.metrics["dynamic_crush"] == pytest.approx(measured.mutual_crush_m, rel=1e-3)


def test_fit_batch_of_pairs_matches_the_single_joint_fits():
    kelvin = get_model("kelvin")
    cases = [
        (1.0e6, 1.5e4, 1400, 1200, 13.0),
        (1.6e6, 2.0e4, 1800, 1000, 16.0),
        (0.7e6, 0.9e4, 1100, 1500, 11.0),
    ]
    accel_a, accel_b, singles = [], [], []
    for k, c, mass_a, mass_b, speed in cases:
        params = kelvin.Params(k=k, c=c)
        t, a_a, a_b, _ = _pair_records(
            "kelvin", params, params, mass_a=mass_a, mass_b=mass_b, speed=speed, noise_g=0.2
        )
        accel_a.append(a_a)
        accel_b.append(a_b)
        first, second = _pulse_of(t, a_a, speed, mass_a), _pulse_of(t, -a_b, 0.0, mass_b, vehicle=2)
        singles.append(fit_pair(first, second, "kelvin", heading_deg=180.0, rating=False))
    masses_a, masses_b, speeds = (np.array([case[i] for case in cases], float) for i in (2, 3, 4))
    batch = fit_batch(
        t,
        np.array(accel_a),
        np.array(accel_b),
        mass_a=masses_a,
        mass_b=masses_b,
        closing_speed=speeds,
        model="kelvin",
    )
    assert len(batch) == 3 and batch.element.converged.all()
    for i, single in enumerate(singles):
        for name in ("k", "c"):
            assert batch.element.params[name][i] == pytest.approx(
                getattr(single.element.params, name), rel=1e-4
            )
        for key in ("delta_v_a", "delta_v_b", "mutual_crush"):
            assert batch.pair[key][i] == pytest.approx(single.pair[key][0], rel=1e-4)
        assert batch.momentum_rms_g[i] == pytest.approx(single.momentum_rms_g, rel=1e-3)


def test_fit_with_both_vehicles_channels_json_text_and_plot(capsys, kelvin_test, tmp_path):
    folder, _, _, truth = kelvin_test
    base = ["fit", str(folder), "--channel", "1", "--channel", "2", "--model", "kelvin", "--cfc", "none"]
    status, out, err = run(capsys, *base, "--json")
    assert status == 0, err
    document = json.loads(out)
    for key in ("model", "params", "stderr", "derived", "rmse_g", "converged", "vehicles", "pair"):
        assert key in document, key
    assert [vehicle["vehicle"] for vehicle in document["vehicles"]] == [1, 2]
    quantities = document["pair"]["quantities"]
    assert quantities["delta_v_a"]["unit"] == "m/s"
    assert (
        abs(quantities["delta_v_b"]["value"] - truth["delta_v_b"]) < 3.5 * quantities["delta_v_b"]["stderr"]
    )
    assert document["pair"]["heading_source"] == "header" and document["pair"]["heading_deg"] == 180.0
    picture = tmp_path / "joint.png"
    status, out, err = run(capsys, *base, "--plot", str(picture))
    assert status == 0, err
    assert "Pair (vehicle 1's frame" in out and "mutual crush" in out
    assert picture.read_bytes()[:4] == b"\x89PNG"


def test_the_command_offers_the_pair_element_by_name(capsys, kelvin_test):
    status, out, err = run(
        capsys, "fit", str(kelvin_test[0]), "--channel", "1", "--channel", "2", "--model", "nope"
    )
    assert status == 2 and "with two vehicles' channels also kelvin_series" in err
    status, out, _ = run(capsys, "fit", "--help")
    assert status == 0 and "kelvin_series" in out


@pytest.fixture
def macmillan_without_pair_form(monkeypatch):
    """Macmillan as a model registered without a two-vehicle form (as one from outside jaxcrash
    may be): every built-in fittable model has one."""
    from jaxcrash.models import macmillan

    monkeypatch.delattr(macmillan, "pair_params")


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (("--model", "macmillan"), "--model macmillan: it has no two-vehicle form"),
        (("--model", "kelvin", "--mass-kg", "1500"), "--speed-kmh and --mass-kg"),
        (("--model", "kelvin", "--heading-deg", "90"), "not a near-collinear impact"),
    ],
)
def test_joint_fit_bad_input_is_one_line_and_exit_2(
    capsys, kelvin_test, macmillan_without_pair_form, extra, message
):
    folder = kelvin_test[0]
    status, out, err = run(capsys, "fit", str(folder), "--channel", "1", "--channel", "2", *extra)
    assert status == 2 and out == ""
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_vehicle_without_a_mass_is_refused_by_the_joint_fit(tmp_path):
    from dataclasses import replace

    from jaxcrash.io import DataError

    t, a_a, a_b, _ = _pair_records("kelvin", KELVIN_A, KELVIN_B, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED)
    first, second = _pulse_of(t, a_a, SPEED, MASS_A), _pulse_of(t, -a_b, 0.0, MASS_B, vehicle=2)
    with pytest.raises(DataError, match="vehicle 2 has no mass"):
        fit_pair(first, replace(second, mass_kg=None), "kelvin", heading_deg=180.0)
    assert math.isfinite(first.mass_kg)


def test_a_struck_vehicle_alone_is_refused_by_the_barrier_fit_with_the_way_out(kelvin_test):
    import subprocess
    import sys

    folder = kelvin_test[0]
    # In a process of its own: the exit status must be 2 even while a compile thread runs.
    done = subprocess.run(
        [sys.executable, "-m", "jaxcrash", "fit", str(folder), "--channel", "2", "--model", "kelvin"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2 and done.stdout == ""
    assert "at rest before the impact" in done.stderr and "--channel N1 --channel N2" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_case_of_two_vehicles_with_only_unpaired_models_is_refused(
    capsys, kelvin_test, tmp_path, macmillan_without_pair_form
):
    folder = kelvin_test[0]
    case = tmp_path / "case.toml"
    case.write_text(
        f'[test]\npath = "{folder}"\nchannels = [1, 2]\ncfc = "none"\n[fit]\nmodels = ["macmillan"]\n',
        encoding="utf-8",
    )
    status, out, err = run(capsys, "fit", str(case))
    assert status == 2 and out == ""
    assert "macmillan: no two-vehicle form" in err and len(err.strip().splitlines()) == 1


def test_vehicle_2_running_into_vehicle_1_from_behind_is_the_same_pair_seen_from_the_struck_car(
    capsys, tmp_path
):
    """Vehicle 1 at rest, struck from behind by vehicle 2 (same heading): the approach runs the
    other way in vehicle 1's frame, and every number is the pair's, signed in that frame."""
    t, a_a, a_b, truth = _pair_records(
        "kelvin", KELVIN_A, KELVIN_B, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED
    )
    struck = _pulse_of(t, a_b, 0.0, MASS_B, vehicle=1)  # pushed forward along its own axis
    striking = _pulse_of(t, a_a, SPEED, MASS_A, vehicle=2)
    measured = measure(struck, striking, heading_deg=0.0)
    assert measured.sense == -1.0 and measured.notes == ()
    assert measured.closing_speed_mps == pytest.approx(SPEED)
    assert measured.mutual_crush_m == pytest.approx(truth["mutual_crush"], rel=1e-3)
    assert measured.restitution == pytest.approx(truth["restitution"], abs=5e-3)
    assert measured.delta_v_1_mps == pytest.approx(truth["delta_v_b"], rel=1e-3)
    result = fit_pair(
        struck, striking, "kelvin", heading_deg=0.0, rating=False, objective="pulse"
    )  # noise-free
    assert result.converged
    k_c = KELVIN_A.k * KELVIN_B.k / (KELVIN_A.k + KELVIN_B.k)
    assert result.element.params.k == pytest.approx(k_c, rel=1e-6)
    assert result.pair["delta_v_a"][0] == pytest.approx(truth["delta_v_b"], rel=1e-6)  # vehicle 1: the struck
    assert result.pair["delta_v_b"][0] == pytest.approx(truth["delta_v_a"], rel=1e-6)
    assert result.pair["peak_accel_a"][0] == pytest.approx(truth["peak_accel_b"], rel=1e-5)
    assert result.pair["mutual_crush"][0] == pytest.approx(truth["mutual_crush"], rel=1e-6)
    assert result.rmse_g[0] < 1e-6 and result.rmse_g[1] < 1e-6


def test_an_iso_mme_vehicle_to_vehicle_test_is_paired_from_its_records(capsys, tmp_path):
    """ISO-MME (two test objects, no impact angle in the header): the heading comes from the
    records, and the joint fit is the EV5 one's."""
    from test_mme import make_spec as make_mme_spec
    from test_mme import write_mme

    t, a_a, a_b, truth = _pair_records(
        "kelvin", KELVIN_A, KELVIN_B, mass_a=MASS_A, mass_b=MASS_B, speed=SPEED, noise_g=NOISE_G
    )
    spec = make_mme_spec(n_objects=2, n_channels=2)
    spec["objects"][0].update(mass=MASS_A, speed_kmh=SPEED * 3.6)
    spec["objects"][1].update(mass=MASS_B, speed_kmh=0.0)
    for number, (channel, values) in enumerate(zip(spec["channels"], (a_a, -a_b)), start=1):
        channel.update(obj=number, unit="m/s**2", rate=RATE, dt=1.0 / RATE, t0=float(t[0]), n=N)
        channel.update(code=f"{number}0SILLLE0000ACXP", values=[float(x) for x in values])
    root = str(write_mme(tmp_path, spec))
    status, out, err = run(
        capsys, "pulse", root, "--channel", "1", "--channel", "2", "--cfc", "none", "--json"
    )
    assert status == 0, err
    document = json.loads(out)
    assert document["frame"]["heading_source"] == "records" and document["frame"]["heading_deg"][1] == 180.0
    assert document["pair"]["mutual_crush_m"] == pytest.approx(truth["mutual_crush"], rel=5e-3)
    status, out, err = run(
        capsys,
        "fit",
        root,
        "--channel",
        "1",
        "--channel",
        "2",
        "--model",
        "kelvin",
        "--cfc",
        "none",
        "--json",
    )
    assert status == 0, err
    quantities = json.loads(out)["pair"]["quantities"]
    for key in ("delta_v_a", "delta_v_b", "mutual_crush"):
        assert abs(quantities[key]["value"] - truth[key]) < 3.5 * quantities[key]["stderr"], key


def test_the_facade_names_the_pair_layer_without_importing_jax_first():
    import subprocess
    import sys

    code = (
        "import sys, jaxcrash; assert 'jax' not in sys.modules; "
        "from jaxcrash.pair.joint import fit_pair; "
        "assert jaxcrash.fit_pair is fit_pair and jaxcrash.pair.response is not None"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
