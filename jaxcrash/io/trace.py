"""I/O layer: what the readers return — a crash test's header (:class:`Test`) and its
measured channels (:class:`Trace`), in SI units (s, m, kg, m/s, m/s², N, N·m, rad).

Plain NumPy, no JAX. All records are frozen dataclasses; sequences are tuples.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields

import numpy as np

__all__ = ["Barrier", "Channel", "Occupant", "Restraint", "Test", "Trace", "Vehicle"]


@dataclass(frozen=True, eq=False)
class Trace:
    """One measured channel, in SI.

    ``time_s`` (s) and ``values`` (in ``unit``, the SI unit of ``quantity``) have equal length.
    ``valid_until_s`` is ``None`` for a fully valid record; for a record the lab flagged as
    shortened it is the last valid time (``-inf`` for "No valid data" at all): use
    :attr:`valid_mask`.
    """

    time_s: np.ndarray
    values: np.ndarray
    quantity: str
    unit: str
    test_id: int | None
    vehicle_number: int
    vehicle_mass_kg: float | None
    impact_speed_mps: float | None
    initial_velocity_mps: float | None
    channel: int
    name: str
    location: str
    attachment: str
    sensor_type: str
    axis: str
    original_unit: str
    sample_rate_hz: float
    status: str
    valid_until_s: float | None = None
    source: str = ""

    @property
    def valid_mask(self) -> np.ndarray:
        """Boolean mask of the samples inside the valid part of the record."""
        if self.valid_until_s is None:
            return np.ones(self.time_s.shape, dtype=bool)
        return self.time_s <= self.valid_until_s + 1e-9

    def __eq__(self, other):  # arrays compared by value; the source path is not compared
        if not isinstance(other, Trace):
            return NotImplemented
        for f in fields(self):
            if f.name == "source":
                continue
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray):
                if not (isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b)):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None


@dataclass(frozen=True)
class Vehicle:
    """A VEHICLE record (lengths in m, masses in kg, speed in m/s). ``make``/``model`` are
    NHTSA codes as written in the header (e.g. ``"16"``, ``"03"``), not names."""

    number: int
    make: str
    model: str
    year: int | None
    nhtsa_number: str
    body: str
    vin: str
    engine: str
    test_mass_kg: float | None
    curb_mass_kg: float | None
    wheelbase_m: float | None
    length_m: float | None
    width_m: float | None
    cg_m: float | None
    speed_mps: float | None
    crab_angle_deg: float | None
    pdof_deg: float | None
    vdi: str
    crush_distance_m: float | None
    comment: str
    fields: tuple[str, ...] = field(repr=False, default=())


@dataclass(frozen=True)
class Barrier:
    """The BARRIER record: rigidity (``R`` rigid / ``D`` deformable), shape code, angle (deg),
    diameter (m, pole barriers) and comment."""

    rigidity: str
    shape: str
    angle_deg: float | None
    diameter_m: float | None
    comment: str


@dataclass(frozen=True)
class Occupant:
    """An OCCUPANT record: the first fields decoded, all fields kept raw in ``fields``."""

    vehicle_number: int | None
    location: str
    occupant_type: str
    fields: tuple[str, ...] = field(repr=False, default=())


@dataclass(frozen=True)
class Restraint:
    """A RESTRAINT record: VEHNO, OCCLOC, RSTNO, RSTTYP, RSTMNT, DEPLOY, RSTCOM."""

    vehicle_number: int | None
    occupant_location: str
    number: int | None
    restraint_type: str
    mount: str
    deployment: str
    comment: str


@dataclass(frozen=True)
class Channel:
    """An INSTRUMENTATION record: one curve of the test.

    ``status`` is DASTAT (``AM`` as measured, ``CF`` flagged, ``NO`` not installed, …);
    ``primary`` is CHSTAT == ``P``. ``valid_until_s`` comes from an INSCOM note "No valid data
    after NN ms" (``-inf`` for "No valid data"); ``file`` is where its channel file is (a
    path, or ``archive.zip!member``), ``None`` when the download holds none.
    """

    curve: int
    vehicle_number: int
    sensor_type: str
    location: str
    attachment: str
    axis: str
    x_unit: str
    y_unit: str
    prefilter_hz: float | None
    initial_velocity_mps: float | None
    nfp: int
    nlp: int
    delt_s: float
    status: str
    chstat: str
    name: str
    valid_until_s: float | None = None
    file: str | None = field(default=None, compare=False)
    header_line: int | None = field(default=None, compare=False, repr=False)

    @property
    def primary(self) -> bool:
        return self.chstat.upper() == "P"

    @property
    def redundant(self) -> bool:
        return self.chstat.upper() == "R"

    @property
    def installed(self) -> bool:
        return self.status.upper() != "NO"

    @property
    def flagged(self) -> bool:
        """DASTAT=CF or an INSCOM "No valid data" note: the record may be shortened."""
        return self.status.upper() == "CF" or self.valid_until_s is not None

    @property
    def has_valid_data(self) -> bool:
        return self.installed and not (self.valid_until_s is not None and math.isinf(self.valid_until_s))

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / self.delt_s

    @property
    def n_samples(self) -> int:
        return self.nlp - self.nfp + 1

    @property
    def t_start_s(self) -> float:
        return self.nfp * self.delt_s


@dataclass(frozen=True)
class Test:
    """A crash test's header (SI; angles in degrees as the field names say), with
    :meth:`trace` to load a channel on demand."""

    test_id: int | None
    version: str
    title: str
    objective: str
    date: _dt.date | None
    performer: str
    contract: str
    reference: str
    test_type: str
    configuration: str
    closing_speed_mps: float | None
    impact_angle_deg: float | None
    offset_m: float | None
    impact_point: str
    total_curves: int | None
    comment: str
    vehicles: tuple[Vehicle, ...]
    barrier: Barrier | None
    occupants: tuple[Occupant, ...]
    restraints: tuple[Restraint, ...]
    channels: tuple[Channel, ...]
    path: str = field(default="", compare=False)
    _loader: Callable[[Channel], Trace] | None = field(default=None, compare=False, repr=False)

    def channel(self, curve: int) -> Channel:
        """The channel-table entry of ``curve`` (KeyError if not listed)."""
        for ch in self.channels:
            if ch.curve == curve:
                return ch
        of_test = "" if self.test_id is None else f" of test {self.test_id}"
        raise KeyError(f"curve {curve} is not listed in the channel table{of_test}")

    def vehicle(self, number: int) -> Vehicle | None:
        for v in self.vehicles:
            if v.number == number:
                return v
        return None

    def mass_and_speed(self, vehicle_number: int) -> tuple[float | None, float | None]:
        """(test mass in kg, impact speed in m/s) of a vehicle; for a channel not on a vehicle
        (the barrier, VEHNO 0): no mass, and the test's closing speed."""
        vehicle = self.vehicle(vehicle_number)
        if vehicle is None:
            return None, self.closing_speed_mps
        return vehicle.test_mass_kg, vehicle.speed_mps

    def trace(self, curve: int) -> Trace:
        """Load curve ``curve`` in SI; :class:`~jaxcrash.io.DataError` if it cannot be."""
        from .errors import DataError

        try:
            ch = self.channel(curve)
        except KeyError as exc:
            raise DataError(self.path.rsplit("/", 1)[-1] or "header", exc.args[0]) from None
        if self._loader is None:
            raise DataError(self.path or "header", "this Test has no data source to load from")
        return self._loader(ch)

    def select(
        self,
        *,
        vehicle: int | None = None,
        sensor_type: str | None = None,
        axis: str | None = None,
        y_unit: str | None = None,
        available: bool = False,
    ) -> tuple[Channel, ...]:
        """Channels matching all given criteria; ``available`` keeps only those with a file
        and valid data."""
        out = []
        for ch in self.channels:
            if vehicle is not None and ch.vehicle_number != vehicle:
                continue
            if sensor_type is not None and ch.sensor_type.upper() != sensor_type.upper():
                continue
            if axis is not None and ch.axis.upper() != axis.upper():
                continue
            if y_unit is not None and ch.y_unit.upper() != y_unit.upper():
                continue
            if available and (ch.file is None or not ch.has_valid_data):
                continue
            out.append(ch)
        return tuple(out)
