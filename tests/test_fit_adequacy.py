"""Fitting layer, what a crash engineer reads off a fit (issue 14): objectives, the measured
quantities' noise errors, undefined quantities, several channels as several observations, and
the command line's refusals.

Oracles: the sum of white noise (σ√N·dt for ΔV), the random-effects combination of the
channels' own fits, the presets' definitions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from data_root import nhtsa_test_dir

from jaxcrash.app.cli import main
from jaxcrash.fit import OBJECTIVES, FitError, FitKind, fit, fit_observations
from jaxcrash.fit.objectives import DEFAULT_OBJECTIVE, weights
from jaxcrash.fit.result import measured_quantities, undefined_quantities
from jaxcrash.io import read_test


def test_presets_and_overrides():
    assert DEFAULT_OBJECTIVE == "joint"
    assert weights("pulse") == OBJECTIVES["pulse"] and weights("pulse").velocity == 0.0
    assert weights() == OBJECTIVES["joint"]
    custom = weights("kinematics", {"accel": 0.5, "end_values": 1.0})
    assert custom == OBJECTIVES["kinematics"]._replace(accel=0.5, end_values=1.0)


@pytest.mark.parametrize(
    "objective, overrides, message",
    [
        ("fast", None, "unknown objective 'fast'"),
        ("joint", {"jerk": 1.0}, "unknown residual 'jerk'"),
        ("joint", {"velocity": -1.0}, "finite number ≥ 0"),
        ("joint", {"crush": math.inf}, "finite number ≥ 0"),
        ("pulse", {"accel": 0.0}, "every residual's weight is 0"),
    ],
)
def test_bad_objectives_are_refused(objective, overrides, message):
    with pytest.raises(FitError, match=message) as raised:
        weights(objective, overrides)
    assert raised.value.kind is FitKind.SETUP


def test_the_measured_delta_v_error_is_that_of_summed_noise():
    """ΔV = Σ a dt over the pulse: white noise σ gives σ√N·dt, and the function says so."""
    rate, sigma, end = 1e4, 3.0, 0.1
    t = np.arange(-0.01, 0.2, 1 / rate)
    sums = np.random.default_rng(3).normal(scale=sigma, size=(4000, int(end * rate))).sum(axis=1) / rate
    metrics = {
        "delta_v": -15.0,
        "t_end": end,
        "restitution": 0.1,
        "t_dynamic_crush": 0.07,
        "dynamic_crush": 0.6,
    }
    found = measured_quantities(
        metrics, t=t, accel=np.full(t.size, -300.0), v0=15.0 / 1.1, noise=(sigma, 1.0)
    )
    assert found["delta_v"][1] == pytest.approx(np.std(sums), rel=0.05)
    assert found["restitution"][1] == pytest.approx(found["delta_v"][1] / (15.0 / 1.1))


def test_undefined_quantities_are_named_with_the_reason():
    never_stops = {
        "dynamic_crush": (math.nan, math.nan),
        "delta_v": (-5.0, 0.1),
        "restitution": (math.nan, 0.0),
    }
    reasons = undefined_quantities(never_stops)
    assert set(reasons) >= {"dynamic_crush", "t_dynamic_crush", "restitution", "residual_crush"}
    assert all("never stops" in reason for reason in reasons.values())
    moving_on = {"dynamic_crush": (0.7, 0.01), "restitution": (-0.05, 0.01), "residual_crush": (0.75, 0.01)}
    reasons = undefined_quantities(moving_on)
    assert set(reasons) == {"residual_crush", "restitution", "t_end"}
    assert "ε = -0.05 < 0" in reasons["restitution"]
    assert undefined_quantities({"dynamic_crush": (0.7, 0.0), "restitution": (0.2, 0.0)}) == {}


@pytest.fixture(scope="module")
def camry():
    return read_test(nhtsa_test_dir(10146))


def test_two_channels_as_two_observations(camry):
    """The values are the mean's fit; each error adds the channels' spread, var/2 over the two
    channels' own fits on the same window (random effects)."""
    traces = [camry.trace(93), camry.trace(94)]
    options = {"multistart": False, "rating": False}
    both = fit_observations(traces, "halfsine", **options)
    mean = fit(traces, "halfsine", **options)
    each = [fit([trace], "halfsine", window=mean.window_s, **options) for trace in traces]
    assert both.params == mean.params and set(both.channel_fits) == {93, 94}
    for name in both.free:
        spread = np.var([getattr(one.params, name) for one in each], ddof=1) / 2
        assert both.stderr[name] == pytest.approx(math.sqrt(mean.stderr[name] ** 2 + spread), rel=1e-9)
    for key in ("delta_v", "dynamic_crush"):
        spread = np.var([one.derived[key][0] for one in each], ddof=1) / 2
        assert both.derived[key][1] == pytest.approx(math.sqrt(mean.derived[key][1] ** 2 + spread), rel=1e-9)
        assert both.channel_fits[93][key] == pytest.approx(each[0].derived[key][0])
    assert "as 2 observations" in both.report()
    with pytest.raises(FitError, match="two or more channels"):
        fit_observations(traces[:1], "halfsine")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--objective", "fast"], "invalid choice: 'fast'"),
        (["--weights", "velocity=-1"], "must lie in [0, inf]"),
        (["--weights", "velocity"], "expected NAME=W pairs"),
        (["--weights", "jerk=1"], "unknown residual 'jerk'"),
        (["--observations"], "--observations needs two or more --channel"),
    ],
)
def test_bad_fit_options_are_one_line_and_exit_2(capsys, argv, message):
    folder = str(nhtsa_test_dir(10146))
    status = main(["fit", folder, "--channel", "93", "--model", "halfsine", *argv])
    _, err = capsys.readouterr()
    assert status == 2 and message in err and err.count("\n") == 1, err
