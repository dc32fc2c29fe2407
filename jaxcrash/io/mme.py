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

Every problem raises :class:`~jaxcrash.io.errors.DataError` naming the file and line; a channel
whose file is absent or broken is listed (``file`` ``None``, or ``status`` ``"ER"`` with
``delt_s`` NaN) and raises only when it is asked for.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import re
import zipfile
from pathlib import Path

import numpy as np

from ._source import (
    Folder,
    Zip,
    checked_mass,
    checked_speed,
    decode,
    locate,
    numeric_table,
    plain_vehicle,
    text_unit,
    to_si,
)
from .errors import DataError
from .trace import Channel, Test, Trace

__all__ = ["read_mme"]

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


class _Fields:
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

    def f(self, key: str, *, required: bool = False, strict: bool = True) -> float | None:
        e = self.entry(key)
        if e is None or e[1] is None:
            if required:
                self.missing(key)
            return None
        lineno, text, _ = e
        try:
            x = float(text)
        except ValueError:
            if not strict:
                return None
            raise DataError(self.fname, f"{self.label(key)} is not a number: {text!r}", lineno) from None
        if not math.isfinite(x):
            if not strict:
                return None
            raise DataError(self.fname, f"{self.label(key)} is not finite: {text!r}", lineno)
        return x

    def i(self, key: str, *, required: bool = False, strict: bool = True) -> int | None:
        x = self.f(key, required=required, strict=strict)
        if x is None:
            return None
        if x != int(x):
            if not strict:
                return None
            raise DataError(
                self.fname, f"{self.label(key)} is not an integer: {self.s(key)!r}", self.line(key)
            )
        return int(x)

    def missing(self, key: str):
        e = self.entry(key)
        if e is not None:  # present but NOVALUE
            raise DataError(self.fname, f"{self.label(key)} is NOVALUE", e[0])
        raise DataError(self.fname, f"truncated header: no '{self.label(key)}' line", self.last_line or None)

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
        lineno, text, name_unit = e
        m = _VALUE_UNIT.match(text)
        if not m:
            raise DataError(self.fname, f"{self.label(key)} is not a number: {text!r}", lineno)
        x = float(m.group(1))
        unit = m.group(2).strip() or name_unit or default_unit
        if quantity == "mass":
            factor = _MASS_UNITS.get(unit.strip().lower())
            if factor is None:
                raise DataError(self.fname, f"{self.label(key)}: unknown mass unit {unit!r}", lineno)
            return checked_mass(x * factor, self.fname, self.label(key), lineno)
        try:
            q, _, factor = text_unit(unit)
        except KeyError:
            q, factor = None, 0.0
        if q != quantity:
            raise DataError(self.fname, f"{self.label(key)}: unknown {quantity} unit {unit!r}", lineno)
        return checked_speed(x * factor, self.fname, self.label(key), lineno)


def _parse_fields(lines, fname: str, *, data_follows: bool) -> tuple[_Fields, int | None]:
    """Parse ``name :value`` lines. With ``data_follows`` the header ends at the first
    non-blank line without a colon, whose 0-based index is returned (``None``: no data)."""
    fields = _Fields(fname)
    for idx, line in enumerate(lines):
        if not line.strip():
            continue
        m = _LINE.match(line)
        if m is None or not m.group(1):
            if data_follows and m is None:
                return fields, idx
            raise DataError(fname, f"not a 'name :value' line: {line.strip()[:40]!r}", idx + 1)
        fields.add(idx + 1, m.group(1), m.group(2))
    return fields, None


# --------------------------------------------------------------------------- sources


class _Source:
    """The test's files: the header's folder (or zip) and its ``Channel`` subfolder."""

    def __init__(self, main, channel=None):
        self.main, self.channel = main, channel or main

    def find_channel(self, name: str) -> str | None:
        return self.channel.find(name) or self.main.find(name)

    def channel_refs(self) -> list[str]:
        refs = self.channel.headers("")
        return refs if self.channel is self.main else refs + self.main.headers("")

    def read(self, ref):
        return self.main.read(ref)

    def lines(self, ref):
        return self.main.lines(ref)

    def display(self, ref):
        return self.main.display(ref)


def _channel_dir(folder: Path) -> Folder | None:
    try:
        subs = [p for p in folder.iterdir() if p.is_dir() and p.name.lower() == "channel"]
    except OSError:
        return None
    return Folder(subs[0]) if subs else None


def _open_source(path) -> tuple[_Source, str]:
    p, kind = locate(path)
    if kind == "dir":
        main = Folder(p)
        src = _Source(main, _channel_dir(p))
    elif kind == "file" and zipfile.is_zipfile(p):
        src = _Source(Zip(p))
    elif kind == "file":
        if p.suffix.lower() != ".mme":
            raise DataError(p.name, "not an ISO-MME header (.mme), a folder or a .zip")
        return _Source(Folder(p.parent), _channel_dir(p.parent)), str(p)
    else:
        raise DataError(p.name or str(p), "no such file or folder")
    hdrs = src.main.headers(".mme")
    if not hdrs:
        raise DataError(p.name, "no .mme header found")
    if len(hdrs) > 1:
        names = ", ".join(src.display(h) for h in hdrs)
        raise DataError(p.name, f"several .mme headers ({names}); pass the one to read")
    return src, hdrs[0]


# --------------------------------------------------------------------------- header


def _date(text: str) -> _dt.date | None:
    text = text.strip()
    for fmt in ("%Y-%m-%d", "%d.%m.%Y", "%Y/%m/%d", "%Y%m%d", "%d-%b-%Y", "%d/%b/%Y"):
        try:
            return _dt.datetime.strptime(text[:11].strip(), fmt).date()
        except ValueError:
            continue
    return None


def _test_objects(h: _Fields, fname: str, velocity_unit: str) -> list:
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
            fname, f"Number of test objects is negative: {declared}", h.line("number of test objects")
        )
    for n, entries in sorted(objects.items()):
        if not 1 <= n <= declared:
            raise DataError(
                fname, f"test object {n} listed but Number of test objects is {declared}", entries[0][1]
            )
    vehicles = []
    for n in range(1, declared + 1):
        if n not in objects:
            raise DataError(
                fname,
                f"truncated header: no fields of test object {n} (Number of test objects is {declared})",
                h.last_line or None,
            )
        suffix = f" test object {n}"
        vehicles.append(
            plain_vehicle(
                n,
                h.physical("mass" + suffix, "mass", "kg"),
                h.physical("velocity" + suffix, "velocity", velocity_unit),
                model=h.s("name of" + suffix),
                body=h.s("class of" + suffix),
                vin=h.s("ref. number of" + suffix),
                comment=h.s("type of" + suffix),
                fields=tuple(f"{w}:{v}" for _, _, v, w in objects[n]),
            )
        )
    return vehicles


def _parse_mme(text: str, fname: str, velocity_unit: str) -> dict:
    if not text.strip():
        raise DataError(fname, "empty header file")
    h, _ = _parse_fields(text.splitlines(), fname, data_follows=False)
    vehicles = _test_objects(h, fname, velocity_unit)
    closing = h.physical("impact velocity", "velocity", velocity_unit)
    if closing is None:
        moving = [v.speed_mps for v in vehicles if v.speed_mps]
        closing = moving[0] if len(moving) == 1 else None
    ref = h.s("laboratory test ref. number")
    return {
        "test_id": int(ref) if ref.isdigit() else None,
        "version": h.s("version"),
        "title": h.s("title"),
        "objective": h.s("regulation"),
        "date": _date(h.s("date of the test")),
        "performer": h.s("laboratory name"),
        "contract": h.s("customer test ref. number"),
        "reference": ref,
        "test_type": h.s("type of the test"),
        "configuration": h.s("subtype of the test"),
        "closing_speed_mps": closing,
        "impact_angle_deg": h.f("impact angle", strict=False),
        "offset_m": None,
        "impact_point": "",
        "comment": "; ".join(h.all("comments") + h.all("comment")),
        "vehicles": tuple(vehicles),
        "barrier": None,
        "occupants": (),
        "restraints": (),
    }


def _parse_chn(text: str, fname: str) -> tuple[list[tuple[int, str, str, int]], int | None]:
    """[(number, code, name, line)] and the declared number of channels."""
    h, _ = _parse_fields(text.splitlines(), fname, data_follows=False)
    out, seen = [], {}
    for key, lineno, value, _ in h.order:
        m = _CHANNEL_NAME.match(key)
        if not m:
            continue
        n = int(m.group(1))
        if n in seen:
            raise DataError(fname, f"channel {n} listed twice (first at line {seen[n]})", lineno)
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
        )
    return out, declared


# --------------------------------------------------------------------------- channel files


def _split_code(code: str) -> dict:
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


def _channel_meta(h: _Fields, fname: str) -> dict:
    """The time grid and unit a channel-file header gives; DataError if it is unusable."""
    for label in _REQUIRED:
        e = h.entry(_key(label))
        if e is None:
            raise DataError(fname, f"truncated header: no '{label}' line", h.last_line or None)
        if e[1] is None:
            raise DataError(fname, f"{label} is NOVALUE", e[0])
    n = h.i("number of samples", required=True)
    dt = h.f("sampling interval", required=True)
    t0 = h.f("time of first sample", required=True)
    if n < 1:
        raise DataError(fname, f"Number of samples must be positive, got {n}", h.line("number of samples"))
    if dt <= 0:
        raise DataError(
            fname,
            f"Sampling interval must be positive, got {h.s('sampling interval')!r}",
            h.line("sampling interval"),
        )
    return {"n": n, "dt": dt, "t0": t0, "unit": h.s("unit")}


def _peek(src: _Source, ref: str) -> _Fields:
    fname = src.display(ref)
    lines = []
    with src.lines(ref) as it:
        for raw in it:
            line = decode(raw).rstrip("\r\n")
            if line.strip() and ":" not in line:
                break
            lines.append(line)
    h, _ = _parse_fields(lines, fname, data_follows=True)
    return h


def _describe(
    number: int, code: str, name: str, ref: str | None, chn_line: int | None, h: _Fields | None, fname: str
) -> Channel:
    """The Channel record of one listed channel, from the .chn entry and its file's header."""
    meta = None
    status = ""
    if h is not None:
        try:
            meta = _channel_meta(h, fname)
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
    if meta is None:
        nfp, nlp, dt, unit = 0, -1, math.nan, h.s("unit") if h is not None else ""
    else:
        nfp = round(meta["t0"] / meta["dt"])
        nlp, dt, unit = nfp + meta["n"] - 1, meta["dt"], meta["unit"]
    return Channel(
        curve=number,
        vehicle_number=obj,
        sensor_type=dimension,
        location=parts["location"],
        attachment=parts["fine"],
        axis=direction,
        x_unit="s",
        y_unit=unit,
        prefilter_hz=h.f("cut off frequency", strict=False) if h is not None else None,
        initial_velocity_mps=None,
        nfp=nfp,
        nlp=nlp,
        delt_s=dt,
        status=status,
        chstat="",
        name=name or code,
        file=ref,
        header_line=chn_line,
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
                    fname, f"{len(text.split())} values on one line, expected one sample per line", idx + 1
                )
            rows.append(text)
            linenos.append(idx + 1)
    y = numeric_table([[text] for text in rows], linenos, fname)[:, 0] if rows else np.zeros(0)
    return y, linenos


def _load(src: _Source, test: Test, ch: Channel, chn_name: str) -> Trace:
    if ch.file is None:
        raise DataError(
            chn_name,
            f"channel {ch.curve} ({ch.name}) is listed but its channel file is absent",
            ch.header_line,
        )
    fname = src.display(ch.file)
    data = src.read(ch.file)
    if not data.strip():
        raise DataError(fname, "empty channel file")
    lines = decode(data).splitlines()
    h, start = _parse_fields(lines, fname, data_follows=True)
    meta = _channel_meta(h, fname)
    try:
        quantity, unit, factor = text_unit(meta["unit"])
    except KeyError:
        raise DataError(fname, f"unknown unit {meta['unit']!r}", h.line("unit")) from None
    y, linenos = _samples(lines, start, fname)
    if len(y) != meta["n"]:
        raise DataError(
            fname, f"{len(y)} samples, but Number of samples is {meta['n']}", h.line("number of samples")
        )
    t = meta["t0"] + meta["dt"] * np.arange(meta["n"], dtype=np.float64)
    if not np.isfinite(t[-1]):
        raise DataError(
            fname,
            f"time of the last sample overflows: Sampling interval {meta['dt']:g} s "
            f"x Number of samples {meta['n']}",
            h.line("sampling interval"),
        )
    mass, speed = test.mass_and_speed(ch.vehicle_number)
    return Trace(
        time_s=t,
        values=to_si(y, factor, fname, f"channel {ch.curve}", meta["unit"], unit, linenos),
        quantity=quantity,
        unit=unit,
        test_id=test.test_id,
        vehicle_number=ch.vehicle_number,
        vehicle_mass_kg=mass,
        impact_speed_mps=speed,
        initial_velocity_mps=speed if test.vehicle(ch.vehicle_number) is not None else None,
        channel=ch.curve,
        name=ch.name,
        location=ch.location,
        attachment=ch.attachment,
        sensor_type=ch.sensor_type,
        axis=ch.axis,
        original_unit=meta["unit"],
        sample_rate_hz=1.0 / meta["dt"],
        status=ch.status,
        valid_until_s=None,
        source=ch.file,
    )


# --------------------------------------------------------------------------- entry point


def _channel_file(src: _Source, stem: str, number: int) -> str | None:
    return src.find_channel(f"{stem}.{number:03d}") or src.find_channel(f"{stem}.{number}")


def read_mme(path, *, velocity_unit: str = "m/s") -> Test:
    """Read an ISO-MME test: its folder, a ``.zip`` of it or the ``.mme`` header path.

    The header and channel list are parsed at once and each channel file's header is peeked
    at; samples are read by ``Test.trace(n)`` (``n``: the channel file number). A bare
    ``Velocity test object n`` value is in ``velocity_unit`` (default m/s). Raises
    :class:`DataError` on malformed input.
    """
    try:
        vq = text_unit(velocity_unit)[0]
    except KeyError:
        vq = None
    if vq != "velocity":
        raise ValueError(f"velocity_unit must be a speed unit such as 'km/h' or 'm/s', got {velocity_unit!r}")
    src, header_ref = _open_source(path)
    fname = src.display(header_ref)
    fields_ = _parse_mme(decode(src.read(header_ref)), fname, velocity_unit)
    stem = fname.rsplit("!", 1)[-1].rsplit(".", 1)[0]

    chn_ref = src.find_channel(f"{stem}.chn")
    if chn_ref is None:
        chns = [r for r in src.channel_refs() if r.lower().endswith(".chn")]
        if len(chns) > 1:
            names = ", ".join(src.display(r) for r in chns)
            raise DataError(fname, f"no {stem}.chn and several channel lists ({names})")
        chn_ref = chns[0] if chns else None
    if chn_ref is not None:
        chn_name = src.display(chn_ref)
        chn_stem = chn_name.rsplit("!", 1)[-1].rsplit(".", 1)[0]
        listed, declared = _parse_chn(decode(src.read(chn_ref)), chn_name)
    else:  # no channel list: the channel files present, in number order
        chn_name, chn_stem, declared = fname, stem, None
        pattern = re.compile(rf"^{re.escape(stem)}\.(\d{{3,4}})$", re.IGNORECASE)
        numbers = set()
        for r in src.channel_refs():
            m = pattern.match(src.display(r).rsplit("!", 1)[-1])
            if m:
                numbers.add(int(m.group(1)))
        listed = [(n, "", "", None) for n in sorted(numbers)]

    speeds = {v.number: v.speed_mps for v in fields_["vehicles"]}
    channels = []
    for number, code, name, chn_line in listed:
        ref = _channel_file(src, chn_stem, number)
        h = None
        if ref is not None:
            try:
                h = _peek(src, ref)
            except DataError:
                h = _Fields(src.display(ref))
        ch = _describe(
            number, code, name, ref, chn_line, h, src.display(ref) if ref is not None else chn_name
        )
        channels.append(dataclasses.replace(ch, initial_velocity_mps=speeds.get(ch.vehicle_number)))
    holder: list[Test] = []

    def loader(ch: Channel) -> Trace:
        return _load(src, holder[0], ch, chn_name)

    test = Test(
        **fields_,
        total_curves=declared if declared is not None else len(channels),
        channels=tuple(channels),
        path=str(header_ref),
        _loader=loader,
    )
    holder.append(test)
    return test
