"""Fitting layer, entry points: :func:`fit` (one measured pulse → :class:`FitResult`) and
:func:`fit_batch` (N equal-length traces in one compiled, vmapped call → :class:`BatchFitResult`).

Both start from the measured pulse's physics — each model's ``initial_params`` from the
measured ΔV, t_X, t_C, t_end, C and ε — and keep parameters inside their bounds by smooth
reparametrisation (``bijections``). A single fit also tries a few starts around the physical
one and keeps the best converged result; the batch runs one start per trace. The parameters
are specified once (``parameters.Parameters``: value, bounds, fixed per parameter), from
``params=`` or the ``fixed=``, ``bounds=``, ``initial=`` conveniences. A batch runs its chunks
through ``jaxcrash.batching.map_chunked``.
"""

from __future__ import annotations

import atexit
import contextlib
import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from functools import lru_cache
from pathlib import Path
from typing import Any, cast

import jax
import jax.numpy as jnp
import numpy as np

from ..batching import map_chunked, progress_bar, wants_progress
from ..compilation import bucket_length, quick_jit
from ..io import Trace
from ..limits import MASS_RANGE_KG, SPEED_RANGE_MPS, out_of_range
from ..models import FITTABLE, FittableModel, fittable_models
from ..models import get as get_model
from ..signal import (
    Pulse,
    cfc_filter,
    combine_traces,
    condition,
    kinematics,
    measure,
    pulse_check,
    pulse_metrics,
    violations,
)
from ..signal.iso18571 import iso18571_rating
from ..signal.plausibility import INCONSISTENT
from ..units import STANDARD_GRAVITY
from . import problem
from .errors import FitError, FitKind
from .losses import LOSSES_BY_NAME, Loss
from .objectives import DEFAULT_OBJECTIVE
from .objectives import weights as residual_weights
from .parameters import Parameter, Parameters, parameters
from .problem import (
    CACHE_SIZE,
    Measured,
    Options,
    Structure,
    bijections,
    compiled_batch_rounds,
    compiled_batch_solve,
    compiled_solve,
    derived_keys,
    lm_start,
    noise_autocovariance,
    pack_measured,
    pack_state,
    program_name,
    state_reason,
)
from .result import BatchFitResult, FitResult, Solution, measured_quantities
from .solvers import DEFAULT_TOLERANCES, SOLVERS_BY_NAME, LevenbergMarquardt, Solver, Status, Tolerances

__all__ = ["FitError", "FitKind", "fit", "fit_arrays", "fit_batch", "fit_observations", "fittable_models"]

#: Default fit window: from first contact to this multiple of the measured end of the pulse
#: (so a model whose pulse ends too early or too late pays for it), capped at the record end.
WINDOW_END_FACTOR = 1.3
#: Factors applied to the free parameters of the physical start for the extra starts of `fit`.
START_FACTORS = ((1.0,), (0.5,), (2.0,), (0.7, 1.4), (1.4, 0.7))
#: The fewest samples a fit window must hold, and of the measured pulse (0 to t_end) in it.
MIN_WINDOW_SAMPLES = 10


def _check_options(model_name: str, loss: str | Loss, solver: str | Solver) -> tuple[Any, Loss, Solver]:
    """Returns: (the model module, the Loss, the Solver); FitError for an unknown one."""
    try:
        model = get_model(model_name)
    except ValueError as error:  # the registry's message names the known models
        raise FitError(str(error), FitKind.MODEL) from None
    if model_name not in FITTABLE:
        fittable = ", ".join(fittable_models())
        raise FitError(
            f"the {model_name} model has no fitting start (initial_params); fittable models: {fittable}",
            FitKind.MODEL,
        )
    return (
        model,
        _named(loss, Loss, LOSSES_BY_NAME, "loss"),
        _named(solver, Solver, SOLVERS_BY_NAME, "solver"),
    )


def _named(value: Any, base: type, by_name: Mapping[str, Any], what: str) -> Any:
    """``value`` if it is a ``base`` instance, else the instance it names in ``by_name``."""
    if isinstance(value, base):
        return value
    if isinstance(value, str) and value in by_name:
        return by_name[value]
    raise FitError(
        f"unknown {what} {value!r}; choose one of {', '.join(by_name)} or pass a {base.__name__}",
        FitKind.SETUP,
    )


def _bounds(
    model_name: str, bounds: Mapping[str, tuple[float, float]] | None
) -> tuple[tuple[str, float, float], ...]:
    """(name, low, high) of every parameter: the model's domain narrowed by ``bounds``."""
    return parameters(model_name, bounds=bounds).bounds


def _settings(
    model_name,
    free,
    bounds,
    loss,
    loss_scale_g,
    objective,
    weights,
    solver,
    max_steps,
    tolerances,
    dtype=float,
    penalty_weight=None,
    t=None,
) -> tuple[Structure, Options]:
    """(structure, options) of a fit (``problem.settings``), losses and solvers by name or object,
    the residuals' weights by objective (``objectives.weights``), on the samples' grid where
    the sample times ``t`` allow it (``problem.samples_on_grid``)."""
    chosen = residual_weights(objective, weights)
    return problem.settings(
        model_name,
        free,
        bounds,
        loss=_named(loss, Loss, LOSSES_BY_NAME, "loss"),
        solver=_named(solver, Solver, SOLVERS_BY_NAME, "solver"),
        loss_scale_g=float(loss_scale_g),
        accel_weight=chosen.accel,
        velocity_weight=chosen.velocity,
        crush_weight=chosen.crush,
        end_value_weight=chosen.end_values,
        penalty_weight=None if penalty_weight is None else float(penalty_weight),
        max_steps=int(max_steps),
        tolerances=tolerances,
        dtype=dtype,
        on_grid=t is not None and problem.samples_on_grid(model_name, t),
    )


def _require(model: Any, v0: float | None, mass: float | None, where: str) -> None:
    if v0 == 0.0:  # a struck vehicle: a barrier model needs an impact speed
        raise FitError(
            f"{where}: the vehicle is at rest before the impact (v0 = 0), and a barrier model needs "
            "an impact speed: fit it together with the striking vehicle's channels (jaxcrash.pair."
            "joint; jaxcrash fit PATH --channel N1 --channel N2), or pass v0= in m/s",
            FitKind.DATA,
        )
    if v0 is None or out_of_range(v0, SPEED_RANGE_MPS):
        raise FitError(
            f"{where}: no impact speed in the accepted range, {SPEED_RANGE_MPS[0]:.3g} to "
            f"{SPEED_RANGE_MPS[1]:.4g} m/s (got {v0!r}); pass v0= in m/s",
            FitKind.DATA,
        )
    if mass is None and model.NEEDS_MASS:
        raise FitError(
            f"{where}: the {model.NAME} model needs the vehicle mass; pass mass= in kg", FitKind.DATA
        )
    if mass is not None and out_of_range(mass, MASS_RANGE_KG):
        raise FitError(
            f"{where}: vehicle mass {mass!r} kg is outside the accepted range, "
            f"{MASS_RANGE_KG[0]:g} to {MASS_RANGE_KG[1]:g} kg",
            FitKind.DATA,
        )


def _check_window(t: np.ndarray, window: Sequence[float], where: str) -> tuple[float, float]:
    t0, t1 = (float(value) for value in window)
    if not (t0 < t1):
        raise FitError(f"{where}: fit window ({t0:g}, {t1:g}) s is empty", FitKind.WINDOW)
    if t0 < t[0] - 1e-12 or t1 > t[-1] + 1e-12:
        raise FitError(
            f"{where}: fit window ({t0:g}, {t1:g}) s lies outside the record ({t[0]:g} to {t[-1]:g} s)",
            FitKind.WINDOW,
        )
    inside = int(np.sum((t >= t0) & (t <= t1)))
    if inside < MIN_WINDOW_SAMPLES:
        raise FitError(
            f"{where}: fit window ({t0:g}, {t1:g}) s holds {inside} samples, need at least "
            f"{MIN_WINDOW_SAMPLES}",
            FitKind.WINDOW,
        )
    return t0, t1


def _pulse_samples(t, window, t_end):
    """Which samples of the measured pulse (first contact at 0 to its end t_end) lie in the
    window (operators only: NumPy for `fit`, traced for `fit_batch`)."""
    return (t >= window[0]) & (t >= 0.0) & (t <= window[1]) & (t <= t_end)


def _window_mask(
    t: np.ndarray, window: Sequence[float] | None, t_end: float, where: str
) -> tuple[np.ndarray, tuple[float, float]]:
    if window is None:
        window = (0.0, float(min(WINDOW_END_FACTOR * t_end, t[-1])))
    t0, t1 = _check_window(t, window, where)
    held = int(np.sum(_pulse_samples(t, (t0, t1), t_end)))
    if held < MIN_WINDOW_SAMPLES:
        # Model and data are both ~0 outside the pulse: a fit there "converges" at once to
        # whatever it starts from, with no information on any parameter.
        where_it_is = (
            "ends before first contact (t = 0)"
            if t1 <= 0.0
            else f"starts after the end of the pulse (t_end = {t_end:g} s)"
            if t0 >= t_end
            else f"holds only {held} samples of the pulse (0 to t_end = {t_end:g} s), need at least "
            f"{MIN_WINDOW_SAMPLES}"
        )
        raise FitError(
            f"{where}: fit window ({t0:g}, {t1:g}) s holds no pulse to fit: it {where_it_is}", FitKind.WINDOW
        )
    return ((t >= t0) & (t <= t1)).astype(float), (t0, t1)


def _bucketed(t: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """``t`` continued at its mean step, and ``arrays`` (time on the last axis) padded with
    zeros, to the record's length bucket (``compilation.bucket_length``)."""
    n = t.size
    extra = bucket_length(n) - n
    step = (t[-1] - t[0]) / max(n - 1, 1)
    t_padded = np.concatenate([t, t[-1] + step * np.arange(1, extra + 1)])
    return t_padded, tuple(np.pad(a, [(0, 0)] * (a.ndim - 1) + [(0, extra)]) for a in arrays)


def _as_pulse(data: Any, *, cfc: int | None, v0: float | None, mass: float | None) -> Pulse:
    if isinstance(data, Pulse):
        return data
    if isinstance(data, Trace) or (isinstance(data, Sequence) and data and isinstance(data[0], Trace)):
        return condition(data, cfc=cfc, impact_speed_mps=v0, mass_kg=mass)
    raise TypeError("fit needs a Pulse, a Trace or a list of Traces; for arrays use fit_arrays")


@lru_cache(maxsize=CACHE_SIZE)
def _compiled_initial(model_name: str) -> Callable[..., Any]:
    model = cast(FittableModel, get_model(model_name))

    def initial(measured, v0, mass):
        return model.initial_params(measured, v0=v0, mass=mass if model.NEEDS_MASS else None)

    return quick_jit(initial, name=program_name("initial", model_name))


#: The thread compiling (or that compiled) each (structure, length bucket)'s solve in this
#: process: a fit joins it instead of compiling the same program again.
_COMPILING: dict[tuple[Structure, int], threading.Thread] = {}
_COMPILING_LOCK = threading.Lock()


def _warm_up(
    model: Any, t: np.ndarray, v0: Any, mass: Any, settings: Mapping[str, Any]
) -> threading.Thread | None:
    """Compiles the solve of a fit of ``model`` to a record on the times ``t`` (its largest
    program, with the fitted curve) in a background thread, while the caller conditions the
    pulse and compiles the start (XLA compiles without holding Python's lock: on two cores the
    compilations overlap). The solve runs once on placeholder data of the record's shapes and
    types, with a step limit of 0 (the limit is traced: the same program). For a structure and
    length bucket already compiling or compiled it returns that thread; for settings the fit
    itself will refuse (it reports them) it does nothing.

    Returns:
        The thread (started), or None.
    """
    try:
        structure, options = _fit_settings(model.NAME, _spec_of(model.NAME, settings, ""), settings, t)
        v0 = float(v0)
    except Exception:  # the fit reports it, with its context
        return None
    if not v0 > 0:  # a vehicle at rest: the fit refuses it (and says why)
        return None
    t_bucket, _ = _bucketed(np.asarray(t, float))
    key = (structure, t_bucket.size)
    if key in _COMPILING:
        return _COMPILING[key]
    mass_value = np.float64(math.nan if mass is None else mass)
    data = Measured(
        accel=np.zeros(t_bucket.size),
        v0=np.float64(v0),
        mass=mass_value,
        peak=np.float64(1.0),
        dynamic_crush=np.float64(1.0),
        window=np.asarray([0.0, t[-1]], float),
        record_end=np.float64(t[-1]),
    )
    placeholder = model.Params(*(1.0 for _ in model.Params._fields))
    solve = compiled_solve(structure)  # looked up here: the fit must call the very function

    def compile_solve() -> None:
        with contextlib.suppress(Exception):  # a placeholder the model rejects: the fit compiles
            solve(options._replace(max_steps=np.asarray(0, np.int32)), t_bucket, data, placeholder)

    with _COMPILING_LOCK:
        if key not in _COMPILING:
            if not _COMPILING:
                atexit.register(_finish_compiling)
            _COMPILING[key] = threading.Thread(target=compile_solve, name="jaxcrash-compile", daemon=True)
            _COMPILING[key].start()
        return _COMPILING[key]


def _finish_compiling() -> None:
    """Waits for the compile threads at exit: a process that ends (on an error, say) while XLA
    compiles in a daemon thread is aborted by the C++ runtime instead of exiting with its status."""
    for thread in list(_COMPILING.values()):
        thread.join()


def _warm_up_traces(
    model: Any, data: Any, v0: Any, mass: Any, settings: Mapping[str, Any]
) -> threading.Thread | None:
    """:func:`_warm_up` for a fit of traces, before they are conditioned (on the clock of their
    combination; None where they cannot be combined: conditioning reports why)."""
    try:
        combined = combine_traces([data] if isinstance(data, Trace) else list(data))
        v0 = combined.impact_speed_mps if v0 is None else v0
        mass = combined.vehicle_mass_kg if mass is None else mass
        t = np.asarray(combined.time_s, float)
    except Exception:
        return None
    if v0 is None:
        return None
    return _warm_up(model, t, v0, mass, settings)


def precompile(
    traces: Any, model: str, *, v0: float | None = None, mass: float | None = None, **settings: Any
) -> threading.Thread | None:
    """Starts compiling, in a background thread, the largest program :func:`fit` will run for
    ``traces`` and ``model`` with these settings (its solve, for the traces' length bucket), so
    that the caller's conditioning of the traces overlaps the compilation. A later :func:`fit`
    with the same settings waits for it instead of compiling again.

    Args:
        traces: a Trace or a list of Traces (as :func:`fit` takes them), or a Pulse.
        model: the model's registry name.
        v0: impact speed in m/s (default: the traces').
        mass: vehicle mass in kg (default: the traces' vehicle's).
        settings: :func:`fit`'s keyword arguments of :data:`SETTING_DEFAULTS` (params, fixed,
            bounds, initial, loss, loss_scale_g, objective, weights, penalty_weight, solver,
            max_steps, tolerances): what the compiled fit depends on.

    Returns:
        The thread (``join()`` waits for it), or None where nothing can be compiled ahead
        (settings or traces :func:`fit` will refuse; it reports why).

    Raises:
        TypeError: a keyword :func:`fit` has not among the settings.
    """
    full = _settings_from(settings)
    try:
        model_module, _, _ = _check_options(model, full["loss"], full["solver"])
    except FitError:
        return None
    if isinstance(traces, Pulse):
        v0 = traces.impact_speed_mps if v0 is None else v0
        mass = traces.mass_kg if mass is None else mass
        return _warm_up(model_module, traces.time_s, v0, mass, full)
    return _warm_up_traces(model_module, traces, v0, mass, full)


#: The settings of a fit that select or feed its compiled program, with :func:`fit`'s defaults.
SETTING_DEFAULTS: dict[str, Any] = dict(
    params=None,
    fixed=None,
    bounds=None,
    initial=None,
    loss="linear",
    loss_scale_g=1.0,
    objective=DEFAULT_OBJECTIVE,
    weights=None,
    penalty_weight=None,
    solver="lm",
    max_steps=200,
    tolerances=DEFAULT_TOLERANCES,
)


def _settings_from(given: Mapping[str, Any]) -> dict[str, Any]:
    """``given`` completed with :data:`SETTING_DEFAULTS`; an unknown key raises TypeError."""
    unknown = set(given) - set(SETTING_DEFAULTS)
    if unknown:
        raise TypeError(f"unexpected fit settings: {', '.join(sorted(unknown))}")
    return {**SETTING_DEFAULTS, **given}


def _spec_of(model_name: str, settings: Mapping[str, Any], where: str) -> Parameters:
    """The parameter specification of a fit's settings (``parameters.parameters``)."""
    return parameters(
        model_name,
        settings["params"],
        bounds=settings["bounds"],
        fixed=settings["fixed"],
        initial=settings["initial"],
        where=where,
    )


def _fit_settings(
    model_name: str, spec: Parameters, settings: Mapping[str, Any], t: np.ndarray
) -> tuple[Structure, Options]:
    """The compiled structure and traced options of a fit at the sample times ``t``
    (``problem.settings``)."""
    return _settings(
        model_name,
        spec.free,
        spec.bounds,
        settings["loss"],
        settings["loss_scale_g"],
        settings["objective"],
        settings["weights"],
        settings["solver"],
        settings["max_steps"],
        settings["tolerances"],
        penalty_weight=settings["penalty_weight"],
        t=t,
    )


#: The measured metrics the models' physical guesses (``initial_params``) read.
START_METRICS = (
    "centroid_time",
    "t_dynamic_crush",
    "restitution",
    "t_end",
    "residual_crush",
    "t_peak",
    "delta_v",
    "dynamic_crush",
    "peak_accel",
)


def _start_params(model: Any, measured: dict, v0: float, mass: float | None, spec: Parameters) -> Any:
    """The model's physical guess from the measured pulse, with ``spec``'s start and fixed
    values in place."""
    guess = _compiled_initial(model.NAME)(
        {k: np.float64(measured[k]) for k in START_METRICS},
        np.float64(v0),
        np.float64(math.nan if mass is None else mass),
    )
    values = {name: float(value) for name, value in jax.device_get(guess)._asdict().items()}
    values.update(spec.initial)
    values.update(spec.fixed)
    return model.Params(**values)


def _inside(bounds: Sequence[tuple[str, float, float]], params: Any) -> bool:
    return all(low < getattr(params, name) < high for name, low, high in bounds)


def _alternate(
    bounds: Sequence[tuple[str, float, float]], start: Any, free: Sequence[str], factors: Sequence[float]
) -> Any:
    values = start._asdict()
    for i, name in enumerate(free):
        low, high = next((lo, hi) for n, lo, hi in bounds if n == name)
        factor = factors[i % len(factors)]
        if math.isfinite(high) and math.isfinite(low):  # move within the interval, logit-wise
            u = (values[name] - low) / (high - low)
            odds = (u / (1.0 - u)) ** factor if factor != 1.0 else u / (1.0 - u)
            values[name] = low + (high - low) * odds / (1.0 + odds)
        else:
            values[name] = (
                low + (values[name] - low) * factor if math.isfinite(low) else values[name] * factor
            )
    return type(start)(**values)


ParameterSpec = Mapping[str, "Parameter | float"]


def fit(
    data: Any,
    model: str,
    *,
    window: tuple[float, float] | None = None,
    cfc: int | None = 60,
    objective: str = DEFAULT_OBJECTIVE,
    weights: Mapping[str, float] | None = None,
    penalty_weight: float | None = None,
    params: ParameterSpec | None = None,
    fixed: Mapping[str, float] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    initial: Mapping[str, float] | None = None,
    loss: str | Loss = "linear",
    loss_scale_g: float = 1.0,
    solver: str | Solver = "lm",
    max_steps: int = 200,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    v0: float | None = None,
    mass: float | None = None,
    multistart: bool = True,
    rating: bool = True,
) -> FitResult:
    """Fits ``model`` (a name of :func:`fittable_models`) to a measured pulse.

    Only the model, the free parameters, the kind of each bound (finite or not), the loss and
    the solver select a compiled fit: new bounds, fixed values, windows, weights, knees,
    tolerances or step limits reuse it.

    Args:
        data: a conditioned :class:`~jaxcrash.signal.Pulse`, or a Trace / list of Traces that
            is conditioned here (bias removal and CFC ``cfc`` filter; the channels' mean).
        model: the model's registry name.
        window: the part of the record fitted, (t0, t1) in s (default: 0 to 1.3·t_end).
        cfc: the CFC filter class applied when ``data`` is traces (None: unfiltered).
        objective: what the fit minimises, a preset of ``objectives.OBJECTIVES``: "pulse"
            (acceleration), "kinematics" (velocity, crush, ΔV and X) or "joint" (all of them).
        weights: residual name ("accel", "velocity", "crush", "end_values") → weight, replacing
            the preset's.
        penalty_weight: weight of the model's own penalty where it has one (forcecrush's
            smoothness; None: the model's ``PENALTY_WEIGHT``).
        params: the parameter specification, name → :class:`~jaxcrash.fit.parameters.Parameter`
            (value, bounds, fixed) or a start value (see :func:`~jaxcrash.fit.parameters.parameters`).
        fixed: convenience, name → value a parameter is held at.
        bounds: convenience, name → (low, high) narrowing the model's domain.
        initial: convenience, name → start value overriding the physical guess.
        loss: "linear" (least squares), "soft_l1" or "cauchy", or a ``losses.Loss``.
        loss_scale_g: the robust loss's knee, in g.
        solver: "lm" (Levenberg–Marquardt), "lbfgs" or "adam" (optax), or a
            ``solvers.Solver`` such as ``Optax(optax.lbfgs())``.
        max_steps: the solver's step limit.
        tolerances: the convergence :class:`~jaxcrash.fit.solvers.Tolerances`.
        v0: impact speed in m/s (default: the pulse's).
        mass: vehicle mass in kg (default: the pulse's vehicle's).
        multistart: also try a few starts around the physical one and keep the best.
        rating: compute the ISO/TS 18571 rating of the fit.

    Returns:
        The :class:`FitResult` (its ``solution``, and the report).

    Raises:
        FitError: a fit that cannot be set up; ``error.kind`` (:class:`FitKind`) says why.
    """
    model_module, _, _ = _check_options(model, loss, solver)
    settings: dict[str, Any] = dict(
        params=params,
        fixed=fixed,
        bounds=bounds,
        initial=initial,
        loss=loss,
        loss_scale_g=loss_scale_g,
        objective=objective,
        weights=weights,
        penalty_weight=penalty_weight,
        solver=solver,
        max_steps=max_steps,
        tolerances=tolerances,
    )
    warm = None if isinstance(data, Pulse) else _warm_up_traces(model_module, data, v0, mass, settings)
    try:
        pulse = _as_pulse(data, cfc=cfc, v0=v0, mass=mass)
    except BaseException:
        if warm is not None:
            warm.join()  # never leave a compilation running behind an error
        raise
    return _fit_arrays(
        model_module,
        pulse.time_s,
        pulse.accel_mps2,
        pulse.velocity_mps,
        pulse.displacement_m,
        pulse.metrics,
        v0=pulse.impact_speed_mps if v0 is None else v0,
        mass=pulse.mass_kg if mass is None else mass,
        where=_describe(pulse),
        window=window,
        cfc=pulse.cfc,
        multistart=multistart,
        rating=rating,
        test=pulse.test_id,
        channels=pulse.channels,
        warm=warm,
        settings=settings,
    )


def fit_observations(
    traces: Sequence[Trace], model: str, *, cfc: int | None = 60, **options: Any
) -> FitResult:
    """One model fitted to several channels of one vehicle (say the left and right rear-seat
    crossmembers) as several observations of its pulse, not only their mean: the fit of their
    mean gives the values, and the spread of the channels' own fits enters the errors — the
    between-channel covariance of the parameters and derived quantities over the channels,
    divided by their number (the mean's), added to the mean fit's covariance (a random-effects
    estimate: the channels differ as a vehicle's parts do, not only by noise).

    Args:
        traces: two or more channels of one vehicle (``jaxcrash.io.Trace``).
        model: the model's registry name.
        cfc: the CFC filter class of the conditioning.
        **options: :func:`fit`'s keyword arguments; each channel is fitted on the mean's window.

    Returns:
        The mean's :class:`FitResult`, its errors widened by the spread, with ``channel_fits``
        (each channel's derived quantities, SI).

    Raises:
        FitError: fewer than two channels, or a fit that cannot be set up.
    """
    if len(traces) < 2:
        raise FitError("fit_observations needs two or more channels of one vehicle", FitKind.DATA)
    mean = fit(list(traces), model, cfc=cfc, **options)
    single = {**options, "window": mean.window_s, "rating": False}
    each = [fit([trace], model, cfc=cfc, **single) for trace in traces]
    count = len(each)
    free = mean.free
    values = np.array([[float(getattr(one.params, name)) for name in free] for one in each])
    between = np.atleast_2d(np.cov(values, rowvar=False)) / count
    covariance = mean.covariance + between
    errors = np.sqrt(np.abs(np.diag(covariance)))
    with np.errstate(invalid="ignore", divide="ignore"):
        correlation = covariance / np.outer(errors, errors)
    derived = {}
    for key, (value, error) in mean.derived.items():
        spread = np.array([one.derived[key][0] for one in each])
        extra = float(np.var(spread, ddof=1)) / count if np.all(np.isfinite(spread)) else 0.0
        derived[key] = (value, math.sqrt(error**2 + extra))
    stderr = {**mean.stderr, **{name: float(errors[i]) for i, name in enumerate(free)}}
    for name in mean.at_bound:
        stderr[name] = math.nan
    return replace(
        mean,
        stderr=stderr,
        covariance=covariance,
        correlation=correlation,
        derived=derived,
        channel_fits={
            int(trace.channel): {key: value for key, (value, _) in one.derived.items()}
            for trace, one in zip(traces, each)
        },
    )


def fit_arrays(
    t: Any,
    accel: Any,
    model: str,
    *,
    v0: float,
    mass: float | None = None,
    cfc: int | None = None,
    **options: Any,
) -> FitResult:
    """:func:`fit` for a pulse given as arrays.

    Args:
        t: sample times in s (uniform).
        accel: acceleration in m/s² (the sign convention of ``jaxcrash.models``).
        model: the model's registry name.
        v0: impact speed in m/s.
        mass: vehicle mass in kg (for the models that need it).
        cfc: the CFC filter class applied first (None: as given).
        **options: the keyword arguments of :func:`fit` (window, params, fixed, bounds, ...).

    Returns:
        The :class:`FitResult`.
    """
    model_module, _, _ = _check_options(model, options.get("loss", "linear"), options.get("solver", "lm"))
    t = np.asarray(t, float)
    accel = np.asarray(accel, float)
    if cfc is not None:
        accel = np.asarray(cfc_filter(accel, 1.0 / float(np.mean(np.diff(t))), cfc))
    _require(model_module, v0, mass, "arrays")
    velocity, crush, measured = measure(t, accel, v0=v0)
    settings = _settings_from({key: options.pop(key) for key in list(options) if key in SETTING_DEFAULTS})
    return _fit_arrays(
        model_module,
        t,
        accel,
        velocity,
        crush,
        measured,
        v0=v0,
        mass=mass,
        where="arrays",
        settings=settings,
        cfc=cfc,
        **options,
    )


def _describe(pulse: Pulse) -> str:
    """Where a fit's problem lies, for its one-line message: the channel files and curves."""
    files = ", ".join(dict.fromkeys(Path(source).name for source in pulse.sources))
    test = "" if pulse.test_id is None else f" (test {pulse.test_id})"
    return f"{files}{test} curve(s) {', '.join(map(str, pulse.channels))}"


def _fit_arrays(
    model: Any,
    t: np.ndarray,
    accel: np.ndarray,
    velocity: np.ndarray,
    crush: np.ndarray,
    measured: dict,
    *,
    v0: float,
    mass: float | None,
    where: str,
    settings: Mapping[str, Any],
    window: Sequence[float] | None = None,
    cfc: int | None = None,
    multistart: bool = True,
    rating: bool = True,
    test: Any = None,
    channels: Sequence[int] = (),
    warm: threading.Thread | None = None,
) -> FitResult:
    try:
        _require(model, v0, mass, where)
        inconsistent = pulse_check(measured, v0=v0, record_end_s=float(t[-1])).inconsistent
        if inconsistent:  # the input is wrong: a fit would only dress it up as a result
            raise FitError(
                f"{where}: the measured pulse cannot be fitted: " + "; ".join(inconsistent), FitKind.DATA
            )
        mask, window = _window_mask(t, window, measured["t_end"], where)
        spec = _spec_of(model.NAME, settings, where)
        if warm is None:
            warm = _warm_up(model, t, v0, mass, settings)
        best, best_start, structure, tried = _solve_from_starts(
            model, t, accel, crush, measured, v0, mass, where, window, spec, settings, multistart, warm
        )
    finally:
        if warm is not None:
            warm.join()  # never leave a compilation running behind a result or an error
    return _result(
        model,
        structure,
        best,
        best_start,
        measured,
        t,
        accel,
        velocity,
        crush,
        mask,
        window,
        tried,
        cfc,
        v0,
        mass,
        rating,
        test,
        channels,
    )


def _solve_from_starts(
    model: Any,
    t: np.ndarray,
    accel: np.ndarray,
    crush: np.ndarray,
    measured: dict,
    v0: float,
    mass: float | None,
    where: str,
    window: tuple[float, float],
    spec: Parameters,
    settings: Mapping[str, Any],
    multistart: bool,
    warm: threading.Thread | None,
) -> tuple[dict, Any, Structure, int]:
    """The compiled solve from the physical start (and, with ``multistart``, a few around it):
    (the best output, its start, the structure, the number of starts tried)."""
    bounds_, free = spec.bounds, spec.free
    start = _start_params(model, measured, v0, mass, spec)
    if not all(math.isfinite(value) for value in start):
        raise FitError(
            f"{where}: no physical start for {model.NAME}: the measured pulse gives "
            f"{dict(start._asdict())} (does the record show a crash pulse?); pass initial=",
            FitKind.DATA,
        )
    if not _inside(bounds_, start):
        raise FitError(
            f"{where}: the start {dict(start._asdict())} lies outside the bounds {[b for b in bounds_]}",
            FitKind.PARAMETER,
        )
    structure, options = _fit_settings(model.NAME, spec, settings, t)
    peak = (
        abs(measured["peak_accel"]) if math.isfinite(measured["peak_accel"]) else float(np.max(np.abs(accel)))
    )
    crush_scale = (
        measured["dynamic_crush"]
        if math.isfinite(measured["dynamic_crush"])
        else float(np.max(np.abs(crush)))
    )
    # Padded to its length bucket, a record shares the compiled solve with every record of
    # lengths in the bucket; the padding lies after the record's end, outside the window.
    t_bucket, (accel_bucket,) = _bucketed(t, np.asarray(accel, float))
    data = Measured(
        accel=accel_bucket,
        v0=np.float64(v0),
        mass=np.float64(math.nan if mass is None else mass),
        peak=np.float64(peak),
        dynamic_crush=np.float64(crush_scale),
        window=np.asarray(window, float),
        record_end=np.float64(t[-1]),
    )
    solve = compiled_solve(structure)
    if warm is not None:
        warm.join()  # its compilation is this fit's: wait rather than compile it twice
    starts = [start] + (
        [_alternate(bounds_, start, free, f) for f in START_FACTORS[1:]] if multistart else []
    )
    best, best_start = None, start
    for candidate in starts:
        if not _inside(bounds_, candidate):
            continue
        out = jax.device_get(solve(options, t_bucket, data, candidate))
        better = best is None or (bool(out["converged"]), -float(out["cost"])) > (
            bool(best["converged"]),
            -float(best["cost"]),
        )
        if better and math.isfinite(float(out["cost"])):
            best, best_start = out, candidate
    if best is None:
        raise FitError(f"{where}: no start gave a finite {model.NAME} residual", FitKind.DATA)
    return best, best_start, structure, len(starts)


#: The fewest pre-impact samples that measure a channel's noise (its RMS and correlation).
MIN_NOISE_SAMPLES = 200


def _channel_noise(t: np.ndarray, accel: np.ndarray) -> tuple[float, float] | None:
    """(RMS in m/s², n/n_eff) of the channel's noise before the impact (t < 0), as the fit's
    noise model measures residuals (``problem.noise_autocovariance``); None when the record
    has fewer than :data:`MIN_NOISE_SAMPLES` before the impact."""
    before = np.asarray(accel, float)[np.asarray(t) < 0.0]
    if before.size < MIN_NOISE_SAMPLES:
        return None
    before = before - before.mean()
    gamma, inflation = noise_autocovariance(before, float(before.size), xp=np)
    return math.sqrt(float(gamma[0])), float(inflation)


def _result(
    model: Any,
    structure: Structure,
    out: dict,
    start: Any,
    measured: dict,
    t: np.ndarray,
    accel: np.ndarray,
    velocity: np.ndarray,
    crush: np.ndarray,
    mask: np.ndarray,
    window: tuple[float, float],
    starts_tried: int,
    cfc: int | None,
    v0: float,
    mass: float | None,
    rating: bool,
    test: Any,
    channels: Sequence[int],
) -> FitResult:
    params = model.Params(*(float(value) for value in out["params"]))
    noise = _channel_noise(t, accel) or (
        float(out["rmse_g"]) * STANDARD_GRAVITY,
        float(out["variance_inflation"]),
    )
    covariance = np.asarray(out["covariance"], float)
    errors = np.sqrt(np.abs(np.diag(covariance)))
    stderr = {name: 0.0 for name in model.Params._fields}
    stderr.update({name: float(errors[i]) for i, name in enumerate(structure.free)})
    with np.errstate(invalid="ignore", divide="ignore"):
        correlation = covariance / np.outer(errors, errors)
    keys = derived_keys(model.NAME)
    derived = {key: (float(out["derived"][i]), float(out["derived_stderr"][i])) for i, key in enumerate(keys)}
    fitted = tuple(np.asarray(q, float)[: t.size] for q in out["fitted"])
    inside = mask > 0
    iso = iso18571_rating(t[inside], accel[inside], fitted[2][inside]) if rating else None
    solution = Solution(
        params=params,
        status=Status(int(out["reason"])),
        cost=float(out["cost"]),
        steps=int(out["steps"]),
        rmse_g=float(out["rmse_g"]),
        r_squared=float(out["r_squared"]),
    )
    assert solution.converged == bool(out["converged"])  # converged ⇔ a positive reason
    return FitResult(
        model=model.NAME,
        solution=solution,
        free=structure.free,
        stderr=stderr,
        covariance=covariance,
        correlation=correlation,
        rank=int(out["rank"]),
        at_bound=tuple(name for name, flag in zip(structure.free, out["at_bound"]) if flag),
        derived=derived,
        iso18571=iso,
        reason=_reason(solution.status, params, stderr, derived, structure.free, float(t[-1])),
        starts_tried=starts_tried,
        start=start,
        window_s=window,
        n_samples=int(inside.sum()),
        cfc=cfc,
        loss=structure.loss.name,
        solver=structure.solver.name,
        v0_mps=float(v0),
        mass_kg=None if mass is None else float(mass),
        variance_inflation=float(out["variance_inflation"]),
        measured=measured_quantities(measured, t=t, accel=accel, v0=float(v0), noise=noise),
        noise=noise,
        test=test,
        channels=tuple(channels),
        time_s=t,
        measured_accel_mps2=accel,
        measured_velocity_mps=velocity,
        measured_crush_m=crush,
        fitted=fitted,
    )


def _reason(
    status: Status, params: Any, stderr: dict, derived: dict, free: Sequence[str], record_end: float
) -> str:
    """``status.message``, with the numbers of the broken plausibility rule (``problem``)."""
    value = {key: v for key, (v, _) in derived.items()}
    details: dict[Status, Callable[[], str]] = {
        Status.NONFINITE_PARAMS: lambda: f"{dict(params._asdict())}",
        Status.NONFINITE_ERRORS: lambda: ", ".join(
            f"σ({name}) = {stderr[name]:g}" for name in free if not math.isfinite(stderr[name])
        ),
        Status.INFINITE_CHARACTERISTICS: lambda: ", ".join(
            f"{key} = {v:g}" for key, v in value.items() if math.isinf(v)
        ),
        Status.BAD_RESTITUTION: lambda: f"ε = {value['restitution']:.4g}",
        Status.NEGATIVE_CRUSH: lambda: (
            f"C = {value['residual_crush'] * 1e3:.4g} mm (X = {value['dynamic_crush'] * 1e3:.4g} mm)"
        ),
        Status.EXCESS_DELTA_V: lambda: f"ΔV = {value['delta_v']:.4g} m/s",
        Status.BEYOND_RECORD: lambda: (
            f"t_X = {value['t_dynamic_crush']:.4g} s, t_end = {value['t_end']:.4g} s; "
            f"the record ends at {record_end:.4g} s"
        ),
    }
    return status.message + (f": {details[status]()}" if status in details else "")


def fit_batch(
    t: Any,
    accel: Any,
    *,
    v0: Any,
    mass: Any = None,
    model: str,
    window: tuple[float, float] | None = None,
    cfc: int | None = None,
    params: ParameterSpec | None = None,
    fixed: Mapping[str, float] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    loss: str | Loss = "linear",
    loss_scale_g: float = 1.0,
    objective: str = DEFAULT_OBJECTIVE,
    weights: Mapping[str, float] | None = None,
    penalty_weight: float | None = None,
    solver: str | Solver = "lm",
    max_steps: int = 200,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    chunk_size: int = 32,
    block_size: int = 4096,
    steps_per_round: int = 1,
    dtype: Any = None,
    devices: Sequence[Any] | None = None,
    progress: bool | None = None,
) -> BatchFitResult:
    """Fits ``model`` to N equal-length traces, ``chunk_size`` traces per compiled, vmapped call.

    Each trace gets its own physical start and (by default) its own window 0 to 1.3·t_end.
    Levenberg–Marquardt runs in rounds of ``steps_per_round`` steps: after each round the traces
    that have converged are set aside and the rest are packed into fresh chunks, so a batch
    costs the sum of its members' steps rather than N × the slowest member's (a vmapped loop
    runs until its last member stops). Memory stays bounded: ``block_size`` traces are held at a
    time. A physical start outside narrowed bounds is moved just inside them. As in :func:`fit`,
    bounds, fixed values, the window and the other numbers are traced: new values reuse the
    compiled chunk functions. The chunks run through :func:`jaxcrash.batching.map_chunked`.

    Args:
        t: sample times (M,) in s, shared by the traces.
        accel: accelerations (N, M) in m/s².
        v0: impact speeds in m/s, a scalar or length N.
        mass: vehicle masses in kg, a scalar or length N (for the models that need it).
        model: the model's registry name.
        window: the fit window (t0, t1) in s for every trace (default: each trace's own).
        cfc: the CFC filter class applied first (None: as given).
        params: the parameter specification (as in :func:`fit`; no start values: every trace
            starts from its own physical guess).
        fixed: convenience, name → value a parameter is held at.
        bounds: convenience, name → (low, high) narrowing the model's domain.
        loss: as in :func:`fit`.
        loss_scale_g: the robust loss's knee, in g.
        objective: as in :func:`fit`.
        weights: as in :func:`fit`.
        penalty_weight: as in :func:`fit`.
        solver: as in :func:`fit`.
        max_steps: the solver's step limit.
        tolerances: the convergence tolerances.
        chunk_size: traces per compiled call.
        block_size: traces held at a time.
        steps_per_round: Levenberg–Marquardt steps between repacking the running traces.
        dtype: the computation's float type, by default JAX's (float64 with jax_enable_x64,
            else float32); float32 tolerances are floored at a few ulps, and its parameters
            agree with float64 fits to about 1e-4.
        devices: where the chunks run, round-robin (default: ``jax.local_devices()``; a CPU
            is one device unless JAX starts with XLA_FLAGS=--xla_force_host_platform_device_count=N).
        progress: draw a progress bar on stderr (default: when stderr is a terminal and N > block).

    Returns:
        The :class:`BatchFitResult`, arrays over the traces.

    Raises:
        FitError: a batch that cannot be set up; ``error.kind`` (:class:`FitKind`) says why.
    """
    model_module, _, solver = _check_options(model, loss, solver)
    dtype = np.dtype(jnp.result_type(float) if dtype is None else dtype)
    t_given = np.asarray(t, np.float64)  # whether they are a grid: before rounding to dtype
    t = t_given.astype(dtype)
    # Read block by block (a memory-mapped array streams through: only a block is converted
    # and held at a time).
    accel = accel if isinstance(accel, np.ndarray) and accel.ndim == 2 else np.atleast_2d(np.asarray(accel))
    n, m = accel.shape
    if t.shape != (m,):
        raise FitError(f"t has shape {t.shape} but accel has {m} samples per trace", FitKind.DATA)
    v0 = np.broadcast_to(np.asarray(v0, dtype), (n,))
    mass_array = np.broadcast_to(np.asarray(math.nan if mass is None else mass, dtype), (n,))
    bad = ~((v0 >= SPEED_RANGE_MPS[0]) & (v0 <= SPEED_RANGE_MPS[1]))
    if bad.any():
        raise FitError(
            f"fit_batch: impact speed v0 = {v0[np.argmax(bad)]!r} m/s (trace {int(np.argmax(bad))}) is "
            f"outside the accepted range, {SPEED_RANGE_MPS[0]:.3g} to {SPEED_RANGE_MPS[1]:.4g} m/s",
            FitKind.DATA,
        )
    if mass is None and model_module.NEEDS_MASS:
        raise FitError(f"fit_batch: the {model} model needs a vehicle mass per trace (kg)", FitKind.DATA)
    bad = ~((mass_array >= MASS_RANGE_KG[0]) & (mass_array <= MASS_RANGE_KG[1]))
    if mass is not None and bad.any():
        raise FitError(
            f"fit_batch: vehicle mass {mass_array[np.argmax(bad)]!r} kg (trace {int(np.argmax(bad))}) "
            f"is outside the accepted range, {MASS_RANGE_KG[0]:g} to {MASS_RANGE_KG[1]:g} kg",
            FitKind.DATA,
        )

    spec = parameters(model, params, bounds=bounds, fixed=fixed, where="fit_batch")
    if spec.initial:
        raise FitError(
            f"fit_batch: start values {spec.initial} are not taken; every trace starts from its own "
            "physical guess (fix the parameters instead, or fit them one by one)",
            FitKind.PARAMETER,
        )
    free = spec.free
    if window is not None:
        _check_window(t, window, "fit_batch")
    structure, options = _settings(
        model,
        free,
        spec.bounds,
        loss,
        loss_scale_g,
        objective,
        weights,
        solver,
        max_steps,
        tolerances,
        dtype,
        penalty_weight=penalty_weight,
        t=t_given,
    )
    fixed_values = np.array([spec.fixed[name] for name in _fixed_names(structure)], dtype)
    chunk = max(1, min(int(chunk_size), n))
    block = max(chunk, int(block_size) // chunk * chunk)
    prepare = _compiled_prepare(structure, window is None)
    window_array = np.asarray(window if window is not None else (0.0, 0.0), dtype)
    devices = list(devices) if devices is not None else jax.local_devices()

    def prepare_chunk(t_device: Any, part: tuple) -> Any:
        return prepare(options, fixed_values, t_device, *part, window_array)

    outputs, starts = [], []
    with progress_bar(n, "fit_batch", enabled=wants_progress(progress, n > block)) as bar:
        for begin in range(0, n, block):
            rows = slice(begin, min(begin + block, n))
            block_accel = np.asarray(accel[rows], dtype)
            if cfc is not None:
                block_accel = np.asarray(
                    cfc_filter(block_accel, 1.0 / float(np.mean(np.diff(t))), cfc), dtype
                )
            scalars, start, state, refusal = map_chunked(
                prepare_chunk, (block_accel, v0[rows], mass_array[rows]), chunk, shared=t, devices=devices
            )
            if isinstance(solver, LevenbergMarquardt):
                out = _solve_in_rounds(
                    structure,
                    options,
                    t,
                    (block_accel, scalars, start, state),
                    chunk,
                    steps_per_round,
                    devices,
                )
            else:
                out = map_chunked(
                    _with_options(compiled_batch_solve(structure), options),
                    (block_accel, scalars, start),
                    chunk,
                    shared=t,
                    devices=devices,
                )
            # A trace `fit` would refuse (no pulse, an impact speed the pulse contradicts, a window
            # without pulse) is never converged; Levenberg–Marquardt already stopped it at its start.
            refused = refusal != 0
            out["converged"] = out["converged"] & ~refused
            out["reason"] = np.where(refused, refusal, out["reason"])
            outputs.append(out)
            starts.append(start)
            bar.update(block_accel.shape[0])

    out = {key: np.concatenate([o[key] for o in outputs]) for key in outputs[0]}
    start_all = dict(zip(model_module.Params._fields, np.concatenate(starts).T))
    names = model_module.Params._fields
    errors = np.sqrt(np.abs(np.diagonal(out["covariance"], axis1=1, axis2=2)))
    stderr = {name: np.zeros(n) for name in names}
    stderr.update({name: errors[:, i] for i, name in enumerate(free)})
    keys = derived_keys(model)
    return BatchFitResult(
        model=model,
        free=free,
        params={name: out["params"][:, i] for i, name in enumerate(names)},
        stderr=stderr,
        derived={key: out["derived"][:, i] for i, key in enumerate(keys)},
        derived_stderr={key: out["derived_stderr"][:, i] for i, key in enumerate(keys)},
        variance_inflation=out["variance_inflation"],
        rmse_g=out["rmse_g"],
        r_squared=out["r_squared"],
        cost=out["cost"],
        iterations=out["steps"],
        converged=out["converged"],
        reason=out["reason"],
        start=start_all,
    )


def _with_options(fn: Callable[..., Any], options: Options, *after: Any) -> Callable[[Any, tuple], Any]:
    """``call(t, part) = fn(options, t, *part, *after)``: a compiled batch stage as
    :func:`~jaxcrash.batching.map_chunked` calls it (``t`` shared, ``part`` one chunk)."""

    def call(t: Any, part: tuple) -> Any:
        return fn(options, t, *part, *after)

    return call


def _solve_in_rounds(
    structure: Structure,
    options: Options,
    t: np.ndarray,
    block: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    chunk: int,
    steps_per_round: int,
    devices: Sequence[Any],
) -> dict[str, np.ndarray]:
    """Advances the still-running members of ``block`` (acceleration, scalars, start, state)
    ``steps_per_round`` steps at a time, packing them into full chunks; once they fit in one
    chunk, runs that chunk to completion in one call (a few stragglers are not worth a round
    trip per step). All per-trace arrays are packed (``problem.pack_*``): gathering and
    scattering are plain NumPy indexing."""
    advance, finish = compiled_batch_rounds(structure)
    accel, scalars, start, state = block
    active = np.flatnonzero(state_reason(state) == 0)
    while active.size:
        last = active.size <= chunk
        steps = int(options.max_steps) if last else steps_per_round
        advanced = map_chunked(
            _with_options(advance, options, steps),
            (accel, scalars, start, state),
            _straggler_chunk(chunk) if last else chunk,
            rows=active,
            shared=t,
            devices=devices,
        )
        state = _scatter(state, active, advanced)
        active = active[state_reason(advanced) == 0]
    return map_chunked(
        _with_options(finish, options), (accel, scalars, start, state), chunk, shared=t, devices=devices
    )


def _straggler_chunk(chunk: int) -> int:
    """The chunk the last few running traces finish in: a quarter of ``chunk`` (a vmapped loop
    computes every lane until its slowest stops, so a full chunk of padding would cost each of
    the stragglers' steps four times over)."""
    return max(1, chunk // 4)


def _scatter(whole: np.ndarray, idx: np.ndarray, part: np.ndarray) -> np.ndarray:
    whole = np.array(whole)
    whole[idx] = part
    return whole


def _fixed_names(structure: Structure) -> tuple[str, ...]:
    """The parameters ``structure`` holds fixed, in Params order (the order of the fixed values)."""
    return tuple(name for name in get_model(structure.model).Params._fields if name not in structure.free)


@lru_cache(maxsize=CACHE_SIZE)
def _compiled_prepare(structure: Structure, default_window: bool) -> Callable[..., Any]:
    """Per-chunk set-up under jit, ``(options, fixed_values, t, accel, v0, mass, window)``:
    measured kinematics, metrics, windows, physical starts (fixed values, traced, in
    :func:`_fixed_names` order), (Levenberg–Marquardt) the solver's start states, and the
    code of the reason ``fit`` would refuse each trace for (0 for none; its
    Levenberg–Marquardt state starts stopped there)."""
    model = cast(FittableModel, get_model(structure.model))
    fixed_names = _fixed_names(structure)

    def one(options, fixed_values, t, accel, v0, mass, window):
        velocity, crush = kinematics(t, accel, v0=v0)
        measured = pulse_metrics(t, accel, v0=v0, kinematics_=(velocity, crush))
        end = jnp.where(jnp.isfinite(measured["t_end"]), WINDOW_END_FACTOR * measured["t_end"], t[-1])
        t0, t1 = (0.0, jnp.minimum(end, t[-1])) if default_window else (window[0], window[1])
        start: Any = model.initial_params(measured, v0=v0, mass=mass if model.NEEDS_MASS else None)
        start = start._replace(
            **{name: fixed_values[i].astype(accel.dtype) for i, name in enumerate(fixed_names)}
        )
        maps = bijections(structure, options)
        start = start._replace(
            **{name: maps[name].clip_inside(getattr(start, name)) for name in structure.free}
        )
        peak = jnp.abs(measured["peak_accel"])
        crush_scale = jnp.where(
            jnp.isfinite(measured["dynamic_crush"]), measured["dynamic_crush"], jnp.max(jnp.abs(crush))
        )
        data = Measured(
            accel=accel,
            v0=v0,
            mass=mass,
            peak=peak,
            dynamic_crush=crush_scale,
            window=jnp.stack([jnp.asarray(t0, accel.dtype), jnp.asarray(t1, accel.dtype)]),
            record_end=t[-1].astype(accel.dtype),
        )
        broken = violations(measured, v0)
        speed = jnp.any(jnp.stack([broken[rule] for rule in INCONSISTENT if rule != "no_deceleration"]))
        held = jnp.sum(_pulse_samples(t, data.window, measured["t_end"]))
        refusal = jnp.select(
            [broken["no_deceleration"], speed, held < MIN_WINDOW_SAMPLES],
            [Status.NO_DECELERATION, Status.INCONSISTENT_PULSE, Status.EMPTY_WINDOW],
            0,
        ).astype(jnp.int32)
        packed = None
        if isinstance(structure.solver, LevenbergMarquardt):
            state = lm_start(structure, options, t, data, start)
            packed = pack_state(state._replace(reason=jnp.where(refusal != 0, refusal, state.reason)))
        return pack_measured(data)[1], jnp.stack(list(start)), packed, refusal

    return jax.jit(jax.vmap(one, in_axes=(None, None, None, 0, 0, 0, None)))
