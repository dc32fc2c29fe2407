"""Fitting layer, errors: :class:`FitError`, the one error a fit raises for input it cannot
fit, and :class:`FitKind`, what failed (callers branch on ``error.kind``, never on the text)."""

from __future__ import annotations

import enum

from ..errors import JaxcrashError

__all__ = ["FitError", "FitKind"]


class FitKind(enum.Enum):
    """What a :class:`FitError` is about."""

    #: An unknown loss or solver, or another setting of the fit itself.
    SETUP = "setup"
    #: An unknown model, or one without a fitting start.
    MODEL = "model"
    #: A parameter specification: unknown names, empty bounds, conflicting or out-of-bounds
    #: values, nothing left free, a start outside the bounds.
    PARAMETER = "parameter"
    #: The fit window: empty, outside the record, too few samples, no pulse in it.
    WINDOW = "window"
    #: The measured data: impact speed or mass missing or out of range, array shapes, a pulse
    #: that cannot be fitted (no physical start, no finite residual).
    DATA = "data"


class FitError(JaxcrashError):
    """A fit that cannot be set up (missing mass or speed, bad window, bad parameters, no
    physical start); the message is one line, ``kind`` a :class:`FitKind`.

    Args:
        message: what is wrong, on one line.
        kind: the :class:`FitKind` (default ``FitKind.SETUP``).
    """

    kind: FitKind

    def __init__(self, message: str, kind: FitKind = FitKind.SETUP):
        super().__init__(message, kind)
