"""Model layer, errors: :class:`ModelError`, the error the models raise for input they cannot
use, and :class:`ModelKind`, what failed (callers branch on ``error.kind``, never on the text).

A ``ModelError`` is a :class:`~jaxcrash.errors.JaxcrashError`, hence a ``ValueError``.
"""

from __future__ import annotations

import enum

from ..errors import JaxcrashError

__all__ = ["ModelError", "ModelKind"]


class ModelKind(enum.Enum):
    """What a :class:`ModelError` is about."""

    #: A name that is not in the registry (``jaxcrash.models.get``).
    UNKNOWN_MODEL = "unknown_model"
    #: A model that needs the vehicle mass was called without one.
    MISSING_MASS = "missing_mass"
    #: Inputs outside the model's domain: no parameters of the model reproduce them (for
    #: example a Kelvin t_C/t_X ≥ 2/π, or a restitution outside (0, 1)).
    NO_SOLUTION = "no_solution"
    #: Two vehicles' parameters that cannot describe one collision (for example pulses of
    #: different durations, or peaks that break momentum).
    INCONSISTENT_PAIR = "inconsistent_pair"
    #: A model without a two-vehicle form (``jaxcrash.pair``).
    NO_PAIR_FORM = "no_pair_form"


class ModelError(JaxcrashError):
    """An input a model cannot use, on one line; ``kind`` is a :class:`ModelKind`.

    Args:
        message: what is wrong, on one line.
        kind: the :class:`ModelKind`.
    """

    kind: ModelKind

    def __init__(self, message: str, kind: ModelKind):
        super().__init__(message, kind)
