"""I/O layer: readers of measured crash-test data (plain NumPy, SI units inside).

``read_ev5`` reads NHTSA "EV5 ASCII X-Y" downloads (folder, .zip or .EV5 header), ``read_mme``
ISO-MME (ISO/TS 13499) tests (folder, .zip or .mme header) and ``read_csv`` delimited text time
series, each into a :class:`Test`; ``Test.trace(curve)`` loads one channel as a :class:`Trace`.
``read_test`` picks the reader from the path. Every problem with the data raises
:class:`DataError`, whose one-line message names the file and line.
"""

from __future__ import annotations

import zipfile

from ._source import display_name, locate
from .errors import DataError
from .ev5 import UNITS, read_ev5, si_unit
from .mme import read_mme
from .text import read_csv
from .trace import Barrier, Channel, Occupant, Restraint, Test, Trace, Vehicle

__all__ = [
    "UNITS",
    "Barrier",
    "Channel",
    "DataError",
    "Occupant",
    "Restraint",
    "Test",
    "Trace",
    "Vehicle",
    "read_csv",
    "read_ev5",
    "read_mme",
    "read_test",
    "si_unit",
]

_TEXT_SUFFIXES = (".csv", ".txt", ".tsv", ".dat")


def _kinds(names) -> set[str]:
    kinds = set()
    for name in names:
        low = name.lower()
        if low.endswith(".ev5"):
            kinds.add("ev5")
        elif low.endswith(".mme"):
            kinds.add("mme")
    return kinds


def read_test(path, **options) -> Test:
    """Read a crash test with the reader its path calls for.

    A folder or ``.zip`` holding an ``.EV5`` header → :func:`read_ev5`, one holding a ``.mme``
    header → :func:`read_mme`; an ``.EV5`` / ``.mme`` file → the same; ``.csv``, ``.txt``,
    ``.tsv``, ``.dat`` → :func:`read_csv`. ``options`` go to that reader (e.g. ``units=`` for
    text, ``velocity_unit=`` for ISO-MME). Anything else raises :class:`DataError`.
    """
    p, kind = locate(path)
    name = display_name(p)
    if kind == "dir":
        try:
            kinds = _kinds(c.name for c in p.iterdir() if c.is_file())
        except OSError as exc:
            raise DataError(name, f"cannot list folder: {exc.strerror}") from None
    elif kind == "file":
        suffix = p.suffix.lower()
        if suffix == ".ev5":
            return read_ev5(p, **options)
        if suffix == ".mme":
            return read_mme(p, **options)
        if suffix in _TEXT_SUFFIXES:
            return read_csv(p, **options)
        if not zipfile.is_zipfile(p):
            raise DataError(
                name, "unknown format: not a folder, .zip, .EV5, .mme or text (.csv .txt .tsv .dat) file"
            )
        try:
            with zipfile.ZipFile(p) as zf:
                kinds = _kinds(zf.namelist())
        except (OSError, zipfile.BadZipFile) as exc:
            raise DataError(name, f"cannot open zip archive: {exc}") from None
    else:
        raise DataError(name, "no such file or folder")
    if kinds == {"ev5"}:
        return read_ev5(p, **options)
    if kinds == {"mme"}:
        return read_mme(p, **options)
    if not kinds:
        raise DataError(name, "unknown format: no .EV5 or .mme header found")
    raise DataError(name, "ambiguous: holds both .EV5 and .mme headers; read it with read_ev5 or read_mme")
