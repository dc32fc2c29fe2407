"""I/O layer: reader for ISO-MME crash-test data (ISO/TS 13499, "multimedia data exchange format
for impact tests").

``read_mme(path)`` takes the test's folder, a ``.zip`` of it (members are read in memory,
nothing is extracted) or the ``<name>.mme`` header itself. The layout::

    <name>.mme                 test header: "Name of the field   :value" lines
    Channel/<name>.chn         channel list: "Number of channels", "Name of channel 001 :code / name"
    Channel/<name>.001, ...    one channel each: header lines, then one sample per line

Header and channel files are lines of a field name (padded), a colon and the value; ``NOVALUE``
(or nothing) after the colon means "not given". A channel file's header ends at the first line
without a colon; the samples follow, one per line, in the file's ``Unit``, at times
``Time of first sample + k * Sampling interval`` (s), ``k = 0 .. Number of samples - 1``.
Only such "implicit" time is supported (not a separate time channel).

The returned :class:`~jaxcrash.io.trace.Test` lists the channels of the ``.chn`` (or, without a
``.chn``, the channel files present), with what their file headers say (sample rate, unit,
test object) peeked at once; :meth:`~jaxcrash.io.trace.Test.trace` reads channel ``n`` (its
1-based file number, ``<name>.00n``) on demand, checked and converted to SI, ``original_unit``
keeping the file's unit. The 16-character channel code (e.g. ``11HEADCG0000ACXP``: test object,
position, main location, three fine locations, physical dimension ``AC``/``FO``/``DS``/``VE``,
direction ``X``/``Y``/``Z``/``R``, filter class) gives ``vehicle_number`` (test object),
``location`` (main location), ``attachment`` (fine locations), ``sensor_type`` (physical
dimension) and ``axis`` (direction) where the channel file does not give them itself.

Test objects become :class:`~jaxcrash.io.trace.Vehicle` records (``number`` = test object
number): ``Mass test object n`` in kg, ``Velocity test object n`` converted to m/s. A velocity
or mass may carry its unit after the value (``56 km/h``, ``15.6 m/s``, ``1500 kg``) or in the
field name (``Velocity test object 1 (m/s)``); a bare velocity (``Velocity test object 1 :15.6``)
is taken as m/s, the SI unit ISO/TS 13499 headers use (its sample header gives a 965 kg mobile
barrier at ``:13.92``, i.e. 50 km/h) — change that with ``velocity_unit="km/h"`` — and a bare
mass as kg.

The folder, zip and header are opened by :func:`~jaxcrash.io.archive.open_archive` (files are
looked for in ``Channel/`` first, then beside the header). Every problem raises
:class:`~jaxcrash.io.errors.DataError` naming the file and line; a channel whose file is absent
or broken is listed (``file`` ``None``, or ``status`` ``"ER"`` with ``sample_rate_hz`` NaN) and
raises only when it is asked for.

What the common records have no field for is in their ``source``:

- ``Test.source``: ``version``, ``regulation``, ``performer`` (Laboratory name),
  ``laboratory_test_ref``, ``customer_test_ref``, ``test_type`` (Type of the test),
  ``configuration`` (Subtype of the test), ``total_curves`` (the ``.chn``'s Number of channels,
  when there is a ``.chn``), and ``fields`` (every header line, ``name:value``).
- ``Vehicle.source``: ``model`` (Name of test object n), ``body`` (Class of test object n),
  ``vin`` (Ref. number of test object n), ``comment`` (Type of test object n), and ``fields``
  (the test object's lines).
- ``Channel.source``: ``code`` (the channel code), ``cut_off_frequency_hz``, and ``fields``
  (the channel file's header lines; empty when it has no file).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._source import (
    checked_mass,
    checked_speed,
    decode,
    numeric_table,
    parse_integer,
    parse_number,
    quantity_of,
    text_unit,
    to_si,
)
from .archive import Archive, Layout, open_archive
from .errors import DataError, DataKind
from .trace import Channel, Source, Test, Trace, Vehicle, make_trace

__all__ = ["LAYOUT", "read_mme"]

#: An ISO-MME test: one ``.mme`` header, its channel files beside it or in ``Channel/``.
LAYOUT = Layout(
    suffixes=(".mme",),
    what="an ISO-MME header (.mme)",
    header=".mme header",
    headers=".mme headers",
    subfolders=("channel",),
)
_CHANNEL = "channel"

_NOVALUE = {"", "NOVALUE"}
_LINE = re.compile(r"^\s*([^:]*?)\s*:(.*)$")
_NAME_UNIT = re.compile(r"^(.*?)\s*[\(\[]\s*([^\)\]]*?)\s*[\)\]]$")
_VALUE_UNIT = re.compile(r"^([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*)$")
_OBJECT = re.compile(r"^(.*?)\s*(?:test\s+)?object\s+(\d+)$")
_CHANNEL_NAME = re.compile(r"^name of channel\s+(\d+)$")
_CODE = re.compile(r"^([0-9A-Za-z?]{10,16})\s*(?:/\s*(.*))?$")
_MASS_UNITS = {"kg": 1.0, "t": 1e3, "lb": 0.45359237, "lbs": 0.45359237}
_REQUIRED = ("Number of samples", "Sampling interval", "Time of first sample", "Unit")


# --------------------------------------------------------------------------- fields


def _key(name: str) -> str:
    return " ".join(name.lower().split())


class _Header:
    """The ``name :value`` lines of one file: key (lower case) → [(line, value, unit in name)]."""

    def __init__(self, fname: str):
        self.fname = fname
        self.items: dict[str, list[tuple[int, str, str]]] = {}
        self.order: list[tuple[str, int, str, str]] = []  # (key, line, value, name as written)
        self.last_line = 0

    def add(self, lineno: int, name: str, value: str) -> None:
        unit = ""
        m = _NAME_UNIT.match(name)
        if m:
            name, unit = m.group(1), m.group(2)
        key = _key(name)
        self.items.setdefault(key, []).append((lineno, value.strip(), unit))
        self.order.append((key, lineno, value.strip(), name.strip()))
        self.last_line = lineno

    def entry(self, key: str) -> tuple[int, str | None, str] | None:
        got = self.items.get(key)
        if not got:
            return None
        lineno, value, unit = got[0]
        return lineno, (None if value.upper() in _NOVALUE else value), unit

    def line(self, key: str) -> int | None:
        got = self.items.get(key)
        return got[0][0] if got else None

    def s(self, key: str) -> str:
        e = self.entry(key)
        return "" if e is None or e[1] is None else e[1]

    def all(self, key: str) -> list[str]:
        return [v for _, v, _ in self.items.get(key, []) if v.upper() not in _NOVALUE]

    def raw(self) -> tuple[str, ...]:
        """Every line as written, ``name:value``."""
        return tuple(f"{written}:{value}" for _, _, value, written in self.order)

    def f(self, key: str, *, strict: bool = True) -> float | None:
        """A number, ``None`` if absent or NOVALUE (or, not ``strict``, if it does not parse)."""
        e = self.entry(key)
        if e is None or e[1] is None:
            return None
        try:
            return parse_number(e[1], self.label(key), self.fname, e[0])
        except DataError:
            if strict:
                raise
            return None

    def i(self, key: str, *, strict: bool = True) -> int | None:
        """A whole number, ``None`` if absent or NOVALUE (or, not ``strict``, if it is no integer)."""
        e = self.entry(key)
        if e is None or e[1] is None:
            return None
        try:
            return parse_integer(e[1], self.label(key), self.fname, e[0])
        except DataError:
            if strict:
                raise
            return None

    def need(self, key: str) -> float:
        """A required number."""
        x = self.f(key)
        if x is None:
            raise self.missing(key)
        return x

    def need_i(self, key: str) -> int:
        """A required whole number."""
        x = self.i(key)
        if x is None:
            raise self.missing(key)
        return x

    def missing(self, key: str) -> DataError:
        e = self.entry(key)
        if e is not None:  # present but NOVALUE
            return DataError(self.fname, f"{self.label(key)} is NOVALUE", e[0], DataKind.MISSING)
        return DataError(
            self.fname,
            f"truncated header: no '{self.label(key)}' line",
            self.last_line or None,
            DataKind.MISSING,
        )

    def label(self, key: str) -> str:
        for k, _, _, written in self.order:
            if k == key:
                return written
        return key[:1].upper() + key[1:]

    def physical(self, key: str, quantity: str, default_unit: str) -> float | None:
        """A mass or velocity with a unit after it, in the field name, or ``default_unit``;
        SI, checked against the accepted range (``_source.checked_mass``/``checked_speed``)."""
        e = self.entry(key)
        if e is None or e[1] is None:
            return None
        lineno, text, name_unit = e[0], e[1], e[2]
        m = _VALUE_UNIT.match(text)
        if not m:
            raise DataError(
                self.fname, f"{self.label(key)} is not a number: {text!r}", lineno, DataKind.MALFORMED
            )
        x = float(m.group(1))
        unit = m.group(2).strip() or name_unit or default_unit
        if quantity == "mass":
            factor = _MASS_UNITS.get(unit.strip().lower())
            if factor is None:
                raise DataError(
                    self.fname, f"{self.label(key)}: unknown mass unit {unit!r}", lineno, DataKind.UNITS
                )
            return checked_mass(x * factor, self.fname, self.label(key), lineno)
        try:
            q, _, factor = text_unit(unit)
        except KeyError:
            q, factor = None, 0.0
        if q != quantity:
            raise DataError(
                self.fname, f"{self.label(key)}: unknown {quantity} unit {unit!r}", lineno, DataKind.UNITS
            )
        return checked_speed(x * factor, self.fname, self.label(key), lineno)


def _parse_fields(lines: Iterable[str], fname: str, *, data_follows: bool) -> tuple[_Header, int | None]:
    """Parse ``name :value`` lines. With ``data_follows`` the header ends at the first
    non-blank line without a colon, whose 0-based index is returned (``None``: no data)."""
    fields = _Header(fname)
    for idx, line in enumerate(lines):
        if not line.strip():
            continue
        m = _LINE.match(line)
        if m is None or not m.group(1):
            if data_follows and m is None:
                return fields, idx
            raise DataError(
                fname, f"not a 'name :value' line: {line.strip()[:40]!r}", idx + 1, DataKind.MALFORMED
            )
        fields.add(idx + 1, m.group(1), m.group(2))
    return fields, None


# --------------------------------------------------------------------------- header


def _date(text: str) -> _dt.date | None:
    text = text.strip()
    for fmt in ("%Y-%m-%d", "%d.%m.%Y", "%Y/%m/%d", "%Y%m%d", "%d-%b-%Y", "%d/%b/%Y"):
        try:
            return _dt.datetime.strptime(text[:11].strip(), fmt).date()
        except ValueError:
            continue
    return None


def _test_objects(h: _Header, fname: str, velocity_unit: str) -> list[Vehicle]:
    objects: dict[int, list[tuple[str, int, str, str]]] = {}
    for key, lineno, value, written in h.order:
        m = _OBJECT.match(key)
        if m and key != "number of test objects":
            objects.setdefault(int(m.group(2)), []).append((m.group(1), lineno, value, written))
    declared = h.i("number of test objects")
    if declared is None:
        declared = max(objects, default=0)
    elif declared < 0:
        raise DataError(
            fname,
            f"Number of test objects is negative: {declared}",
            h.line("number of test objects"),
            DataKind.MALFORMED,
        )
    for n, entries in sorted(objects.items()):
        if not 1 <= n <= declared:
            raise DataError(
                fname,
                f"test object {n} listed but Number of test objects is {declared}",
                entries[0][1],
                DataKind.MALFORMED,
            )
    vehicles = []
    for n in range(1, declared + 1):
        if n not in objects:
            raise DataError(
                fname,
                f"truncated header: no fields of test object {n} (Number of test objects is {declared})",
                h.last_line or None,
                DataKind.MISSING,
            )
        suffix = f" test object {n}"
        vehicles.append(
            Vehicle(
                number=n,
                test_mass_kg=h.physical("mass" + suffix, "mass", "kg"),
                speed_mps=h.physical("velocity" + suffix, "velocity", velocity_unit),
                source=Source(
                    model=h.s("name of" + suffix),
                    body=h.s("class of" + suffix),
                    vin=h.s("ref. number of" + suffix),
                    comment=h.s("type of" + suffix),
                    fields=tuple(f"{w}:{v}" for _, _, v, w in objects[n]),
                ),
            )
        )
    return vehicles


def _parse_mme(text: str, fname: str, velocity_unit: str) -> Test:
    """The header's :class:`Test` (no channels yet)."""
    if not text.strip():
        raise DataError(fname, "empty header file", kind=DataKind.MISSING)
    h, _ = _parse_fields(text.splitlines(), fname, data_follows=False)
    vehicles = _test_objects(h, fname, velocity_unit)
    closing = h.physical("impact velocity", "velocity", velocity_unit)
    if closing is None:
        moving = [v.speed_mps for v in vehicles if v.speed_mps]
        closing = moving[0] if len(moving) == 1 else None
    ref = h.s("laboratory test ref. number")
    return Test(
        test_id=int(ref) if ref.isdigit() else None,
        title=h.s("title"),
        date=_date(h.s("date of the test")),
        comment="; ".join(h.all("comments") + h.all("comment")),
        closing_speed_mps=closing,
        impact_angle_deg=h.f("impact angle", strict=False),
        vehicles=tuple(vehicles),
        channels=(),
        source=Source(
            version=h.s("version"),
            regulation=h.s("regulation"),
            performer=h.s("laboratory name"),
            laboratory_test_ref=ref,
            customer_test_ref=h.s("customer test ref. number"),
            test_type=h.s("type of the test"),
            configuration=h.s("subtype of the test"),
            fields=h.raw(),
        ),
    )


def _parse_chn(text: str, fname: str) -> tuple[list[tuple[int, str, str, int | None]], int | None]:
    """[(number, code, name, line)] and the declared number of channels."""
    h, _ = _parse_fields(text.splitlines(), fname, data_follows=False)
    out: list[tuple[int, str, str, int | None]] = []
    seen: dict[int, int] = {}
    for key, lineno, value, _ in h.order:
        m = _CHANNEL_NAME.match(key)
        if not m:
            continue
        n = int(m.group(1))
        if n in seen:
            raise DataError(
                fname, f"channel {n} listed twice (first at line {seen[n]})", lineno, DataKind.MALFORMED
            )
        seen[n] = lineno
        value = "" if value.upper() in _NOVALUE else value
        c = _CODE.match(value)
        code, name = (c.group(1), (c.group(2) or "").strip()) if c else ("", value)
        out.append((n, code, name, lineno))
    declared = h.i("number of channels")
    if declared is not None and declared != len(out):
        what = "truncated channel list: " if declared > len(out) else ""
        raise DataError(
            fname,
            f"{what}Number of channels is {declared} but {len(out)} are listed",
            h.last_line if declared > len(out) else h.line("number of channels"),
            DataKind.MISSING if declared > len(out) else DataKind.MALFORMED,
        )
    return out, declared


# --------------------------------------------------------------------------- channel files


def _split_code(code: str) -> dict[str, str]:
    """Parts of an ISO channel code; read from both ends so 14-character codes work too."""
    code = code.strip()
    if len(code) < 10:
        return {"obj": "", "location": "", "fine": "", "dimension": "", "direction": ""}
    return {
        "obj": code[0],
        "location": code[2:6],
        "fine": code[6:-4],
        "dimension": code[-4:-2],
        "direction": code[-2],
    }


@dataclass(frozen=True)
class _Grid:
    """A channel file's time grid and unit."""

    n: int
    dt: float
    t0: float
    unit: str


def _channel_meta(h: _Header, fname: str) -> _Grid:
    """The time grid and unit a channel-file header gives; DataError if it is unusable."""
    for label in _REQUIRED:
        e = h.entry(_key(label))
        if e is None:
            raise DataError(
                fname, f"truncated header: no '{label}' line", h.last_line or None, DataKind.MISSING
            )
        if e[1] is None:
            raise DataError(fname, f"{label} is NOVALUE", e[0], DataKind.MISSING)
    n = h.need_i("number of samples")
    dt = h.need("sampling interval")
    t0 = h.need("time of first sample")
    if n < 1:
        raise DataError(
            fname,
            f"Number of samples must be positive, got {n}",
            h.line("number of samples"),
            DataKind.MALFORMED,
        )
    if dt <= 0:
        raise DataError(
            fname,
            f"Sampling interval must be positive, got {h.s('sampling interval')!r}",
            h.line("sampling interval"),
            DataKind.MALFORMED,
        )
    return _Grid(n=n, dt=dt, t0=t0, unit=h.s("unit"))


def _peek(archive: Archive, ref: str) -> _Header:
    fname = archive.display(ref)
    lines = []
    with archive.lines(ref) as it:
        for raw in it:
            line = decode(raw).rstrip("\r\n")
            if line.strip() and ":" not in line:
                break
            lines.append(line)
    h, _ = _parse_fields(lines, fname, data_follows=True)
    return h


def _describe(
    number: int, code: str, name: str, ref: str | None, chn_line: int | None, h: _Header | None
) -> Channel:
    """The Channel record of one listed channel, from the .chn entry and its file's header."""
    grid = None
    status = ""
    if h is not None:
        try:
            grid = _channel_meta(h, h.fname)
            status = h.s("data status")
        except DataError:
            status = "ER"
        code = h.s("channel code") or code
        name = h.s("name of the channel") or name
    parts = _split_code(code)
    obj = h.i("test object number", strict=False) if h is not None else None
    if obj is None:
        obj = int(parts["obj"]) if parts["obj"].isdigit() else 0
    dimension = (h.s("dimension") if h is not None else "") or parts["dimension"]
    direction = (h.s("direction") if h is not None else "") or parts["direction"]
    if grid is None:  # no file, or a header without a usable grid
        nfp, n, dt, unit = 0, 0, math.nan, h.s("unit") if h is not None else ""
    else:
        nfp, n, dt, unit = round(grid.t0 / grid.dt), grid.n, grid.dt, grid.unit
    quantity, si = quantity_of(unit)
    return Channel(
        curve=number,
        vehicle_number=obj,
        name=name or code,
        quantity=quantity,
        unit=si,
        original_unit=unit,
        sensor_type=dimension,
        location=parts["location"],
        attachment=parts["fine"],
        axis=direction,
        sample_rate_hz=1.0 / dt,
        t_start_s=nfp * dt,
        n_samples=n,
        status=status,
        file=ref,
        header_line=chn_line,
        source=Source(
            code=code,
            cut_off_frequency_hz=h.f("cut off frequency", strict=False) if h is not None else None,
            fields=h.raw() if h is not None else (),
        ),
    )


def _samples(lines: list[str], start: int | None, fname: str) -> tuple[np.ndarray, list[int]]:
    """The samples after the header (one per line) and their line numbers."""
    rows, linenos = [], []
    if start is not None:
        for idx in range(start, len(lines)):
            text = lines[idx].strip()
            if not text:
                continue
            if len(text.split()) != 1:
                raise DataError(
                    fname,
                    f"{len(text.split())} values on one line, expected one sample per line",
                    idx + 1,
                    DataKind.MALFORMED,
                )
            rows.append(text)
            linenos.append(idx + 1)
    y = numeric_table([[text] for text in rows], linenos, fname)[:, 0] if rows else np.zeros(0)
    return y, linenos


@dataclass(frozen=True)
class _Loader:
    """Reads an ISO-MME test's channel files (:class:`~jaxcrash.io.trace.ChannelLoader`)."""

    archive: Archive
    chn_name: str

    def load(self, test: Test, channel: Channel) -> Trace:
        """Read ``channel``'s file ``<name>.00n`` (see :class:`~jaxcrash.io.trace.ChannelLoader`)."""
        ch = channel
        if ch.file is None:
            raise DataError(
                self.chn_name,
                f"channel {ch.curve} ({ch.name}) is listed but its channel file is absent",
                ch.header_line,
                DataKind.MISSING,
            )
        fname = self.archive.display(ch.file)
        data = self.archive.read(ch.file)
        if not data.strip():
            raise DataError(fname, "empty channel file", kind=DataKind.MISSING)
        lines = decode(data).splitlines()
        h, start = _parse_fields(lines, fname, data_follows=True)
        grid = _channel_meta(h, fname)
        try:
            quantity, unit, factor = text_unit(grid.unit)
        except KeyError:
            raise DataError(fname, f"unknown unit {grid.unit!r}", h.line("unit"), DataKind.UNITS) from None
        y, linenos = _samples(lines, start, fname)
        if len(y) != grid.n:
            raise DataError(
                fname,
                f"{len(y)} samples, but Number of samples is {grid.n}",
                h.line("number of samples"),
                DataKind.MALFORMED,
            )
        t = grid.t0 + grid.dt * np.arange(grid.n, dtype=np.float64)
        if not np.isfinite(t[-1]):
            raise DataError(
                fname,
                f"time of the last sample overflows: Sampling interval {grid.dt:g} s "
                f"x Number of samples {grid.n}",
                h.line("sampling interval"),
                DataKind.IMPLAUSIBLE,
            )
        vehicle = test.vehicle(ch.vehicle_number)
        return make_trace(
            test,
            ch,
            t,
            to_si(y, factor, fname, f"channel {ch.curve}", grid.unit, unit, linenos),
            quantity=quantity,
            unit=unit,
            original_unit=grid.unit,
            sample_rate_hz=1.0 / grid.dt,
            initial_velocity_mps=None if vehicle is None else vehicle.speed_mps,
            valid_until_s=None,
            source=ch.file,
        )


# --------------------------------------------------------------------------- entry point


def _channel_file(archive: Archive, stem: str, number: int) -> str | None:
    return archive.find(f"{stem}.{number:03d}", under=_CHANNEL) or archive.find(
        f"{stem}.{number}", under=_CHANNEL
    )


def read_mme(path: str | Path, *, velocity_unit: str = "m/s") -> Test:
    """Read an ISO-MME test.

    The header and channel list are parsed at once and each channel file's header is peeked
    at; samples are read by ``Test.trace(n)`` (``n``: the channel file number).

    Args:
        path: the test's folder, a ``.zip`` of it or the ``.mme`` header.
        velocity_unit: the unit of a bare ``Velocity test object n`` value (default m/s).

    Returns:
        The test (``source`` keys as the module docstring lists).

    Raises:
        ValueError: ``velocity_unit`` is not a speed unit.
        DataError: a missing, unreadable or malformed test.
    """
    try:
        vq = text_unit(velocity_unit)[0]
    except KeyError:
        vq = None
    if vq != "velocity":
        raise ValueError(f"velocity_unit must be a speed unit such as 'km/h' or 'm/s', got {velocity_unit!r}")
    archive, header_ref = open_archive(path, LAYOUT)
    fname = archive.display(header_ref)
    test = _parse_mme(decode(archive.read(header_ref)), fname, velocity_unit)
    stem = fname.rsplit("!", 1)[-1].rsplit(".", 1)[0]

    chn_ref = archive.find(f"{stem}.chn", under=_CHANNEL)
    if chn_ref is None:
        chns = [r for r in archive.files(".chn", under=_CHANNEL)]
        if len(chns) > 1:
            names = ", ".join(archive.display(r) for r in chns)
            raise DataError(
                fname, f"no {stem}.chn and several channel lists ({names})", kind=DataKind.AMBIGUOUS
            )
        chn_ref = chns[0] if chns else None
    listed: list[tuple[int, str, str, int | None]]
    if chn_ref is not None:
        chn_name = archive.display(chn_ref)
        chn_stem = chn_name.rsplit("!", 1)[-1].rsplit(".", 1)[0]
        listed, declared = _parse_chn(decode(archive.read(chn_ref)), chn_name)
    else:  # no channel list: the channel files present, in number order
        chn_name, chn_stem, declared = fname, stem, None
        pattern = re.compile(rf"^{re.escape(stem)}\.(\d{{3,4}})$", re.IGNORECASE)
        numbers = set()
        for r in archive.files(under=_CHANNEL):
            m = pattern.match(archive.display(r).rsplit("!", 1)[-1])
            if m:
                numbers.add(int(m.group(1)))
        listed = [(n, "", "", None) for n in sorted(numbers)]

    channels = []
    for number, code, name, chn_line in listed:
        ref = _channel_file(archive, chn_stem, number)
        h = None
        if ref is not None:
            try:
                h = _peek(archive, ref)
            except DataError:
                h = _Header(archive.display(ref))
        channels.append(_describe(number, code, name, ref, chn_line, h))
    source = dict(test.source)
    if declared is not None:
        source["total_curves"] = declared
    return dataclasses.replace(
        test,
        channels=tuple(channels),
        path=str(header_ref),
        source=Source(source),
        loader=_Loader(archive, chn_name),
    )
