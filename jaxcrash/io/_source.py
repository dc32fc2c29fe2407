"""I/O layer: helpers shared by the readers — where the files are (a folder or a .zip read in
memory, nothing extracted), how their text is decoded, and what a unit spelled in a text file
means in SI.

Plain Python (no JAX). Every problem raises :class:`~jaxcrash.io.errors.DataError`.
"""

from __future__ import annotations

import contextlib
import math
import zipfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..limits import MASS_RANGE_KG, SPEED_RANGE_MPS, out_of_range
from ..units import KMH as _KMH
from ..units import STANDARD_GRAVITY as _G
from ..units import to_kmh
from .errors import DataError
from .trace import Vehicle

__all__ = [
    "Folder",
    "Zip",
    "checked_mass",
    "checked_speed",
    "decode",
    "locate",
    "plain_vehicle",
    "text_unit",
    "to_si",
]

DEG = math.pi / 180.0


# --------------------------------------------------------------------------- sources


def display_name(path: Path) -> str:
    """A path's name for a message: its base name, shortened in the middle when it is longer
    than any real file name (a name the file system refuses is still named, on one line)."""
    name = path.name or str(path)
    return name if len(name) <= 100 else f"{name[:60]}…{name[-30:]}"


def locate(path) -> tuple[Path, str]:
    """``(path, kind)``, kind ``"dir"``, ``"file"`` or ``"missing"``. Any OSError while looking
    (a name longer than the file system allows, a parent that cannot be searched) is a
    :class:`DataError` naming the path: ``Path.is_dir`` lets those through."""
    p = Path(path)
    try:
        if p.is_dir():
            return p, "dir"
        if p.is_file():
            return p, "file"
    except OSError as exc:
        raise DataError(display_name(p), f"cannot open: {exc.strerror or exc}") from None
    return p, "missing"


class Folder:
    """The files directly inside one folder, found by case-insensitive name."""

    def __init__(self, folder: Path):
        self.folder = folder
        try:
            self._names = {p.name.lower(): p for p in folder.iterdir() if p.is_file()}
        except OSError as exc:
            raise DataError(folder.name or str(folder), f"cannot list folder: {exc.strerror}") from None

    def find(self, name: str) -> str | None:
        p = self._names.get(name.lower())
        return None if p is None else str(p)

    def headers(self, suffix: str) -> list[str]:
        """The files whose name ends in ``suffix`` (case-insensitive, e.g. ``".ev5"``)."""
        return sorted(str(p) for n, p in self._names.items() if n.endswith(suffix.lower()))

    def read(self, ref: str) -> bytes:
        try:
            return Path(ref).read_bytes()
        except OSError as exc:
            raise DataError(Path(ref).name, f"cannot read file: {exc.strerror}") from None

    @contextlib.contextmanager
    def lines(self, ref: str) -> Iterator[Iterator[bytes]]:
        """The file's lines (bytes, line ends kept), read lazily: for peeking at a header."""
        try:
            with open(ref, "rb") as fh:
                yield iter(fh)
        except OSError as exc:
            raise DataError(Path(ref).name, f"cannot read file: {exc.strerror}") from None

    def display(self, ref: str) -> str:
        return Path(ref).name


class Zip:
    """The members of a .zip, found by case-insensitive base name (the first one wins)."""

    def __init__(self, path: Path):
        self.path = path
        try:
            with zipfile.ZipFile(path) as zf:
                members = [i.filename for i in zf.infolist() if not i.is_dir()]
        except (OSError, zipfile.BadZipFile) as exc:
            raise DataError(path.name, f"cannot open zip archive: {exc}") from None
        self._names: dict[str, str] = {}
        for m in members:
            self._names.setdefault(m.rsplit("/", 1)[-1].lower(), m)

    def find(self, name: str) -> str | None:
        m = self._names.get(name.lower())
        return None if m is None else f"{self.path}!{m}"

    def headers(self, suffix: str) -> list[str]:
        return sorted(f"{self.path}!{m}" for n, m in self._names.items() if n.endswith(suffix.lower()))

    def read(self, ref: str) -> bytes:
        member = ref.rsplit("!", 1)[1]
        try:
            with zipfile.ZipFile(self.path) as zf:
                return zf.read(member)
        except (OSError, KeyError, zipfile.BadZipFile) as exc:
            raise DataError(self.display(ref), f"cannot read zip member: {exc}") from None

    @contextlib.contextmanager
    def lines(self, ref: str) -> Iterator[Iterator[bytes]]:
        member = ref.rsplit("!", 1)[1]
        try:
            with zipfile.ZipFile(self.path) as zf, zf.open(member) as fh:
                yield iter(fh)
        except (OSError, KeyError, zipfile.BadZipFile) as exc:
            raise DataError(self.display(ref), f"cannot read zip member: {exc}") from None

    def display(self, ref: str) -> str:
        return f"{self.path.name}!{ref.rsplit('!', 1)[1].rsplit('/', 1)[-1]}"


def decode(data: bytes) -> str:
    """UTF-8 (a BOM dropped) where it decodes, else ISO-8859-1 (which decodes anything)."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


# --------------------------------------------------------------------------- units

#: Units as written in ISO-MME channel files and text-file headers (matched after
#: :func:`_normalise`: lower case, no spaces, ``**``/``²`` → ``^``, ``°`` → ``deg``) →
#: (quantity, SI unit, factor to SI). ``g`` is standard gravity (9.80665 m/s²), never gram;
#: ``nm`` is newton-metre, never nanometre. The NHTSA codes of :data:`ev5.UNITS` are accepted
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
    """(quantity, SI unit, factor to SI) of a unit as spelled in a text file; KeyError if
    unknown. Tries :data:`TEXT_UNITS`, then the NHTSA codes (:func:`ev5.si_unit`)."""
    key = _normalise(spelling)
    if key in TEXT_UNITS:
        return TEXT_UNITS[key]
    from .ev5 import si_unit  # ev5 imports this module: import late

    return si_unit(spelling)


def to_si(
    values: np.ndarray,
    factor: float,
    fname: str,
    channel: str,
    unit: str,
    si_unit: str,
    linenos: list[int] | None = None,
) -> np.ndarray:
    """``values`` (as read, in ``unit``) × ``factor``: the conversion to SI of every reader's
    samples, and the check that they stay finite there (a finite 1e308 g is inf in m/s²); a
    sample that does not raises :class:`DataError` naming the file, the channel and its line."""
    with np.errstate(over="ignore", invalid="ignore"):
        si = values * factor
    bad = ~np.isfinite(si)
    if bad.any():
        k = int(np.argmax(bad))
        raise DataError(
            fname,
            f"{channel}: sample {values[k]:g} {unit} is not finite in SI ({si_unit})",
            None if linenos is None else linenos[k],
        )
    return si


# --------------------------------------------------------------------------- header values


def checked_mass(mass_kg: float | None, fname: str, label: str, line: int | None = None) -> float | None:
    """A vehicle mass from a header (kg): ``None`` (not given) stays ``None``; one outside
    :data:`~jaxcrash.limits.MASS_RANGE_KG` (0, negative, 1e300) raises :class:`DataError`."""
    if mass_kg is not None and out_of_range(mass_kg, MASS_RANGE_KG):
        low, high = MASS_RANGE_KG
        raise DataError(
            fname, f"{label} = {mass_kg:g} kg is not a vehicle mass (accepted: {low:g} to {high:g} kg)", line
        )
    return mass_kg


def checked_speed(speed_mps: float | None, fname: str, label: str, line: int | None = None) -> float | None:
    """A vehicle's (or the closing) speed from a header (m/s): ``None`` stays ``None`` and 0 is
    kept (a struck vehicle at rest; the analysis refuses it as an impact speed); any other value
    outside :data:`~jaxcrash.limits.SPEED_RANGE_MPS` raises :class:`DataError`."""
    if speed_mps is not None and speed_mps != 0.0 and out_of_range(speed_mps, SPEED_RANGE_MPS):
        low, high = (to_kmh(v) for v in SPEED_RANGE_MPS)
        raise DataError(
            fname,
            f"{label} = {to_kmh(speed_mps):g} km/h is not an impact speed "
            f"(accepted: 0 for a vehicle at rest, or {low:g} to {high:g} km/h)",
            line,
        )
    return speed_mps


# --------------------------------------------------------------------------- records


def plain_vehicle(
    number: int,
    mass_kg: float | None,
    speed_mps: float | None,
    *,
    model: str = "",
    body: str = "",
    vin: str = "",
    comment: str = "",
    fields: tuple[str, ...] = (),
) -> Vehicle:
    """A :class:`Vehicle` that knows only its number, mass and speed (and a few strings)."""
    return Vehicle(
        number=number,
        make="",
        model=model,
        year=None,
        nhtsa_number="",
        body=body,
        vin=vin,
        engine="",
        test_mass_kg=mass_kg,
        curb_mass_kg=None,
        wheelbase_m=None,
        length_m=None,
        width_m=None,
        cg_m=None,
        speed_mps=speed_mps,
        crab_angle_deg=None,
        pdof_deg=None,
        vdi="",
        crush_distance_m=None,
        comment=comment,
        fields=fields,
    )


def numeric_table(
    rows: list[list[str]], linenos: list[int], fname: str, names: list[str] | None = None
) -> np.ndarray:
    """The cells of ``rows`` (one list per data line, found on ``linenos``) as a float64 array.
    An empty, non-numeric, NaN or infinite cell raises :class:`DataError` naming the file, the
    line and, when ``names`` (one per column) are given, the column."""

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
                    raise DataError(fname, what + column(c), lineno) from None
        raise  # pragma: no cover - numpy and float() disagree on no cell
    bad = ~np.isfinite(table)
    if bad.any():
        r = int(np.argmax(bad.any(axis=1)))
        c = int(np.argmax(bad[r]))
        what = "NaN" if math.isnan(table[r, c]) else "infinite"
        raise DataError(fname, f"{what} sample" + column(c), linenos[r])
    return table
