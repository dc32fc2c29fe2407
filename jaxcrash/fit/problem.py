"""Fitting layer, the least-squares problem and its compiled solve: residuals of a model against
one measured pulse, the solver run on them, and the uncertainties at the optimum — as one pure
function of arrays (``solve``), so that a single fit and a vmapped batch share it.

Residuals (all in g-equivalents, zero outside the fit window's mask):

- acceleration (weight w_a): w_a·(a_model − a_measured)/g;
- velocity (weight w_v): w_v·G·(v_model − v_measured)/v0;
- crush (weight w_x): w_x·G·(x_model − x_measured)/X_measured;
- end values (weight w_e): w_e·G·√n·(ΔV_model − ΔV_measured)/v0 and
  w_e·G·√n·(X_model − X_measured)/X_measured, the model's ΔV and X over the whole record (its
  last sample, its largest crush: its pulse may end after the window) against the measured
  velocity change at the window's end and its peak crush: each weighs as the velocity or crush
  series would with every one of its n samples off by that fraction;
- a model's own ``penalty`` where it has one (weight w_p, default its ``PENALTY_WEIGHT``: a
  prior on its parameters, in g; forcecrush's smoothness),

(measured velocity and crush integrated from the measured acceleration, ``signal.kinematics``)

with G = |peak measured acceleration|/g, so a 1 % error in velocity or crush weighs as much as
an acceleration error of 1 % of the peak. Robust losses replace each residual r by ρ-scaled
r̃ with ½r̃² = ρ(r) (soft-L1: ρ = 2f²(√(1 + (r/f)²) − 1)/2, Cauchy: ρ = f²·ln(1 + (r/f)²)/2,
f the knee in g; ``losses``), which keeps the problem a sum of squares for Levenberg–Marquardt.

What is compiled and what is data: a :class:`Structure` (model, free parameters, the kind of
each bound, loss and solver objects, which residuals) is static and keys the compiled
functions, whose caches hold the last ``CACHE_SIZE`` structures; every number a user varies
(bounds, knee, weights, tolerances, step limit, and the window, start and fixed values with
the data) is an :class:`Options` or data argument, traced, so changing it never recompiles.

Uncertainty (least squares with correlated residuals): the measured acceleration's noise is
modelled by the acceleration residuals' autocovariance γ over its main lobe
(:func:`noise_autocovariance`; a filtered channel's residuals are correlated over milliseconds,
and errors that assume white residuals are several times too small there), and
cov(z) = H⁺ S H⁺ · n/(n − κp) in the solver's unknowns at the optimum — H = JᵀJ (the one
Levenberg–Marquardt carries), S = uᵀΓu the score's covariance with u = (∂r/∂a_measured)ᵀJ, so
velocity and crush residuals, integrals of the same noise, are counted as such
(:func:`score_covariance`), κ = n/n_eff — mapped to the physical parameters through dp/dz (the
delta method). The rank check uses the eigenvalues of JᵀJ scaled to unit diagonal — the squared
singular values of the column-scaled Jacobian — against ``RANK_RTOL``² × the largest; a rank
below the number of free parameters off their bounds marks them not identifiable, with NaN
errors for the parameters
in the null direction. A parameter driven onto a bound is flagged (``at_bound``), has no error
and counts as fixed for the others'. Derived quantities' variances follow by the delta
method, gᵀ cov g with g from ``jax.jacfwd``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from functools import lru_cache, partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..compilation import quick_jit
from ..models import CHARACTERISTIC_UNITS
from ..models import get as get_model
from ..signal import kinematics, violations
from ..units import STANDARD_GRAVITY
from . import small_linalg
from .bijections import Bijection, kind_of
from .losses import LOSSES_BY_NAME, Linear, Loss
from .solvers import (
    DEFAULT_TOLERANCES,
    SOLVERS_BY_NAME,
    LevenbergMarquardt,
    LMState,
    Solver,
    SolverOutput,
    Status,
    Tolerances,
    lm_init,
    lm_output,
    lm_run,
)

Array = jax.Array
#: A number array as the problem holds it: NumPy on the host, a (traced) JAX array inside jit.
Numbers = Any

#: The names of the losses and solvers (the command line's choices).
LOSSES = tuple(LOSSES_BY_NAME)
SOLVERS = tuple(SOLVERS_BY_NAME)
#: How many structures each cache of compiled functions keeps (a structure is a model, its
#: free parameters, bound kinds, loss and solver: few per session; floats never add one).
CACHE_SIZE = 32
#: Singular values of the column-scaled Jacobian below this fraction of the largest count as
#: zero in the rank check (a condition number beyond 1e5: the data cannot separate the
#: parameters; float64 rounding alone sits near 1e-8 on the singular values).
RANK_RTOL = 1e-5
#: An unknown beyond ±this has pushed its parameter onto a bound (e^−25 ≈ 1e−11 relative).
AT_BOUND_Z = 25.0
#: A fitted t_X or t_end beyond this multiple of the record's end time is no pulse the record
#: shows (a spring that never returns, a triangle that never ends).
FAR_BEYOND_RECORD = 2.0


class Structure(NamedTuple):
    """What fixes the compiled problem (hashable, static under jit; no float a user varies):
    the model, its free parameters, the kind of each parameter's bounds in Params order
    (``bijections.kind_of``), the loss and solver, whether velocity, crush and end-value
    residuals are added, and whether the model is evaluated on the samples' uniform grid
    (:func:`samples_on_grid`)."""

    model: str
    free: tuple[str, ...]
    kinds: tuple[str, ...]
    loss: Loss = Linear()
    solver: Solver = LevenbergMarquardt()
    velocity: bool = False
    crush: bool = False
    end_values: bool = False
    on_grid: bool = False


class Options(NamedTuple):
    """The numbers of a fit, as arrays (a pytree, traced: new values reuse the compiled
    problem): bounds ``low``, ``high`` of every parameter (Params order), the robust loss's
    knee (g), the acceleration, velocity, crush and model-penalty weights, the step limit and
    the tolerances."""

    low: Numbers
    high: Numbers
    loss_scale_g: Numbers
    accel_weight: Numbers
    velocity_weight: Numbers
    crush_weight: Numbers
    end_value_weight: Numbers
    penalty_weight: Numbers
    max_steps: Numbers
    tolerances: Tolerances


def settings(
    model: str,
    free: Iterable[str],
    bounds: Sequence[tuple[str, float, float]],
    *,
    loss: Loss,
    solver: Solver,
    loss_scale_g: float = 1.0,
    accel_weight: float = 1.0,
    velocity_weight: float = 0.0,
    crush_weight: float = 0.0,
    end_value_weight: float = 0.0,
    penalty_weight: float | None = None,
    max_steps: int = 200,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    dtype: Any = float,
    on_grid: bool = False,
) -> tuple[Structure, Options]:
    """Splits a fit's settings into the static and the traced part.

    Args:
        model: The model name.
        free: The free parameters.
        bounds: (name, low, high) for every parameter in Params order.
        loss: The robust loss object.
        solver: The solver object.
        loss_scale_g: The robust loss's knee (g).
        accel_weight: The weight of the acceleration residuals.
        velocity_weight: The weight of the velocity residuals (0: none).
        crush_weight: The weight of the crush residuals (0: none).
        end_value_weight: The weight of the ΔV and peak-crush residuals (0: none).
        penalty_weight: The weight of the model's ``penalty`` (None: its ``PENALTY_WEIGHT``).
        max_steps: The solver's step limit.
        tolerances: The solver's tolerances.
        dtype: The float type of the options' arrays.
        on_grid: Evaluate the model on the samples' uniform grid (:func:`samples_on_grid`).

    Returns:
        (:class:`Structure`, :class:`Options`).
    """
    lows, highs = (np.array([bound[k] for bound in bounds], dtype) for k in (1, 2))
    structure = Structure(
        model=model,
        free=tuple(free),
        kinds=tuple(kind_of(b[1], b[2]) for b in bounds),
        loss=loss,
        solver=solver,
        velocity=bool(velocity_weight),
        crush=bool(crush_weight),
        end_values=bool(end_value_weight),
        on_grid=bool(on_grid),
    )
    options = Options(
        low=lows,
        high=highs,
        loss_scale_g=np.asarray(loss_scale_g, dtype),
        accel_weight=np.asarray(accel_weight, dtype),
        velocity_weight=np.asarray(velocity_weight, dtype),
        crush_weight=np.asarray(crush_weight, dtype),
        end_value_weight=np.asarray(end_value_weight, dtype),
        penalty_weight=np.asarray(
            getattr(_model(model), "PENALTY_WEIGHT", 0.0) if penalty_weight is None else penalty_weight, dtype
        ),
        max_steps=np.asarray(max_steps, np.int32),
        tolerances=Tolerances._make(np.asarray(value, dtype) for value in tolerances),
    )
    return structure, options


class Measured(NamedTuple):
    """One measured pulse (arrays; a batch stacks them) on sample times ``t`` that are passed
    beside it (a batch shares them): acceleration (m/s²), impact speed v0 (m/s), mass (kg; NaN
    when unknown and not needed), |peak| (m/s²) and dynamic crush X (m) as residual scales,
    the fit window (t0, t1) in s, and the time of the record's last sample (s; samples after
    it, padding a record to its length bucket, lie outside every window). Velocity and crush
    are integrated from the acceleration when their residuals are asked for; nothing else is
    stored per trace, so a batch moves one array per trace."""

    accel: Numbers
    v0: Numbers
    mass: Numbers
    peak: Numbers
    dynamic_crush: Numbers
    window: Numbers
    record_end: Numbers


def _model(name: str) -> Any:
    """The model module (typed loosely: its ``Params`` is a NamedTuple class of its own)."""
    return get_model(name)


def window_mask(t: Array, data: Measured) -> Array:
    """1.0 on the samples inside the fit window, 0.0 outside.

    Args:
        t: The sample times (s).
        data: The measured pulse, with its window (t0, t1).

    Returns:
        The mask, in the dtype of the acceleration.
    """
    return ((t >= data.window[0]) & (t <= data.window[1])).astype(data.accel.dtype)


def default_bounds(model_name: str) -> tuple[tuple[str, float, float], ...]:
    """(name, low, high) of every parameter, in Params order, from the model's own ``BOUNDS``.

    Args:
        model_name: The model's name in the registry.

    Returns:
        (name, low, high) per parameter.
    """
    model = _model(model_name)
    return tuple(
        (name, float(model.BOUNDS[name][0]), float(model.BOUNDS[name][1])) for name in model.Params._fields
    )


def bijections(structure: Structure, options: Options) -> dict[str, Bijection]:
    """The reparametrisation of each parameter: its kind from ``structure``, its bounds from
    ``options``.

    Args:
        structure: The static settings (model, kinds of the bounds).
        options: The traced settings (bounds).

    Returns:
        The bijection of each parameter, by name.
    """
    names = _model(structure.model).Params._fields
    return {
        name: Bijection(kind, options.low[i], options.high[i])
        for i, (name, kind) in enumerate(zip(names, structure.kinds))
    }


def derived_quantities(model: Any, params: Any, *, v0: Any, mass: Any) -> dict[str, Array]:
    """The model's characteristics, plus its ``extra_quantities`` where it defines them
    (e.g. Macmillan's β0, K, K_r; Kelvin's ζ and natural frequency).

    Args:
        model: The model module.
        params: The model's ``Params``.
        v0: The impact speed (m/s).
        mass: The mass (kg).

    Returns:
        Each quantity, by key.
    """
    values = dict(model.characteristics(params, v0=v0, mass=mass))
    extra = getattr(model, "extra_quantities", None)
    if extra is not None:
        values.update(extra(params, v0=v0, mass=mass))
    return values


def implausibility(
    t: Array, data: Measured, z: Array, params: Any, variances: Array, at_bound: Array, quantities: dict
) -> Array:
    """The reason code of the first plausibility rule a fit breaks, 0 if none: its unknowns or
    parameters not finite; a free parameter off its bounds without a finite variance (not
    identifiable; one on a bound has none by design); ε outside [0, 1] (3.62), C < 0 or
    |ΔV| > 2·v0 (3.76; ``signal.plausibility.violations``); a characteristic infinite; t_X or
    t_end beyond ``FAR_BEYOND_RECORD`` × the record's end. A NaN characteristic (t_X of a pulse
    that only just fails to stop the vehicle) is undefined, reported as such, not a failure.
    Traced, for a batch as for one fit.

    Args:
        t: The sample times (s).
        data: The measured pulse.
        z: The solver's unknowns at the optimum.
        params: The fitted ``Params``.
        variances: The variances of the free parameters.
        at_bound: Per free parameter, whether it was driven onto a bound.
        quantities: The derived quantities (:func:`derived_quantities`).

    Returns:
        The :class:`Status` code of the first rule broken (int32), 0 if none.
    """
    characteristics = jnp.stack([quantities[key] for key in CHARACTERISTIC_UNITS])
    broken = violations(quantities, data.v0)
    beyond = FAR_BEYOND_RECORD * data.record_end
    return jnp.select(
        [
            ~(jnp.all(jnp.isfinite(z)) & jnp.all(jnp.isfinite(jnp.stack(list(params))))),
            ~jnp.all(jnp.isfinite(variances) | at_bound),
            broken["restitution"] | broken["no_deceleration"],
            broken["residual_crush"],
            broken["delta_v"],
            jnp.any(jnp.isinf(characteristics)),
            (quantities["t_dynamic_crush"] > beyond) | (quantities["t_end"] > beyond),
        ],
        [
            Status.NONFINITE_PARAMS,
            Status.NONFINITE_ERRORS,
            Status.BAD_RESTITUTION,
            Status.NEGATIVE_CRUSH,
            Status.EXCESS_DELTA_V,
            Status.INFINITE_CHARACTERISTICS,
            Status.BEYOND_RECORD,
        ],
        0,
    ).astype(jnp.int32)


def _physical(structure: Structure, options: Options, start, scales: dict, z: Array):
    """Params from the unknowns z of the free parameters; fixed ones stay at the start."""
    model = _model(structure.model)
    maps = bijections(structure, options)
    values = dict(start._asdict())
    for i, name in enumerate(structure.free):
        values[name] = maps[name].to_p(z[i], scales[name])
    return model.Params(**values)


def _model_mass(structure: Structure, data: Measured):
    return data.mass if _model(structure.model).NEEDS_MASS else None


def _model_response(structure: Structure, t: Array, data: Measured, params) -> tuple[Array, Array, Array]:
    """The model's (x, v, a) at ``t`` for ``params``."""
    program = _grid_response_program if structure.on_grid else _response_program
    return program(structure.model)(params, t, data.v0, _model_mass(structure, data))


@lru_cache(maxsize=CACHE_SIZE)
def _response_program(model_name: str) -> Callable[..., tuple[Array, Array, Array]]:
    """The model's ``response`` as a function JAX traces once per fit program and reuses (its
    evaluations, derivatives and pull-backs are transformations of the one trace)."""
    model = _model(model_name)
    return jax.jit(lambda params, t, v0, mass: model.response(params, t, v0=v0, mass=mass))


@lru_cache(maxsize=CACHE_SIZE)
def _grid_response_program(model_name: str) -> Callable[..., tuple[Array, Array, Array]]:
    """The model's ``response_on_grid`` at the samples ``t`` (a uniform grid: ``response``'s
    values to rounding, without a transcendental function per sample and per Jacobian column),
    traced once per fit program as :func:`_response_program`."""
    model = _model(model_name)

    def on_grid(params, t, v0, mass):
        n = t.shape[0]
        return model.response_on_grid(params, n, (t[-1] - t[0]) / (n - 1), v0=v0, mass=mass, t=t)

    return jax.jit(on_grid)


#: Sample times within this fraction of a step of a uniform grid count as on it: the model
#: moves by about this fraction of one step's change between the two, rounding (a clock read
#: from text rounded to a few digits of the step is not on it, and is evaluated as it stands).
GRID_RTOL = 1e-9


def samples_on_grid(model_name: str, t: Numbers) -> bool:
    """Whether a fit of ``model_name`` at the sample times ``t`` evaluates the model on their
    grid: the model has ``response_on_grid`` and t_k = t_0 + k·Δt within ``GRID_RTOL``·Δt.

    Args:
        model_name: The model's name in the registry.
        t: The sample times (s), host-side.

    Returns:
        Whether the fit's :class:`Structure` has ``on_grid``.
    """
    if not hasattr(_model(model_name), "response_on_grid"):
        return False
    t = np.asarray(t, np.float64)
    if t.ndim != 1 or t.size < 2:
        return False
    step = (t[-1] - t[0]) / (t.size - 1)
    grid = t[0] + np.arange(t.size) * step
    return bool(step > 0 and np.max(np.abs(t - grid)) <= GRID_RTOL * step)


def _measured_kinematics(structure: Structure, t: Array, data: Measured) -> tuple[Array, Array] | None:
    """(velocity, crush) integrated from the measured acceleration where the residuals compare
    them, else None: computed once per fit, outside the solver's loop (they do not depend on
    the unknowns)."""
    if structure.velocity or structure.crush or structure.end_values:
        return _kinematics(t, data.accel, data.v0)
    return None


#: ``kinematics``, traced once per program and reused (as :func:`_response_program`).
_kinematics = jax.jit(lambda t, accel, v0: kinematics(t, accel, v0=v0))


def _residuals(
    structure: Structure,
    options: Options,
    t: Array,
    data: Measured,
    params,
    response: tuple[Array, Array, Array],
    measured: tuple[Array, Array] | None,
) -> Array:
    """The weighted residual vector of the model's ``response`` (x, v, a) at ``params`` against
    the measured acceleration and, where asked, its integrals ``measured`` (velocity, crush)."""
    model = _model(structure.model)
    x, v, a = response
    mask = window_mask(t, data)
    parts = [options.accel_weight * mask * (a - data.accel) / STANDARD_GRAVITY]
    if measured is not None:
        velocity, crush = measured
        peak_g = data.peak / STANDARD_GRAVITY
        if structure.velocity:
            parts.append(options.velocity_weight * peak_g * mask * (v - velocity) / data.v0)
        if structure.crush:
            parts.append(options.crush_weight * peak_g * mask * (x - crush) / data.dynamic_crush)
        if structure.end_values:
            # The model's ΔV and X over the whole (padded) record, whose pulse may end after the
            # window, against the measured ΔV at the window's end and peak crush; each weighs as
            # its series would with every sample off by that fraction (√n).
            inside = mask > 0
            last = jnp.argmax(jnp.where(inside, t, -jnp.inf))
            measured_x = jnp.max(jnp.where(inside, crush, -jnp.inf))
            errors = jnp.stack(
                [(v[-1] - velocity[last]) / data.v0, (jnp.max(x) - measured_x) / data.dynamic_crush]
            )
            parts.append(options.end_value_weight * peak_g * jnp.sqrt(jnp.sum(mask)) * errors)
    stacked = parts[0] if len(parts) == 1 else jnp.concatenate(parts)
    weighted = structure.loss(stacked, options.loss_scale_g)
    penalty = getattr(model, "penalty", None)
    if penalty is None:
        return weighted
    # A prior on the parameters (forcecrush's smoothness), in g, outside the robust loss.
    prior = options.penalty_weight * penalty(params, v0=data.v0, mass=_model_mass(structure, data))
    return jnp.concatenate([weighted, prior])


def _problem(structure: Structure, options: Options, t: Array, data: Measured, start):
    """(start as arrays, scales, z0, residual function of z) of one fit."""
    model = _model(structure.model)
    maps = bijections(structure, options)
    start = model.Params(*(jnp.asarray(value, data.accel.dtype) for value in start))
    scales = {name: maps[name].scale_of(getattr(start, name)) for name in structure.free}
    z0 = jnp.stack([maps[name].to_z(getattr(start, name), scales[name]) for name in structure.free])
    z0 = jnp.where(jnp.isfinite(z0), z0, 0.0)
    measured = _measured_kinematics(structure, t, data)

    def residuals(z):
        params = _physical(structure, options, start, scales, z)
        response = _model_response(structure, t, data, params)
        return _residuals(structure, options, t, data, params, response, measured)

    return start, scales, z0, residuals


def lm_start(structure: Structure, options: Options, t: Array, data: Measured, start: Any) -> LMState:
    """The Levenberg–Marquardt state at the start (for a batch advanced in rounds).

    Args:
        structure: The static settings.
        options: The traced settings.
        t: The sample times (s).
        data: The measured pulse.
        start: The physical start values (a ``Params`` or its values in order).

    Returns:
        The solver state before its first evaluation (``solvers.lm_init``).
    """
    _, _, z0, _ = _problem(structure, options, t, data, start)
    return lm_init(z0)


def lm_advance(
    structure: Structure, options: Options, t: Array, data: Measured, start: Any, state: LMState, steps: Any
) -> LMState:
    """``steps`` more Levenberg–Marquardt steps (fewer if it stops).

    Args:
        structure: The static settings.
        options: The traced settings.
        t: The sample times (s).
        data: The measured pulse.
        start: The physical start values (a ``Params`` or its values in order).
        state: The solver state to advance.
        steps: How many more steps at most (a number or a traced integer).

    Returns:
        The advanced solver state.
    """
    _, _, _, residuals = _problem(structure, options, t, data, start)
    return lm_run(
        residuals,
        state,
        # A pending start (steps −1) is evaluated on top of the round's steps.
        until=jnp.maximum(state.steps, 0) + steps,
        max_steps=options.max_steps,
        tolerances=options.tolerances,
        fused=True,
    )


def solve(
    structure: Structure, options: Options, t: Array, data: Measured, start: Any, *, curve: bool = False
) -> dict[str, Array]:
    """Fits ``structure.model`` to ``data`` (sampled at ``t``) from the physical ``start``
    Params: ``structure.solver``, then :func:`summarise`.

    Args:
        structure: The static settings.
        options: The traced settings.
        t: The sample times (s).
        data: The measured pulse.
        start: The physical start values (a ``Params`` or its values in order).
        curve: Whether to return the fitted curve too (:func:`summarise`).

    Returns:
        What :func:`summarise` returns.
    """
    _, _, z0, residuals = _problem(structure, options, t, data, start)
    out = structure.solver.minimise(residuals, z0, max_steps=options.max_steps, tolerances=options.tolerances)
    return summarise(structure, options, t, data, start, out, curve=curve)


def noise_autocovariance(residuals: Any, n: Any, xp: Any = jnp) -> tuple[Any, Any]:
    """The measured acceleration's noise model, from the acceleration residuals r (m/s²): their
    autocovariance γ(l) = Σ_t r_t r_{t+l}/n over its main lobe, l < l0 (l0 its first zero), and
    zero beyond — the later lobes are mostly what the fit itself took out of the residuals (it
    removes their part along the model's sensitivities), and leaving them out errs to the safe
    side. White residuals give γ = σ²δ; a CFC 60 channel at 10 kHz a lobe of ≈ 5 ms.

    Args:
        residuals: the acceleration residuals over the record (m/s²; zero outside the window).
        n: the samples in the window.
        xp: the array module: ``jax.numpy`` inside a fit, NumPy for a record's own noise.

    Returns:
        (γ on lags 0 … 2M − 1 of a circle of twice the record, symmetric, so that products with
        it by FFT do not wrap around; κ = Σ_l γ(l)/γ(0), the variance inflation n/n_eff of a
        mean, ≥ 1 and 1 for a perfect fit).
    """
    samples = residuals.shape[0]
    grid = 2 * samples
    autocovariance = xp.fft.irfft(xp.abs(xp.fft.rfft(residuals, grid)) ** 2, grid)[:samples] / n
    crossed = autocovariance[1:] <= 0.0
    first_zero = xp.where(xp.any(crossed), xp.argmax(crossed) + 1, samples)
    lags = xp.arange(grid)
    lags = xp.minimum(lags, grid - lags)
    gamma = xp.where(lags < first_zero, autocovariance[xp.minimum(lags, samples - 1)], 0.0)
    variance = autocovariance[0]
    inflation = xp.where(variance > 0, xp.sum(gamma) / xp.where(variance > 0, variance, 1.0), 1.0)
    return gamma, inflation


def score_covariance(sensitivities: Array, gamma: Array) -> Array:
    """S = uᵀ Γ u for noise of autocovariance ``gamma`` (Γ its Toeplitz matrix), by FFT: the
    spectrum of γ (clipped at 0, so S is positive semi-definite) weighting the cross-spectra
    of u's columns.

    Args:
        sensitivities: u (M × p), how each unknown's score moves with each measured sample.
        gamma: the noise autocovariance on the circle of :func:`noise_autocovariance`.

    Returns:
        S (p × p).
    """
    grid = gamma.shape[0]
    power = jnp.maximum(jnp.fft.rfft(gamma).real, 0.0)
    # The one-sided spectrum counts the inner frequencies for both halves.
    twice = jnp.ones_like(power).at[1:-1].set(2.0)
    spectra = jnp.fft.rfft(sensitivities, grid, axis=0)
    return jnp.real(jnp.conj(spectra).T @ ((twice * power)[:, None] * spectra)) / grid


def summarise(
    structure: Structure,
    options: Options,
    t: Array,
    data: Measured,
    start: Any,
    out: SolverOutput,
    *,
    curve: bool = False,
) -> dict[str, Array]:
    """Everything a fit reports, at the solver's optimum ``out``.

    Args:
        structure: The static settings.
        options: The traced settings.
        t: The sample times (s).
        data: The measured pulse.
        start: The physical start values (a ``Params`` or its values in order).
        out: The solver's output.
        curve: Whether to add ``fitted``, the model's (x, v, a) at ``t`` (3 × M), as one
            fit reports it (a batch does not: it would hold a copy of every record).

    Returns:
        Arrays: ``params`` (physical values, fixed ones included, in Params field order),
        ``covariance`` (p_free × p_free, physical), ``rank``, ``at_bound`` (per free parameter),
        ``cost`` (½Σr²), ``rmse_g`` and ``r_squared`` of the acceleration over the window,
        ``steps``, ``reason``, ``converged``, ``derived`` and ``derived_stderr`` (the model's
        characteristics and extra quantities, and their standard errors),
        ``variance_inflation`` and, with ``curve``, ``fitted``. A solver's
        convergence to an optimum that breaks a rule of :func:`implausibility` is no
        convergence: ``converged`` is False and ``reason`` that rule's code.
    """
    model = _model(structure.model)
    start, scales, _, residuals = _problem(structure, options, t, data, start)
    mask = window_mask(t, data)
    params = _physical(structure, options, start, scales, out.z)
    mass = _model_mass(structure, data)
    p = len(structure.free)
    n = jnp.sum(mask)

    def physical_free(z):
        values = _physical(structure, options, start, scales, z)
        return jnp.stack([getattr(values, name) for name in structure.free])

    def derived_of(z):
        """(the derived quantities, stacked, and the dict itself): traced once, for the values
        and their Jacobian together."""
        quantities = derived_quantities(
            model,
            _physical(structure, options, start, scales, z),
            v0=data.v0,
            mass=mass if mass is not None else data.mass,
        )
        return jnp.stack([quantities[key] for key in sorted(quantities)]), quantities

    # The model at the optimum, evaluated once for the acceleration residuals and the noise's
    # pull-back to the unknowns (which varies the measured acceleration only).
    response = _model_response(structure, t, data, params)
    accel_residuals = mask * (response[2] - data.accel) / STANDARD_GRAVITY
    ss_res = jnp.sum(accel_residuals**2)
    gamma, inflation = noise_autocovariance(STANDARD_GRAVITY * accel_residuals, n)

    # JᵀJ in z at the optimum (Levenberg–Marquardt carries it), scaled to unit diagonal for the
    # rank check; cov(p) = P cov(z) Pᵀ with P = dp/dz.
    jacobian = out.jacobian if out.jacobian is not None else jax.jacfwd(residuals)(out.z)
    normal = out.normal_matrix if out.normal_matrix is not None else jacobian.T @ jacobian
    # Parameters driven onto a bound (|z| beyond AT_BOUND_Z) count as fixed there; the others
    # with a live column are scaled to unit diagonal for the rank check. A parameter with
    # weight in a dropped (null) direction, or whose column vanished off any bound (the window
    # misses its effect), is not identifiable: its errors are NaN, the others' stay.
    d = jnp.diag(normal)
    at_bound = jnp.abs(out.z) > AT_BOUND_Z
    live = (d > 1e-20 * jnp.max(d)) & (d > 0)
    usable = live & ~at_bound
    scale = jnp.where(usable, jnp.sqrt(jnp.where(usable, d, 1.0)), 1.0)
    both = usable[:, None] & usable[None, :]
    eigenvalues, vectors = small_linalg.eigh(jnp.where(both, normal / jnp.outer(scale, scale), jnp.eye(p)))
    kept = eigenvalues > RANK_RTOL**2 * eigenvalues[-1]
    rank = jnp.sum(kept) - jnp.sum(~usable)
    unidentified = (jnp.sum(jnp.where(kept[None, :], 0.0, vectors**2), axis=1) > 1e-6) | (~live & ~at_bound)
    inverse = jnp.where(kept, 1.0 / jnp.where(kept, eigenvalues, 1.0), 0.0)
    pseudo_inverse = jnp.where(both, ((vectors * inverse) @ vectors.T) / jnp.outer(scale, scale), 0.0)

    # The sandwich H⁺ S H⁺: the measured acceleration's noise reaches the unknowns through every
    # residual block (velocity and crush are its integrals) as u = (∂r/∂a_measured)ᵀ J.
    def residuals_of_accel(accel):
        varied = data._replace(accel=accel)
        return _residuals(
            structure, options, t, varied, params, response, _measured_kinematics(structure, t, varied)
        )

    _, pull_back = jax.vjp(residuals_of_accel, data.accel)
    sensitivities = jax.vmap(lambda column: pull_back(column)[0], in_axes=1, out_axes=1)(jacobian)
    # The fit takes κ samples' worth of noise with each unknown: n − κp degrees of freedom.
    dof = n / jnp.maximum(n - inflation * p, 1.0)
    cov_z = pseudo_inverse @ score_covariance(sensitivities, gamma) @ pseudo_inverse * dof
    dp_dz = jax.jacfwd(physical_free)(out.z)
    undefined = at_bound | unidentified
    covariance = jnp.where(undefined[:, None] | undefined[None, :], jnp.nan, dp_dz @ cov_z @ dp_dz.T)
    cov_z = jnp.where(unidentified[:, None] | unidentified[None, :], jnp.nan, cov_z)

    gradients, quantities = jax.jacfwd(derived_of, has_aux=True)(out.z)
    derived = jnp.stack([quantities[key] for key in sorted(quantities)])
    derived_var = jnp.einsum("ij,jk,ik->i", gradients, cov_z, gradients)

    mean = jnp.sum(mask * data.accel / STANDARD_GRAVITY) / n
    total = jnp.sum(mask * (data.accel / STANDARD_GRAVITY - mean) ** 2)
    check = implausibility(t, data, out.z, params, jnp.diag(covariance), at_bound, quantities)
    summary = {
        "params": jnp.stack(list(params)),
        "covariance": covariance,
        "rank": rank,
        "at_bound": at_bound,
        "cost": out.cost,
        "rmse_g": jnp.sqrt(ss_res / n),
        "r_squared": 1.0 - ss_res / total,
        "steps": out.steps,
        "reason": jnp.where(out.converged & (check != 0), check, out.reason),
        "converged": out.converged & (check == 0),
        "derived": derived,
        "derived_stderr": jnp.sqrt(derived_var),
        "variance_inflation": inflation,
    }
    return {**summary, "fitted": jnp.stack(response)} if curve else summary


@lru_cache(maxsize=CACHE_SIZE)
def derived_keys(model_name: str) -> list[str]:
    """The order of ``solve``'s ``derived`` entries: the keys of :func:`derived_quantities`
    (the protocol's ``CHARACTERISTIC_UNITS`` and the model's ``EXTRA_UNITS``, which the model
    contract holds them to), sorted.

    Args:
        model_name: The model's name in the registry.

    Returns:
        The sorted keys.
    """
    return sorted({**CHARACTERISTIC_UNITS, **getattr(_model(model_name), "EXTRA_UNITS", {})})


@lru_cache(maxsize=CACHE_SIZE)
def compiled_solve(structure: Structure) -> Callable[..., dict[str, Array]]:
    """``solve(options, t, data, start)`` for one problem, with its fitted curve, jitted
    (compiled once per structure, length bucket and dtype), quickly: a single fit runs its
    program a few times (``jaxcrash.compilation``).

    Args:
        structure: The static settings.

    Returns:
        The jitted ``solve`` with ``structure`` bound.
    """
    return quick_jit(
        partial(solve, structure, curve=True), name=program_name("solve", structure.model, structure)
    )


def program_name(label: str, model_name: str, *details: Any) -> str | None:
    """The name under which a fit's quick program of one of jaxcrash's own models is kept
    between processes (``compilation.quick_jit``); None for a model registered from elsewhere,
    whose source the kept program's key does not cover.

    Args:
        label: what the program computes.
        model_name: the model's name in the registry.
        details: the static settings the program closes over (stable text).

    Returns:
        The name, or None.
    """
    own = getattr(_model(model_name), "__name__", "").startswith("jaxcrash.")
    return f"jaxcrash.fit.{label}:{model_name}:{details!r}" if own else None


# --- batches: every per-trace quantity packed into one array, so a chunk crosses between host
# and device as four arrays (acceleration, scalars, start, solver state), not as a pytree of
# a dozen small leaves each paying its own transfer.


def pack_measured(data: Measured) -> tuple[Array, Array]:
    """(acceleration, [v0, mass, peak, dynamic_crush, t0, t1, record_end]).

    Args:
        data: The measured pulse.

    Returns:
        The acceleration and the seven scalars stacked.
    """
    scalars = jnp.stack(
        [data.v0, data.mass, data.peak, data.dynamic_crush, data.window[0], data.window[1], data.record_end]
    )
    return data.accel, scalars


def unpack_measured(accel: Array, scalars: Array) -> Measured:
    """The :class:`Measured` of :func:`pack_measured`'s two arrays.

    Args:
        accel: The acceleration (m/s²).
        scalars: [v0, mass, peak, dynamic_crush, t0, t1, record_end].

    Returns:
        The measured pulse.
    """
    return Measured(
        accel=accel,
        v0=scalars[0],
        mass=scalars[1],
        peak=scalars[2],
        dynamic_crush=scalars[3],
        window=scalars[4:6],
        record_end=scalars[6],
    )


def pack_state(state: LMState) -> Array:
    """[z, JᵀJ (row-major), Jᵀr, cost, λ, ν, steps, reason] as one float array.

    Args:
        state: The Levenberg–Marquardt state.

    Returns:
        The packed state, in the dtype of ``z``.
    """
    dtype = state.z.dtype
    return jnp.concatenate(
        [
            state.z,
            state.a.ravel(),
            state.g,
            jnp.stack([state.cost, state.lam, state.nu]).astype(dtype),
            jnp.stack([state.steps, state.reason]).astype(dtype),
        ]
    )


def unpack_state(packed: Array, p: int) -> LMState:
    """The :class:`LMState` of :func:`pack_state`'s array, for ``p`` free parameters.

    Args:
        packed: The packed state.
        p: The number of free parameters.

    Returns:
        The Levenberg–Marquardt state (steps and reason as int32).
    """
    z, a, g = packed[:p], packed[p : p + p * p].reshape(p, p), packed[p + p * p : 2 * p + p * p]
    cost, lam, nu, steps, reason = (packed[2 * p + p * p + i] for i in range(5))
    return LMState(
        z=z,
        a=a,
        g=g,
        cost=cost,
        lam=lam,
        nu=nu,
        steps=steps.astype(jnp.int32),
        reason=reason.astype(jnp.int32),
    )


def state_reason(packed: Any) -> np.ndarray:
    """The stop reasons of a batch of packed states (host side).

    Args:
        packed: The packed states, one per row.

    Returns:
        The reason codes, as ints.
    """
    return packed[:, -1].astype(int)


@lru_cache(maxsize=CACHE_SIZE)
def compiled_batch_solve(structure: Structure) -> Callable[..., dict[str, Array]]:
    """``solve`` vmapped over packed problems sharing ``options`` and ``t``, jitted:
    ``(options, t, accel, scalars, start) -> dict``.

    Args:
        structure: The static settings.

    Returns:
        The vmapped, jitted solve.
    """
    model = _model(structure.model)

    def one(options, t, accel, scalars, start):
        return solve(structure, options, t, unpack_measured(accel, scalars), model.Params(*start))

    return jax.jit(jax.vmap(one, in_axes=(None, None, 0, 0, 0)))


@lru_cache(maxsize=CACHE_SIZE)
def compiled_batch_rounds(
    structure: Structure,
) -> tuple[Callable[..., Array], Callable[..., dict[str, Array]]]:
    """The two vmapped, jitted stages of a batch solved in rounds (``api.fit_batch``), on
    packed arrays: ``advance(options, t, accel, scalars, start, state, steps) -> state`` takes
    up to ``steps`` (a runtime number, so one compilation serves short rounds and the final
    run to completion) more steps, and ``finish(options, t, accel, scalars, start, state) ->
    dict`` summarises. Start states come from :func:`lm_start` (packed with :func:`pack_state`).

    Args:
        structure: The static settings.

    Returns:
        (advance, finish).
    """
    model = _model(structure.model)
    p = len(structure.free)

    def advance(options, t, accel, scalars, start, state, steps):
        moved = lm_advance(
            structure,
            options,
            t,
            unpack_measured(accel, scalars),
            model.Params(*start),
            unpack_state(state, p),
            steps,
        )
        return pack_state(moved)

    def finish(options, t, accel, scalars, start, state):
        return summarise(
            structure,
            options,
            t,
            unpack_measured(accel, scalars),
            model.Params(*start),
            lm_output(unpack_state(state, p)),
        )

    return (
        jax.jit(jax.vmap(advance, in_axes=(None, None, 0, 0, 0, 0, None))),
        jax.jit(jax.vmap(finish, in_axes=(None, None, 0, 0, 0, 0))),
    )
