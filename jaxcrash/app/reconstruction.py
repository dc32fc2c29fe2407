"""App: ``jaxcrash reconstruct``, an impact reconstructed from its evidence, with uncertainties.

Two forms. ``jaxcrash reconstruct CASE.toml``: a case of evidence, one ``[[vehicle]]`` table per
vehicle (one: into a rigid barrier or as stiff an object; two: collinear along the PDOF, the
first running into the second), each with its mass, residual crush profile and crushed width,
PDOF and stiffness (``A_N_per_m``/``B_N_per_m2``, ``b0_kmh``/``b1_per_s``, or
``stiffness_test``, a full-frontal barrier test whose speed, mass and crush profile give A and
B by ``reconstruct.energy.speed_line_from_barrier``), each with an optional tolerance (one
standard deviation); top-level ``restitution`` (a value, or a range [lo, hi] taken uniform;
absent: the correlation 3.154). ``jaxcrash reconstruct TEST_PATH --stiffness-test OTHER``: the
vehicles' masses, crush profiles and PDOF from a test's header, the stiffness from another
test, no tolerances. examples/reconstruct-*.toml show the keys with their reasoning.

Outputs: each vehicle's crush energy, EES and ΔV, and the impact speed (one vehicle) or the
closing speed (two), each with σ by the delta method and a 95 % interval by Monte Carlo
(``reconstruct.evidence``), and the inputs ranked by their share of the speed's σ (the
``--plot`` draws it as a tornado chart beside the crush profiles).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..units import from_kmh, to_kmh
from .inputs import InputFileError, Problem, check_keys, load_toml, number, resolve_data_path, string
from .outputs import (
    Input,
    check_outputs,
    given,
    json_text,
    optional,
    png,
    protected,
    show,
    test_inputs,
    write_all,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["ReconstructionCaseError", "run_reconstruct"]

#: Monte Carlo draws of the evidence (one vmapped call).
SAMPLES = 4000
#: The central interval the Monte Carlo reports (%).
INTERVAL = (2.5, 97.5)
VEHICLE_KEYS = (
    "name",
    "mass_kg",
    "mass_tolerance_percent",
    "crush_mm",
    "crush_tolerance_mm",
    "crush_width_mm",
    "crush_width_tolerance_mm",
    "pdof_deg",
    "pdof_tolerance_deg",
    "A_N_per_m",
    "B_N_per_m2",
    "stiffness_tolerance_percent",
    "b0_kmh",
    "b0_tolerance_kmh",
    "b1_per_s",
    "b1_tolerance_percent",
    "stiffness_test",
)
CASE_KEYS = ("title", "restitution", "samples", "vehicle")
#: Labels of the inputs in reports (``reconstruct.evidence.INPUT_NAMES``).
INPUT_LABELS = {
    "mass": "mass",
    "depths": "crush depths",
    "width": "crush width",
    "A": "stiffness A",
    "B": "stiffness B",
    "b0": "b0",
    "b1": "b1",
    "pdof": "PDOF",
    "restitution": "restitution",
}


class ReconstructionCaseError(InputFileError):
    """A reconstruction case that cannot be used; ``str()`` is ``"<file>: <problem>"``."""


@dataclass(frozen=True)
class Stiffness:
    """One vehicle's stiffness: ``A``, ``B`` (N/m, N/m²) or the line ``b0``, ``b1`` (m/s, 1/s),
    each with its standard deviation, and where it came from."""

    source: str
    A: float = math.nan
    B: float = math.nan
    b0: float = math.nan
    b1: float = math.nan
    sigma_A: float = 0.0
    sigma_B: float = 0.0
    sigma_b0: float = 0.0
    sigma_b1: float = 0.0


@dataclass(frozen=True)
class VehicleEvidence:
    """One vehicle's evidence, SI, with standard deviations; ``notes`` from the profile's cleaning."""

    name: str
    mass: float
    depths: tuple[float, ...]
    width: float
    stiffness: Stiffness
    pdof: float = 0.0
    sigma_mass: float = 0.0
    sigma_depth: float = 0.0
    sigma_width: float = 0.0
    sigma_pdof: float = 0.0
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Case:
    """A reconstruction: its vehicles, the restitution (a value, a uniform range, or None for
    the correlation 3.154), the Monte Carlo draws and the inputs it read."""

    title: str
    vehicles: tuple[VehicleEvidence, ...]
    restitution: float | tuple[float, float] | None = None
    samples: int = SAMPLES
    inputs: tuple[Input, ...] = field(default=())


# --------------------------------------------------------------------------- stiffness


def stiffness_from_test(path: Path, no_damage_speed: float, *, where: str) -> Stiffness:
    """A and B from a full-frontal rigid-barrier test's speed, mass and crush profile.

    Args:
        path: the test.
        no_damage_speed: b0 (m/s).
        where: what names the test, for messages.

    Returns:
        The :class:`Stiffness` (its line's A and B).

    Raises:
        ReconstructionError: a test that is not a barrier test, or lacks a speed, mass or crush
            profile (``ReconstructionKind.STIFFNESS``).
    """
    from ..io import read_test
    from ..reconstruct import ReconstructionError, ReconstructionKind
    from ..reconstruct.energy import measured_profile, speed_line_from_barrier

    test = read_test(path)
    label = f"{where}: stiffness test {test.test_id}"
    if test.source.get("barrier") is None or len(test.vehicles) != 1:
        raise ReconstructionError(
            f"{label} is not a one-vehicle barrier test: its crush gives no stiffness",
            ReconstructionKind.STIFFNESS,
        )
    vehicle = test.vehicles[0]
    missing = [
        what
        for what, value in (
            ("impact speed", vehicle.speed_mps),
            ("test mass", vehicle.test_mass_kg),
            ("crush profile", vehicle.crush_profile),
        )
        if value is None
    ]
    if missing:
        raise ReconstructionError(f"{label} has no {' or '.join(missing)}", ReconstructionKind.STIFFNESS)
    assert vehicle.crush_profile is not None and vehicle.speed_mps and vehicle.test_mass_kg
    profile = measured_profile(vehicle.crush_profile.depths_m, vehicle.crush_profile.width_m, source=label)
    line = speed_line_from_barrier(
        speed=vehicle.speed_mps,
        mass=vehicle.test_mass_kg,
        depths=profile.depths_m,
        width=profile.width_m,
        no_damage_speed=no_damage_speed,
    )
    return Stiffness(
        source=f"test {test.test_id} ({to_kmh(vehicle.speed_mps):.2f} km/h, {vehicle.test_mass_kg:g} kg, "
        f"b0 = {to_kmh(no_damage_speed):g} km/h, b1 = {float(line.b1):.4g} 1/s)",
        A=float(line.A),
        B=float(line.B),
    )


# --------------------------------------------------------------------------- the case file


def _vehicle(table: dict, index: int, base: Path) -> VehicleEvidence:
    from ..reconstruct.energy import DEFAULT_NO_DAMAGE_SPEED, measured_profile

    where = f"[[vehicle]] {index + 1}"
    check_keys(table, VEHICLE_KEYS, where)
    name = string(table.get("name", f"vehicle {index + 1}"), f"{where} name")
    for key in ("mass_kg", "crush_mm", "crush_width_mm"):
        if key not in table:
            raise Problem(f"{where}: {key} is required")
    mass = number(table["mass_kg"], f"{where} mass_kg", positive=True)
    depths_mm = table["crush_mm"]
    if not isinstance(depths_mm, list) or not all(isinstance(d, (int, float)) for d in depths_mm):
        raise Problem(f"{where} crush_mm must be a list of 2 to 6 depths in mm, got {depths_mm!r}")
    if not 2 <= len(depths_mm) <= 6:
        raise Problem(f"{where} crush_mm must hold 2 to 6 depths, got {len(depths_mm)}")
    width = number(table["crush_width_mm"], f"{where} crush_width_mm") / 1e3
    profile = measured_profile([number(d, f"{where} crush_mm") / 1e3 for d in depths_mm], width, source=where)

    def tolerance(key: str, scale: float = 1.0) -> float:
        return number(table.get(key, 0.0), f"{where} {key}", nonnegative=True) * scale

    forms = [
        ("A_N_per_m" in table or "B_N_per_m2" in table),
        ("b1_per_s" in table),
        ("stiffness_test" in table),
    ]
    if sum(forms) != 1:
        raise Problem(
            f"{where}: give one stiffness: A_N_per_m and B_N_per_m2, b0_kmh and b1_per_s, or stiffness_test"
        )
    b0 = from_kmh(
        number(table.get("b0_kmh", to_kmh(DEFAULT_NO_DAMAGE_SPEED)), f"{where} b0_kmh", nonnegative=True)
    )
    if forms[0]:
        A = number(table.get("A_N_per_m"), f"{where} A_N_per_m", nonnegative=True)
        B = number(table.get("B_N_per_m2"), f"{where} B_N_per_m2", positive=True)
        share = tolerance("stiffness_tolerance_percent", 1e-2)
        stiffness = Stiffness("A, B given", A=A, B=B, sigma_A=share * A, sigma_B=share * B)
    elif forms[1]:
        b1 = number(table["b1_per_s"], f"{where} b1_per_s", positive=True)
        stiffness = Stiffness(
            "b0, b1 given (A, B at this vehicle's mass and crush width)",
            b0=b0,
            b1=b1,
            sigma_b0=from_kmh(tolerance("b0_tolerance_kmh")),
            sigma_b1=tolerance("b1_tolerance_percent", 1e-2) * b1,
        )
    else:
        test = resolve_data_path(string(table["stiffness_test"], f"{where} stiffness_test"), base)
        found = stiffness_from_test(test, b0, where=where)
        share = tolerance("stiffness_tolerance_percent", 1e-2)
        stiffness = Stiffness(
            found.source, A=found.A, B=found.B, sigma_A=share * found.A, sigma_B=share * found.B
        )
    return VehicleEvidence(
        name=name,
        mass=mass,
        depths=tuple(float(d) for d in profile.depths_m),
        width=profile.width_m,
        stiffness=stiffness,
        pdof=math.radians(number(table.get("pdof_deg", 0.0), f"{where} pdof_deg", low=-90.0, high=90.0)),
        sigma_mass=tolerance("mass_tolerance_percent", 1e-2) * mass,
        sigma_depth=tolerance("crush_tolerance_mm", 1e-3),
        sigma_width=tolerance("crush_width_tolerance_mm", 1e-3),
        sigma_pdof=math.radians(tolerance("pdof_tolerance_deg")),
        notes=profile.notes,
    )


def _restitution(value: Any) -> float | tuple[float, float] | None:
    if value is None:
        return None
    if isinstance(value, list):
        if len(value) != 2:
            raise Problem(f"restitution must be a number or a range [lo, hi], got {value!r}")
        lo, hi = (number(v, "restitution", nonnegative=True) for v in value)
        if not lo < hi < 1.0:
            raise Problem(f"a restitution range must have 0 <= lo < hi < 1, got {value!r}")
        return lo, hi
    eps = number(value, "restitution", nonnegative=True)
    if not eps < 1.0:
        raise Problem(f"restitution must lie in [0, 1), got {value!r}")
    return eps


def load_case(path: str | Path) -> Case:
    """Reads a reconstruction case (module docstring).

    Args:
        path: the CASE.toml.

    Returns:
        The :class:`Case`.

    Raises:
        ReconstructionCaseError: a problem with the file, naming it.
    """

    def parse(file: Path, document: dict) -> Case:
        check_keys(document, CASE_KEYS, "the case")
        vehicles = document.get("vehicle")
        if not isinstance(vehicles, list) or not 1 <= len(vehicles) <= 2:
            raise Problem("give one or two [[vehicle]] tables")
        tests = [
            resolve_data_path(v["stiffness_test"], file.parent)
            for v in vehicles
            if isinstance(v, dict) and isinstance(v.get("stiffness_test"), str)
        ]
        samples = document.get("samples", SAMPLES)
        if not isinstance(samples, int) or isinstance(samples, bool) or not 100 <= samples <= 1_000_000:
            raise Problem(f"samples must be an integer from 100 to 1000000, got {samples!r}")
        return Case(
            title=str(document.get("title", "")),
            vehicles=tuple(
                _vehicle(v if isinstance(v, dict) else {}, i, file.parent) for i, v in enumerate(vehicles)
            ),
            restitution=_restitution(document.get("restitution")),
            samples=samples,
            inputs=(
                Input(file, "the case file"),
                *(source for test in tests for source in test_inputs(test)),
            ),
        )

    return load_toml(path, ReconstructionCaseError, "case", parse)


def case_from_test(path: str, stiffness_test: str, no_damage_speed: float) -> Case:
    """The case of a test's header: each vehicle's test mass, crush profile and PDOF, every
    vehicle with the stiffness of ``stiffness_test``, no tolerances, ε from (3.154).

    Args:
        path: the test.
        stiffness_test: the barrier test giving A and B.
        no_damage_speed: b0 (m/s).

    Returns:
        The :class:`Case`.

    Raises:
        ReconstructionError: a vehicle without a mass or crush profile, or an unusable
            stiffness test.
    """
    from ..io import read_test
    from ..reconstruct import ReconstructionError, ReconstructionKind
    from ..reconstruct.energy import measured_profile

    test = read_test(path)
    stiffness = stiffness_from_test(Path(stiffness_test), no_damage_speed, where=f"test {test.test_id}")
    vehicles = []
    for vehicle in test.vehicles:
        label = f"test {test.test_id} vehicle {vehicle.number}"
        if vehicle.test_mass_kg is None or vehicle.crush_profile is None:
            what = "test mass" if vehicle.test_mass_kg is None else "crush profile (DPD1–DPD6, LENCNT)"
            raise ReconstructionError(f"{label} has no {what}", ReconstructionKind.PROFILE)
        profile = measured_profile(
            vehicle.crush_profile.depths_m, vehicle.crush_profile.width_m, source=label
        )
        pdof = vehicle.source.get("pdof_deg")
        vehicles.append(
            VehicleEvidence(
                name=label,
                mass=vehicle.test_mass_kg,
                depths=tuple(float(d) for d in profile.depths_m),
                width=profile.width_m,
                stiffness=stiffness,
                pdof=math.radians(float(pdof)) if pdof is not None and abs(float(pdof)) < 90 else 0.0,
                notes=profile.notes,
            )
        )
    if not 1 <= len(vehicles) <= 2:
        raise ReconstructionError(
            f"test {test.test_id} has {len(vehicles)} vehicles; a reconstruction takes one or two",
            ReconstructionKind.PROFILE,
        )
    return Case(
        title=f"test {test.test_id}: {test.title}",
        vehicles=tuple(vehicles),
        inputs=(*test_inputs(path), *test_inputs(stiffness_test)),
    )


# --------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class Result:
    """A reconstructed case: outputs, their delta-method σ and shares, the Monte Carlo samples."""

    case: Case
    outputs: dict[str, np.ndarray]
    sigma: dict[str, np.ndarray]
    contributions: dict[str, dict[str, np.ndarray]]
    samples: dict[str, np.ndarray]


def evaluate(case: Case) -> Result:
    """Reconstructs ``case`` with its uncertainties (``reconstruct.evidence``).

    Args:
        case: the :class:`Case`.

    Returns:
        The :class:`Result`.

    Raises:
        ReconstructionError: outputs the evidence cannot give (``evidence.check_outputs``).
    """
    import jax.numpy as jnp

    from ..reconstruct.evidence import (
        Evidence,
        Tolerances,
        check_outputs,
        delta_method,
        evaluated,
        monte_carlo,
    )

    width = max(len(v.depths) for v in case.vehicles)
    depths = np.full((len(case.vehicles), width), np.nan)
    for i, vehicle in enumerate(case.vehicles):
        depths[i, : len(vehicle.depths)] = vehicle.depths

    def per_vehicle(attribute: str) -> Any:
        return jnp.asarray([_field(v, attribute) for v in case.vehicles])

    restitution, spread = case.restitution, None
    if isinstance(restitution, tuple):
        spread, restitution = restitution, 0.5 * (restitution[0] + restitution[1])
    evidence = Evidence(
        mass=per_vehicle("mass"),
        depths=jnp.asarray(depths),
        width=per_vehicle("width"),
        A=per_vehicle("stiffness.A"),
        B=per_vehicle("stiffness.B"),
        b0=per_vehicle("stiffness.b0"),
        b1=per_vehicle("stiffness.b1"),
        pdof=per_vehicle("pdof"),
        restitution=jnp.asarray(math.nan if restitution is None else restitution),
    )
    sigma = Evidence(
        mass=per_vehicle("sigma_mass"),
        depths=jnp.asarray(np.where(np.isfinite(depths), [[v.sigma_depth] for v in case.vehicles], 0.0)),
        width=per_vehicle("sigma_width"),
        A=per_vehicle("stiffness.sigma_A"),
        B=per_vehicle("stiffness.sigma_B"),
        b0=per_vehicle("stiffness.sigma_b0"),
        b1=per_vehicle("stiffness.sigma_b1"),
        pdof=per_vehicle("sigma_pdof"),
        restitution=jnp.asarray(0.0),
    )
    tolerances = Tolerances(sigma, spread)
    outputs = {key: np.asarray(value) for key, value in evaluated(evidence).items()}
    check_outputs(outputs, evidence, source=case.title or "the case")
    uncertainty = delta_method(evidence, tolerances)
    drawn = {
        key: np.asarray(value)
        for key, value in monte_carlo(evidence, tolerances, samples=case.samples).items()
    }
    return Result(case, outputs, uncertainty.sigma, uncertainty.contributions, drawn)


def _field(vehicle: VehicleEvidence, path: str) -> float:
    value: Any = vehicle
    for part in path.split("."):
        value = getattr(value, part)
    return float(value)


def _interval(values: np.ndarray) -> list[float | None]:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return [None, None]
    return [float(x) for x in np.percentile(finite, INTERVAL)]


def ranked_inputs(result: Result, output: str) -> list[tuple[str, float]]:
    """The inputs by their share of a scalar output's σ (largest first), labelled by vehicle.

    Args:
        result: the :class:`Result`.
        output: a scalar output's key (``impact_speed``, ``closing_speed``).

    Returns:
        (label, share in the output's SI unit) pairs, the zero shares left out.
    """
    shares = []
    for name, share in result.contributions[output].items():
        share = np.asarray(share)
        if name == "restitution":
            shares.append((INPUT_LABELS[name], float(share)))
            continue
        for vehicle, value in zip(result.case.vehicles, share):
            shares.append((f"{vehicle.name}: {INPUT_LABELS[name]}", float(value)))
    return sorted(((label, value) for label, value in shares if value > 0), key=lambda item: -item[1])


def _speed_key(result: Result) -> str:
    return "impact_speed" if len(result.case.vehicles) == 1 else "closing_speed"


def document(result: Result) -> dict[str, Any]:
    """The JSON document (km/h and J at the edge, with units in the keys).

    Args:
        result: the :class:`Result`.

    Returns:
        The document.
    """
    case, out, sigma, drawn = result.case, result.outputs, result.sigma, result.samples
    single = len(case.vehicles) == 1

    def kmh(value: Any) -> float | None:
        value = float(value)
        return to_kmh(value) if math.isfinite(value) else None

    vehicles = []
    for i, vehicle in enumerate(case.vehicles):
        stiffness = vehicle.stiffness
        vehicles.append(
            {
                "name": vehicle.name,
                "mass_kg": vehicle.mass,
                "crush_m": list(vehicle.depths),
                "crush_width_m": vehicle.width,
                "pdof_deg": math.degrees(vehicle.pdof),
                "crush_energy_J": float(out["crush_energy"][i]),
                "crush_energy_sigma_J": float(sigma["crush_energy"][i]),
                "ees_kmh": kmh(out["ees"][i]),
                "ees_sigma_kmh": kmh(sigma["ees"][i]),
                "delta_v_kmh": kmh(out["delta_v"][i]),
                "delta_v_sigma_kmh": kmh(sigma["delta_v"][i]),
                "delta_v_interval_kmh": [
                    None if x is None else to_kmh(x) for x in _interval(drawn["delta_v"][:, i])
                ],
                "delta_v_axial_kmh": kmh(out["delta_v_axial"][i]),
                "stiffness": {
                    "source": stiffness.source,
                    "A_N_per_m": None if math.isnan(stiffness.A) else stiffness.A,
                    "B_N_per_m2": None if math.isnan(stiffness.B) else stiffness.B,
                    "b0_kmh": None if math.isnan(stiffness.b0) else to_kmh(stiffness.b0),
                    "b1_per_s": None if math.isnan(stiffness.b1) else stiffness.b1,
                },
                "notes": list(vehicle.notes),
            }
        )
    speed = _speed_key(result)
    interval = [None if x is None else to_kmh(x) for x in _interval(drawn[speed])]
    restitution_source = (
        "correlation (3.154)"
        if case.restitution is None
        else "range, uniform"
        if isinstance(case.restitution, tuple)
        else "given"
    )
    return {
        "method": "crush energy (3.16) → EES → "
        + (
            "ETS = EES/√(1 − ε²) (3.34)"
            if single
            else "closing speed and ΔV through m_c and ε (3.17, 3.23, 3.28)"
        ),
        "title": case.title,
        "vehicles": vehicles,
        "restitution": float(out["restitution"]),
        "restitution_source": restitution_source,
        "impact_speed_kmh": kmh(out["impact_speed"]) if single else None,
        "impact_speed_sigma_kmh": kmh(sigma["impact_speed"]) if single else None,
        "impact_speed_interval_kmh": interval if single else None,
        "closing_speed_kmh": None if single else kmh(out["closing_speed"]),
        "closing_speed_sigma_kmh": None if single else kmh(sigma["closing_speed"]),
        "closing_speed_interval_kmh": None if single else interval,
        "monte_carlo": {"samples": case.samples, "interval_percent": list(INTERVAL)},
        "contributions_kmh": [
            {"input": label, "share_kmh": to_kmh(share)} for label, share in ranked_inputs(result, speed)
        ],
    }


def report(result: Result) -> str:
    """The text report.

    Args:
        result: the :class:`Result`.

    Returns:
        Several lines.
    """
    doc = document(result)
    single = len(result.case.vehicles) == 1
    lines = [
        f"Reconstruction: {doc['title']}" if doc["title"] else "Reconstruction",
        f"  method: {doc['method']}",
    ]
    for vehicle in doc["vehicles"]:
        lines.append(
            f"{vehicle['name']}: {vehicle['mass_kg']:g} kg, crush energy "
            f"{vehicle['crush_energy_J'] / 1e3:.1f} ± {vehicle['crush_energy_sigma_J'] / 1e3:.1f} kJ, "
            f"EES {vehicle['ees_kmh']:.1f} ± {vehicle['ees_sigma_kmh']:.1f} km/h, "
            f"ΔV {vehicle['delta_v_kmh']:.1f} ± {vehicle['delta_v_sigma_kmh']:.1f} km/h"
        )
        lines.append(f"  stiffness: {vehicle['stiffness']['source']}")
        lines += [f"  note: {note}" for note in vehicle["notes"]]
    name = "impact speed" if single else "closing speed"
    key = "impact_speed" if single else "closing_speed"
    lo, hi = doc[f"{key}_interval_kmh"]
    lines.append(
        f"{name} {doc[f'{key}_kmh']:.1f} ± {doc[f'{key}_sigma_kmh']:.1f} km/h (delta method), "
        f"95 % interval {lo:.1f}–{hi:.1f} km/h ({doc['monte_carlo']['samples']} Monte Carlo draws); "
        f"restitution {doc['restitution']:.3f} ({doc['restitution_source']})"
    )
    if doc["contributions_kmh"]:
        lines.append("  inputs by their share of its σ [km/h]:")
        lines += [f"    {row['input']:<32} {row['share_kmh']:.2f}" for row in doc["contributions_kmh"]]
    return "\n".join(lines)


def plot(result: Result) -> Figure:
    """Each vehicle's crush profile, and the tornado chart of the speed's σ by input.

    Args:
        result: the :class:`Result`.

    Returns:
        The figure.
    """
    from matplotlib.figure import Figure

    figure = Figure(figsize=(11, 4.5), layout="constrained")
    profile, tornado = figure.subplots(1, 2)
    for vehicle in result.case.vehicles:
        across = np.linspace(0.0, vehicle.width, len(vehicle.depths))
        profile.plot(across * 1e3, np.asarray(vehicle.depths) * 1e3, marker="o", label=vehicle.name)
    profile.invert_yaxis()
    profile.set(xlabel="across the crushed width [mm]", ylabel="residual crush [mm]", title="crush profiles")
    profile.legend()
    speed = _speed_key(result)
    rows = ranked_inputs(result, speed)[::-1]
    tornado.barh([label for label, _ in rows], [to_kmh(share) for _, share in rows], color="tab:orange")
    tornado.set(
        xlabel=f"share of the {speed.replace('_', ' ')}'s σ [km/h]",
        title=f"{speed.replace('_', ' ')} {to_kmh(float(result.outputs[speed])):.1f} "
        f"± {to_kmh(float(result.sigma[speed])):.1f} km/h",
    )
    return figure


def run_reconstruct(args: argparse.Namespace) -> int:
    """The ``jaxcrash reconstruct`` command.

    Args:
        args: the parsed command line (``path``, ``stiffness_test``, ``b0_kmh``, ``json``, ``plot``).

    Returns:
        The exit status (0).
    """
    from .inputs import UsageError

    plot_output = optional(args.plot, "--plot", ".png")
    is_case = str(args.path).lower().endswith(".toml")
    if is_case and (args.stiffness_test or args.restitution is not None):
        raise UsageError("--stiffness-test and --restitution are for a test's header; a case names its own")
    if not is_case and not args.stiffness_test:
        raise UsageError(
            "jaxcrash reconstruct TEST_PATH needs --stiffness-test OTHER_TEST (or give a CASE.toml)"
        )
    first = [Input(Path(args.path), "the case file")] if is_case else test_inputs(args.path)
    check_outputs(given(plot_output), protected(*first))
    if is_case:
        case = load_case(args.path)
    else:
        if args.restitution is not None and not 0.0 <= args.restitution < 1.0:
            raise UsageError(f"--restitution {args.restitution:g}: a restitution lies in [0, 1)")
        case = replace(
            case_from_test(args.path, args.stiffness_test, from_kmh(args.b0_kmh)),
            restitution=args.restitution,
        )
    check_outputs(given(plot_output), protected(*case.inputs))
    result = evaluate(case)
    show(json_text(document(result)) if args.json else report(result))
    if plot_output is not None:
        write_all([(plot_output, lambda: png(plot(result)))], sys.stderr if args.json else sys.stdout)
    return 0
