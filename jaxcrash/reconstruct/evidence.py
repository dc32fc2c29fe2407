"""Reconstruction layer: an impact reconstructed from its evidence, with uncertainties.

:class:`Evidence` holds what a reconstructionist measured or assumed for one vehicle (into a
rigid barrier, or a struck object taken as one) or two (collinear along the PDOF), as arrays
of one leading vehicle axis: masses, residual crush profiles (padded with NaN beyond each
profile's points), crushed widths, the stiffness as Campbell's A, B per unit width (3.15) or as
a speed–crush line b0, b1 (then A = (m/L) b0 b1 and B = (m/L) b1² with the vehicle's own mass
and width), the PDOF of each vehicle and the restitution (NaN: from the correlation 3.154).
:func:`reconstruct` turns it into every output (:data:`OUTPUT_UNITS`), pure JAX:

- each vehicle's absorbed energy (3.16, exact for a profile linear between its points), with
  the usual correction for a force oblique to the crushed face, E·(1 + tan² PDOF) (CRASH3's; the
  seed's method 2 divides by cos PDOF alike), and EES;
- one vehicle: its impact speed, the ETS = EES/√(1 − ε²) (3.34, ε given or iterated on 3.154),
  and ΔV = −(1 + ε)·ETS;
- two vehicles: ε given or each vehicle's ε(EES_i) from (3.154) combined by (3.30), the closing
  speed V_R = √(2(E_A + E_B)/(m_c(1 − ε²))) and each ΔV (3.17, 3.23), momentum exact;
- each ΔV along the PDOF and along the vehicle's axis, ΔV·cos PDOF.

Uncertainty: a :class:`Evidence` of standard deviations (:class:`Tolerances`, zero where an
input is exact; a restitution range [lo, hi] is uniform) gives each output's σ by the delta
method, gᵀΣg with g from ``jax.jacfwd`` (:func:`delta_method`, which also ranks the inputs by
their share), and its distribution by Monte Carlo, thousands of evidence samples through one
vmapped call (:func:`monte_carlo`). Where the outputs are near linear in the inputs the two
agree (tests/test_reconstruct_evidence.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..compilation import quick_jit
from ..models import campbell
from .energy import (
    RESTITUTION_SPEED_RANGE,
    closing_speed_from_energy,
    correlated_restitution,
    iterated_test_speed,
)
from .errors import ReconstructionError, ReconstructionKind

__all__ = [
    "INPUT_NAMES",
    "check_outputs",
    "OUTPUT_UNITS",
    "Evidence",
    "Tolerances",
    "Uncertainty",
    "delta_method",
    "evaluated",
    "monte_carlo",
    "reconstruct",
]

#: Each output of :func:`reconstruct` and its unit (per-vehicle outputs carry the vehicle axis).
OUTPUT_UNITS: dict[str, str] = {
    "crush_energy": "J",
    "ees": "m/s",
    "restitution": "1",
    "delta_v": "m/s",
    "delta_v_axial": "m/s",
    "impact_speed": "m/s",
    "closing_speed": "m/s",
}


class Evidence(NamedTuple):
    """One or two vehicles' evidence, SI, each field with a leading vehicle axis (n = 1 or 2)
    but ``restitution`` (a scalar). ``depths`` is (n, K): each profile's points evenly spaced
    across its width, NaN beyond its last point. ``A`` and ``B`` are NaN where the stiffness is
    the line ``b0``, ``b1`` (and those NaN otherwise)."""

    mass: jax.Array
    depths: jax.Array
    width: jax.Array
    A: jax.Array
    B: jax.Array
    b0: jax.Array
    b1: jax.Array
    pdof: jax.Array
    restitution: jax.Array


#: The inputs by name, in :class:`Evidence` order (for reports of each input's share).
INPUT_NAMES = Evidence._fields


class Tolerances(NamedTuple):
    """The standard deviation of each :class:`Evidence` field, same shapes (0: exact), and
    ``restitution_range``: (lo, hi) of a uniform restitution, or None."""

    sigma: Evidence
    restitution_range: tuple[float, float] | None = None


def _energies(evidence: Evidence) -> jax.Array:
    """Each vehicle's absorbed energy (3.16, ``campbell.absorbed_energy``), the line form's
    A = (m/L) b0 b1, B = (m/L) b1² (3.15) at the vehicle's own mass and width, times the
    oblique correction (1 + tan² PDOF)."""
    line = jnp.isfinite(evidence.b1)
    from_line = campbell.coefficients_from_speed_line(
        jnp.nan_to_num(evidence.b0), jnp.where(line, evidence.b1, 1.0), evidence.mass, evidence.width
    )
    A = jnp.where(line, from_line[0], jnp.nan_to_num(evidence.A))
    B = jnp.where(line, from_line[1], jnp.nan_to_num(evidence.B, nan=1.0))
    depths = jnp.where(jnp.isfinite(evidence.depths), jnp.maximum(evidence.depths, 0.0), jnp.nan)
    oblique = 1.0 + jnp.tan(evidence.pdof) ** 2
    return oblique * campbell.absorbed_energy(A, B, depths, evidence.width)


def reconstruct(evidence: Evidence) -> dict[str, jax.Array]:
    """The impact from its evidence (module docstring): one array per key of
    :data:`OUTPUT_UNITS`. Per vehicle (n,): ``crush_energy``, ``ees``, ``delta_v`` (along the
    PDOF; two vehicles: A, the first, negative, B positive), ``delta_v_axial`` (along each
    vehicle's axis). Scalars: ``restitution`` (the one
    used), ``impact_speed`` (one vehicle: its ETS; NaN for two) and ``closing_speed`` (two
    vehicles; NaN for one). NaN where the correlation (3.154) is needed outside its range.

    Args:
        evidence: the :class:`Evidence`.

    Returns:
        The outputs, SI.
    """
    energy = _energies(evidence)
    ees = jnp.sqrt(2.0 * energy / evidence.mass)
    given = jnp.isfinite(evidence.restitution)
    nan = jnp.full_like(evidence.restitution, jnp.nan)
    if evidence.mass.shape[0] == 1:
        eps = jnp.where(given, evidence.restitution, correlated_restitution(iterated_test_speed(ees[0])))
        impact, closing = campbell.equivalent_test_speed(ees[0], eps), nan  # (3.34)
        delta_v = -(1.0 + eps)[None] * impact
    else:
        each = correlated_restitution(ees)
        combined = campbell.pair_restitution(energy[0], each[0], energy[1], each[1])  # (3.30)
        eps = jnp.where(given, evidence.restitution, combined)
        pair = closing_speed_from_energy(
            jnp.sum(energy), mass_a=evidence.mass[0], mass_b=evidence.mass[1], restitution=eps
        )
        impact, closing = nan, pair.closing_speed
        delta_v = jnp.stack([pair.delta_v_a, pair.delta_v_b])
    return {
        "crush_energy": energy,
        "ees": ees,
        "restitution": eps,
        "delta_v": delta_v,
        "delta_v_axial": delta_v * jnp.cos(evidence.pdof),
        "impact_speed": impact,
        "closing_speed": closing,
    }


def check_outputs(outputs: Mapping[str, Any], evidence: Evidence, *, source: str) -> None:
    """Refuses outputs the evidence cannot give (concrete numbers): a restitution outside
    [0, 1), or the correlation (3.154) needed beyond its range.

    Args:
        outputs: :func:`reconstruct`'s outputs.
        evidence: its evidence.
        source: what is reconstructed, for the message.

    Raises:
        ReconstructionError: ``ReconstructionKind.OUT_OF_RANGE``.
    """
    given = float(evidence.restitution)
    if np.isfinite(given) and not 0.0 <= given < 1.0:
        raise ReconstructionError(
            f"{source}: a restitution must lie in [0, 1), got {given:g}", ReconstructionKind.OUT_OF_RANGE
        )
    if not np.isfinite(float(outputs["restitution"])):
        fastest = float(np.max(np.asarray(outputs["ees"])))
        raise ReconstructionError(
            f"{source}: the restitution correlation (3.154) holds up to "
            f"{RESTITUTION_SPEED_RANGE[1] * 3.6:.0f} km/h and an EES here is {fastest * 3.6:.1f} km/h: "
            "give the restitution",
            ReconstructionKind.OUT_OF_RANGE,
        )


class Uncertainty(NamedTuple):
    """Each output's standard deviation by the delta method (``sigma``, shaped as the output)
    and each input's share of it (``contributions``: output → input name → |∂out/∂in|·σ_in
    summed in quadrature over the input's elements of one vehicle, shaped (*output, n), or
    shaped as the output for the restitution)."""

    sigma: dict[str, np.ndarray]
    contributions: dict[str, dict[str, np.ndarray]]


def _uniform_sigma(tolerances: Tolerances) -> Evidence:
    """The standard deviations, a uniform restitution range's (hi − lo)/√12 in place."""
    if tolerances.restitution_range is None:
        return tolerances.sigma
    lo, hi = tolerances.restitution_range
    return tolerances.sigma._replace(restitution=jnp.asarray((hi - lo) / np.sqrt(12.0)))


def delta_method(evidence: Evidence, tolerances: Tolerances) -> Uncertainty:
    """σ² = Σ_i (∂out/∂x_i)² σ_i² over every input element, independent inputs (module docstring).

    Args:
        evidence: the :class:`Evidence` (a restitution range's midpoint in place).
        tolerances: its :class:`Tolerances`.

    Returns:
        The :class:`Uncertainty`.
    """
    jacobian = _jacobian(evidence)
    values = evaluated(evidence)
    sigma = _uniform_sigma(tolerances)
    contributions: dict[str, dict[str, np.ndarray]] = {}
    totals: dict[str, np.ndarray] = {}
    for output, by_input in jacobian.items():
        shares = {}
        out_dims = np.ndim(np.asarray(values[output]))
        for name, gradient, spread in zip(INPUT_NAMES, by_input, sigma):
            weighted = np.nan_to_num(np.asarray(gradient)) * np.asarray(spread)
            per_vehicle = 1 if name != "restitution" else 0  # the inputs' leading vehicle axis
            axes = tuple(range(out_dims + per_vehicle, weighted.ndim))
            shares[name] = np.sqrt(np.sum(weighted**2, axis=axes))
        contributions[output] = shares
        totals[output] = np.sqrt(
            sum(
                np.sum(share**2, axis=-1) if name != "restitution" else share**2
                for name, share in shares.items()
            )
        )
    return Uncertainty(totals, contributions)


def monte_carlo(
    evidence: Evidence, tolerances: Tolerances, *, samples: int = 4000, seed: int = 0
) -> dict[str, jax.Array]:
    """The outputs over ``samples`` draws of the evidence, one vmapped call: each input normal
    about its value with its σ (masses, widths and crushes kept non-negative; ε clipped to
    [0, 1)), a restitution range uniform.

    Args:
        evidence: the :class:`Evidence`.
        tolerances: its :class:`Tolerances`.
        samples: the number of draws.
        seed: the random seed.

    Returns:
        Each output with a leading sample axis.
    """
    keys = jax.random.split(jax.random.PRNGKey(seed), len(INPUT_NAMES) + 1)
    drawn = []
    for key, value, spread in zip(keys, evidence, tolerances.sigma):
        value, spread = jnp.asarray(value), jnp.asarray(spread)
        noise = jax.random.normal(key, (samples, *value.shape), value.dtype)
        drawn.append(value + jnp.where(spread > 0, spread, 0.0) * noise)
    sampled = Evidence(*drawn)
    if tolerances.restitution_range is not None:
        lo, hi = tolerances.restitution_range
        uniform = jax.random.uniform(keys[-1], (samples,), evidence.mass.dtype, lo, hi)
        sampled = sampled._replace(restitution=uniform)
    sampled = sampled._replace(
        mass=jnp.maximum(sampled.mass, 1e-9),
        width=jnp.maximum(sampled.width, 1e-9),
        restitution=jnp.clip(sampled.restitution, 0.0, 1.0 - 1e-9),
    )
    return _sampled(sampled)


def _reconstruct_all(evidence: Evidence) -> dict[str, jax.Array]:
    """:func:`reconstruct` over a leading sample axis."""
    return jax.vmap(reconstruct)(evidence)


def _jacobian_of(evidence: Evidence) -> dict[str, Evidence]:
    """The Jacobian of every output of :func:`reconstruct` in every input."""
    return jax.jacfwd(reconstruct)(evidence)


# Each a small program run once or a few times per case: compiled quickly, kept between runs.
evaluated = quick_jit(reconstruct, name="jaxcrash.reconstruct.evidence.reconstruct")
evaluated.__doc__ = ":func:`reconstruct`, compiled."
_jacobian = quick_jit(_jacobian_of)
_sampled = quick_jit(_reconstruct_all)
