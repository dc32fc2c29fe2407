"""Leaf module (any layer may use it): the base of jaxcrash's errors.

Every error the library raises for bad input is one line and carries a ``kind``: a member of
its package's enum (``io.DataKind``, ``fit.FitKind``, ``contour.ContourKind``), so a caller
branches on the kind and adds its own context without reading the text. The enums' values are
short lowercase names, stable enough to appear in logs.
"""

from __future__ import annotations

import enum

__all__ = ["JaxcrashError"]


class JaxcrashError(ValueError):
    """A one-line error with a ``kind`` (an enum member naming what failed).

    Args:
        message: what is wrong, on one line (whitespace runs are collapsed to single spaces).
        kind: the enum member naming the class of failure.
    """

    def __init__(self, message: str, kind: enum.Enum):
        self.kind = kind
        super().__init__(" ".join(str(message).split()))
