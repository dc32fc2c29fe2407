"""Fitting layer, the parameter specification of a fit: one :class:`Parameter` per model
parameter (its start or held value, its bounds, whether it is fixed), gathered in
:class:`Parameters` by :func:`parameters`, which does all the checking.

``fit(..., params={"T": Parameter(0.09, bounds=(0.05, 0.2)), "P": Parameter(300.0, fixed=True)})``
is the full form; ``fixed={name: value}``, ``bounds={name: (low, high)}`` and
``initial={name: value}`` are conveniences for the same specification (lmfit's ``Parameters``
in spirit, without expressions). Bounds narrow the model's own domain (``BOUNDS``); a free
parameter without a value starts from the model's physical guess.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any, cast

from ..models import FittableModel
from ..models import get as get_model
from .errors import FitError, FitKind

__all__ = ["Parameter", "Parameters", "parameters"]


@dataclass(frozen=True)
class Parameter:
    """One parameter of a fit.

    Args:
        value: the start of a free parameter (None: the model's physical guess) or the value a
            fixed one is held at (required then).
        bounds: (low, high) narrowing the model's domain of the parameter (None: the domain).
        fixed: whether the parameter is held at ``value``.
    """

    value: float | None = None
    bounds: tuple[float, float] | None = None
    fixed: bool = False


class Parameters(Mapping[str, Parameter]):
    """The checked specification of every parameter of ``model``, in ``Params`` order: each
    :class:`Parameter` has its bounds resolved (the model's domain, narrowed), a fixed one its
    value. Build it with :func:`parameters`."""

    def __init__(self, model: str, items: Mapping[str, Parameter]):
        self.model = model
        self._items = dict(items)

    def __getitem__(self, name: str) -> Parameter:
        return self._items[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"Parameters({self.model!r}, {self._items!r})"

    @property
    def free(self) -> tuple[str, ...]:
        """The parameters the fit varies, in ``Params`` order."""
        return tuple(name for name, p in self._items.items() if not p.fixed)

    @property
    def fixed(self) -> dict[str, float]:
        """The held parameters and their values."""
        return {name: float(p.value) for name, p in self._items.items() if p.fixed and p.value is not None}

    @property
    def initial(self) -> dict[str, float]:
        """The free parameters given a start value."""
        return {
            name: float(p.value) for name, p in self._items.items() if not p.fixed and p.value is not None
        }

    @property
    def bounds(self) -> tuple[tuple[str, float, float], ...]:
        """(name, low, high) of every parameter, in ``Params`` order (the form ``problem`` takes)."""
        return tuple((name, *_resolved(p)) for name, p in self._items.items())


def _resolved(parameter: Parameter) -> tuple[float, float]:
    assert parameter.bounds is not None  # set by `parameters`
    return float(parameter.bounds[0]), float(parameter.bounds[1])


def _as_parameter(name: str, value: Parameter | float) -> Parameter:
    if isinstance(value, Parameter):
        return value
    try:
        return Parameter(value=float(value))
    except (TypeError, ValueError):
        raise FitError(
            f"params: {name!r} must be a Parameter or a number, got {value!r}", FitKind.PARAMETER
        ) from None


def parameters(
    model: str,
    params: Mapping[str, Parameter | float] | None = None,
    *,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    fixed: Mapping[str, float] | None = None,
    initial: Mapping[str, float] | Any | None = None,
    where: str = "",
) -> Parameters:
    """The checked parameter specification of a fit of ``model``.

    Each parameter may be specified in ``params`` (a :class:`Parameter`, or a number: a free
    parameter's start) or in the conveniences, never twice: the same name in ``params`` and in
    ``bounds``, ``fixed`` or ``initial`` is an error, and so is a name both fixed and given a
    start. A :class:`Parameters` passed as ``params`` is taken as it stands (its bounds already
    resolved) when no convenience is given.

    Args:
        model: the model's registry name.
        params: name → :class:`Parameter` (or number), for some or all parameters.
        bounds: name → (low, high), narrowing the model's domain.
        fixed: name → the value the parameter is held at.
        initial: name → start value (a mapping or a model ``Params``).
        where: what the fit is of, prefixed to some messages (the file and curves).

    Returns:
        The :class:`Parameters` of every model parameter, in ``Params`` order.

    Raises:
        FitError: (kind ``PARAMETER``) an unknown name; bounds that leave no room; a fixed
        parameter without a finite value or outside its bounds; a parameter given twice;
        every parameter fixed.
    """
    if isinstance(params, Parameters) and params.model == model and not (bounds or fixed or initial):
        return params
    module = cast(FittableModel, get_model(model))
    names = tuple(module.Params._fields)
    domain = {name: (float(module.BOUNDS[name][0]), float(module.BOUNDS[name][1])) for name in names}
    prefix = f"{where}: " if where else ""
    spec = {name: _as_parameter(name, value) for name, value in (params or {}).items()}
    start: dict[str, float] = {}
    if initial is not None:
        start = dict(initial._asdict() if hasattr(initial, "_asdict") else initial)
    fixed = dict(fixed or {})
    bounds = dict(bounds or {})

    unknown = [name for name in spec if name not in names]
    if unknown:
        raise FitError(
            f"{prefix}unknown parameter(s) {unknown} of {model} in params; parameters: {', '.join(names)}",
            FitKind.PARAMETER,
        )
    for name in bounds:
        if name not in names:
            raise FitError(
                f"unknown parameter {name!r} of {model}; parameters: {', '.join(names)}", FitKind.PARAMETER
            )
    unknown = [name for name in fixed if name not in names]
    if unknown:
        raise FitError(
            f"{prefix}unknown parameter(s) {unknown} of {model} in fixed; parameters: {', '.join(names)}",
            FitKind.PARAMETER,
        )
    for name in start:
        if name not in names:
            raise FitError(
                f"unknown parameter {name!r} of {model}; parameters: {', '.join(names)}", FitKind.PARAMETER
            )
    for source, names_given in (("bounds", bounds), ("fixed", fixed), ("initial", start)):
        twice = [name for name in names_given if name in spec]
        if twice:
            raise FitError(
                f"{prefix}parameter(s) {twice} of {model} given both in params and in {source}",
                FitKind.PARAMETER,
            )
    both = [name for name in fixed if name in start]
    if both:
        raise FitError(
            f"{prefix}parameter(s) {both} of {model} both fixed and given an initial value", FitKind.PARAMETER
        )

    resolved = {}
    for name in names:
        given = spec.get(name, Parameter())
        if name in fixed:
            given = Parameter(value=fixed[name], fixed=True)
        elif name in start:
            given = Parameter(value=start[name])
        base_low, base_high = domain[name]
        narrowed = given.bounds if given.bounds is not None else bounds.get(name)
        low, high = base_low, base_high
        if narrowed is not None:
            low, high = max(float(narrowed[0]), base_low), min(float(narrowed[1]), base_high)
            if not low < high:
                raise FitError(f"bounds of {name} leave no room: ({low:g}, {high:g})", FitKind.PARAMETER)
        value = None if given.value is None else float(given.value)
        if given.fixed:
            if value is None or not math.isfinite(value):
                raise FitError(
                    f"{prefix}fixed parameter {name} of {model} needs a finite value, got {given.value!r}",
                    FitKind.PARAMETER,
                )
            if not low <= value <= high:
                raise FitError(
                    f"{prefix}fixed value {name} = {value:g} of {model} lies outside its bounds "
                    f"({low:g}, {high:g})",
                    FitKind.PARAMETER,
                )
        resolved[name] = Parameter(value=value, bounds=(low, high), fixed=given.fixed)
    if all(p.fixed for p in resolved.values()):
        raise FitError(f"{prefix}every parameter of {model} is fixed; nothing to fit", FitKind.PARAMETER)
    return Parameters(model, resolved)
