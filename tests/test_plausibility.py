"""Plausibility of what jaxcrash reports: a physically meaningless number is never a result.

- readers: samples finite in SI, header masses and speeds in range (a struck vehicle at rest
  keeps speed 0), any OSError on the path a one-line DataError;
- pulses: metrics that break the physics of a barrier impact are findings and undefined, in
  the library, the text and the JSON;
- fits: a pulse that never decelerates, contradicts its impact speed, or a window without
  pulse is refused; a fit whose optimum is no physics is not converged, alike in fit and
  fit_batch; every model's start lies strictly inside its bounds.

Oracles: NHTSA test 10146 (57.09 km/h into a rigid barrier; ΔV = ∫a does not depend on v0),
the models' closed forms (ΔV = 2PT/π for a half-sine, 3.98; ε = |ΔV|/v0 − 1, 3.76; Kelvin
t_X, 3.70), IEEE overflow and the operating system's own errors.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import math
import os

import jax
import numpy as np
import pytest
from data_root import nhtsa_test_dir
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reader_errors import check_error
from test_ev5 import make_spec as ev5_spec
from test_ev5 import write_ev5
from test_mme import channel_lines, field, write_mme
from test_mme import make_spec as mme_spec

import jaxcrash
from jaxcrash.app.cli import main
from jaxcrash.app.measured import pulse_document, pulse_text
from jaxcrash.fit import REASONS, FitError, fit_arrays, fittable_models
from jaxcrash.io import DataError, read_csv, read_ev5, read_mme, read_test
from jaxcrash.limits import MASS_RANGE_KG, SPEED_RANGE_MPS
from jaxcrash.models import get as get_model
from jaxcrash.models import halfsine
from jaxcrash.signal import condition, pulse_check, pulse_metrics
from jaxcrash.signal.plausibility import RESTITUTION_TOLERANCE

G = 9.80665  # m/s² per g (independent of jaxcrash.units)
KMH = 1.0 / 3.6
#: Finite as written, infinite once multiplied by g: 1e308 × 9.80665 > 1.8e308.
OVERFLOWING_G = 1e308
#: A short synthetic record (−20 to 250 ms at 5 kHz) for the fits: few samples, quick compiles.
T_SHORT = np.arange(-100, 1250) / 5000.0
V0 = 15.6  # m/s


def one_line(error) -> str:
    message = str(error.value)
    assert message and "\n" not in message, message
    return message


@pytest.fixture(scope="module")
def folder():
    return nhtsa_test_dir(10146)


@pytest.fixture(scope="module")
def camry(folder):
    return read_ev5(folder)


@pytest.fixture(scope="module")
def crossmember(camry):
    """Curve 93 (left rear-seat crossmember, X), CFC 60, at the header's 57.09 km/h."""
    return condition(camry.trace(93), cfc=60)


def _halfsine(peak, duration, t=T_SHORT, v0=V0):
    return np.asarray(halfsine.response(halfsine.Params(P=peak, T=duration), t, v0=v0)[2])


# --------------------------------------------------------------------------- 1. finite in, finite out


def test_ev5_sample_overflowing_in_si_names_file_curve_and_line(tmp_path):
    with np.errstate(over="ignore"):
        assert np.isinf(np.float64(OVERFLOWING_G) * G)  # the premise: finite in g, not in m/s²
    spec = ev5_spec(n=20)
    spec["channels"][0]["values"][5] = OVERFLOWING_G  # a G'S channel, written on line 6
    write_ev5(tmp_path / "gen", spec)
    with pytest.raises(DataError) as info:
        read_ev5(tmp_path / "gen").trace(1)
    message = check_error(info.value, "v12345.001", 6)
    assert "curve 1" in message and "not finite" in message


def test_mme_sample_overflowing_in_si_names_file_channel_and_line(tmp_path):
    spec = mme_spec(n_channels=1)
    channel = spec["channels"][0]
    channel.update(unit="g", n=8, values=[0.5] * 8)
    channel["values"][3] = OVERFLOWING_G
    line = len(channel_lines(channel)) - len(channel["values"]) + 4  # the fourth sample
    with pytest.raises(DataError) as info:
        read_mme(write_mme(tmp_path, spec)).trace(1)
    message = check_error(info.value, "T0815.001", line)
    assert "channel 1" in message and "not finite" in message


def test_csv_sample_overflowing_in_si_names_file_column_and_line(tmp_path):
    path = tmp_path / "big.csv"
    rows = [f"{k * 1e-4:.4f},{OVERFLOWING_G if k == 4 else 0.5!r}" for k in range(8)]
    path.write_text("time (s),accel (g)\n" + "\n".join(rows) + "\n")
    with pytest.raises(DataError) as info:
        read_csv(path).trace(1)
    message = check_error(info.value, "big.csv", 6)  # header on line 1, sample k = 4 on line 6
    assert "column 2 (accel)" in message and "not finite" in message


def test_samples_that_overflow_in_conditioning_are_refused(tmp_path):
    """Every sample finite in SI (1.5e308 m/s²), but their sum over the bias window is not."""
    big = 1.5e308 / G
    with np.errstate(over="ignore"):
        assert np.isfinite(big * G) and np.isinf(np.sum(np.full(100, big * G)))
    path = tmp_path / "huge.csv"
    rows = [f"{k * 1e-4:.4f},{big!r}" for k in range(-200, 800)]
    path.write_text("time (s),accel (g)\n" + "\n".join(rows) + "\n")
    trace = read_csv(path, impact_speed_mps=V0).trace(1)
    with pytest.raises(DataError) as info:
        condition(trace, cfc=None)
    assert "overflows" in check_error(info.value, "huge.csv", None)


# --------------------------------------------------------------------------- 2. header masses and speeds


def _header_line(header, startswith: str) -> int:
    return next(i for i, line in enumerate(header.read_text().splitlines(), 1) if line.startswith(startswith))


@pytest.mark.parametrize(
    "key, value, field_name",
    [
        ("mass", 0, "VEHTWT"),
        ("mass", 1e300, "VEHTWT"),
        ("speed_kmh", 1e300, "VEHSPD"),
        ("speed_kmh", -50.0, "VEHSPD"),
    ],
)
def test_ev5_absurd_vehicle_mass_or_speed(tmp_path, key, value, field_name):
    spec = ev5_spec()
    spec["vehicles"][0][key] = value
    header = write_ev5(tmp_path / "gen", spec)
    with pytest.raises(DataError) as info:
        read_ev5(header)
    message = check_error(info.value, "v12345.EV5", _header_line(header, "1|16|03|"))
    assert field_name in message and "accepted" in message


def test_ev5_absurd_closing_speed(tmp_path):
    header = write_ev5(tmp_path / "gen", ev5_spec())
    lines = header.read_text().splitlines()
    row = lines.index("----- TEST -----") + 1
    fields = lines[row].split("|")
    fields[14] = "1e300"  # CLSSPD, km/h
    lines[row] = "|".join(fields)
    header.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError) as info:
        read_ev5(header)
    assert "CLSSPD" in check_error(info.value, "v12345.EV5", row + 1)


def test_a_negative_impact_speed_is_refused(tmp_path):
    spec = ev5_spec(n_vehicles=2, n=400, nfp=-150)
    write_ev5(tmp_path / "gen", spec)
    test = read_ev5(tmp_path / "gen")
    assert test.vehicles[1].speed_mps == 0.0  # at rest: a legitimate header value
    with pytest.raises(DataError) as info:
        condition(test.trace(2), cfc=None, impact_speed_mps=-3.0)
    assert "no impact speed" in check_error(info.value, "v12345.002", None)


@pytest.mark.parametrize(
    "line_name, value",
    [("Mass test object 1", 0), ("Mass test object 1", 1e300), ("Velocity test object 1", 1e300)],
)
def test_mme_absurd_mass_or_velocity(tmp_path, line_name, value):
    spec = mme_spec()
    folder = write_mme(tmp_path, spec)
    header = folder / "T0815.mme"
    lines = header.read_text().splitlines()
    row = next(i for i, line in enumerate(lines) if line.startswith(line_name))
    lines[row] = field(line_name, value)
    header.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError) as info:
        read_mme(folder)
    assert line_name in check_error(info.value, "T0815.mme", row + 1)


@pytest.mark.parametrize(
    "option, value",
    [
        ("vehicle_mass_kg", 1e300),
        ("vehicle_mass_kg", 0.0),
        ("impact_speed_mps", math.inf),
        ("impact_speed_mps", 1e300),
    ],
)
def test_csv_absurd_mass_or_speed_option(tmp_path, option, value):
    path = tmp_path / "sled.csv"
    path.write_text("time (s),accel (g)\n0.0,1.0\n0.0001,1.0\n")
    with pytest.raises(DataError) as info:
        read_csv(path, **{option: value})
    assert option in check_error(info.value, "sled.csv", None)


@pytest.mark.parametrize(
    "override",
    [
        {"impact_speed_mps": math.inf},
        {"impact_speed_mps": 1e-300 * KMH},
        {"impact_speed_mps": math.nan},
        {"impact_speed_mps": 2 * SPEED_RANGE_MPS[1]},
        {"mass_kg": 1e300},
        {"mass_kg": 0.0},
        {"mass_kg": MASS_RANGE_KG[0] / 2},
    ],
)
def test_condition_refuses_overrides_out_of_range(camry, override):
    with pytest.raises(DataError) as info:
        condition(camry.trace(93), cfc=60, **override)
    message = check_error(info.value, "v10146.093", None)
    assert ("impact speed" if "impact_speed_mps" in override else "mass") in message


def test_fit_refuses_speeds_and_masses_out_of_range():
    accel = _halfsine(350.0, 0.08)
    for v0 in (1e-300, math.inf, math.nan, -V0):
        with pytest.raises(FitError) as error:
            fit_arrays(T_SHORT, accel, "halfsine", v0=v0)
        assert "impact speed" in one_line(error)
    with pytest.raises(FitError) as error:
        fit_arrays(T_SHORT, accel, "kelvin", v0=V0, mass=1e300)
    assert "mass" in one_line(error)
    with pytest.raises(FitError) as error:
        jaxcrash.fit_batch(T_SHORT, np.stack([accel, accel]), v0=[V0, math.inf], model="halfsine")
    assert "trace 1" in one_line(error)


# --------------------------------------------------------------------------- 3. paths the OS refuses


@pytest.mark.parametrize("reader", [read_test, read_ev5, read_mme, read_csv])
@pytest.mark.parametrize("name", ["v" * 300, "v" * 300 + ".EV5", "v" * 300 + "/x.csv"])
def test_a_path_longer_than_the_file_system_allows(tmp_path, reader, name):
    path = tmp_path / name
    with pytest.raises(OSError) as premise:  # what used to escape as a traceback
        path.is_dir()
    assert premise.value.errno == errno.ENAMETOOLONG
    with pytest.raises(DataError) as info:
        reader(path)
    message = check_error(info.value, info.value.file, None)
    assert path.name[:40] in info.value.file and os.strerror(errno.ENAMETOOLONG) in message


# --------------------------------------------------------------------------- 4. pulse plausibility


def test_10146_at_its_own_speed_is_plausible(crossmember):
    """|ΔV| ≈ 65 km/h from 57.09 km/h: between v0 and 2·v0, as a rebound from a barrier is."""
    v0, delta_v = crossmember.impact_speed_mps, crossmember.metrics["delta_v"]
    assert v0 < -delta_v < 2 * v0
    check = crossmember.check
    assert check.findings == () and check.undefined == frozenset()
    document = pulse_document(crossmember)
    assert document["warnings"] == [] and document["undefined"] == []
    assert document["restitution"] == pytest.approx(-delta_v / v0 - 1)  # ε = |ΔV|/v0 − 1 (3.76)
    assert "warning" not in pulse_text(crossmember)


def test_a_wrong_impact_speed_is_reported_not_printed(camry, crossmember):
    slow = condition(camry.trace(93), cfc=60, impact_speed_mps=5.0 * KMH)
    # The oracle: ΔV = ∫a, peak and end of pulse do not depend on v0; ε = |ΔV|/v0 − 1 does.
    for key in ("delta_v", "peak_accel", "t_end"):
        assert slow.metrics[key] == pytest.approx(crossmember.metrics[key], rel=1e-9), key
    assert -slow.metrics["delta_v"] > 2 * slow.impact_speed_mps  # so ε > 1: impossible
    check = slow.check
    assert "restitution" in check.rules
    assert {"restitution", "residual_crush", "dynamic_crush", "olc"} <= check.undefined
    assert not {"delta_v", "peak_accel", "t_end"} & check.undefined
    # The text prints "—" in place of the meaningless numbers and says why.
    text = pulse_text(slow)
    results = [line for line in text.splitlines() if "warning:" not in line]
    assert not any(f"{slow.metrics['restitution']:.3f}" in line for line in results)
    assert any(line.strip().startswith("residual crush C") and line.count("—") == 2 for line in results)
    assert sum("warning:" in line for line in text.splitlines()) == len(check.findings)
    assert "impact speed" in check.findings[check.rules.index("restitution")]
    # JSON: null, the key listed as undefined, the findings as warnings.
    document = json.loads(json.dumps(pulse_document(slow), allow_nan=False))
    assert document["restitution"] is None and document["residual_crush_m"] is None
    assert {"restitution", "residual_crush_m"} <= set(document["undefined"])
    assert document["warnings"] == list(check.findings)
    assert document["delta_v_mps"] == pytest.approx(slow.metrics["delta_v"])


def test_the_cli_prints_no_meaningless_pulse_number(capsys, folder):
    status = main(["pulse", str(folder), "--channel", "93", "--speed-kmh", "5"])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert "warning:" in out and "restitution —" in out


def test_a_sign_flipped_channel_never_decelerates(camry):
    trace = camry.trace(93)
    flipped = condition(dataclasses.replace(trace, values=-trace.values), cfc=60)
    # The oracle: the flipped crash speeds the vehicle up by the true |ΔV| (≈ 65 km/h).
    assert np.max(flipped.velocity_mps) - flipped.impact_speed_mps > flipped.impact_speed_mps
    check = flipped.check
    assert check.rules == ("no_deceleration",) and "sign" in check.findings[0]
    assert {"peak_accel", "delta_v", "t_end", "restitution", "olc"} <= check.undefined
    assert "delta_v_record_end" not in check.undefined  # ∫a over the record stays a measurement
    peak_line = next(line for line in pulse_text(flipped).splitlines() if "peak acceleration" in line)
    assert "—" in peak_line


def _metrics_of(accel, t, v0):
    return {key: float(value) for key, value in _jitted_metrics(t, accel, v0).items()}


_jitted_metrics = jax.jit(lambda t, a, v0: pulse_metrics(t, a, v0=v0))


def test_a_record_ending_mid_pulse():
    """A 90 ms half-sine recorded to 70 ms: its deceleration (a < 0 on 0 < t < T) is still on."""
    t = T_SHORT[T_SHORT < 0.07]
    check = pulse_check(_metrics_of(_halfsine(400.0, 0.09, t), t, V0), v0=V0, record_end_s=float(t[-1]))
    assert check.rules == ("record_end",)
    assert {"t_end", "delta_v", "restitution", "residual_crush"} <= check.undefined
    assert "dynamic_crush" not in check.undefined  # reached at 46 ms, inside the record


def test_a_vehicle_that_never_stops():
    """ΔV = 2PT/π = 5.7 m/s < v0 = 15.6 m/s (3.98): the half-sine does not stop the vehicle."""
    metrics = _metrics_of(_halfsine(100.0, 0.09), T_SHORT, V0)
    assert metrics["delta_v"] == pytest.approx(-2 * 100.0 * 0.09 / math.pi, rel=1e-3)
    check = pulse_check(metrics, v0=V0, record_end_s=float(T_SHORT[-1]))
    assert check.rules == ("never_stops",)
    assert {"t_dynamic_crush", "dynamic_crush", "restitution"} <= check.undefined
    assert "delta_v" not in check.undefined


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(eps=st.floats(-0.8, 3.0), duration=st.floats(0.03, 0.15), v0=st.floats(5.0, 30.0))
def test_restitution_finding_matches_the_closed_form(eps, duration, v0):
    """A half-sine of ΔV = v0(1 + ε), P = πΔV/(2T) (3.98): ε beyond 1 is a finding, ε below 0 a
    vehicle that never stops, ε in [0, 1] nothing (the edges left out)."""
    margin = 0.05
    if min(abs(eps), abs(eps - 1.0)) < margin:
        eps += 2 * margin
    peak = math.pi * v0 * (1.0 + eps) / (2.0 * duration)
    check = pulse_check(
        _metrics_of(_halfsine(peak, duration, v0=v0), T_SHORT, v0), v0=v0, record_end_s=float(T_SHORT[-1])
    )
    assert ("restitution" in check.rules) == (eps > 1.0 + RESTITUTION_TOLERANCE)
    assert ("never_stops" in check.rules) == (eps < 0.0)
    if 0.0 < eps < 1.0:
        assert check.findings == ()


# --------------------------------------------------------------------------- 5. fit plausibility


def assert_plausible_if_converged(result):
    """The contract: converged means finite parameters and errors (off a bound), 0 ≤ ε ≤ 1,
    C ≥ 0, |ΔV| ≤ 2·v0 and a pulse that ends within twice the record."""
    if not result.converged:
        assert result.reason
        return
    derived = {key: value for key, (value, _) in result.derived.items()}
    assert all(math.isfinite(value) for value in result.params)
    assert all(math.isfinite(result.stderr[name]) for name in result.free if name not in result.at_bound)
    assert -RESTITUTION_TOLERANCE <= derived["restitution"] <= 1 + RESTITUTION_TOLERANCE
    assert derived["residual_crush"] >= -0.01 * abs(derived["dynamic_crush"])
    assert -derived["delta_v"] <= (2 + RESTITUTION_TOLERANCE) * result.v0_mps
    assert derived["t_end"] <= 2 * result.time_s[-1]


@pytest.mark.parametrize("model", fittable_models())
def test_fit_refuses_a_pulse_that_never_decelerates(camry, model):
    trace = camry.trace(93)
    flipped = condition(dataclasses.replace(trace, values=-trace.values), cfc=None)
    with pytest.raises(FitError) as error:
        jaxcrash.fit(flipped, model)
    assert one_line(error).startswith(
        "v10146.093 (test 10146) curve(s) 93:"
    ) and "never decelerates" in one_line(error)


def test_fit_refuses_step_inputs(camry):
    """A 20 g deceleration that never ends: |ΔV| = 20 g × 0.3 s = 59 m/s > 2·v0 = 32 m/s; and
    the same step upwards, which never decelerates."""
    trace = camry.trace(93)
    step = np.where(trace.time_s >= 0, 20 * G, 0.0)
    assert 20 * G * trace.time_s[-1] > 2 * trace.impact_speed_mps
    for values, words in ((-step, "exceeds 2·v0"), (step, "never decelerates")):
        pulse = condition(dataclasses.replace(trace, values=values), cfc=None)
        for model in ("triangular", "kelvin"):
            with pytest.raises(FitError) as error:
                jaxcrash.fit(pulse, model)
            assert words in one_line(error), one_line(error)


@pytest.mark.parametrize(
    "window, words", [((-0.02, -0.01), "before first contact"), ((0.2, 0.29), "after the end of the pulse")]
)
def test_fit_refuses_a_window_without_pulse(crossmember, window, words):
    assert crossmember.metrics["t_end"] < 0.2  # the oracle: 10146's pulse is over by 200 ms
    for model in fittable_models():
        with pytest.raises(FitError) as error:
            jaxcrash.fit(crossmember, model, window=window)
        assert f"({window[0]:g}, {window[1]:g})" in one_line(error) and words in one_line(error)


@pytest.fixture(scope="module")
def batch_traces():
    """A plausible half-sine (ε = 0.14), one that does not stop the vehicle (ε = −0.63), the
    first sign-flipped, and no pulse at all."""
    good, weak = _halfsine(350.0, 0.08), _halfsine(100.0, 0.09)
    return np.stack([good, weak, -good, np.zeros_like(good)])


def test_fit_batch_applies_the_same_plausibility_as_fit(batch_traces):
    # The acceleration alone: it is what leaves the weak pulse's ε negative.
    batch = jaxcrash.fit_batch(T_SHORT, batch_traces, v0=V0, model="halfsine", objective="pulse")
    assert batch.converged.tolist() == [True, False, False, False]
    assert batch.reason[2] == batch.reason[3] and "never decelerates" in REASONS[int(batch.reason[2])]
    for row in (2, 3):  # the single fit refuses these traces outright
        with pytest.raises(FitError):
            fit_arrays(T_SHORT, batch_traces[row], "halfsine", v0=V0)
    # The weak pulse: fit and batch agree, and the fitted ε (3.98) is negative.
    single = fit_arrays(T_SHORT, batch_traces[1], "halfsine", v0=V0, objective="pulse")
    assert not single.converged and single.reason.startswith(REASONS[int(batch.reason[1])])
    fitted_eps = 2 * single.params.P * single.params.T / (math.pi * V0) - 1
    assert fitted_eps < 0 and "ε" in single.reason
    assert batch.params["P"][1] == pytest.approx(single.params.P, rel=1e-6)
    assert_plausible_if_converged(single)
    # A window before the impact holds no pulse, whichever trace.
    early = jaxcrash.fit_batch(T_SHORT, batch_traces, v0=V0, model="halfsine", window=(-0.02, -0.01))
    assert not early.converged.any()
    assert all(("window" in REASONS[int(code)]) or ("never" in REASONS[int(code)]) for code in early.reason)


def test_a_damper_whose_pulse_never_ends_is_not_converged():
    """Kelvin with k held at 1 N/m fits a damper: ζ ≫ 1, and t_X (3.70, t_X = artanh(√−q/σ)/√−q
    with σ = c/2m, q = k/m − σ²) lies far beyond the 250 ms record."""
    mass = 1500.0
    result = fit_arrays(
        T_SHORT, _halfsine(350.0, 0.08), "kelvin", v0=V0, mass=mass, fixed={"k": 1.0}, multistart=False
    )
    sigma = result.params.c / (2 * mass)
    root = math.sqrt(sigma**2 - result.params.k / mass)
    t_x = math.atanh(root / sigma) / root
    assert t_x > 2 * T_SHORT[-1]
    assert not result.converged and "far beyond the record" in result.reason
    assert result.derived["t_dynamic_crush"][0] == pytest.approx(t_x, rel=1e-6)


def test_a_fit_without_identifiable_parameters_is_not_converged():
    """A triangle seen on its rising edge only (0–35 ms, peak at 40 ms): a = −(P/(kT))·t there,
    so any (P, T, k) with the same P/(kT) fits equally well and the errors are undefined."""
    truth = {"P": 360.0, "T": 0.1, "k_peak": 0.4}
    model = get_model("triangular")
    accel = np.asarray(model.response(model.Params(**truth), T_SHORT, v0=V0)[2])
    edge = (T_SHORT >= 0) & (T_SHORT <= 0.035)
    other = model.Params(P=2 * truth["P"], T=truth["T"], k_peak=2 * truth["k_peak"])  # same P/(kT)
    assert np.allclose(np.asarray(model.response(other, T_SHORT, v0=V0)[2])[edge], accel[edge])
    noisy = accel + G * np.random.default_rng(1).standard_normal(T_SHORT.size)
    result = fit_arrays(
        T_SHORT,
        noisy,
        "triangular",
        v0=V0,
        window=(0.0, 0.035),
        initial=truth,
        multistart=False,
        objective="pulse",  # the edge's acceleration alone: its ΔV and X lie beyond the window
    )
    assert not result.converged and "not identifiable" in result.reason


# --------------------------------------------------------------------------- 6. starts inside the bounds


@st.composite
def measured_pulses(draw):
    """Measured characteristics of decelerating pulses (|ΔV| from 1 % to 2 × v0, as the fitter
    accepts them), extremes included: 0.1 ms to 10 s pulses, peaks at the first sample or at
    the end, ε of 0 or 1, C from −X to X, and records ending before ε, C or t_X exist (NaN)."""
    v0 = draw(st.floats(*SPEED_RANGE_MPS))
    t_end = draw(st.floats(1e-4, 10.0))
    t_x = draw(st.one_of(st.just(math.nan), st.floats(1e-3, 1.0).map(lambda f: f * t_end)))
    delta_v = -v0 * draw(st.floats(0.01, 2.0))
    crush = v0 * t_x * draw(st.floats(0.05, 1.0))
    return {
        "v0": v0,
        "mass": draw(st.floats(*MASS_RANGE_KG)),
        "t_end": t_end,
        "t_dynamic_crush": t_x,
        "dynamic_crush": crush,
        "centroid_time": crush / v0,
        "t_peak": t_end * draw(st.floats(0.0, 1.0)),
        "delta_v": delta_v,
        "peak_accel": delta_v / t_end * draw(st.floats(1.0, 10.0)),
        "restitution": draw(st.one_of(st.just(math.nan), st.floats(0.0, 1.0))),
        "residual_crush": draw(st.one_of(st.just(math.nan), st.floats(-1.0, 1.0).map(lambda f: f * crush))),
    }


@pytest.mark.parametrize("name", fittable_models())
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(measured=measured_pulses())
def test_every_start_lies_strictly_inside_the_bounds(name, measured):
    model = get_model(name)
    start = _initial(name)(measured)
    for parameter, value in start._asdict().items():
        low, high = model.BOUNDS[parameter]
        assert math.isfinite(value) and low < value < high, (parameter, value, measured)


_INITIAL = {}


def _initial(name):
    """The model's own ``initial_params``, jitted once per model."""
    if name not in _INITIAL:
        model = get_model(name)

        def start(measured):
            mass = measured["mass"] if model.NEEDS_MASS else None
            return model.initial_params(measured, v0=measured["v0"], mass=mass)

        compiled = jax.jit(start)
        _INITIAL[name] = lambda measured: model.Params(
            *(float(v) for v in compiled({key: np.float64(value) for key, value in measured.items()}))
        )
    return _INITIAL[name]


def test_macmillan_fits_the_shortened_engine_record(camry):
    """Curve 96 (bottom of the engine, no valid data after 67 ms) has a measured C/(v0·T) that
    puts Macmillan's β from (3.135) below 1: the start must still lie inside β > 1."""
    pulse = condition(camry.trace(96), cfc=60)
    m = pulse.metrics
    eps = m["restitution"]
    beta_from_crush = 2 * (1 + eps) / (m["residual_crush"] / (pulse.impact_speed_mps * m["t_end"]) + eps) - 3
    assert beta_from_crush < 1  # the oracle: the case that used to start on the bound
    result = jaxcrash.fit(pulse, "macmillan")
    assert result.start.beta > 1.0
    assert result.converged, result.reason
    assert_plausible_if_converged(result)
