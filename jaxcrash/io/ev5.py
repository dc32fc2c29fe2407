"""I/O layer: reader for NHTSA's "EV5 ASCII X-Y" crash-test downloads.

``read_ev5(path)`` takes the download's folder, the ``.zip`` as downloaded (members are read
in memory, nothing is extracted) or the ``vNNNNN.EV5`` header itself, parses the header
(sections EV5, TEST, VEHICLE ×1–2, BARRIER (optional), OCCUPANT, RESTRAINT, INSTRUMENTATION,
END; positional ``|`` fields, NHTSA Test Reference Guide v5 Vol. I) and returns a
:class:`~jaxcrash.io.trace.Test` whose :meth:`~jaxcrash.io.trace.Test.trace` loads a channel
file ``vNNNNN.CCC`` (two TAB-separated columns, time [s] and value [YUNITS]) on demand,
checked and converted to SI. Every problem raises :class:`~jaxcrash.io.errors.DataError`.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import re
import zipfile

import numpy as np

from ..units import KMH as _KMH
from ..units import STANDARD_GRAVITY as _G
from ._source import (
    Folder,
    Zip,
    checked_mass,
    checked_speed,
    locate,
    numeric_table,
    to_si,
)
from .errors import DataError
from .trace import Barrier, Channel, Occupant, Restraint, Test, Trace, Vehicle

__all__ = ["UNITS", "read_ev5", "si_unit"]

_DEG = math.pi / 180.0

#: NHTSA YUNITS code → (quantity, SI unit, factor to SI). G'S, NWT, NWM, DPS and MM occur in
#: test 10146; the others are the NHTSA code list's usual spellings (with a few aliases).
UNITS: dict[str, tuple[str, str, float]] = {
    "G'S": ("acceleration", "m/s^2", _G),
    "G": ("acceleration", "m/s^2", _G),
    "GS": ("acceleration", "m/s^2", _G),
    "MS2": ("acceleration", "m/s^2", 1.0),
    "NWT": ("force", "N", 1.0),
    "KNT": ("force", "N", 1e3),
    "KN": ("force", "N", 1e3),
    "NWM": ("moment", "N*m", 1.0),
    "MM": ("displacement", "m", 1e-3),
    "CM": ("displacement", "m", 1e-2),
    "MET": ("displacement", "m", 1.0),
    "M": ("displacement", "m", 1.0),
    "DEG": ("angle", "rad", _DEG),
    "RAD": ("angle", "rad", 1.0),
    "DPS": ("angular velocity", "rad/s", _DEG),
    "RPS": ("angular velocity", "rad/s", 1.0),
    "RDS": ("angular velocity", "rad/s", 1.0),
    "DS2": ("angular acceleration", "rad/s^2", _DEG),
    "DPS2": ("angular acceleration", "rad/s^2", _DEG),
    "RS2": ("angular acceleration", "rad/s^2", 1.0),
    "RPS2": ("angular acceleration", "rad/s^2", 1.0),
    "KPH": ("velocity", "m/s", _KMH),
    "KMH": ("velocity", "m/s", _KMH),
    "MPS": ("velocity", "m/s", 1.0),
    "MMS": ("velocity", "m/s", 1e-3),
    "KPA": ("pressure", "Pa", 1e3),
    "PA": ("pressure", "Pa", 1.0),
    "PSI": ("pressure", "Pa", 6894.757293168),
    "VOL": ("voltage", "V", 1.0),
    "VLT": ("voltage", "V", 1.0),
    "V": ("voltage", "V", 1.0),
    "SEC": ("time", "s", 1.0),
    "MSC": ("time", "s", 1e-3),
    "NOU": ("dimensionless", "1", 1.0),
    "NON": ("dimensionless", "1", 1.0),
}

_X_UNITS = {"SEC": 1.0, "S": 1.0, "MSC": 1e-3, "MS": 1e-3}

#: Field counts per section (the trailing free-text field may be missing or followed by `|`).
_NFIELDS = {"TEST": 20, "VEHICLE": 81, "BARRIER": 5, "OCCUPANT": 44, "RESTRAINT": 7, "INSTRUMENTATION": 20}
_SECTIONS = ("EV5", "TEST", "VEHICLE", "BARRIER", "OCCUPANT", "RESTRAINT", "INSTRUMENTATION", "END")
_MARKER = re.compile(r"^-{3,}\s*([A-Za-z0-9_ ]+?)\s*-{3,}$")
_NOVALID = re.compile(r"no\s+valid\s+data(?:\s+after\s+([-+]?\d+(?:\.\d*)?)\s*(ms|msec|s)?)?", re.IGNORECASE)
_MISSING = {"", "NA", "N/A", "UNK", "UN", "NONE", "-"}
_MONTHS = {
    m: i
    for i, m in enumerate(
        ["JAN", "FEB", "MAR", "APR", "MAY", "JUN", "JUL", "AUG", "SEP", "OCT", "NOV", "DEC"], 1
    )
}


def si_unit(code: str) -> tuple[str, str, float]:
    """(quantity, SI unit, factor) of a YUNITS code; KeyError if unknown."""
    return UNITS[code.strip().upper()]


# --------------------------------------------------------------------------- sources


# Folder and Zip live in _source.py, shared with the other readers.


def _open_source(path) -> tuple[Folder | Zip, str]:
    p, kind = locate(path)
    if kind == "dir":
        src = Folder(p)
    elif kind == "file" and zipfile.is_zipfile(p):
        src = Zip(p)
    elif kind == "file":
        if p.suffix.lower() != ".ev5":
            raise DataError(p.name, "not an EV5 header (.EV5), a folder or a .zip")
        return Folder(p.parent), str(p)
    else:
        raise DataError(p.name or str(p), "no such file or folder")
    hdrs = src.headers(".ev5")
    if not hdrs:
        raise DataError(p.name, "no .EV5 header found")
    if len(hdrs) > 1:
        names = ", ".join(src.display(h) for h in hdrs)
        raise DataError(p.name, f"several .EV5 headers ({names}); pass the one to read")
    return src, hdrs[0]


# --------------------------------------------------------------------------- header


class _Fields:
    """Positional fields of one header record, with converters that raise DataError."""

    def __init__(self, fname: str, lineno: int, section: str, raw: list[str]):
        self.fname, self.lineno, self.section, self.raw = fname, lineno, section, raw

    def err(self, problem: str) -> DataError:
        return DataError(self.fname, f"{self.section}: {problem}", self.lineno)

    def s(self, i: int) -> str:
        return self.raw[i].strip() if i < len(self.raw) else ""

    def f(self, i: int, name: str, scale: float = 1.0, required: bool = False) -> float | None:
        text = self.s(i)
        if text.upper() in _MISSING:
            if required:
                raise self.err(f"{name} (field {i + 1}) is missing")
            return None
        try:
            x = float(text)
        except ValueError:
            raise self.err(f"{name} (field {i + 1}) is not a number: {text!r}") from None
        if not math.isfinite(x):
            raise self.err(f"{name} (field {i + 1}) is not finite: {text!r}")
        return x * scale

    def mass(self, i: int, name: str) -> float | None:
        """A mass field (kg), checked against the accepted range."""
        return checked_mass(
            self.f(i, name), self.fname, f"{self.section}: {name} (field {i + 1})", self.lineno
        )

    def speed(self, i: int, name: str) -> float | None:
        """A speed field (km/h in the header, m/s returned), checked against the accepted range."""
        return checked_speed(
            self.f(i, name, _KMH), self.fname, f"{self.section}: {name} (field {i + 1})", self.lineno
        )

    def i(self, i: int, name: str, required: bool = False) -> int | None:
        x = self.f(i, name, required=required)
        if x is None:
            return None
        if x != int(x):
            raise self.err(f"{name} (field {i + 1}) is not an integer: {self.s(i)!r}")
        return int(x)


def _split(fname: str, lineno: int, section: str, line: str) -> _Fields:
    raw = line.split("|")
    n = _NFIELDS[section]
    while len(raw) > n and raw[-1].strip() == "":
        raw.pop()  # trailing '|'
    if len(raw) > n:
        raise DataError(fname, f"{section}: {len(raw)} fields, expected {n}", lineno)
    if len(raw) < n - 1:  # only the trailing free-text field may be left off
        raise DataError(fname, f"{section}: {len(raw)} fields, expected {n}", lineno)
    return _Fields(fname, lineno, section, raw)


def _date(text: str) -> _dt.date | None:
    m = re.fullmatch(r"\s*(\d{1,2})/([A-Za-z]{3})/(\d{4})\s*", text)
    if m and m.group(2).upper() in _MONTHS:
        try:
            return _dt.date(int(m.group(3)), _MONTHS[m.group(2).upper()], int(m.group(1)))
        except ValueError:
            return None
    return None


def _valid_until(text: str) -> float | None:
    m = _NOVALID.search(text)
    if not m:
        return None
    if m.group(1) is None:
        return -math.inf
    unit = (m.group(2) or "ms").lower()
    return float(m.group(1)) * (1.0 if unit == "s" else 1e-3)


def _parse_header(text: str, fname: str) -> dict:
    lines = text.splitlines()
    sections: dict[str, list[tuple[int, str]]] = {}
    current = None
    seen_end = False
    test_id = None
    for lineno, line in enumerate(lines, 1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            m = re.search(r"Test\s+Number\s*:\s*(\d+)", stripped, re.IGNORECASE)
            if m:
                test_id = int(m.group(1))
            continue
        m = _MARKER.match(stripped)
        if m:
            name = m.group(1).strip().upper()
            if name not in _SECTIONS:
                raise DataError(fname, f"unknown section {name!r}", lineno)
            if name in sections or (name == "END" and seen_end):
                raise DataError(fname, f"duplicate section {name}", lineno)
            if name == "END":
                seen_end = True
                current = "END"
                continue
            current = name
            sections[name] = []
            continue
        if current is None:
            raise DataError(fname, "record before the first ----- SECTION ----- marker", lineno)
        if current == "END":
            raise DataError(fname, "text after ----- END -----", lineno)
        sections[current].append((lineno, stripped))
    if not seen_end:
        raise DataError(fname, "truncated header: no ----- END ----- marker", max(len(lines), 1))
    for req in ("TEST", "VEHICLE", "INSTRUMENTATION"):
        if req not in sections:
            raise DataError(fname, f"no ----- {req} ----- section")
    return {"sections": sections, "test_id": test_id}


def _build_test(text: str, fname: str, stem: str) -> tuple[Test, list[Channel]]:
    parsed = _parse_header(text, fname)
    sec = parsed["sections"]
    test_id = parsed["test_id"]
    if test_id is None:
        m = re.fullmatch(r"v?(\d+)", stem, re.IGNORECASE)
        test_id = int(m.group(1)) if m else None

    if len(sec["TEST"]) != 1:
        ln = sec["TEST"][1][0] if sec["TEST"] else None
        raise DataError(fname, f"TEST: {len(sec['TEST'])} records, expected 1", ln)
    t = _split(fname, sec["TEST"][0][0], "TEST", sec["TEST"][0][1])

    vehicles = []
    if not 1 <= len(sec["VEHICLE"]) <= 2:
        raise DataError(fname, f"VEHICLE: {len(sec['VEHICLE'])} records, expected 1 or 2")
    for lineno, line in sec["VEHICLE"]:
        v = _split(fname, lineno, "VEHICLE", line)
        vehicles.append(
            Vehicle(
                number=v.i(0, "VEHNO", required=True),
                make=v.s(1),
                model=v.s(2),
                year=v.i(3, "YEAR"),
                nhtsa_number=v.s(4),
                body=v.s(5),
                vin=v.s(6),
                engine=v.s(7),
                test_mass_kg=v.mass(10, "VEHTWT"),
                curb_mass_kg=v.f(11, "CURBWT"),
                wheelbase_m=v.f(12, "WHLBAS", 1e-3),
                length_m=v.f(13, "VEHLEN", 1e-3),
                width_m=v.f(14, "VEHWID", 1e-3),
                cg_m=v.f(15, "VEHCG", 1e-3),
                speed_mps=v.speed(41, "VEHSPD"),
                crab_angle_deg=v.f(42, "CRBANG"),
                pdof_deg=v.f(43, "PDOF"),
                vdi=v.s(53),
                crush_distance_m=v.f(56, "CRHDST", 1e-3),
                comment=v.s(80),
                fields=tuple(x.strip() for x in v.raw),
            )
        )
    numbers = [v.number for v in vehicles]
    if len(set(numbers)) != len(numbers):
        raise DataError(fname, f"VEHICLE: duplicate vehicle number {numbers[0]}", sec["VEHICLE"][1][0])

    barrier = None
    if sec.get("BARRIER"):
        if len(sec["BARRIER"]) != 1:
            raise DataError(fname, "BARRIER: more than one record", sec["BARRIER"][1][0])
        b = _split(fname, sec["BARRIER"][0][0], "BARRIER", sec["BARRIER"][0][1])
        barrier = Barrier(
            rigidity=b.s(0),
            shape=b.s(1),
            angle_deg=b.f(2, "BARANG"),
            diameter_m=b.f(3, "BARDIA", 1e-3),
            comment=b.s(4),
        )

    occupants = []
    for lineno, line in sec.get("OCCUPANT", []):
        raw = line.split("|")
        o = _Fields(fname, lineno, "OCCUPANT", raw)
        occupants.append(
            Occupant(
                vehicle_number=o.i(0, "VEHNO"),
                location=o.s(1),
                occupant_type=o.s(2),
                fields=tuple(x.strip() for x in raw),
            )
        )
    restraints = []
    for lineno, line in sec.get("RESTRAINT", []):
        r = _split(fname, lineno, "RESTRAINT", line)
        restraints.append(
            Restraint(
                vehicle_number=r.i(0, "VEHNO"),
                occupant_location=r.s(1),
                number=r.i(2, "RSTNO"),
                restraint_type=r.s(3),
                mount=r.s(4),
                deployment=r.s(5),
                comment=r.s(6),
            )
        )

    channels = []
    seen = {}
    for lineno, line in sec["INSTRUMENTATION"]:
        c = _split(fname, lineno, "INSTRUMENTATION", line)
        curve = c.i(1, "CURNO", required=True)
        if curve in seen:
            raise DataError(
                fname, f"INSTRUMENTATION: curve {curve} listed twice (first at line {seen[curve]})", lineno
            )
        seen[curve] = lineno
        nfp = c.i(14, "NFP", required=True)
        nlp = c.i(15, "NLP", required=True)
        delt = c.f(16, "DELT", 1e-6, required=True)
        if delt <= 0:
            raise c.err(f"DELT must be positive, got {c.s(16)!r}")
        if nlp < nfp:
            raise c.err(f"NLP {nlp} < NFP {nfp}")
        name = c.s(19)
        channels.append(
            Channel(
                curve=curve,
                vehicle_number=c.i(0, "VEHNO", required=True),
                sensor_type=c.s(2),
                location=c.s(3),
                attachment=c.s(4),
                axis=c.s(5),
                x_unit=c.s(6),
                y_unit=c.s(7),
                prefilter_hz=c.f(8, "PREFIL"),
                initial_velocity_mps=c.f(13, "INIVEL", _KMH),
                nfp=nfp,
                nlp=nlp,
                delt_s=delt,
                status=c.s(17).upper(),
                chstat=c.s(18).upper(),
                name=name,
                valid_until_s=_valid_until(name),
                header_line=lineno,
            )
        )

    test = {
        "test_id": test_id,
        "version": t.s(0),
        "title": t.s(1),
        "objective": t.s(2),
        "date": _date(t.s(3)),
        "performer": t.s(4),
        "contract": t.s(5),
        "reference": t.s(6),
        "test_type": t.s(7),
        "configuration": t.s(8),
        "closing_speed_mps": t.speed(14, "CLSSPD"),
        "impact_angle_deg": t.f(15, "IMPANG"),
        "offset_m": t.f(16, "OFFSET", 1e-3),
        "impact_point": t.s(17),
        "total_curves": t.i(18, "TOTCRV"),
        "comment": t.s(19),
        "vehicles": tuple(vehicles),
        "barrier": barrier,
        "occupants": tuple(occupants),
        "restraints": tuple(restraints),
    }
    return test, channels


# --------------------------------------------------------------------------- channel files


def _parse_channel(data: bytes, fname: str) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Two numeric columns; returns time, value and each row's 1-based line number."""
    if not data.strip():
        raise DataError(fname, "empty channel file")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as exc:
        raise DataError(fname, f"not ASCII text (byte {exc.start})") from None
    rows, linenos = [], []
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.replace(",", " ").split()
        if not parts:
            continue
        if len(parts) != 2:
            raise DataError(fname, f"{len(parts)} columns, expected 2 (time, value)", lineno)
        rows.append(parts)
        linenos.append(lineno)
    arr = numeric_table(rows, linenos, fname) if rows else np.zeros((0, 2))
    return arr[:, 0], arr[:, 1], linenos


def _load(src, test: Test, ch: Channel, header_name: str) -> Trace:
    if not ch.installed:
        raise DataError(
            header_name, f"curve {ch.curve} ({ch.name}) is not installed (DASTAT=NO)", ch.header_line
        )
    if ch.file is None:
        raise DataError(
            header_name,
            f"curve {ch.curve} ({ch.name}) is listed but its channel file is absent",
            ch.header_line,
        )
    try:
        quantity, unit, factor = si_unit(ch.y_unit)
    except KeyError:
        raise DataError(
            header_name, f"curve {ch.curve}: unknown unit YUNITS={ch.y_unit!r}", ch.header_line
        ) from None
    xfac = _X_UNITS.get(ch.x_unit.strip().upper() or "SEC")
    if xfac is None:
        raise DataError(
            header_name, f"curve {ch.curve}: unknown time unit XUNITS={ch.x_unit!r}", ch.header_line
        )
    fname = src.display(ch.file)
    t, y, linenos = _parse_channel(src.read(ch.file), fname)
    t = t * xfac
    n_expected = ch.n_samples
    dt = np.diff(t)
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0)) + 1
        raise DataError(fname, f"time not increasing ({t[k - 1]:g} s then {t[k]:g} s)", linenos[k])
    # each time on the NFP..NLP grid, within a quarter step plus the files' 1 µs rounding
    tol = 0.25 * ch.delt_s + 0.6e-6
    grid = (ch.nfp + np.arange(len(t))) * ch.delt_s
    off = np.abs(t - grid) > tol
    if off.any():
        k = int(np.argmax(off))
        what = "start time" if k == 0 else "irregular time"
        raise DataError(
            fname,
            f"{what} {t[k]:.7g} s, expected {grid[k]:.7g} s (NFP={ch.nfp}, DELT={ch.delt_s * 1e6:g} us)",
            linenos[k],
        )
    if len(t) != n_expected and not (ch.flagged and len(t) < n_expected):
        raise DataError(fname, f"{len(t)} rows, expected NLP-NFP+1 = {n_expected}")
    valid_until = ch.valid_until_s
    if ch.flagged:
        last = float(t[-1])
        valid_until = last if valid_until is None else valid_until
    mass, speed = test.mass_and_speed(ch.vehicle_number)
    return Trace(
        time_s=t,
        values=to_si(y, factor, fname, f"curve {ch.curve}", ch.y_unit, unit, linenos),
        quantity=quantity,
        unit=unit,
        test_id=test.test_id,
        vehicle_number=ch.vehicle_number,
        vehicle_mass_kg=mass,
        impact_speed_mps=speed,
        initial_velocity_mps=ch.initial_velocity_mps,
        channel=ch.curve,
        name=ch.name,
        location=ch.location,
        attachment=ch.attachment,
        sensor_type=ch.sensor_type,
        axis=ch.axis,
        original_unit=ch.y_unit,
        sample_rate_hz=ch.sample_rate_hz,
        status=ch.status,
        valid_until_s=valid_until,
        source=ch.file,
    )


# --------------------------------------------------------------------------- entry point


def read_ev5(path) -> Test:
    """Read an NHTSA EV5 download: a folder, a ``.zip`` or the ``.EV5`` header path.

    The header is parsed at once; channel files are only located here and are read by
    ``Test.trace(curve)``. Raises :class:`DataError` on any malformed input.
    """
    src, header_ref = _open_source(path)
    fname = src.display(header_ref)
    data = src.read(header_ref)
    try:
        text = data.decode("latin-1")
    except UnicodeDecodeError:  # pragma: no cover - latin-1 decodes anything
        raise DataError(fname, "header is not text") from None
    stem = fname.rsplit("!", 1)[-1].rsplit(".", 1)[0]
    fields_, channels = _build_test(text, fname, stem)
    located = []
    for ch in channels:
        ref = src.find(f"{stem}.{ch.curve:03d}") if ch.installed else None
        located.append(dataclasses.replace(ch, file=ref))
    holder: list[Test] = []

    def loader(ch: Channel) -> Trace:
        return _load(src, holder[0], ch, fname)

    test = Test(**fields_, channels=tuple(located), path=str(header_ref), _loader=loader)
    holder.append(test)
    return test
