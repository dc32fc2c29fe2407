"""Signal layer, errors: :class:`SignalError`, the error the filters, metrics and ratings raise
for settings or arrays they cannot use, and :class:`SignalKind`, what failed (callers branch on
``error.kind``, never on the text).

A ``SignalError`` is a :class:`~jaxcrash.errors.JaxcrashError`, hence a ``ValueError``.
Problems with a data file's channels are :class:`jaxcrash.io.DataError` instead (they name the
file).
"""

from __future__ import annotations

import enum

from ..errors import JaxcrashError

__all__ = ["SignalError", "SignalKind"]


class SignalKind(enum.Enum):
    """What a :class:`SignalError` is about."""

    #: A setting: an unsupported CFC class, filter standard, padding mode or length, sample
    #: or resampling rate, time-zero mode.
    SETTING = "setting"
    #: Arrays whose shapes do not fit together, or a record too short for the operation.
    SHAPE = "shape"
    #: The pre-impact bias window holds no sample of the record.
    WINDOW = "window"
    #: Samples that cannot be rated: non-finite values, an uneven time grid.
    DATA = "data"


class SignalError(JaxcrashError):
    """A setting or array the signal layer cannot use, on one line; ``kind`` is a :class:`SignalKind`.

    Args:
        message: what is wrong, on one line.
        kind: the :class:`SignalKind`.
    """

    kind: SignalKind

    def __init__(self, message: str, kind: SignalKind):
        super().__init__(message, kind)
