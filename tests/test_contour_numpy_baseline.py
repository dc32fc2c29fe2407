"""The NumPy baseline of the contour benchmark (benchmarks/contour_numpy.py) is the same step as
``jaxcrash.contour.collision.simulate``: in float64 they agree to ~1e-9 on ΔV, Δω and the whole
velocity and contact-force histories, on a head-on impact of identical cars, an oblique offset
impact with contact friction and tyres, and a side impact. This keeps the benchmark's speed-up
honest (it is measured against the same algorithm), and catches a change of the JAX step that
the baseline has not followed."""

import importlib.util
from pathlib import Path

import jax
import numpy as np
import pytest

from jaxcrash.contour import (
    body,
    collision,
    scenario,
    simulate,
    tyres,
    tyres_at_axles,
    vehicle_from_dimensions,
)

# Loaded from its file, so that benchmarks/ (models.py, fit.py, contour.py) stays off sys.path.
_SPEC = importlib.util.spec_from_file_location(
    "contour_numpy", Path(__file__).resolve().parents[1] / "benchmarks" / "contour_numpy.py"
)
contour_numpy = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(contour_numpy)

LENGTH, WIDTH, MASS = 4.5, 1.8, 1500.0
AXLES = (0.9, 3.6)
DT, STEPS = 2e-4, 1150  # 0.23 s: each impact below ends within it (at 0.1–0.2 s)
RTOL = 1e-9


def car(unloading=0.49):
    return vehicle_from_dimensions(
        LENGTH,
        WIDTH,
        mass=MASS,
        corner_radius=0.3,
        n_nodes=50,
        unloading=unloading,
        axles=AXLES,
        front_stiffness=1.0e6,
    )


def car_tyres(mu=0.8, braking=0.0):
    return tyres_at_axles(
        mass=MASS, cg_from_front=LENGTH / 2, axles=AXLES, track=1.55, mu=mu, braking=braking
    )


def head_on_identical():
    v = car()
    gap = 0.002
    return scenario(
        v,
        v,
        body((-LENGTH / 2 - gap / 2, 0.0), 0.0, (10.0, 0.0)),
        body((LENGTH / 2 + gap / 2, 0.0), np.pi, (-10.0, 0.0)),
    )


def oblique_offset():
    """B 0.35 rad off head-on and 0.6 m to the side, both braking on tyres, contact friction 0.3."""
    angle = 0.35
    a = body((-LENGTH / 2, 0.0), 0.0, (12.0, 0.0))
    b = body(
        (LENGTH / 2 * np.cos(angle) + 0.5 * WIDTH * np.sin(angle) + 0.02, 0.6),
        np.pi + angle,
        (-12.0 * np.cos(angle), -12.0 * np.sin(angle)),
        yaw_rate=0.1,
    )
    return scenario(
        car(),
        car(0.36),
        a,
        b,
        tyres_a=car_tyres(braking=0.5),
        tyres_b=car_tyres(braking=1.0),
        contact_friction=0.3,
    )


def side_impact():
    """B's front into A's left side ahead of A's CG, A moving along x; tyres, contact friction 0.2."""
    a = body((0.0, 0.0), 0.0, (5.0, 0.0))
    b = body((0.7, WIDTH / 2 + LENGTH / 2 + 0.01), -np.pi / 2, (0.0, -11.0))
    return scenario(car(), car(), a, b, tyres_a=car_tyres(), tyres_b=car_tyres(), contact_friction=0.2)


CASES = {"head-on identical": head_on_identical, "oblique offset": oblique_offset, "side impact": side_impact}


def test_constants_are_those_of_the_jax_model():
    assert contour_numpy.ROD_TOLERANCE == collision.ROD_TOLERANCE
    assert contour_numpy.REST_SPEED == collision.REST_SPEED
    assert contour_numpy.FRICTION_SPEED == collision.FRICTION_SPEED
    assert contour_numpy.PLANE_RELAXATION_S == collision.PLANE_RELAXATION_S
    assert contour_numpy.SLIP_SPEED == tyres.SLIP_SPEED


@pytest.mark.parametrize("name", list(CASES))
def test_numpy_baseline_is_the_jax_step(name):
    sc = CASES[name]()
    run = simulate(sc, dt=DT, steps=STEPS)
    base = contour_numpy.simulate_numpy(jax.tree_util.tree_map(np.asarray, sc), dt=DT, steps=STEPS)

    # A real impact, over in the run: many steps in contact, then separation.
    force = np.asarray(run.contact_force)
    peak = float(np.max(np.linalg.norm(force, axis=-1)))
    assert peak > 1e5 and int(np.sum(np.asarray(run.in_contact))) > 150 and np.isfinite(float(run.end_time))
    assert float(np.max(np.abs(np.asarray(run.delta_v)))) > 3.0

    np.testing.assert_array_equal(base.in_contact, np.asarray(run.in_contact))
    np.testing.assert_array_equal(base.done, np.asarray(run.done))
    assert base.end_time == float(run.end_time)
    dv = np.asarray(run.delta_v)
    np.testing.assert_allclose(base.delta_v, dv, rtol=RTOL, atol=RTOL * np.max(np.abs(dv)))
    dw = np.asarray(run.delta_omega)
    np.testing.assert_allclose(base.delta_omega, dw, rtol=RTOL, atol=RTOL * max(np.max(np.abs(dw)), 1e-3))
    np.testing.assert_allclose(base.contact_force, force, rtol=RTOL, atol=RTOL * peak)
    velocity = np.asarray(run.velocity)
    np.testing.assert_allclose(base.velocity, velocity, rtol=RTOL, atol=RTOL * np.max(np.abs(velocity)))
    yaw = np.asarray(run.yaw_rate)
    np.testing.assert_allclose(base.yaw_rate, yaw, rtol=RTOL, atol=RTOL * max(np.max(np.abs(yaw)), 1e-3))
    energy = float(np.max(np.asarray(run.kinetic_energy)))
    for field in ("absorbed_energy", "recovered_energy", "friction_energy", "tyre_energy", "stored_energy"):
        np.testing.assert_allclose(
            getattr(base, field),
            np.asarray(getattr(run, field)),
            rtol=RTOL,
            atol=RTOL * energy,
            err_msg=field,
        )
    crush = np.asarray(run.max_deflection)
    np.testing.assert_allclose(base.max_deflection, crush, rtol=RTOL, atol=RTOL * np.max(crush))
