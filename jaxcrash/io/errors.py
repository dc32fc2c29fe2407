"""I/O layer: the one error type of the readers, and the kinds of failure it names.

A :class:`DataError` says, on one line, which file is wrong, where (line number, when there is
one) and what is wrong: ``v10146.EV5:12: truncated header: no ----- END ----- marker``. Its
``kind`` (a :class:`DataKind`) says which class of failure it is, so a caller can branch on it
without reading the text.
"""

from __future__ import annotations

import enum

from ..errors import JaxcrashError

__all__ = ["DataError", "DataKind"]


class DataKind(enum.Enum):
    """What is wrong with crash-test data (the ``kind`` of a :class:`DataError`)."""

    #: A file, folder, header, section, field, line or listed channel that is not there.
    MISSING = "missing"
    #: The operating system or the zip library could not read what is there.
    UNREADABLE = "unreadable"
    #: Not a format (or a layout of one) that a reader handles.
    UNSUPPORTED = "unsupported"
    #: Several candidates where one is needed (two headers, two formats, two equal names).
    AMBIGUOUS = "ambiguous"
    #: Text that does not parse as the format says: field counts, numbers, duplicates, time grids.
    MALFORMED = "malformed"
    #: A unit that is unknown, missing, or of another quantity than the one needed.
    UNITS = "units"
    #: A value outside the accepted physical range (mass, speed), or not finite once in SI.
    IMPLAUSIBLE = "implausible"
    #: Well-formed data that cannot serve the request: a channel not installed, without valid
    #: samples, too short, on another clock. The default for callers that name no kind.
    UNUSABLE = "unusable"


class DataError(JaxcrashError):
    """Malformed or unusable crash-test data, on one line: ``file:line: problem``.

    Args:
        file: the name shown in the message: the file's base name, or ``archive.zip!member``
            inside a zip.
        problem: what is wrong (whitespace runs are collapsed to one space).
        line: 1-based line number, or ``None`` when there is none.
        kind: the class of failure (default :attr:`DataKind.UNUSABLE`).

    Attributes ``file``, ``line``, ``problem`` and ``kind`` keep the arguments.
    """

    kind: DataKind

    def __init__(
        self, file: str, problem: str, line: int | None = None, kind: DataKind = DataKind.UNUSABLE
    ) -> None:
        self.file = str(file)
        self.line = line
        self.problem = " ".join(str(problem).split())  # always one line
        where = self.file if line is None else f"{self.file}:{line}"
        super().__init__(f"{where}: {self.problem}", kind)

    def __reduce__(self):  # pickles (e.g. across processes) with its arguments, not the message
        return (type(self), (self.file, self.problem, self.line, self.kind))
