"""Contour layer: tyre–road forces (MODELS.md §3.4, the F_b, h_b of eq. 3.161) against independent
oracles: Coulomb sliding friction (μ m g against the sliding direction), the friction circle
|F| ≤ μN, the lever rule of static axle loads, rigid-body kinematics (the power −F·v − Mω), a
per-wheel NumPy reference for the locked-wheel limit, finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxcrash.contour.tyres import (
    Tyres,
    contact_velocities,
    friction_circle_force,
    no_tyres,
    tyre_forces,
    tyres_at_axles,
    validate_tyres,
)
from jaxcrash.contour.vehicle import ContourError

MASS = 1500.0
MU = 0.8
G = 9.80665
CG = 1.8  # m behind the front
AXLES = (0.9, 3.6)  # front and rear axle behind the front: a = 0.9 m, b = 1.8 m
TRACK = 1.5
WEIGHT = MASS * G


def car(braking=0.0, mu=MU):
    return tyres_at_axles(mass=MASS, cg_from_front=CG, axles=AXLES, track=TRACK, mu=mu, braking=braking)


def unit(angle):
    return np.array([np.cos(angle), np.sin(angle)])


# --------------------------------------------------------------------------- construction


def test_lever_rule_loads():
    tyres = car()
    x, y = np.asarray(tyres.wheels).T
    load = np.asarray(tyres.normal_load)
    np.testing.assert_allclose(x, [0.9, 0.9, -1.8, -1.8])
    np.testing.assert_allclose(y, [0.75, -0.75, 0.75, -0.75])
    np.testing.assert_allclose(load.sum(), WEIGHT, rtol=1e-14)
    # Equilibrium of the rigid car on its wheels: no pitching moment about the CG.
    np.testing.assert_allclose(np.sum(load * x), 0.0, atol=1e-9 * WEIGHT)
    # Front axle carries m g b/(a + b) = 2/3 of the weight, split evenly left/right.
    np.testing.assert_allclose(load, WEIGHT * np.array([1 / 3, 1 / 3, 1 / 6, 1 / 6]), rtol=1e-14)
    np.testing.assert_allclose(tyres.mu, MU)
    np.testing.assert_allclose(tyres.braking, 0.0)


def test_per_wheel_mu_and_braking():
    tyres = car(braking=[1.0, 1.0, 0.0, 0.0], mu=np.array([0.9, 0.8, 0.7, 0.6]))
    np.testing.assert_allclose(tyres.braking, [1, 1, 0, 0])
    np.testing.assert_allclose(tyres.mu, [0.9, 0.8, 0.7, 0.6])


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(mass=0.0), "mass must be positive"),
        (dict(mass=np.nan), "mass must be positive"),
        (dict(track=-1.5), "track must be positive"),
        (dict(cg_from_front=0.5), "must lie strictly between the axles"),
        (dict(cg_from_front=3.6), "must lie strictly between the axles"),
        (dict(axles=(3.6, 0.9)), "must lie strictly between the axles"),
        (dict(axles=(0.9, 2.0, 3.6)), "axles must be"),
        (dict(mu=-0.1), "mu must be finite and >= 0"),
        (dict(mu=[0.8, 0.8]), "mu must be a scalar or one value per wheel"),
        (dict(braking=1.5), r"braking shares must lie in \[0, 1\]"),
        (dict(braking=[0.0, 0.0, 0.0, -0.2]), r"braking shares must lie in \[0, 1\]"),
        (dict(g=0.0), "g must be positive"),
    ],
)
def test_validation(change, message):
    args = dict(mass=MASS, cg_from_front=CG, axles=AXLES, track=TRACK) | change
    with pytest.raises(ContourError, match=message) as info:
        tyres_at_axles(**args)
    assert "\n" not in str(info.value)


def test_hand_made_tyres_and_slip_speed_are_checked():
    good = car()
    with pytest.raises(ContourError, match=r"normal_load needs one value per wheel \(4\)"):
        tyre_forces(good._replace(normal_load=jnp.ones(3)), jnp.zeros(2), 0.0, 0.0)
    with pytest.raises(ContourError, match=r"wheels must have shape \(w, 2\)"):
        validate_tyres(good._replace(wheels=jnp.zeros(4)))
    with pytest.raises(ContourError, match="normal loads must be finite and >= 0"):
        validate_tyres(good._replace(normal_load=-good.normal_load))
    with pytest.raises(ContourError, match="slip_speed must be positive"):
        tyre_forces(good, jnp.zeros(2), 0.0, 0.0, slip_speed=0.0)


def test_no_tyres():
    empty = no_tyres()
    assert jax.tree_util.tree_structure(empty) == jax.tree_util.tree_structure(car())
    assert [a.shape for a in empty] == [a.shape for a in car()]
    force, moment, power = tyre_forces(empty, jnp.array([12.0, -3.0]), 0.7, 0.4)
    assert np.all(np.asarray(force) == 0) and float(moment) == 0 and float(power) == 0
    grads = jax.grad(lambda v: tyre_forces(empty, v, 0.0, 0.0)[0][0])(jnp.zeros(2))
    assert np.all(np.isfinite(np.asarray(grads)))
    assert no_tyres(jnp.float32).mu.dtype == jnp.float32


# --------------------------------------------------------------------------- Coulomb limits


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.5])
def test_locked_wheels_sliding_straight_decelerate_at_mu_g(heading):
    speed = 15.0
    force, moment, power = tyre_forces(car(braking=1.0), speed * unit(heading), 0.0, heading)
    # |F| = μN·v/√(v² + v_s²) at each wheel: μ m g to O(v_s²/v²).
    np.testing.assert_allclose(force, -MU * WEIGHT * unit(heading), rtol=1e-5, atol=1e-5 * WEIGHT)
    np.testing.assert_allclose(-force @ unit(heading) / MASS, MU * G, rtol=1e-5)
    np.testing.assert_allclose(moment, 0.0, atol=1e-6 * WEIGHT)  # left/right symmetric
    np.testing.assert_allclose(power, MU * WEIGHT * speed, rtol=1e-5)


@pytest.mark.parametrize("slide", [0.3, 1.2, 2.0, -2.9])
def test_locked_wheels_are_coulomb_friction_in_any_direction(slide):
    """b = 1, no yaw: every wheel slides at the CG velocity, so F = −μ m g v̂ whatever the heading."""
    heading = 0.4
    velocity = 8.0 * unit(heading + slide)
    force, _, _ = tyre_forces(car(braking=1.0), velocity, 0.0, heading, slip_speed=1e-4)
    np.testing.assert_allclose(force, -MU * WEIGHT * unit(heading + slide), rtol=1e-6, atol=1e-6 * WEIGHT)


def test_partial_braking_straight_decelerates_at_the_braked_share():
    force, _, _ = tyre_forces(car(braking=0.25), [20.0, 0.0], 0.0, 0.0, slip_speed=1e-4)
    np.testing.assert_allclose(force, [-0.25 * MU * WEIGHT, 0.0], rtol=1e-7, atol=1e-9)


def test_free_rolling_straight_has_no_force():
    heading = 1.1
    force, moment, power = tyre_forces(car(braking=0.0), 25.0 * unit(heading), 0.0, heading)
    np.testing.assert_allclose(force, 0.0, atol=1e-9 * WEIGHT)
    np.testing.assert_allclose([moment, power], 0.0, atol=1e-9 * WEIGHT)


@pytest.mark.parametrize("braking", [0.0, 0.5, 1.0])
def test_sliding_sideways_feels_mu_m_g(braking):
    """Any braked share: a car sliding broadside feels the whole friction circle sideways."""
    heading = -0.3
    side = unit(heading + np.pi / 2)
    force, moment, _ = tyre_forces(car(braking=braking), 10.0 * side, 0.0, heading)
    np.testing.assert_allclose(force, -MU * WEIGHT * side, rtol=1e-4, atol=1e-4 * WEIGHT)
    # Lateral loads ∝ the axle loads, which balance about the CG: no yaw moment.
    np.testing.assert_allclose(moment, 0.0, atol=1e-4 * WEIGHT)


def test_at_rest_no_force():
    force, moment, power = tyre_forces(car(braking=0.6), jnp.zeros(2), 0.0, 0.2)
    assert np.all(np.asarray(force) == 0) and float(moment) == 0 and float(power) == 0


# --------------------------------------------------------------------------- the circle and the power


@settings(max_examples=60, deadline=None)
@given(
    ux=st.floats(-40, 40),
    uy=st.floats(-40, 40),
    capacity=st.one_of(st.just(0.0), st.floats(1.0, 1e4)),
    braking=st.one_of(st.just(1.0), st.floats(0, 1)),
    slip_speed=st.floats(1e-4, 1.0),
)
def test_friction_circle(ux, uy, capacity, braking, slip_speed):
    u = np.array([ux, uy])
    f = np.asarray(friction_circle_force(u, capacity, braking, slip_speed))
    assert np.linalg.norm(f) <= capacity * (1 + 1e-12) + 1e-12
    assert f @ u <= 1e-12 * capacity  # the force opposes the slip: it never does work
    if capacity > 0.0 and (abs(uy) > 1e3 * slip_speed or (braking == 1.0 and abs(ux) > 1e3 * slip_speed)):
        # sliding sideways, or a locked wheel sliding: on the circle
        np.testing.assert_allclose(np.linalg.norm(f), capacity, rtol=1e-3)


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    velocity = rng.uniform(-20, 20, (n, 2))
    yaw_rate = rng.uniform(-5, 5, n)
    heading = rng.uniform(-np.pi, np.pi, n)
    braking = rng.uniform(0, 1, (n, 4))
    return velocity, yaw_rate, heading, braking


def reference_kinematics(tyres, velocity, yaw_rate, heading):
    """Contact-point velocities from the global rigid-body field v + ω ẑ × (R r), rotated back."""
    c, s = np.cos(heading), np.sin(heading)
    rot = np.array([[c, -s], [s, c]])
    arms = np.asarray(tyres.wheels) @ rot.T
    u_global = velocity + yaw_rate * np.stack([-arms[:, 1], arms[:, 0]], axis=1)
    return u_global @ rot, arms, rot


def test_wheel_forces_on_the_circle_and_power_balance():
    velocity, yaw_rate, heading, braking = random_states(64)
    for i in range(0, 64, 8):  # a few states, each checked wheel by wheel
        tyres = car(braking=braking[i])
        u_ref, arms, rot = reference_kinematics(tyres, velocity[i], yaw_rate[i], heading[i])
        u = np.asarray(contact_velocities(tyres, velocity[i], yaw_rate[i], heading[i]))
        np.testing.assert_allclose(u, u_ref, rtol=1e-12, atol=1e-12)
        capacity = np.asarray(tyres.mu * tyres.normal_load)
        f = np.asarray(friction_circle_force(u, capacity, tyres.braking))
        assert np.all(np.linalg.norm(f, axis=1) <= capacity * (1 + 1e-12))
        force, moment, power = tyre_forces(tyres, velocity[i], yaw_rate[i], heading[i])
        f_global = f @ rot.T
        np.testing.assert_allclose(force, f_global.sum(0), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(
            moment, np.sum(arms[:, 0] * f_global[:, 1] - arms[:, 1] * f_global[:, 0]), rtol=1e-10, atol=1e-8
        )
        np.testing.assert_allclose(power, -np.sum(f * u), rtol=1e-12)
        assert power >= 0
        # Rigid-body kinematics: the power of the road's loads on the body is F·v + M·ω.
        np.testing.assert_allclose(
            power, -(np.asarray(force) @ velocity[i] + moment * yaw_rate[i]), rtol=1e-10
        )


def test_vmap_256_states_against_locked_wheel_coulomb_reference():
    """b = 1 and a tiny v_s: each wheel is Coulomb friction −μN·u/|u| at its own contact velocity."""
    velocity, yaw_rate, heading, _ = random_states(256, seed=1)
    tyres = car(braking=1.0)
    run = jax.jit(jax.vmap(lambda v, w, t: tyre_forces(tyres, v, w, t, slip_speed=1e-6)))
    force, moment, power = (np.asarray(a) for a in run(velocity, yaw_rate, heading))
    assert force.shape == (256, 2) and moment.shape == (256,) and power.shape == (256,)
    capacity = np.asarray(tyres.mu * tyres.normal_load)
    for i in range(256):
        u, arms, rot = reference_kinematics(tyres, velocity[i], yaw_rate[i], heading[i])
        f = -capacity[:, None] * u / np.linalg.norm(u, axis=1, keepdims=True)
        f_global = f @ rot.T
        np.testing.assert_allclose(force[i], f_global.sum(0), rtol=1e-6, atol=1e-6 * WEIGHT)
        np.testing.assert_allclose(
            moment[i], np.sum(arms[:, 0] * f_global[:, 1] - arms[:, 1] * f_global[:, 0]), atol=1e-6 * WEIGHT
        )
        np.testing.assert_allclose(power[i], -np.sum(f * u), rtol=1e-6)
    assert np.all(power >= 0)
    # vmapped = one at a time
    for i in (0, 77, 255):
        single = tyre_forces(tyres, velocity[i], yaw_rate[i], heading[i], slip_speed=1e-6)
        np.testing.assert_allclose(force[i], single[0], rtol=1e-12, atol=1e-9)


# --------------------------------------------------------------------------- gradients and dtype


def test_gradients_finite_at_rest():
    @jax.jit
    def jacobians(braking):
        def loads(v, w):
            force, moment, power = tyre_forces(car(braking=braking), v, w, 0.3)
            return jnp.concatenate([force, jnp.stack([moment, power])])

        return jax.jacfwd(loads, argnums=(0, 1))(jnp.zeros(2), 0.0), jax.jacrev(loads, argnums=(0, 1))(
            jnp.zeros(2), 0.0
        )

    for braking in (0.0, 0.5, 1.0):
        (fwd_v, fwd_w), (rev_v, rev_w) = jacobians(braking)
        for jac in (fwd_v, fwd_w, rev_v, rev_w):
            assert np.all(np.isfinite(np.asarray(jac)))
        np.testing.assert_allclose(fwd_v, rev_v, rtol=1e-12, atol=1e-9)
        # A vehicle at rest creeping along: viscous-like, force ∝ −v (the force Jacobian is
        # negative semi-definite), and the power is quadratic in v (zero gradient).
        jac = np.asarray(fwd_v[:2])
        assert np.all(np.linalg.eigvalsh(0.5 * (jac + jac.T)) <= 1e-9)
        np.testing.assert_allclose(fwd_v[3], 0.0, atol=1e-9)


def test_gradients_match_finite_differences():
    state = (jnp.array([6.0, -2.5]), 0.8, 0.35)
    params = dict(mu=jnp.array([0.9, 0.8, 0.7, 0.75]), braking=jnp.array([0.2, 0.9, 0.05, 0.6]))

    @jax.jit
    def loads(velocity, yaw_rate, heading, mu, braking):
        tyres = car(braking=braking, mu=mu)
        force, moment, power = tyre_forces(tyres, velocity, yaw_rate, heading, slip_speed=0.3)
        return jnp.concatenate([force, jnp.stack([moment, power])])

    args = (*state, params["mu"], params["braking"])
    jacobians = jax.jacrev(loads, argnums=range(5))(*args)
    for k, jac in enumerate(jacobians):
        x0 = np.asarray(args[k], dtype=float)
        jac = np.asarray(jac).reshape(4, x0.size)
        for j in range(x0.size):
            h = 1e-6
            step = np.zeros(x0.size)
            step[j] = h
            plus = list(args)
            minus = list(args)
            plus[k] = jnp.asarray((x0.ravel() + step).reshape(x0.shape))
            minus[k] = jnp.asarray((x0.ravel() - step).reshape(x0.shape))
            fd = (np.asarray(loads(*plus)) - np.asarray(loads(*minus))) / (2 * h)
            np.testing.assert_allclose(jac[:, j], fd, rtol=1e-6, atol=1e-6 * WEIGHT)


def test_float32_follows_inputs():
    tyres = jax.tree_util.tree_map(lambda a: a.astype(jnp.float32), car(braking=0.5))
    out = tyre_forces(tyres, jnp.array([5.0, 1.0], jnp.float32), 0.2, 0.1)
    assert all(a.dtype == jnp.float32 for a in out)
    np.testing.assert_allclose(
        out[0], tyre_forces(car(braking=0.5), jnp.array([5.0, 1.0]), 0.2, 0.1)[0], rtol=1e-5
    )
    assert (
        tyres_at_axles(
            mass=np.float32(MASS), cg_from_front=CG, axles=np.array(AXLES, np.float32), track=TRACK
        ).mu.dtype
        == jnp.float32
    )


def test_differentiable_construction_under_jit():
    """Stopping force of a locked car as a function of μ: d|F|/dμ = m g (traced μ skips checks)."""

    def stopping(mu):
        tyres = tyres_at_axles(mass=MASS, cg_from_front=CG, axles=AXLES, track=TRACK, mu=mu, braking=1.0)
        return -tyre_forces(tyres, jnp.array([30.0, 0.0]), 0.0, 0.0, slip_speed=1e-4)[0][0]

    np.testing.assert_allclose(jax.jit(jax.grad(stopping))(0.7), WEIGHT, rtol=1e-8)


def test_hand_made_single_wheel():
    wheel = Tyres(
        wheels=jnp.array([[1.0, 0.5]]),
        normal_load=jnp.array([3000.0]),
        mu=jnp.array([0.5]),
        braking=jnp.array([1.0]),
    )
    validate_tyres(wheel)
    # A spinning car at rest: the wheel at r slides at ω ẑ × r, friction opposes it.
    force, moment, power = tyre_forces(wheel, jnp.zeros(2), 2.0, 0.0, slip_speed=1e-6)
    direction = np.array([-0.5, 1.0]) / np.hypot(0.5, 1.0)
    np.testing.assert_allclose(force, -1500.0 * direction, rtol=1e-9)
    np.testing.assert_allclose(moment, -1500.0 * np.hypot(0.5, 1.0), rtol=1e-9)
    np.testing.assert_allclose(power, 1500.0 * np.hypot(0.5, 1.0) * 2.0, rtol=1e-9)
