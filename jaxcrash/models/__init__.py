"""Model layer: the crash-pulse models of Chapter 3 as pure, jit-able JAX functions.

Every module here follows one protocol (``jaxcrash.models._protocol``): a ``Params``
NamedTuple in SI units, ``response(params, t, *, v0, mass=None) -> (x, v, a)`` and
``characteristics(params, *, v0, mass=None) -> dict``. Nothing in this package does I/O or
imports from the rest of jaxcrash; the rest of jaxcrash imports from here.
"""

from . import campbell, halfsine, haversine, kelvin, macmillan, mchenry, triangular
from ._protocol import CHARACTERISTIC_UNITS, FittableModel, Model

#: Every model, by name, in the order the tools list them (filled by :func:`register`).
MODELS: dict[str, Model] = {}
#: The names of the models ``jaxcrash.fit`` fits (each declared so by :func:`register`).
FITTABLE: set[str] = set()

_PROTOCOL = ("NAME", "NEEDS_MASS", "Params", "PARAM_UNITS", "response", "characteristics", "barrier_params")
_FITTING_PARTS = ("BOUNDS", "initial_params")


def register(module: Model, *, fittable: bool) -> None:
    """Adds a model module to the registry, checking it has the protocol's parts.

    Args:
        module: the model (see ``jaxcrash.models._protocol``).
        fittable: whether ``jaxcrash.fit`` fits it; it then needs ``BOUNDS`` (one (low, high)
            per ``Params`` field) and ``initial_params``.

    Raises:
        TypeError: a part is missing, or the bounds do not name the parameters.
    """
    required = _PROTOCOL + (_FITTING_PARTS if fittable else ())
    missing = [part for part in required if not hasattr(module, part)]
    if missing:
        raise TypeError(f"model {getattr(module, 'NAME', module)!r} lacks {', '.join(missing)}")
    if fittable and set(module.BOUNDS) != set(module.Params._fields):  # type: ignore[attr-defined]
        raise TypeError(f"model {module.NAME!r}: BOUNDS must name each of {module.Params._fields}")
    MODELS[module.NAME] = module
    if fittable:
        FITTABLE.add(module.NAME)
    else:
        FITTABLE.discard(module.NAME)


def fittable_models() -> list[str]:
    """Names of the models ``jaxcrash.fit`` fits, in registry order."""
    return [name for name in MODELS if name in FITTABLE]


def get(name: str) -> Model:
    """The model module called ``name``, or a ValueError listing the known names."""
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown model {name!r}: choose one of {', '.join(MODELS)}") from None


# The registry: one line per model.
register(campbell, fittable=True)
register(mchenry, fittable=False)  # β and x0 shape a barrier pulse only as one residual crush β(X − x0)
register(kelvin, fittable=True)
register(halfsine, fittable=True)
register(haversine, fittable=True)
register(triangular, fittable=True)
register(macmillan, fittable=True)

__all__ = [
    "CHARACTERISTIC_UNITS",
    "FITTABLE",
    "MODELS",
    "FittableModel",
    "Model",
    "fittable_models",
    "get",
    "register",
    "campbell",
    "mchenry",
    "kelvin",
    "halfsine",
    "haversine",
    "triangular",
    "macmillan",
]
