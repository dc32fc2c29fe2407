"""Model layer: the crash-pulse models of Chapter 3 as pure, jit-able JAX functions.

Every module here follows one protocol (``jaxcrash.models._protocol``: :class:`Model`,
:class:`FittableModel`): a ``Params`` NamedTuple in SI units,
``response(params, t, *, v0, mass=None) -> (x, v, a)``,
``characteristics(params, *, v0, mass=None) -> dict`` and ``barrier_params``. Nothing in this
package does I/O or imports from the rest of jaxcrash but its leaves (``jaxcrash.errors``); the
rest of jaxcrash imports from here. Bad input raises :class:`ModelError` (a ValueError) whose
``kind`` is a :class:`ModelKind`.
"""

from __future__ import annotations

from typing import cast

from . import campbell, forcecrush, halfsine, haversine, kelvin, kelvin_series, macmillan, mchenry, triangular
from ._errors import ModelError, ModelKind
from ._protocol import CHARACTERISTIC_UNITS, FittableModel, Model, ModelWithExtras

#: Every model, by name, in the order the tools list them (filled by :func:`register`).
MODELS: dict[str, Model] = {}
#: Elements of a two-vehicle collision's relative motion that are no vehicle's front on their own,
#: by name (``jaxcrash.pair.joint`` fits them to both vehicles' traces; not among :data:`MODELS`).
PAIR_ELEMENTS: dict[str, Model] = {}
#: Free-form models, fitted when named and not among :data:`MODELS` (``all``, the demo, compare):
#: a tabulated F(x) of many parameters describes a pulse rather than competes with the
#: two-parameter models of Chapter 3.
FREE_FORM: dict[str, Model] = {}
#: The names of the models and pair elements ``jaxcrash.fit`` fits (declared by :func:`register`).
FITTABLE: set[str] = set()

_PROTOCOL = ("NAME", "NEEDS_MASS", "Params", "PARAM_UNITS", "response", "characteristics", "barrier_params")
_FITTING_PARTS = ("BOUNDS", "initial_params")


def register(module: object, *, fittable: bool, pair_element: bool = False, free_form: bool = False) -> None:
    """Adds a model to the registry, checking it has the protocol's parts.

    Args:
        module: the model, a module (or any object) with the parts of :class:`Model`, typed
            ``object`` because a module's own ``Params`` class is not ``type[NamedTuple]`` to a
            static checker; this function checks the parts at run time.
        fittable: whether ``jaxcrash.fit`` fits it; it then needs ``BOUNDS`` (one (low, high)
            per ``Params`` field) and ``initial_params``.
        pair_element: whether it is a pair element (:data:`PAIR_ELEMENTS`) rather than a model.
        free_form: whether it is a free-form model (:data:`FREE_FORM`), fitted only when named.

    Raises:
        TypeError: a part is missing, or the bounds do not name the parameters.
    """
    required = _PROTOCOL + (_FITTING_PARTS if fittable else ())
    missing = [part for part in required if not hasattr(module, part)]
    if missing:
        raise TypeError(f"model {getattr(module, 'NAME', module)!r} lacks {', '.join(missing)}")
    model = cast(FittableModel, module)  # checked above: every part of the protocol is there
    if fittable and set(model.BOUNDS) != set(model.Params._fields):
        raise TypeError(f"model {model.NAME!r}: BOUNDS must name each of {model.Params._fields}")
    (PAIR_ELEMENTS if pair_element else FREE_FORM if free_form else MODELS)[model.NAME] = model
    if fittable:
        FITTABLE.add(model.NAME)
    else:
        FITTABLE.discard(model.NAME)


def fittable_models() -> list[str]:
    """Names of the models ``jaxcrash.fit`` fits, in registry order (pair elements apart).

    Returns:
        The names in ``MODELS`` that are in ``FITTABLE``.
    """
    return [name for name in MODELS if name in FITTABLE]


def get(name: str) -> Model:
    """The model (or pair element, or free-form model) called ``name``.

    Args:
        name: a registry name.

    Returns:
        The model.

    Raises:
        ModelError: an unknown name (``ModelKind.UNKNOWN_MODEL``, a ValueError); the message
            lists the known names.
    """
    found = MODELS.get(name) or PAIR_ELEMENTS.get(name) or FREE_FORM.get(name)
    if found is None:
        raise ModelError(
            f"unknown model {name!r}: choose one of {', '.join([*MODELS, *PAIR_ELEMENTS, *FREE_FORM])}",
            ModelKind.UNKNOWN_MODEL,
        )
    return found


# The registry: one line per model.
register(campbell, fittable=True)
register(mchenry, fittable=False)  # β and x0 shape a barrier pulse only as one residual crush β(X − x0)
register(kelvin, fittable=True)
register(halfsine, fittable=True)
register(haversine, fittable=True)
register(triangular, fittable=True)
register(macmillan, fittable=True)
register(kelvin_series, fittable=True, pair_element=True)  # two Kelvin fronts in series
register(forcecrush, fittable=True, free_form=True)  # a tabulated F(x), §3.3

__all__ = [
    "CHARACTERISTIC_UNITS",
    "FITTABLE",
    "FREE_FORM",
    "MODELS",
    "PAIR_ELEMENTS",
    "FittableModel",
    "Model",
    "ModelError",
    "ModelKind",
    "ModelWithExtras",
    "fittable_models",
    "get",
    "register",
    "campbell",
    "mchenry",
    "kelvin",
    "kelvin_series",
    "halfsine",
    "haversine",
    "triangular",
    "macmillan",
    "forcecrush",
]
