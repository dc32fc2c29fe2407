"""Fitting layer: crash-pulse models fitted to measured pulses by automatic differentiation.

``jaxcrash.fit(pulse_or_traces, model, ...)`` is :func:`~jaxcrash.fit.api.fit` (this package
is callable), ``jaxcrash.fit_batch`` fits N traces in one compiled call. Modules: ``solvers``
(``LevenbergMarquardt``, ``Optax``, the ``Status`` of a fit, each member with its message),
``losses`` (``Linear``, ``SoftL1``, ``Cauchy``), ``objectives`` (the presets ``pulse``,
``kinematics``, ``joint`` and ``Weights`` of the residuals), ``parameters`` (``Parameter``, ``Parameters``:
the one specification of value, bounds and fixed per parameter), ``bijections`` (bounds by
reparametrisation), ``problem`` (the residuals and the compiled solve with uncertainties),
``result`` (``Solution``, ``FitResult``, ``BatchFitResult``), ``errors`` (``FitError`` and its
``FitKind``), ``api``. Imports from models and signal/io (and the leaf ``batching``) only.
"""

import sys
import types
from typing import Any

from .api import fit, fit_arrays, fit_batch, fit_observations, fittable_models, precompile
from .errors import FitError, FitKind
from .losses import Cauchy, Linear, Loss, SoftL1
from .objectives import DEFAULT_OBJECTIVE, OBJECTIVES, Weights
from .parameters import Parameter, Parameters, parameters
from .result import BatchFitResult, FitResult, Solution
from .solvers import REASONS, LevenbergMarquardt, Optax, Solver, Status, Tolerances

__all__ = [
    "DEFAULT_OBJECTIVE",
    "OBJECTIVES",
    "REASONS",
    "BatchFitResult",
    "Cauchy",
    "FitError",
    "FitKind",
    "FitResult",
    "LevenbergMarquardt",
    "Linear",
    "Loss",
    "Optax",
    "Parameter",
    "Parameters",
    "SoftL1",
    "Solution",
    "Solver",
    "Status",
    "Tolerances",
    "Weights",
    "fit",
    "fit_arrays",
    "fit_batch",
    "fit_observations",
    "precompile",
    "fittable_models",
    "parameters",
]


class _CallablePackage(types.ModuleType):
    """Lets ``jaxcrash.fit(...)`` call :func:`fit` while ``jaxcrash.fit.solvers`` stays a module."""

    def __call__(self, *args: Any, **kwargs: Any) -> FitResult:
        return fit(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
