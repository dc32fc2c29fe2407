"""McHenry bilinear model: the seed's worked example and its whole (C, X, ε) table (§3.1.2)."""

import numpy as np
from conftest import MASS

from jaxcrash.models import campbell, mchenry

A, B, GAMMA, BETA = 5653.0, 39320.0, 0.7, 1.0

# The seed's table, p. 86–87: residual crush C (m), dynamic crush X (m), restitution ε, to 2 decimals.
SEED_C = np.round(np.arange(0.0, 1.451, 0.05), 2)
SEED_X = [
    0.14,
    0.19,
    0.24,
    0.29,
    0.34,
    0.39,
    0.44,
    0.49,
    0.54,
    0.59,
    0.64,
    0.69,
    0.74,
    0.79,
    0.84,
    0.89,
    0.94,
    0.99,
    1.04,
    1.09,
    1.14,
    1.19,
    1.24,
    1.29,
    1.34,
    1.39,
    1.44,
    1.49,
    1.54,
    1.59,
]
SEED_EPS = [
    0.70,
    0.52,
    0.41,
    0.34,
    0.29,
    0.26,
    0.23,
    0.20,
    0.19,
    0.17,
    0.16,
    0.15,
    0.14,
    0.13,
    0.12,
    0.11,
    0.11,
    0.10,
    0.10,
    0.09,
    0.09,
    0.08,
    0.08,
    0.08,
    0.07,
    0.07,
    0.07,
    0.07,
    0.07,
    0.06,
]


def test_worked_example_coefficients():
    """k1 = 39 320, Γ = 0.100638, ρ = 0, k2 = 19 266.8 (seed, p. 86)."""
    coeffs = mchenry.coefficients(A, B, GAMMA, BETA)
    np.testing.assert_allclose(coeffs.k1, 39320.0, rtol=1e-12)
    np.testing.assert_allclose(coeffs.k2, 19266.8, rtol=1e-12)
    np.testing.assert_allclose(coeffs.Gamma, 0.100638, atol=5e-7)
    assert float(coeffs.rho) == 0.0


def test_worked_example_from_residual_crush():
    """C = 0.8 m ⇒ X = 0.944 m, ε = 0.1066."""
    coeffs = mchenry.coefficients(A, B, GAMMA, BETA)
    x = mchenry.dynamic_crush(0.8, A, B, BETA)
    np.testing.assert_allclose(x, 0.944, atol=5e-4)
    np.testing.assert_allclose(mchenry.restitution(x, coeffs.Gamma, coeffs.rho), 0.1066, atol=5e-5)
    np.testing.assert_allclose(mchenry.residual_crush(x, A, B, BETA), 0.8, rtol=1e-12)


def test_the_whole_table():
    coeffs = mchenry.coefficients(A, B, GAMMA, BETA)
    x = np.asarray(mchenry.dynamic_crush(SEED_C, A, B, BETA))
    eps = np.asarray(mchenry.restitution(x, coeffs.Gamma, coeffs.rho))
    assert len(SEED_C) == len(SEED_X) == len(SEED_EPS) == 30
    np.testing.assert_allclose(x, SEED_X, atol=0.005 + 1e-9)
    np.testing.assert_allclose(eps, SEED_EPS, atol=0.005 + 1e-9)


def test_restitution_forms_agree():
    """ε = Γ/X + ρ (3.35) equals √(Er/Ea) = √(k2/k1)(1 − C/X) (3.36) for any β."""
    for beta in (0.9, 1.0, 1.1):
        coeffs = mchenry.coefficients(A, B, GAMMA, beta)
        x = np.linspace(0.3, 1.4, 12)  # where 0 < C < X
        c = np.asarray(mchenry.residual_crush(x, A, B, beta))
        energy_form = np.sqrt(coeffs.k2 * (x - c) ** 2 / (coeffs.k1 * x**2))
        np.testing.assert_allclose(mchenry.restitution(x, coeffs.Gamma, coeffs.rho), energy_form, rtol=1e-12)


def test_energy_equals_campbell_energy():
    """k1X²/2 = A·C + B·C²/2 + A²/(2B) (3.41) along C = X√(k1/B) − A/B (3.42)."""
    coeffs = mchenry.coefficients(A, B, GAMMA, 1.2)
    x = np.linspace(0.2, 1.5, 9)
    c = np.asarray(mchenry.residual_crush(x, A, B, 1.2))
    campbell_energy = A * c + B * c**2 / 2 + campbell.no_damage_energy(A, B)
    np.testing.assert_allclose(coeffs.k1 * x**2 / 2, campbell_energy, rtol=1e-12)


def test_barrier_model_uses_the_same_laws():
    """The protocol model from (A, B, γ, β, L): its C and ε follow (3.42) and (3.35)."""
    width, a, b = 1.5, A * 9.80665, B * 9.80665  # the seed's kgf-based coefficients in N
    params = mchenry.params_from_coefficients(a, b, GAMMA, 1.1, width)
    ch = mchenry.characteristics(params, v0=12.0, mass=MASS)
    coeffs = mchenry.coefficients(a, b, GAMMA, 1.1)
    x = float(ch["dynamic_crush"])
    np.testing.assert_allclose(x, 12.0 * np.sqrt(MASS / (coeffs.k1 * width)), rtol=1e-12)
    assert 0 < float(ch["residual_crush"]) < x
    np.testing.assert_allclose(ch["residual_crush"], mchenry.residual_crush(x, a, b, 1.1), rtol=1e-12)
    np.testing.assert_allclose(
        ch["restitution"], mchenry.restitution(x, coeffs.Gamma, coeffs.rho), rtol=1e-12
    )
    # Energy recovered over absorbed is ε² (3.36).
    absorbed = coeffs.k1 * width * x**2 / 2
    recovered = coeffs.k2 * width * (x - float(ch["residual_crush"])) ** 2 / 2
    np.testing.assert_allclose(recovered / absorbed, float(ch["restitution"]) ** 2, rtol=1e-12)
