"""Application layer: the files a command writes — checked before any work, written all or none.

A command names its outputs (:class:`Output`) and its inputs (the case or scenario file, the
test's path, the data root) up front. :func:`check_outputs` refuses, before anything is
computed, an output that cannot be created, or that resolves (symlinks and ``..`` followed) to
an input or into an input folder: jaxcrash never modifies what it reads. :func:`write_outputs`
renders every output to a temporary file beside its target and renames them into place only
when all of them succeeded, so a failure leaves none behind. The temporary name has a fixed
length, so any legal output name stays legal.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import math
import os
import tempfile
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from .inputs import data_root

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Default limits where the file system does not say (Linux's NAME_MAX and PATH_MAX).
_NAME_MAX = 255
_PATH_MAX = 4096
#: Suffixes of test files that are read together with the other files of their folder.
_HEADER_SUFFIXES = (".ev5", ".mme")


#: Writes one output's bytes to an open binary stream (a PNG, a JSON document).
Renderer = Callable[[IO[bytes]], object]


class OutputPathError(Exception):
    """An output that cannot or must not be written; ``str()`` is ``"<path>: <problem>"``."""

    def __init__(self, path: str, problem: str):
        super().__init__(f"{path}: {problem}")


@dataclass(frozen=True)
class Output:
    """A file a command will write: ``path`` as the user gave it, ``option`` naming where it was
    given (``--plot``, ``[output] json``) and the ``suffix`` its name must end in."""

    path: str
    option: str
    suffix: str


@dataclass(frozen=True)
class Input:
    """Something a command reads: a file, or a folder whose whole tree is read (``what``
    names it in messages: "the case file", "the test", "the data root")."""

    path: Path
    what: str


def test_inputs(path: str | os.PathLike[str]) -> list[Input]:
    """What reading the test at ``path`` reads: a folder's whole tree; a header file (EV5,
    ISO-MME) and the folder of channel files beside it; any other file (zip, CSV) itself.

    Args:
        path: The test as the user named it.

    Returns:
        The test, and for a header file also its folder.
    """
    path = Path(path)
    inputs = [Input(path, "the test")]
    if path.suffix.lower() in _HEADER_SUFFIXES:
        inputs.append(Input(path.parent, "the test's folder"))
    return inputs


def _resolved(path: Path) -> Path:
    return Path(os.path.realpath(path))


def _limit(directory: Path, name: str, default: int) -> int:
    try:
        return os.pathconf(directory, name)
    except (OSError, ValueError):
        return default


def _within(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def _check_one(output: Output, inputs: Sequence[tuple[Path, Input]]) -> Path:
    """The resolved target of ``output``, or OutputPathError."""
    raw = output.path
    if not raw:
        raise OutputPathError(raw, f"{output.option}: empty file name")
    target = Path(raw)
    if target.suffix.lower() != output.suffix:
        raise OutputPathError(raw, f"{output.option}: file name must end in {output.suffix}")
    directory = target.parent
    name_max = _limit(directory if directory.is_dir() else Path("."), "PC_NAME_MAX", _NAME_MAX)
    if len(os.fsencode(target.name)) > name_max:
        raise OutputPathError(
            raw[:60] + "…",
            f"{output.option}: file name is {len(os.fsencode(target.name))} "
            f"bytes; the file system allows at most {name_max}",
        )
    try:
        resolved = _resolved(target)
        if len(os.fsencode(str(resolved))) > _limit(Path("."), "PC_PATH_MAX", _PATH_MAX):
            raise OutputPathError(
                raw[:60] + "…", f"{output.option}: path is longer than the file system allows"
            )
        for resolved_input, source in inputs:
            if _within(resolved, resolved_input) or (
                resolved.exists() and resolved_input.exists() and os.path.samefile(resolved, resolved_input)
            ):
                where = "is" if resolved == resolved_input else "lies inside"
                raise OutputPathError(
                    raw,
                    f"{output.option}: {where} {source.what} ({source.path}), which "
                    "jaxcrash only reads; choose another output path",
                )
        if resolved.is_dir():
            raise OutputPathError(raw, f"{output.option}: is a directory")
        if not resolved.parent.is_dir():
            raise OutputPathError(raw, f"{output.option}: directory {str(directory)!r} does not exist")
        if not os.access(resolved.parent, os.W_OK | os.X_OK):
            raise OutputPathError(raw, f"{output.option}: directory {str(directory)!r} is not writable")
    except OSError as error:
        raise OutputPathError(raw[:60], f"{output.option}: {error.strerror or error}") from None
    return resolved


def check_outputs(outputs: Iterable[Output], inputs: Iterable[Input]) -> None:
    """Refuses (OutputPathError) any output that cannot be created where it is named, that is
    or lies inside one of ``inputs``, or that two options name at once.

    Args:
        outputs: The outputs the command will write.
        inputs: What the command reads.

    Raises:
        OutputPathError: An output cannot or must not be written.
    """
    resolved_inputs = []
    for source in inputs:
        try:
            resolved_inputs.append((_resolved(source.path), source))
        except OSError:  # an input too long to resolve is reported by its reader
            continue
    seen: dict[Path, Output] = {}
    for output in outputs:
        target = _check_one(output, resolved_inputs)
        if target in seen:
            raise OutputPathError(output.path, f"{output.option}: is also the {seen[target].option} file")
        seen[target] = output


def write_outputs(files: Sequence[tuple[Output, Renderer]]) -> None:
    """Writes each ``(output, render)``: ``render(stream)`` into a temporary file beside the
    target, for all of them, then renames them into place. On any failure no output (and no
    temporary) remains, and the error propagates (an OSError as OutputPathError).

    Args:
        files: Each output with the renderer of its bytes.

    Raises:
        OutputPathError: Writing an output failed with an OSError.
    """
    temporaries: list[tuple[Output, str, Path]] = []
    placed: list[Path] = []
    current = None
    try:
        for current, render in files:
            target = _resolved(Path(current.path))
            descriptor, temporary = tempfile.mkstemp(dir=target.parent, prefix=".jaxcrash-", suffix=".tmp")
            temporaries.append((current, temporary, target))
            with os.fdopen(descriptor, "wb") as stream:
                render(stream)
            os.chmod(temporary, _default_file_mode())
        for _, temporary, target in temporaries:
            os.replace(temporary, target)
            placed.append(target)
    except BaseException as error:
        for _, temporary, _ in temporaries:
            _remove(Path(temporary))
        for target in placed:
            _remove(target)
        if isinstance(error, OSError) and current is not None:
            raise OutputPathError(
                current.path, f"{current.option}: cannot write: {error.strerror or error}"
            ) from None
        raise


def json_text(document: Any) -> str:
    """Strict JSON of ``document`` (indented, newline-terminated): NaN and ±inf become null, so
    an undefined quantity is written as undefined, never as an invalid token.

    Args:
        document: Dicts, lists, tuples and JSON-able values.

    Returns:
        The JSON text, ending in a newline.
    """
    return json.dumps(_finite(document), indent=2, allow_nan=False) + "\n"


def json_number(value: Any) -> Any:
    """A JSON-safe number for a document: NaN and ±inf become None (undefined).

    Args:
        value: A number, a bool or None.

    Returns:
        None and bools unchanged; otherwise the value as a float, or None when not finite.
    """
    if value is None or isinstance(value, bool):
        return value
    value = float(value)
    return value if math.isfinite(value) else None


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _remove(path: Path) -> None:
    path.unlink(missing_ok=True)


def _default_file_mode() -> int:
    """0o666 less the process umask: the mode ``open`` would give a new file."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


# --------------------------------------------------------------------------- for the commands


def protected(*inputs: Input) -> list[Input]:
    """The inputs of a command, and the data root, which every command may read."""
    return [*inputs, Input(data_root(), "the data root (JAXCRASH_DATA)")]


def preload_plotting() -> None:
    """Starts importing matplotlib's figure and PNG writer in a background thread, for a
    command that will draw one after its computation: the import (most of a second) overlaps
    the programs' compilation and runs, which do not hold Python's lock. It holds that lock
    itself, so it waits its turn behind the programs being traced (``tracing_turn``): called
    after a command has started compiling ahead, it runs while XLA compiles."""
    threading.Thread(target=_import_plotting, name="jaxcrash-matplotlib", daemon=True).start()


def _import_plotting() -> None:
    from ..compilation import tracing_turn  # here: commands that draw nothing need no JAX

    # A missing matplotlib: the plot itself reports it.
    with contextlib.suppress(ImportError), tracing_turn():
        importlib.import_module("matplotlib.figure")
        importlib.import_module("matplotlib.backends.backend_agg")


def png(figure: Figure) -> Renderer:
    """A renderer of ``figure`` (matplotlib) as PNG, for :func:`write_outputs`.

    Args:
        figure: The matplotlib figure.

    Returns:
        A renderer that saves the figure as PNG to its stream.
    """
    return lambda stream: figure.savefig(stream, format="png")


def json_content(document: dict) -> Renderer:
    """A renderer of ``document`` as strict JSON (:func:`json_text`).

    Args:
        document: The JSON document (converted to text at once).

    Returns:
        A renderer that writes the UTF-8 JSON text to its stream.
    """
    text = json_text(document)
    return lambda stream: stream.write(text.encode("utf-8"))


#: The suffixes a table may be written as.
TABLE_SUFFIXES = (".parquet", ".csv")


def table_content(columns: Mapping[str, np.ndarray | Sequence[Any]], suffix: str) -> Renderer:
    """A renderer of a table (column name → values, all of one length) as Parquet (pyarrow) or
    CSV, by ``suffix``. NaN is written as a missing value (Parquet null, an empty CSV field), so
    an undefined number is never a number in the table.

    Args:
        columns: the columns, in order: numbers (float, int, bool) or strings.
        suffix: ``.parquet`` or ``.csv``.

    Returns:
        The renderer.
    """
    if suffix == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise OutputPathError(suffix, "Parquet needs pyarrow: pip install 'jaxcrash[scale]'") from None
        arrays = {}
        for name, values in columns.items():
            values = np.asarray(values)
            mask = np.isnan(values) if values.dtype.kind == "f" else None
            arrays[name] = pa.array(values, mask=mask)
        table = pa.table(arrays)
        return lambda stream: pq.write_table(table, stream)
    rows = [",".join(_csv_field(str(name)) for name in columns)]
    cells = [[_csv_cell(value) for value in np.asarray(values).tolist()] for values in columns.values()]
    rows.extend(",".join(row) for row in zip(*cells))
    text = "\n".join(rows) + "\n"
    return lambda stream: stream.write(text.encode("utf-8"))


def _csv_cell(value: Any) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return _csv_field(str(value))


def _csv_field(text: str) -> str:
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"\n') else text


def write_all(files: Sequence[tuple[Output, Callable[[], Renderer]]], notice: IO[str]) -> None:
    """Renders and writes every output at once (none on failure), then says what was written.

    Args:
        files: Each output with a function that makes its renderer.
        notice: Where the "wrote <path>" lines go.

    Raises:
        OutputPathError: Writing an output failed (:func:`write_outputs`).
    """
    write_outputs([(output, make()) for output, make in files])
    for output, _ in files:
        print(f"wrote {output.path}", file=notice)


def show(text: str) -> None:
    """A command's report on stdout (JSON text ends in a newline already).

    Args:
        text: The report; a newline is added unless it ends in one.
    """
    print(text, end="" if text.endswith("\n") else "\n")


def optional(path: str | os.PathLike[str] | None, option: str, suffix: str) -> Output | None:
    """The :class:`Output` of an option given, or None.

    Args:
        path: The path given, or None when the option was not given.
        option: Where it was given (``--json``, ``[output] plot``).
        suffix: The suffix its name must end in.

    Returns:
        The output, or None when ``path`` is None.
    """
    return None if path is None else Output(str(path), option, suffix)


def given(*outputs: Output | None) -> list[Output]:
    """The outputs that were asked for."""
    return [output for output in outputs if output is not None]


__all__ = [
    "TABLE_SUFFIXES",
    "Input",
    "Output",
    "OutputPathError",
    "check_outputs",
    "given",
    "json_content",
    "json_number",
    "json_text",
    "optional",
    "png",
    "protected",
    "show",
    "table_content",
    "test_inputs",
    "write_all",
    "write_outputs",
]
