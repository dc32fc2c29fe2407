"""The I/O layer's design (jaxcrash.io): one set of format-neutral records whose format-specific
fields are in a read-only ``source`` mapping; one archive opener (folder, zip, single file) for
every reader; a Test that hands itself to its loader (no closure over the test); DataError's
kinds; and an import graph without cycles (each module importable alone)."""

from __future__ import annotations

import ast
import dataclasses
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from reader_errors import check_error
from test_ev5 import make_spec as ev5_spec
from test_ev5 import write_ev5
from test_mme import make_spec as mme_spec
from test_mme import write_mme, zip_folder

from jaxcrash.errors import JaxcrashError
from jaxcrash.io import (
    Channel,
    DataError,
    DataKind,
    Source,
    Vehicle,
    open_archive,
    read_csv,
    read_ev5,
    read_mme,
    read_test,
)
from jaxcrash.io import Test as IOTest
from jaxcrash.io import ev5 as ev5_module
from jaxcrash.io import mme as mme_module
from jaxcrash.io import text as text_module

IO = Path(__file__).resolve().parents[1] / "jaxcrash" / "io"
READERS = ("ev5.py", "mme.py", "text.py")
CSV = "time (ms), accel (g), force (kN)\n" + "".join(f"{k * 0.1:.1f}, {-k % 7}, {k % 3}\n" for k in range(50))


@pytest.fixture
def tests(tmp_path) -> dict[str, IOTest]:
    """One generated test of each format."""
    write_ev5(tmp_path / "ev5", ev5_spec())
    csv = tmp_path / "sled.csv"
    csv.write_text(CSV)
    return {
        "ev5": read_ev5(tmp_path / "ev5"),
        "mme": read_mme(write_mme(tmp_path, mme_spec(n_objects=2, n_channels=3))),
        "csv": read_csv(csv, vehicle_mass_kg=1200.0, impact_speed_mps=10.0),
    }


# --------------------------------------------------------------------------- records


def test_the_records_carry_only_common_fields():
    names = {f.name for f in dataclasses.fields(Channel)}
    assert not names & {"nfp", "nlp", "chstat", "delt_s", "x_unit", "y_unit", "prefilter_hz"}
    assert {"quantity", "unit", "original_unit", "location", "axis", "sample_rate_hz"} <= names
    assert {"t_start_s", "n_samples", "status", "installed", "flagged", "valid_until_s"} <= names
    vehicle = {f.name for f in dataclasses.fields(Vehicle)}
    assert vehicle == {
        "number",
        "test_mass_kg",
        "speed_mps",
        "length_m",
        "width_m",
        "wheelbase_m",
        "cg_m",
        "crush_profile",
        "source",
    }
    test = {f.name for f in dataclasses.fields(IOTest)}
    assert not test & {
        "version",
        "objective",
        "contract",
        "barrier",
        "occupants",
        "restraints",
        "total_curves",
    }


def test_each_reader_fills_its_source(tests):
    ev5, mme, csv = tests["ev5"], tests["mme"], tests["csv"]
    assert ev5.source["barrier"].rigidity == "R" and ev5.source["configuration"] == "VTB"
    assert {"make", "model", "year", "vin", "curb_mass_kg", "fields"} <= set(ev5.vehicles[0].source)
    ch = ev5.channels[0]
    assert ch.source["nfp"] == -50 and ch.source["nlp"] == -50 + 40 - 1 and ch.source["chstat"] == "P"
    assert ch.n_samples == 40 and ch.t_start_s == pytest.approx(-50 * ch.source["delt_s"])
    assert (ch.quantity, ch.unit, ch.original_unit) == ("acceleration", "m/s^2", "G'S")

    assert mme.source["performer"] == "Generated Lab" and mme.source["total_curves"] == 3
    assert (
        mme.source["customer_test_ref"] == "C-12" and "Title:Generated frontal test" in mme.source["fields"]
    )
    assert mme.vehicles[1].source["model"] == "Vehicle 2"
    assert (
        len(mme.channels[0].source["code"]) == 16 and mme.channels[0].source["cut_off_frequency_hz"] == 3000
    )

    assert csv.source["columns"] == ("time", "accel", "force") and csv.source["time_unit"] == "ms"
    assert [ch.source["column"] for ch in csv.channels] == [2, 3]
    assert [ch.quantity for ch in csv.channels] == ["acceleration", "force"]
    assert csv.vehicles[0].source == {}


def test_source_is_read_only_equal_by_value_and_hashable(tests):
    for test in tests.values():
        for record in (test, *test.vehicles, *test.channels):
            with pytest.raises(TypeError):
                record.source["new"] = 1  # type: ignore[index]
            assert not hasattr(record.source, "__setitem__")
        hash(test)  # frozen records holding a Source stay hashable
    assert Source({"a": 1}, b=2) == {"a": 1, "b": 2} == Source([("a", 1), ("b", 2)])
    assert hash(Source(a=(1, 2))) == hash(Source(a=(1, 2)))


# --------------------------------------------------------------------------- loading


def test_a_test_hands_itself_to_its_loader(tests):
    """The loader holds the files, not the test: a replaced Test loads with its own values."""
    for test in tests.values():
        assert not any(isinstance(v, IOTest) for v in vars(test.loader).values())
        vehicles = tuple(dataclasses.replace(v, test_mass_kg=999.0) for v in test.vehicles)
        heavier = dataclasses.replace(test, vehicles=vehicles, test_id=77)
        curve = next(ch.curve for ch in test.channels if ch.vehicle_number >= 1)
        trace = heavier.trace(curve)
        assert trace.vehicle_mass_kg == 999.0 and trace.test_id == 77
        assert test.trace(curve).vehicle_mass_kg != 999.0


def test_a_test_without_a_loader_says_so():
    bare = IOTest(None, "t", None, "", None, None, (), (), path="/x/h.EV5")
    with pytest.raises(DataError) as info:
        bare.trace(1)
    assert info.value.kind is DataKind.MISSING
    check_error(info.value, "h.EV5", None)


# --------------------------------------------------------------------------- one opener


def test_one_opener_for_folder_zip_and_file(tmp_path):
    header = write_ev5(tmp_path / "ev5", ev5_spec())
    ev5_zip = tmp_path / "ev5.zip"
    with zipfile.ZipFile(ev5_zip, "w") as zf:
        for p in sorted(header.parent.iterdir()):
            zf.write(p, f"v12345/{p.name}")
    mme = write_mme(tmp_path, mme_spec())
    mme_zip = zip_folder(mme, tmp_path / "mme.zip")
    for layout, folder, archive, file in (
        (ev5_module.LAYOUT, header.parent, ev5_zip, header),
        (mme_module.LAYOUT, mme, mme_zip, mme / "T0815.mme"),
    ):
        refs = [open_archive(p, layout) for p in (folder, archive, file)]
        names = [a.display(ref) for a, ref in refs]
        assert names[0] == names[2] == file.name and names[1] == f"{archive.name}!{file.name}"
    # the text reader goes through the same opener: a file, or the one text file of a folder or zip
    (tmp_path / "csv").mkdir()
    (tmp_path / "csv" / "sled.csv").write_text(CSV)
    (tmp_path / "csv" / "notes.md").write_text("not data")
    with zipfile.ZipFile(tmp_path / "csv.zip", "w") as zf:
        zf.write(tmp_path / "csv" / "sled.csv", "export/sled.csv")
    by_file, by_folder, by_zip = (
        read_csv(p) for p in (tmp_path / "csv" / "sled.csv", tmp_path / "csv", tmp_path / "csv.zip")
    )
    assert by_file == by_folder == by_zip and by_zip.title == "sled"
    assert by_file.trace(1) == by_zip.trace(1) and by_zip.trace(1).source.endswith("!export/sled.csv")
    (tmp_path / "csv" / "other.txt").write_text(CSV)
    with pytest.raises(DataError) as info:
        read_csv(tmp_path / "csv")
    assert info.value.kind is DataKind.AMBIGUOUS and "several text files" in str(info.value)


def test_every_reader_opens_through_the_archive_module():
    for name in READERS:
        tree = ast.parse((IO / name).read_text(encoding="utf-8"))
        imported = {
            node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.level == 1
        }
        calls = {
            node.func.id
            for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        }
        defined = {node.name for node in ast.walk(tree) if isinstance(node, ast.FunctionDef | ast.ClassDef)}
        assert "archive" in imported and "open_archive" in calls, name
        assert not defined & {"_open_source", "_Fields", "Folder", "Zip", "_Source"}, name
        assert not any(
            isinstance(node, ast.Import) and node.names[0].name == "zipfile" for node in ast.walk(tree)
        )
    for layout in (ev5_module.LAYOUT, mme_module.LAYOUT, text_module.LAYOUT):
        assert layout.suffixes and all(s == s.lower() for s in layout.suffixes)


# --------------------------------------------------------------------------- errors


def test_data_error_is_a_jaxcrash_error_with_a_kind():
    err = DataError("v1.EV5", "truncated  header:\n no END", 12, DataKind.MALFORMED)
    assert isinstance(err, JaxcrashError) and isinstance(err, ValueError)
    assert str(err) == "v1.EV5:12: truncated header: no END"
    assert (err.file, err.line, err.problem, err.kind) == (
        "v1.EV5",
        12,
        "truncated header: no END",
        DataKind.MALFORMED,
    )
    assert str(DataError("x.csv", "empty file", kind=DataKind.MISSING)) == "x.csv: empty file"
    assert DataError("x", "y").kind is DataKind.UNUSABLE  # callers that name no kind
    copy = pickle.loads(pickle.dumps(err))
    assert (str(copy), copy.kind, copy.line) == (str(err), err.kind, 12)
    assert {k.value for k in DataKind} == {k.name.lower() for k in DataKind}


@pytest.mark.parametrize(
    "make, kind",
    [
        (lambda p: read_ev5(p / "nope"), DataKind.MISSING),
        (lambda p: read_test(p / "x.bin"), DataKind.UNSUPPORTED),
        (lambda p: read_mme(p / "x.txt"), DataKind.UNSUPPORTED),
        (lambda p: read_ev5(p / "crc.zip"), DataKind.UNREADABLE),
        (lambda p: read_ev5(p / "two"), DataKind.AMBIGUOUS),
        (lambda p: read_csv(p / "bad.csv"), DataKind.MALFORMED),
        (lambda p: read_csv(p / "nounit.csv"), DataKind.UNITS),
        (lambda p: read_csv(p / "ok.csv", vehicle_mass_kg=1e9), DataKind.IMPLAUSIBLE),
        (lambda p: read_ev5(p / "ev5").trace(99), DataKind.MISSING),
    ],
    ids=[
        "missing",
        "unsupported",
        "not-a-header",
        "unreadable",
        "ambiguous",
        "malformed",
        "units",
        "implausible",
        "curve",
    ],
)
def test_readers_raise_the_kind_of_the_failure(tmp_path, make, kind):
    (tmp_path / "x.bin").write_bytes(b"\x00\x01")
    (tmp_path / "x.txt").write_text("hello")
    with zipfile.ZipFile(tmp_path / "crc.zip", "w", zipfile.ZIP_STORED) as zf:
        zf.writestr("v1.EV5", "----- EV5 -----\n" * 20)
    damaged = bytearray((tmp_path / "crc.zip").read_bytes())
    damaged[60] ^= 0xFF  # inside the member's data: its CRC no longer matches
    (tmp_path / "crc.zip").write_bytes(bytes(damaged))
    (tmp_path / "two").mkdir()
    (tmp_path / "two" / "a.EV5").write_text("")
    (tmp_path / "two" / "b.ev5").write_text("")
    (tmp_path / "bad.csv").write_text("time (s), a (g)\n0, 1\n0.1, x\n")
    (tmp_path / "nounit.csv").write_text("time (s), a\n0, 1\n0.1, 2\n")
    (tmp_path / "ok.csv").write_text(CSV)
    write_ev5(tmp_path / "ev5", ev5_spec())
    with pytest.raises(DataError) as info:
        make(tmp_path)
    assert info.value.kind is kind, str(info.value)
    assert "\n" not in str(info.value)


def test_every_data_error_raised_in_io_names_its_kind():
    """Each ``DataError(...)`` built inside jaxcrash/io passes a kind (4th argument or kind=)."""
    missing = []
    for path in sorted(IO.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            named = isinstance(node, ast.Call) and getattr(node.func, "id", None) == "DataError"
            if named and len(node.args) < 4 and not any(k.arg == "kind" for k in node.keywords):
                missing.append(f"{path.name}:{node.lineno}")
    assert not missing, missing


# --------------------------------------------------------------------------- import graph


def _local_imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            out.add(node.module or "__init__")
    return out


def test_io_imports_form_no_cycle():
    graph = {p.stem: _local_imports(p) for p in IO.glob("*.py") if p.stem != "__init__"}
    assert "ev5" not in graph["_source"]  # the cycle the review found

    def visit(node: str, trail: tuple[str, ...]) -> None:
        assert node not in trail, " -> ".join((*trail, node))
        for nxt in graph.get(node, ()):
            visit(nxt, (*trail, node))

    for module in graph:
        visit(module, ())


@pytest.mark.parametrize("module", sorted(p.stem for p in IO.glob("*.py") if p.stem != "__init__"))
def test_each_io_module_imports_alone(module):
    """In a fresh interpreter, one io module imports first and alone: the packages ``jaxcrash`` and
    ``jaxcrash.io`` are bare (their ``__init__`` not run), so nothing imported earlier can hide
    a cycle, and the module loads only what it imports itself, nothing above the io layer."""
    code = f"""
import importlib, sys, types
for name, path in (("jaxcrash", {str(IO.parent)!r}), ("jaxcrash.io", {str(IO)!r})):
    package = types.ModuleType(name)
    package.__path__ = [path]
    sys.modules[name] = package
importlib.import_module("jaxcrash.io.{module}")
loaded = sorted(m for m in sys.modules if m.startswith("jaxcrash."))
above = [m for m in loaded if m.split(".")[1] not in ("io", "units", "limits", "errors")]
assert not above, above
assert "jax" not in sys.modules
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
