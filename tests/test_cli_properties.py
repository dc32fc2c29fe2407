"""Property-based tests of the command line's contract: hypothesis generates case files,
scenario files and output paths — valid, mistyped, out of range, aimed at the inputs — and every
run must end in exit 0 (or 3, a fit that did not converge) with its outputs written, or in
exit 2 with one line ``jaxcrash: error: …``, no traceback, no output, no temporary, and no
input changed. Examples are derandomised, so CI runs the same ones every time."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from cli_contract import assert_one_line_error, run, snapshot, temporaries
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st


def examples(count: int):
    return settings(
        max_examples=count,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


#: Values a hostile or careless file may hold where a number, a name or a list is expected.
HOSTILE = st.one_of(
    st.sampled_from(
        [
            0,
            -1,
            1,
            3,
            93,
            10**9,
            2**63 - 1,
            True,
            False,
            "",
            "all",
            "none",
            "x" * 300,
            0.0,
            -0.0,
            1e-300,
            1e300,
            math.inf,
            -math.inf,
            math.nan,
            [],
            [0.1, 0.0],
            {},
            {"a": 1},
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10, max_value=10**6),
    st.text(max_size=12),
    st.lists(st.integers(min_value=-5, max_value=200), max_size=3),
)


def toml_value(value) -> str:
    """``value`` as a TOML value (inline tables and arrays nest)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return (
            "nan"
            if math.isnan(value)
            else ("inf" if value > 0 else "-inf")
            if math.isinf(value)
            else repr(value)
        )
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # JSON's string escapes are TOML's
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{ " + ", ".join(f"{key} = {toml_value(v)}" for key, v in value.items()) + " }"


def toml_document(document: dict) -> str:
    """A document of top-level keys, tables and arrays of tables (lists of dicts)."""

    def tables(value):
        return isinstance(value, list) and value and all(isinstance(v, dict) for v in value)

    lines = [
        f"{key} = {toml_value(value)}"
        for key, value in document.items()
        if not (isinstance(value, dict) or tables(value))
    ]
    for key, value in document.items():
        if isinstance(value, dict):
            lines += [f"[{key}]"] + [f"{k} = {toml_value(v)}" for k, v in value.items()]
        elif tables(value):
            for table in value:
                lines += [f"[[{key}]]"] + [f"{k} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def sled(tmp_path_factory) -> Path:
    """A half-sine sled pulse, 40 g for 90 ms, as a CSV file."""
    t = np.arange(-0.01, 0.2, 1e-4)
    accel_g = np.where((t >= 0) & (t <= 0.09), -40 * np.sin(np.pi * t / 0.09), 0.0)
    path = tmp_path_factory.mktemp("sled") / "sled.csv"
    path.write_text(
        "time (s),sled accel (g)\n" + "\n".join(f"{a:.6f},{b:.6f}" for a, b in zip(t, accel_g)) + "\n",
        encoding="utf-8",
    )
    return path


class Folder:
    """A fresh working folder per example, holding the inputs (relative output paths land in
    it); removed after the example."""

    def __enter__(self) -> Path:
        self.path = Path(tempfile.mkdtemp(prefix="jaxcrash-property-")).resolve()
        self.previous = os.getcwd()
        os.chdir(self.path)
        return self.path

    def __exit__(self, *exc):
        os.chdir(self.previous)
        shutil.rmtree(self.path)


def assert_contract(status, out, err, folder: Path, inputs: dict, files_before: set[str]) -> None:
    event(f"exit {status}")
    assert "Traceback" not in err
    assert snapshot(*(Path(p) for p in inputs)) == inputs, "an input changed"
    assert temporaries(folder) == []
    if status == 2:
        assert_one_line_error(status, out, err)
        assert {str(p) for p in folder.rglob("*")} == files_before, "a failed command left a file"
    else:
        assert status in (0, 3), (status, err)


# --------------------------------------------------------------------------- output paths

SEGMENTS = st.sampled_from([".", "..", "out", "sub", "input", "sled.csv", "link", "x" * 250, ""])
SUFFIXES = st.sampled_from([".png", ".PNG", ".json", "", ".csv", ".png.tmp"])


@examples(25)
@given(parts=st.lists(SEGMENTS, min_size=1, max_size=4), suffix=SUFFIXES, absolute=st.booleans())
def test_any_plot_path_is_written_whole_or_refused(capsys, sled, parts, suffix, absolute):
    with Folder() as folder:
        (folder / "out").mkdir()
        (folder / "input").mkdir()
        data = folder / "input" / "sled.csv"
        shutil.copy(sled, data)
        (folder / "link").symlink_to(data)
        (folder / "out" / "link").symlink_to(folder / "input")
        inputs = snapshot(data, folder / "link", folder / "out" / "link")
        before = {str(p) for p in folder.rglob("*")}
        plot = "/".join(parts) + suffix
        plot = str(folder / plot) if absolute else plot
        status, out, err = run(
            capsys, "pulse", data, "--channel", 1, "--speed-kmh", 56, "--cfc", "none", "--plot", plot
        )
        assert_contract(status, out, err, folder, inputs, before)
        if status == 0:
            written = Path(plot).resolve()
            assert written.read_bytes()[:4] == b"\x89PNG" and written != data
            written.unlink()


# --------------------------------------------------------------------------- case files


def case_documents(test_path: str):
    valid_test = {"path": test_path, "channels": [1], "cfc": "none"}
    keys = st.sampled_from(
        ["path", "channels", "cfc", "models", "window_s", "loss", "json", "plot", "title", "jsn"]
    )
    tables = {
        "path": "test",
        "channels": "test",
        "cfc": "test",
        "models": "fit",
        "window_s": "fit",
        "loss": "fit",
        "json": "output",
        "plot": "output",
        "jsn": "output",
        "title": None,
    }
    legal = {
        "models": st.sampled_from([["halfsine"], ["triangular"], "all", ["kelvin", "campbell"]]),
        "window_s": st.sampled_from([[0.0, 0.15], [-0.01, 0.2], [0.0, 0.01]]),
        "loss": st.sampled_from(["linear", "soft_l1"]),
        "json": st.sampled_from(
            ["fit.json", "../fit.json", "sled.csv", "case.toml", "in/x.json", "link.json"]
        ),
        "plot": st.sampled_from(["fit.png", "fit.json", "in/fit.png", "case.png"]),
    }

    @st.composite
    def documents(draw):
        document = {"test": dict(valid_test), "fit": {"models": ["halfsine"]}}
        for key in draw(st.lists(keys, max_size=3, unique=True)):
            value = draw(legal[key] if key in legal and draw(st.integers(0, 3)) else HOSTILE)
            if tables[key] is None:
                document[key] = value
            else:
                document.setdefault(tables[key], {})[key] = value
        if draw(st.integers(0, 4)) == 0:  # a whole table replaced
            document[draw(st.sampled_from(["test", "fit", "output"]))] = draw(HOSTILE)
        return document

    return documents()


@examples(40)
@given(data=st.data())
def test_any_case_file_runs_or_is_refused_in_one_line(capsys, sled, data):
    with Folder() as folder:
        (folder / "in").mkdir()
        csv = folder / "in" / "sled.csv"
        shutil.copy(sled, csv)
        (folder / "link.json").symlink_to(csv)
        document = data.draw(case_documents("./in/sled.csv"))
        case = folder / "case.toml"
        case.write_text(toml_document(document), encoding="utf-8")
        inputs = snapshot(case, csv, folder / "link.json")
        before = {str(p) for p in folder.rglob("*")}
        status, out, err = run(capsys, "fit", case, "--speed-kmh", 56)
        assert_contract(status, out, err, folder, inputs, before)


# --------------------------------------------------------------------------- scenario files

#: Keys of the small head-on scenario (tests/test_cli_simulate.py) a mutation may set; keys that
#: set array shapes (n_nodes, steps) get only values outside their range, so that a valid
#: mutation reuses the compiled run instead of compiling a new shape.
SIMULATION_MUTABLE = ("dt_s", "contact_friction", "rod_tolerance", "max_steps", "steps", "duration_s", "dt")
VEHICLE_MUTABLE = (
    "mass_kg",
    "length_m",
    "width_m",
    "corner_radius_m",
    "n_nodes",
    "cg_from_front_m",
    "axles_m",
    "wheel_radius_m",
    "front_stiffness_N_per_m",
    "unloading",
    "position_m",
    "heading_deg",
    "speed_kmh",
    "velocity_mps",
    "yaw_rate_degps",
    "yaw_inertia_kgm2",
    "tyres",
    "stiffness_N_per_m",
    "polygon_m",
    "test",
    "name",
    "mass",
)
#: Values outside the range of each key that sets an array shape.
SHAPE_VALUES = {
    "n_nodes": st.sampled_from([0, 1, 3, 1001, 10**6, "16", 16.0, True]),
    "steps": st.sampled_from([0, -1, 10**10, 2**63 - 1, "500", 1.5, True, []]),
    "max_steps": st.sampled_from([0, -1, 499, "x", 1.5, True]),
    "duration_s": st.sampled_from([0, -1.0, "0.1", math.inf, math.nan, 1e300, []]),
    "polygon_m": st.sampled_from(
        [
            [],
            [[0, 0], [1, 0], [0, 1]],
            [[0, 0], [1, 1]],
            "x",
            5,
            [[0, 0], [1, 0], [1, 1], [0, 1]],
            [[0, 0], [2, 0], [0, 1], [2, 1]],
        ]
    ),
}
SCENARIO_VALUES = st.one_of(
    HOSTILE,
    st.floats(min_value=-10.0, max_value=2000.0),  # often in range: the run goes ahead
    st.sampled_from(
        [
            [0.9, 30.0],
            [3.6, 0.9],
            [0.5, 3.5],
            {"mu": 0.8, "track_m": 1.5},
            {"mu": -1},
            {"side": [0, 1]},
            {"front": [1e5, 1e4]},
            "nhtsa/v10146",
        ]
    ),
)


@st.composite
def scenario_documents(draw):
    import tomllib
    from test_cli_simulate import small

    document = tomllib.loads(small())
    for _ in range(1 if draw(st.integers(0, 3)) else 2):
        where = draw(st.sampled_from(["simulation", 0, 1, 0, 1]))
        keys = SIMULATION_MUTABLE if where == "simulation" else VEHICLE_MUTABLE
        key = draw(st.sampled_from(keys))
        value = draw(SHAPE_VALUES.get(key, SCENARIO_VALUES))
        table = document["simulation"] if where == "simulation" else document["vehicle"][where]
        table[key] = value
    return document


@examples(30)
@given(document=scenario_documents(), plot=st.booleans())
def test_any_scenario_file_runs_or_is_refused_in_one_line(capsys, document, plot):
    with Folder() as folder:
        scenario = folder / "scenario.toml"
        scenario.write_text(toml_document(document), encoding="utf-8")
        inputs = snapshot(scenario)
        before = {str(p) for p in folder.rglob("*")}
        status, out, err = run(
            capsys, "simulate", scenario, "--json", *(["--plot", "crash.png"] if plot else [])
        )
        assert_contract(status, out, err, folder, inputs, before)
        if status == 0:
            assert out.startswith("{") and (folder / "crash.png").is_file() == plot
