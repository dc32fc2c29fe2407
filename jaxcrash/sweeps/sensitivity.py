"""Sweeps layer: sensitivity of a system's outputs to its inputs, local and global.

- :func:`local`: the derivatives ∂y_i/∂x_j at one point, in the outputs' units per the inputs',
  by forward-mode autodiff (``jax.jacfwd``: one pass per input, exact to rounding) or, for a
  system without a JAX function (the contour model's scenarios are built on the host), by
  central differences; the elasticities e_ij = (x_j/y_i)·∂y_i/∂x_j (a 1 % rise of x_j moves
  y_i by e_ij %); given the covariance of some inputs (a fit's), each output's standard
  error by the delta method, σ_y² = J Σ Jᵀ, and each input's share |∂y/∂x_j|·σ_j.
- :func:`sobol`: variance-based global indices over ranges of the inputs (uniform), first
  order S_j (the share of Var y that x_j explains alone) and total S_Tj (with all its
  interactions), from Saltelli's sampling of N(d + 2) points and the Jansen / Saltelli
  estimators, with bootstrap confidence intervals, by SALib (the ``scale`` extra). The points
  are evaluated by :func:`~jaxcrash.sweeps.evaluate.evaluate`, vmapped and sharded.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .designs import checked_ranges
from .errors import SweepError, SweepKind
from .evaluate import evaluate
from .systems import System

__all__ = ["FD_RELATIVE_STEP", "Global", "Local", "local", "sobol"]

#: Relative step of the central differences of a system without a JAX function: wide enough to
#: step over the contour model's discrete events (an impact ends on a time step, so ΔV moves in
#: small jumps as an input changes), a secant over ±1 %.
FD_RELATIVE_STEP = 1e-2


@dataclass(frozen=True)
class Local:
    """Local sensitivities at one point (module docstring).

    ``inputs`` (d) and ``outputs`` (m) name the columns and rows; ``at`` the inputs' values,
    ``values`` the outputs'; ``derivatives`` (m, d) ∂y/∂x in output unit per input unit;
    ``elasticities`` (m, d), NaN where the output is 0 or undefined; ``method`` "jacfwd" or
    "central differences"; with a covariance: ``stderr`` (m,) and ``contributions`` (m, d),
    zero for inputs without an error, and ``uncertain`` the inputs that have one.
    """

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    at: np.ndarray
    values: np.ndarray
    derivatives: np.ndarray
    elasticities: np.ndarray
    method: str
    stderr: np.ndarray | None = None
    contributions: np.ndarray | None = None
    uncertain: tuple[str, ...] = ()


@dataclass(frozen=True)
class Global:
    """Sobol indices (module docstring): ``first``, ``total`` (m, d) and their 95 % bootstrap
    half-widths ``first_conf``, ``total_conf``; ``samples`` N and ``evaluations`` N(d + 2);
    ``undefined`` (m,) how many points gave no value for each output (its indices are NaN then:
    a variance decomposition needs every point)."""

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    first: np.ndarray
    first_conf: np.ndarray
    total: np.ndarray
    total_conf: np.ndarray
    samples: int
    evaluations: int
    undefined: np.ndarray


def _elasticities(derivatives: np.ndarray, at: np.ndarray, values: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        e = derivatives * at[None, :] / values[:, None]
    return np.where(np.isfinite(e) & (values[:, None] != 0.0), e, np.nan)


def local(
    system: System,
    inputs: Sequence[str] | None = None,
    *,
    at: Mapping[str, float] | None = None,
    covariance: np.ndarray | None = None,
    covariance_inputs: Sequence[str] = (),
) -> Local:
    """Derivatives and elasticities of every output with respect to ``inputs`` (default: all).

    Args:
        system: the system.
        inputs: the inputs to differentiate against.
        at: input values replacing the base ones.
        covariance: covariance of ``covariance_inputs`` (their units squared), e.g. a fit's.
        covariance_inputs: the inputs ``covariance`` is over (each must be among ``inputs``).

    Returns:
        The :class:`Local` sensitivities.

    Raises:
        SweepError: an unknown input (NAME), a covariance that does not match (VALUE).
    """
    names = tuple(inputs) if inputs is not None else system.names
    system.check_names(names)
    system.check_names(list(at or {}))
    base = dict(system.inputs)
    base.update({k: float(v) for k, v in (at or {}).items()})
    x0 = np.array(list(base.values()), dtype=np.float64)
    index = [system.names.index(n) for n in names]
    if system.function is not None:
        method = "jacfwd"
        function = system.function
        # One program for the values and the derivatives (the values ride along as aux).
        both = jax.jit(jax.jacfwd(lambda x: (function(x), function(x)), has_aux=True))
        found, values = both(jnp.asarray(x0))
        jacobian, values = np.asarray(found)[:, index], np.asarray(values)
    else:
        method = "central differences"
        steps = FD_RELATIVE_STEP * np.where(x0[index] != 0.0, np.abs(x0[index]), 1.0)
        shifted = np.tile(x0, (2 * len(index) + 1, 1))
        for j, (i, h) in enumerate(zip(index, steps)):
            shifted[1 + 2 * j, i] += h
            shifted[2 + 2 * j, i] -= h
        found = evaluate(system, shifted, chunk_size=len(shifted), label="sensitivity")
        values = found[0]
        jacobian = np.stack(
            [(found[1 + 2 * j] - found[2 + 2 * j]) / (2.0 * h) for j, h in enumerate(steps)], axis=-1
        )
    result = Local(
        inputs=names,
        outputs=system.outputs,
        at=x0[index],
        values=values,
        derivatives=jacobian,
        elasticities=_elasticities(jacobian, x0[index], values),
        method=method,
    )
    if covariance is None:
        return result
    return _with_errors(result, np.asarray(covariance, dtype=np.float64), tuple(covariance_inputs))


def _with_errors(result: Local, covariance: np.ndarray, uncertain: tuple[str, ...]) -> Local:
    missing = [n for n in uncertain if n not in result.inputs]
    if missing or covariance.shape != (len(uncertain), len(uncertain)):
        raise SweepError(
            f"a covariance of shape {covariance.shape} over {', '.join(uncertain) or 'no inputs'} "
            f"does not match the inputs differentiated ({', '.join(result.inputs)})",
            kind=SweepKind.VALUE,
        )
    columns = [result.inputs.index(n) for n in uncertain]
    j = result.derivatives[:, columns]
    stderr = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", j, covariance, j), 0.0))
    contributions = np.zeros_like(result.derivatives)
    contributions[:, columns] = np.abs(j) * np.sqrt(np.diag(covariance))[None, :]
    return Local(
        **{**result.__dict__, "stderr": stderr, "contributions": contributions, "uncertain": uncertain}
    )


def _salib() -> tuple[Any, Any]:
    try:
        from SALib.analyze import sobol as analyze
        from SALib.sample import sobol as sample
    except ImportError:
        raise SweepError(
            "Sobol indices need SALib: pip install 'jaxcrash[scale]'", kind=SweepKind.MODEL
        ) from None
    return sample, analyze


def sobol(
    system: System,
    ranges: Mapping[str, tuple[float, float]],
    *,
    samples: int = 1024,
    seed: int = 0,
    chunk_size: int | None = None,
    devices: list[Any] | None = None,
    progress: bool | None = None,
) -> Global:
    """First-order and total Sobol indices of every output over uniform ``ranges``.

    Args:
        system: the system.
        ranges: input name → (low, high); the other inputs stay at their base values.
        samples: N, the base sample (a power of two keeps Sobol's sequence balanced).
        seed: the sampling's and the bootstrap's seed.
        chunk_size: points per compiled call (default: the system's).
        devices: devices to shard the evaluations over (default: all).
        progress: draw a progress bar.

    Returns:
        The :class:`Global` indices.

    Raises:
        SweepError: an unknown input (NAME), a bad range or sample count (VALUE).
    """
    names = tuple(ranges)
    system.check_names(names)
    if len(names) < 2:
        raise SweepError("Sobol indices need at least two varied inputs", kind=SweepKind.VALUE)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 8:
        raise SweepError(f"samples = {samples!r}: give an integer ≥ 8", kind=SweepKind.VALUE)
    names, low, high = checked_ranges(ranges)
    for name, lo, hi in zip(names, low, high):
        system.check_value(name, lo, hi)
    sample, analyze = _salib()
    problem = {
        "num_vars": len(names),
        "names": list(names),
        "bounds": [[lo, hi] for lo, hi in zip(low, high)],
    }
    x = sample.sample(problem, samples, calc_second_order=False, seed=seed)
    y = evaluate(
        system,
        system.full_points(names, x),
        chunk_size=chunk_size,
        devices=devices,
        progress=progress,
        label="sobol",
    )
    m, d = len(system.outputs), len(names)
    first, first_conf, total, total_conf = (np.full((m, d), np.nan) for _ in range(4))
    undefined = np.sum(~np.isfinite(y), axis=0)
    for i in range(m):
        if undefined[i] or np.ptp(y[:, i]) == 0.0:
            continue  # no decomposition: points without a value, or an output that does not vary
        found = analyze.analyze(problem, y[:, i], calc_second_order=False, seed=seed)
        first[i], first_conf[i] = found["S1"], found["S1_conf"]
        total[i], total_conf[i] = found["ST"], found["ST_conf"]
    return Global(
        inputs=names,
        outputs=system.outputs,
        low=low,
        high=high,
        first=first,
        first_conf=first_conf,
        total=total,
        total_conf=total_conf,
        samples=samples,
        evaluations=len(x),
        undefined=undefined,
    )
