"""CLI layer on measured data: ``jaxcrash info`` and ``jaxcrash pulse`` on NHTSA test 10146,
and their bad-input paths (one line naming the file, exit status 2, nothing written, inputs
untouched). Most calls go through ``cli.main`` in-process; one runs the installed module in a
subprocess, as a user would."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest
from data_root import nhtsa_test_dir

from jaxcrash.app.cli import main
from jaxcrash.io import read_ev5
from jaxcrash.signal import barrier_force, condition
from jaxcrash.units import STANDARD_GRAVITY

PULSE_KEYS = (
    "test",
    "channels",
    "sample_rate_hz",
    "cfc",
    "impact_speed_mps",
    "mass_kg",
    "peak_accel_g",
    "time_of_peak_s",
    "delta_v_mps",
    "t_dynamic_crush_s",
    "dynamic_crush_m",
    "restitution",
    "centroid_time_s",
    "olc_g",
)


@pytest.fixture(scope="module")
def folder():
    return nhtsa_test_dir(10146)


def _fingerprint(folder):
    names = ("v10146.EV5", "v10146.093", "v10146.094", "v10146.107")
    return {
        name: ((folder / name).stat().st_mtime_ns, hashlib.sha256((folder / name).read_bytes()).hexdigest())
        for name in names
    }


def _run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_info_json(capsys, folder):
    status, out, err = _run(capsys, "info", str(folder), "--json")
    assert status == 0, err
    document = json.loads(out)
    assert document["test"] == 10146
    assert document["total_curves"] == 634 and len(document["channels"]) == 634
    (vehicle,) = document["vehicles"]
    assert vehicle["test_mass_kg"] == 1719.0
    assert vehicle["speed_kmh"] == pytest.approx(57.09)
    curve_96 = next(ch for ch in document["channels"] if ch["curve"] == 96)
    assert curve_96["valid_until_s"] == pytest.approx(0.067) and curve_96["status"] == "CF"
    assert document["barrier"]["rigidity"] == "R"


def test_info_text(capsys, folder):
    status, out, _ = _run(capsys, "info", str(folder))
    assert status == 0
    assert "Test 10146" in out and "1719 kg" in out and "57.09 km/h" in out
    assert "634 listed" in out
    assert any(line.split()[:1] == ["93"] and "CROSSMEMBER" in line for line in out.splitlines())


def test_pulse_json_and_plot_in_a_subprocess(folder, tmp_path):
    before = _fingerprint(folder)
    plot = tmp_path / "pulse.png"
    completed = subprocess.run(
        [
            sys.executable,
            "-m",
            "jaxcrash",
            "pulse",
            str(folder),
            "--channel",
            "93",
            "--channel",
            "94",
            "--cfc",
            "60",
            "--json",
            "--plot",
            str(plot),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert completed.returncode == 0, completed.stderr
    document = json.loads(completed.stdout)
    for key in PULSE_KEYS:
        assert key in document, key
    assert document["channels"] == [93, 94] and document["cfc"] == 60
    assert document["sample_rate_hz"] == pytest.approx(10000.0)
    assert document["mass_kg"] == 1719.0
    # The same numbers as the library computes in-process.
    test = read_ev5(folder)
    pulse = condition([test.trace(93), test.trace(94)], cfc=60)
    assert document["delta_v_mps"] == pytest.approx(pulse.metrics["delta_v"], rel=1e-9)
    assert document["peak_accel_g"] == pytest.approx(pulse.metrics["peak_accel"] / STANDARD_GRAVITY, rel=1e-9)
    assert document["olc_g"] == pytest.approx(pulse.metrics["olc"] / STANDARD_GRAVITY, rel=1e-9)
    barrier = barrier_force(test, cfc=60)
    assert document["barrier"]["peak_force_n"] == pytest.approx(barrier.peak_force_n, rel=1e-9)
    assert plot.read_bytes().startswith(b"\x89PNG\r\n\x1a\n") and plot.stat().st_size > 20_000
    assert _fingerprint(folder) == before


def test_pulse_text(capsys, folder):
    status, out, err = _run(capsys, "pulse", str(folder), "--channel", "93", "--cfc", "180")
    assert status == 0, err
    assert "CFC 180" in out and "delta-V" in out and "OLC" in out and "load cells" in out


def _assert_one_line_error(status, out, err, *fragments):
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jaxcrash: error: "), err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def test_missing_path(capsys, tmp_path):
    missing = tmp_path / "v99999"
    _assert_one_line_error(*_run(capsys, "info", str(missing)), "v99999")


def test_unknown_channel(capsys, folder):
    _assert_one_line_error(*_run(capsys, "pulse", str(folder), "--channel", "9999"), "v10146", "9999")


def test_listed_curve_without_file(capsys, folder):
    _assert_one_line_error(
        *_run(capsys, "pulse", str(folder), "--channel", "1"), "v10146.EV5:", "curve 1", "absent"
    )


def test_force_channel_is_not_a_pulse(capsys, folder):
    _assert_one_line_error(
        *_run(capsys, "pulse", str(folder), "--channel", "107"), "v10146.107", "not acceleration"
    )


def test_unwritable_plot_writes_nothing(capsys, folder, tmp_path):
    target = tmp_path / "no" / "such" / "pulse.png"
    _assert_one_line_error(
        *_run(capsys, "pulse", str(folder), "--channel", "93", "--plot", str(target)), "does not exist"
    )
    assert not (tmp_path / "no").exists()


def test_plot_must_be_png(capsys, folder, tmp_path):
    _assert_one_line_error(
        *_run(capsys, "pulse", str(folder), "--channel", "93", "--plot", str(tmp_path / "pulse.pdf")), ".png"
    )
    assert list(tmp_path.iterdir()) == []


def _write_csv(path, t, accel_g):
    rows = "\n".join(f"{ti:.6f},{ai:.6f}" for ti, ai in zip(t, accel_g))
    path.write_text(f"time (s),sled accel (g)\n{rows}\n", encoding="utf-8")


def test_pulse_of_a_csv_half_sine(capsys, tmp_path):
    # A 40 g, 90 ms half-sine from 56 km/h: ΔV = 2PT/π; unfiltered, so the closed form holds.
    t = np.arange(-0.01, 0.2, 1e-4)
    accel_g = np.where((t >= 0) & (t <= 0.09), -40 * np.sin(np.pi * t / 0.09), 0.0)
    path = tmp_path / "sled.csv"
    _write_csv(path, t, accel_g)
    status, out, err = _run(
        capsys, "pulse", str(path), "--channel", "1", "--cfc", "none", "--speed-kmh", "80", "--json"
    )
    assert status == 0, err
    document = json.loads(out)
    assert document["peak_accel_g"] == pytest.approx(-40.0, rel=1e-4)
    assert document["delta_v_mps"] == pytest.approx(-2 * 40 * STANDARD_GRAVITY * 0.09 / np.pi, rel=1e-4)
    assert document["impact_speed_kmh"] == pytest.approx(80.0)
    assert document["mass_kg"] is None


def test_csv_without_impact_speed(capsys, tmp_path):
    path = tmp_path / "sled.csv"
    _write_csv(path, np.arange(-0.01, 0.1, 1e-4), np.zeros(1100))
    _assert_one_line_error(*_run(capsys, "pulse", str(path), "--channel", "1"), "sled.csv", "impact speed")


def test_csv_record_too_short_for_the_filter(capsys, tmp_path):
    path = tmp_path / "short.csv"
    _write_csv(path, np.arange(-0.0005, 0.0005, 1e-4), np.zeros(10))
    _assert_one_line_error(
        *_run(capsys, "pulse", str(path), "--channel", "1", "--speed-kmh", "50"), "short.csv", "too short"
    )


def test_csv_non_numeric_sample_names_the_line(capsys, tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("time (s),accel (g)\n0.0,1.0\n0.0001,abc\n", encoding="utf-8")
    before = path.read_bytes()
    _assert_one_line_error(
        *_run(capsys, "pulse", str(path), "--channel", "1", "--speed-kmh", "50"), "bad.csv:3"
    )
    assert path.read_bytes() == before
