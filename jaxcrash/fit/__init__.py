"""Fitting layer: crash-pulse models fitted to measured pulses by automatic differentiation.

``jaxcrash.fit(pulse_or_traces, model, ...)`` is :func:`~jaxcrash.fit.api.fit` (this package
is callable), ``jaxcrash.fit_batch`` fits N traces in one compiled call. Modules: ``solvers``
(``LevenbergMarquardt``, ``Optax``, the ``Status`` of a fit), ``losses`` (``Linear``,
``SoftL1``, ``Cauchy``), ``bijections`` (bounds by reparametrisation), ``problem`` (the
residuals and the compiled solve with uncertainties), ``result`` (FitResult), ``api``.
Imports from models and signal/io only.
"""

import sys
import types

from .api import FitError, fit, fit_arrays, fit_batch, fittable_models
from .losses import Cauchy, Linear, Loss, SoftL1
from .result import BatchFitResult, FitResult
from .solvers import REASONS, LevenbergMarquardt, Optax, Solver, Status, Tolerances

__all__ = [
    "REASONS",
    "BatchFitResult",
    "Cauchy",
    "FitError",
    "FitResult",
    "LevenbergMarquardt",
    "Linear",
    "Loss",
    "Optax",
    "SoftL1",
    "Solver",
    "Status",
    "Tolerances",
    "fit",
    "fit_arrays",
    "fit_batch",
    "fittable_models",
]


class _CallablePackage(types.ModuleType):
    """Lets ``jaxcrash.fit(...)`` call :func:`fit` while ``jaxcrash.fit.solvers`` stays a module."""

    def __call__(self, *args, **kwargs):
        return fit(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
