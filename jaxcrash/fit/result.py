"""Fitting layer, results: :class:`Solution` (what a fit found: parameters, status, cost,
steps, goodness of fit), :class:`FitResult` (a solution with its report: uncertainties,
derived quantities, the data and settings; text and JSON) and :class:`BatchFitResult` (arrays
over a batch). Values are SI; the JSON keys and the report carry units (g and km/h only where
the key or column says so)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ..models import CHARACTERISTIC_UNITS
from ..models import get as get_model
from ..units import to_g
from .solvers import Status

#: A report lists every correlation up to this many pairs (three free parameters), beyond it
#: only those of magnitude ≥ :data:`STRONG_CORRELATION`.
SHOWN_CORRELATIONS = 3
STRONG_CORRELATION = 0.5


def _finite_or_none(value: Any) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def quantity_units(model_name: str) -> dict[str, str]:
    """Units of a model's derived quantities (characteristics and extra quantities).

    Args:
        model_name: The model's name in the registry.

    Returns:
        The unit of each derived quantity, by key.
    """
    model = get_model(model_name)
    return {**CHARACTERISTIC_UNITS, **getattr(model, "EXTRA_UNITS", {})}


class Solution(NamedTuple):
    """What a fit found: the fitted ``params`` (a model ``Params``, fixed ones included), the
    solver's ``status`` (positive: converged to a physical result), the ``cost`` ½Σr², the
    solver ``steps``, and the acceleration fit's ``rmse_g`` and ``r_squared`` over the window."""

    params: Any
    status: Status
    cost: float
    steps: int
    rmse_g: float
    r_squared: float

    @property
    def converged(self) -> bool:
        """Whether the solver converged to a physical result (``status`` positive)."""
        return int(self.status) > 0


@dataclass(frozen=True)
class FitResult:
    """One model fitted to one measured pulse.

    ``params`` are the fitted physical parameters (a model ``Params``; fixed ones included),
    ``stderr`` their standard errors (0 for fixed parameters, NaN when not identifiable),
    ``correlation`` the correlation matrix of the free ones (``free`` order). ``derived`` maps
    each characteristic (t_X, X, C, ε, t_C, peak, …, plus model extras such as Macmillan's
    K and K_r) to (value, standard error) by the delta method. ``rmse_g`` and ``r_squared``
    measure the acceleration fit over the window; ``iso18571`` is the ISO/TS 18571 rating of
    the fitted against the measured acceleration over the window. ``converged`` is True only
    where the solver converged to a physical result (``problem.implausibility``: finite
    parameters and errors, 0 ≤ ε ≤ 1, C ≥ 0, |ΔV| ≤ 2·v0, a pulse that ends near the record);
    otherwise ``reason`` names what failed, with its numbers.

    ``solution`` is the small part (:class:`Solution`: params, status, cost, steps, RMSE, R²);
    ``params``, ``converged``, ``status``, ``iterations``, ``cost``, ``rmse_g`` and
    ``r_squared`` read it. The rest is the report: :meth:`report` (also ``str()``) as text,
    :meth:`as_dict` as JSON.
    """

    model: str
    solution: Solution
    free: tuple[str, ...]
    stderr: dict[str, float]
    covariance: np.ndarray
    correlation: np.ndarray
    rank: int
    at_bound: tuple[str, ...]
    derived: dict[str, tuple[float, float]]
    iso18571: Any
    reason: str
    starts_tried: int
    start: Any
    window_s: tuple[float, float]
    n_samples: int
    cfc: int | None
    loss: str
    solver: str
    v0_mps: float
    mass_kg: float | None
    test: Any = None
    channels: tuple[int, ...] = ()
    time_s: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    measured_accel_mps2: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    measured_velocity_mps: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    measured_crush_m: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    fitted: tuple[np.ndarray, ...] = field(default=(), repr=False)

    @property
    def params(self) -> Any:
        """The fitted parameters (a model ``Params``; fixed ones included)."""
        return self.solution.params

    @property
    def status(self) -> Status:
        """Why the fit stopped (:class:`~jaxcrash.fit.solvers.Status`)."""
        return self.solution.status

    @property
    def converged(self) -> bool:
        """Whether the solver converged to a physical result."""
        return self.solution.converged

    @property
    def iterations(self) -> int:
        """The solver's steps."""
        return self.solution.steps

    @property
    def cost(self) -> float:
        """½Σr² at the optimum."""
        return self.solution.cost

    @property
    def rmse_g(self) -> float:
        """RMS acceleration residual over the window, in g."""
        return self.solution.rmse_g

    @property
    def r_squared(self) -> float:
        """Coefficient of determination of the acceleration over the window."""
        return self.solution.r_squared

    @property
    def identifiable(self) -> bool:
        """Whether the Jacobian has full rank in the free parameters that are not on a bound."""
        return self.rank == len(self.free) - len(self.at_bound)

    @property
    def param_units(self) -> dict[str, str]:
        """The unit of each parameter."""
        return dict(get_model(self.model).PARAM_UNITS)

    def as_dict(self) -> dict[str, Any]:
        """JSON document: ``model``, ``params``, ``stderr``, ``derived``, ``rmse_g``,
        ``iso18571``, ``converged``, ``iterations`` and the settings; units in ``units``."""
        units = quantity_units(self.model)
        return {
            "model": self.model,
            "test": self.test,
            "channels": list(self.channels),
            "params": {k: _finite_or_none(v) for k, v in self.params._asdict().items()},
            "stderr": {k: _finite_or_none(v) for k, v in self.stderr.items()},
            "param_units": self.param_units,
            "free": list(self.free),
            "correlation": [[_finite_or_none(x) for x in row] for row in self.correlation],
            "identifiable": self.identifiable,
            "at_bound": list(self.at_bound),
            "derived": {
                k: {"value": _finite_or_none(v), "stderr": _finite_or_none(e), "unit": units[k]}
                for k, (v, e) in self.derived.items()
            },
            "rmse_g": _finite_or_none(self.rmse_g),
            "r_squared": _finite_or_none(self.r_squared),
            "iso18571": None if self.iso18571 is None else self.iso18571.as_dict(),
            "converged": self.converged,
            "reason": self.reason,
            "iterations": self.iterations,
            "starts_tried": self.starts_tried,
            "cost": _finite_or_none(self.cost),
            "start": {k: _finite_or_none(v) for k, v in self.start._asdict().items()},
            "window_s": list(self.window_s),
            "n_samples": self.n_samples,
            "cfc": self.cfc,
            "loss": self.loss,
            "solver": self.solver,
            "impact_speed_mps": self.v0_mps,
            "mass_kg": self.mass_kg,
        }

    def report(self) -> str:
        """A readable report: parameters ± standard errors, correlations, derived quantities,
        goodness of fit and convergence."""
        units = self.param_units
        status = "converged" if self.converged else "NOT converged"
        lines = [
            f"{self.model} fit: {status} ({self.reason}) after {self.iterations} iterations, "
            f"{self.starts_tried} start(s); {self.solver}, {self.loss} loss",
            f"  window {self.window_s[0] * 1e3:.1f}–{self.window_s[1] * 1e3:.1f} ms, "
            f"{self.n_samples} samples, RMSE {self.rmse_g:.3f} g, R² {self.r_squared:.4f}",
        ]
        if self.iso18571 is not None:
            r = self.iso18571
            lines.append(
                f"  ISO/TS 18571: overall {r.overall:.3f} ({r.grade}); corridor {r.corridor:.3f}, "
                f"phase {r.phase:.3f}, magnitude {r.magnitude:.3f}, slope {r.slope:.3f}"
            )
        lines.append("  parameters:")
        width = max(8, *(len(name) for name in self.params._fields))
        for name, value in self.params._asdict().items():
            error = self.stderr[name]
            note = (
                "fixed"
                if name not in self.free
                else (f"± {error:.4g}" + (f" ({100 * error / abs(value):.2g} %)" if value else ""))
            )
            lines.append(f"    {name:<{width}} = {float(value):.6g} {units[name]:<6} {note}")
        for name in self.at_bound:
            value = getattr(self.params, name)
            lines.append(
                f"  note: {name} ended on a bound of its domain ({name} = {float(value):.6g}): the optimum "
                "lies on the bound, so it has no standard error and the other errors treat it as fixed"
            )
        undetermined = [
            name
            for name in self.free
            if name not in self.at_bound and self.stderr[name] > abs(float(getattr(self.params, name)))
        ]
        if undetermined:
            lines.append(
                f"  note: {', '.join(undetermined)}: standard error above the value, so this pulse does "
                "not determine it (it trades against the other parameters with little change in fit)"
            )
        if not self.identifiable:
            lines.append(
                f"  warning: the Jacobian has rank {self.rank} < {len(self.free) - len(self.at_bound)} "
                "free parameters off their bounds: they are not all identifiable from this pulse "
                "(standard errors NaN where a parameter has weight in the null direction)"
            )
        pairs = [
            (a, b, float(self.correlation[i, j]))
            for i, a in enumerate(self.free)
            for j, b in enumerate(self.free)
            if j > i and np.isfinite(self.correlation[i, j])  # none for a parameter on a bound
        ]
        if len(pairs) > SHOWN_CORRELATIONS:  # many parameters: the strong pairs only, as lmfit
            pairs = [pair for pair in pairs if abs(pair[2]) >= STRONG_CORRELATION]
            label = f"correlations beyond ±{STRONG_CORRELATION:g}"
        else:
            label = "correlations"
        if pairs:
            lines.append(f"  {label}: " + ", ".join(f"{a}/{b} {rho:+.3f}" for a, b, rho in pairs))
        lines.append("  derived (± 1 standard error):")
        quantity = quantity_units(self.model)
        for key, (value, error) in self.derived.items():
            unit = quantity[key]
            if unit == "m/s^2":
                value, error, unit = to_g(value), to_g(error), "g"
            lines.append(f"    {key:<18} {value:12.5g} ± {error:<10.3g} {unit}")
        lines.append(
            "  (standard errors assume white residuals; a filtered pulse's residuals are "
            "correlated, so treat them as lower bounds)"
        )
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.report()


@dataclass(frozen=True)
class BatchFitResult:
    """A model fitted to N traces: ``params[name]`` and ``stderr[name]`` are length-N arrays
    (SI), with ``rmse_g``, ``r_squared``, ``cost``, ``iterations``, ``converged`` and
    ``reason`` (codes of :data:`jaxcrash.fit.solvers.REASONS`) per trace, and ``derived[key]``
    the model's characteristics. ``converged`` applies the plausibility rules of a single fit:
    a trace `fit` would refuse, or whose optimum is no physical result, is not converged, with
    that rule's code as its ``reason``."""

    model: str
    free: tuple[str, ...]
    params: dict[str, np.ndarray]
    stderr: dict[str, np.ndarray]
    derived: dict[str, np.ndarray]
    rmse_g: np.ndarray
    r_squared: np.ndarray
    cost: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    reason: np.ndarray
    start: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.rmse_g.shape[0])
