"""The delimited-text reader (jaxcrash.io.read_csv): generated files (delimiters, header styles,
units from the header or the caller, CRLF, comments), unit conversions against independent
constants, malformed input, and read_test's dispatch to it."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reader_errors import check_error

from jaxcrash.io import DataError, read_csv, read_test

G = 9.80665  # m/s² per g (independent of jaxcrash.units)
KMH = 1.0 / 3.6

#: unit as written → (factor to SI, SI unit, quantity)
UNITS = {
    "g": (G, "m/s^2", "acceleration"),
    "m/s^2": (1.0, "m/s^2", "acceleration"),
    "m/s**2": (1.0, "m/s^2", "acceleration"),
    "N": (1.0, "N", "force"),
    "kN": (1e3, "N", "force"),
    "mm": (1e-3, "m", "displacement"),
    "m": (1.0, "m", "displacement"),
    "m/s": (1.0, "m/s", "velocity"),
    "km/h": (KMH, "m/s", "velocity"),
}
RATES = (10_000.0, 12_500.0, 20_000.0)
DELIMS = {"comma": ",", "semicolon": ";", "tab": "\t", "space": " "}


def make_spec(
    n_channels=2,
    rate=10_000.0,
    k0=0,
    n=20,
    seed=0,
    time_ms=False,
    delim="comma",
    header="paren",
    crlf=False,
    comments=False,
):
    rng = np.random.default_rng(seed)
    names = [f"ch_{c}" for c in range(1, n_channels + 1)]
    units = [list(UNITS)[int(rng.integers(len(UNITS)))] for _ in names]
    values = rng.normal(0, 30, (n, n_channels))
    return dict(
        names=names,
        units=units,
        rate=rate,
        k0=k0,
        n=n,
        values=values,
        time_ms=time_ms,
        delim=delim,
        header=header,
        crlf=crlf,
        comments=comments,
    )


def render(spec) -> bytes:
    """The file's bytes. ``header``: paren | bracket | units_row | suffix | user | none."""
    d = DELIMS[spec["delim"]]
    sep = "  " if d == " " else d
    dt = 1.0 / spec["rate"]
    tu = "ms" if spec["time_ms"] else "s"
    lines = []
    if spec["comments"]:
        lines += ["# generated crash pulse", "#   second comment line"]
    h = spec["header"]
    names, units = spec["names"], spec["units"]
    if h == "paren":
        lines.append(sep.join([f"time ({tu})"] + [f"{nm} ({u})" for nm, u in zip(names, units)]))
    elif h == "bracket":
        lines.append(sep.join([f"t [{tu}]"] + [f"{nm} [{u}]" for nm, u in zip(names, units)]))
    elif h == "units_row":
        lines.append(sep.join(["time"] + names))
        lines.append(sep.join([tu] + units))
    elif h == "suffix":  # Time_ms / Time_s; channel units from the caller
        lines.append(sep.join([f"Time_{tu}"] + names))
    elif h == "user":
        lines.append(sep.join(["time"] + names))
    for k in range(spec["n"]):
        t = (spec["k0"] + k) * dt
        t_text = f"{t * 1e3:.4f}" if spec["time_ms"] else f"{t:.7f}"
        lines.append(sep.join([t_text] + [repr(float(v)) for v in spec["values"][k]]))
        if spec["comments"] and k == 1:
            lines.append("# a comment between rows")
            lines.append("")
    nl = "\r\n" if spec["crlf"] else "\n"
    return (nl.join(lines) + nl).encode()


def options(spec) -> dict:
    h = spec["header"]
    opts = {}
    if h in ("suffix", "user", "none"):
        opts["units"] = dict(zip(spec["names"], spec["units"])) if h != "none" else list(spec["units"])
    if h in ("user", "none"):
        opts["time_unit"] = "ms" if spec["time_ms"] else "s"
    return opts


specs = st.builds(
    make_spec,
    n_channels=st.integers(1, 5),
    rate=st.sampled_from(RATES),
    k0=st.integers(-300, 10),
    n=st.integers(2, 60),
    seed=st.integers(0, 2**31 - 1),
    time_ms=st.booleans(),
    delim=st.sampled_from(sorted(DELIMS)),
    header=st.sampled_from(["paren", "bracket", "units_row", "suffix", "user", "none"]),
    crlf=st.booleans(),
    comments=st.booleans(),
)
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --------------------------------------------------------------------------- round trips


@FAST
@given(spec=specs, suffix=st.sampled_from([".csv", ".txt", ".tsv", ".dat"]))
def test_generated_round_trip(spec, suffix):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"pulse{suffix}"
        path.write_bytes(render(spec))
        stat = path.stat().st_mtime_ns
        test = read_csv(path, **options(spec), vehicle_mass_kg=1500.0, impact_speed_mps=15.6)
        assert test == read_test(path, **options(spec), vehicle_mass_kg=1500.0, impact_speed_mps=15.6)
        nch = len(spec["names"])
        assert [ch.curve for ch in test.channels] == list(range(1, nch + 1))
        assert len(test.channels) == nch and test.title == "pulse"  # a text file declares no count
        assert (test.vehicles[0].test_mass_kg, test.vehicles[0].speed_mps) == (1500.0, 15.6)
        if spec["comments"]:
            assert test.comment.startswith("generated crash pulse; second comment line")
        dt = 1.0 / spec["rate"]
        for c, (name, unit) in enumerate(zip(spec["names"], spec["units"]), 1):
            factor, si, quantity = UNITS[unit]
            tr = test.trace(c)
            assert tr.time_s.shape == tr.values.shape == (spec["n"],)
            assert np.allclose(tr.time_s, (spec["k0"] + np.arange(spec["n"])) * dt, rtol=0, atol=1e-9)
            assert np.array_equal(tr.values, spec["values"][:, c - 1] * factor)
            assert (tr.quantity, tr.unit, tr.original_unit) == (quantity, si, unit)
            assert tr.sample_rate_hz == pytest.approx(spec["rate"], rel=1e-6)
            assert tr.channel == c and tr.vehicle_number == 1
            if spec["header"] != "none":
                assert tr.name == name
            assert (tr.vehicle_mass_kg, tr.impact_speed_mps) == (1500.0, 15.6)
            assert test.channel(c).sample_rate_hz == pytest.approx(spec["rate"], rel=1e-6)
        assert path.read_bytes() == render(spec) and path.stat().st_mtime_ns == stat


@settings(max_examples=25, deadline=None)
@given(
    unit=st.sampled_from(sorted(UNITS)), time_unit=st.sampled_from(["s", "ms", "us"]), n=st.integers(2, 30)
)
def test_unit_conversion(unit, time_unit, n):
    factor = {
        "g": 9.80665,
        "m/s^2": 1,
        "m/s**2": 1,
        "N": 1,
        "kN": 1000,
        "mm": 0.001,
        "m": 1,
        "m/s": 1,
        "km/h": 1000 / 3600,
    }[unit]
    t_factor = {"s": 1.0, "ms": 1e-3, "us": 1e-6}[time_unit]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "u.csv"
        rows = [f"time ({time_unit}),x ({unit})"] + [f"{k},{k + 1}" for k in range(n)]
        path.write_text("\n".join(rows) + "\n")
        tr = read_csv(path).trace(1)
    assert tr.values == pytest.approx([factor * (k + 1) for k in range(n)], rel=1e-15)
    assert tr.time_s == pytest.approx([k * t_factor for k in range(n)], rel=1e-15)
    assert tr.sample_rate_hz == pytest.approx(1 / t_factor, rel=1e-12)


def test_caller_units_win_and_forms(tmp_path):
    path = tmp_path / "a.csv"
    path.write_text("time (ms), a (g), f (N)\n0,1,2\n0.1,3,4\n0.2,5,6\n")
    test = read_csv(path)
    assert test.trace(1).values[0] == pytest.approx(G) and test.trace(2).values[0] == 2
    assert test.trace(1).sample_rate_hz == pytest.approx(10_000)
    assert read_csv(path, units={"a": "m/s^2"}).trace(1).values[0] == 1.0
    assert read_csv(path, units={2: "kN"}).trace(2).values[0] == 2000.0
    assert read_csv(path, units=["m/s^2", "kN"]).trace(2).original_unit == "kN"
    assert read_csv(path, units="m/s^2").trace(2).quantity == "acceleration"
    assert read_csv(path, time_unit="s").trace(1).sample_rate_hz == pytest.approx(10)
    with pytest.raises(DataError, match=r"^a\.csv: units: 3 given for 2 channel columns$"):
        read_csv(path, units=["g", "g", "g"])
    with pytest.raises(DataError, match=r"^a\.csv: units: no column named 'zz'"):
        read_csv(path, units={"zz": "g"})
    with pytest.raises(DataError, match=r"^a\.csv: units: no channel 3"):
        read_csv(path, units={3: "g"})
    with pytest.raises(ValueError, match="vehicle_mass_kg"):
        read_csv(path, vehicle_mass_kg=-1)
    assert read_csv(path).vehicles == ()


def test_whitespace_header_and_quotes(tmp_path):
    path = tmp_path / "w.dat"
    path.write_text("# lab export\ntime (s)   accel_x (g)   force [kN]\n0.0 1 2\n0.0001 2 3\n0.0002 3 4\n")
    test = read_csv(path)
    assert [ch.name for ch in test.channels] == ["accel_x", "force"]
    assert test.trace(2).values[-1] == 4000.0 and test.comment == "lab export"
    q = tmp_path / "q.csv"
    q.write_text('"time (s)","a, left (g)"\r\n"0.0","1.5"\r\n0.001,2.5\r\n')
    tr = read_csv(q).trace(1)
    assert tr.name == "a, left" and tr.values[1] == pytest.approx(2.5 * G)


def test_rounded_times_at_thirty_kilohertz(tmp_path):
    """Times printed to 1 µs at 30 kHz step 33 or 34 µs: rounding, not irregular."""
    path = tmp_path / "r.csv"
    rows = ["time (s),a (g)"] + [f"{k / 30_000:.6f},{k}" for k in range(100)]
    path.write_text("\n".join(rows) + "\n")
    assert read_csv(path).trace(1).sample_rate_hz == pytest.approx(30_000, rel=1e-4)


@pytest.mark.parametrize("jitter, ok", [(1e-7, True), (1e-5, False)])
def test_irregular_threshold_is_relative_1e6(tmp_path, jitter, ok):
    dt = 1e-4
    t = [k * dt for k in range(50)]
    t[25] += jitter * dt  # exact (repr) times: only the 1e-6 relative tolerance applies
    path = tmp_path / "j.csv"
    path.write_text("time (s),a (g)\n" + "".join(f"{x!r},{k}\n" for k, x in enumerate(t)))
    if ok:
        read_csv(path)
    else:
        with pytest.raises(DataError) as info:
            read_csv(path)
        assert "irregular time" in check_error(info.value, "j.csv", 27)


def test_read_test_rejects_unknown(tmp_path):
    (tmp_path / "x.xlsx").write_bytes(b"PK")
    with pytest.raises(DataError) as info:
        read_test(tmp_path / "x.xlsx")
    assert "unknown format" in check_error(info.value, "x.xlsx", None)
    with pytest.raises(DataError) as info:
        read_csv(tmp_path / "missing.csv")
    check_error(info.value, "missing.csv", None)


# --------------------------------------------------------------------------- malformed input

GOOD = [
    "# header comment",
    "time (s), a (g), f (kN)",
    "0.0000, 1.0, 2.0",
    "0.0001, 1.5, 2.5",
    "0.0002, 2.0, 3.0",
    "0.0003, 2.5, 3.5",
]

#: kind → (lines, expected line (None: none, True: any), text in message, options)
BAD = {
    "empty": ([], None, "empty file", {}),
    "blank": (["", "   ", ""], None, "empty file", {}),
    "only_comments": (["# one", "# two"], 2, "no data rows", {}),
    "header_only": (GOOD[:2], 2, "no data rows", {}),
    "one_row": (GOOD[:3], 3, "only one data row", {}),
    "non_numeric": (
        GOOD[:4] + ["0.0002, abc, 3.0"] + GOOD[5:],
        5,
        "non-numeric sample 'abc' in column 2 (a)",
        {},
    ),
    "nan": (GOOD[:3] + ["0.0001, 1.5, nan"] + GOOD[4:], 4, "NaN sample in column 3 (f)", {}),
    "inf": (GOOD[:3] + ["0.0001, inf, 1"] + GOOD[4:], 4, "infinite sample in column 2 (a)", {}),
    "empty_cell": (GOOD[:3] + ["0.0001, , 1"] + GOOD[4:], 4, "empty sample in column 2 (a)", {}),
    "columns": (GOOD[:4] + ["0.0002, 2.0, 3.0, 9.9"] + GOOD[5:], 5, "4 columns, expected 3", {}),
    "too_few": (GOOD[:4] + ["0.0002, 2.0"] + GOOD[5:], 5, "2 columns, expected 3", {}),
    "non_monotonic": (GOOD[:3] + [GOOD[4], GOOD[3]] + GOOD[5:], 5, "time not increasing", {}),
    "repeated_time": (GOOD[:4] + ["0.0001, 9, 9"] + GOOD[5:], 5, "time not increasing", {}),
    "irregular": (GOOD[:4] + ["0.00025, 2.0, 3.0"] + GOOD[5:], 5, "irregular time", {}),
    "missing_sample": (GOOD[:4] + GOOD[5:] + ["0.0004, 1, 1", "0.0005, 1, 1"], 5, "irregular time", {}),
    "unknown_unit": (
        [GOOD[0], "time (s), a (furlong), f (kN)"] + GOOD[2:],
        2,
        "unknown unit 'furlong' of column 2 (a)",
        {},
    ),
    "unknown_user_unit": (GOOD, 2, "unknown unit 'parsec' of column 3 (f)", {"units": {"f": "parsec"}}),
    "time_not_time": ([GOOD[0], "time (g), a (g), f (kN)"] + GOOD[2:], 2, "unknown time unit 'g'", {}),
    "no_unit": ([GOOD[0], "time (s), a, f (kN)"] + GOOD[2:], 2, "no unit for column 2 (a)", {}),
    "no_time_unit": (["time, a (g)", "0, 1", "1, 2"], 1, "no unit for the time column", {}),
    "headerless_no_units": (["0, 1", "1, 2"], None, "no unit for the time column", {}),
    "one_column": (["time (s)", "0", "1"], 1, "need a time column and at least one channel", {}),
}


@pytest.mark.parametrize("kind", sorted(BAD))
@pytest.mark.parametrize("crlf", [False, True])
def test_malformed_raises_data_error(tmp_path, kind, crlf):
    lines, line, text, opts = BAD[kind]
    nl = "\r\n" if crlf else "\n"
    path = tmp_path / f"bad_{kind}.csv"
    data = (nl.join(lines) + (nl if lines else "")).encode()
    path.write_bytes(data)
    mtime = path.stat().st_mtime_ns
    with pytest.raises(DataError) as info:
        read_csv(path, **opts)
    msg = check_error(info.value, path.name, line)
    assert text in msg, msg
    assert path.read_bytes() == data and path.stat().st_mtime_ns == mtime


@settings(max_examples=25, deadline=None)
@given(spec=specs, data=st.data())
def test_generated_bad_sample_names_line_and_column(spec, data):
    """A bad cell anywhere in a generated file: the message gives its line and column."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "g.csv"
        lines = render(spec).decode().splitlines()
        first_data = len(lines) - spec["n"] - (2 if spec["comments"] else 0)
        data_lines = [
            i for i in range(first_data, len(lines)) if lines[i].strip() and not lines[i].startswith("#")
        ]
        i = data.draw(st.sampled_from(data_lines))
        col = data.draw(st.integers(2, len(spec["names"]) + 1))
        d = DELIMS[spec["delim"]]
        cells = lines[i].split() if d == " " else lines[i].split(d)
        bad = data.draw(st.sampled_from(["nan", "x1", "1..2"]))
        cells[col - 1] = bad
        lines[i] = ("  " if d == " " else d).join(cells)
        path.write_text("\n".join(lines) + "\n")
        with pytest.raises(DataError) as info:
            read_csv(path, **options(spec))
        msg = check_error(info.value, "g.csv", i + 1)
        assert f"column {col} " in msg


def test_unknown_channel_on_trace(tmp_path):
    path = tmp_path / "a.csv"
    path.write_text("\n".join(GOOD) + "\n")
    test = read_csv(path)
    with pytest.raises(DataError) as info:
        test.trace(3)
    assert "curve 3 is not listed" in check_error(info.value, "a.csv", None)
    with pytest.raises(DataError):
        test.trace(0)
