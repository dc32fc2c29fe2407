"""Signal layer: the ISO/TS 18571 rating (jaxcrash.signal.iso18571) against the ISO working
group's reference implementation (the ``objective-rating-metrics`` package), on crash pulses
sampled at 10 kHz over 150 ms, plus its own sanity checks."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxcrash.models import halfsine, haversine, triangular
from jaxcrash.signal import cfc_filter
from jaxcrash.signal.iso18571 import ISO18571Rating, iso18571_rating

FS = 10_000.0
T = np.arange(1500) / FS - 0.005  # −5 ms … 144.9 ms
V0 = 15.6
COMPONENTS = ("corridor", "phase", "magnitude", "slope", "overall")
#: Agreement asked of jaxcrash against the reference, per component and overall.
TOLERANCE = 0.01

MODELS = {
    "halfsine": (halfsine, halfsine.Params(P=400.0, T=0.080)),
    "haversine": (haversine, haversine.Params(P=420.0, T=0.090)),
    "triangle": (triangular, triangular.Params(P=410.0, T=0.085, k_peak=0.35)),
}


def pulse(name, *, delay=0.0, scale=1.0):
    """Acceleration of a model pulse (m/s², negative), contact ``delay`` s after t = 0."""
    model, params = MODELS[name]
    return scale * np.asarray(model.response(params, T - delay, v0=V0)[2])


def noise(level, seed):
    """Accelerometer-like noise: white noise through a CFC 180 filter, RMS ``level`` m/s²."""
    white = np.random.default_rng(seed).standard_normal(T.size)
    filtered = np.asarray(cfc_filter(white, FS, 180))
    return level * filtered / filtered.std()


@pytest.fixture(scope="module")
def reference_rating():
    """The reference implementation's five scores, unrounded. Without the package every test
    that uses it FAILS (it is part of the test extra, not optional)."""
    try:
        from objective_rating_metrics.rating import ISO18571
    except ImportError as error:
        missing = error

        def unavailable(reference, comparison):
            pytest.fail(
                "the ISO/TS 18571 reference implementation (PyPI package "
                "objective-rating-metrics) is missing; install the test extra: "
                f"pip install -e '.[test]' ({missing})",
                pytrace=False,
            )

        unavailable.missing = missing
        return unavailable

    def rate(reference, comparison):
        rating = ISO18571(np.column_stack([T, reference]), np.column_stack([T, comparison]))
        return {
            "corridor": rating.corridor_rating(ndigits=-1),
            "phase": rating.phase_rating(ndigits=-1),
            "magnitude": rating.magnitude_rating(ndigits=-1),
            "slope": rating.slope_rating(ndigits=-1),
            "overall": rating.overall_rating(ndigits=-1),
        }

    rate.missing = None
    return rate


def assert_agrees(reference_rating, reference, comparison):
    ours = iso18571_rating(T, reference, comparison)
    theirs = reference_rating(reference, comparison)
    for key in COMPONENTS:
        value = getattr(ours, key)
        assert 0.0 <= value <= 1.0, key
        assert value == pytest.approx(float(theirs[key]), abs=TOLERANCE), key
    return ours


@pytest.mark.parametrize("name", sorted(MODELS))
def test_identical_curves_score_one_in_every_component(name):
    a = pulse(name) + noise(8.0, seed=3)
    rating = iso18571_rating(T, a, a.copy())
    assert all(getattr(rating, key) == 1.0 for key in COMPONENTS)
    assert rating.grade == "excellent"
    assert rating.time_shift == 0.0 and rating.magnitude_error == 0.0 and rating.slope_error == 0.0


PAIRS = {
    "halfsine-vs-haversine": lambda: (pulse("halfsine"), pulse("haversine")),
    "haversine-vs-halfsine": lambda: (pulse("haversine"), pulse("halfsine")),
    "triangle-vs-halfsine": lambda: (pulse("triangle"), pulse("halfsine")),
    "halfsine-vs-triangle": lambda: (pulse("halfsine"), pulse("triangle")),
    "late-by-4ms": lambda: (pulse("halfsine"), pulse("halfsine", delay=0.004)),
    "early-by-7ms": lambda: (pulse("haversine", delay=0.010), pulse("haversine", delay=0.003)),
    "beyond-max-shift": lambda: (pulse("triangle"), pulse("triangle", delay=0.032)),
    "scaled-0.7": lambda: (pulse("halfsine"), pulse("halfsine", scale=0.7)),
    "scaled-1.3": lambda: (pulse("triangle"), pulse("triangle", scale=1.3)),
    "noisy-model": lambda: (pulse("halfsine"), pulse("halfsine") + noise(10.0, seed=1)),
    "noisy-test": lambda: (pulse("haversine") + noise(15.0, seed=2), pulse("haversine")),
    "noisy-both": lambda: (
        pulse("triangle") + noise(6.0, seed=4),
        pulse("halfsine", delay=0.002, scale=0.9) + noise(6.0, seed=5),
    ),
}


@pytest.mark.parametrize("pair", sorted(PAIRS))
def test_agrees_with_reference_implementation(reference_rating, pair):
    assert_agrees(reference_rating, *PAIRS[pair]())


def test_agrees_with_reference_implementation_hypothesis(reference_rating):
    if reference_rating.missing:  # fail at once rather than once per Hypothesis example
        reference_rating(None, None)

    @settings(max_examples=30, deadline=None)
    @given(
        reference_name=st.sampled_from(sorted(MODELS)),
        comparison_name=st.sampled_from(sorted(MODELS)),
        shift=st.integers(-320, 320),  # samples; ±20 % of the record is ±300
        scale=st.floats(0.6, 1.4),
        noise_level=st.floats(0.0, 0.05),  # RMS, fraction of the peak
        seed=st.integers(0, 2**16),
    )
    def check(reference_name, comparison_name, shift, scale, noise_level, seed):
        reference = pulse(reference_name, delay=0.035) + noise(400.0 * noise_level, seed)
        comparison = pulse(comparison_name, delay=0.035 + shift / FS, scale=scale)
        comparison = comparison + noise(400.0 * noise_level, seed + 1)
        assert_agrees(reference_rating, reference, comparison)

    check()


def test_more_noise_scores_lower():
    a = pulse("halfsine")
    shape = noise(1.0, seed=7)
    levels = (0.0, 2.0, 5.0, 10.0, 20.0, 40.0)  # m/s² RMS, against a 400 m/s² peak
    ratings = [iso18571_rating(T, a, a + level * shape) for level in levels]
    overall = [r.overall for r in ratings]
    assert all(later < earlier for earlier, later in zip(overall, overall[1:])), overall
    for key in ("corridor", "magnitude", "slope"):
        values = [getattr(r, key) for r in ratings]
        assert all(later <= earlier for earlier, later in zip(values, values[1:])), (key, values)
    assert ratings[-1].overall < 0.8


def test_phase_shift_sign_and_score():
    rating = iso18571_rating(T, pulse("halfsine"), pulse("halfsine", delay=0.003))
    assert rating.time_shift == pytest.approx(0.003)
    assert rating.phase == pytest.approx(1 - 30 / (0.2 * T.size))
    assert rating.magnitude == pytest.approx(1.0) and rating.slope == pytest.approx(1.0)
    early = iso18571_rating(T, pulse("halfsine", delay=0.003), pulse("halfsine"))
    assert early.time_shift == pytest.approx(-0.003)


def test_other_sample_rates_are_rated_at_10khz():
    t20 = np.arange(2 * T.size - 1) / (2 * FS) + T[0]
    model, params = MODELS["triangle"]
    a20 = np.asarray(model.response(params, t20, v0=V0)[2])
    b20 = 0.85 * np.asarray(haversine.response(MODELS["haversine"][1], t20 - 0.002, v0=V0)[2])
    at_20khz = iso18571_rating(t20, a20, b20)
    at_10khz = iso18571_rating(t20[::2], a20[::2], b20[::2])
    for key in COMPONENTS:
        assert getattr(at_20khz, key) == pytest.approx(getattr(at_10khz, key), abs=1e-12), key
    as_sampled = iso18571_rating(t20, a20, b20, sample_rate_hz=None)
    assert as_sampled.time_shift == pytest.approx(at_10khz.time_shift, abs=1 / (2 * FS))


def test_grade_bands_and_dict():
    def rated(overall):
        return ISO18571Rating(corridor=1.0, phase=1.0, magnitude=1.0, slope=1.0, overall=overall)

    assert [rated(r).grade for r in (0.95, 0.94, 0.81, 0.80, 0.59, 0.58, 0.0)] == [
        "excellent",
        "good",
        "good",
        "fair",
        "fair",
        "poor",
        "poor",
    ]
    d = iso18571_rating(T, pulse("halfsine"), pulse("haversine")).as_dict()
    assert set(COMPONENTS) <= set(d) and d["grade"] in ("excellent", "good", "fair", "poor")
    assert all(math.isfinite(d[key]) for key in COMPONENTS)


def test_rejects_bad_input():
    a = pulse("halfsine")
    with pytest.raises(ValueError, match="one length"):
        iso18571_rating(T, a, a[:-1])
    uneven = T.copy()
    uneven[100:] += 0.3 / FS
    with pytest.raises(ValueError, match="uniform"):
        iso18571_rating(uneven, a, a)
    with pytest.raises(ValueError, match="finite"):
        iso18571_rating(T, a, np.where(T > 0.05, np.nan, a))
