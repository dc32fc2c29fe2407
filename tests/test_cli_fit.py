"""CLI layer: ``jaxcrash fit`` (a channel, or a stored case) and the fitting demo, on NHTSA test
10146 and on generated files: JSON keys, the committed case results reproduced, exit status 2
for bad input and 3 for a fit that does not converge. In-process through ``cli.main`` (compiled
fits are shared), except the demo, which runs as a user runs it."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from data_root import REPO, nhtsa_test_dir

from jaxcrash.app.cli import main
from jaxcrash.fit import fittable_models

CASE = REPO / "fits" / "v10146-crossmembers.toml"
FIT_KEYS = ("model", "params", "stderr", "derived", "rmse_g", "iso18571", "converged", "iterations")


def _run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


@pytest.fixture(scope="module")
def folder():
    return nhtsa_test_dir(10146)


def test_case_reproduces_the_committed_results(capsys, folder, monkeypatch):
    monkeypatch.setenv("JAXCRASH_DATA", str(folder.parents[1]))
    status, out, err = _run(capsys, "fit", str(CASE), "--json")
    assert status == 0, err
    document = json.loads(out)
    committed = json.loads((REPO / "fits" / "v10146-crossmembers.json").read_text(encoding="utf-8"))
    assert document["test"] == committed["test"] == 10146
    assert list(document["fits"]) == list(committed["fits"]) == fittable_models()
    for name, fit in document["fits"].items():
        for key in FIT_KEYS:
            assert key in fit, (name, key)
        assert fit["converged"], name
        for parameter, value in fit["params"].items():
            assert value == pytest.approx(committed["fits"][name]["params"][parameter], rel=1e-6), (
                name,
                parameter,
            )
        assert fit["rmse_g"] == pytest.approx(committed["fits"][name]["rmse_g"], rel=1e-6)
        assert 0 <= fit["iso18571"]["overall"] <= 1
    # Under the default objective the test's own kinematics hold for every model whose form can
    # rebound (issue 14): ΔV within 5 % and X within 10 % of the measured (the impulse and the
    # double integral of the pulse); Campbell's plastic spring cannot, and its report says why.
    measured = document["measured"]
    for name, fit in document["fits"].items():
        derived = fit["derived"]
        delta_v = derived["delta_v"]["value"] / measured["delta_v_mps"] - 1
        crush = derived["dynamic_crush"]["value"] / measured["dynamic_crush_m"] - 1
        assert abs(crush) < 0.10, (name, crush)
        if name == "campbell":
            assert fit["largest_discrepancy"]["quantity"] in ("delta_v", "restitution")
            assert "plastic" in fit["largest_discrepancy"]["note"]
        else:
            assert abs(delta_v) < 0.05, (name, delta_v)
        for key, sigma in fit["discrepancy_sigma"].items():
            combined = math.hypot(derived[key]["stderr"], fit["measured"][key]["stderr"])
            assert sigma == pytest.approx((derived[key]["value"] - fit["measured"][key]["value"]) / combined)
    # --json prints and writes nothing beside the case.
    assert "wrote" not in out


def test_fit_one_channel_json_and_plot(capsys, folder, tmp_path):
    plot = tmp_path / "fit.png"
    status, out, err = _run(
        capsys,
        "fit",
        str(folder),
        "--channel",
        "93",
        "--channel",
        "94",
        "--model",
        "halfsine",
        "--json",
        "--plot",
        str(plot),
    )
    assert status == 0, err
    document = json.loads(out)
    for key in FIT_KEYS:
        assert key in document
    assert document["model"] == "halfsine" and document["channels"] == [93, 94]
    # ΔV of the fitted half-sine is its own closed form 2PT/π (3.98), in the derived block.
    p, t = document["params"]["P"], document["params"]["T"]
    assert document["derived"]["delta_v"]["value"] == pytest.approx(-2 * p * t / math.pi, rel=1e-9)
    assert plot.read_bytes().startswith(b"\x89PNG")
    assert f"wrote {plot}" in err


def test_fit_table_lists_every_model(capsys, folder):
    status, out, err = _run(capsys, "fit", str(folder), "--channel", "93", "--window", "0", "0.12")
    assert status == 0, err
    first_words = {line.split()[0] for line in out.splitlines() if line.strip()}
    assert set(fittable_models()) | {"measured"} <= first_words
    assert "0.0–120.0 ms" not in out  # the per-fit report is printed only for a single model


def test_fixed_parameter(capsys, folder):
    status, out, err = _run(
        capsys, "fit", str(folder), "--channel", "93", "--model", "halfsine", "--fix", "T=0.1", "--json"
    )
    assert status == 0, err
    document = json.loads(out)
    assert document["params"]["T"] == 0.1 and document["free"] == ["P"] and document["stderr"]["T"] == 0.0


def test_non_convergence_exits_3_with_its_reason(capsys, folder):
    status, out, err = _run(
        capsys, "fit", str(folder), "--channel", "93", "--model", "triangular", "--max-steps", "1"
    )
    assert status == 3
    assert "did not converge" in err and "triangular" in err and "maximum number of steps" in err
    assert "NO" in out  # the table shows it too


def _one_line_error(status, out, err, *fragments):
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jaxcrash: error: ") and "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def test_bad_input(capsys, folder, tmp_path):
    _one_line_error(*_run(capsys, "fit", str(folder), "--channel", "93", "--model", "nosuch"), "nosuch")
    _one_line_error(
        *_run(capsys, "fit", str(folder), "--channel", "93", "--window", "0.2", "0.5"), "outside the record"
    )
    _one_line_error(*_run(capsys, "fit", str(folder)), "--channel")
    _one_line_error(*_run(capsys, "fit", str(folder), "--channel", "93", "--fix", "T=fast"), "NAME=VALUE")
    bad_case = tmp_path / "bad.toml"
    bad_case.write_text("title = 'no test table'\n", encoding="utf-8")
    _one_line_error(*_run(capsys, "fit", str(bad_case)), "bad.toml", "[test]")
    csv = tmp_path / "sled.csv"
    t = np.arange(-0.01, 0.2, 1e-4)
    accel = np.where((t >= 0) & (t < 0.09), -30 * np.sin(np.pi * t / 0.09), 0.0)
    csv.write_text("time (s),accel (g)\n" + "\n".join(f"{a:.6f},{b:.6f}" for a, b in zip(t, accel)) + "\n")
    _one_line_error(
        *_run(capsys, "fit", str(csv), "--channel", "1", "--model", "kelvin", "--speed-kmh", "56"),
        "kelvin",
        "mass",
    )
    plot = tmp_path / "out" / "fit.png"
    _one_line_error(
        *_run(capsys, "fit", str(folder), "--channel", "93", "--plot", str(plot)), "does not exist"
    )
    assert set(tmp_path.iterdir()) == {bad_case, csv}  # nothing written by the failed commands


def test_synthetic_demo_is_labelled(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("JAXCRASH_DATA", str(tmp_path / "empty"))
    plot = tmp_path / "demo.png"
    status, out, err = _run(capsys, "demo", "--plot", str(plot), "--json", str(tmp_path / "demo.json"))
    assert status == 0, err
    assert out.startswith("SYNTHETIC")
    document = json.loads((tmp_path / "demo.json").read_text(encoding="utf-8"))
    assert document["test"].startswith("SYNTHETIC")
    assert list(document["fits"]) == fittable_models()
    assert plot.read_bytes().startswith(b"\x89PNG")


def test_demo_fits_test_10146(folder, tmp_path):
    env = dict(os.environ, JAXCRASH_DATA=str(folder.parents[1]))
    plot = tmp_path / "demo.png"
    completed = subprocess.run(
        [sys.executable, "-m", "jaxcrash", "demo", "--plot", str(plot)],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        cwd=tmp_path,
    )
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.startswith("NHTSA test 10146")
    first_words = {line.split()[0] for line in completed.stdout.splitlines() if line.strip()}
    assert set(fittable_models()) <= first_words
    assert plot.is_file()


def test_iso_mme_test_end_to_end(capsys, tmp_path):
    """An ISO-MME test written from the documented layout: ``jaxcrash pulse`` measures its
    half-sine (ΔV = 2PT/π) and ``jaxcrash fit`` recovers P and T (3.98)."""
    from test_mme import write_mme

    rate, peak_g, duration = 10_000, 35.0, 0.085
    t = np.arange(-200, 2000) / rate
    accel_g = np.where((t >= 0) & (t <= duration), -peak_g * np.sin(np.pi * t / duration), 0.0)
    spec = dict(
        name="HS01",
        velocity_style="kmh",
        objects=[dict(number=1, name="Sled", mass=1200, speed_kmh=64.0)],
        channels=[
            dict(
                number=1,
                unit="g",
                rate=rate,
                dt=1 / rate,
                t0=float(t[0]),
                n=t.size,
                code="10VEHC000000ACXP",
                obj=1,
                loc="VEHC",
                axis="X",
                name="VEHICLE CG X",
                values=[float(a) for a in accel_g],
            )
        ],
    )
    folder = write_mme(tmp_path, spec)
    status, out, err = _run(capsys, "pulse", str(folder), "--channel", "1", "--cfc", "none", "--json")
    assert status == 0, err
    pulse = json.loads(out)
    assert pulse["impact_speed_kmh"] == pytest.approx(64.0) and pulse["mass_kg"] == 1200
    assert pulse["delta_v_mps"] == pytest.approx(-2 * peak_g * 9.80665 * duration / math.pi, rel=1e-4)
    status, out, err = _run(
        capsys, "fit", str(folder), "--channel", "1", "--cfc", "none", "--model", "halfsine", "--json"
    )
    assert status == 0, err
    fit = json.loads(out)
    assert fit["params"]["P"] == pytest.approx(peak_g * 9.80665, rel=1e-6)
    assert fit["params"]["T"] == pytest.approx(duration, rel=1e-6)


def test_refusals_keep_their_kind(monkeypatch):
    """When no model can be fitted, the one error says why in the refusals' kind (mixed kinds:
    a setup error), and its text is the refusals' own."""
    from jaxcrash.app import fitting
    from jaxcrash.fit import FitError, FitKind

    def refuse(kind_of):
        def fit_pulse(pulse, name, **options):
            raise FitError(f"{name}: refused", kind_of(name))

        return fit_pulse

    monkeypatch.setattr(fitting, "fit_pulse", refuse(lambda name: FitKind.WINDOW))
    with pytest.raises(FitError) as error:
        fitting._fit_all(None, ["halfsine", "triangular"], fixed={})
    assert error.value.kind is FitKind.WINDOW
    assert str(error.value) == "halfsine: halfsine: refused; triangular: triangular: refused"
    monkeypatch.setattr(
        fitting, "fit_pulse", refuse(lambda name: FitKind.WINDOW if name == "halfsine" else FitKind.DATA)
    )
    with pytest.raises(FitError) as error:
        fitting._fit_all(None, ["halfsine", "triangular"], fixed={})
    assert error.value.kind is FitKind.SETUP
