"""Pair layer, joint fits: one model fitted to both vehicles' traces of a two-vehicle test at
once, momentum built in.

The pair's model (:mod:`jaxcrash.pair`) predicts, in vehicle 1's frame, a_1 = g_A·α̈ and
a_2 = −g_B·α̈, α̈ the relative acceleration of the barrier element (the model's own ``Params``
read as the pair's: Campbell's and Kelvin's springs and dampers in series, k_c and c_c
(3.18, 3.80–3.85, equal c/k); a pulse model's relative pulse P_A + P_B with the common T
(3.89–3.97); Macmillan's relative pulse (β_c, T_c, ε_c), whose constants at m_c are the pair's
K_c and K_r (3.139–3.148)) met by the effective mass m_c at the closing speed V_R (3.17, 3.23). With
u = (g_A, −g_B), the least-squares cost of both traces splits exactly:

    Σ (a_1 − g_A α̈)² + (a_2 + g_B α̈)² = |u|² Σ (α̈ − ã)² + Σ (g_B a_1 + g_A a_2)²/|u|²,

ã = (g_A a_1 − g_B a_2)/|u|². So the joint fit is the element's barrier fit (``jaxcrash.fit``:
its solver, bounds, uncertainties, rank check and rating) to the composite trace ã at V_R
with m_c, and the second sum, the part of the records no pair can explain (momentum not
kept), is reported as ``momentum_rms_g``. White noise σ on each trace gives ã the noise
σ/|u|, so the element's covariance is the joint fit's. Each vehicle's ΔV and peak follow
from the relative ones by g_A and −g_B, their errors with them.

What two accelerometers identify is the element: how the crush divides between springs in
series (Campbell's k_A against k_B, Kelvin fronts of one c/k) is not in the records. Kelvin
fronts of unequal c/k are: the pair element ``kelvin_series`` fits each front's k and c (the
three-state element; which front is which vehicle's the records cannot say), and where the
ratios are equal its fit says so by errors as large as the values, while its series k_c and
c_c stay determined.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..fit import BatchFitResult, FitResult, fit
from ..fit import fit_batch as fit_element_batch
from ..io import DataError
from ..models import PAIR_ELEMENTS, ModelError, ModelKind
from ..models import get as get_model
from ..signal import Pulse
from ..signal import measure as measure_pulse
from ..units import STANDARD_GRAVITY
from . import _require_positive, reduction_factors
from .measured import MeasuredPair, measure

__all__ = [
    "PAIR_FIT_UNITS",
    "SIGNIFICANCE",
    "NestedTest",
    "PairBatchFit",
    "PairFit",
    "composite",
    "fit_batch",
    "fit_composite",
    "fit_pair",
    "nested_test",
    "pair_fittable",
]

#: Keys of :attr:`PairFit.pair` and their units (SI; "a" is vehicle 1 and "b" vehicle 2, signed in
#: vehicle 1's frame: as :func:`jaxcrash.pair.characteristics` where vehicle 1 runs into vehicle 2).
PAIR_FIT_UNITS: dict[str, str] = {
    "delta_v_a": "m/s",
    "delta_v_b": "m/s",
    "relative_delta_v": "m/s",
    "mutual_crush": "m",
    "residual_mutual_crush": "m",
    "t_common_velocity": "s",
    "restitution": "1",
    "t_end": "s",
    "peak_accel_a": "m/s^2",
    "peak_accel_b": "m/s^2",
}
#: Each pair quantity: the element's characteristic it scales and by which vehicle's factor
#: ("a": g_A, "b": −g_B, "": 1).
_FROM_ELEMENT: dict[str, tuple[str, str]] = {
    "delta_v_a": ("delta_v", "a"),
    "delta_v_b": ("delta_v", "b"),
    "relative_delta_v": ("delta_v", ""),
    "mutual_crush": ("dynamic_crush", ""),
    "residual_mutual_crush": ("residual_crush", ""),
    "t_common_velocity": ("t_dynamic_crush", ""),
    "restitution": ("restitution", ""),
    "t_end": ("t_end", ""),
    "peak_accel_a": ("peak_accel", "a"),
    "peak_accel_b": ("peak_accel", "b"),
}


def _require_pair_form(model: str) -> None:
    if not pair_fittable(model):
        raise ModelError(
            f"the {model} model has no two-vehicle form to fit to both vehicles' traces",
            ModelKind.NO_PAIR_FORM,
        )


def pair_fittable(model: str) -> bool:
    """Whether ``model`` is fitted to two vehicles' traces: a fittable model with a two-vehicle
    form (``pair_params``; a model registered from outside jaxcrash may have none) or a pair
    element (``jaxcrash.models.PAIR_ELEMENTS``: ``kelvin_series``, each vehicle's Kelvin front).

    Args:
        model: a registry name.

    Returns:
        True for the models :func:`fit_pair` takes.
    """
    return hasattr(get_model(model), "pair_params") or model in PAIR_ELEMENTS


#: The p-value below which the nested-model F-test says the records tell apart what the pair
#: element adds (:class:`NestedTest`).
SIGNIFICANCE = 0.01


@dataclass(frozen=True)
class NestedTest:
    """Whether the records support a pair element over the model it contains (``NESTED_MODEL``:
    ``kelvin_series`` is the Kelvin element where c_A/k_A = c_B/k_B): the F statistic
    ((RSS_n − RSS_e)/(p_e − p_n))/(RSS_e/(n − p_e)) of the two fits to the same composite, its
    p-value, and whether p < :data:`SIGNIFICANCE`. Far from the nested model the element's own
    errors can look small while a wholly different split of the fronts fits as well, so this
    test, not the errors, says whether the fronts are determined. Residuals correlated by a
    filter count as n/κ samples (κ = n/n_eff): F is divided by κ, on n/κ − p_e degrees of
    freedom. The test compares the acceleration's least squares, so the element is fitted
    under the pulse objective unless asked otherwise (and then there is no test)."""

    model: str
    f_statistic: float
    p_value: float

    @property
    def determined(self) -> bool:
        """Whether the element's extra parameters are supported (p < :data:`SIGNIFICANCE`)."""
        return self.p_value < SIGNIFICANCE

    def describe(self, element: str) -> str:
        """One line on the test's outcome."""
        p = f"p = {self.p_value:.2g}" if self.p_value >= 1e-15 else "p < 1e-15"
        figures = f"F = {self.f_statistic:.3g}, {p} against one {self.model} element"
        if self.determined:
            return f"{element}: the records tell the two fronts apart ({figures})"
        return (
            f"{element}: the records do not tell the two fronts apart ({figures}): each front's k and c "
            "are not determined, only the element's k_series and c_series"
        )


#: The :func:`jaxcrash.fit` settings that name a model's parameters (not passed to its nested model).
_PER_PARAMETER = ("params", "fixed", "bounds", "initial")


def nested_test(element: FitResult, nested: FitResult) -> NestedTest:
    """The F-test of ``element`` against ``nested``, fitted to the same trace (:class:`NestedTest`).

    Args:
        element: the pair element's fit.
        nested: the nested model's fit.

    Returns:
        The :class:`NestedTest`.
    """
    from scipy.stats import f as f_distribution

    def free(result: FitResult) -> int:  # a parameter the fit drove onto a bound was free too
        return len(result.free)

    def squares(result: FitResult) -> float:
        return result.n_samples * (result.rmse_g * STANDARD_GRAVITY) ** 2

    # Correlated residuals carry n/κ samples' information (κ = n/n_eff, ``fit.problem``): the
    # sums of squares and the residual degrees of freedom count in those units.
    inflation = max(element.variance_inflation, 1.0)
    extra = max(free(element) - free(nested), 1)
    per_sample = squares(element) / max(element.n_samples - free(element), 1)
    statistic = max((squares(nested) - squares(element)) / extra, 0.0) / per_sample / inflation
    residual_dof = max(element.n_samples / inflation - free(element), 1.0)
    return NestedTest(nested.model, statistic, float(f_distribution.sf(statistic, extra, residual_dof)))


@dataclass(frozen=True)
class PairFit:
    """The joint fit of a two-vehicle test: ``element`` (the :class:`~jaxcrash.fit.FitResult`
    of the barrier element to the composite trace: its parameters are the pair's), the
    ``measured`` pair (frame, records), the masses and factors g_A, g_B, ``pair`` (each key
    of :data:`PAIR_FIT_UNITS` → (value, standard error), NaN where undefined), each vehicle's
    predicted acceleration in vehicle 1's frame and its RMSE against its record over the fit
    window (g), and ``momentum_rms_g``, the RMS over the common record of the records' part no
    pair explains."""

    element: FitResult
    measured: MeasuredPair
    mass_a_kg: float
    mass_b_kg: float
    reduction_a: float
    reduction_b: float
    pair: dict[str, tuple[float, float]]
    time_s: np.ndarray
    accel_1_mps2: np.ndarray
    accel_2_mps2: np.ndarray
    fitted_1_mps2: np.ndarray
    fitted_2_mps2: np.ndarray
    rmse_g: tuple[float, float]
    momentum_rms_g: float
    nested: NestedTest | None = None

    @property
    def converged(self) -> bool:
        """Whether the element's fit converged to a physical result."""
        return self.element.converged

    @property
    def notes(self) -> list[str]:
        """The measured pair's notes, then what the element's model says of a joint fit and the
        outcome of its nested-model test."""
        model_note = getattr(get_model(self.element.model), "PAIR_FIT_NOTE", None)
        tested = [self.nested.describe(self.element.model)] if self.nested is not None else []
        return [*self.measured.notes, *([model_note] if model_note else []), *tested]

    def as_dict(self) -> dict[str, Any]:
        """The element's JSON document (the single-fit keys) with ``pair``: the masses, the
        factors, each quantity's value, standard error and unit, the RMSE of each vehicle and
        the momentum RMS (g)."""

        def number(value: float) -> float | None:
            return float(value) if math.isfinite(value) else None

        document = self.element.as_dict()
        document["pair"] = {
            "element": "the pair's barrier element: these params met by m_c at V_R",
            "mass_kg": [self.mass_a_kg, self.mass_b_kg],
            "effective_mass_kg": self.element.mass_kg,
            "closing_speed_mps": self.element.v0_mps,
            "reduction_factors": [self.reduction_a, self.reduction_b],
            "quantities": {
                key: {"value": number(value), "stderr": number(error), "unit": PAIR_FIT_UNITS[key]}
                for key, (value, error) in self.pair.items()
            },
            "rmse_g": [number(value) for value in self.rmse_g],
            "momentum_rms_g": number(self.momentum_rms_g),
            "heading_deg": self.measured.heading_deg,
            "heading_source": self.measured.heading_source,
            "nested_test": None
            if self.nested is None
            else {
                "model": self.nested.model,
                "f_statistic": number(self.nested.f_statistic),
                "p_value": number(self.nested.p_value),
                "determined": self.nested.determined,
            },
            "notes": self.notes,
        }
        return document

    def report(self) -> str:
        """The element's report, then the pair's quantities ± standard errors."""

        def shown(key: str, scale: float, unit: str) -> str:
            value, error = self.pair[key]
            if not math.isfinite(value):
                return "undefined"
            spread = f" ± {error * scale:.3g}" if math.isfinite(error) else ""
            return f"{value * scale:.4g}{spread} {unit}"

        lines = [
            f"The pair's element: the relative motion α = s·(x1 − x2) along the approach, "
            f"m_c = {self.element.mass_kg:.5g} kg "
            f"at V_R = {self.element.v0_mps * 3.6:.4g} km/h (its parameters are the fronts' in series)",
            self.element.report(),
            f"Pair (vehicle 1's frame; m = {self.mass_a_kg:g} / {self.mass_b_kg:g} kg, "
            f"g_A = {self.reduction_a:.3f}, g_B = {self.reduction_b:.3f}):",
            f"  delta-V 1 / 2       {shown('delta_v_a', 3.6, 'km/h')} / {shown('delta_v_b', 3.6, 'km/h')}",
            f"  mutual crush        {shown('mutual_crush', 1e3, 'mm')}"
            f" at {shown('t_common_velocity', 1e3, 'ms')}",
            f"  restitution (pair)  {shown('restitution', 1.0, '')}",
            f"  peak 1 / 2          {shown('peak_accel_a', 1 / STANDARD_GRAVITY, 'g')} / "
            f"{shown('peak_accel_b', 1 / STANDARD_GRAVITY, 'g')}",
            f"  RMSE 1 / 2          {self.rmse_g[0]:.3g} / {self.rmse_g[1]:.3g} g;"
            f" momentum RMS {self.momentum_rms_g:.3g} g",
        ]
        lines += [f"  note: {note}" for note in self.notes]
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.report()


def _masses(first: Pulse, second: Pulse) -> tuple[float, float]:
    for pulse in (first, second):
        if pulse.mass_kg is None or not pulse.mass_kg > 0:
            raise DataError(
                f"test {first.test_id}",
                f"vehicle {pulse.vehicle_number} has no mass: a joint fit of two vehicles needs both",
            )
    return float(first.mass_kg), float(second.mass_kg)  # type: ignore[arg-type]


def composite(first: Pulse, second: Pulse, measured: MeasuredPair) -> Pulse:
    """The composite pulse ã = s·(g_A a_1 − g_B a_2)/(g_A² + g_B²) of the two records in vehicle
    1's frame, s the sense of the approach (``measured.sense``: the element's frame is the one in
    which the vehicles close at V_R > 0), with m_c, on the times both records cover (module
    docstring).

    Args:
        first: vehicle 1's conditioned pulse.
        second: vehicle 2's.
        measured: their :func:`~jaxcrash.pair.measured.measure`.

    Returns:
        The composite :class:`~jaxcrash.signal.Pulse` (its metrics those of the relative motion).

    Raises:
        DataError: a vehicle without a mass, or vehicles that do not close on each other.
    """
    mass_a, mass_b = _masses(first, second)
    if not measured.closing_speed_mps > 0:
        raise DataError(
            f"test {first.test_id}",
            f"the vehicles do not close on each other (V_R = {measured.closing_speed_mps:.3g} m/s "
            "in vehicle 1's frame): check the heading and the speeds",
        )
    effective_mass, g_a, g_b = reduction_factors(mass_a, mass_b)
    both = np.isfinite(measured.accel_2_mps2)
    t = measured.time_s[both]
    # Along the approach (measured.sense): the vehicle running into the other is A of the pair.
    accel = (
        measured.sense
        * (g_a * first.accel_mps2[both] - g_b * measured.accel_2_mps2[both])
        / (g_a**2 + g_b**2)
    )
    velocity, displacement, metrics = measure_pulse(t, accel, v0=measured.closing_speed_mps)
    return replace(
        first,
        channels=first.channels + second.channels,
        names=first.names + second.names,
        sources=first.sources + second.sources,
        mass_kg=effective_mass,
        impact_speed_mps=measured.closing_speed_mps,
        time_s=t,
        raw_accel_mps2=accel,
        accel_mps2=accel,
        velocity_mps=velocity,
        displacement_m=displacement,
        metrics=metrics,
    )


def fit_pair(
    first: Pulse,
    second: Pulse,
    model: str,
    *,
    heading_deg: float | None = None,
    impact_angle_deg: float | None = None,
    header_closing_speed_mps: float | None = None,
    **options: Any,
) -> PairFit:
    """Fits ``model``'s pair to both vehicles' pulses at once (module docstring).

    Args:
        first: vehicle 1's conditioned pulse (its own axes).
        second: vehicle 2's.
        model: a registry name with a pair form (:func:`pair_fittable`).
        heading_deg: vehicle 2's axis from vehicle 1's (deg; None: the header's, else the records').
        impact_angle_deg: the header's impact angle (deg).
        header_closing_speed_mps: the header's closing speed (m/s), checked.
        **options: :func:`jaxcrash.fit` settings (window, bounds, fixed, loss, solver, …).

    Returns:
        The :class:`PairFit`.

    Raises:
        DataError: records that cannot be paired (:func:`~jaxcrash.pair.measured.measure`,
            :func:`composite`).
        ModelError: a model without a pair form (``ModelKind.NO_PAIR_FORM``).
        FitError: a fit that cannot be set up.
    """
    measured = measure(
        first,
        second,
        heading_deg=heading_deg,
        impact_angle_deg=impact_angle_deg,
        header_closing_speed_mps=header_closing_speed_mps,
    )
    return fit_composite(composite(first, second, measured), measured, first, second, model, **options)


def fit_composite(
    relative: Pulse, measured: MeasuredPair, first: Pulse, second: Pulse, model: str, **options: Any
) -> PairFit:
    """:func:`fit_pair` from its measured pair and composite, made once for several models.

    Args:
        relative: the :func:`composite` of ``first`` and ``second``.
        measured: their :func:`~jaxcrash.pair.measured.measure`.
        first: vehicle 1's conditioned pulse.
        second: vehicle 2's.
        model: a registry name with a pair form (:func:`pair_fittable`).
        **options: :func:`jaxcrash.fit` settings.

    Returns:
        The :class:`PairFit`.
    """
    _require_pair_form(model)
    nested_model = getattr(get_model(model), "NESTED_MODEL", None)
    if nested_model is not None:
        # The nested-model F-test compares the acceleration's least squares: the element is
        # fitted to the composite pulse unless the caller asks otherwise.
        options = {"objective": "pulse", **options}
    element = fit(relative, model, **options)
    nested = None
    if nested_model is not None and element.converged and options["objective"] == "pulse":
        shared = {key: value for key, value in options.items() if key not in _PER_PARAMETER}
        nested_fit = fit(relative, nested_model, **{**shared, "window": element.window_s, "rating": False})
        nested = nested_test(element, nested_fit) if nested_fit.converged else None
    mass_a, mass_b = _masses(first, second)
    _, g_a, g_b = reduction_factors(mass_a, mass_b)
    sense = measured.sense  # the element's frame is the approach's: back to vehicle 1's
    factor = {"a": sense * g_a, "b": -sense * g_b, "": 1.0}
    pair = {}
    for key, (source, vehicle) in _FROM_ELEMENT.items():
        value, error = element.derived[source]
        pair[key] = (factor[vehicle] * value, abs(factor[vehicle]) * error)
    both = np.isfinite(measured.accel_2_mps2)
    t = measured.time_s[both]
    a_1, a_2 = first.accel_mps2[both], measured.accel_2_mps2[both]
    fitted_relative = np.interp(t, element.time_s, element.fitted[2])
    inside = (t >= element.window_s[0]) & (t <= element.window_s[1])
    fitted_1, fitted_2 = sense * g_a * fitted_relative, -sense * g_b * fitted_relative

    def rms_g(values: np.ndarray) -> float:
        return float(np.sqrt(np.mean(values[inside] ** 2)) / STANDARD_GRAVITY) if inside.any() else math.nan

    return PairFit(
        element=element,
        measured=measured,
        mass_a_kg=mass_a,
        mass_b_kg=mass_b,
        reduction_a=g_a,
        reduction_b=g_b,
        pair=pair,
        time_s=t,
        accel_1_mps2=a_1,
        accel_2_mps2=a_2,
        fitted_1_mps2=fitted_1,
        fitted_2_mps2=fitted_2,
        rmse_g=(rms_g(fitted_1 - a_1), rms_g(fitted_2 - a_2)),
        momentum_rms_g=float(np.sqrt(np.mean(((g_b * a_1 + g_a * a_2) / math.hypot(g_a, g_b)) ** 2)))
        / STANDARD_GRAVITY,
        nested=nested,
    )


@dataclass(frozen=True)
class PairBatchFit:
    """A pair model fitted to N two-vehicle tests: ``element`` (the
    :class:`~jaxcrash.fit.BatchFitResult` of the barrier element to the N composite traces),
    ``pair`` (each key of :data:`PAIR_FIT_UNITS` → length-N array, SI) and ``momentum_rms_g``
    per test."""

    element: BatchFitResult
    pair: dict[str, np.ndarray]
    momentum_rms_g: np.ndarray

    def __len__(self) -> int:
        return len(self.element)


def fit_batch(
    t: Any,
    accel_a: Any,
    accel_b: Any,
    *,
    mass_a: Any,
    mass_b: Any,
    closing_speed: Any,
    model: str,
    **options: Any,
) -> PairBatchFit:
    """Fits ``model``'s pair to N two-vehicle tests at once: each test's composite trace
    (module docstring) through :func:`jaxcrash.fit.fit_batch`.

    Args:
        t: sample times (M,) in s, shared by the tests, first contact at 0.
        accel_a: vehicle A's accelerations (N, M) in m/s², vehicle A's frame (A decelerates).
        accel_b: vehicle B's (N, M) in the same frame (B is pushed: positive).
        mass_a: vehicle A's masses (kg), a scalar or length N.
        mass_b: vehicle B's.
        closing_speed: V_R (m/s), a scalar or length N.
        model: a registry name with a pair form (:func:`pair_fittable`).
        **options: :func:`jaxcrash.fit.fit_batch` settings.

    Returns:
        The :class:`PairBatchFit`.

    Raises:
        ModelError: a model without a pair form, or masses or closing speeds that are not
            positive.
    """
    _require_pair_form(model)
    accel_a, accel_b = np.atleast_2d(np.asarray(accel_a, float)), np.atleast_2d(np.asarray(accel_b, float))
    n = accel_a.shape[0]
    mass_a, mass_b, speed = (
        np.broadcast_to(np.asarray(v, float), (n,)) for v in (mass_a, mass_b, closing_speed)
    )
    _require_positive({"mass_a": mass_a, "mass_b": mass_b, "closing_speed": speed}, model)
    effective_mass, g_a, g_b = reduction_factors(mass_a, mass_b)
    g_a, g_b = g_a[:, None], g_b[:, None]
    norm = g_a**2 + g_b**2
    element = fit_element_batch(
        t,
        (g_a * accel_a - g_b * accel_b) / norm,
        v0=speed,
        mass=effective_mass,
        model=model,
        **options,
    )
    factor = {"a": g_a[:, 0], "b": -g_b[:, 0], "": np.ones(n)}
    pair = {
        key: factor[vehicle] * element.derived[source] for key, (source, vehicle) in _FROM_ELEMENT.items()
    }
    unexplained = (g_b * accel_a + g_a * accel_b) / np.sqrt(norm)
    return PairBatchFit(element, pair, np.sqrt(np.mean(unexplained**2, axis=1)) / STANDARD_GRAVITY)
