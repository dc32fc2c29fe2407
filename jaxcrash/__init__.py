"""jaxcrash: vehicle crash-pulse models in JAX, fitted to crash-test traces by autodiff.

jaxcrash never changes JAX's global configuration: enable float64 yourself with
``jax.config.update("jax_enable_x64", True)`` before creating arrays (the ``jaxcrash``
command line does this at start-up, and says so in ``--help``). Every function follows the
dtype of its inputs.

``jaxcrash.fit(pulse, "kelvin")`` fits a model to a measured pulse; ``jaxcrash.fit_batch``
fits thousands of traces in one compiled call (:mod:`jaxcrash.fit`).
"""

__version__ = "0.1.0"

from . import (  # noqa: E402  (the version first: submodules report it)
    fit,  # noqa: E402  (a callable package: jaxcrash.fit(...) fits)
    models,
    units,
)
from .fit import FitResult, fit_batch  # noqa: E402
from .models import MODELS, get  # noqa: E402

__all__ = ["MODELS", "FitResult", "fit", "fit_batch", "get", "models", "units", "__version__"]
