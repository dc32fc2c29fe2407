"""Campbell's helpers (3.1–3.34) against their defining relations."""

import numpy as np
from scipy.integrate import quad

from jaxcrash.models import campbell

A, B = 5653.0, 39320.0


def test_no_damage_energy():
    """G = A²/(2B) = 406.4 (the seed prints 408 for these A, B)."""
    np.testing.assert_allclose(campbell.no_damage_energy(A, B), 406.36, atol=0.01)


def test_speed_line_and_coefficients_are_consistent():
    """V = b1·C + b0 for a vehicle of stiffness B·L: A and B from (3.15) reproduce k = m·b1²."""
    mass, width, b0, b1 = 1500.0, 1.6, 3.0, 25.0
    a, b = campbell.coefficients_from_speed_line(b0, b1, mass, width)
    np.testing.assert_allclose(
        campbell.stiffness(b, width), campbell.params_from_speed_line(b1, mass).k, rtol=1e-14
    )
    # The barrier crush of the linear model at speed V − b0 is (V − b0)/b1 (3.11).
    params = campbell.params_from_coefficients(b, width)
    v = 15.0
    np.testing.assert_allclose(
        campbell.characteristics(params, v0=v - b0, mass=mass)["dynamic_crush"], (v - b0) / b1, rtol=1e-12
    )
    # Energy of the crush: ½m(V² − b0²)... equals ∫(G + A C + B C²/2) dl over the width (3.16).
    crush = (v - b0) / b1
    energy = campbell.absorbed_energy(a, b, np.full(11, crush), width)
    np.testing.assert_allclose(energy, 0.5 * mass * v**2, rtol=1e-12)


def test_absorbed_energy_integrates_a_profile():
    profile = lambda s: 0.2 + 0.3 * s / 1.5  # noqa: E731
    reference, _ = quad(
        lambda s: campbell.no_damage_energy(A, B) + A * profile(s) + B * profile(s) ** 2 / 2, 0, 1.5
    )
    samples = profile(np.linspace(0, 1.5, 2001))
    np.testing.assert_allclose(campbell.absorbed_energy(A, B, samples, 1.5), reference, rtol=1e-7)


def test_two_vehicle_relations():
    m1, m2, k1, k2 = 1200.0, 2000.0, 8e5, 1.4e6
    g1, g2 = campbell.mass_reduction_factors(m1, m2)
    np.testing.assert_allclose(m1 * g1, m2 * g2, rtol=1e-14)  # momentum: m1ẍ1 = −m2ẍ2
    np.testing.assert_allclose(g1 + g2, 1.0, rtol=1e-14)
    m_c, k_c = campbell.effective_mass(m1, m2), campbell.series_stiffness(k1, k2)
    t_x = campbell.two_vehicle_t_dynamic_crush(k1, k2, m1, m2)
    np.testing.assert_allclose(t_x, np.pi / 2 * np.sqrt(m_c / k_c), rtol=1e-14)
    # (3.25): with equal spring forces F = k1X1 = k2X2 the same time is (π/2)√(m_c(X1+X2)/F).
    closing = 20.0
    mutual = closing * np.sqrt(m_c / k_c)
    force = k_c * mutual
    np.testing.assert_allclose(t_x, np.pi / 2 * np.sqrt(m_c * (force / k1 + force / k2) / force), rtol=1e-14)
    # Pair restitution: the energy form (3.30) with Ea_i = F²/(2k_i) equals the spring form (3.32).
    e1, e2 = 0.2, 0.4
    np.testing.assert_allclose(
        campbell.pair_restitution(force**2 / (2 * k1), e1, force**2 / (2 * k2), e2),
        campbell.pair_restitution_linear(k1, e1, k2, e2),
        rtol=1e-14,
    )


def test_equivalent_test_speed():
    np.testing.assert_allclose(campbell.equivalent_test_speed(10.0, 0.6), 12.5, rtol=1e-14)
