"""Reconstruction from evidence with uncertainties (jaxcrash.reconstruct.evidence) and the
``jaxcrash reconstruct`` command.

Oracles: the closed forms the outputs are built from, evaluated apart (campbell's energy, EES,
ETS (3.34), the pair's closing speed (3.17, 3.23), the pair restitution (3.30)); an analytic
σ where one input alone is uncertain (EES ∝ m^(−1/2)); the delta method against Monte Carlo
where the problem is near linear; test 10146's own speed from its own crush and stiffness.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from cli_contract import run
from test_ev5 import make_spec, write_ev5

from jaxcrash.models import campbell
from jaxcrash.reconstruct import energy as en
from jaxcrash.reconstruct import evidence as ev

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PROFILE = [0.38, 0.466, 0.511, 0.518, 0.489, 0.37]
A, B = 87310.87, 1131504.6  # test 10146's line at b0 = 8 km/h (per metre of its 1.26 m width)


def _evidence(n=1, **changes):
    nan = math.nan
    base = ev.Evidence(
        mass=jnp.array([1719.0, 1300.0][:n]),
        depths=jnp.array([PROFILE, [0.2, 0.3, 0.35, 0.3, nan, nan]][:n]),
        width=jnp.array([1.26, 1.3][:n]),
        A=jnp.array([A, 0.8 * A][:n]),
        B=jnp.array([B, 0.9 * B][:n]),
        b0=jnp.array([nan, nan][:n]),
        b1=jnp.array([nan, nan][:n]),
        pdof=jnp.array([0.0, 0.1][:n]),
        restitution=jnp.asarray(0.1),
    )
    return base._replace(**changes)


def _zeros(evidence):
    return ev.Evidence(*(jnp.zeros_like(jnp.asarray(x)) for x in evidence))


def test_one_vehicle_outputs_are_the_closed_forms():
    evidence = _evidence(pdof=jnp.array([0.2]))
    out = ev.evaluated(evidence)
    energy = float(campbell.absorbed_energy(A, B, np.array(PROFILE), 1.26)) * (1 + math.tan(0.2) ** 2)
    assert float(out["crush_energy"][0]) == pytest.approx(energy, rel=1e-12)
    ees = math.sqrt(2 * energy / 1719.0)
    assert float(out["impact_speed"]) == pytest.approx(ees / math.sqrt(1 - 0.1**2), rel=1e-12)  # (3.34)
    assert float(out["delta_v"][0]) == pytest.approx(-1.1 * float(out["impact_speed"]), rel=1e-12)
    assert float(out["delta_v_axial"][0]) == pytest.approx(
        float(out["delta_v"][0]) * math.cos(0.2), rel=1e-12
    )
    assert math.isnan(float(out["closing_speed"]))
    # Without a restitution: the fixed point of (3.154), as energy.equivalent_test_speed.
    slow = _evidence(
        depths=jnp.array([[0.05, 0.08, 0.1, 0.08]]).repeat(1, 0), restitution=jnp.asarray(math.nan)
    )
    found = ev.evaluated(slow)
    assert float(found["impact_speed"]) == pytest.approx(
        float(en.equivalent_test_speed(found["ees"][0])), rel=1e-12
    )


def test_the_speed_line_form_is_campbells_coefficients_at_the_vehicles_mass_and_width():
    b0, b1 = 8 / 3.6, 28.8
    line = _evidence(A=jnp.array([math.nan]), B=jnp.array([math.nan]), b0=jnp.array([b0]), b1=jnp.array([b1]))
    a_, b_ = campbell.coefficients_from_speed_line(b0, b1, 1719.0, 1.26)
    coefficients = _evidence(A=jnp.array([float(a_)]), B=jnp.array([float(b_)]))
    for key in ("crush_energy", "impact_speed"):
        np.testing.assert_allclose(ev.evaluated(line)[key], ev.evaluated(coefficients)[key], rtol=1e-12)


def test_two_vehicles_are_the_pair_closed_forms_and_keep_momentum():
    evidence = _evidence(n=2)
    out = ev.evaluated(evidence)
    pair = en.closing_speed_from_energy(
        jnp.sum(out["crush_energy"]), mass_a=1719.0, mass_b=1300.0, restitution=0.1, pdof_a=0.0, pdof_b=0.1
    )
    assert float(out["closing_speed"]) == pytest.approx(float(pair.closing_speed), rel=1e-12)
    np.testing.assert_allclose(
        np.asarray(out["delta_v"]), [float(pair.delta_v_a), float(pair.delta_v_b)], rtol=1e-12
    )
    assert 1719.0 * float(out["delta_v"][0]) + 1300.0 * float(out["delta_v"][1]) == pytest.approx(
        0.0, abs=1e-9
    )
    # Each vehicle's own ε(EES) from (3.154), combined by (3.30), when no restitution is given.
    free = ev.evaluated(evidence._replace(depths=0.6 * evidence.depths, restitution=jnp.asarray(math.nan)))
    each = [float(en.restitution_at_speed(float(v))) for v in free["ees"]]
    expected = campbell.pair_restitution(free["crush_energy"][0], each[0], free["crush_energy"][1], each[1])
    assert float(free["restitution"]) == pytest.approx(float(expected), rel=1e-12)


def test_a_mass_tolerance_alone_gives_the_analytic_sigma():
    """EES = √(2E/m): σ_EES = EES·σ_m/(2m), and so for the impact speed."""
    evidence = _evidence()
    sigma = _zeros(evidence)._replace(mass=jnp.array([0.02 * 1719.0]))
    found = ev.delta_method(evidence, ev.Tolerances(sigma))
    speed = float(ev.evaluated(evidence)["impact_speed"])
    assert float(found.sigma["impact_speed"]) == pytest.approx(speed * 0.02 / 2, rel=1e-10)
    assert float(found.contributions["impact_speed"]["mass"][0]) == pytest.approx(speed * 0.01, rel=1e-10)
    assert float(found.contributions["impact_speed"]["depths"][0]) == 0.0


@pytest.mark.parametrize("n", [1, 2])
def test_the_delta_method_agrees_with_monte_carlo_where_near_linear(n):
    evidence = _evidence(n=n)
    sigma = _zeros(evidence)._replace(
        mass=0.02 * evidence.mass,
        depths=jnp.where(jnp.isfinite(evidence.depths), 0.01, 0.0),
        A=0.05 * evidence.A,
        B=0.05 * evidence.B,
        pdof=jnp.full(n, 0.05),
    )
    tolerances = ev.Tolerances(sigma, (0.05, 0.15) if n == 2 else None)
    delta = ev.delta_method(evidence._replace(restitution=jnp.asarray(0.1)), tolerances)
    drawn = ev.monte_carlo(evidence, tolerances, samples=20000, seed=1)
    key = "impact_speed" if n == 1 else "closing_speed"
    assert float(np.std(np.asarray(drawn[key]))) == pytest.approx(float(delta.sigma[key]), rel=0.05)
    # The shares add up (in quadrature) to the σ.
    total = sum(float(np.sum(np.asarray(share) ** 2)) for share in delta.contributions[key].values())
    assert math.sqrt(total) == pytest.approx(float(delta.sigma[key]), rel=1e-12)


# --- the command ------------------------------------------------------------------------------


def test_the_barrier_example_gives_back_test_10146s_own_speed(capsys):
    status, out, err = run(capsys, "reconstruct", str(EXAMPLES / "reconstruct-barrier.toml"), "--json")
    assert status == 0, err
    document = json.loads(out)
    assert document["impact_speed_kmh"] == pytest.approx(57.09, rel=1e-9)
    assert document["closing_speed_kmh"] is None and document["closing_speed_sigma_kmh"] is None
    lo, hi = document["impact_speed_interval_kmh"]
    assert lo < 57.09 < hi and 0 < document["impact_speed_sigma_kmh"] < 5
    (vehicle,) = document["vehicles"]
    for key in ("name", "mass_kg", "crush_energy_J", "ees_kmh", "delta_v_kmh", "delta_v_sigma_kmh"):
        assert key in vehicle, key
    assert vehicle["stiffness"]["A_N_per_m"] == pytest.approx(A, rel=1e-6)
    assert document["contributions_kmh"][0]["input"].endswith("stiffness B")


def test_the_two_vehicle_example_text_json_and_plot(capsys, tmp_path):
    case = str(EXAMPLES / "reconstruct-two-vehicles.toml")
    status, out, err = run(capsys, "reconstruct", case, "--json")
    assert status == 0, err
    document = json.loads(out)
    first, second = document["vehicles"]
    assert first["mass_kg"] * first["delta_v_kmh"] + second["mass_kg"] * second[
        "delta_v_kmh"
    ] == pytest.approx(0.0, abs=1e-6)
    assert document["impact_speed_kmh"] is None and document["closing_speed_kmh"] > 0
    assert document["restitution_source"] == "range, uniform" and document["restitution"] == pytest.approx(
        0.125
    )
    picture = tmp_path / "tornado.png"
    status, out, err = run(capsys, "reconstruct", case, "--plot", str(picture))
    assert status == 0, err
    assert "closing speed" in out and "inputs by their share" in out
    assert picture.read_bytes()[:4] == b"\x89PNG"


def _case(tmp_path, vehicle: str, top: str = "restitution = 0.1\n") -> str:
    path = tmp_path / "case.toml"
    path.write_text(top + "[[vehicle]]\n" + vehicle, encoding="utf-8")
    return str(path)


GOOD = "mass_kg = 1500\ncrush_width_mm = 1300\nA_N_per_m = 80000\nB_N_per_m2 = 1.1e6\n"


@pytest.mark.parametrize(
    ("vehicle", "top", "fragment"),
    [
        (GOOD + "crush_mm = [300]\n", "restitution = 0.1\n", "crush_mm must hold 2 to 6 depths"),
        (
            GOOD.replace("1300", "0") + "crush_mm = [300, 200]\n",
            "restitution = 0.1\n",
            "width must be positive",
        ),
        (GOOD + "crush_mm = [300, 200]\n", "restitution = 1.2\n", "restitution must lie in [0, 1)"),
        (GOOD + "crush_mm = [300, 200]\nb1_per_s = 25\n", "restitution = 0.1\n", "give one stiffness"),
        (GOOD + "crush_mm = [900, 950, 900]\n", "", "holds up to 56 km/h"),
    ],
)
def test_bad_evidence_is_one_line_naming_the_file_and_exit_2(capsys, tmp_path, vehicle, top, fragment):
    status, out, err = run(capsys, "reconstruct", _case(tmp_path, vehicle, top))
    assert status == 2 and out == ""
    assert fragment in err and len(err.strip().splitlines()) == 1, err


def test_a_stiffness_test_without_a_crush_profile_is_refused(capsys, tmp_path):
    spec = make_spec(n_vehicles=1, n=100, nfp=-10, barrier=True)
    write_ev5(tmp_path / "barrier", spec)
    case = _case(
        tmp_path,
        'mass_kg = 1500\ncrush_width_mm = 1300\ncrush_mm = [300, 200]\nstiffness_test = "./barrier"\n',
    )
    status, out, err = run(capsys, "reconstruct", case)
    assert status == 2 and "has no crush profile" in err and len(err.strip().splitlines()) == 1
    status, out, err = run(capsys, "reconstruct", str(tmp_path / "barrier"))
    assert status == 2 and "needs --stiffness-test" in err


def test_a_tests_header_reconstructed_with_another_tests_stiffness(capsys, tmp_path):
    """A generated vehicle-to-vehicle test (labelled synthetic) whose header gives both
    vehicles' masses and crush profiles, with test 10146's stiffness."""
    from data_root import nhtsa_test_dir

    spec = make_spec(n_vehicles=2, n=100, nfp=-10, barrier=False)
    spec["vehicles"][0].update(mass=1500, crush_mm=[120, 260, 340, 350, 280, 150], crush_width_mm=1400)
    spec["vehicles"][1].update(mass=1200, crush_mm=[180, 330, 420, 400, 300, 160], crush_width_mm=1350)
    write_ev5(tmp_path / "vtv", spec)
    status, out, err = run(
        capsys,
        "reconstruct",
        str(tmp_path / "vtv"),
        "--stiffness-test",
        str(nhtsa_test_dir(10146)),
        "--restitution",
        "0.1",
        "--json",
    )
    assert status == 0, err
    document = json.loads(out)
    energies = [v["crush_energy_J"] for v in document["vehicles"]]
    m_c = 1500 * 1200 / 2700
    assert document["closing_speed_kmh"] / 3.6 == pytest.approx(
        math.sqrt(2 * sum(energies) / (m_c * 0.99)), rel=1e-9
    )
    assert document["closing_speed_sigma_kmh"] == 0.0


def test_case_file_problems_and_an_output_onto_the_case_are_refused_before_any_work(capsys, tmp_path):
    case = _case(tmp_path, GOOD + "crush_mm = [300, 200]\n")
    for arguments, fragment in (
        (("reconstruct", case, "--plot", case), "must end in .png"),
        (("reconstruct", str(tmp_path / "missing.toml")), "no such case file"),
        (("reconstruct", case, "--stiffness-test", case), "are for a test's header"),
    ):
        status, out, err = run(capsys, *arguments)
        assert status == 2 and out == "" and fragment in err and len(err.strip().splitlines()) == 1, err
    (tmp_path / "bad.toml").write_text("[[vehicle]\n", encoding="utf-8")
    status, _, err = run(capsys, "reconstruct", str(tmp_path / "bad.toml"))
    assert status == 2 and "not valid TOML" in err and "bad.toml" in err
    assert Path(case).read_text(encoding="utf-8").startswith("restitution")  # the input is untouched
