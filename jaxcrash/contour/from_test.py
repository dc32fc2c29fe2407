"""Contour layer: a contour vehicle from a crash test's header (MODELS.md §3.4).

:func:`vehicle_from_test` reads one VEHICLE record of a :class:`jaxcrash.io.Test` (as returned
by ``jaxcrash.io.read_test``; a path is read with it) and builds the rounded-rectangle vehicle of
:func:`jaxcrash.contour.vehicle.vehicle_from_dimensions` from its dimensions. It sits in the
contour layer, above ``io``: contour may import io, io never imports contour.

What is taken from where (all SI; EV5 field names of the NHTSA Test Reference Guide v5):

- ``length_m`` ← ``Vehicle.length_m`` (VEHLEN), ``width_m`` ← ``Vehicle.width_m`` (VEHWID),
  ``mass_kg`` ← ``Vehicle.test_mass_kg`` (VEHTWT, the test mass; the curb mass is never used
  in its place). These three are required: missing, they raise :class:`ContourError`.
- ``wheelbase_m`` ← ``Vehicle.wheelbase_m`` (WHLBAS), optional.
- ``front_overhang_m`` (front of the vehicle to the front axle): ``jaxcrash.io.Vehicle`` has no
  such field today (the EV5 VEHOR field is not decoded), so it is read from a
  ``front_overhang_m`` attribute when a reader provides one, else **assumed** to be
  (length − wheelbase)/2, the wheelbase centred in the length, and the ``source`` entry says so.
- ``cg_behind_front_axle_m`` ← ``Vehicle.cg_m`` (VEHCG), read as the CG's distance **behind
  the front axle**, as NHTSA defines it (for test 10146, 1246 mm of a 2825 mm wheelbase: 56 %
  of the weight on the front axle; read from the front of the car it would be 93 %).
- ``cg_from_front_m`` (the rule): front overhang + VEHCG when the header gives VEHCG; else the
  wheelbase midpoint, front overhang + wheelbase/2; else (no wheelbase) half the length.
- ``axles_m`` = (front overhang, front overhang + wheelbase) behind the front, when the
  wheelbase is known; else ``None`` (no wheel nodes, so a ``wheel_radius_m`` override is an
  error). The wheels (axle ± wheel radius) must lie within the length.
- ``track_m`` ← a ``track_m`` attribute if the reader provides one (EV5 headers carry no track
  width), else ``None``.
- ``yaw_inertia_kgm2``: ``vehicle_from_dimensions``' default m(L² + W²)/12 unless overridden.

A header value of 0 or less for an optional length (WHLBAS, VEHCG, …) counts as not given.
``overrides`` (keyword arguments named as the keys above) replace header values; ``None``
removes one (e.g. ``cg_behind_front_axle_m=None`` falls back to the wheelbase midpoint).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping
from os import PathLike
from pathlib import Path

from ..io.trace import Test
from .checks import ContourError, ContourKind
from .vehicle import Vehicle, vehicle_from_dimensions

__all__ = ["OVERRIDE_KEYS", "vehicle_from_test"]

#: Keyword arguments accepted as ``overrides`` (m, kg, kg·m²).
OVERRIDE_KEYS = (
    "length_m",
    "width_m",
    "mass_kg",
    "wheelbase_m",
    "front_overhang_m",
    "cg_behind_front_axle_m",
    "cg_from_front_m",
    "track_m",
    "yaw_inertia_kgm2",
    "wheel_radius_m",
)

#: key → (io.Vehicle attribute, EV5 field) for what the header may give.
_HEADER = {
    "length_m": ("length_m", "VEHLEN"),
    "width_m": ("width_m", "VEHWID"),
    "mass_kg": ("test_mass_kg", "VEHTWT"),
    "wheelbase_m": ("wheelbase_m", "WHLBAS"),
    "cg_behind_front_axle_m": ("cg_m", "VEHCG"),
    "front_overhang_m": ("front_overhang_m", None),  # not exposed by jaxcrash.io (EV5 VEHOR)
    "track_m": ("track_m", None),  # no EV5 field
}
_REQUIRED = ("length_m", "width_m", "mass_kg")
_DEFAULT_CORNER_RADIUS = inspect.signature(vehicle_from_dimensions).parameters["corner_radius"].default
_DEFAULT_WHEEL_RADIUS = inspect.signature(vehicle_from_dimensions).parameters["wheel_radius"].default
_NAMES = {"length_m": "length", "width_m": "width", "mass_kg": "test mass"}


def _file_name(test: Test) -> str:
    if test.path:
        return Path(test.path.rsplit("!", 1)[-1]).name or test.path
    return f"test {test.test_id}" if test.test_id is not None else "test header"


def _number(where: str, key: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ContourError(f"{where}: {key} must be a number, got {value!r}", ContourKind.HEADER) from None
    if not math.isfinite(x):
        raise ContourError(f"{where}: {key} must be finite, got {value!r}", ContourKind.HEADER)
    return x


def vehicle_from_test(
    test: Test | str | PathLike,
    vehicle: int = 1,
    *,
    n_nodes: int = 50,
    corner_radius: float | None = None,
    stiffness: Mapping[str, tuple[float, float]] | None = None,
    front_stiffness: float | None = None,
    unloading: float | Mapping[str, float] = 1.0,
    **overrides: float | None,
) -> tuple[Vehicle, dict]:
    """The contour vehicle of VEHICLE record ``vehicle`` of ``test``, and what it was built from.

    ``test`` is a :class:`jaxcrash.io.Test` or a path for ``jaxcrash.io.read_test``. The
    dimensions come from the header as the module docstring says; ``overrides`` (keys in
    :data:`OVERRIDE_KEYS`, SI) replace them, ``None`` removing a header value. ``n_nodes``,
    ``corner_radius`` (m; ``None``: ``vehicle_from_dimensions``' default, a sharp rectangle),
    ``stiffness``, ``front_stiffness`` and ``unloading`` go to
    :func:`~jaxcrash.contour.vehicle.vehicle_from_dimensions` unchanged.

    Returns ``(vehicle, info)``: ``info`` holds ``test`` (the header file's name), ``test_id``,
    ``vehicle_number``, ``length_m``, ``width_m``, ``mass_kg``, ``wheelbase_m``,
    ``front_overhang_m``, ``cg_behind_front_axle_m``, ``cg_from_front_m``, ``axles_m`` (front
    and rear axle behind the front, or ``None``), ``track_m``, ``yaw_inertia_kgm2``,
    ``corner_radius_m``, ``n_nodes``, and ``source``: for each of those quantities where its
    value came from (``"header VEHLEN"``, ``"override"``, ``"assumed: …"``, ``"derived: …"``,
    ``"not given"``).

    Args:
        test: the test, or a path to read.
        vehicle: the VEHICLE record's number.
        n_nodes: the number of contour nodes.
        corner_radius: m (None: a sharp rectangle).
        stiffness: (k_long, k_trans) N/m per node, by class name.
        front_stiffness: the front class's total longitudinal stiffness, N/m.
        unloading: γ² for every node, or by class name.
        overrides: header values replaced (keys in :data:`OVERRIDE_KEYS`; None removes one).

    Returns:
        (vehicle, info), as above.

    Raises:
        ContourError: one line naming the header file and the field (kind ``HEADER``, or the
            vehicle construction's kind) when the length, width or test mass is missing, the
            vehicle number is not in the header, or the dimensions are inconsistent.
        TypeError: an unknown override.
    """
    unknown = sorted(set(overrides) - set(OVERRIDE_KEYS))
    if unknown:
        raise TypeError(
            f"vehicle_from_test() got unexpected override(s) {', '.join(unknown)}; "
            f"choose from {', '.join(OVERRIDE_KEYS)}"
        )
    if not isinstance(test, Test):
        from ..io import read_test

        test = read_test(test if isinstance(test, str) else Path(test))
    fname = _file_name(test)
    record = test.vehicle(vehicle)
    if record is None:
        numbers = ", ".join(str(v.number) for v in test.vehicles) or "none"
        raise ContourError(
            f"{fname}: no vehicle {vehicle} in the header (vehicles: {numbers})", ContourKind.HEADER
        )
    where = f"{fname}: vehicle {vehicle}"

    values: dict[str, float | None] = {}
    source: dict[str, str] = {}
    for key, (attr, code) in _HEADER.items():
        if key in overrides:
            value = overrides[key]
            values[key] = None if value is None else _number(where, key, value)
            source[key] = "override" if value is not None else "override: removed"
            continue
        value = getattr(record, attr, None)
        label = f"header {code}" if code else f"header ({type(record).__name__}.{attr})"
        if value is None:
            values[key], source[key] = None, "not given"
        elif key not in _REQUIRED and value <= 0:
            values[key], source[key] = None, f"not given ({label} = {value:g} treated as missing)"
        else:
            values[key], source[key] = float(value), label

    for key in _REQUIRED:
        if values[key] is None:
            attr, code = _HEADER[key]
            how = (
                "was removed by override"
                if key in overrides
                else f"is missing from the header ({code}, Vehicle.{attr})"
            )
            raise ContourError(
                f"{where}: the {_NAMES[key]} {how}; pass {key}= to give it", ContourKind.HEADER
            )
    required = {key: float(values[key] or 0.0) for key in _REQUIRED}  # each given, checked above
    for key, value in required.items():
        if value <= 0:
            raise ContourError(
                f"{where}: {key} must be positive, got {value:g} ({source[key]})", ContourKind.HEADER
            )
    length, width, mass = required["length_m"], required["width_m"], required["mass_kg"]

    wheelbase = values["wheelbase_m"]
    if wheelbase is not None and not 0.0 < wheelbase < length:
        raise ContourError(
            f"{where}: wheelbase_m {wheelbase:g} ({source['wheelbase_m']}) must "
            f"lie in (0, length_m {length:g})",
            ContourKind.HEADER,
        )
    overhang = values["front_overhang_m"]
    if overhang is None and wheelbase is not None and "front_overhang_m" not in overrides:
        overhang = 0.5 * (length - wheelbase)
        values["front_overhang_m"] = overhang
        source["front_overhang_m"] = (
            "assumed: (length_m - wheelbase_m)/2, the wheelbase "
            "centred in the length (no front overhang in the header)"
        )
    if overhang is not None:
        if overhang < 0.0 or overhang >= length:
            raise ContourError(
                f"{where}: front_overhang_m {overhang:g} must lie in [0, length_m {length:g})",
                ContourKind.HEADER,
            )
        if wheelbase is not None and overhang + wheelbase > length:
            raise ContourError(
                f"{where}: front overhang {overhang:g} m + wheelbase {wheelbase:g} m "
                f"exceeds the length {length:g} m",
                ContourKind.HEADER,
            )

    cg_axle = values["cg_behind_front_axle_m"]
    if "cg_from_front_m" in overrides and overrides["cg_from_front_m"] is not None:
        if "cg_behind_front_axle_m" in overrides and overrides["cg_behind_front_axle_m"] is not None:
            raise ContourError(
                f"{where}: give cg_from_front_m or cg_behind_front_axle_m, not both", ContourKind.HEADER
            )
        cg_front = _number(where, "cg_from_front_m", overrides["cg_from_front_m"])
        source["cg_from_front_m"] = "override"
        if overhang is not None:
            cg_axle = cg_front - overhang
            source["cg_behind_front_axle_m"] = "derived: cg_from_front_m - front_overhang_m"
    elif cg_axle is not None and overhang is not None:
        cg_front = overhang + cg_axle
        source["cg_from_front_m"] = "derived: front_overhang_m + cg_behind_front_axle_m"
    elif wheelbase is not None and overhang is not None:
        cg_front = overhang + 0.5 * wheelbase
        source["cg_from_front_m"] = "derived: wheelbase midpoint, front_overhang_m + wheelbase_m/2"
    else:
        cg_front = 0.5 * length
        source["cg_from_front_m"] = "assumed: length_m/2 (no CG, overhang or wheelbase given)"
    values["cg_behind_front_axle_m"] = cg_axle
    if not 0.0 < cg_front < length:
        raise ContourError(
            f"{where}: the CG, {cg_front:g} m behind the front "
            f"({source['cg_from_front_m']}), is outside the length {length:g} m",
            ContourKind.HEADER,
        )

    if wheelbase is not None and overhang is not None:
        axles = (overhang, overhang + wheelbase)
        source["axles_m"] = "derived: (front_overhang_m, front_overhang_m + wheelbase_m)"
    else:
        axles = None
        source["axles_m"] = "not given (no wheelbase or front overhang): no wheel nodes"

    options: dict[str, float] = {}
    if corner_radius is not None:
        options["corner_radius"] = corner_radius
    if overrides.get("yaw_inertia_kgm2") is not None:
        options["yaw_inertia"] = _number(where, "yaw_inertia_kgm2", overrides["yaw_inertia_kgm2"])
        source["yaw_inertia_kgm2"] = "override"
    else:
        source["yaw_inertia_kgm2"] = "default: mass_kg (length_m² + width_m²)/12"
    if overrides.get("wheel_radius_m") is not None:
        if axles is None:
            raise ContourError(
                f"{where}: wheel_radius_m sizes the wheels at the axles, and there are none "
                f"({source['axles_m']})",
                ContourKind.HEADER,
            )
        options["wheel_radius"] = _number(where, "wheel_radius_m", overrides["wheel_radius_m"])
    try:
        built = vehicle_from_dimensions(
            length,
            width,
            mass=mass,
            cg_from_front=cg_front,
            n_nodes=n_nodes,
            axles=axles,
            stiffness=stiffness,
            front_stiffness=front_stiffness,
            unloading=unloading,
            corner_radius=options.get("corner_radius", _DEFAULT_CORNER_RADIUS),
            yaw_inertia=options.get("yaw_inertia"),
            wheel_radius=options.get("wheel_radius", _DEFAULT_WHEEL_RADIUS),
        )
    except ContourError as exc:
        raise ContourError(f"{where}: {exc}", exc.kind) from None

    info = {
        "test": fname,
        "test_id": test.test_id,
        "vehicle_number": record.number,
        "length_m": length,
        "width_m": width,
        "mass_kg": mass,
        "wheelbase_m": wheelbase,
        "front_overhang_m": overhang,
        "cg_behind_front_axle_m": cg_axle,
        "cg_from_front_m": cg_front,
        "axles_m": axles,
        "track_m": values["track_m"],
        "yaw_inertia_kgm2": float(built.yaw_inertia),
        "corner_radius_m": float(options.get("corner_radius", _DEFAULT_CORNER_RADIUS)),
        "n_nodes": int(n_nodes),
        "source": source,
    }
    return built, info
