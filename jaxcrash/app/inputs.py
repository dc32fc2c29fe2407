"""Application layer: the command line's input files — TOML documents (fit cases, scenarios),
the checks of their values, and where measured tests live (the data root).

Every check raises :class:`Problem` with a message that names the key (``where``); the loader
of each kind of file adds the file's name, so the user reads one line
``"<file>: <where>: <problem>"``. Unknown keys are errors (:func:`check_keys`), so a typo is
never silently ignored.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib


class UsageError(Exception):
    """Bad arguments found after parsing (a --fix value, a window); one line."""


class InputFileError(ValueError):
    """An input file that cannot be used; ``str()`` is ``"<file>: <problem>"`` (one line)."""

    def __init__(self, path, problem: str):
        super().__init__(f"{path}: {problem}")


def data_root() -> Path:
    """Where measured tests live: ``$JAXCRASH_DATA``, else ``../shared/data`` from the working
    directory (the layout beside a checkout)."""
    configured = os.environ.get("JAXCRASH_DATA")
    return Path(configured) if configured else Path.cwd().parent / "shared" / "data"


def resolve_data_path(value: str, base: Path, *, beside_as_fallback: bool = False) -> Path:
    """A test named in an input file: absolute; relative to the file's folder ``base`` when it
    starts with "./" or "../"; else under the data root (or, with ``beside_as_fallback``, beside
    the file when the data root lacks it).

    Args:
        value: The path as written in the input file.
        base: The folder of the input file.
        beside_as_fallback: Use the path beside the file when the data root lacks it.

    Returns:
        The path of the test (not checked to exist).
    """
    path = Path(value)
    if path.is_absolute():
        return path
    if value.startswith("./") or value.startswith("../"):
        return (base / path).resolve()
    under_root = data_root() / path
    if beside_as_fallback and not _exists(under_root) and _exists(base / path):
        return (base / path).resolve()
    return under_root


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except OSError:  # a name longer than the file system allows
        return False


def load_toml(
    path: str | os.PathLike[str], error: type[InputFileError], kind: str, parse: Callable[[Path, dict], T]
) -> T:
    """``parse(path, document)`` of the TOML file at ``path``; a :class:`Problem` it raises, and
    any problem reading the file, become ``error(path, problem)``, one line naming the file.

    Args:
        path: The TOML file.
        error: The error class to raise, naming the file.
        kind: What the file is, for messages ("case", "scenario").
        parse: Turns the file's path and document into the result.

    Returns:
        What ``parse`` returns.

    Raises:
        InputFileError: (of class ``error``) The file cannot be read or parsed, or ``parse``
            raised :class:`Problem`.
    """
    path = Path(path)
    document = read_toml(path, error, kind)
    try:
        return parse(path, document)
    except Problem as problem:
        raise error(path, str(problem)) from None


def read_toml(path: Path, error: type[InputFileError], kind: str) -> dict:
    """The TOML document at ``path``, or ``error(path, problem)`` naming what is wrong with it.

    Args:
        path: The TOML file.
        error: The error class to raise, naming the file.
        kind: What the file is, for messages.

    Returns:
        The parsed TOML document.

    Raises:
        InputFileError: (of class ``error``) The file is missing, a directory, unreadable or
            not valid TOML.
    """
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(path, f"no such {kind} file") from None
    except IsADirectoryError:
        raise error(path, f"is a directory, not a {kind} file") from None
    except (OSError, UnicodeDecodeError) as problem:
        reason = problem.strerror if isinstance(problem, OSError) and problem.strerror else problem
        raise error(path, f"cannot be read ({reason})") from None
    except tomllib.TOMLDecodeError as problem:
        raise error(path, f"not valid TOML: {problem}") from None


class Problem(Exception):
    """A problem found below the file level; the loader adds the file name."""


def is_number(value: Any) -> bool:
    """Whether ``value`` is an int or float (not a bool).

    Args:
        value: A value read from a TOML document.

    Returns:
        True for an int or float that is not a bool.
    """
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def number(
    value: Any,
    where: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    low: float | None = None,
    high: float | None = None,
) -> float:
    """A finite number, checked against the constraints given.

    Args:
        value: The value read.
        where: The key, for messages.
        positive: Require ``value > 0``.
        nonnegative: Require ``value >= 0``.
        low: With ``high``, require ``low < value <= high``.
        high: With ``low``, the upper end of that interval.

    Returns:
        The value as a float.

    Raises:
        Problem: The value is not a finite number or breaks a constraint.
    """
    if not is_number(value):
        raise Problem(f"{where} must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise Problem(f"{where} must be finite, got {value!r}")
    if positive and not x > 0.0:
        raise Problem(f"{where} must be positive, got {value!r}")
    if nonnegative and not x >= 0.0:
        raise Problem(f"{where} must be >= 0, got {value!r}")
    if low is not None and high is not None and not low < x <= high:
        raise Problem(f"{where} must lie in ({low:g}, {high:g}], got {value!r}")
    return x


def integer(value: Any, where: str, *, least: int = 1) -> int:
    """An integer (not a bool) of at least ``least``.

    Args:
        value: The value read.
        where: The key, for messages.
        least: The smallest value allowed.

    Returns:
        The value as an int.

    Raises:
        Problem: The value is not an integer or is below ``least``.
    """
    if not isinstance(value, int) or isinstance(value, bool):
        raise Problem(f"{where} must be an integer, got {value!r}")
    if value < least:
        raise Problem(f"{where} must be at least {least}, got {value!r}")
    return int(value)


def vector(value: Any, where: str, length: int = 2) -> list[float]:
    """A list of ``length`` finite numbers.

    Args:
        value: The value read.
        where: The key, for messages.
        length: The number of elements required.

    Returns:
        The elements as floats.

    Raises:
        Problem: The value is not a list of ``length`` finite numbers.
    """
    if not (isinstance(value, list) and len(value) == length):
        raise Problem(f"{where} must be a list of {length} numbers, got {value!r}")
    return [number(v, f"{where}[{i}]") for i, v in enumerate(value)]


def string(value: Any, where: str) -> str:
    """A non-empty string (not only whitespace).

    Args:
        value: The value read.
        where: The key, for messages.

    Returns:
        The string, unchanged.

    Raises:
        Problem: The value is not a non-empty string.
    """
    if not isinstance(value, str) or not value.strip():
        raise Problem(f"{where} must be a non-empty string, got {value!r}")
    return value


def table_of(value: Any, where: str) -> dict:
    """A TOML table.

    Args:
        value: The value read.
        where: The key, for messages.

    Returns:
        The table, unchanged.

    Raises:
        Problem: The value is not a table.
    """
    if not isinstance(value, dict):
        raise Problem(f"{where} must be a table, got {value!r}")
    return value


def check_keys(table: Mapping, allowed: Sequence[str], where: str, what: str = "") -> None:
    """Refuses a key of ``table`` that is not in ``allowed``.

    Args:
        table: The table read.
        allowed: The keys allowed, in the order the message lists them.
        where: The table's name, for messages.
        what: Text added after the unknown key in the message.

    Raises:
        Problem: The table has a key not in ``allowed``.
    """
    unknown = [key for key in table if key not in allowed]
    if unknown:
        raise Problem(f"{where}: unknown key {unknown[0]!r}{what} (allowed: {', '.join(allowed)})")
