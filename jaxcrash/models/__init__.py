"""Model layer: the crash-pulse models of Chapter 3 as pure, jit-able JAX functions.

Every module here follows one protocol (``jaxcrash.models._protocol``): a ``Params``
NamedTuple in SI units, ``response(params, t, *, v0, mass=None) -> (x, v, a)`` and
``characteristics(params, *, v0, mass=None) -> dict``. Nothing in this package does I/O or
imports from the rest of jaxcrash; the rest of jaxcrash imports from here.
"""

from . import campbell, halfsine, haversine, kelvin, macmillan, mchenry, triangular
from ._protocol import CHARACTERISTIC_UNITS, Model

#: Every model, by name, in the order the tools list them.
MODELS: dict[str, Model] = {
    module.NAME: module for module in (campbell, mchenry, kelvin, halfsine, haversine, triangular, macmillan)
}


def get(name: str) -> Model:
    """The model module called ``name``, or a ValueError listing the known names."""
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown model {name!r}: choose one of {', '.join(MODELS)}") from None


__all__ = [
    "CHARACTERISTIC_UNITS",
    "MODELS",
    "Model",
    "get",
    "campbell",
    "mchenry",
    "kelvin",
    "halfsine",
    "haversine",
    "triangular",
    "macmillan",
]
