"""The scripts in examples/ run and say what they claim."""

import runpy
from pathlib import Path

import numpy as np

import jaxcrash
from jaxcrash.models import campbell

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_sensitivity_example_matches_campbell_scaling():
    """Campbell: X = V/ω ∝ k^(−1/2) and |a|max = Vω ∝ k^(1/2), so the elasticities are ∓1/2."""
    module = runpy.run_path(str(EXAMPLES / "sensitivity.py"))
    table = module["elasticities"](campbell, campbell.Params(7.5e5), v0=15.0, mass=1500.0)
    np.testing.assert_allclose(table["k"]["dynamic_crush"], -0.5, rtol=1e-12)
    np.testing.assert_allclose(table["k"]["peak_accel"], 0.5, rtol=1e-12)


def test_batch_fit_example_tracks_the_macmillan_peak_time():
    """The equivalent triangle peaks later as Macmillan's peak T/(β + 1) moves later (3.143)."""
    module = runpy.run_path(str(EXAMPLES / "batch_fit.py"))
    t, accel, truth = module["synthetic_family"](48, seed=3)
    fits = jaxcrash.fit_batch(t, accel, v0=module["SPEED"], mass=module["MASS"], model="triangular")
    assert fits.converged.all()
    peak_fraction = 1.0 / (truth.beta + 1.0)
    assert np.corrcoef(peak_fraction, fits.params["k_peak"])[0, 1] > 0.9
    # Same ΔV: a triangle's ΔV is P·T/2 (3.124); Macmillan's is −V(1 + ε) (3.130).
    np.testing.assert_allclose(
        fits.params["P"] * fits.params["T"] / 2, module["SPEED"] * (1 + truth.eps), rtol=0.05
    )


def _contour_example(name):
    from jaxcrash.app.scenarios import load_scenario, run_scenario
    from jaxcrash.app.simulate import simulate_document

    scenario_file = load_scenario(EXAMPLES / f"{name}.toml")
    return scenario_file, simulate_document(scenario_file, run_scenario(scenario_file))


def _check_contour_physics(scenario_file, document):
    """The impact ends; the energy balance closes; the tyres are the only external force, so the
    momentum change is at most their friction capacity Σ μ·m·g over the impact."""
    assert document["separated"]
    energy = document["energy"]
    assert abs(energy["balance_error_J"]) < 1e-6 * energy["initial_kinetic_J"]
    assert energy["tyres_J"] > 0.0 and energy["contact_friction_J"] > -1e-3 * energy["initial_kinetic_J"]
    a, b = document["vehicles"]
    momentum = np.add(
        np.multiply(a["mass_kg"], a["delta_v_mps"]), np.multiply(b["mass_kg"], b["delta_v_mps"])
    )
    sc = scenario_file.scenario
    capacity = sum(float(np.sum(t.mu * t.normal_load)) for t in (sc.tyres_a, sc.tyres_b))
    assert np.linalg.norm(momentum) <= capacity * document["end_time_s"]
    assert np.linalg.norm(momentum) < 0.25 * a["mass_kg"] * np.linalg.norm(a["delta_v_mps"])
    return a, b


def test_side_impact_example_pushes_and_turns_the_struck_car():
    scenario_file, document = _contour_example("side-impact")
    a, b = _check_contour_physics(scenario_file, document)
    assert a["delta_v_mps"][0] < 0.0 < b["delta_v_mps"][0]
    assert b["delta_omega_radps"] < 0.0  # struck ahead of its CG, from its left: turned clockwise
    assert b["max_crush_m"] > a["max_crush_m"]  # its side is softer than A's front
    assert 60.0 < -b["force_direction_deg"] < 120.0  # pushed to its right


def test_oblique_example_turns_both_cars():
    scenario_file, document = _contour_example("oblique")
    a, b = _check_contour_physics(scenario_file, document)
    assert a["delta_v_mps"][0] < 0.0 < b["delta_v_mps"][0]
    # A is struck on the left of its front (anticlockwise), B on the right of its front (clockwise).
    assert a["delta_omega_radps"] > 0.0 > b["delta_omega_radps"]
    assert document["energy"]["contact_friction_J"] > 0.0
