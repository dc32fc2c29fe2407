"""Model layer: Macmillan's two-vehicle system (jaxcrash.models.macmillan_pair, 3.144–3.149),
against the barrier model: identical vehicles head-on at 2V are each the barrier pulse at V;
for unequal vehicles each one's barrier pulse at its barrier-equivalent speed
(``macmillan.from_constants``) has the reconstructed crush and peak force, and the pair's
three equations (3.148) hold at the solution; the closing-speed form inverts the crush form."""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest

from jaxcrash.models import macmillan
from jaxcrash.models import macmillan_pair as mp

MASS_A, MASS_B = 1500.0, 1100.0


@pytest.mark.parametrize("speed, restitution", [(14.0, 0.15), (8.0, 0.3), (20.0, 0.08)])
def test_identical_vehicles_at_2v_reproduce_the_barrier_pulse_at_v(speed, restitution):
    params = macmillan.barrier_params(v0=speed, mass=MASS_A, restitution=restitution)
    constants = macmillan.to_constants(params, v0=speed, mass=MASS_A)
    crush = float(macmillan.characteristics(params, v0=speed, mass=MASS_A)["residual_crush"])
    found = mp.from_crush(crush, constants, constants, mass_a=MASS_A, mass_b=MASS_A)
    for key, expected in [
        ("eps_a", params.eps),
        ("eps_b", params.eps),
        ("beta_a", params.beta),
        ("beta_c", params.beta),
        ("eps_c", params.eps),
        ("speed_a", speed),
        ("speed_b", speed),
        ("closing_speed", 2 * speed),
        ("crush_b", crush),
        ("crush_c", 2 * crush),
        ("peak_force", float(macmillan.peak_force(params, v0=speed, mass=MASS_A))),
    ]:
        assert float(getattr(found, key)) == pytest.approx(expected, rel=1e-9), key


def _unequal():
    a = macmillan.Constants(beta0=2.0, K=2.96e6, K_r=1.59e5)
    b = macmillan.Constants(beta0=1.8, K=4.7e6, K_r=2.07e5)
    return a, b, mp.from_crush(0.36, a, b, mass_a=MASS_A, mass_b=MASS_B)


def test_each_vehicles_barrier_pulse_at_its_equivalent_speed_has_its_crush_and_the_common_peak_force():
    a, b, found = _unequal()
    for constants, mass, crush, eps, speed in [
        (a, MASS_A, found.crush_a, found.eps_a, found.speed_a),
        (b, MASS_B, found.crush_b, found.eps_b, found.speed_b),
    ]:
        barrier = macmillan.from_constants(constants, v0=speed, mass=mass)
        assert float(barrier.eps) == pytest.approx(float(eps), rel=1e-9)
        residual = macmillan.characteristics(barrier, v0=speed, mass=mass)["residual_crush"]
        assert float(residual) == pytest.approx(float(crush), rel=1e-9)
        peak = macmillan.peak_force(barrier, v0=speed, mass=mass)
        assert float(peak) == pytest.approx(float(found.peak_force), rel=1e-9)


def test_the_pair_equations_hold_at_the_solution():
    a, b, found = _unequal()
    beta, eps, speed = float(found.beta_c), float(found.eps_c), float(found.closing_speed)
    mass_c = MASS_A * MASS_B / (MASS_A + MASS_B)
    K_c = a.K * b.K / (a.K + b.K)
    crush_c = float(found.crush_a + found.crush_b)
    peak = float(found.peak_force)
    shape = beta**beta / (beta + 1.0) ** (beta + 1.0)
    assert peak == pytest.approx(crush_c * K_c * shape * (beta + 3.0) / (2.0 - eps * (beta + 1.0)), rel=1e-9)
    energy = 0.5 * MASS_A * float(found.speed_a) ** 2 * (1 - float(found.eps_a) ** 2) + 0.5 * MASS_B * float(
        found.speed_b
    ) ** 2 * (1 - float(found.eps_b) ** 2)
    assert 0.5 * mass_c * speed**2 * (1 - eps**2) == pytest.approx(energy, rel=1e-9)
    assert peak == pytest.approx(
        speed * shape * math.sqrt(K_c * mass_c * (1 + eps) * (beta + 1) * (beta + 2)), rel=1e-9
    )
    # A plausible pair: restitution between the vehicles', V_R above either barrier speed.
    assert min(found.eps_a, found.eps_b) <= found.eps_c <= max(found.eps_a, found.eps_b)
    assert float(found.closing_speed) > max(float(found.speed_a), float(found.speed_b))


def test_the_closing_speed_form_finds_the_crush_back_and_both_run_under_vmap():
    a, b, found = _unequal()
    again = mp.from_closing_speed(found.closing_speed, a, b, mass_a=MASS_A, mass_b=MASS_B)
    assert float(again.crush_a) == pytest.approx(0.36, rel=1e-9)
    crushes = np.linspace(0.1, 0.6, 5)
    batch = jax.jit(jax.vmap(lambda c: mp.from_crush(c, a, b, mass_a=MASS_A, mass_b=MASS_B)))(crushes)
    for i, crush in enumerate(crushes):
        one = mp.from_crush(crush, a, b, mass_a=MASS_A, mass_b=MASS_B)
        assert float(batch.closing_speed[i]) == pytest.approx(float(one.closing_speed), rel=1e-12)
    assert np.all(np.diff(np.asarray(batch.closing_speed)) > 0)  # V_R grows with C_A


def test_the_closing_speeds_gradient_in_the_crush_matches_finite_differences():
    a, b, _ = _unequal()

    def speed(crush):
        return mp.from_crush(crush, a, b, mass_a=MASS_A, mass_b=MASS_B).closing_speed

    grad = float(jax.grad(speed)(0.36))
    numeric = (float(speed(0.36 + 1e-6)) - float(speed(0.36 - 1e-6))) / 2e-6
    assert grad == pytest.approx(numeric, rel=1e-6)


def test_the_polar_pattern_meets_front_side_and_rear_and_is_an_ellipse_between():
    front, side, rear = 1.2e6, 0.4e6, 0.9e6
    for angle, expected in [(0.0, front), (math.pi / 2, side), (-math.pi / 2, side), (math.pi, rear)]:
        assert float(mp.directional(angle, front, side, rear)) == pytest.approx(expected, rel=1e-12)
    for angle, end in [(0.3, front), (1.2, front), (2.0, rear), (2.9, rear)]:
        value = float(mp.directional(angle, front, side, rear))
        # (K cos θ / K_end)² + (K sin θ / K_side)² = 1: the radius K(θ) lies on the ellipse.
        radius = (value * math.cos(angle) / end) ** 2 + (value * math.sin(angle) / side) ** 2
        assert radius == pytest.approx(1.0)
        assert float(mp.directional(-angle, front, side, rear)) == pytest.approx(value, rel=1e-12)
