"""Pair layer: every lumped model as a two-vehicle collision (jaxcrash.pair), against
independent oracles: SciPy's integration of the two bodies, each with its own front (springs,
spring–dampers with an internal deflection, bilinear fronts) or its own prescribed pulse;
identical vehicles head-on at 2V against the barrier at V; momentum and energy balances of the
response itself."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from jaxcrash import pair
from jaxcrash.models import (
    MODELS,
    ModelError,
    ModelKind,
    campbell,
    halfsine,
    haversine,
    kelvin,
    macmillan,
    macmillan_pair,
    mchenry,
    triangular,
)

PAIRED = sorted(name for name, module in MODELS.items() if hasattr(module, "pair_params"))
MASS_A, MASS_B = 1800.0, 1100.0
SPEED = 20.0  # closing speed, m/s (72 km/h)
T = np.linspace(-0.01, 0.25, 521)
MACMILLAN_A = macmillan.Constants(beta0=2.0, K=2.96e6, K_r=1.59e5)
MACMILLAN_B = macmillan.Constants(beta0=1.6, K=5.3e6, K_r=2.07e5)


def test_every_model_has_a_pair_form():
    assert set(PAIRED) == set(MODELS)


# --- identical vehicles at 2V are each a vehicle into a rigid wall at V -----------------------

#: Each pair quantity of identical vehicles at 2V, the barrier quantity at V it equals, and the factor.
AS_INTO_A_WALL = [
    ("delta_v_a", "delta_v", 1.0),
    ("delta_v_b", "delta_v", -1.0),
    ("mutual_crush", "dynamic_crush", 2.0),
    ("residual_mutual_crush", "residual_crush", 2.0),
    ("t_common_velocity", "t_dynamic_crush", 1.0),
    ("t_end", "t_end", 1.0),
    ("restitution", "restitution", 1.0),
    ("peak_accel_a", "peak_accel", 1.0),
    ("peak_accel_b", "peak_accel", -1.0),
]


@pytest.mark.parametrize("name", PAIRED)
@pytest.mark.parametrize("restitution", [0.1, 0.3])
def test_identical_vehicles_head_on_at_2v_each_behave_as_into_a_wall_at_v(name, restitution):
    model, v, mass = MODELS[name], 14.0, 1500.0
    params = model.barrier_params(v0=v, mass=mass, restitution=restitution)
    found = pair.characteristics(name, params, params, mass_a=mass, mass_b=mass, closing_speed=2 * v)
    wall = model.characteristics(params, v0=v, mass=mass)
    for pair_key, wall_key, factor in AS_INTO_A_WALL:
        assert float(found[pair_key]) == pytest.approx(
            factor * float(wall[wall_key]), rel=1e-10, abs=1e-12
        ), pair_key
    # And the motions themselves: A's is the wall's at V seen from the centre of mass.
    (x_a, v_a, a_a), _ = pair.translated(
        pair.response(name, params, params, T, mass_a=mass, mass_b=mass, closing_speed=2 * v), T, -v
    )
    x, vel, a = model.response(params, T, v0=v, mass=mass)
    np.testing.assert_allclose(np.asarray(v_a), np.asarray(vel), atol=1e-9)
    np.testing.assert_allclose(np.asarray(a_a), np.asarray(a), atol=1e-7)
    np.testing.assert_allclose(np.asarray(x_a), np.asarray(x), atol=1e-10)


# --- balances of the response ----------------------------------------------------------------


def _unequal_pair(name):
    """Two different fronts of one model for MASS_A, MASS_B at SPEED (pulses: B's follows from A's)."""
    model = MODELS[name]
    params_a = model.barrier_params(v0=SPEED / 2, mass=MASS_A, restitution=0.12)
    if name in ("halfsine", "haversine", "triangular"):
        return params_a, params_a._replace(P=params_a.P * MASS_A / MASS_B)
    if name == "macmillan":  # the two-vehicle system (3.144–3.148) of two vehicles' constants
        return MACMILLAN_A, MACMILLAN_B
    params_b = model.barrier_params(v0=SPEED / 2, mass=MASS_B, restitution=0.25)
    if name == "campbell":
        return params_a, params_b._replace(k=params_b.k * 1.7)
    if name == "kelvin":  # one c/k for both: the series element is exact
        return params_a, kelvin.Params(k=2.3 * params_a.k, c=2.3 * params_a.c)
    return params_a, params_b._replace(k1=params_b.k1 * 1.4)


@pytest.mark.parametrize("name", PAIRED)
def test_momentum_is_exact_and_energy_dissipated_is_what_the_velocities_lost(name):
    params_a, params_b = _unequal_pair(name)
    (x_a, v_a, a_a), (x_b, v_b, a_b) = pair.response(
        name, params_a, params_b, T, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
    )
    np.testing.assert_allclose(
        MASS_A * np.asarray(a_a) + MASS_B * np.asarray(a_b), 0.0, atol=1e-9 * MASS_A * 400
    )
    np.testing.assert_allclose(
        MASS_A * np.asarray(v_a) + MASS_B * np.asarray(v_b), MASS_A * SPEED, rtol=1e-12
    )
    found = pair.characteristics(name, params_a, params_b, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED)
    assert MASS_A * float(found["delta_v_a"]) + MASS_B * float(found["delta_v_b"]) == pytest.approx(
        0.0, abs=1e-12 * MASS_A * SPEED
    )
    # After contact, both leave at their final velocities: ΔV and the energy balance.
    assert float(found["t_end"]) < T[-1]
    assert float(v_a[-1]) - SPEED == pytest.approx(float(found["delta_v_a"]), rel=1e-9)
    assert float(v_b[-1]) == pytest.approx(float(found["delta_v_b"]), rel=1e-9)
    lost = 0.5 * MASS_A * SPEED**2 - 0.5 * MASS_A * float(v_a[-1]) ** 2 - 0.5 * MASS_B * float(v_b[-1]) ** 2
    assert float(found["dissipated_energy"]) == pytest.approx(lost, rel=1e-9)
    # At the common velocity the gap closes no further: the mutual crush is x_A − x_B there.
    gap = np.asarray(x_a) - np.asarray(x_b)
    assert float(found["mutual_crush"]) == pytest.approx(float(gap.max()), rel=1e-4)
    assert float(found["common_velocity"]) == pytest.approx(MASS_A * SPEED / (MASS_A + MASS_B), rel=1e-12)


# --- against SciPy's integration of the two bodies -------------------------------------------


def _two_bodies(force, t_eval, *, events=()):
    """Integrates m_A ẍ_A = −F, m_B ẍ_B = F from first contact (A at SPEED, B at rest), state
    (x_A, v_A, x_B, v_B, *internal); ``force(t, state)`` returns (F, internal rates)."""

    def rates(t, y):
        f, internal = force(t, y)
        return [y[1], -f / MASS_A, y[3], f / MASS_B, *internal]

    return rates


def _solve(rates, y0, t_end, events):
    return solve_ivp(rates, (0.0, t_end), y0, events=events, rtol=1e-11, atol=1e-12, dense_output=True)


def _sampled(segments, t):
    """(x_A, v_A, x_B, v_B) at ``t`` from integrated segments [(t0, t1, dense)], moving freely
    after the last one and approaching before the first."""
    out = np.empty((4, t.size))
    for i, ti in enumerate(t):
        if ti < 0:
            out[:, i] = (SPEED * ti, SPEED, 0.0, 0.0)
            continue
        for t0, t1, dense in segments:
            if ti <= t1:
                out[:, i] = dense(max(ti, t0))[:4]
                break
        else:
            t1, dense = segments[-1][1], segments[-1][2]
            x_a, v_a, x_b, v_b = dense(t1)[:4]
            out[:, i] = (x_a + v_a * (ti - t1), v_a, x_b + v_b * (ti - t1), v_b)
    return out


def _assert_matches(name, params_a, params_b, oracle):
    (x_a, v_a, _), (x_b, v_b, _) = pair.response(
        name, params_a, params_b, T, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
    )
    for ours, theirs in zip((x_a, v_a, x_b, v_b), oracle):
        np.testing.assert_allclose(np.asarray(ours), theirs, atol=2e-7 * SPEED)


def test_campbell_pair_against_two_springs_integrated():
    params_a, params_b = campbell.Params(k=9.0e5), campbell.Params(k=1.6e6)

    def force(t, y):  # each front's own spring; the deflections share the gap at equal force
        gap = y[0] - y[2]
        deflection_a = params_b.k * gap / (params_a.k + params_b.k)
        return params_a.k * deflection_a, []

    common = lambda t, y: y[1] - y[3]  # noqa: E731 — plastic: contact ends at common velocity
    common.terminal, common.direction = True, -1
    done = _solve(_two_bodies(force, T), [0.0, SPEED, 0.0, 0.0], 1.0, [common])
    _assert_matches("campbell", params_a, params_b, _sampled([(0.0, done.t[-1], done.sol)], T))


@pytest.mark.parametrize("ratio", [1.0, 0.25, 4.0])
def test_kelvin_pair_against_two_spring_dampers_with_their_joint_integrated(ratio):
    # The joint between the fronts is a massless node: k_A u_A + c_A u̇_A = k_B u_B + c_B u̇_B,
    # u_A + u_B = gap; state u_A. B's c/k is ``ratio`` times A's: 1 is the series Kelvin
    # element (3.80–3.85), the others the three-parameter one.
    params_a = kelvin.Params(k=1.1e6, c=1.5e4)
    params_b = kelvin.Params(k=1.8e6, c=1.8e6 * ratio * params_a.c / params_a.k)

    def joint(y):
        gap, gap_rate, u_a = y[0] - y[2], y[1] - y[3], y[4]
        balance = params_b.k * (gap - u_a) + params_b.c * gap_rate - params_a.k * u_a
        u_a_rate = balance / (params_a.c + params_b.c)
        return params_a.k * u_a + params_a.c * u_a_rate, u_a_rate

    def force(t, y):
        f, u_a_rate = joint(y)
        return f, [u_a_rate]

    released = lambda t, y: joint(y)[0] if t > 1e-6 else 1.0  # noqa: E731 — contact ends at F = 0
    released.terminal, released.direction = True, -1
    common = lambda t, y: y[1] - y[3]  # noqa: E731
    done = _solve(_two_bodies(force, T), [0.0, SPEED, 0.0, 0.0, 0.0], 1.0, [released, common])
    _assert_matches("kelvin", params_a, params_b, _sampled([(0.0, done.t[-1], done.sol)], T))
    found = pair.characteristics(
        "kelvin", params_a, params_b, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
    )
    t_end, t_common = done.t_events[0][0], done.t_events[1][0]
    end, at_common = done.sol(t_end), done.sol(t_common)
    assert float(found["t_end"]) == pytest.approx(t_end, rel=1e-7)
    assert float(found["t_common_velocity"]) == pytest.approx(t_common, rel=1e-7)
    assert float(found["mutual_crush"]) == pytest.approx(at_common[0] - at_common[2], rel=1e-7)
    assert float(found["residual_mutual_crush"]) == pytest.approx(end[0] - end[2], rel=1e-6)
    assert float(found["restitution"]) == pytest.approx(-(end[1] - end[3]) / SPEED, rel=1e-6)
    fine = np.linspace(0.0, t_end, 4001)
    forces = np.array([joint(done.sol(ti))[0] for ti in fine])
    assert float(found["peak_accel_a"]) == pytest.approx(-forces.max() / MASS_A, rel=1e-6)


def test_mchenry_pair_against_two_bilinear_fronts_integrated():
    params_a = mchenry.Params(k1=1.0e6, gamma=0.7, beta=1.0, x0=0.12)
    params_b = mchenry.Params(k1=1.5e6, gamma=0.8, beta=1.1, x0=0.08)
    k1 = [params_a.k1, params_b.k1]
    k2 = [params_a.gamma**2 * params_a.k1, params_b.gamma**2 * params_b.k1]

    def loading(t, y):  # each front on its loading slope, at one force
        gap = y[0] - y[2]
        return k1[0] * k1[1] / (k1[0] + k1[1]) * gap, []

    common = lambda t, y: y[1] - y[3]  # noqa: E731
    common.terminal, common.direction = True, -1
    first = _solve(_two_bodies(loading, T), [0.0, SPEED, 0.0, 0.0], 1.0, [common])
    t_x, state = first.t[-1], first.y[:, -1]
    peak = loading(t_x, state)[0]
    residual = sum(
        min(max(beta * (peak / k - x0), 0.0), peak / k)
        for beta, k, x0 in [(params_a.beta, k1[0], params_a.x0), (params_b.beta, k1[1], params_b.x0)]
    )

    def unloading(t, y):  # each front back along its unloading slope to its residual crush
        return max(y[0] - y[2] - residual, 0.0) / (1.0 / k2[0] + 1.0 / k2[1]), []

    released = lambda t, y: y[0] - y[2] - residual  # noqa: E731
    released.terminal, released.direction = True, -1
    second = solve_ivp(
        _two_bodies(unloading, T),
        (t_x, 1.0),
        state,
        events=[released],
        rtol=1e-11,
        atol=1e-12,
        dense_output=True,
    )
    oracle = _sampled([(0.0, t_x, first.sol), (t_x, second.t[-1], second.sol)], T)
    _assert_matches("mchenry", params_a, params_b, oracle)


PULSE_SHAPES = {
    "halfsine": lambda tau, params: np.sin(np.pi * tau),
    "haversine": lambda tau, params: np.sin(np.pi * tau) ** 2,
    "triangular": lambda tau, params: np.where(
        tau <= params.k_peak, tau / params.k_peak, (1.0 - tau) / (1.0 - params.k_peak)
    ),
}


@pytest.mark.parametrize("name", sorted(PULSE_SHAPES))
def test_pulse_pairs_against_each_vehicle_integrating_its_own_pulse(name):
    module = {"halfsine": halfsine, "haversine": haversine, "triangular": triangular}[name]
    params_a = module.barrier_params(v0=SPEED / 2, mass=MASS_A, restitution=0.2)
    params_b = params_a._replace(P=params_a.P * MASS_A / MASS_B)  # action = reaction
    shape = PULSE_SHAPES[name]

    def force(t, y):
        tau = t / params_a.T
        inside = 0.0 <= tau <= 1.0
        return (MASS_A * params_a.P * float(shape(tau, params_a)) if inside else 0.0), []

    done = _solve(_two_bodies(force, T), [0.0, SPEED, 0.0, 0.0], float(params_a.T), [])
    _assert_matches(name, params_a, params_b, _sampled([(0.0, done.t[-1], done.sol)], T))
    found = pair.characteristics(name, params_a, params_b, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED)
    assert float(found["t_end"]) == pytest.approx(float(params_a.T))


@pytest.mark.parametrize("name", sorted(PULSE_SHAPES))
def test_pulses_that_break_momentum_or_disagree_on_duration_are_refused(name):
    module = MODELS[name]
    params_a = module.barrier_params(v0=10.0, mass=MASS_A, restitution=0.2)
    with pytest.raises(ModelError, match="m_a·P_a ≠ m_b·P_b") as raised:
        pair.characteristics(name, params_a, params_a, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED)
    assert raised.value.kind is ModelKind.INCONSISTENT_PAIR
    params_b = params_a._replace(P=params_a.P * MASS_A / MASS_B, T=params_a.T * 1.1)
    with pytest.raises(ModelError, match="T_a ≠ T_b"):
        pair.response(name, params_a, params_b, T, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED)
    # Traced, the check cannot raise: the collision's numbers are NaN instead.
    traced = jax.jit(
        lambda p: pair.characteristics(name, params_a, p, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED)
    )(params_b)
    assert math.isnan(float(traced["delta_v_a"]))


def test_a_pulse_too_weak_to_stop_the_relative_motion_has_no_crush_or_restitution():
    params_a = halfsine.Params(P=50.0, T=0.08)  # ΔV_rel = 2PT/π·(1 + m_A/m_B) ≈ 6.7 m/s < 20 m/s
    params_b = params_a._replace(P=50.0 * MASS_A / MASS_B)
    found = pair.characteristics(
        "halfsine", params_a, params_b, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
    )
    for key in (
        "mutual_crush",
        "residual_mutual_crush",
        "restitution",
        "t_common_velocity",
        "dissipated_energy",
    ):
        assert math.isnan(float(found[key])), key
    assert float(found["delta_v_a"]) < 0 < float(found["delta_v_b"])  # still measured, and signed


# --- Macmillan: the pair of two vehicles' constants (3.144–3.148) ---------------------------


def test_macmillan_identical_constants_at_2v_are_each_the_barrier_pulse_at_v():
    v, mass = 14.0, 1500.0
    found = pair.characteristics(
        "macmillan", MACMILLAN_A, MACMILLAN_A, mass_a=mass, mass_b=mass, closing_speed=2 * v
    )
    barrier = macmillan.from_constants(MACMILLAN_A, v0=v, mass=mass)
    wall = macmillan.characteristics(barrier, v0=v)
    for pair_key, wall_key, factor in AS_INTO_A_WALL:
        assert float(found[pair_key]) == pytest.approx(factor * float(wall[wall_key]), rel=1e-8), pair_key


def test_macmillan_pair_response_carries_the_reconstruction_of_3_148():
    """The time history met by m_c at V_R reaches what (3.144)–(3.148) reconstruct from the two
    vehicles' constants: the mutual residual crush C_A + C_B, the common peak force, the pair's
    restitution and the energy both vehicles dissipate."""
    found = pair.characteristics(
        "macmillan", MACMILLAN_A, MACMILLAN_B, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
    )
    solved = macmillan_pair.from_closing_speed(SPEED, MACMILLAN_A, MACMILLAN_B, mass_a=MASS_A, mass_b=MASS_B)
    dissipated = 0.5 * MASS_A * solved.speed_a**2 * (
        1.0 - solved.eps_a**2
    ) + 0.5 * MASS_B * solved.speed_b**2 * (1.0 - solved.eps_b**2)
    for ours, theirs in [
        (found["residual_mutual_crush"], solved.crush_a + solved.crush_b),
        (-MASS_A * found["peak_accel_a"], solved.peak_force),
        (MASS_B * found["peak_accel_b"], solved.peak_force),
        (found["restitution"], solved.eps_c),
        (found["dissipated_energy"], dissipated),
        (found["delta_v_a"], -(1.0 + solved.eps_c) * SPEED * MASS_B / (MASS_A + MASS_B)),
    ]:
        assert float(ours) == pytest.approx(float(theirs), rel=1e-9)
    # The pulse's duration from K_c T_c² = m_c c_c (3.139 with m_c, K_c).
    pulse = macmillan_pair.pair_pulse(
        MACMILLAN_A, MACMILLAN_B, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
    )
    m_c = MASS_A * MASS_B / (MASS_A + MASS_B)
    constants = macmillan.to_constants(pulse, v0=SPEED, mass=m_c)
    assert float(constants.K) == pytest.approx(float(solved.K_c), rel=1e-12)


def test_macmillan_pair_against_each_vehicle_integrating_the_common_force():
    pulse = macmillan_pair.pair_pulse(
        MACMILLAN_A, MACMILLAN_B, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
    )
    beta, duration, eps = (float(value) for value in pulse)
    m_c = MASS_A * MASS_B / (MASS_A + MASS_B)
    c = (1.0 + eps) * (beta + 1.0) * (beta + 2.0)

    def force(t, y):  # F = m_c·|α̈| of (3.130) at V_R
        tau = t / duration
        return (m_c * c * SPEED / duration * tau * (1.0 - tau) ** beta if 0.0 <= tau <= 1.0 else 0.0), []

    done = _solve(_two_bodies(force, T), [0.0, SPEED, 0.0, 0.0], duration, [])
    _assert_matches("macmillan", MACMILLAN_A, MACMILLAN_B, _sampled([(0.0, done.t[-1], done.sol)], T))


def test_macmillan_pairs_of_mixed_or_different_pulses_are_refused():
    pulse = macmillan.barrier_params(v0=10.0, mass=MASS_A, restitution=0.2)
    with pytest.raises(ModelError, match="not one of each") as raised:
        pair.characteristics(
            "macmillan", MACMILLAN_A, pulse, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
        )
    assert raised.value.kind is ModelKind.INCONSISTENT_PAIR
    with pytest.raises(ModelError, match="eps_a ≠ eps_b"):
        pair.characteristics(
            "macmillan", pulse, pulse._replace(eps=0.3), mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
        )


# --- JAX: jit, vmap, grad --------------------------------------------------------------------


def test_pair_characteristics_vmap_over_closing_speeds_and_match_one_by_one():
    params_a, params_b = campbell.Params(k=9.0e5), campbell.Params(k=1.6e6)
    speeds = jnp.linspace(5.0, 30.0, 6)
    batched = jax.jit(
        jax.vmap(
            lambda v: pair.characteristics(
                "campbell", params_a, params_b, mass_a=MASS_A, mass_b=MASS_B, closing_speed=v
            )
        )
    )(speeds)
    for i, v in enumerate(np.asarray(speeds)):
        one = pair.characteristics(
            "campbell", params_a, params_b, mass_a=MASS_A, mass_b=MASS_B, closing_speed=v
        )
        assert float(batched["mutual_crush"][i]) == pytest.approx(float(one["mutual_crush"]), rel=1e-12)
    # (3.17–3.21): X_c = V_R √(m_c/k_c), linear in the closing speed.
    m_c = MASS_A * MASS_B / (MASS_A + MASS_B)
    k_c = params_a.k * params_b.k / (params_a.k + params_b.k)
    np.testing.assert_allclose(
        np.asarray(batched["mutual_crush"]), np.asarray(speeds) * math.sqrt(m_c / k_c), rtol=1e-12
    )


@pytest.mark.parametrize("name", ["kelvin", "mchenry", "haversine", "macmillan"])
def test_gradients_of_the_pair_match_finite_differences(name):
    params_a, params_b = _unequal_pair(name)

    def quantity(scale):
        scaled = params_a._replace(**{params_a._fields[0]: params_a[0] * scale})
        other = params_b
        if name == "haversine":  # B's pulse follows A's (momentum)
            other = params_b._replace(P=params_b.P * scale)
        found = pair.characteristics(name, scaled, other, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED)
        return found["mutual_crush"] + 10.0 * found["delta_v_a"] / SPEED

    grad = float(jax.grad(quantity)(1.0))
    step = 1e-6
    numeric = (float(quantity(1.0 + step)) - float(quantity(1.0 - step))) / (2 * step)
    assert grad == pytest.approx(numeric, rel=1e-5, abs=1e-9)


def test_the_centre_of_mass_frame_holds_no_momentum():
    params_a, params_b = campbell.Params(k=9.0e5), campbell.Params(k=1.6e6)
    motion = pair.response(
        "campbell", params_a, params_b, T, mass_a=MASS_A, mass_b=MASS_B, closing_speed=SPEED
    )
    (_, v_a, _), (_, v_b, _) = pair.translated(motion, T, -MASS_A * SPEED / (MASS_A + MASS_B))
    np.testing.assert_allclose(MASS_A * np.asarray(v_a) + MASS_B * np.asarray(v_b), 0.0, atol=1e-9)


@pytest.mark.parametrize(
    "masses, speed, kind, fragment",
    [
        ((None, MASS_B), SPEED, ModelKind.MISSING_MASS, "mass_a="),
        ((MASS_A, None), SPEED, ModelKind.MISSING_MASS, "mass_b="),
        ((MASS_A, -1.0), SPEED, ModelKind.NO_SOLUTION, "mass_b"),
        ((MASS_A, MASS_B), 0.0, ModelKind.NO_SOLUTION, "must close on each other"),
        ((MASS_A, MASS_B), math.inf, ModelKind.NO_SOLUTION, "closing_speed"),
    ],
)
def test_a_pair_without_both_masses_or_a_closing_speed_is_refused_on_one_line(masses, speed, kind, fragment):
    params = campbell.Params(k=1.0e6)
    with pytest.raises(ModelError) as raised:
        pair.characteristics(
            "campbell", params, params, mass_a=masses[0], mass_b=masses[1], closing_speed=speed
        )
    assert raised.value.kind is kind and fragment in str(raised.value)
    assert "\n" not in str(raised.value)
