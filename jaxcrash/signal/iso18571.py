"""Signal layer, ISO/TS 18571 objective rating: how well a model (CAE) curve reproduces a
measured (test) curve, as one number in [0, 1] and its four components.

What the score means for a crash engineer
-----------------------------------------
ISO/TS 18571:2014 ("Road vehicles — Objective rating metric for non-ambiguous signals") replaces
"the curves look close" by a reproducible number. The measured signal is the *reference* T(t)
(it sets the scales), the model's signal on the same time grid is the *comparison* C(t).
Four sub-scores, each 1 for a perfect match and 0 for an unacceptable one, look at different
kinds of disagreement, so a low rating also says *why* a model misses:

- **corridor** Z (weight 0.4): the fraction of the record during which the model stays inside a
  band around the test curve. Inside ±5 % of the test's peak |T| the point scores 1, outside
  ±50 % it scores 0, in between it falls off quadratically. A pulse with the right shape but
  the wrong level, or a few milliseconds late, loses here first.
- **phase** E_P (0.2): how far the model has to be slid in time to line up best with the test
  (maximum cross-correlation). No shift scores 1; a shift of 20 % of the record length scores
  0, linearly in between. A pulse that rises 5 ms late in a 150 ms record scores about 0.83.
- **magnitude** E_M (0.2): the relative L1 amplitude error after that time shift and after a
  dynamic time warping (DTW) that forgives small local timing differences: how much too hard or
  too soft the model is. An amplitude error of 50 % of the test's scores 0.
- **slope** E_S (0.2): the relative L1 error of the (smoothed) time derivatives, i.e. of onset
  rates, jerk and ringing. Unfiltered noise ruins it quickly; an error of 200 % scores 0.

The overall rating R = 0.4·Z + 0.2·E_P + 0.2·E_M + 0.2·E_S is graded (Clause 7) *excellent*
(R > 0.94), *good* (R > 0.80), *fair* (R > 0.58) or *poor*. Practical consequences:

- The rating is not symmetric: the reference normalises the corridor and the errors, so pass
  the test as ``reference`` and the model as ``comparison``.
- It rates the whole interval handed in. Cut both curves to the same evaluation interval (for
  a crash pulse, from contact to the end of the pulse plus a little) and filter both with the
  same channel class (CFC 60 for vehicle pulses) first; a long quiet tail of zeros inflates
  the corridor score and a long pre-trigger part dilutes everything.
- The standard's data requirements ask for signals sampled at 10 kHz; other rates are
  resampled linearly onto a 10 kHz grid here (``sample_rate_hz``). The slope smoothing spans
  9 samples (0.9 ms at 10 kHz), so the rate matters.

How it is computed
------------------
Clause, formula and table numbers refer to ISO/TS 18571:2014. The details the standard leaves to
its reference implementation (the published Python package ``objective-rating-metrics`` of the
ISO working group, TU Graz / openvt.eu, MIT licence) follow that implementation, so the two
agree: the phase shift is searched over 0 … ⌊ε_P·N⌋ samples, the DTW uses a Sakoe–Chiba band of
10 % of the shifted length with squared local cost and predecessor priority vertical,
horizontal, diagonal, and the derivative is ``numpy.gradient`` (central differences, one-sided
at the ends) followed by a centred 9-point moving average whose window shrinks to 7, 5, 3, 1
points at the four samples nearest each end (forward differences give the same slope score
on smooth pulses but differ by up to ~0.2 on noisy ones, so they are not used). Everything is
vectorised NumPy except the DTW's dynamic program, which loops over the anti-diagonals (each
one a vectorised step) and backtracks its path. Not jit-able (data-dependent lengths); plain
NumPy float64 in and out, independent of JAX's x64 setting.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from .errors import SignalError, SignalKind

#: Clause 6.1, Table 1: weights of corridor, phase, magnitude and slope (they sum to 1).
WEIGHTS = {"corridor": 0.4, "phase": 0.2, "magnitude": 0.2, "slope": 0.2}
#: Clause 6.2, Table 2: inner and outer corridor half-widths (fractions of max |T|), exponent.
CORRIDOR_INNER = 0.05
CORRIDOR_OUTER = 0.5
CORRIDOR_EXPONENT = 2
#: Clause 6.3.1, Table 3: largest allowed time shift (fraction of the record), exponent.
PHASE_MAX_SHIFT = 0.2
PHASE_EXPONENT = 1
#: Clause 6.3.2, Table 4: largest allowed magnitude error, exponent; DTW band (fraction of N).
MAGNITUDE_MAX_ERROR = 0.5
MAGNITUDE_EXPONENT = 1
DTW_WINDOW = 0.1
#: Clause 6.3.3, Table 5: largest allowed slope error, exponent; moving-average length.
SLOPE_MAX_ERROR = 2.0
SLOPE_EXPONENT = 1
SLOPE_SMOOTHING = 9
#: The sampling rate the standard's data requirements ask for, Hz.
SAMPLE_RATE_HZ = 10_000.0
#: Clause 7: lower bounds (exclusive) of the grades, best first.
GRADES = (("excellent", 0.94), ("good", 0.80), ("fair", 0.58))

_MIN_SAMPLES = 2 * SLOPE_SMOOTHING


@dataclass(frozen=True)
class ISO18571Rating:
    """ISO/TS 18571 rating of a comparison curve against a reference curve.

    ``corridor`` (Z), ``phase`` (E_P), ``magnitude`` (E_M), ``slope`` (E_S) and ``overall`` (R)
    lie in [0, 1]. Diagnostics: ``time_shift`` (s) is the shift the phase score charged,
    positive when the comparison lags the reference (the comparison was moved earlier to line
    up); ``cross_correlation`` the correlation at that shift; ``magnitude_error`` and
    ``slope_error`` the relative L1 errors ε_mag and ε_slope the scores were made from.
    """

    corridor: float
    phase: float
    magnitude: float
    slope: float
    overall: float
    time_shift: float = 0.0
    cross_correlation: float = 1.0
    magnitude_error: float = 0.0
    slope_error: float = 0.0

    @property
    def grade(self) -> str:
        """Clause 7: "excellent" (R > 0.94), "good" (> 0.80), "fair" (> 0.58) or "poor"."""
        for name, lower in GRADES:
            if self.overall > lower:
                return name
        return "poor"

    def as_dict(self) -> dict[str, float | str]:
        """The fields and the grade, for JSON and tables.

        Returns:
            The fields by name, and ``grade``.
        """
        return {**asdict(self), "grade": self.grade}


# --------------------------------------------------------------------------------------------
# Input handling (Clause 5)
# --------------------------------------------------------------------------------------------
def _prepare(
    t: ArrayLike, reference: ArrayLike, comparison: ArrayLike, sample_rate_hz: float | None
) -> tuple[np.ndarray, np.ndarray, float]:
    t = np.asarray(t, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    comparison = np.asarray(comparison, dtype=np.float64)
    if t.ndim != 1 or reference.shape != t.shape or comparison.shape != t.shape:
        raise SignalError(
            "t, reference and comparison must be 1-D arrays of one length, got shapes "
            f"{t.shape}, {reference.shape} and {comparison.shape}",
            SignalKind.SHAPE,
        )
    if t.size < _MIN_SAMPLES:
        raise SignalError(f"need at least {_MIN_SAMPLES} samples, got {t.size}", SignalKind.SHAPE)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(reference)) and np.all(np.isfinite(comparison))):
        raise SignalError("t, reference and comparison must be finite", SignalKind.DATA)
    steps = np.diff(t)
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not (dt > 0 and np.allclose(steps, dt, rtol=1e-6, atol=0.0)):
        raise SignalError("t must increase in uniform steps (ISO/TS 18571, Clause 5)", SignalKind.DATA)
    if sample_rate_hz is None or abs(dt * sample_rate_hz - 1.0) <= 1e-6:
        return reference, comparison, float(dt)
    rate = float(sample_rate_hz)
    if not (math.isfinite(rate) and rate > 0):
        raise SignalError(
            f"sample_rate_hz must be a positive number or None, got {sample_rate_hz!r}", SignalKind.SETTING
        )
    # Same grid convention as jaxcrash.signal.filters.resample: from t[0], the last grid
    # point not after t[-1] (a relative tolerance keeps t[-1] when it lies on the grid).
    n_new = math.floor((t[-1] - t[0]) * rate * (1 + 1e-9) + 1e-9) + 1
    if n_new < _MIN_SAMPLES:
        raise SignalError(f"the record holds only {n_new} samples at {rate:g} Hz", SignalKind.SHAPE)
    t_new = t[0] + np.arange(n_new) / rate
    return np.interp(t_new, t, reference), np.interp(t_new, t, comparison), 1.0 / rate


# --------------------------------------------------------------------------------------------
# Corridor score (Clause 6.2)
# --------------------------------------------------------------------------------------------
def _corridor_score(reference: np.ndarray, comparison: np.ndarray) -> float:
    """Z, Formulae (3)–(9): T_norm = max|T| (3); inner and outer half-widths δ_i = a0·T_norm (4)
    and δ_o = b0·T_norm (5); a point scores 1 inside δ_i, 0 outside δ_o and
    ((δ_o − |T − C|)/(δ_o − δ_i))^kz between (8); Z is the mean over the N points (9)."""
    deviation = np.abs(reference - comparison)
    t_norm = float(np.max(np.abs(reference)))
    if t_norm == 0.0:  # degenerate reference: both corridors have zero width
        return float(np.mean(deviation == 0.0))
    inner, outer = CORRIDOR_INNER * t_norm, CORRIDOR_OUTER * t_norm
    between = ((outer - deviation) / (outer - inner)) ** CORRIDOR_EXPONENT
    score = np.where(deviation < inner, 1.0, np.where(deviation > outer, 0.0, between))
    return float(np.mean(score))


# --------------------------------------------------------------------------------------------
# Phase score (Clause 6.3.1)
# --------------------------------------------------------------------------------------------
def _phase_shift(reference: np.ndarray, comparison: np.ndarray) -> tuple[int, float]:
    """The shift n_ε (samples) of maximum cross-correlation, Formulae (10)–(11), and ρ_E.

    m > 0: C moved m samples to the left (T[i] against C[i + m], ρ_L(m)); m < 0: to the right
    (ρ_R(|m|)); |m| ≤ ⌊ε_P·N⌋. ρ is Pearson's correlation over the n = N − |m| overlapping
    samples, all shifts at once from one full cross-correlation and prefix sums. A tie (within
    1e-12) goes to the smallest |m|, ρ_L before ρ_R: the smallest time shift, as the standard
    asks and as the reference implementation's sequential strict-improvement search does.
    """
    n_total = reference.size
    max_shift = int(math.floor(n_total * PHASE_MAX_SHIFT))
    # Centring on the global means keeps the window sums below small (little cancellation).
    x = reference - reference.mean()
    y = comparison - comparison.mean()
    cross = np.correlate(y, x, mode="full")  # cross[N-1+m] = Σ_i x[i]·y[i+m]
    zero = np.zeros(1)
    sx, sxx = np.concatenate((zero, np.cumsum(x))), np.concatenate((zero, np.cumsum(x * x)))
    sy, syy = np.concatenate((zero, np.cumsum(y))), np.concatenate((zero, np.cumsum(y * y)))
    # Candidate order 0, +1, −1, +2, −2, …: the order of preference on ties.
    m = np.concatenate(
        ([0], np.stack([np.arange(1, max_shift + 1), -np.arange(1, max_shift + 1)], axis=1).ravel())
    )
    k = np.abs(m)
    n = n_total - k
    # Overlap: reference [a, a+n), comparison [b, b+n); a = 0, b = m when moved left.
    a = np.where(m > 0, 0, k)
    b = np.where(m > 0, k, 0)
    sum_x, sum_xx = sx[a + n] - sx[a], sxx[a + n] - sxx[a]
    sum_y, sum_yy = sy[b + n] - sy[b], syy[b + n] - syy[b]
    cov = cross[n_total - 1 + m] - sum_x * sum_y / n
    var_x = sum_xx - sum_x**2 / n
    var_y = sum_yy - sum_y**2 / n
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = cov / np.sqrt(var_x * var_y)
    rho = np.where((var_x > 0) & (var_y > 0) & np.isfinite(rho), np.clip(rho, -1.0, 1.0), -np.inf)
    if not np.any(np.isfinite(rho)):  # a constant curve: no correlation to maximise
        return 0, 0.0
    best = int(np.argmax(rho >= rho.max() - 1e-12))
    return int(m[best]), float(rho[best])


def _phase_score(shift: int, n_total: int) -> float:
    """E_P, Formula (12): 1 for no shift, 0 from ε_P·N samples on, ((ε_P·N − |n_ε|)/(ε_P·N))^kp
    between (N: samples of the record)."""
    limit = n_total * PHASE_MAX_SHIFT
    if shift == 0:
        return 1.0
    if abs(shift) >= limit:
        return 0.0
    return float(((limit - abs(shift)) / limit) ** PHASE_EXPONENT)


def _shifted(reference: np.ndarray, comparison: np.ndarray, shift: int) -> tuple[np.ndarray, np.ndarray]:
    """The time-shifted, truncated curves (T_ts, C_ts) of Clause 6.3.1."""
    n = reference.size
    if shift > 0:
        return reference[: n - shift], comparison[shift:]
    if shift < 0:
        return reference[-shift:], comparison[: n + shift]
    return reference, comparison


# --------------------------------------------------------------------------------------------
# Magnitude score (Clause 6.3.2)
# --------------------------------------------------------------------------------------------
def _dtw_path(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Optimal warping path of two equal-length curves (Clause 6.3.2).

    Local cost d(i, j) = (x_i − y_j)²; accumulated cost DTW(i, j) = d(i, j) + min(DTW(i−1, j),
    DTW(i, j−1), DTW(i−1, j−1)) inside the Sakoe–Chiba band |i − j| < ⌈0.1·n⌉; the path is
    backtracked from (n−1, n−1) to (0, 0) taking the cheapest predecessor, ties in the order
    vertical, horizontal, diagonal. Each anti-diagonal i + j = s depends only on the two before
    it, so the loop runs over the 2n − 1 anti-diagonals with one vectorised step each (the local
    costs of the whole band computed before it); the arithmetic (one min, one addition per
    cell) is that of the reference implementation, so ties, and therefore the path, come out
    the same. Memory O(n·band).
    """
    n = x.size
    band = min(n, max(1, int(math.ceil(DTW_WINDOW * n)))) - 1  # |i − j| ≤ band
    diagonals = np.arange(2 * n - 1)
    # Cells of anti-diagonal s: i = low[s] … high[s] (contiguous), j = s − i.
    low = np.maximum(np.maximum(0, diagonals - (n - 1)), -((band - diagonals) // 2))
    high = np.minimum(np.minimum(n - 1, diagonals), (diagonals + band) // 2)
    # Row s holds anti-diagonal s, cell i at column i − low[s] + 1; column 0, the columns past
    # the diagonal's cells and the last row (row −1 for s = 1) are +inf.
    cell_i = low[:, None] + np.arange(band + 1)
    inside = cell_i <= high[:, None]
    cell_i = np.where(inside, cell_i, 0)
    cell_j = np.where(inside, diagonals[:, None] - cell_i, 0)
    cost = np.where(inside, (x[cell_i] - y[cell_j]) ** 2, np.inf)
    accumulated = np.full((2 * n, band + 3), np.inf)
    accumulated[0, 1] = cost[0, 0]
    lows, counts = low.tolist(), (high - low + 1).tolist()
    for s in range(1, 2 * n - 1):
        count = counts[s]
        # Cell i − 1 of diagonal s − 1 sits at column i − low[s−1], i.e. from column `up`.
        up, back = lows[s] - lows[s - 1], lows[s] - lows[s - 2] if s >= 2 else 0
        previous1, previous2 = accumulated[s - 1], accumulated[s - 2]
        # min over (i, j − 1) and (i − 1, j − 1), then with (i − 1, j)
        best = np.minimum(previous1[up + 1 : up + 1 + count], previous2[back : back + count])
        np.minimum(previous1[up : up + count], best, out=best)
        np.add(best, cost[s, :count], out=accumulated[s, 1 : count + 1])
    # Backtracking is inherently sequential: one step per path point (at most 2n − 1); the
    # first minimum wins, as numpy.argmin over (vertical, horizontal, diagonal).
    value = accumulated.item
    di = (1, 0, 1)
    dj = (0, 1, 1)
    i = j = n - 1
    path_i, path_j = [i], [j]
    while i > 0 or j > 0:
        s = i + j
        column = i - lows[s - 1]
        vertical, horizontal = value(s - 1, column), value(s - 1, column + 1)
        diagonal = value(s - 2, i - lows[s - 2]) if s >= 2 else math.inf
        side = min(horizontal, diagonal)
        step = 0 if vertical <= side else 1 if horizontal <= diagonal else 2
        i -= di[step]
        j -= dj[step]
        path_i.append(i)
        path_j.append(j)
    return np.array(path_i[::-1]), np.array(path_j[::-1])


def _relative_l1(comparison: np.ndarray, reference: np.ndarray) -> float:
    """Σ|C − T| / Σ|T| (0 when both vanish, +inf when only T does)."""
    numerator = float(np.sum(np.abs(comparison - reference)))
    denominator = float(np.sum(np.abs(reference)))
    if denominator == 0.0:
        return 0.0 if numerator == 0.0 else math.inf
    return numerator / denominator


def _magnitude(reference_ts: np.ndarray, comparison_ts: np.ndarray) -> tuple[float, float]:
    """(E_M, ε_mag): ε_mag = Σ|C_ts+w − T_ts+w| / Σ|T_ts+w| on the DTW-warped shifted curves;
    E_M = 1 for ε_mag = 0, 0 above ε_M = 0.5, ((ε_M − ε_mag)/ε_M)^km between."""
    path_c, path_t = _dtw_path(comparison_ts, reference_ts)
    error = _relative_l1(comparison_ts[path_c], reference_ts[path_t])
    if error == 0.0:
        return 1.0, error
    if error > MAGNITUDE_MAX_ERROR:
        return 0.0, error
    return float(((MAGNITUDE_MAX_ERROR - error) / MAGNITUDE_MAX_ERROR) ** MAGNITUDE_EXPONENT), error


# --------------------------------------------------------------------------------------------
# Slope score (Clause 6.3.3)
# --------------------------------------------------------------------------------------------
def _smoothed_derivative(y: np.ndarray, dt: float) -> np.ndarray:
    """The derivative curve of Clause 6.3.3: central differences (one-sided at the two ends,
    ``numpy.gradient``), then a centred 9-point moving average whose window shrinks to 7, 5, 3
    and 1 points at the four samples nearest each end (each output stays centred on its
    sample)."""
    d = np.gradient(y, dt)
    half = SLOPE_SMOOTHING // 2
    widths = np.arange(1, 2 * half, 2)  # 1, 3, 5, 7
    out = np.empty_like(d)
    out[half:-half] = np.convolve(d, np.ones(SLOPE_SMOOTHING) / SLOPE_SMOOTHING, mode="valid")
    out[:half] = np.cumsum(d[: 2 * half - 1])[widths - 1] / widths
    out[-1 : -half - 1 : -1] = np.cumsum(d[::-1][: 2 * half - 1])[widths - 1] / widths
    return out


def _slope(reference_ts: np.ndarray, comparison_ts: np.ndarray, dt: float) -> tuple[float, float]:
    """(E_S, ε_slope): ε_slope = Σ|C'_ts − T'_ts| / Σ|T'_ts| on the smoothed derivatives of the
    shifted curves; E_S = 1 for ε_slope = 0, 0 from ε_S = 2 on, ((ε_S − ε_slope)/ε_S)^ks
    between. dt cancels; it only gives the derivatives their units."""
    error = _relative_l1(_smoothed_derivative(comparison_ts, dt), _smoothed_derivative(reference_ts, dt))
    if error <= 0.0:
        return 1.0, error
    if error >= SLOPE_MAX_ERROR:
        return 0.0, error
    return float(((SLOPE_MAX_ERROR - error) / SLOPE_MAX_ERROR) ** SLOPE_EXPONENT), error


# --------------------------------------------------------------------------------------------
# Overall rating (Clause 6.1)
# --------------------------------------------------------------------------------------------
def iso18571_rating(
    t: ArrayLike,
    reference: ArrayLike,
    comparison: ArrayLike,
    *,
    sample_rate_hz: float | None = SAMPLE_RATE_HZ,
) -> ISO18571Rating:
    """ISO/TS 18571:2014 rating of ``comparison`` (the model / CAE curve) against
    ``reference`` (the measured test curve) on the common time grid ``t`` (s).

    ``t`` is 1-D and uniformly sampled; the three arrays have one length (≥ 18 samples).
    Records not sampled at ``sample_rate_hz`` (default 10 kHz, the rate the standard asks
    for) are first resampled onto it by linear interpolation (filter before lowering the
    rate); ``None`` rates the samples as given. Overall rating R = w_Z·Z + w_P·E_P + w_M·E_M
    + w_S·E_S (Formula (1), weights 0.4, 0.2, 0.2, 0.2 of Table 1). The corridor score uses
    the curves as given; phase, magnitude and slope scores use them after the phase shift
    (Clause 6.3). See the module docstring for what each score means. Concrete NumPy arrays
    (or JAX arrays) in, Python floats out; not jit-able, so its checks run eagerly, here.

    Args:
        t: the common time grid (s), 1-D, uniform.
        reference: the measured (test) curve.
        comparison: the model (CAE) curve.
        sample_rate_hz: the rate to rate at (Hz); ``None`` rates the samples as given.

    Returns:
        The :class:`ISO18571Rating`.

    Raises:
        SignalError: arrays of different shapes or too few samples (``SignalKind.SHAPE``),
            non-finite samples or an uneven grid (``SignalKind.DATA``), a bad rate
            (``SignalKind.SETTING``).
    """
    reference, comparison, dt = _prepare(t, reference, comparison, sample_rate_hz)
    corridor = _corridor_score(reference, comparison)
    shift, rho = _phase_shift(reference, comparison)
    phase = _phase_score(shift, reference.size)
    reference_ts, comparison_ts = _shifted(reference, comparison, shift)
    magnitude, magnitude_error = _magnitude(reference_ts, comparison_ts)
    slope, slope_error = _slope(reference_ts, comparison_ts, dt)
    overall = (
        WEIGHTS["corridor"] * corridor
        + WEIGHTS["phase"] * phase
        + WEIGHTS["magnitude"] * magnitude
        + WEIGHTS["slope"] * slope
    )
    return ISO18571Rating(
        corridor=corridor,
        phase=phase,
        magnitude=magnitude,
        slope=slope,
        overall=float(overall),
        time_shift=shift * dt,
        cross_correlation=rho,
        magnitude_error=magnitude_error,
        slope_error=slope_error,
    )


__all__ = ["GRADES", "SAMPLE_RATE_HZ", "WEIGHTS", "ISO18571Rating", "iso18571_rating"]
