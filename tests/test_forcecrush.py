"""Model layer: direct integration of a force–crush curve (jaxcrash.models.forcecrush, §3.3).

Oracles: Campbell's spring (a linear curve) and McHenry's bilinear model (a linear curve with
McHenry's unloading) in closed form; SciPy's integration of m ẍ = −F(x) for a curve of several
segments; the trapezoid energy of the knots; finite differences of the knot forces; test
10146's own load-cell F(x) against its measured pulse.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from data_root import nhtsa_test_dir
from scipy.integrate import solve_ivp

from jaxcrash import pair
from jaxcrash.models import ModelError, ModelKind, campbell, forcecrush, mchenry

MASS, SPEED = 1500.0, 15.0
# Compiled once per curve shape (eager, each of the model's many small operations dispatches apart).
characteristics = jax.jit(forcecrush.characteristics)
response = jax.jit(forcecrush.response)
KEYS = ("dynamic_crush", "t_dynamic_crush", "t_end", "residual_crush", "restitution", "delta_v")
#: A curve of five segments: a stiff rise, a softer plateau, a fall, a rise (N at m).
KNOTS = np.array([0.0, 0.08, 0.25, 0.40, 0.55, 0.9])
FORCES = np.array([0.0, 3.0e5, 4.0e5, 3.2e5, 5.5e5, 6.0e5])


def mchenry_as_curve(params: mchenry.Params) -> forcecrush.Curve:
    """McHenry's bilinear front as a curve: the loading line k1·x to 3 m and McHenry's unloading
    (slope γ²k1 to C = β(X − x0))."""
    k1, gamma, beta, x0 = (float(value) for value in params)
    return forcecrush.Curve(
        crush=np.array([0.0, 3.0]),
        force=np.array([0.0, 3.0 * k1]),
        unloading_stiffness=gamma**2 * k1,
        beta=beta,
        x0=x0,
    )


def test_a_linear_curve_is_campbells_spring():
    stiffness = 1.2e6
    params = forcecrush.linear_params(stiffness)
    ours = characteristics(params, v0=SPEED, mass=MASS)
    theirs = campbell.characteristics(campbell.Params(stiffness), v0=SPEED, mass=MASS)
    for key in (*KEYS, "peak_accel"):
        assert float(ours[key]) == pytest.approx(float(theirs[key]), rel=1e-7, abs=1e-12), key
    t = jnp.linspace(-0.01, 0.12, 131)
    for a, b, tolerance in zip(
        response(params, t, v0=SPEED, mass=MASS),
        campbell.response(campbell.Params(stiffness), t, v0=SPEED, mass=MASS),
        (1e-7, 1e-4, 1e-4),
    ):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=tolerance * SPEED * 30)


def test_a_linear_curve_with_mchenrys_unloading_is_mchenrys_model():
    params = mchenry.barrier_params(v0=SPEED, mass=MASS, restitution=0.2)
    curve = mchenry_as_curve(params)
    ours = characteristics(curve, v0=SPEED, mass=MASS)
    theirs = mchenry.characteristics(params, v0=SPEED, mass=MASS)
    for key in KEYS:
        assert float(ours[key]) == pytest.approx(float(theirs[key]), rel=1e-7), key
    t = jnp.linspace(0.0, 0.15, 151)
    (x, v, _), (x1, v1, _) = (
        response(curve, t, v0=SPEED, mass=MASS),
        mchenry.response(params, t, v0=SPEED, mass=MASS),
    )
    np.testing.assert_allclose(np.asarray(x), np.asarray(x1), atol=1e-7)
    np.testing.assert_allclose(np.asarray(v), np.asarray(v1), atol=2e-3)


@pytest.mark.parametrize("eps", [0.0, 0.25])
def test_a_curve_of_several_segments_against_scipy_and_its_energy(eps):
    params = forcecrush.Curve(crush=KNOTS, force=FORCES, restitution=eps)
    found = characteristics(params, v0=SPEED, mass=MASS)
    crush = float(found["dynamic_crush"])
    # The knots' trapezoid energy up to X is the vehicle's kinetic energy.
    inside = np.append(KNOTS[crush > KNOTS], crush)
    assert np.trapezoid(np.interp(inside, KNOTS, FORCES), inside) == pytest.approx(
        0.5 * MASS * SPEED**2, rel=1e-12
    )

    def rates(t, y):
        return [y[1], -np.interp(y[0], KNOTS, FORCES) / MASS]

    def stopped(t, y):
        return y[1]

    stopped.terminal = True
    solution = solve_ivp(
        rates, (0, 1), [0.0, SPEED], events=stopped, rtol=1e-11, atol=1e-13, dense_output=True
    )
    t_x = solution.t_events[0][0]
    assert float(found["t_dynamic_crush"]) == pytest.approx(t_x, rel=1e-6)
    assert crush == pytest.approx(solution.sol(t_x)[0], rel=1e-8)
    t = np.linspace(0.0, t_x, 200)
    x, v, a = response(params, jnp.asarray(t), v0=SPEED, mass=MASS)
    np.testing.assert_allclose(np.asarray(x), solution.sol(t)[0], atol=2e-6)
    np.testing.assert_allclose(np.asarray(v)[:-5], solution.sol(t)[1][:-5], atol=2e-3)
    # The rebound: restitution ε as asked, recovering ε² of the energy (3.28).
    assert float(found["restitution"]) == pytest.approx(eps, abs=1e-12)
    assert float(found["delta_v"]) == pytest.approx(-SPEED * (1 + eps), rel=1e-12)


def test_gradients_with_respect_to_the_knot_forces_match_finite_differences():
    def quantities(forces):
        found = characteristics(
            forcecrush.Curve(crush=KNOTS, force=forces, restitution=0.2), v0=SPEED, mass=MASS
        )
        return jnp.stack([found["dynamic_crush"], found["t_dynamic_crush"], found["t_end"]])

    jacobian = np.asarray(jax.jacfwd(quantities)(jnp.asarray(FORCES)))
    for k in range(1, FORCES.size):
        step = 1e-5 * FORCES[k]
        up, down = FORCES.copy(), FORCES.copy()
        up[k] += step
        down[k] -= step
        numeric = (np.asarray(quantities(jnp.asarray(up))) - np.asarray(quantities(jnp.asarray(down)))) / (
            2 * step
        )
        np.testing.assert_allclose(jacobian[:, k], numeric, rtol=1e-4, atol=1e-12)


def test_it_jits_and_vmaps_over_speeds():
    params = forcecrush.Curve(crush=KNOTS, force=FORCES, restitution=0.1)
    speeds = jnp.linspace(5.0, 20.0, 4)
    batched = jax.jit(jax.vmap(lambda v: characteristics(params, v0=v, mass=MASS)))(speeds)
    for i, v in enumerate(np.asarray(speeds)):
        one = characteristics(params, v0=float(v), mass=MASS)
        assert float(batched["t_dynamic_crush"][i]) == pytest.approx(float(one["t_dynamic_crush"]), rel=1e-12)


def test_two_curves_in_series_are_campbells_pair_and_their_restitution_is_3_32():
    mass_a, mass_b, closing, k_a, k_b = 1700.0, 1200.0, 20.0, 9e5, 1.4e6
    curves = (
        forcecrush.linear_params(k_a, extent=3.0, restitution=0.3),
        forcecrush.linear_params(k_b, extent=3.0, restitution=0.1),
    )
    ours = pair.characteristics(forcecrush, *curves, mass_a=mass_a, mass_b=mass_b, closing_speed=closing)
    plastic = pair.characteristics(
        forcecrush,
        *(curve._replace(restitution=0.0) for curve in curves),
        mass_a=mass_a,
        mass_b=mass_b,
        closing_speed=closing,
    )
    springs = pair.characteristics(
        "campbell",
        campbell.Params(k_a),
        campbell.Params(k_b),
        mass_a=mass_a,
        mass_b=mass_b,
        closing_speed=closing,
    )
    for key in ("mutual_crush", "t_common_velocity", "delta_v_a", "delta_v_b", "peak_accel_a"):
        assert float(plastic[key]) == pytest.approx(float(springs[key]), rel=1e-7), key
    # Linear springs at equal force: ε² = (k_B ε_A² + k_A ε_B²)/(k_A + k_B) (3.32).
    expected = math.sqrt((k_b * 0.3**2 + k_a * 0.1**2) / (k_a + k_b))
    assert float(ours["restitution"]) == pytest.approx(expected, rel=1e-9)
    assert mass_a * float(ours["delta_v_a"]) + mass_b * float(ours["delta_v_b"]) == pytest.approx(
        0.0, abs=1e-9
    )


def test_a_pair_of_curves_needs_one_crush_per_force():
    falling = forcecrush.Curve(crush=KNOTS, force=FORCES)  # its force falls on one segment
    rising = forcecrush.linear_params(1e6)
    with pytest.raises(ModelError, match="non-decreasing") as raised:
        pair.characteristics(forcecrush, falling, rising, mass_a=MASS, mass_b=MASS, closing_speed=SPEED)
    assert raised.value.kind is ModelKind.INCONSISTENT_PAIR


def test_test_10146s_own_load_cell_curve_against_its_measured_pulse():
    """The barrier's F(x) (load cells against the crossmembers' displacement), integrated with
    the test's mass and speed and its measured ε: t_X within 3 %, X within 12 % (the curve
    absorbs 15 % more than ½mV² by the measured X), ΔV as measured (ε is the test's)."""
    from jaxcrash.io import read_test
    from jaxcrash.reconstruct.curves import from_barrier_test

    test = read_test(nhtsa_test_dir(10146))
    params, measured = from_barrier_test(test, (93, 94))
    vehicle = test.vehicles[0]
    found = characteristics(params, v0=vehicle.speed_mps, mass=vehicle.test_mass_kg)
    assert float(found["t_dynamic_crush"]) == pytest.approx(measured["t_dynamic_crush"], rel=0.03)
    assert float(found["dynamic_crush"]) == pytest.approx(measured["dynamic_crush"], rel=0.12)
    assert float(found["delta_v"]) == pytest.approx(measured["delta_v"], rel=1e-9)
    assert math.isfinite(float(found["peak_accel"])) and float(found["peak_accel"]) < 0


def test_a_test_without_load_cells_has_no_measured_curve(tmp_path):
    from test_ev5 import make_spec, write_ev5

    from jaxcrash.io import read_ev5
    from jaxcrash.reconstruct import ReconstructionError, ReconstructionKind
    from jaxcrash.reconstruct.curves import from_barrier_test

    write_ev5(tmp_path / "plain", make_spec(n_vehicles=1, n=400, nfp=-40, barrier=False))
    test = read_ev5(tmp_path / "plain")
    with pytest.raises(ReconstructionError, match="no barrier load cells") as raised:
        from_barrier_test(test, (1,), cfc=None)
    assert raised.value.kind is ReconstructionKind.STIFFNESS


def test_two_identical_curves_with_mchenrys_unloading_are_each_a_barrier_test_at_half_the_speed():
    """Identical vehicles meeting at 2V each absorb ½mV², as in a barrier test at V: in series at
    equal force each crushes and unloads along its own McHenry line (closed form, jaxcrash.models.
    mchenry), so the mutual crush and residual crush are twice the barrier's, at its t_X and ε."""
    params = mchenry.barrier_params(v0=SPEED, mass=MASS, restitution=0.2)
    curve = mchenry_as_curve(params)
    barrier = mchenry.characteristics(params, v0=SPEED, mass=MASS)
    found = pair.characteristics(forcecrush, curve, curve, mass_a=MASS, mass_b=MASS, closing_speed=2 * SPEED)
    assert float(found["mutual_crush"]) == pytest.approx(2 * float(barrier["dynamic_crush"]), rel=1e-9)
    assert float(found["residual_mutual_crush"]) == pytest.approx(
        2 * float(barrier["residual_crush"]), rel=1e-9
    )
    assert float(found["t_common_velocity"]) == pytest.approx(float(barrier["t_dynamic_crush"]), rel=1e-6)
    assert float(found["restitution"]) == pytest.approx(float(barrier["restitution"]), rel=1e-7)
    assert float(found["delta_v_a"]) == pytest.approx(float(barrier["delta_v"]), rel=1e-7)


def test_a_straight_and_a_mchenry_unloading_in_series_share_one_force():
    """Mixed unloading laws: the pair rebounds with the elastic energy both lines store at the
    force where unloading starts, ½F²(1/k_A + 1/k_B) (springs in series), momentum exact."""
    straight = forcecrush.linear_params(1.2e6, extent=3.0, restitution=0.3)
    params = mchenry.barrier_params(v0=SPEED, mass=MASS, restitution=0.2)
    mchenry_curve = mchenry_as_curve(params)
    k1, gamma, beta, x0 = (float(value) for value in params)
    mass_a, mass_b, closing = 1600.0, 1300.0, 22.0
    found = pair.characteristics(
        forcecrush, straight, mchenry_curve, mass_a=mass_a, mass_b=mass_b, closing_speed=closing
    )
    effective = mass_a * mass_b / (mass_a + mass_b)
    absorbed = 0.5 * effective * closing**2
    # Equal force F on two linear loading curves: ½F²/k_A + ½F²/k1 = the absorbed energy.
    peak = math.sqrt(2 * absorbed / (1 / 1.2e6 + 1 / k1))
    crush_b = peak / k1
    residual_b = min(max(beta * (crush_b - x0), 0.0), crush_b)
    # A's straight line stores ε_A² of what A absorbed; B's McHenry line k2(X_B − C_B) at its start.
    stored_a = 0.3**2 * 0.5 * peak**2 / 1.2e6
    k2 = gamma**2 * k1
    start_force = (crush_b - residual_b + 2 * stored_a / peak) / (1 / k2 + 2 * stored_a / peak**2)
    rebound = 0.5 * start_force**2 * (2 * stored_a / peak**2 + 1 / k2)
    assert float(found["restitution"]) == pytest.approx(math.sqrt(rebound / absorbed), rel=1e-6)
    assert mass_a * float(found["delta_v_a"]) + mass_b * float(found["delta_v_b"]) == pytest.approx(
        0.0, abs=1e-8
    )


#: A vehicle-like curve in the fitted form: a rise that softens, then stiffens (N at m).
FITTED_TRUTH = forcecrush.Params(0.7, 5e4, 1.5e5, 2.4e5, 3.0e5, 3.3e5, 3.5e5, 3.8e5, 4.2e5, 4.7e5, 0.15)
#: The physical start alone, unrated (the start and the rating are tested elsewhere).
ONE_START = {"multistart": False, "rating": False}


def test_a_fit_recovers_a_free_form_curve_from_its_noisy_pulse():
    """``jaxcrash.fit`` of the registered form to its own pulse plus 1 g white noise: without the
    penalty every knot, the extent and ε lie within 3.5 standard errors of the truth; with the
    default smoothness penalty F(x) on [0, X] is still the truth's within 3 % (the knots then
    span just the crush: the penalty moves them, not the curve) and ΔV, X, t_X within 3.5σ."""
    from jaxcrash.fit import fit_arrays

    mass, speed = 1500.0, 15.6
    t = np.arange(0.0, 0.16, 1e-4)
    truth = {key: float(value) for key, value in characteristics(FITTED_TRUTH, v0=speed, mass=mass).items()}
    accel = np.asarray(response(FITTED_TRUTH, t, v0=speed, mass=mass)[2])
    accel = accel + 9.80665 * np.random.default_rng(0).normal(size=t.size)
    unpenalised = fit_arrays(t, accel, "forcecrush", v0=speed, mass=mass, penalty_weight=0.0, **ONE_START)
    assert unpenalised.converged
    for name, value in FITTED_TRUTH._asdict().items():
        found = float(getattr(unpenalised.params, name))
        assert abs(found - value) < 3.5 * unpenalised.stderr[name], name
    smooth = fit_arrays(t, accel, "forcecrush", v0=speed, mass=mass, **ONE_START)
    assert smooth.converged
    crush = np.linspace(0.05, 1.0, 40) * truth["dynamic_crush"]
    fitted_curve, true_curve = forcecrush.as_curve(smooth.params), forcecrush.as_curve(FITTED_TRUTH)
    np.testing.assert_allclose(
        np.interp(crush, fitted_curve.crush, fitted_curve.force),
        np.interp(crush, true_curve.crush, true_curve.force),
        rtol=0.03,
    )
    for key in ("delta_v", "dynamic_crush", "t_dynamic_crush"):
        value, error = smooth.derived[key]
        assert abs(value - truth[key]) < 3.5 * error, key
