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
#: Residuals correlated this many times longer than the channel's noise (n/n_eff) are misfit.
MISFIT_RATIO = 2.0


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


#: Derived quantities that need the fitted vehicle to stop (X, t_X) or to rebound (C, ε, t_end).
_NEED_STOP = ("t_dynamic_crush", "dynamic_crush", "residual_crush", "restitution", "t_end", "centroid_ratio")
_NEED_REBOUND = ("residual_crush", "restitution", "t_end")


def undefined_quantities(derived: dict[str, tuple[float, float]]) -> dict[str, str]:
    """The derived quantities a fitted pulse leaves undefined, with the reason: never shown as
    numbers.

    Args:
        derived: key → (value, standard error), SI.

    Returns:
        key → why it is undefined.
    """
    value = {key: v for key, (v, _) in derived.items()}
    found: dict[str, str] = {}
    if not math.isfinite(value.get("dynamic_crush", math.nan)):
        for key in _NEED_STOP:
            found[key] = "the fitted pulse never stops the vehicle (its ΔV falls short of −V)"
        return found
    eps = value.get("restitution", math.nan)
    if math.isfinite(eps) and eps < 0.0:
        for key in _NEED_REBOUND:
            found[key] = (
                f"the fitted pulse ends with the vehicle still moving on (ε = {eps:.3g} < 0): "
                "no rebound, so no restitution (3.62) or residual crush"
            )
    crush = value.get("residual_crush", math.nan)
    if "residual_crush" not in found and math.isfinite(crush) and crush < 0.0:
        found["residual_crush"] = (
            f"C = {crush * 1e3:.3g} mm < 0: the fitted rebound carries the vehicle back past its "
            "first contact"
        )
    return found


def measured_quantities(
    metrics: dict[str, float], *, t: np.ndarray, accel: np.ndarray, v0: float, noise: tuple[float, float]
) -> dict[str, tuple[float, float]]:
    """The measured pulse's quantities with their standard errors from its noise (RMS m/s² and
    n/n_eff): ΔV and ε through the sum of the noise to the pulse's end, X and C through its
    double sum, t_X through the velocity's error at t_X over the deceleration there, the peak
    one sample's.

    Args:
        metrics: the measured pulse's quantities (``signal.pulse_metrics``, SI).
        t: the record's times (s, uniform).
        accel: its acceleration (m/s²).
        v0: the impact speed (m/s).
        noise: the channel's noise, (RMS in m/s², n/n_eff).

    Returns:
        key → (value, standard error) for the keys the metrics have.
    """
    dt = float(t[1] - t[0])
    noise_rms, inflation = noise
    rate = inflation * noise_rms**2  # long-run variance per sample

    def samples_to(time: float) -> float:
        return max((time - 0.0) / dt, 0.0) if math.isfinite(time) else math.nan

    n_end, n_x = (
        samples_to(metrics.get("t_end", math.nan)),
        samples_to(metrics.get("t_dynamic_crush", math.nan)),
    )
    sigma_dv = dt * math.sqrt(rate * n_end)
    sigma_v_at_x = dt * math.sqrt(rate * n_x)
    decel = abs(float(np.interp(metrics.get("t_dynamic_crush", math.nan), t, accel)))
    errors = {
        "delta_v": sigma_dv,
        "restitution": sigma_dv / v0 if v0 else math.nan,
        "dynamic_crush": dt**2 * math.sqrt(rate * n_x**3 / 3.0),
        "residual_crush": dt**2 * math.sqrt(rate * n_end**3 / 3.0),
        "t_dynamic_crush": sigma_v_at_x / decel if decel > 0 else math.nan,
        "peak_accel": noise_rms,
    }
    return {
        key: (float(metrics[key]), errors.get(key, math.nan))
        for key in CHARACTERISTIC_UNITS
        if key in metrics and isinstance(metrics[key], (int, float))
    }


@dataclass(frozen=True)
class FitResult:
    """One model fitted to one measured pulse.

    ``params`` are the fitted physical parameters (a model ``Params``; fixed ones included),
    ``stderr`` their standard errors (0 for fixed parameters, NaN when not identifiable),
    ``correlation`` the correlation matrix of the free ones (``free`` order). ``derived`` maps
    each characteristic (t_X, X, C, ε, t_C, peak, …, plus model extras such as Macmillan's
    K and K_r) to (value, standard error) by the delta method. ``rmse_g`` and ``r_squared``
    measure the acceleration fit over the window; ``iso18571`` is the ISO/TS 18571 rating of
    the fitted against the measured acceleration over the window; ``variance_inflation`` is
    n/n_eff, how correlated the residuals are (the errors allow for it; ``problem``).
    ``converged`` is True only where the solver converged to a physical result
    (``problem.implausibility``: finite parameters and errors, 0 ≤ ε ≤ 1, C ≥ 0,
    |ΔV| ≤ 2·v0, a pulse that ends near the record); otherwise ``reason`` names what failed, with its numbers.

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
    variance_inflation: float = 1.0
    measured: dict[str, tuple[float, float]] = field(default_factory=dict)
    noise: tuple[float, float] = (math.nan, math.nan)
    channel_fits: dict[int, dict[str, float]] = field(default_factory=dict)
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

    @property
    def undefined(self) -> dict[str, str]:
        """The derived quantities the fitted pulse leaves undefined, with why (never numbers)."""
        return undefined_quantities(self.derived)

    @property
    def discrepancy_sigma(self) -> dict[str, float]:
        """(fitted − measured)/√(σ_fit² + σ_measured²) for each quantity both define."""
        found = {}
        undefined = self.undefined
        for key, (value, error) in self.derived.items():
            if key in undefined or key not in self.measured:
                continue
            measured, measured_error = self.measured[key]
            combined = math.hypot(error, measured_error)
            if math.isfinite(value) and math.isfinite(measured) and math.isfinite(combined) and combined > 0:
                found[key] = (value - measured) / combined
        return found

    @property
    def largest_discrepancy(self) -> tuple[str, float, str] | None:
        """(quantity, its discrepancy in σ, what the model's form says about it), the largest."""
        discrepancies = self.discrepancy_sigma
        if not discrepancies:
            return None
        key = max(discrepancies, key=lambda k: abs(discrepancies[k]))
        notes = getattr(get_model(self.model), "LIMITATIONS", {})
        return key, discrepancies[key], notes.get(key, "")

    def as_dict(self) -> dict[str, Any]:
        """JSON document: ``model``, ``params``, ``stderr``, ``derived``, ``rmse_g``,
        ``iso18571``, ``converged``, ``iterations`` and the settings; units in ``units``; the
        model's adequacy: ``undefined`` (quantity → why; its ``derived`` value is null),
        ``measured`` (the measured pulse's quantities and their noise errors),
        ``discrepancy_sigma`` and ``largest_discrepancy``."""
        units = quantity_units(self.model)
        undefined, largest = self.undefined, self.largest_discrepancy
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
                k: {
                    "value": None if k in undefined else _finite_or_none(v),
                    "stderr": None if k in undefined else _finite_or_none(e),
                    "unit": units[k],
                }
                for k, (v, e) in self.derived.items()
            },
            "undefined": undefined,
            "measured": {
                k: {"value": _finite_or_none(v), "stderr": _finite_or_none(e), "unit": units[k]}
                for k, (v, e) in self.measured.items()
            },
            "discrepancy_sigma": {k: _finite_or_none(v) for k, v in self.discrepancy_sigma.items()},
            "largest_discrepancy": None
            if largest is None
            else {"quantity": largest[0], "sigma": _finite_or_none(largest[1]), "note": largest[2]},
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
            "variance_inflation": _finite_or_none(self.variance_inflation),
            "channel_fits": {
                str(channel): {k: _finite_or_none(v) for k, v in values.items()}
                for channel, values in self.channel_fits.items()
            },
            "noise": {
                "rms_g": _finite_or_none(to_g(self.noise[0])),
                "variance_inflation": _finite_or_none(self.noise[1]),
            },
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
        lines.append("  derived (± 1 standard error)         measured (± noise)       fitted − measured")
        quantity = quantity_units(self.model)
        undefined, discrepancies = self.undefined, self.discrepancy_sigma
        for key, (value, error) in self.derived.items():
            unit = quantity[key]
            scale = to_g(1.0) if unit == "m/s^2" else 1.0
            shown_unit = "g" if unit == "m/s^2" else unit
            if key in undefined:
                lines.append(f"    {key:<18} undefined: {undefined[key]}")
                continue
            row = f"    {key:<18} {value * scale:12.5g} ± {error * scale:<10.3g} {shown_unit:<6}"
            if key in self.measured:
                measured, measured_error = self.measured[key]
                noise = f"± {measured_error * scale:<8.3g}" if math.isfinite(measured_error) else " " * 10
                row += f" {measured * scale:12.5g} {noise}"
                if key in discrepancies:
                    row += f" {discrepancies[key]:+7.1f} σ"
            lines.append(row)
        largest = self.largest_discrepancy
        if largest is not None:
            key, sigma, note = largest
            lines.append(
                f"  largest discrepancy: {key}, {sigma:+.1f} σ from the measured"
                + (f": {note}" if note else "")
            )
        if self.channel_fits:
            channels = ", ".join(map(str, self.channel_fits))
            lines.append(
                f"  channels {channels} as {len(self.channel_fits)} observations: the values are their "
                "mean's fit, the errors add the spread of their own fits (ΔV "
                + ", ".join(f"{values['delta_v']:.4g}" for values in self.channel_fits.values())
                + " m/s; X "
                + ", ".join(f"{values['dynamic_crush'] * 1e3:.4g}" for values in self.channel_fits.values())
                + " mm)"
            )
        noise_rms, noise_inflation = self.noise
        if math.isfinite(noise_inflation) and self.variance_inflation > MISFIT_RATIO * noise_inflation:
            lines.append(
                f"  note: the residuals are correlated far longer than the channel's noise (n/n_eff "
                f"{self.variance_inflation:.3g} against {noise_inflation:.3g}, {to_g(noise_rms):.2g} g RMS): "
                "the misfit is the model's form, not noise, and the errors above include it"
            )
        lines.append(
            f"  (standard errors allow for the residuals' correlation in time: {self.n_samples} samples "
            f"carry the information of {self.n_samples / self.variance_inflation:.0f} independent ones, "
            f"n/n_eff = {self.variance_inflation:.3g})"
        )
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.report()


@dataclass(frozen=True)
class BatchFitResult:
    """A model fitted to N traces: ``params[name]`` and ``stderr[name]`` are length-N arrays
    (SI), with ``rmse_g``, ``r_squared``, ``cost``, ``iterations``, ``converged`` and
    ``reason`` (codes of :data:`jaxcrash.fit.solvers.REASONS`) per trace, ``derived[key]``
    the model's characteristics and ``derived_stderr[key]`` their standard errors, and
    ``variance_inflation`` κ = n/n_eff of each trace's errors (``problem.noise_autocovariance``).
    ``converged`` applies the plausibility rules of a single fit:
    a trace `fit` would refuse, or whose optimum is no physical result, is not converged, with
    that rule's code as its ``reason``."""

    model: str
    free: tuple[str, ...]
    params: dict[str, np.ndarray]
    stderr: dict[str, np.ndarray]
    derived: dict[str, np.ndarray]
    derived_stderr: dict[str, np.ndarray]
    variance_inflation: np.ndarray
    rmse_g: np.ndarray
    r_squared: np.ndarray
    cost: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    reason: np.ndarray
    start: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.rmse_g.shape[0])
