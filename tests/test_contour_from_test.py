"""Contour layer: a contour vehicle from an NHTSA test header (jaxcrash.contour.from_test), on
real test 10146 (2018 Camry). The expected values are parsed here straight from the EV5 text,
positionally (NHTSA Test Reference Guide v5 VEHICLE record), not through jaxcrash.io."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from data_root import nhtsa_test_dir

from jaxcrash.contour import ContourError
from jaxcrash.contour import from_test as from_test_module
from jaxcrash.contour.from_test import vehicle_from_test
from jaxcrash.contour.vehicle import WHEEL
from jaxcrash.io import read_ev5

# 0-based positions in the VEHICLE record (README of the data: VEHNO, MAKE, …, VEHTWT is the 11th)
VEHTWT, WHLBAS, VEHLEN, VEHWID, VEHCG = 10, 12, 13, 14, 15


@pytest.fixture(scope="module")
def folder() -> Path:
    return nhtsa_test_dir(10146)


@pytest.fixture(scope="module")
def header(folder) -> dict:
    """The first VEHICLE record of v10146.EV5, in SI, parsed independently of jaxcrash.io."""
    lines = (folder / "v10146.EV5").read_text(encoding="latin-1").splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "----- VEHICLE -----")
    fields = lines[start + 1].split("|")
    assert fields[0] == "1" and len(fields) >= 80
    mm = lambda i: float(fields[i]) / 1000.0
    return {
        "mass_kg": float(fields[VEHTWT]),
        "wheelbase_m": mm(WHLBAS),
        "length_m": mm(VEHLEN),
        "width_m": mm(VEHWID),
        "cg_behind_front_axle_m": mm(VEHCG),
    }


@pytest.fixture(scope="module")
def camry(folder):
    return read_ev5(folder)


@pytest.fixture(scope="module")
def built(camry):
    return vehicle_from_test(camry)


def extent(vehicle) -> np.ndarray:
    nodes = np.asarray(vehicle.nodes)
    return nodes.max(axis=0) - nodes.min(axis=0)


def test_header_values_are_the_camry(header):
    # guards the independent parse itself against the data README's figures
    assert header["mass_kg"] == 1719.0
    assert (header["length_m"], header["width_m"], header["wheelbase_m"]) == pytest.approx(
        (4.896, 1.837, 2.825)
    )


def test_dimensions_and_mass_equal_the_header(built, header):
    vehicle, info = built
    assert info["length_m"] == pytest.approx(header["length_m"], abs=1e-12)
    assert info["width_m"] == pytest.approx(header["width_m"], abs=1e-12)
    assert info["mass_kg"] == header["mass_kg"]
    assert float(vehicle.mass) == header["mass_kg"]
    assert info["wheelbase_m"] == pytest.approx(header["wheelbase_m"], abs=1e-12)
    assert info["cg_behind_front_axle_m"] == pytest.approx(header["cg_behind_front_axle_m"], abs=1e-12)
    assert info["test"] == "v10146.EV5" and info["test_id"] == 10146 and info["vehicle_number"] == 1
    src = info["source"]
    assert (src["length_m"], src["width_m"], src["mass_kg"]) == (
        "header VEHLEN",
        "header VEHWID",
        "header VEHTWT",
    )
    assert src["wheelbase_m"] == "header WHLBAS" and src["cg_behind_front_axle_m"] == "header VEHCG"
    assert info["track_m"] is None  # EV5 has no track width
    L, W, m = header["length_m"], header["width_m"], header["mass_kg"]
    assert info["yaw_inertia_kgm2"] == pytest.approx(m * (L**2 + W**2) / 12.0, rel=1e-12)


def test_contour_extent_is_length_by_width(built, header):
    vehicle, info = built
    assert vehicle.n_nodes == 50 and info["n_nodes"] == 50
    np.testing.assert_allclose(extent(vehicle), [header["length_m"], header["width_m"]], atol=1e-12)


def test_axles_from_overhang_and_wheelbase(built, header):
    vehicle, info = built
    L, wb = header["length_m"], header["wheelbase_m"]
    overhang = 0.5 * (L - wb)  # no overhang in the exposed header: the documented assumption
    assert info["front_overhang_m"] == pytest.approx(overhang, abs=1e-12)
    assert info["source"]["front_overhang_m"].startswith("assumed")
    assert info["axles_m"] == pytest.approx((overhang, overhang + wb), abs=1e-12)
    # the CG: VEHCG is behind the front axle
    cg = overhang + header["cg_behind_front_axle_m"]
    assert info["cg_from_front_m"] == pytest.approx(cg, abs=1e-12)
    nodes, classes = np.asarray(vehicle.nodes), np.asarray(vehicle.node_class)
    assert nodes[:, 0].max() == pytest.approx(cg, abs=1e-12)  # the front lies cg ahead of the CG
    # wheel nodes sit at the axles, two per side per axle here, mirror-symmetric
    axle_x = cg - np.array(info["axles_m"])
    wheel_x = nodes[classes == WHEEL, 0]
    assert wheel_x.size > 0
    assert np.all(np.min(np.abs(wheel_x[:, None] - axle_x[None]), axis=1) <= 0.33)
    assert np.any(np.abs(wheel_x - axle_x[0]) <= 0.33) and np.any(np.abs(wheel_x - axle_x[1]) <= 0.33)


def test_overrides_replace_header_values(camry, header):
    vehicle, info = vehicle_from_test(
        camry, length_m=5.0, width_m=1.9, mass_kg=1500.0, front_overhang_m=0.95, n_nodes=40, corner_radius=0.2
    )
    assert float(vehicle.mass) == 1500.0 and vehicle.n_nodes == 40
    np.testing.assert_allclose(extent(vehicle), [5.0, 1.9], atol=1e-12)
    assert info["axles_m"] == pytest.approx((0.95, 0.95 + header["wheelbase_m"]), abs=1e-12)
    assert info["cg_from_front_m"] == pytest.approx(0.95 + header["cg_behind_front_axle_m"], abs=1e-12)
    assert info["corner_radius_m"] == 0.2
    assert {info["source"][k] for k in ("length_m", "width_m", "mass_kg", "front_overhang_m")} == {"override"}
    assert info["source"]["wheelbase_m"] == "header WHLBAS"


def test_cg_rule(camry, header):
    L, wb = header["length_m"], header["wheelbase_m"]
    overhang = 0.5 * (L - wb)
    # no VEHCG: the wheelbase midpoint
    _, info = vehicle_from_test(camry, cg_behind_front_axle_m=None)
    assert info["cg_from_front_m"] == pytest.approx(overhang + 0.5 * wb, abs=1e-12)
    assert "midpoint" in info["source"]["cg_from_front_m"]
    # no wheelbase either: half the length, and no axles
    vehicle, info = vehicle_from_test(camry, cg_behind_front_axle_m=None, wheelbase_m=None)
    assert info["cg_from_front_m"] == pytest.approx(0.5 * L, abs=1e-12) and info["axles_m"] is None
    assert not np.any(np.asarray(vehicle.node_class) == WHEEL)
    # the CG given directly
    vehicle, info = vehicle_from_test(camry, cg_from_front_m=2.0)
    assert float(np.asarray(vehicle.nodes)[:, 0].max()) == pytest.approx(2.0, abs=1e-12)
    assert info["cg_behind_front_axle_m"] == pytest.approx(2.0 - overhang, abs=1e-12)


@pytest.mark.parametrize(
    "attr, key, code",
    [
        ("length_m", "length_m", "VEHLEN"),
        ("width_m", "width_m", "VEHWID"),
        ("test_mass_kg", "mass_kg", "VEHTWT"),
    ],
)
def test_missing_field_names_file_and_field(camry, attr, key, code):
    record = dataclasses.replace(camry.vehicles[0], **{attr: None})
    stripped = dataclasses.replace(camry, vehicles=(record,))
    with pytest.raises(ContourError) as err:
        vehicle_from_test(stripped)
    message = str(err.value)
    assert "\n" not in message
    assert "v10146.EV5" in message and code in message and attr in message and f"{key}=" in message
    # an override supplies it
    value = {"length_m": 4.9, "width_m": 1.8, "mass_kg": 1700.0}[key]
    _, info = vehicle_from_test(stripped, **{key: value})
    assert info[key] == value and info["source"][key] == "override"


def test_bad_input(camry):
    with pytest.raises(ContourError, match=r"v10146\.EV5: no vehicle 2 .*vehicles: 1"):
        vehicle_from_test(camry, vehicle=2)
    with pytest.raises(ContourError, match="mass"):
        vehicle_from_test(camry, mass_kg=None)
    with pytest.raises(ContourError, match="wheelbase_m"):
        vehicle_from_test(camry, wheelbase_m=6.0)
    with pytest.raises(ContourError, match="exceeds the length"):
        vehicle_from_test(camry, front_overhang_m=2.5)
    with pytest.raises(TypeError, match="length"):
        vehicle_from_test(camry, lenght_m=4.0)


def test_path_and_layering(folder, built):
    _, info = vehicle_from_test(folder)
    assert {k: v for k, v in info.items() if k != "yaw_inertia_kgm2"} == {
        k: v for k, v in built[1].items() if k != "yaw_inertia_kgm2"
    }
    assert from_test_module.__doc__.startswith("Contour layer: ")
    io_dir = Path(from_test_module.__file__).resolve().parents[1] / "io"
    assert not any("contour" in p.read_text() for p in io_dir.glob("*.py"))
