"""I/O layer: reader for time series in delimited text (CSV, TSV, whitespace-separated).

``read_csv(path)`` reads one time column followed by one or more channel columns into a
:class:`~jaxcrash.io.trace.Test`; ``Test.trace(n)`` gives channel ``n`` (1 = the first column
after time, in column order) as a :class:`~jaxcrash.io.trace.Trace` in SI units. ``path`` is
the file (any name), or a folder or ``.zip`` holding one ``.csv``/``.txt``/``.tsv``/``.dat``
file (opened by :func:`~jaxcrash.io.archive.open_archive`, as the other readers' tests are).

The layout it accepts:

* Lines starting with ``#`` are comments (kept in ``Test.comment``); blank lines are skipped.
* The delimiter is ``,``, ``;`` or TAB if the first line holds one (tried in that order), else
  runs of whitespace; or pass ``delimiter=``. Cells may be quoted. A decimal comma is not
  supported.
* An optional header row (a first row whose first cell is not a number) names the columns and
  may give units in brackets:
  ``time (s), accel_x (g), force [kN]``. The time column may also give its unit as a suffix:
  ``Time_ms`` / ``time s``. A second header row of units only (``s, g, kN``) is recognised too.
* Units given by the caller win over the header: ``units={"accel_x": "g"}`` (by column name or
  channel number), ``units=["g", "kN"]`` (one per channel), ``units="g"`` (all channels) and
  ``time_unit="ms"``. No unit is ever guessed: a column without one is an error.

Units are those of :data:`~jaxcrash.io._source.TEXT_UNITS` (``g`` = 9.80665 m/s², ``m/s^2``,
``m/s**2``, ``N``, ``kN``, ``mm``, ``m/s``, ``km/h``, ``s``, ``ms``, …) or NHTSA codes.

The time column must increase with a constant step: each step within 1e-6 (relative) of the
mean step, plus the rounding of the times as printed (half a unit of their last digit each,
at most a quarter step); the sample rate is 1 / step. Every
problem raises :class:`~jaxcrash.io.errors.DataError` naming the file and line (and column).
``vehicle_mass_kg`` and ``impact_speed_mps`` (a text file has no header for them) go into a
single :class:`~jaxcrash.io.trace.Vehicle` number 1 and into every trace.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._source import (
    checked_mass,
    checked_speed,
    decode,
    numeric_table,
    text_unit,
    to_si,
)
from .archive import Layout, display_name, open_archive
from .errors import DataError, DataKind
from .trace import Channel, Source, Test, Trace, Vehicle, make_trace

__all__ = ["LAYOUT", "read_csv"]

#: A text time series: one file (any name), or the one text file in a folder or ``.zip``.
LAYOUT = Layout(
    suffixes=(".csv", ".txt", ".tsv", ".dat"),
    what="a text file (.csv .txt .tsv .dat)",
    header="text file (.csv .txt .tsv .dat)",
    headers="text files",
    any_file=True,
)

_BRACKET = re.compile(r"^(.*?)\s*[\(\[\{]\s*([^\)\]\}]*?)\s*[\)\]\}]\s*$")
_TIME_SUFFIX = re.compile(r"^(.*?)[\s_]+(s|sec|ms|msec|us)$", re.IGNORECASE)
_DECIMAL = re.compile(r"^[+-]?(\d*)(?:\.(\d*))?(?:[eE]([+-]?\d+))?$")
_SENSOR = {
    "acceleration": "AC",
    "force": "FO",
    "displacement": "DS",
    "velocity": "VE",
    "moment": "MO",
    "angle": "AN",
    "angular velocity": "AV",
    "angular acceleration": "AA",
    "pressure": "PR",
    "voltage": "VO",
}
#: Relative tolerance on the time step.
STEP_RTOL = 1e-6


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _known_unit(cell: str) -> bool:
    try:
        text_unit(cell)
    except KeyError:
        return False
    return True


def _splitter(first_line: str, delimiter: str | None) -> Callable[[str], list[str]] | None:
    if delimiter is None:
        delimiter = next((d for d in (",", ";", "\t") if d in first_line), " ")
    if delimiter in (" ", "whitespace") or (delimiter.strip() == "" and delimiter != "\t"):
        return None

    def split(line: str) -> list[str]:
        if '"' in line:
            cells = next(csv.reader([line], delimiter=delimiter))
        else:
            cells = line.split(delimiter)
        cells = [c.strip() for c in cells]
        if len(cells) > 1 and cells[-1] == "":
            cells.pop()  # a trailing delimiter
        return cells

    return split


def _merge_bracketed(tokens: list[str]) -> list[str]:
    """Whitespace-split header: glue ``(s)`` / ``[kN]`` tokens to the name before them."""
    out: list[str] = []
    for tok in tokens:
        if out and tok[:1] in "([{" and tok[-1:] in ")]}" and not _is_number(out[-1]):
            out[-1] = f"{out[-1]} {tok}"
        else:
            out.append(tok)
    return out


def _split_name(cell: str, first: bool) -> tuple[str, str | None]:
    m = _BRACKET.match(cell)
    if m and m.group(1):
        return m.group(1).strip(), (m.group(2).strip() or None)
    if first:
        m = _TIME_SUFFIX.match(cell)
        if m and m.group(1):
            return m.group(1).strip(), m.group(2)
    return cell.strip(), None


def _resolution(cell: str) -> float:
    """The last printed digit's place value of a number as written (0 if unknown)."""
    m = _DECIMAL.match(cell)
    if not m:
        return 0.0
    return 10.0 ** (int(m.group(3) or 0) - len(m.group(2) or ""))


def _user_units(
    units: str | Mapping[str | int, str] | Sequence[str | None] | None, names: list[str], fname: str
) -> dict[int, str]:
    """Channel index (0-based) → unit given by the caller."""
    n = len(names)
    if units is None:
        return {}
    if isinstance(units, str):
        return {i: units for i in range(n)}
    if isinstance(units, Mapping):
        out: dict[int, str] = {}
        lowered = [nm.lower() for nm in names]
        for key, unit in units.items():
            if isinstance(key, int) and not isinstance(key, bool):
                if not 1 <= key <= n:
                    raise DataError(
                        fname, f"units: no channel {key} (channels 1..{n})", kind=DataKind.MISSING
                    )
                out[key - 1] = unit
                continue
            hits = [i for i, nm in enumerate(lowered) if nm == str(key).strip().lower()]
            if not hits:
                raise DataError(
                    fname,
                    f"units: no column named {key!r} (columns: {', '.join(names)})",
                    kind=DataKind.MISSING,
                )
            if len(hits) > 1:
                raise DataError(
                    fname,
                    f"units: several columns are named {key!r}; use channel numbers",
                    kind=DataKind.AMBIGUOUS,
                )
            out[hits[0]] = unit
        return out
    listed = list(units)
    if len(listed) != n:
        raise DataError(fname, f"units: {len(listed)} given for {n} channel columns", kind=DataKind.UNITS)
    return {i: u for i, u in enumerate(listed) if u is not None}


def read_csv(
    path: str | Path,
    *,
    units: str | Mapping[str | int, str] | Sequence[str | None] | None = None,
    time_unit: str | None = None,
    delimiter: str | None = None,
    vehicle_mass_kg: float | None = None,
    impact_speed_mps: float | None = None,
) -> Test:
    """Read a delimited text time series (time column, then channel columns).

    Args:
        path: the text file, or a folder or ``.zip`` holding one (``.csv .txt .tsv .dat``).
        units: the channels' units, overriding the header: a mapping (column name or 1-based
            channel number → unit), a sequence (one unit per channel) or one unit for all.
        time_unit: the time column's unit, overriding the header.
        delimiter: ``None`` detects ``,`` ``;`` TAB or whitespace.
        vehicle_mass_kg: the mass of the vehicle the channels are on (vehicle 1).
        impact_speed_mps: its impact speed.

    Returns:
        The test: no id, ``title`` the file's stem, ``comment`` its ``#`` lines, one
        :class:`~jaxcrash.io.trace.Vehicle` when a mass or speed is given; ``source`` holds
        ``columns`` (the column names, time first) and ``time_unit``, each channel's ``source``
        its ``column`` (1-based, time is column 1).

    Raises:
        DataError: a missing, unreadable or malformed file, or a missing or unknown unit.
    """
    given_name = display_name(Path(path))
    mass = checked_mass(
        _number(vehicle_mass_kg, given_name, "vehicle_mass_kg"), given_name, "vehicle_mass_kg"
    )
    speed = checked_speed(
        _number(impact_speed_mps, given_name, "impact_speed_mps"), given_name, "impact_speed_mps"
    )
    archive, ref = open_archive(path, LAYOUT)
    fname = archive.display(ref)
    data = archive.read(ref)
    if not data.strip():
        raise DataError(fname, "empty file", kind=DataKind.MISSING)
    lines = decode(data).splitlines()

    comments, content = [], []
    for lineno, line in enumerate(lines, 1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            comments.append(s.lstrip("#").strip())
            continue
        content.append((lineno, line))
    if not content:
        raise DataError(fname, "no data rows (only comments)", len(lines), DataKind.MISSING)
    split = _splitter(content[0][1], delimiter)

    def cells_of(line: str, header: bool = False) -> list[str]:
        if split is not None:
            return split(line)
        toks = line.split()
        return _merge_bracketed(toks) if header else toks

    # header row(s)
    header_line = None
    first = cells_of(content[0][1], header=True)
    rows = content
    if _is_number(cells_of(content[0][1])[0]):  # a header's first cell names the time column
        ncols = len(cells_of(content[0][1]))
        names = ["time"] + [f"channel {i}" for i in range(1, ncols)]
        header_units: list[str | None] = [None] * ncols
    else:
        header_line = content[0][0]
        parsed = [_split_name(c, i == 0) for i, c in enumerate(first)]
        names = [nm or f"column {i + 1}" for i, (nm, _) in enumerate(parsed)]
        header_units = [u for _, u in parsed]
        ncols = len(names)
        rows = content[1:]
        if rows:
            second = cells_of(rows[0][1])
            if (
                len(second) == ncols
                and not _is_number(second[0])
                and all(c == "" or _known_unit(c) for c in second)
                and any(second)
            ):
                header_units = [_normalise_cell(c) or u for c, u in zip(second, header_units)]
                rows = rows[1:]
    if ncols < 2:
        raise DataError(
            fname,
            f"{ncols} column: need a time column and at least one channel",
            header_line or content[0][0],
            DataKind.MALFORMED,
        )
    nch = ncols - 1

    # units
    given = _user_units(units, names[1:], fname)
    t_unit = time_unit if time_unit is not None else header_units[0]
    if t_unit is None:
        raise DataError(
            fname,
            f"no unit for the time column {names[0]!r}: write it in the header "
            f"(e.g. 'time (s)') or pass time_unit=",
            header_line,
            DataKind.UNITS,
        )
    try:
        tq, _, t_factor = text_unit(t_unit)
    except KeyError:
        tq, t_factor = None, 0.0
    if tq != "time":
        raise DataError(
            fname, f"unknown time unit {t_unit!r} of column 1 ({names[0]})", header_line, DataKind.UNITS
        )
    ch_units = []
    for i in range(nch):
        u = given.get(i, header_units[i + 1])
        col = f"column {i + 2} ({names[i + 1]})"
        if u is None:
            raise DataError(
                fname,
                f"no unit for {col}: write it in the header (e.g. '{names[i + 1]} (g)') or pass units=",
                header_line,
                DataKind.UNITS,
            )
        try:
            ch_units.append((u, *text_unit(u)))
        except KeyError:
            raise DataError(fname, f"unknown unit {u!r} of {col}", header_line, DataKind.UNITS) from None

    # data rows
    if not rows:
        raise DataError(fname, "no data rows", content[-1][0], DataKind.MISSING)
    table, linenos = [], []
    for lineno, line in rows:
        cells = cells_of(line)
        if len(cells) != ncols:
            raise DataError(fname, f"{len(cells)} columns, expected {ncols}", lineno, DataKind.MALFORMED)
        table.append(cells)
        linenos.append(lineno)
    arr = numeric_table(table, linenos, fname, names)
    n = len(arr)
    if n < 2:
        raise DataError(
            fname, "only one data row: no time step to get the sample rate", linenos[0], DataKind.MALFORMED
        )

    # time: increasing, constant step
    t = arr[:, 0]
    dt = np.diff(t)
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0))
        raise DataError(
            fname,
            f"time not increasing: {t[k + 1]:.9g} after {t[k]:.9g} {t_unit}",
            linenos[k + 1],
            DataKind.MALFORMED,
        )
    step = float((t[-1] - t[0]) / (n - 1))
    res = np.array([_resolution(cells[0]) for cells in table])
    # rounding of the printed times: each is off by up to half its last digit (but a
    # quarter step at most, so that a missing sample is always caught)
    rounding = np.minimum(0.5 * (res[:-1] + res[1:]) * (1 + 1e-9), 0.25 * step)
    tol = STEP_RTOL * step + rounding
    off = np.abs(dt - step) > tol
    if off.any():
        k = int(np.argmax(off))
        raise DataError(
            fname,
            f"irregular time: step {dt[k]:.9g} {t_unit} from {t[k]:.9g} to "
            f"{t[k + 1]:.9g}, expected {step:.9g} {t_unit}",
            linenos[k + 1],
            DataKind.MALFORMED,
        )

    t_s = t * t_factor
    step_s = step * t_factor
    nfp = round(t_s[0] / step_s)
    channels = tuple(
        Channel(
            curve=i + 1,
            vehicle_number=1,
            name=names[i + 1],
            quantity=quantity,
            unit=si,
            original_unit=u,
            sensor_type=_SENSOR.get(quantity, ""),
            location="",
            attachment="",
            axis="",
            sample_rate_hz=1.0 / step_s,
            t_start_s=nfp * step_s,
            n_samples=n,
            file=ref,
            header_line=header_line,
            source=Source(column=i + 2),
        )
        for i, (u, quantity, si, _) in enumerate(ch_units)
    )
    vehicles = (Vehicle(1, mass, speed),) if (mass is not None or speed is not None) else ()
    loader = _Loader(arr, t_s, tuple(factor for *_, factor in ch_units), tuple(linenos), fname, 1.0 / step_s)
    return Test(
        test_id=None,
        title=Path(ref.rsplit("!", 1)[-1]).stem,
        date=None,
        comment="; ".join(c for c in comments if c),
        closing_speed_mps=speed,
        impact_angle_deg=None,
        vehicles=vehicles,
        channels=channels,
        path=ref,
        source=Source(columns=tuple(names), time_unit=t_unit),
        loader=loader,
    )


@dataclass(frozen=True, eq=False)
class _Loader:
    """Gives a text file's columns, parsed at once (:class:`~jaxcrash.io.trace.ChannelLoader`)."""

    table: np.ndarray  # the file's numbers, time first
    time_s: np.ndarray
    factors: tuple[float, ...]  # to SI, one per channel
    linenos: tuple[int, ...]
    fname: str
    sample_rate_hz: float

    def load(self, test: Test, channel: Channel) -> Trace:
        """Channel ``curve`` = column ``curve + 1`` (see :class:`~jaxcrash.io.trace.ChannelLoader`)."""
        ch = channel
        values = to_si(
            self.table[:, ch.curve],
            self.factors[ch.curve - 1],
            self.fname,
            f"column {ch.curve + 1} ({ch.name})",
            ch.original_unit,
            ch.unit,
            list(self.linenos),
        )
        return make_trace(
            test,
            ch,
            self.time_s.copy(),
            values,
            quantity=ch.quantity,
            unit=ch.unit,
            original_unit=ch.original_unit,
            sample_rate_hz=self.sample_rate_hz,
            initial_velocity_mps=test.mass_and_speed(ch.vehicle_number)[1],
            valid_until_s=None,
            source=ch.file or "",
        )


def _normalise_cell(cell: str) -> str | None:
    """A units-row cell as a unit spelling (brackets dropped), ``None`` if empty."""
    s = cell.strip()
    if len(s) >= 2 and s[0] + s[-1] in ("()", "[]", "{}"):
        s = s[1:-1].strip()
    return s or None


def _number(x, fname: str, name: str) -> float | None:
    if x is None:
        return None
    try:
        return float(x)
    except (TypeError, ValueError):
        raise DataError(fname, f"{name} must be a number, got {x!r}", kind=DataKind.MALFORMED) from None
