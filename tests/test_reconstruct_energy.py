"""Reconstruction layer, crush → energy → speed (jaxcrash.reconstruct.energy).

Oracles: test 10146's own header (crush profile, speed, mass) reconstructs its own speed; the
closed form of a uniform profile; SciPy's linear regression; the values of (3.154) at the
speeds MODELS.md tabulates; a two-vehicle collision made by jaxcrash.pair whose lost kinetic
energy is read from the response's velocities; McHenry's route against Campbell's energy
(3.41); Macmillan's barrier pulse from its constants, read back from its residual crush.
"""

from __future__ import annotations

import json
import math

import jax
import numpy as np
import pytest
from cli_contract import run
from data_root import nhtsa_test_dir
from scipy import stats
from test_ev5 import make_spec, write_ev5

from jaxcrash import pair
from jaxcrash.io import read_test
from jaxcrash.models import campbell, halfsine, macmillan, macmillan_pair, mchenry
from jaxcrash.reconstruct import ReconstructionError, ReconstructionKind
from jaxcrash.reconstruct import energy as en

MASS = 1500.0


def test_the_ev5_crush_profile_of_10146_is_read_and_gives_back_its_own_speed():
    test = read_test(nhtsa_test_dir(10146))
    vehicle = test.vehicles[0]
    profile = vehicle.crush_profile
    assert profile is not None and profile.vdi == "12FDEW2"
    np.testing.assert_allclose(profile.depths_m, [0.380, 0.466, 0.511, 0.518, 0.489, 0.370])
    assert profile.width_m == pytest.approx(1.260) and profile.offset_m == 0.0
    measured = en.measured_profile(profile.depths_m, profile.width_m, source="test 10146")
    assert measured.notes == ()
    line = en.speed_line_from_barrier(
        speed=vehicle.speed_mps, mass=vehicle.test_mass_kg, depths=measured.depths_m, width=measured.width_m
    )
    absorbed = campbell.absorbed_energy(line.A, line.B, measured.depths_m, measured.width_m)
    assert float(en.energy_equivalent_speed(absorbed, vehicle.test_mass_kg)) == pytest.approx(
        vehicle.speed_mps, rel=1e-12
    )
    # The line through the mean crush misses the speed by what the profile's spread adds:
    # ⟨(b0 + b1 C)²⟩ = (b0 + b1⟨C⟩)² + b1² Var C, so EES/V − 1 ≤ Var C/(2⟨C⟩²).
    depths = measured.depths_m
    mean = np.mean(0.5 * (depths[:-1] + depths[1:]))
    mean_square = np.mean((depths[:-1] ** 2 + depths[:-1] * depths[1:] + depths[1:] ** 2) / 3.0)
    b0 = en.DEFAULT_NO_DAMAGE_SPEED
    b1 = (vehicle.speed_mps - b0) / mean
    A, B = campbell.coefficients_from_speed_line(b0, b1, vehicle.test_mass_kg, measured.width_m)
    ees = float(
        en.energy_equivalent_speed(
            campbell.absorbed_energy(A, B, depths, measured.width_m), vehicle.test_mass_kg
        )
    )
    spread = (mean_square - mean**2) / mean**2
    assert 0.0 < ees / vehicle.speed_mps - 1.0 <= spread / 2.0


def test_a_generated_two_vehicle_test_carries_each_profile_to_info(capsys, tmp_path):
    """A vehicle-to-vehicle EV5 header: vehicle 1 with a 4-point profile (one point blank, one
    negative), vehicle 2 without one."""
    spec = make_spec(n_vehicles=2, n=200, nfp=-20, barrier=False)
    spec["vehicles"][0].update(crush_mm=[310, None, 420, -15], crush_width_mm=1400, vdi="12FDEW3")
    write_ev5(tmp_path / "vtv", spec)
    test = read_test(tmp_path / "vtv")
    first, second = test.vehicles
    assert second.crush_profile is None
    assert first.crush_profile is not None
    assert first.crush_profile.depths_m == (0.31, None, 0.42, -0.015, None, None)
    cleaned = en.measured_profile(first.crush_profile.depths_m, first.crush_profile.width_m)
    np.testing.assert_allclose(cleaned.depths_m, [0.31, 0.365, 0.42, 0.0])
    status, out, err = run(capsys, "info", str(tmp_path / "vtv"))
    assert status == 0, err
    assert "crush profile [mm]: 310 — 420 -15 — — over 1400 mm, offset 0 mm, VDI 12FDEW3" in out
    status, out, err = run(capsys, "info", str(tmp_path / "vtv"), "--json")
    vehicles = json.loads(out)["vehicles"]
    assert vehicles[0]["crush_profile"]["depths_m"] == [0.31, None, 0.42, -0.015, None, None]
    assert vehicles[1]["crush_profile"] is None


def test_a_uniform_profile_gives_campbells_line_and_its_coefficients():
    speed, crush, width, b0 = 15.0, 0.45, 1.5, 2.0
    line = en.speed_line_from_barrier(
        speed=speed, mass=MASS, depths=np.full(6, crush), width=width, no_damage_speed=b0
    )
    assert float(line.b1) == pytest.approx((speed - b0) / crush, rel=1e-12)
    assert float(line.A) == pytest.approx(MASS / width * b0 * float(line.b1), rel=1e-12)  # (3.15)
    assert float(line.B) == pytest.approx(MASS / width * float(line.b1) ** 2, rel=1e-12)
    assert float(line.G) == pytest.approx(MASS / width * b0**2 / 2, rel=1e-12)


def test_cleaning_a_profile_reports_what_it_changed():
    found = en.measured_profile([0.30, None, 0.40, -0.02, None, None], 1.2, source="vehicle 2")
    np.testing.assert_allclose(found.depths_m, [0.30, 0.35, 0.40, 0.0])
    assert any("point(s) 2 not measured" in note for note in found.notes)
    assert any("negative depth at point(s) 4 set to 0" in note for note in found.notes)
    for depths, width, fragment in (
        ([0.3, None, None], 1.2, "1 measured crush depth"),
        ([0.3, 0.4], 0.0, "width must be positive"),
        ([0.3, 0.4], None, "width must be positive"),
    ):
        with pytest.raises(ReconstructionError, match=fragment) as raised:
            en.measured_profile(depths, width, source="vehicle 2")
        assert raised.value.kind is ReconstructionKind.PROFILE and "vehicle 2" in str(raised.value)


def test_the_speed_line_regression_agrees_with_scipy_and_holds_b0_when_asked():
    rng = np.random.default_rng(3)
    crushes = np.array([0.12, 0.25, 0.31, 0.44, 0.52, 0.61])
    speeds = 2.3 + 26.0 * crushes + rng.normal(0.0, 0.3, crushes.size)
    fitted = en.speed_line_regression(speeds, crushes)
    reference = stats.linregress(crushes, speeds)
    assert fitted.b1 == pytest.approx(reference.slope, rel=1e-12)
    assert fitted.b0 == pytest.approx(reference.intercept, rel=1e-12)
    assert fitted.b1_stderr == pytest.approx(reference.stderr, rel=1e-10)
    assert fitted.b0_stderr == pytest.approx(reference.intercept_stderr, rel=1e-10)
    held = en.speed_line_regression(speeds, crushes, no_damage_speed=2.0)
    assert held.b0 == 2.0 and held.b0_stderr == 0.0
    assert held.b1 == pytest.approx(np.sum(crushes * (speeds - 2.0)) / np.sum(crushes**2), rel=1e-12)
    with pytest.raises(ReconstructionError, match="at least 3 tests"):
        en.speed_line_regression(speeds[:2], crushes[:2])


def test_the_restitution_correlation_at_its_tabulated_speeds_and_its_range():
    # MODELS.md: 0.60 at rest, about 0.24 at 5 m/s, 0.09 at 10 m/s.
    assert float(en.restitution_at_speed(0.0)) == pytest.approx(0.5992)
    assert float(en.restitution_at_speed(5.0)) == pytest.approx(0.24, abs=0.005)
    assert float(en.restitution_at_speed(10.0)) == pytest.approx(0.09, abs=0.005)
    with pytest.raises(ReconstructionError, match="up to 56 km/h") as raised:
        en.restitution_at_speed(20.0)
    assert raised.value.kind is ReconstructionKind.OUT_OF_RANGE
    assert math.isnan(float(jax.jit(en.restitution_at_speed)(20.0)))  # traced: NaN, not a number


def test_ets_is_the_fixed_point_of_its_own_restitution():
    for ees in (3.0, 8.0, 12.0):
        ets = float(en.equivalent_test_speed(ees))
        eps = float(en.restitution_at_speed(ets))
        assert ets == pytest.approx(ees / math.sqrt(1 - eps**2), rel=1e-12)
    assert float(en.equivalent_test_speed(10.0, 0.3)) == pytest.approx(10.0 / math.sqrt(0.91), rel=1e-12)
    with pytest.raises(ReconstructionError, match=r"\[0, 1\)"):
        en.equivalent_test_speed(10.0, 1.2)
    with pytest.raises(ReconstructionError, match="up to 56 km/h"):
        en.equivalent_test_speed(16.0)


@pytest.mark.parametrize("eps", [0.0, 0.25])
def test_two_vehicles_closing_speed_and_delta_vs_from_the_energy_they_absorbed(eps):
    """A collision made by jaxcrash.pair: the kinetic energy its velocities lose gives back V_R
    and each ΔV, momentum exact."""
    mass_a, mass_b, closing = 1750.0, 1200.0, 18.0
    if eps == 0.0:
        params = (campbell.Params(k=9e5), campbell.Params(k=1.3e6))
        name = "campbell"
    else:
        relative = halfsine.params_from_delta_v(closing * (1 + eps), 0.09)
        _, g_a, g_b = pair.reduction_factors(mass_a, mass_b)
        params = (relative._replace(P=relative.P * g_a), relative._replace(P=relative.P * g_b))
        name = "halfsine"
    t = np.linspace(0.0, 0.3, 301)
    (_, v_a, _), (_, v_b, _) = pair.response(
        name, *params, t, mass_a=mass_a, mass_b=mass_b, closing_speed=closing
    )
    lost = 0.5 * mass_a * closing**2 - 0.5 * mass_a * float(v_a[-1]) ** 2 - 0.5 * mass_b * float(v_b[-1]) ** 2
    found = en.closing_speed_from_energy(lost, mass_a=mass_a, mass_b=mass_b, restitution=eps, pdof_a=0.2)
    assert float(found.closing_speed) == pytest.approx(closing, rel=1e-9)
    assert float(found.delta_v_a) == pytest.approx(float(v_a[-1]) - closing, rel=1e-9)
    assert float(found.delta_v_b) == pytest.approx(float(v_b[-1]), rel=1e-9)
    assert mass_a * float(found.delta_v_a) + mass_b * float(found.delta_v_b) == pytest.approx(0.0, abs=1e-9)
    assert float(found.delta_v_a_axial) == pytest.approx(float(found.delta_v_a) * math.cos(0.2), rel=1e-12)


@pytest.mark.parametrize("beta", [0.8, 1.0, 1.25])
def test_mchenrys_route_from_residual_crush_absorbs_campbells_energy(beta):
    """(3.41): k1X²/2 = A C + B C²/2 + A²/(2B) with C = βX − A/B, strip by strip of a profile."""
    A, B, width = 5653.0 * 10, 39320.0 * 10, 1.4
    depths = np.array([0.2, 0.35, 0.42, 0.38, 0.25])
    dynamic = np.asarray(mchenry.dynamic_crush(depths, A, B, beta))
    loading = campbell.absorbed_energy(0.0, beta**2 * B, dynamic, width)  # ∫ k1' X²/2, k1' = β²B per width
    assert float(loading) == pytest.approx(float(campbell.absorbed_energy(A, B, depths, width)), rel=1e-12)


def test_macmillans_barrier_equivalent_speed_reads_back_its_pulse():
    constants = macmillan.Constants(beta0=2.0, K=2.96e6, K_r=1.59e5)
    for speed in (8.0, 14.0):
        pulse = macmillan.from_constants(constants, v0=speed, mass=MASS)
        crush = macmillan.characteristics(pulse, v0=speed)["residual_crush"]
        eps, found = macmillan_pair.barrier_equivalent_speed(crush, constants, mass=MASS)
        assert float(found) == pytest.approx(speed, rel=1e-9)
        assert float(eps) == pytest.approx(float(pulse.eps), rel=1e-9)
