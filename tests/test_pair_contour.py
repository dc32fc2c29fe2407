"""Vehicle-to-vehicle tests made by the 2D contour model (labelled synthetic): two cars on one
line, vehicle 2 at rest, written as EV5 tests (each vehicle's X accelerometer in its own axes,
vehicle 2's channel XG or XL), read back and run through ``info``, ``pulse`` and ``fit`` with
both vehicles' channels. Oracles: the contour run's own ΔV of each vehicle and its positions
(the mutual crush); momentum, which the contour model keeps exactly without tyres."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest
from cli_contract import run
from test_ev5 import make_spec, write_ev5

from jaxcrash.contour import body, scenario, simulate, vehicle_from_dimensions
from jaxcrash.units import STANDARD_GRAVITY

DT, STEPS, PRE = 5e-5, 3000, 100
MASS_A, MASS_B, SPEED = 1500.0, 1100.0, 13.9


def contour_run(rear_end: bool):
    """A runs into B along +x; B faces A (head-on) or away from it (struck from behind)."""

    def car(mass, stiffness):
        return vehicle_from_dimensions(
            4.5,
            1.8,
            mass=mass,
            corner_radius=0.3,
            n_nodes=40,
            axles=(0.9, 3.6),
            front_stiffness=stiffness,
            unloading=0.04,
        )

    with jax.enable_x64(True):
        sc = scenario(
            car(MASS_A, 1.0e6),
            car(MASS_B, 0.8e6),
            body((-2.26, 0.0), 0.0, (SPEED, 0.0)),
            body((2.26, 0.0), 0.0 if rear_end else np.pi, (0.0, 0.0)),
        )
        result = simulate(sc, dt=DT, steps=STEPS)
        return jax.device_get(result)


def _own_axis(result, vehicle):
    """A vehicle's acceleration along its own X axis (its heading at each step)."""
    heading = result.heading[:, vehicle]
    return result.acceleration[:, vehicle, 0] * np.cos(heading) + result.acceleration[:, vehicle, 1] * np.sin(
        heading
    )


def write_contour_test(folder, result, *, rear_end, axis_b):
    """The run as an EV5 test: PRE samples at rest before the run's start, 1/DT Hz."""
    n = STEPS + 1 + PRE
    spec = make_spec(n_vehicles=2, rate=1.0 / DT, nfp=-PRE, n=n, barrier=False)
    spec["test"], spec["impang"] = 777, 180 if rear_end else 0
    spec["vehicles"][0].update(mass=int(MASS_A), speed_kmh=round(SPEED * 3.6, 4))
    spec["vehicles"][1].update(mass=int(MASS_B), speed_kmh=0.0)
    for vehicle, channel in enumerate(spec["channels"][:2]):
        accel = np.concatenate([np.zeros(PRE), _own_axis(result, vehicle)])
        channel.update(values=[float(x) for x in accel / STANDARD_GRAVITY])
    spec["channels"][0]["inivel"] = round(SPEED * 3.6, 4)
    spec["channels"][1]["axis"] = axis_b
    write_ev5(folder, spec)
    return folder


@pytest.fixture(scope="module", params=[(False, "XG"), (True, "XL")], ids=["head-on-XG", "rear-end-XL"])
def contour_test(request, tmp_path_factory):
    rear_end, axis_b = request.param
    result = contour_run(rear_end)
    folder = tmp_path_factory.mktemp("contour") / "vtv"
    write_contour_test(folder, result, rear_end=rear_end, axis_b=axis_b)
    return folder, result, rear_end


def test_info_lists_both_vehicles_of_the_contour_test(capsys, contour_test):
    folder, _, _ = contour_test
    status, out, err = run(capsys, "info", str(folder), "--json")
    assert status == 0, err
    document = json.loads(out)
    speeds = [vehicle["speed_mps"] for vehicle in document["vehicles"]]
    assert speeds == pytest.approx([SPEED, 0.0], abs=1e-3)


def test_pulse_of_both_vehicles_matches_thecontour_run(capsys, contour_test):
    folder, result, rear_end = contour_test
    status, out, err = run(
        capsys, "pulse", str(folder), "--channel", "1", "--channel", "2", "--cfc", "none", "--json"
    )
    assert status == 0, err
    document = json.loads(out)
    assert document["frame"]["heading_deg"][1] == (0.0 if rear_end else 180.0)
    assert document["frame"]["heading_source"] == "header"
    pair = document["pair"]
    assert pair["closing_speed_mps"] == pytest.approx(SPEED, abs=1e-3)
    # Each vehicle's ΔV along the line against the run's own (its velocities at the end).
    end_dv = result.velocity[-1, :, 0] - result.velocity[0, :, 0]
    assert pair["delta_v_mps"] == pytest.approx(list(end_dv), rel=2e-3, abs=2e-3)
    assert abs(pair["momentum_residual"]) < 2e-3
    # The mutual crush: the largest approach of the two CGs after the start (positions).
    approach = (result.position[:, 0, 0] - result.position[0, 0, 0]) - (
        result.position[:, 1, 0] - result.position[0, 1, 0]
    )
    assert pair["mutual_crush_m"] == pytest.approx(float(approach.max()), rel=2e-3)
    assert 0.0 <= pair["restitution"] <= 1.0


def test_a_joint_fit_of_the_contour_test_keeps_its_momentum(capsys, contour_test):
    folder, result, _ = contour_test
    status, out, err = run(
        capsys,
        "fit",
        str(folder),
        "--channel",
        "1",
        "--channel",
        "2",
        "--model",
        "triangular",
        "--cfc",
        "none",
        "--json",
    )
    assert status == 0, err
    pair = json.loads(out)["pair"]
    quantities = pair["quantities"]
    dv_a, dv_b = quantities["delta_v_a"]["value"], quantities["delta_v_b"]["value"]
    assert MASS_A * dv_a + MASS_B * dv_b == pytest.approx(0.0, abs=1e-6 * MASS_A * abs(dv_a))
    # Records that keep momentum leave almost nothing no pair explains.
    peak_g = float(np.abs(_own_axis(result, 0)).max()) / STANDARD_GRAVITY
    assert pair["momentum_rms_g"] < 1e-3 * peak_g
    # The contour's pulse (bilinear fronts in series) is close to a triangle's: the fitted
    # ΔVs are the run's within a few percent (a model's fit, not an identity).
    end_dv = result.velocity[-1, :, 0] - result.velocity[0, :, 0]
    assert [dv_a, dv_b] == pytest.approx(list(end_dv), rel=0.05)


def test_the_synthetic_vtv_fit_case_reproduces_its_committed_results(capsys):
    from pathlib import Path

    fits = Path(__file__).resolve().parents[1] / "fits"
    status, out, err = run(capsys, "fit", str(fits / "synthetic-vtv.toml"), "--json")
    assert status == 0, err
    document = json.loads(out)
    committed = json.loads((fits / "synthetic-vtv.json").read_text(encoding="utf-8"))
    assert list(document["fits"]) == list(committed["fits"])
    assert "not_fitted" not in document and "not_fitted" not in committed  # every model has a pair form
    assert "macmillan" in document["fits"]
    for name, fit in document["fits"].items():
        assert fit["converged"], name
        for parameter, value in fit["params"].items():
            assert value == pytest.approx(committed["fits"][name]["params"][parameter], rel=1e-6), (
                name,
                parameter,
            )
        for key, quantity in fit["pair"]["quantities"].items():
            expected = committed["fits"][name]["pair"]["quantities"][key]["value"]
            assert quantity["value"] == pytest.approx(expected, rel=1e-6, nan_ok=True), (name, key)
        # The committed test is the contour run's: its records keep momentum.
        assert fit["pair"]["momentum_rms_g"] < 0.01
    # Campbell's element is the fronts' springs in series (3.18): the run's 1.0 and 0.8 MN/m.
    series = 1.0 / (1.0 / 1.0e6 + 1.0 / 0.8e6)
    assert document["fits"]["campbell"]["params"]["k"] == pytest.approx(series, rel=0.05)
    assert "wrote" not in out
