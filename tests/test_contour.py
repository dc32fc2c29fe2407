"""Contour layer: the contour vehicle and its rigid-wall impact (MODELS.md §3.4) against
independent oracles: the undamped half-sine of a linear spring, the bilinear law's restitution,
energy and impulse balances, symmetry, finite differences, matplotlib's point-in-polygon."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from matplotlib.path import Path

from jaxcrash.contour import (
    ContourError,
    energy_error,
    point_in_polygon,
    simulate_barrier,
    stable_time_step,
    vehicle_from_dimensions,
    vehicle_from_polygon,
)
from jaxcrash.contour.vehicle import CORNER, FRONT, REAR, SIDE, WHEEL, mirrored
from jaxcrash.models import campbell

MASS = 1500.0
SPEED = 10.0
K_NODE = 4.0e5  # N/m per node on the flat front

# 28 nodes on a 4.0 × 1.6 m sharp rectangle: spacing 0.4 m, so the flat front carries exactly five
# nodes (3 front + 2 corner) and the nearest side nodes sit 0.4 m behind it, beyond the crush.
FLAT = {"length": 4.0, "width": 1.6, "mass": MASS, "n_nodes": 28, "corner_radius": 0.0}


def flat_vehicle(unloading=1.0):
    return vehicle_from_dimensions(
        **FLAT, stiffness={"front": (K_NODE, 2e5), "corner": (K_NODE, 2e5)}, unloading=unloading
    )


def front_plane(vehicle):
    nodes = np.asarray(vehicle.nodes)
    return np.isclose(nodes[:, 0], nodes[:, 0].max())


def front_stiffness(vehicle):
    return float(np.sum(np.asarray(vehicle.k_long)[front_plane(vehicle)]))


def rounded_vehicle(unloading=0.49):
    return vehicle_from_dimensions(
        4.5, 1.8, mass=MASS, corner_radius=0.3, n_nodes=50, unloading=unloading, axles=(0.9, 3.6)
    )


def contact_duration(run):
    return float(np.sum(np.asarray(run.in_contact)) * (run.time[1] - run.time[0]))


# --------------------------------------------------------------------------- the vehicle


def test_rounded_rectangle_contour():
    vehicle = rounded_vehicle()
    nodes = np.asarray(vehicle.nodes)
    assert nodes.shape == (50, 2)
    x, y = nodes.T
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # counter-clockwise
    np.testing.assert_allclose(x.max(), 2.25)
    np.testing.assert_allclose(np.abs(y).max(), 0.9)
    # Even spacing along the perimeter: chords are the arc step, shorter only across the arcs.
    step = (2 * (4.5 - 0.6) + 2 * (1.8 - 0.6) + 2 * np.pi * 0.3) / 50
    chords = np.linalg.norm(np.roll(nodes, -1, axis=0) - nodes, axis=1)
    assert np.all(chords <= step + 1e-12) and np.all(chords > 0.9 * step)
    # Mirror-symmetric node set, and classes from position.
    mirror = nodes * [1, -1]
    assert np.max(np.min(np.linalg.norm(mirror[:, None] - nodes[None], axis=-1), axis=1)) < 1e-12
    classes = np.asarray(vehicle.node_class)
    assert set(classes) == {FRONT, SIDE, REAR, CORNER, WHEEL}
    np.testing.assert_allclose(x[classes == FRONT], 2.25)
    np.testing.assert_allclose(x[classes == REAR], -2.25)
    np.testing.assert_allclose(np.abs(y[(classes == SIDE) | (classes == WHEEL)]), 0.9)
    np.testing.assert_allclose(vehicle.yaw_inertia, MASS * (4.5**2 + 1.8**2) / 12)


def test_front_stiffness_is_split_evenly():
    vehicle = vehicle_from_dimensions(**FLAT, front_stiffness=9.0e5)
    classes = np.asarray(vehicle.node_class)
    np.testing.assert_allclose(np.asarray(vehicle.k_long)[classes == FRONT], 9.0e5 / np.sum(classes == FRONT))
    np.testing.assert_allclose(np.sum(np.asarray(vehicle.k_long)[classes == FRONT]), 9.0e5)


def test_polygon_vehicle_orientation_and_cg():
    square = np.array([[0.0, 0.0], [0.0, 2.0], [4.0, 2.0], [4.0, 0.0]])  # clockwise
    vehicle = vehicle_from_polygon(square, mass=1000.0)
    nodes = np.asarray(vehicle.nodes)
    np.testing.assert_allclose(nodes.mean(axis=0), 0.0, atol=1e-12)
    x, y = nodes.T
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
    assert set(np.asarray(vehicle.node_class)) == {CORNER}


def test_point_in_polygon_matches_matplotlib():
    rng = np.random.default_rng(5)
    angles = np.linspace(0, 2 * np.pi, 23, endpoint=False)
    radii = np.where(np.arange(23) % 2 == 0, 2.0, 0.8) * (1 + 0.2 * rng.random(23))
    star = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
    car = np.asarray(rounded_vehicle().nodes)
    for polygon in (star, car):
        points = rng.uniform(-2.5, 2.5, size=(4000, 2))
        expected = Path(polygon).contains_points(points)
        got = np.asarray(point_in_polygon(points, polygon))
        assert np.mean(got == expected) == 1.0
    # Batched under jit, and a single point.
    assert jax.jit(point_in_polygon)(jnp.zeros((3, 7, 2)), star).shape == (3, 7)
    assert bool(point_in_polygon(jnp.array([0.0, 0.0]), star))


# --------------------------------------------------------------------------- the barrier oracles


def test_full_width_frontal_elastic_is_the_campbell_half_sine():
    """Elastic linear springs, flat front: a(t) = −Vω sin ωt on 0 ≤ t ≤ π/ω, ΔV = −2V."""
    vehicle = flat_vehicle()
    k = front_stiffness(vehicle)
    assert np.sum(front_plane(vehicle)) == 5
    omega = np.sqrt(k / MASS)
    assert SPEED / omega < 0.4  # only the front plane ever touches the wall
    run = simulate_barrier(vehicle, speed=SPEED, dt=1e-4, steps=1200)
    t, a = np.asarray(run.time), np.asarray(run.acceleration[:, 0])
    peak = SPEED * omega
    np.testing.assert_allclose(-a.min(), peak, rtol=1e-4)
    np.testing.assert_allclose(contact_duration(run), np.pi / omega, rtol=2e-3)
    np.testing.assert_allclose(run.delta_v, [-2 * SPEED, 0.0], atol=1e-5 * SPEED)
    in_pulse = t <= np.pi / omega
    assert np.max(np.abs(a[in_pulse] + peak * np.sin(omega * t[in_pulse]))) < 1e-4 * peak
    # Campbell's model (plastic, ε = 0) is the same spring up to the dynamic crush t_X = π/(2ω).
    loading = t <= 0.5 * np.pi / omega
    x_c, _v_c, a_c = campbell.response(campbell.Params(k=k), t[loading], v0=SPEED, mass=MASS)
    crush = np.asarray(run.position[:, 0] - run.position[0, 0])[loading]
    assert np.max(np.abs(a[loading] - np.asarray(a_c))) < 1e-4 * peak
    assert np.max(np.abs(crush - np.asarray(x_c))) < 1e-3 * SPEED / omega
    np.testing.assert_allclose(
        run.max_deflection[front_plane(vehicle)],
        campbell.characteristics(campbell.Params(k=k), v0=SPEED, mass=MASS)["dynamic_crush"],
        rtol=1e-4,
    )
    np.testing.assert_allclose(run.residual_crush, 0.0, atol=1e-12)
    assert not np.any(np.asarray(run.max_deflection)[~front_plane(vehicle)])
    np.testing.assert_allclose(run.yaw_rate, 0.0, atol=1e-12)  # symmetric frontal: no yaw


@pytest.mark.parametrize("unloading", [0.49, 0.25])
def test_bilinear_unloading_restitution(unloading):
    """Load along k to X = V/ω, unload along k/u to C = (1 − u)X: Er/Ea = u, so ε = √u, the
    unloading lasts π/(2ω/√u), and the dissipated energy is (1 − u)·½mV²."""
    vehicle = flat_vehicle(unloading)
    omega = np.sqrt(front_stiffness(vehicle) / MASS)
    run = simulate_barrier(vehicle, speed=SPEED, dt=1e-4, steps=1200)
    epsilon = -float(run.velocity[-1, 0]) / SPEED
    np.testing.assert_allclose(epsilon, np.sqrt(unloading), rtol=1e-4)
    np.testing.assert_allclose(run.delta_v[0], -SPEED * (1 + np.sqrt(unloading)), rtol=1e-3)
    np.testing.assert_allclose(
        contact_duration(run), 0.5 * np.pi / omega * (1 + np.sqrt(unloading)), rtol=3e-3
    )
    crush = SPEED / omega
    np.testing.assert_allclose(run.max_deflection[front_plane(vehicle)], crush, rtol=1e-4)
    np.testing.assert_allclose(run.residual_crush[front_plane(vehicle)], (1 - unloading) * crush, rtol=1e-4)
    np.testing.assert_allclose(run.dissipated_energy[-1], (1 - unloading) * 0.5 * MASS * SPEED**2, rtol=1e-4)
    assert float(run.stored_energy[-1]) == 0.0 and bool(run.separated[-1])


def test_energy_balance_and_impulse():
    """kinetic + stored + dissipated = ½mV² at every sample (to O(Δt²)); ∫F dt = mΔV, ∫M dt = IΔω."""
    vehicle = rounded_vehicle()
    ke0 = 0.5 * MASS * SPEED**2
    errors = []
    for dt in (2e-4, 1e-4):
        run = simulate_barrier(
            vehicle, speed=SPEED, dt=dt, steps=int(0.2 / dt), heading=0.35, initial_gap=0.05
        )
        errors.append(float(np.max(np.abs(energy_error(run)))) / ke0)
        assert float(run.dissipated_energy[-1]) > 0.1 * ke0 and abs(float(run.delta_omega)) > 0.1
        impulse = np.trapezoid(np.asarray(run.contact_force), dx=dt, axis=0)
        np.testing.assert_allclose(impulse, MASS * np.asarray(run.delta_v), rtol=1e-10, atol=1e-9)
        angular = np.trapezoid(np.asarray(run.yaw_acceleration) * float(vehicle.yaw_inertia), dx=dt)
        np.testing.assert_allclose(angular, float(vehicle.yaw_inertia * run.delta_omega), rtol=1e-10)
    assert errors[0] < 1e-5 and errors[1] < 0.4 * errors[0]


def test_convergence_as_dt_halves():
    vehicle = flat_vehicle(0.49)
    omega = np.sqrt(front_stiffness(vehicle) / MASS)
    peak_err, eps_err, energy_err = [], [], []
    for dt in (8e-4, 4e-4, 2e-4):
        run = simulate_barrier(vehicle, speed=SPEED, dt=dt, steps=int(0.12 / dt))
        peak_err.append(abs(-float(run.acceleration[:, 0].min()) / (SPEED * omega) - 1))
        eps_err.append(abs(-float(run.velocity[-1, 0]) / SPEED - 0.7))
        energy_err.append(float(np.max(np.abs(energy_error(run)))))
    assert peak_err[2] < peak_err[0] and eps_err[2] < eps_err[1] < eps_err[0]
    assert energy_err[2] < energy_err[1] < energy_err[0]


def test_mirror_symmetry():
    """y → −y: the same x-motion, opposite y-motion and yaw (symmetric car at ±ψ, and a lopsided
    polygon against its mirror image)."""
    lopsided = vehicle_from_polygon(
        [[2.2, 0.9], [-2.0, 0.8], [-2.1, -0.9], [1.6, -0.85], [2.3, -0.2]], mass=MASS, unloading=0.5
    )
    for vehicle, other, heading in (
        (rounded_vehicle(), rounded_vehicle(), 0.3),
        (lopsided, mirrored(lopsided), 0.1),
    ):
        a = simulate_barrier(vehicle, speed=SPEED, dt=1e-4, steps=1000, heading=heading)
        b = simulate_barrier(other, speed=SPEED, dt=1e-4, steps=1000, heading=-heading)
        assert float(jnp.max(jnp.abs(a.yaw_rate))) > 0.1
        np.testing.assert_allclose(a.position[:, 0], b.position[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.position[:, 1], -b.position[:, 1], atol=1e-9)
        np.testing.assert_allclose(a.yaw_rate, -b.yaw_rate, atol=1e-9)
        np.testing.assert_allclose(a.delta_v * np.array([1, -1]), b.delta_v, atol=1e-9)


# --------------------------------------------------------------------------- jit, grad, vmap


def test_gradients_agree_with_finite_differences():
    base = rounded_vehicle()
    front = np.asarray(base.node_class) == FRONT

    def delta_vx(front_scale, speed):
        vehicle = base._replace(k_long=jnp.where(front, front_scale, 1.0) * base.k_long)
        return simulate_barrier(vehicle, speed=speed, dt=2e-4, steps=800, heading=0.3).delta_v[0]

    args = (1.3, SPEED)
    grads = jax.grad(delta_vx, argnums=(0, 1))(*args)
    for i, h in ((0, 1e-5), (1, 1e-5)):
        up = list(args)
        down = list(args)
        up[i] += h
        down[i] -= h
        fd = (delta_vx(*up) - delta_vx(*down)) / (2 * h)
        np.testing.assert_allclose(grads[i], fd, rtol=2e-3, atol=1e-6 * SPEED)
    assert abs(float(grads[0])) > 1e-2 and abs(float(grads[1])) > 1e-2  # not a trivial zero

    # Peak wall force of the flat front, F = V√(k m): ∂F/∂s = F/(2s) for k → s·k.
    flat = flat_vehicle()

    def peak_force(scale, speed):
        vehicle = flat._replace(k_long=scale * flat.k_long)
        return jnp.max(-simulate_barrier(vehicle, speed=speed, dt=1e-4, steps=1200).contact_force[:, 0])

    grad_s, grad_v = jax.grad(peak_force, argnums=(0, 1))(1.0, SPEED)
    peak = SPEED * np.sqrt(front_stiffness(flat) * MASS)
    np.testing.assert_allclose(grad_s, peak / 2, rtol=2e-3)
    np.testing.assert_allclose(grad_v, peak / SPEED, rtol=2e-3)
    fd = (peak_force(1.0 + 1e-5, SPEED) - peak_force(1.0 - 1e-5, SPEED)) / 2e-5
    np.testing.assert_allclose(grad_s, fd, rtol=1e-5)


def test_vmap_over_256_speeds_matches_a_loop():
    vehicle = rounded_vehicle()
    speeds = jnp.linspace(5.0, 20.0, 256)
    run = lambda v: simulate_barrier(vehicle, speed=v, dt=2e-4, steps=600, heading=0.2)
    batch = jax.jit(jax.vmap(lambda v: (run(v).delta_v, run(v).delta_omega)))(speeds)
    for i in (0, 77, 255):
        single = run(speeds[i])
        np.testing.assert_allclose(batch[0][i], single.delta_v, rtol=1e-10)
        np.testing.assert_allclose(batch[1][i], single.delta_omega, rtol=1e-10, atol=1e-12)


def test_float32_follows_the_inputs():
    vehicle = jax.tree_util.tree_map(
        lambda a: a.astype(jnp.float32) if a.dtype == jnp.float64 else a, flat_vehicle(0.49)
    )
    run = simulate_barrier(vehicle, speed=jnp.float32(SPEED), dt=jnp.float32(1e-4), steps=1200)
    assert run.velocity.dtype == jnp.float32
    np.testing.assert_allclose(-float(run.velocity[-1, 0]) / SPEED, 0.7, rtol=5e-3)


# --------------------------------------------------------------------------- bad input


def test_bad_input():
    bowtie = [[0, 0], [2, 1], [2, 0], [0, 1]]
    with pytest.raises(ContourError, match="not a simple polygon"):
        vehicle_from_polygon(bowtie, mass=MASS)
    with pytest.raises(ContourError, match="at least 4 points"):
        vehicle_from_polygon([[0, 0], [1, 0]], mass=MASS)
    with pytest.raises(ContourError, match="n_nodes = 2 is too few"):
        vehicle_from_dimensions(4.0, 1.6, mass=MASS, n_nodes=2)
    with pytest.raises(ContourError, match="mass"):
        vehicle_from_dimensions(4.0, 1.6, mass=0.0)
    with pytest.raises(ContourError, match="yaw_inertia"):
        vehicle_from_dimensions(4.0, 1.6, mass=MASS, yaw_inertia=-1.0)
    with pytest.raises(ContourError, match="k_long"):
        vehicle_from_dimensions(4.0, 1.6, mass=MASS, stiffness={"side": (0.0, 1e4)})
    with pytest.raises(ContourError, match="k_trans"):
        vehicle_from_dimensions(4.0, 1.6, mass=MASS, stiffness={"rear": (1e4, -1.0)})
    for bad in (0.0, 1.5):
        with pytest.raises(ContourError, match=r"unloading ratios must lie in \(0, 1\]"):
            vehicle_from_dimensions(4.0, 1.6, mass=MASS, unloading=bad)
    vehicle = flat_vehicle()
    bound = float(stable_time_step(vehicle))
    with pytest.raises(ContourError, match=f"stability bound 2/ω_max = {bound:.3g} s"):
        simulate_barrier(vehicle, speed=SPEED, dt=1.01 * bound, steps=10)
    simulate_barrier(vehicle, speed=SPEED, dt=0.99 * bound, steps=10)
    for speed in (0.0, -3.0):
        with pytest.raises(ContourError, match="speed must be positive"):
            simulate_barrier(vehicle, speed=speed, dt=1e-4, steps=10)
    with pytest.raises(ContourError, match="overlaps the wall"):
        simulate_barrier(vehicle, speed=SPEED, dt=1e-4, steps=10, initial_gap=-0.01)
    assert issubclass(ContourError, ValueError)
