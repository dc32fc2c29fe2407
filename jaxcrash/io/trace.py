"""I/O layer: what the readers return, the same records for every format — a crash test's
header (:class:`Test`, its :class:`Vehicle` records and :class:`Channel` table) and its measured
channels (:class:`Trace`), in SI units (s, m, kg, m/s, m/s², N, N·m, rad).

The fields are what every format has: the test's id, title, date and closing speed; each
vehicle's number, mass, speed and dimensions; each channel's quantity, unit, location, axis,
sample rate, start time and validity. What only one format has (an EV5 record's NFP/NLP and
CHSTAT, its test-level codes and BARRIER record, an ISO-MME channel code, a text file's column
names) is in the record's ``source``: a read-only :class:`Source` mapping that its reader fills
and documents. Readers use the same ``source`` key for the same thing where their formats share
it (``performer``, ``test_type``, ``configuration``, ``total_curves`` of a test; ``make``,
``model``, ``year``, ``body``, ``vin`` of a vehicle).

A :class:`Test` loads a channel with :meth:`Test.trace`, which hands itself and the channel to
its reader's :class:`ChannelLoader`; the loader holds where the files are, never the test.

Plain NumPy, no JAX. All records are frozen dataclasses; sequences are tuples.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import Any, Protocol

import numpy as np

from .errors import DataError, DataKind

__all__ = ["Channel", "ChannelLoader", "Source", "Test", "Trace", "Vehicle", "make_trace"]


class Source(Mapping[str, Any]):
    """A read-only mapping of a record's format-specific fields (name → value).

    Args:
        items: the fields, as a mapping or ``(name, value)`` pairs; later pairs win.
        **fields: more fields, by name.

    Equal when the items are; hashable when the values are (tuples, strings, numbers, dates,
    frozen records), so the frozen records holding one stay hashable.
    """

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, Any] | Iterable[tuple[str, Any]] = (), /, **fields: Any) -> None:
        self._items: dict[str, Any] = dict(items, **fields)

    def __getitem__(self, key: str) -> Any:
        return self._items[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(tuple(self._items.items()))

    def __repr__(self) -> str:
        return f"Source({self._items!r})"


#: The empty :class:`Source` (the default of every record).
NO_SOURCE = Source()


@dataclass(frozen=True, eq=False)
class Trace:
    """One measured channel, in SI.

    ``time_s`` (s) and ``values`` (in ``unit``, the SI unit of ``quantity``) have equal length;
    ``original_unit`` is the unit as written in the file. ``valid_until_s`` is ``None`` for a
    fully valid record; for a record the lab flagged as shortened it is the last valid time
    (``-inf`` for "No valid data" at all): use :attr:`valid_mask`. ``source`` is where the
    samples were read from (a path, or ``archive.zip!member``).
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

    def __eq__(self, other: object) -> bool:  # arrays by value; the file it came from is not compared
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

    __hash__ = None  # type: ignore[assignment]  # arrays: not hashable


@dataclass(frozen=True)
class CrushProfile:
    """A vehicle's measured residual crush profile, SI (EV5 DPD1–DPD6, LENCNT, DAMDST, VDI).

    ``depths_m`` are the crush depths as measured, evenly spaced across the crushed width from
    one end to the other (2 to 6 points; ``None`` where a point was not measured; a negative
    depth, an outward bulge, is kept as written); ``width_m`` is the crushed width L (LENCNT),
    ``offset_m`` the distance of the damage's centre from the vehicle's centre line (DAMDST),
    ``vdi`` the vehicle damage index (SAE J224 collision deformation classification), as written.
    """

    depths_m: tuple[float | None, ...]
    width_m: float | None
    offset_m: float | None = None
    vdi: str = ""


@dataclass(frozen=True)
class Vehicle:
    """One vehicle (a test object) of a test, SI.

    ``number`` is its number in the test (1, 2; EV5 VEHNO, ISO-MME test object number),
    ``test_mass_kg`` its mass as tested, ``speed_mps`` its speed at impact (0 for a struck
    vehicle at rest), ``length_m``, ``width_m``, ``wheelbase_m`` and ``cg_m`` (centre of
    gravity behind the front axle) its dimensions; ``None`` where the format does not give it.
    ``crush_profile`` is its measured residual crush (:class:`CrushProfile`), ``None`` where the
    header gives no crush depth. ``source`` holds the rest, as the reader documents.
    """

    number: int
    test_mass_kg: float | None
    speed_mps: float | None
    length_m: float | None = None
    width_m: float | None = None
    wheelbase_m: float | None = None
    cg_m: float | None = None
    crush_profile: CrushProfile | None = None
    source: Mapping[str, Any] = field(default=NO_SOURCE, repr=False)


@dataclass(frozen=True)
class Channel:
    """One channel of a test's channel table, before its samples are read.

    ``curve`` is its number (EV5 CURNO, ISO-MME file number, text column after time);
    ``quantity`` and ``unit`` are the SI quantity and unit of ``original_unit`` (the unit as
    written; both ``""`` when it is not one the readers know), ``sensor_type`` the kind of
    transducer (``AC`` accelerometer, ``LC`` load cell, …), ``location``/``attachment`` where it
    is mounted, ``axis`` its direction. ``sample_rate_hz`` (NaN when the file's header is
    unusable), ``t_start_s`` (the first sample's time) and ``n_samples`` describe its time grid.

    Validity: ``status`` is the lab's data-status code as written (EV5 DASTAT: ``AM`` as
    measured, ``CF`` flagged, ``NO`` not installed; ISO-MME ``Data status``); ``installed`` is
    false for a listed sensor that recorded nothing; ``flagged`` marks a record the lab says may
    be shortened, and ``valid_until_s`` its last valid time (``-inf`` for no valid data,
    ``None`` when not limited). ``file`` is where its samples are (a path, or
    ``archive.zip!member``; ``None`` when the download holds none), ``header_line`` the line of
    the header that lists it (for messages). ``source`` holds the format's own fields.
    """

    curve: int
    vehicle_number: int
    name: str
    quantity: str
    unit: str
    original_unit: str
    sensor_type: str
    location: str
    attachment: str
    axis: str
    sample_rate_hz: float
    t_start_s: float
    n_samples: int
    status: str = ""
    installed: bool = True
    flagged: bool = False
    valid_until_s: float | None = None
    file: str | None = field(default=None, compare=False)
    header_line: int | None = field(default=None, compare=False, repr=False)
    source: Mapping[str, Any] = field(default=NO_SOURCE, repr=False)

    @property
    def has_valid_data(self) -> bool:
        """Installed, and not marked as holding no valid data at all."""
        return self.installed and not (self.valid_until_s is not None and math.isinf(self.valid_until_s))


class ChannelLoader(Protocol):
    """What a reader gives a :class:`Test` to read its channels with."""

    def load(self, test: Test, channel: Channel) -> Trace:
        """Read ``channel`` of ``test`` (checked, in SI).

        Args:
            test: the test the channel belongs to (its vehicles give mass and speed).
            channel: the channel-table entry to read.

        Returns:
            The channel's :class:`Trace`.

        Raises:
            DataError: the channel cannot be read.
        """
        ...


@dataclass(frozen=True)
class Test:
    """A crash test's header, the same for every format (SI; angles in degrees).

    ``test_id`` is the test's number where the format gives one, ``title``, ``date`` and
    ``comment`` describe it, ``closing_speed_mps`` is the speed of impact between the vehicles
    (or vehicle and barrier) and ``impact_angle_deg`` the angle between them; ``vehicles`` and
    ``channels`` are its :class:`Vehicle` records and channel table. ``path`` is the header
    file read (a path or ``archive.zip!member``), ``source`` the format's own test-level
    fields, and ``loader`` what :meth:`trace` reads channels with.
    """

    test_id: int | None
    title: str
    date: _dt.date | None
    comment: str
    closing_speed_mps: float | None
    impact_angle_deg: float | None
    vehicles: tuple[Vehicle, ...]
    channels: tuple[Channel, ...]
    path: str = field(default="", compare=False)
    source: Mapping[str, Any] = field(default=NO_SOURCE, repr=False)
    loader: ChannelLoader | None = field(default=None, compare=False, repr=False)

    @property
    def name(self) -> str:
        """The header file's base name (for messages), ``"header"`` when there is no path."""
        return self.path.rsplit("!", 1)[-1].rsplit("/", 1)[-1] or "header"

    def channel(self, curve: int) -> Channel:
        """The channel-table entry of a curve.

        Args:
            curve: the channel's number.

        Returns:
            Its :class:`Channel`.

        Raises:
            KeyError: the curve is not listed.
        """
        for ch in self.channels:
            if ch.curve == curve:
                return ch
        of_test = "" if self.test_id is None else f" of test {self.test_id}"
        raise KeyError(f"curve {curve} is not listed in the channel table{of_test}")

    def vehicle(self, number: int) -> Vehicle | None:
        """The vehicle numbered ``number``, ``None`` if the test has none.

        Args:
            number: the vehicle's number in the test.

        Returns:
            Its :class:`Vehicle`, or ``None``.
        """
        for v in self.vehicles:
            if v.number == number:
                return v
        return None

    def mass_and_speed(self, vehicle_number: int) -> tuple[float | None, float | None]:
        """A vehicle's mass and impact speed; for a channel on no vehicle (the barrier, vehicle
        0) no mass, and the test's closing speed.

        Args:
            vehicle_number: the vehicle's number in the test.

        Returns:
            ``(test mass in kg, impact speed in m/s)``, each ``None`` when not given.
        """
        vehicle = self.vehicle(vehicle_number)
        if vehicle is None:
            return None, self.closing_speed_mps
        return vehicle.test_mass_kg, vehicle.speed_mps

    def trace(self, curve: int) -> Trace:
        """Load one channel, checked and in SI.

        Args:
            curve: the channel's number.

        Returns:
            Its :class:`Trace`.

        Raises:
            DataError: the curve is not listed, or its data cannot be read.
        """
        try:
            ch = self.channel(curve)
        except KeyError as exc:
            raise DataError(self.name, exc.args[0], kind=DataKind.MISSING) from None
        if self.loader is None:
            raise DataError(self.name, "this Test has no data source to load from", kind=DataKind.MISSING)
        return self.loader.load(self, ch)

    def select(
        self,
        *,
        vehicle: int | None = None,
        sensor_type: str | None = None,
        axis: str | None = None,
        original_unit: str | None = None,
        available: bool = False,
    ) -> tuple[Channel, ...]:
        """The channels matching all the given criteria (case-insensitive).

        Args:
            vehicle: the vehicle number.
            sensor_type: the sensor type (e.g. ``"AC"``, ``"LC"``).
            axis: the axis (e.g. ``"XG"``).
            original_unit: the unit as written (e.g. ``"NWT"``).
            available: keep only channels with a file and valid data.

        Returns:
            The matching channels, in table order.
        """
        out = []
        for ch in self.channels:
            if vehicle is not None and ch.vehicle_number != vehicle:
                continue
            if sensor_type is not None and ch.sensor_type.upper() != sensor_type.upper():
                continue
            if axis is not None and ch.axis.upper() != axis.upper():
                continue
            if original_unit is not None and ch.original_unit.upper() != original_unit.upper():
                continue
            if available and (ch.file is None or not ch.has_valid_data):
                continue
            out.append(ch)
        return tuple(out)


def make_trace(
    test: Test,
    channel: Channel,
    time_s: np.ndarray,
    values: np.ndarray,
    *,
    quantity: str,
    unit: str,
    original_unit: str,
    sample_rate_hz: float,
    initial_velocity_mps: float | None,
    valid_until_s: float | None,
    source: str,
) -> Trace:
    """The :class:`Trace` of ``channel`` of ``test``: what the reader read, and the rest from
    the channel entry and its vehicle (mass and impact speed, :meth:`Test.mass_and_speed`).

    Args:
        test: the test read.
        channel: its channel-table entry.
        time_s: sample times, s.
        values: samples, in ``unit``.
        quantity: the SI quantity (``"acceleration"``, ``"force"``, …).
        unit: the SI unit of ``values``.
        original_unit: the unit as written in the file.
        sample_rate_hz: samples per second.
        initial_velocity_mps: the sensor's velocity at the start, if known.
        valid_until_s: the last valid time, ``None`` for a fully valid record.
        source: where the samples were read from.

    Returns:
        The trace.
    """
    mass, speed = test.mass_and_speed(channel.vehicle_number)
    return Trace(
        time_s=time_s,
        values=values,
        quantity=quantity,
        unit=unit,
        test_id=test.test_id,
        vehicle_number=channel.vehicle_number,
        vehicle_mass_kg=mass,
        impact_speed_mps=speed,
        initial_velocity_mps=initial_velocity_mps,
        channel=channel.curve,
        name=channel.name,
        location=channel.location,
        attachment=channel.attachment,
        sensor_type=channel.sensor_type,
        axis=channel.axis,
        original_unit=original_unit,
        sample_rate_hz=sample_rate_hz,
        status=channel.status,
        valid_until_s=valid_until_s,
        source=source,
    )
