"""I/O layer: what the readers' text means — how it is decoded, what a unit code or a unit
spelled in a text file means in SI (:data:`UNITS`, :data:`TEXT_UNITS`), how a header's number
is parsed, and the checks every reader applies to what it read (finite in SI, a plausible mass
and speed). Where the files are is :mod:`jaxcrash.io.archive`'s business.

Plain Python and NumPy (no JAX); imports nothing of the readers. Every problem raises
:class:`~jaxcrash.io.errors.DataError`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..limits import MASS_RANGE_KG, SPEED_RANGE_MPS, out_of_range
from ..units import KMH as _KMH
from ..units import STANDARD_GRAVITY as _G
from ..units import to_kmh
from .errors import DataError, DataKind

__all__ = [
    "TEXT_UNITS",
    "UNITS",
    "checked_mass",
    "checked_speed",
    "decode",
    "numeric_table",
    "parse_integer",
    "parse_number",
    "quantity_of",
    "si_unit",
    "text_unit",
    "to_si",
]

DEG = math.pi / 180.0


def decode(data: bytes) -> str:
    """UTF-8 (a BOM dropped) where it decodes, else ISO-8859-1 (which decodes anything).

    Args:
        data: The bytes of a text file.

    Returns:
        The decoded text.
    """
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


# --------------------------------------------------------------------------- units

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
    "DEG": ("angle", "rad", DEG),
    "RAD": ("angle", "rad", 1.0),
    "DPS": ("angular velocity", "rad/s", DEG),
    "RPS": ("angular velocity", "rad/s", 1.0),
    "RDS": ("angular velocity", "rad/s", 1.0),
    "DS2": ("angular acceleration", "rad/s^2", DEG),
    "DPS2": ("angular acceleration", "rad/s^2", DEG),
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


def si_unit(code: str) -> tuple[str, str, float]:
    """What an NHTSA YUNITS code means in SI.

    Args:
        code: the code as written (``"G'S"``, ``"NWT"``; case and surrounding blanks ignored).

    Returns:
        ``(quantity, SI unit, factor to SI)``.

    Raises:
        KeyError: an unknown code.
    """
    return UNITS[code.strip().upper()]


#: Units as written in ISO-MME channel files and text-file headers (matched after
#: :func:`_normalise`: lower case, no spaces, ``**``/``²`` → ``^``, ``°`` → ``deg``) →
#: (quantity, SI unit, factor to SI). ``g`` is standard gravity (9.80665 m/s²), never gram;
#: ``nm`` is newton-metre, never nanometre. The NHTSA codes of :data:`UNITS` are accepted
#: too (``G'S``, ``NWT``, ``KPH``, …).
TEXT_UNITS: dict[str, tuple[str, str, float]] = {}


def _add(quantity: str, unit: str, factor: float, *spellings: str) -> None:
    for s in spellings:
        TEXT_UNITS[s] = (quantity, unit, factor)


_add("acceleration", "m/s^2", _G, "g", "gs", "g's", "g0", "gn", "g_n", "g-force")
_add(
    "acceleration",
    "m/s^2",
    1.0,
    "m/s^2",
    "m/s2",
    "m/sec^2",
    "m/sec2",
    "m*s^-2",
    "m.s^-2",
    "ms^-2",
    "ms-2",
    "m/s/s",
    "mps2",
)
_add("acceleration", "m/s^2", 1e-3, "mm/s^2", "mm/s2")
_add("acceleration", "m/s^2", 0.3048, "ft/s^2", "ft/s2")
_add("force", "N", 1.0, "n")
_add("force", "N", 1e3, "kn")
_add("force", "N", 10.0, "dan")
_add("force", "N", 4.4482216152605, "lbf")
_add("moment", "N*m", 1.0, "nm", "n*m", "n.m", "n-m")
_add("moment", "N*m", 1e3, "knm", "kn*m", "kn.m")
_add("displacement", "m", 1.0, "m")
_add("displacement", "m", 1e-3, "mm")
_add("displacement", "m", 1e-2, "cm")
_add("displacement", "m", 0.0254, "in", "inch")
_add("displacement", "m", 0.3048, "ft")
_add("velocity", "m/s", 1.0, "m/s", "m/sec", "mps", "m*s^-1", "ms^-1")
_add("velocity", "m/s", _KMH, "km/h", "kmh", "kph", "km/hr", "kmph")
_add("velocity", "m/s", 0.44704, "mph", "mi/h")
_add("velocity", "m/s", 1e-3, "mm/s")
_add("velocity", "m/s", 1.0, "mm/ms")
_add("angle", "rad", DEG, "deg", "degree", "degrees")
_add("angle", "rad", 1.0, "rad")
_add("angular velocity", "rad/s", DEG, "deg/s", "deg/sec", "dps")
_add("angular velocity", "rad/s", 1.0, "rad/s", "rad/sec")
_add("angular acceleration", "rad/s^2", DEG, "deg/s^2", "deg/s2")
_add("angular acceleration", "rad/s^2", 1.0, "rad/s^2", "rad/s2")
_add("time", "s", 1.0, "s", "sec", "secs", "second", "seconds")
_add("time", "s", 1e-3, "ms", "msec", "millisecond", "milliseconds")
_add("time", "s", 1e-6, "us", "µs", "μs", "usec")
_add("pressure", "Pa", 1.0, "pa")
_add("pressure", "Pa", 1e3, "kpa")
_add("pressure", "Pa", 1e6, "mpa")
_add("pressure", "Pa", 1e5, "bar")
_add("pressure", "Pa", 6894.757293168, "psi")
_add("voltage", "V", 1.0, "v")
_add("voltage", "V", 1e-3, "mv")
_add("dimensionless", "1", 1.0, "1", "-", "none")


def _normalise(spelling: str) -> str:
    s = spelling.strip()
    if len(s) >= 2 and s[0] + s[-1] in ("()", "[]", "{}"):
        s = s[1:-1]
    s = s.replace("**", "^").replace("²", "^2").replace("·", "*").replace("°", "deg")
    return "".join(s.split()).lower()


def text_unit(spelling: str) -> tuple[str, str, float]:
    """What a unit spelled in a text file (or an ISO-MME channel file) means in SI.

    Args:
        spelling: the unit as written (``"g"``, ``"m/s**2"``, ``"[kN]"``, ``"G'S"``).

    Returns:
        ``(quantity, SI unit, factor to SI)``: from :data:`TEXT_UNITS`, else the NHTSA codes
        (:func:`si_unit`).

    Raises:
        KeyError: an unknown unit.
    """
    key = _normalise(spelling)
    if key in TEXT_UNITS:
        return TEXT_UNITS[key]
    return si_unit(spelling)


def quantity_of(spelling: str, *, nhtsa: bool = False) -> tuple[str, str]:
    """The SI quantity and unit of a unit as written, ``("", "")`` when it is not known.

    Args:
        spelling: the unit as written.
        nhtsa: read it as an NHTSA YUNITS code only (:func:`si_unit`), not a text spelling.

    Returns:
        ``(quantity, SI unit)``.
    """
    try:
        quantity, unit, _ = si_unit(spelling) if nhtsa else text_unit(spelling)
    except KeyError:
        return "", ""
    return quantity, unit


def to_si(
    values: np.ndarray,
    factor: float,
    fname: str,
    channel: str,
    unit: str,
    si_unit: str,
    linenos: Sequence[int] | None = None,
) -> np.ndarray:
    """The conversion to SI of every reader's samples, checked finite there.

    Args:
        values: the samples as read, in ``unit``.
        factor: the factor to SI.
        fname: the file, for messages.
        channel: the channel, for messages (``"curve 93"``).
        unit: the unit as written.
        si_unit: the SI unit.
        linenos: each sample's line in the file, if known.

    Returns:
        ``values * factor``.

    Raises:
        DataError: a sample not finite in SI (a finite 1e308 g is inf in m/s²), IMPLAUSIBLE,
            naming the file, the channel and the sample's line.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        si = values * factor
    bad = ~np.isfinite(si)
    if bad.any():
        k = int(np.argmax(bad))
        raise DataError(
            fname,
            f"{channel}: sample {values[k]:g} {unit} is not finite in SI ({si_unit})",
            None if linenos is None else linenos[k],
            DataKind.IMPLAUSIBLE,
        )
    return si


# --------------------------------------------------------------------------- header values


def parse_number(text: str, label: str, fname: str, line: int | None) -> float:
    """A header's number, as written.

    Args:
        text: the value as written (stripped).
        label: the field, for messages.
        fname: the file, for messages.
        line: its line.

    Returns:
        The number.

    Raises:
        DataError: not a number or not finite, MALFORMED.
    """
    try:
        x = float(text)
    except ValueError:
        raise DataError(fname, f"{label} is not a number: {text!r}", line, DataKind.MALFORMED) from None
    if not math.isfinite(x):
        raise DataError(fname, f"{label} is not finite: {text!r}", line, DataKind.MALFORMED)
    return x


def parse_integer(text: str, label: str, fname: str, line: int | None) -> int:
    """A header's whole number, as written (``"12"``, ``"12.0"``).

    Args:
        text: the value as written (stripped).
        label: the field, for messages.
        fname: the file, for messages.
        line: its line.

    Returns:
        The number.

    Raises:
        DataError: not a number, not finite or not whole, MALFORMED.
    """
    x = parse_number(text, label, fname, line)
    if x != int(x):
        raise DataError(fname, f"{label} is not an integer: {text!r}", line, DataKind.MALFORMED)
    return int(x)


def checked_mass(mass_kg: float | None, fname: str, label: str, line: int | None = None) -> float | None:
    """A vehicle mass from a header, checked against the accepted range.

    Args:
        mass_kg: the mass (kg), ``None`` when not given.
        fname: the file, for messages.
        label: the field, for messages.
        line: its line, if known.

    Returns:
        ``mass_kg`` (``None`` stays ``None``).

    Raises:
        DataError: a mass outside :data:`~jaxcrash.limits.MASS_RANGE_KG` (0, negative, 1e300),
            IMPLAUSIBLE.
    """
    if mass_kg is not None and out_of_range(mass_kg, MASS_RANGE_KG):
        low, high = MASS_RANGE_KG
        raise DataError(
            fname,
            f"{label} = {mass_kg:g} kg is not a vehicle mass (accepted: {low:g} to {high:g} kg)",
            line,
            DataKind.IMPLAUSIBLE,
        )
    return mass_kg


def checked_speed(speed_mps: float | None, fname: str, label: str, line: int | None = None) -> float | None:
    """A vehicle's (or the closing) speed from a header, checked against the accepted range.

    Args:
        speed_mps: the speed (m/s), ``None`` when not given; 0 is kept (a struck vehicle at
            rest; the analysis refuses it as an impact speed).
        fname: the file, for messages.
        label: the field, for messages.
        line: its line, if known.

    Returns:
        ``speed_mps``.

    Raises:
        DataError: a non-zero speed outside :data:`~jaxcrash.limits.SPEED_RANGE_MPS`,
            IMPLAUSIBLE.
    """
    if speed_mps is not None and speed_mps != 0.0 and out_of_range(speed_mps, SPEED_RANGE_MPS):
        low, high = (to_kmh(v) for v in SPEED_RANGE_MPS)
        raise DataError(
            fname,
            f"{label} = {to_kmh(speed_mps):g} km/h is not an impact speed "
            f"(accepted: 0 for a vehicle at rest, or {low:g} to {high:g} km/h)",
            line,
            DataKind.IMPLAUSIBLE,
        )
    return speed_mps


def numeric_table(
    rows: list[list[str]], linenos: list[int], fname: str, names: list[str] | None = None
) -> np.ndarray:
    """The cells of a table of samples as a float64 array.

    Args:
        rows: one list of cells per data line.
        linenos: the line of each row.
        fname: the file, for messages.
        names: one name per column, for messages.

    Returns:
        The ``(rows, columns)`` array.

    Raises:
        DataError: an empty, non-numeric, NaN or infinite cell, MALFORMED, naming the file, the
            line and (with ``names``) the column.
    """

    def column(c: int) -> str:
        return "" if names is None else f" in column {c + 1} ({names[c]})"

    try:
        table = np.array(rows, dtype=np.float64)
    except ValueError:
        for cells, lineno in zip(rows, linenos):
            for c, cell in enumerate(cells):
                try:
                    float(cell)
                except ValueError:
                    what = "empty sample" if cell == "" else f"non-numeric sample {cell[:40]!r}"
                    raise DataError(fname, what + column(c), lineno, DataKind.MALFORMED) from None
        raise  # pragma: no cover - numpy and float() disagree on no cell
    bad = ~np.isfinite(table)
    if bad.any():
        r = int(np.argmax(bad.any(axis=1)))
        c = int(np.argmax(bad[r]))
        what = "NaN" if math.isnan(table[r, c]) else "infinite"
        raise DataError(fname, f"{what} sample" + column(c), linenos[r], DataKind.MALFORMED)
    return table
