"""The NHTSA EV5 reader (jaxcrash.io): real test 10146, generated folders, malformed input."""

from __future__ import annotations

import math
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from data_root import nhtsa_test_dir
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jaxcrash.io import DataError, read_ev5
from jaxcrash.io import Test as EV5Test

G = 9.80665
KMH = 1.0 / 3.6


# --------------------------------------------------------------------------- real data: 10146


@pytest.fixture(scope="module")
def folder() -> Path:
    return nhtsa_test_dir(10146)


@pytest.fixture(scope="module")
def camry(folder) -> EV5Test:
    return read_ev5(folder)


def test_header_10146(camry):
    assert camry.test_id == 10146
    assert camry.title == "NCAP - 2018 TOYOTA CAMRY LE 4-DOOR SEDAN"
    assert camry.date.isoformat() == "2017-10-03"
    src = camry.source
    assert (src["test_type"], src["configuration"]) == ("NCA", "VTB")
    assert camry.closing_speed_mps == pytest.approx(57.09 / 3.6)
    assert camry.impact_angle_deg == 0 and src["offset_m"] == 0
    assert src["total_curves"] == 634 and len(camry.channels) == 634
    (veh,) = camry.vehicles
    assert veh.number == 1 and veh.source["year"] == 2018 and veh.source["vin"] == "JTNB11HK8J3028996"
    assert veh.test_mass_kg == 1719 and veh.source["curb_mass_kg"] == 1514
    assert veh.speed_mps == pytest.approx(57.09 / 3.6)
    assert (veh.wheelbase_m, veh.length_m, veh.width_m) == pytest.approx((2.825, 4.896, 1.837))
    assert veh.source["crush_distance_m"] == pytest.approx(0.518)
    assert src["barrier"].rigidity == "R" and src["barrier"].shape == "LCB"
    assert len(src["occupants"]) == 2 and len(src["restraints"]) == 6
    rates = {ch.sample_rate_hz for ch in camry.channels}
    assert all(r == pytest.approx(10_000.0) for r in rates)
    assert sum(ch.file is not None for ch in camry.channels) == 183
    assert [ch.curve for ch in camry.channels if not ch.installed] == [45, 46, 91, 92]


def test_curve_93(camry):
    tr = camry.trace(93)
    assert tr.time_s.shape == tr.values.shape == (3500,)
    assert tr.time_s[0] == pytest.approx(-0.05) and tr.time_s[-1] == pytest.approx(0.2999)
    assert np.allclose(np.diff(tr.time_s), 1e-4, atol=1e-9)
    assert (tr.quantity, tr.unit, tr.original_unit) == ("acceleration", "m/s^2", "G'S")
    assert tr.values[0] == pytest.approx(0.114681 * G)  # first row of v10146.093, in g
    assert tr.sample_rate_hz == pytest.approx(1e4)
    assert (tr.test_id, tr.vehicle_number, tr.channel) == (10146, 1, 93)
    assert tr.vehicle_mass_kg == 1719 and tr.impact_speed_mps == pytest.approx(57.09 / 3.6)
    assert tr.initial_velocity_mps == pytest.approx(57.09 / 3.6)
    assert (tr.location, tr.attachment, tr.axis) == ("NA", "FLLR", "XG")
    assert tr.name == "LEFT REAR SEAT CROSSMEMBER X" and tr.valid_until_s is None
    assert camry.channel(93).source["chstat"] == "P" and camry.channel(99).source["chstat"] == "R"


def test_curve_96_shortened(camry):
    ch = camry.channel(96)
    assert ch.status == "CF" and ch.flagged and ch.valid_until_s == pytest.approx(0.067)
    tr = camry.trace(96)
    assert len(tr.time_s) == 1170
    assert tr.time_s[-1] == pytest.approx(0.0669)
    assert tr.valid_until_s == pytest.approx(0.067)
    assert tr.valid_mask.all()


def test_barrier_load_cell_in_newtons(camry):
    tr = camry.trace(107)
    assert tr.vehicle_number == 0 and tr.vehicle_mass_kg is None
    assert (tr.quantity, tr.unit, tr.original_unit) == ("force", "N", "NWT")
    assert tr.sensor_type == "LC" and tr.attachment == "LC1101" and tr.axis == "XG"
    assert tr.values[0] == pytest.approx(35.265301)
    # "No valid data" (no time) on a barrier cell: loads, but nothing in it is valid
    dead = camry.trace(347)
    assert dead.valid_until_s == -math.inf and not dead.valid_mask.any()
    assert not camry.channel(347).has_valid_data


def test_not_installed_and_absent_curves(camry):
    with pytest.raises(DataError, match=r"v10146\.EV5:\d+: curve 91 .*not installed"):
        camry.trace(91)
    with pytest.raises(DataError, match=r"v10146\.EV5:21: curve 1 .*absent"):
        camry.trace(1)
    with pytest.raises(DataError, match="curve 9999 is not listed"):
        camry.trace(9999)


def test_folder_header_and_zip_agree(folder, camry, tmp_path):
    by_header = read_ev5(folder / "v10146.EV5")
    curves = (93, 94, 96, 107)
    archive = tmp_path / "v10146.zip"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in ["v10146.EV5"] + [f"v10146.{c:03d}" for c in curves]:
            zf.write(folder / name, f"v10146/{name}")
    by_zip = read_ev5(archive)
    assert by_header == camry == by_zip  # file locations are not compared
    assert sum(ch.file is not None for ch in by_zip.channels) == len(curves)
    for c in curves:
        assert camry.trace(c) == by_header.trace(c) == by_zip.trace(c)
    with pytest.raises(DataError, match=r"curve 95 .*absent"):
        by_zip.trace(95)  # only a few channel files went into the zip
    assert not list(tmp_path.glob("**/*.093"))  # nothing was extracted


def _moving_average(x, n):
    return np.convolve(x, np.ones(n) / n, mode="same")


def test_barrier_force_matches_mass_times_acceleration(camry):
    """Sanity: peak of ΣFx over the barrier ≈ m · peak of the mean of curves 93/94 (10 %)."""
    cells = camry.select(vehicle=0, sensor_type="LC", axis="XG", original_unit="NWT")
    assert len(cells) == 176
    cells = [ch for ch in cells if ch.has_valid_data]  # two cells: "No valid data"
    force = sum(camry.trace(ch.curve).values for ch in cells)
    accel = 0.5 * (camry.trace(93).values + camry.trace(94).values)
    n = 101  # 10 ms moving average
    peak_force = -_moving_average(force, n).min()
    peak_ma = -camry.vehicles[0].test_mass_kg * _moving_average(accel, n).min()
    assert 500e3 < peak_force < 800e3
    assert peak_force == pytest.approx(peak_ma, rel=0.10)


# --------------------------------------------------------------------------- generated folders


RATES = {10_000.0: 100, 12_500.0: 80, 20_000.0: 50}  # Hz → DELT µs


def _record(n, values, trailing=False):
    out = [str(v) for v in values] + [""] * (n - len(values))
    return "|".join(out) + ("|" if trailing else "")


def make_spec(n_vehicles=1, rate=10_000.0, nfp=-50, n=40, barrier=True, seed=0):
    rng = np.random.default_rng(seed)
    vehicles = []
    for k in range(1, n_vehicles + 1):
        speed = 0.0 if k == 2 else round(float(rng.uniform(20, 65)), 2)
        vehicles.append(
            dict(
                number=k,
                mass=int(rng.integers(900, 2500)),
                speed_kmh=speed,
                wheelbase=int(rng.integers(2300, 3200)),
            )
        )
    channels = []
    curve = 1
    for v in vehicles:
        channels.append(
            dict(
                veh=v["number"],
                curve=curve,
                sentyp="AC",
                att="FLLR",
                axis="XG",
                unit="G'S",
                inivel=v["speed_kmh"],
                name=f"VEHICLE {v['number']} X",
            )
        )
        curve += 1
    if barrier:
        channels.append(
            dict(
                veh=0,
                curve=curve,
                sentyp="LC",
                att="LC0101",
                axis="XG",
                unit="NWT",
                inivel=0.0,
                name="BARRIER A-01 Fx",
            )
        )
        curve += 1
    channels.append(
        dict(
            veh=1,
            curve=curve,
            sentyp="DS",
            att="STWL",
            axis="XL",
            unit="MM",
            inivel=0.0,
            name="STEERING COLUMN DISPLACEMENT",
        )
    )
    for ch in channels:
        ch["values"] = [float(x) for x in rng.normal(0, 30, n)]
    return dict(
        vehicles=vehicles,
        channels=channels,
        rate=rate,
        delt=RATES[rate],
        nfp=nfp,
        nlp=nfp + n - 1,
        barrier=barrier,
        test=12345,
    )


def write_ev5(folder: Path, spec, *, crlf=False, trailing=False, blank_lines=False):
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"v{spec['test']}"
    cfg = "VTB" if spec["barrier"] else "VTV"
    lines = [
        f"# Source: NHTSA Vehicle Database - Test Number: {spec['test']}",
        "# Date: <1/1/2020>",
        "----- EV5 -----",
        "----- TEST -----",
        _record(
            20,
            [
                "V5",
                "GENERATED",
                "OBJ",
                "05/MAR/2019",
                "LAB",
                "C1",
                "R1",
                "NCA",
                cfg,
                "CON",
                "DRY",
                "20",
                "OTH",
                "OTH",
                spec["vehicles"][0]["speed_kmh"],
                spec.get("impang", 0),
                0,
                0,
                len(spec["channels"]),
                "GEN",
            ],
            trailing,
        ),
    ]
    lines.append("----- VEHICLE -----")
    for v in spec["vehicles"]:
        f = [""] * 81
        f[0], f[1], f[2], f[3], f[10], f[11] = v["number"], "16", "03", 2018, v["mass"], v["mass"] - 150
        f[12], f[13], f[14], f[41], f[56] = v["wheelbase"], 4800, 1800, v["speed_kmh"], 500
        if "crush_mm" in v:  # DPD1..DPD6 (blank where None), VDI, LENCNT, DAMDST
            f[47:53] = ["" if d is None else d for d in v["crush_mm"]] + [""] * (6 - len(v["crush_mm"]))
            f[53], f[54], f[55] = v.get("vdi", ""), v["crush_width_mm"], v.get("damage_offset_mm", 0)
        lines.append("|".join(str(x) for x in f))
    if spec["barrier"]:
        lines += ["----- BARRIER -----", "R|LCB|0|0|RIGID BARRIER"]
    lines += ["----- OCCUPANT -----", "----- RESTRAINT -----", "----- INSTRUMENTATION -----"]
    for ch in spec["channels"]:
        lines.append(
            _record(
                20,
                [
                    ch["veh"],
                    ch["curve"],
                    ch["sentyp"],
                    "NA",
                    ch["att"],
                    ch["axis"],
                    "SEC",
                    ch["unit"],
                    3000,
                    "MFG",
                    "01/JAN/2019",
                    100,
                    1,
                    ch["inivel"],
                    spec["nfp"],
                    spec["nlp"],
                    spec["delt"],
                    ch.get("dastat", "AM"),
                    "P",
                    ch["name"],
                ],
                trailing,
            )
        )
        if blank_lines:
            lines.append("")
    lines.append("----- END -----")
    nl = "\r\n" if crlf else "\n"
    (folder / f"{stem}.EV5").write_bytes(nl.join(lines).encode() + nl.encode())
    dt = spec["delt"] * 1e-6
    for ch in spec["channels"]:
        rows = [f"{(spec['nfp'] + k) * dt:.6f}\t{y!r}" for k, y in enumerate(ch["values"])]
        (folder / f"{stem}.{ch['curve']:03d}").write_text("\n".join(rows) + "\n")
    return folder / f"{stem}.EV5"


FACTORS = {"G'S": G, "NWT": 1.0, "MM": 1e-3}

specs = st.builds(
    make_spec,
    n_vehicles=st.integers(1, 2),
    rate=st.sampled_from(sorted(RATES)),
    nfp=st.integers(-300, 10),
    n=st.integers(2, 60),
    barrier=st.booleans(),
    seed=st.integers(0, 2**31 - 1),
)
FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(spec=specs, crlf=st.booleans(), trailing=st.booleans(), blank=st.booleans())
def test_generated_round_trip(spec, crlf, trailing, blank):
    with tempfile.TemporaryDirectory() as tmp:
        header = write_ev5(Path(tmp) / "gen", spec, crlf=crlf, trailing=trailing, blank_lines=blank)
        test = read_ev5(header.parent)
        assert test == read_ev5(header)
        assert test.test_id == spec["test"]
        assert len(test.vehicles) == len(spec["vehicles"])
        assert (test.source["barrier"] is not None) == spec["barrier"]
        for v, sv in zip(test.vehicles, spec["vehicles"]):
            assert v.test_mass_kg == sv["mass"]
            assert v.speed_mps == pytest.approx(sv["speed_kmh"] * KMH)
            assert v.wheelbase_m == pytest.approx(sv["wheelbase"] / 1000)
        for sc in spec["channels"]:
            tr = test.trace(sc["curve"])
            n = spec["nlp"] - spec["nfp"] + 1
            assert tr.time_s.shape == (n,) and tr.sample_rate_hz == pytest.approx(spec["rate"])
            assert tr.time_s[0] == pytest.approx(spec["nfp"] * spec["delt"] * 1e-6, abs=1e-9)
            assert np.array_equal(tr.values, np.array(sc["values"]) * FACTORS[sc["unit"]])
            assert tr.initial_velocity_mps == pytest.approx(sc["inivel"] * KMH)
        if len(spec["vehicles"]) == 2:
            assert test.vehicles[1].speed_mps == 0.0


def _corrupt(kind, folder: Path, spec) -> str:
    """Break a generated folder; returns the file name the error must name."""
    stem = f"v{spec['test']}"
    header = folder / f"{stem}.EV5"
    ch = spec["channels"][0]
    chan = folder / f"{stem}.{ch['curve']:03d}"
    if kind == "truncated":
        text = header.read_text().split("----- END -----")[0]
        header.write_text(text)
        return header.name
    if kind == "missing_file":
        chan.unlink()
        return header.name
    rows = chan.read_text().splitlines()
    if kind == "nan":
        t, _ = rows[-1].split("\t")
        rows[-1] = f"{t}\tnan"
    elif kind == "non_monotonic":
        rows[0], rows[1] = rows[1], rows[0]
    elif kind == "unknown_unit":
        header.write_text(header.read_text().replace("|G'S|", "|FURLONG|"))
        return header.name
    elif kind == "columns":
        rows[1] += "\t1.0"
    elif kind == "non_numeric":
        rows[0] = rows[0].split("\t")[0] + "\tabc"
    elif kind == "short":
        rows = rows[:-1]
    elif kind == "irregular":
        t, y = rows[-1].split("\t")
        rows[-1] = f"{float(t) + 0.5 * spec['delt'] * 1e-6:.7f}\t{y}"
    elif kind == "empty":
        rows = []
    chan.write_text("\n".join(rows) + ("\n" if rows else ""))
    return chan.name


KINDS = [
    "truncated",
    "missing_file",
    "nan",
    "non_monotonic",
    "unknown_unit",
    "columns",
    "non_numeric",
    "short",
    "irregular",
    "empty",
]
MESSAGES = {
    "truncated": "no ----- END ----- marker",
    "missing_file": "absent",
    "nan": "NaN",
    "non_monotonic": "not increasing",
    "unknown_unit": "unknown unit YUNITS='FURLONG'",
    "columns": "3 columns",
    "non_numeric": "non-numeric",
    "short": "rows, expected",
    "irregular": "irregular time",
    "empty": "empty",
}


@pytest.mark.parametrize("kind", KINDS)
@settings(max_examples=8, deadline=None)
@given(
    spec=st.builds(
        make_spec,
        n_vehicles=st.integers(1, 2),
        rate=st.sampled_from(sorted(RATES)),
        nfp=st.integers(-300, 10),
        n=st.integers(3, 40),
        barrier=st.booleans(),
        seed=st.integers(0, 99),
    )
)
def test_malformed_raises_data_error(kind, spec):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "gen"
        write_ev5(folder, spec)
        name = _corrupt(kind, folder, spec)
        with pytest.raises(DataError) as info:
            read_ev5(folder).trace(spec["channels"][0]["curve"])
        msg = str(info.value)
        assert msg.startswith(name + ":") and "\n" not in msg
        assert MESSAGES[kind] in msg


def test_two_vehicles_struck_at_rest_no_barrier(tmp_path):
    spec = make_spec(n_vehicles=2, rate=12_500.0, nfp=-100, barrier=False)
    write_ev5(tmp_path / "gen", spec, crlf=True, trailing=True, blank_lines=True)
    test = read_ev5(tmp_path / "gen")
    assert test.source["barrier"] is None and test.source["configuration"] == "VTV"
    bullet, struck = test.vehicles
    assert struck.number == 2 and struck.speed_mps == 0.0
    tr = test.trace(2)
    assert tr.vehicle_number == 2 and tr.initial_velocity_mps == 0.0
    assert tr.vehicle_mass_kg == struck.test_mass_kg and tr.sample_rate_hz == pytest.approx(12_500)
    assert tr.time_s[0] == pytest.approx(-100 * 80e-6)


def test_shortened_flagged_record_loads(tmp_path):
    spec = make_spec(n=30)
    spec["channels"][0]["dastat"] = "CF"
    spec["channels"][0]["name"] += ": No valid data after 1 ms"
    spec["channels"][0]["values"] = spec["channels"][0]["values"][:20]  # file shortened
    write_ev5(tmp_path / "gen", spec)
    test = read_ev5(tmp_path / "gen")
    tr = test.trace(1)
    assert len(tr.values) == 20 and tr.valid_until_s == pytest.approx(1e-3)
    assert tr.valid_mask.sum() == np.sum(tr.time_s <= 1e-3 + 1e-9)


def test_truncated_header_message_names_line(tmp_path):
    header = write_ev5(tmp_path / "gen", make_spec())
    lines = header.read_text().splitlines()[:12]
    header.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"^v12345\.EV5:12: truncated header: no ----- END ----- marker$"):
        read_ev5(header)


def test_header_field_errors(tmp_path):
    header = write_ev5(tmp_path / "gen", make_spec())
    text = header.read_text()
    header.write_text(text.replace("|-50|", "|x|", 1))
    with pytest.raises(DataError, match=r"v12345\.EV5:\d+: INSTRUMENTATION: NFP .*not a number"):
        read_ev5(header)
    header.write_text(text.replace("R|LCB|0|0|RIGID BARRIER", "R|LCB|0|0|RIGID|BARRIER|X"))
    with pytest.raises(DataError, match=r"BARRIER: 7 fields, expected 5"):
        read_ev5(header)


def test_bad_paths(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        read_ev5(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match=r"^empty: no \.EV5 header found"):
        read_ev5(tmp_path / "empty")
