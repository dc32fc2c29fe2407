"""The ISO-MME reader (jaxcrash.io.read_mme): generated tests (folder, zip, header), unit
conversions against independent constants, malformed input, and read_test's dispatch."""

from __future__ import annotations

import math
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reader_errors import check_error

from jaxcrash.io import DataError, read_mme, read_test

G = 9.80665  # m/s² per g (independent of jaxcrash.units)
KMH = 1.0 / 3.6

#: unit as written → (factor to SI, SI unit, physical dimension of the code)
UNITS = {
    "g": (G, "m/s^2", "AC"),
    "m/s**2": (1.0, "m/s^2", "AC"),
    "N": (1.0, "N", "FO"),
    "kN": (1e3, "N", "FO"),
    "m": (1.0, "m", "DS"),
    "mm": (1e-3, "m", "DS"),
    "m/s": (1.0, "m/s", "VE"),
    "km/h": (KMH, "m/s", "VE"),
}
RATES = (10_000.0, 12_500.0, 20_000.0)
LOCATIONS = ("VEHC", "SILL", "BPIL", "SEAT", "HEAD")


def field(name: str, value) -> str:
    return f"{name:<28}:{value}"


def make_spec(n_objects=1, n_channels=2, seed=0, velocity_style="bare"):
    rng = np.random.default_rng(seed)
    objects = []
    for k in range(1, n_objects + 1):
        objects.append(
            dict(
                number=k,
                name=f"Vehicle {k}",
                mass=int(rng.integers(900, 2500)),
                speed_kmh=0.0 if k == 2 else round(float(rng.uniform(20, 65)), 1),
            )
        )
    channels = []
    for c in range(1, n_channels + 1):
        unit = list(UNITS)[int(rng.integers(len(UNITS)))]
        rate = RATES[int(rng.integers(len(RATES)))]
        dt = 1.0 / rate
        obj = int(rng.integers(1, n_objects + 1))
        loc = LOCATIONS[int(rng.integers(len(LOCATIONS)))]
        axis = "XYZ"[int(rng.integers(3))]
        n = int(rng.integers(2, 60))
        code = f"{obj}0{loc}LE0000{UNITS[unit][2]}{axis}P"
        channels.append(
            dict(
                number=c,
                unit=unit,
                rate=rate,
                dt=dt,
                t0=int(rng.integers(-300, 10)) * dt,
                n=n,
                code=code,
                obj=obj,
                loc=loc,
                axis=axis,
                name=f"CHANNEL {c} {loc} {axis}",
                values=[float(x) for x in rng.normal(0, 30, n)],
            )
        )
    return dict(name="T0815", objects=objects, channels=channels, velocity_style=velocity_style)


def _velocity_line(k, kmh, style):
    if style == "bare":  # m/s, the default unit of a bare value
        return field(f"Velocity test object {k}", repr(kmh / 3.6))
    if style == "kmh":
        return field(f"Velocity test object {k}", f"{kmh} km/h")
    if style == "mps":
        return field(f"Velocity test object {k}", f"{kmh / 3.6!r} m/s")
    return field(f"Velocity test object {k} (m/s)", repr(kmh / 3.6))  # unit in the name


def mme_lines(spec):
    lines = [
        field("Data format", "ISO-MME"),
        field("Version", "1.6"),
        field("Laboratory name", "Generated Lab"),
        field("Laboratory test ref. number", "4711"),
        field("Customer test ref. number", "C-12"),
        field("Date of the test", "2024-03-05"),
        field("Type of the test", "Frontal"),
        field("Subtype of the test", "FRB"),
        field("Regulation", "R94"),
        field("Title", "Generated frontal test"),
        field("Comments", "first comment"),
        field("Comments", "NOVALUE"),
        field("Number of test objects", len(spec["objects"])),
    ]
    for o in spec["objects"]:
        k = o["number"]
        lines += [
            field(f"Name of test object {k}", o["name"]),
            _velocity_line(k, o["speed_kmh"], spec["velocity_style"]),
            field(f"Mass test object {k}", o["mass"]),
            field(f"Driver position object {k}", "NOVALUE"),
            field(f"Type of test object {k}", "M1"),
        ]
    return lines


def chn_lines(spec):
    lines = [
        field("Instrumentation standard", "SAE J211"),
        field("Number of channels", len(spec["channels"])),
    ]
    for c in spec["channels"]:
        lines.append(field(f"Name of channel {c['number']:03d}", f"{c['code']} / {c['name']}"))
    return lines


def channel_lines(c):
    return [
        field("Channel code", c["code"]),
        field("Test object number", c["obj"]),
        field("Name of the channel", c["name"]),
        field("Laboratory channel code", "NOVALUE"),
        field("Dimension", c["code"][-4:-2]),
        field("Direction", c["axis"]),
        field("Channel frequency class", "1000"),
        field("Reference system", "local"),
        field("Data source", "transducer"),
        field("Pre-filter type", "NOVALUE"),
        field("Cut off frequency", "3000"),
        field("Channel amplitude class", "200"),
        field("Sampling interval", repr(c["dt"])),
        field("Unit", c["unit"]),
        field("Time of first sample", repr(c["t0"])),
        field("Number of samples", c["n"]),
        field("Data status", "ok"),
    ] + [repr(v) for v in c["values"]]


def write_mme(root: Path, spec, *, crlf=False, channel_dir="Channel") -> Path:
    """The test folder ``root/<name>``; returns it."""
    folder = root / spec["name"]
    chan = folder / channel_dir
    chan.mkdir(parents=True, exist_ok=True)
    nl = "\r\n" if crlf else "\n"

    def put(path, lines):
        path.write_bytes((nl.join(lines) + nl).encode())

    put(folder / f"{spec['name']}.mme", mme_lines(spec))
    put(chan / f"{spec['name']}.chn", chn_lines(spec))
    for c in spec["channels"]:
        put(chan / f"{spec['name']}.{c['number']:03d}", channel_lines(c))
    return folder


def zip_folder(folder: Path, archive: Path) -> Path:
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(folder.parent).as_posix())
    return archive


def snapshot(root: Path) -> dict:
    return {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(root.rglob("*")) if p.is_file()}


# --------------------------------------------------------------------------- round trips


specs = st.builds(
    make_spec,
    n_objects=st.integers(1, 2),
    n_channels=st.integers(1, 6),
    seed=st.integers(0, 2**31 - 1),
    velocity_style=st.sampled_from(["bare", "kmh", "mps", "name"]),
)
FAST = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(spec=specs, crlf=st.booleans())
def test_generated_round_trip(spec, crlf):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        folder = write_mme(root, spec, crlf=crlf)
        archive = zip_folder(folder, root / "test.zip")
        before = snapshot(root)
        test = read_mme(folder)
        by_header = read_mme(folder / f"{spec['name']}.mme")
        by_zip = read_mme(archive)
        assert test == by_header == by_zip  # file locations are not compared
        assert test.test_id == 4711 and test.title == "Generated frontal test"
        assert test.date.isoformat() == "2024-03-05" and test.source["performer"] == "Generated Lab"
        assert (test.source["test_type"], test.source["configuration"]) == ("Frontal", "FRB")
        assert test.comment == "first comment"
        assert test.source["total_curves"] == len(spec["channels"]) == len(test.channels)
        assert len(test.vehicles) == len(spec["objects"])
        for v, o in zip(test.vehicles, spec["objects"]):
            assert v.number == o["number"] and v.source["model"] == o["name"]
            assert v.test_mass_kg == o["mass"]
            assert v.speed_mps == pytest.approx(o["speed_kmh"] * KMH, rel=1e-12, abs=1e-12)
        assert test.closing_speed_mps == pytest.approx(spec["objects"][0]["speed_kmh"] * KMH)
        for c in spec["channels"]:
            factor, si, dim = UNITS[c["unit"]]
            ch = test.channel(c["number"])
            assert ch.sample_rate_hz == pytest.approx(c["rate"]) and ch.n_samples == c["n"]
            assert (ch.original_unit, ch.sensor_type) == (c["unit"], dim)
            assert (ch.axis, ch.location) == (c["axis"], c["loc"])
            traces = [t.trace(c["number"]) for t in (test, by_header, by_zip)]
            assert traces[0] == traces[1] == traces[2]
            tr = traces[0]
            assert tr.time_s.shape == tr.values.shape == (c["n"],)
            assert np.allclose(tr.time_s, c["t0"] + c["dt"] * np.arange(c["n"]), rtol=0, atol=1e-12)
            assert np.array_equal(tr.values, np.array(c["values"]) * factor)
            assert (tr.unit, tr.original_unit) == (si, c["unit"])
            assert tr.sample_rate_hz == pytest.approx(c["rate"], rel=1e-12)
            assert tr.channel == c["number"] and tr.name == c["name"]
            assert tr.vehicle_number == c["obj"] and tr.test_id == 4711
            obj = spec["objects"][c["obj"] - 1]
            assert tr.vehicle_mass_kg == obj["mass"]
            assert tr.impact_speed_mps == pytest.approx(obj["speed_kmh"] * KMH, abs=1e-12)
            assert tr.status == "ok" and tr.valid_mask.all()
        assert snapshot(root) == before  # nothing written or touched


@settings(max_examples=25, deadline=None)
@given(
    unit=st.sampled_from(sorted(UNITS)),
    rate=st.sampled_from(RATES),
    k0=st.integers(-1000, 1000),
    n=st.integers(1, 40),
)
def test_unit_conversion_and_time_grid(unit, rate, k0, n):
    spec = make_spec(n_channels=1)
    c = spec["channels"][0]
    dt = 1.0 / rate
    c.update(
        unit=unit,
        rate=rate,
        dt=dt,
        t0=k0 * dt,
        n=n,
        values=[1.0 + k for k in range(n)],
        code=f"10VEHCCG0000{UNITS[unit][2]}XP",
    )
    with tempfile.TemporaryDirectory() as tmp:
        tr = read_mme(write_mme(Path(tmp), spec)).trace(1)
    factor = {
        "g": 9.80665,
        "m/s**2": 1,
        "N": 1,
        "kN": 1000,
        "m": 1,
        "mm": 0.001,
        "m/s": 1,
        "km/h": 1000 / 3600,
    }[unit]
    assert tr.values == pytest.approx([factor * (1 + k) for k in range(n)], rel=1e-15)
    assert tr.time_s[0] == pytest.approx(k0 / rate, abs=1e-12)
    assert tr.time_s[-1] == pytest.approx((k0 + n - 1) / rate, abs=1e-12)


def test_velocity_units(tmp_path):
    spec = make_spec(n_objects=1)
    spec["objects"][0]["speed_kmh"] = 56.0
    folder = write_mme(tmp_path, spec)
    header = folder / "T0815.mme"
    text = header.read_text().replace(f":{56.0 / 3.6!r}\n", ":56.0\n")
    header.write_text(text)
    # bare value: m/s by default, or the unit the caller names
    assert read_mme(folder).vehicles[0].speed_mps == pytest.approx(56.0)
    assert read_mme(folder, velocity_unit="km/h").vehicles[0].speed_mps == pytest.approx(56.0 / 3.6)
    for written, expected in [
        ("15.5 m/s", 15.5),
        ("56 km/h", 56 / 3.6),
        ("56km/h", 56 / 3.6),
        ("34.8 mph", 34.8 * 0.44704),
    ]:
        header.write_text(text.replace(":56.0\n", f":{written}\n"))
        assert read_mme(folder, velocity_unit="km/h").vehicles[0].speed_mps == pytest.approx(expected)
    header.write_text(text.replace(":56.0\n", ":NOVALUE\n"))
    assert read_mme(folder).vehicles[0].speed_mps is None
    mass_line = field("Mass test object 1", spec["objects"][0]["mass"])
    header.write_text(text.replace(mass_line, field("Mass test object 1 (t)", 1.5)))
    assert read_mme(folder).vehicles[0].test_mass_kg == 1500.0
    with pytest.raises(ValueError, match="velocity_unit"):
        read_mme(folder, velocity_unit="kg")


def test_two_objects_and_bare_fourteen_char_codes(tmp_path):
    spec = make_spec(n_objects=2, n_channels=2, seed=3)
    spec["channels"][0].update(code="10VEHC0000ACXP", obj=1, unit="g")
    spec["channels"][1].update(code="21SILLLE00ACYP", obj=2, unit="g")
    folder = write_mme(tmp_path, spec)
    # channel files without their own code / object / direction: the .chn code decides
    for c in spec["channels"]:
        p = folder / "Channel" / f"T0815.{c['number']:03d}"
        keep = [
            ln
            for ln in p.read_text().splitlines()
            if not ln.startswith(("Channel code", "Test object number", "Direction", "Dimension"))
        ]
        p.write_text("\n".join(keep) + "\n")
    test = read_mme(folder)
    a, b = test.trace(1), test.trace(2)

    def parts(tr):
        return tr.vehicle_number, tr.location, tr.attachment, tr.sensor_type, tr.axis

    assert parts(a) == (1, "VEHC", "0000", "AC", "X")
    assert parts(b) == (2, "SILL", "LE00", "AC", "Y")
    assert b.vehicle_mass_kg == spec["objects"][1]["mass"] and b.impact_speed_mps == 0.0
    assert test.closing_speed_mps == pytest.approx(spec["objects"][0]["speed_kmh"] * KMH)


def test_without_channel_list_and_lower_case_folder(tmp_path):
    spec = make_spec(n_channels=3, seed=5)
    folder = write_mme(tmp_path, spec, channel_dir="channel")
    (folder / "channel" / "T0815.chn").unlink()
    (folder / "channel" / "T0815.002").unlink()
    test = read_mme(folder)
    assert [ch.curve for ch in test.channels] == [1, 3]
    assert test.trace(3).name == spec["channels"][2]["name"]


def test_read_test_dispatch(tmp_path):
    folder = write_mme(tmp_path, make_spec())
    archive = zip_folder(folder, tmp_path / "t.zip")
    a = read_test(folder)
    assert a == read_test(archive) == read_test(folder / "T0815.mme") == read_mme(folder)
    # Options reach the reader.
    assert read_test(folder, velocity_unit="km/h") == read_mme(folder, velocity_unit="km/h")
    (tmp_path / "x.bin").write_bytes(b"\x00\x01")
    with pytest.raises(DataError) as info:
        read_test(tmp_path / "x.bin")
    check_error(info.value, "x.bin", None)
    with pytest.raises(DataError, match="^nope: no such file or folder$"):
        read_test(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="^empty: unknown format"):
        read_test(tmp_path / "empty")


# --------------------------------------------------------------------------- malformed input


def _corrupt(kind: str, folder: Path, spec) -> tuple[str, object]:
    """Break a generated test; returns (file the message must name, its line or True/None)."""
    name = spec["name"]
    header = folder / f"{name}.mme"
    chn = folder / "Channel" / f"{name}.chn"
    chan = folder / "Channel" / f"{name}.001"
    rows = chan.read_text().splitlines()
    n_header = next(i for i, r in enumerate(rows) if ":" not in r)

    def sub(path, old, new):
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new, 1))

    if kind == "truncated_mme":  # cut inside the test-object fields
        lines = header.read_text().splitlines()
        cut = next(i for i, ln in enumerate(lines) if ln.startswith("Name of test object"))
        header.write_text("\n".join(lines[:cut]) + "\n")
        return header.name, cut
    if kind == "truncated_mme_line":  # cut in the middle of a line
        text = header.read_text()
        header.write_text(text[: text.index("Mass test object 1") + 9])
        return header.name, len(text[: text.index("Mass test object 1")].splitlines()) + 1
    if kind == "truncated_chn":
        lines = chn.read_text().splitlines()
        chn.write_text("\n".join(lines[:-1]) + "\n")
        return chn.name, len(lines) - 1
    if kind == "truncated_channel_header":
        chan.write_text("\n".join(rows[:5]) + "\n")
        return chan.name, 5
    if kind == "missing_file":
        chan.unlink()
        return chn.name, 3  # the .chn line that lists channel 1
    if kind == "short":
        chan.write_text("\n".join(rows[:-1]) + "\n")
    elif kind == "long":
        chan.write_text("\n".join(rows + ["1.0"]) + "\n")
    elif kind == "unknown_unit":
        sub(chan, ":" + spec["channels"][0]["unit"] + "\n", ":furlong\n")
    elif kind == "nan":
        rows[-1] = "nan"
        chan.write_text("\n".join(rows) + "\n")
        return chan.name, len(rows)
    elif kind == "non_numeric":
        rows[n_header] = "abc"
        chan.write_text("\n".join(rows) + "\n")
        return chan.name, n_header + 1
    elif kind == "two_values":
        rows[n_header + 1] += " 2.0"
        chan.write_text("\n".join(rows) + "\n")
        return chan.name, n_header + 2
    elif kind == "empty":
        chan.write_text("")
        return chan.name, None
    elif kind == "bad_interval":
        sub(chan, ":" + repr(spec["channels"][0]["dt"]) + "\n", ":0\n")
    elif kind == "novalue_interval":
        sub(chan, ":" + repr(spec["channels"][0]["dt"]) + "\n", ":NOVALUE\n")
    elif kind == "bad_velocity":
        sub(header, f"{'Velocity test object 1':<28}:", f"{'Velocity test object 1':<28}:12 furlongs/")
        return header.name, True
    elif kind == "extra_object":
        header.write_text(header.read_text() + field("Name of test object 9", "ghost") + "\n")
        return header.name, len(header.read_text().splitlines())
    return chan.name, True


KINDS = [
    "truncated_mme",
    "truncated_mme_line",
    "truncated_chn",
    "truncated_channel_header",
    "missing_file",
    "short",
    "long",
    "unknown_unit",
    "nan",
    "non_numeric",
    "two_values",
    "empty",
    "bad_interval",
    "novalue_interval",
    "bad_velocity",
    "extra_object",
]
MESSAGES = {
    "truncated_mme": "truncated header: no fields of test object 1",
    "truncated_mme_line": "not a 'name :value' line",
    "truncated_chn": "truncated channel list",
    "truncated_channel_header": "truncated header",
    "missing_file": "listed but its channel file is absent",
    "short": "samples, but Number of samples is",
    "long": "samples, but Number of samples is",
    "unknown_unit": "unknown unit 'furlong'",
    "nan": "NaN sample",
    "non_numeric": "non-numeric sample 'abc'",
    "two_values": "2 values on one line",
    "empty": "empty channel file",
    "bad_interval": "Sampling interval must be positive",
    "novalue_interval": "Sampling interval is NOVALUE",
    "bad_velocity": "unknown velocity unit",
    "extra_object": "test object 9 listed",
}


@pytest.mark.parametrize("kind", KINDS)
@settings(max_examples=5, deadline=None)
@given(
    spec=st.builds(
        make_spec, n_objects=st.integers(1, 2), n_channels=st.integers(1, 3), seed=st.integers(0, 99)
    ),
    crlf=st.booleans(),
)
def test_malformed_raises_data_error(kind, spec, crlf):
    with tempfile.TemporaryDirectory() as tmp:
        folder = write_mme(Path(tmp), spec, crlf=crlf)
        name, line = _corrupt(kind, folder, spec)
        before = snapshot(Path(tmp))
        with pytest.raises(DataError) as info:
            read_mme(folder).trace(1)
        msg = check_error(info.value, name, line)
        assert MESSAGES[kind] in msg
        assert snapshot(Path(tmp)) == before


def test_broken_channel_does_not_block_the_others(tmp_path):
    spec = make_spec(n_channels=3, seed=7)
    folder = write_mme(tmp_path, spec)
    bad = folder / "Channel" / "T0815.002"
    bad.write_text("\n".join(bad.read_text().splitlines()[:4]) + "\n")  # header cut short
    test = read_mme(folder)
    ch = test.channel(2)
    assert ch.status == "ER" and math.isnan(ch.sample_rate_hz)
    assert test.trace(1).channel == 1 and test.trace(3).channel == 3
    with pytest.raises(DataError, match=r"^T0815\.002:4: truncated header: no 'Number of samples' line$"):
        test.trace(2)
    with pytest.raises(DataError, match=r"^T0815\.mme: curve 9 is not listed"):
        test.trace(9)


def test_bad_paths(tmp_path):
    with pytest.raises(DataError, match="^nope: no such file or folder$"):
        read_mme(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match=r"^empty: no \.mme header found$"):
        read_mme(tmp_path / "empty")
    folder = write_mme(tmp_path, make_spec())
    (folder / "other.mme").write_text(field("Title", "x") + "\n")
    with pytest.raises(DataError, match=r"several \.mme headers"):
        read_mme(folder)
    (folder / "other.mme").write_text("")
    with pytest.raises(DataError, match=r"^other\.mme: empty header file$"):
        read_mme(folder / "other.mme")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(DataError, match=r"^x\.txt: not an ISO-MME header"):
        read_mme(tmp_path / "x.txt")
    (tmp_path / "bad.zip").write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(DataError) as info:
        read_mme(tmp_path / "bad.zip")
    check_error(info.value, "bad.zip", None)


def test_zip_errors_name_the_member(tmp_path):
    spec = make_spec()
    folder = write_mme(tmp_path, spec)
    p = folder / "Channel" / "T0815.001"
    p.write_text(p.read_text().replace(":" + spec["channels"][0]["unit"] + "\n", ":furlong\n"))
    archive = zip_folder(folder, tmp_path / "t.zip")
    with pytest.raises(DataError, match=r"^t\.zip!T0815\.001:\d+: unknown unit 'furlong'$"):
        read_mme(archive).trace(1)
    assert not (tmp_path / "T0815.001").exists()  # nothing extracted
