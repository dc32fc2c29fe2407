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


def _energy_of(profile, width=1.5):
    reference, _ = quad(
        lambda s: campbell.no_damage_energy(A, B) + A * profile(s) + B * profile(s) ** 2 / 2,
        0,
        width,
        epsabs=0,
        epsrel=1e-13,
    )
    return reference


def test_absorbed_energy_of_a_linear_profile_is_exact_from_2_to_6_points():
    profile = lambda s: 0.2 + 0.3 * s / 1.5  # noqa: E731
    for n in range(2, 7):
        samples = profile(np.linspace(0, 1.5, n))
        np.testing.assert_allclose(
            campbell.absorbed_energy(A, B, samples, 1.5), _energy_of(profile), rtol=1e-12
        )


def test_absorbed_energy_of_a_piecewise_linear_and_a_quadratic_profile():
    """Exact for a profile linear between its points; a quadratic profile's 6 points leave the
    chord's error, (1/n²)-small, and the integral converges to the closed form."""
    points = np.array([0.38, 0.466, 0.511, 0.518, 0.489, 0.37])
    piecewise = lambda s: np.interp(s, np.linspace(0, 1.26, 6), points)  # noqa: E731
    np.testing.assert_allclose(
        campbell.absorbed_energy(A, B, points, 1.26), _energy_of(piecewise, 1.26), rtol=1e-9
    )
    quadratic = lambda s: 0.5 - 0.8 * (s / 1.5 - 0.5) ** 2  # noqa: E731
    exact = _energy_of(quadratic)
    errors = [
        abs(float(campbell.absorbed_energy(A, B, quadratic(np.linspace(0, 1.5, n)), 1.5)) / exact - 1)
        for n in (6, 51)
    ]
    assert errors[0] < 2e-2 and errors[1] < errors[0] / 50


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
