"""Reconstruction layer, errors: :class:`ReconstructionError` for evidence a reconstruction
cannot use, and :class:`ReconstructionKind`, what failed (callers branch on ``error.kind``).
"""

from __future__ import annotations

import enum

from ..errors import JaxcrashError

__all__ = ["ReconstructionError", "ReconstructionKind"]


class ReconstructionKind(enum.Enum):
    """What a :class:`ReconstructionError` is about."""

    #: A crush profile that cannot be integrated (fewer than 2 points, a width that is not positive).
    PROFILE = "profile"
    #: A number outside the domain of the relation asked for (a restitution outside [0, 1), a
    #: speed outside the range of the ε(V) correlation).
    OUT_OF_RANGE = "out_of_range"
    #: A stiffness that cannot be derived (a barrier test without its speed, mass or crush).
    STIFFNESS = "stiffness"


class ReconstructionError(JaxcrashError):
    """Evidence a reconstruction cannot use, on one line; ``kind`` is a :class:`ReconstructionKind`.

    Args:
        message: what is wrong, on one line.
        kind: the :class:`ReconstructionKind`.
    """

    kind: ReconstructionKind

    def __init__(self, message: str, kind: ReconstructionKind):
        super().__init__(message, kind)
