"""Signal layer, conditioning: CFC filters (SAE J211-1, ISO 6487), bias removal, resampling and
integration of sampled crash-test channels.

Pure JAX: every function here jits, vmaps and differentiates with respect to the signal (fits
filter a model's output the same way as the measured trace). The filter runs its recursion with
``lax.scan`` over the samples and works on the last axis, with any leading batch axes. Settings
that fix array shapes or the filter design (CFC class, sample rate, padding mode and length) are
Python values, checked in Python: a bad one raises :class:`~jaxcrash.signal.errors.SignalError`
(a ``ValueError``; ``kind`` ``SETTING`` or ``SHAPE``) before anything is traced, so a jitted or
vmapped call meets the same check, with the same message, as a single eager one (a vmapped
batch of signals shares its settings and its shape). The one check on data values,
:func:`remove_bias`'s "no sample in the bias window", raises when ``t`` is concrete; under
tracing it returns NaN and reports the same message through ``jax.experimental.checkify`` (wrap
the traced function in ``checkify.checkify`` to have it raised).

Units: seconds and hertz; the signal's own unit is kept (m/s² in, m/s² out). dtype follows the
signal (float32 in, float32 out, whatever ``jax_enable_x64`` says).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.experimental import checkify
from jax.typing import ArrayLike

from ..models._numerics import as_inexact
from .errors import SignalError, SignalKind

Array = jax.Array
#: The direct-form-I state of the 2-pole section: (x[n−1], x[n−2], y[n−1], y[n−2]).
_State = tuple[Array, Array, Array, Array]

#: The channel frequency classes supported (SAE J211-1 Table 1 / ISO 6487 Table 1).
CFC_CLASSES = (60, 180, 600, 1000)

#: Design (prewarp) frequency of the 2-pole section, as a multiple of the CFC class.
#: SAE J211-1 (Appendix C) prints ω_d = 2π·CFC·2.0775; ISO 6487 (Annex A) prints
#: ω_d = 2π·CFC·1.25·5/3 = 2π·CFC·25/12 ≈ 2π·CFC·2.0833. The rest of the design (bilinear
#: transform with tangent prewarp, the coefficient formulas, forward then backward pass) is the
#: same in both; the −3 dB frequency of the phaseless pair is 0.8022 × this factor × CFC
#: (≈ 1.667·CFC for J211, ≈ 1.671·CFC for ISO 6487, before the small effect of the bilinear
#: warping at the sample rate).
DESIGN_FACTOR = {"j211": 2.0775, "iso6487": 1.25 * 5.0 / 3.0}

PADDING_MODES = ("reflect", "constant", "none")

#: Default padding, in periods of the design frequency f_d = factor·CFC. The 2-pole section's
#: poles (Butterworth, ζ = 1/√2) decay as exp(−t/τ) with τ = √2/(2π·f_d) = 0.225/f_d, so
#: four periods are 17.8 τ: a start-up transient falls by e^−17.8 ≈ 2·10⁻⁸, below float32
#: resolution, before the first recorded sample is reached.
DEFAULT_PAD_PERIODS = 4.0


def _check_standard(standard: str) -> float:
    try:
        return DESIGN_FACTOR[standard]
    except KeyError:
        raise SignalError(
            f"unknown filter standard {standard!r}; expected one of {sorted(DESIGN_FACTOR)}",
            SignalKind.SETTING,
        ) from None


def _check_design(cfc: int, sample_rate_hz: float, standard: str) -> tuple[float, float]:
    """(design frequency f_d in Hz, sample rate in Hz), validated as Python floats."""
    factor = _check_standard(standard)
    if isinstance(cfc, bool) or cfc not in CFC_CLASSES:
        raise SignalError(
            f"unsupported CFC class {cfc!r}; supported classes are {CFC_CLASSES}", SignalKind.SETTING
        )
    try:
        fs = float(sample_rate_hz)
    except (TypeError, jax.errors.ConcretizationTypeError):
        raise SignalError(
            f"sample_rate_hz must be a concrete number (it fixes the filter design), got {sample_rate_hz!r}",
            SignalKind.SETTING,
        ) from None
    if not (math.isfinite(fs) and fs > 0):
        raise SignalError(
            f"sample_rate_hz must be a positive finite number, got {sample_rate_hz!r}", SignalKind.SETTING
        )
    f_design = factor * float(cfc)
    if not f_design < fs / 2:
        raise SignalError(
            f"sample rate {fs:g} Hz is too low for CFC {cfc}: the design frequency "
            f"{f_design:g} Hz must lie below the Nyquist frequency {fs / 2:g} Hz "
            f"(SAE J211-1 recommends sampling at least 10 × the class's F_H)",
            SignalKind.SETTING,
        )
    return f_design, fs


def cfc_coefficients(
    cfc: int, sample_rate_hz: float, standard: str = "j211"
) -> tuple[float, float, float, float, float]:
    """Signal layer: coefficients (b0, b1, b2, a1, a2) of the 2-pole CFC filter section.

    SAE J211-1 Appendix C (and ISO 6487 Annex A, which differs only in ω_d)::

        ω_d = 2π·CFC·2.0775          (J211)      ω_d = 2π·CFC·1.25·5/3   (ISO 6487)
        ω_a = sin(ω_d·T/2) / cos(ω_d·T/2)                              (T = 1/fs)
        b0 = ω_a² / (1 + √2·ω_a + ω_a²),   b1 = 2·b0,   b2 = b0
        a1 = −2(ω_a² − 1) / (1 + √2·ω_a + ω_a²)
        a2 = (−1 + √2·ω_a − ω_a²) / (1 + √2·ω_a + ω_a²)

    used as y[n] = b0·x[n] + b1·x[n−1] + b2·x[n−2] + a1·y[n−1] + a2·y[n−2]. This is the
    2nd-order Butterworth low-pass at f_d = ω_d/2π by the prewarped bilinear transform, i.e.
    ``scipy.signal.butter(2, f_d, fs=fs)`` with a1, a2 of opposite sign to scipy's a[1], a[2].

    Args:
        cfc: the channel frequency class, one of 60, 180, 600, 1000.
        sample_rate_hz: the sample rate (Hz), a concrete number.
        standard: ``"j211"`` or ``"iso6487"`` (the design factor, ``DESIGN_FACTOR``).

    Returns:
        (b0, b1, b2, a1, a2) as Python floats (they adopt the dtype of the signal they multiply).

    Raises:
        SignalError: an unsupported class or standard, or a design frequency not below the
            Nyquist frequency (``SignalKind.SETTING``).
    """
    f_design, fs = _check_design(cfc, sample_rate_hz, standard)
    wd = 2.0 * math.pi * f_design
    half_angle = wd / (2.0 * fs)
    wa = math.sin(half_angle) / math.cos(half_angle)
    root2 = math.sqrt(2.0)
    denominator = 1.0 + root2 * wa + wa * wa
    b0 = wa * wa / denominator
    a1 = -2.0 * (wa * wa - 1.0) / denominator
    a2 = (-1.0 + root2 * wa - wa * wa) / denominator
    return b0, 2.0 * b0, b0, a1, a2


def default_pad_samples(cfc: int, sample_rate_hz: float, standard: str = "j211") -> int:
    """Signal layer: the default padding length of :func:`cfc_filter`, in samples.

    ``ceil(4·fs/f_d)``, four periods of the design frequency (≈ 17.8 time constants of the
    section; see ``DEFAULT_PAD_PERIODS``), before it is capped by the record length. For
    example CFC 60 at 10 kHz pads 321 samples (32 ms of record), CFC 1000 at 10 kHz pads 20.

    Args:
        cfc: the channel frequency class.
        sample_rate_hz: the sample rate (Hz).
        standard: ``"j211"`` or ``"iso6487"``.

    Returns:
        The padding length in samples.
    """
    f_design, fs = _check_design(cfc, sample_rate_hz, standard)
    return math.ceil(DEFAULT_PAD_PERIODS * fs / f_design)


def minimum_samples(cfc: int, sample_rate_hz: float, standard: str = "j211") -> int:
    """Signal layer: the shortest record :func:`cfc_filter` accepts, in samples.

    One period of the design frequency, ``ceil(fs/f_d)`` (≈ 4.4 time constants of the section,
    at least 3). A shorter record is mostly filter transient and is refused.

    Args:
        cfc: the channel frequency class.
        sample_rate_hz: the sample rate (Hz).
        standard: ``"j211"`` or ``"iso6487"``.

    Returns:
        The shortest record length in samples.
    """
    f_design, fs = _check_design(cfc, sample_rate_hz, standard)
    return max(3, math.ceil(fs / f_design))


def _section(x: Array, coefficients: Array, *, reverse: bool, steady_start: bool) -> Array:
    """One pass of the 2-pole section along axis 0 of x (time first, batch after).

    The state is direct form I: (x[n−1], x[n−2], y[n−1], y[n−2]). ``steady_start`` starts it
    at rest on the first sample of the pass (all four equal to it: the section's DC gain is
    exactly 1, so this is the steady state for a constant input, the state scipy's
    ``lfilter_zi`` gives); otherwise the state starts at zero."""
    b0, b1, b2, a1, a2 = coefficients
    first = x[-1] if reverse else x[0]
    start = first if steady_start else jnp.zeros_like(first)
    carry = (start, start, start, start)

    def step(state: _State, xn: Array) -> tuple[_State, Array]:
        x1, x2, y1, y2 = state
        yn = b0 * xn + b1 * x1 + b2 * x2 + a1 * y1 + a2 * y2
        return (xn, x1, yn, y1), yn

    _, y = lax.scan(step, carry, x, reverse=reverse)
    return y


def cfc_filter(
    signal: ArrayLike,
    sample_rate_hz: float,
    cfc: int,
    *,
    padding: str = "reflect",
    pad_samples: int | None = None,
    standard: str = "j211",
) -> Array:
    """Signal layer: phaseless CFC low-pass filter of sampled channels (SAE J211-1 / ISO 6487).

    The 2-pole section of :func:`cfc_coefficients` runs forward over the (padded) record, then
    backward over the result: zero phase, 4 poles overall, magnitude response |H(f)|² of the
    section. Filters along the last axis; leading axes are a batch. ``cfc`` (60, 180, 600,
    1000), ``sample_rate_hz``, ``padding`` and ``pad_samples`` must be Python values (they set
    the design and the shapes); the signal may be traced (jit, vmap, grad).

    Start-up (``padding``):

    * ``"reflect"`` (default): extend each end by ``pad_samples`` samples of odd reflection
      about the end sample (x[−k] = 2·x[0] − x[k]), the extension of
      ``scipy.signal.filtfilt(..., padtype="odd")``; each pass starts at rest on its first
      (padded) sample. The result equals ``filtfilt(b, a, x, padtype="odd",
      padlen=pad_samples)``. Preserves the level and slope at the ends.
    * ``"constant"``: extend each end by repeating the end value (x[−k] = x[0]), each pass
      starting at rest on it (``padtype="constant"`` in scipy). Preserves the level only.
    * ``"none"``: no padding, zero initial state (the recursion as J211 prints it, with
      x[−1] = x[−2] = y[−1] = y[−2] = 0). The ends show the filter's start-up transient unless
      the signal starts and ends at zero, as a bias-removed pre-impact record does.

    ``pad_samples`` (reflect/constant): default :func:`default_pad_samples`, four periods of the
    design frequency (the section's transient decays by ~2·10⁻⁸ over it), capped at
    ``len − 1`` (the longest odd reflection there is). An explicit value is used as given; for
    "reflect" it must not exceed ``len − 1``.

    Args:
        signal: the samples, time on the last axis.
        sample_rate_hz: the sample rate (Hz), a Python number.
        cfc: the channel frequency class, 60, 180, 600 or 1000.
        padding: ``"reflect"``, ``"constant"`` or ``"none"``.
        pad_samples: the padding length in samples (default :func:`default_pad_samples`).
        standard: ``"j211"`` or ``"iso6487"``.

    Returns:
        The filtered signal, shaped like ``signal``, in its floating dtype.

    Raises:
        SignalError: a record shorter than :func:`minimum_samples` (one period of the design
            frequency) or a scalar signal (``SignalKind.SHAPE``); an unsupported class, a sample
            rate whose Nyquist frequency is below the design frequency, an unknown padding mode
            or a bad padding length (``SignalKind.SETTING``, or ``SHAPE`` when the record is too
            short for it).
    """
    (x,) = as_inexact(signal)
    if x.ndim == 0:
        raise SignalError("cfc_filter needs a signal with at least one (time) axis", SignalKind.SHAPE)
    coefficients, pad = filter_design(x.shape[-1], sample_rate_hz, cfc, padding, pad_samples, standard)
    return _filter_program(x, jnp.asarray(coefficients, x.dtype), pad, padding)


def filter_design(
    n: int,
    sample_rate_hz: float,
    cfc: int,
    padding: str = "reflect",
    pad_samples: int | None = None,
    standard: str = "j211",
) -> tuple[tuple[float, float, float, float, float], int]:
    """The checked design of :func:`cfc_filter` for a record of ``n`` samples: the section's
    coefficients and the padding length (0 for ``"none"``), for :func:`apply_filter`.

    Args:
        n: the number of samples.
        sample_rate_hz: the sample rate (Hz).
        cfc: the channel frequency class.
        padding: ``"reflect"``, ``"constant"`` or ``"none"``.
        pad_samples: the padding length (default :func:`default_pad_samples`).
        standard: ``"j211"`` or ``"iso6487"``.

    Returns:
        ((b0, b1, b2, a1, a2), pad).

    Raises:
        SignalError: as :func:`cfc_filter`.
    """
    coefficients = cfc_coefficients(cfc, sample_rate_hz, standard)
    if padding not in PADDING_MODES:
        raise SignalError(f"unknown padding {padding!r}; expected one of {PADDING_MODES}", SignalKind.SETTING)
    shortest = minimum_samples(cfc, sample_rate_hz, standard)
    if n < shortest:
        raise SignalError(
            f"record too short for CFC {cfc} at {float(sample_rate_hz):g} Hz: {n} samples, "
            f"need at least {shortest} (one period of the {DESIGN_FACTOR[standard] * cfc:g} Hz "
            f"design frequency)",
            SignalKind.SHAPE,
        )
    if padding == "none":
        return coefficients, 0
    if pad_samples is None:
        return coefficients, min(default_pad_samples(cfc, sample_rate_hz, standard), n - 1)
    pad = int(pad_samples)
    if pad != pad_samples or pad < 0:
        raise SignalError(
            f"pad_samples must be a non-negative integer, got {pad_samples!r}", SignalKind.SETTING
        )
    if padding == "reflect" and pad > n - 1:
        raise SignalError(
            f"record too short for {pad} samples of reflect padding: {n} samples, "
            f"reflection needs at most len − 1 = {n - 1}",
            SignalKind.SHAPE,
        )
    return coefficients, pad


def apply_filter(x: Array, coefficients: Array, pad: int, padding: str) -> Array:
    """The phaseless pair of :func:`cfc_filter` with a checked design (:func:`filter_design`):
    pad each end, forward then backward pass, trim. Traced; ``pad`` and ``padding`` are Python
    values.

    Args:
        x: the samples, time on the last axis.
        coefficients: (b0, b1, b2, a1, a2) as an array.
        pad: the padding length.
        padding: ``"reflect"``, ``"constant"`` or ``"none"``.

    Returns:
        The filtered samples, shaped like ``x``.
    """
    n = x.shape[-1]
    if pad > 0:
        head, tail = x[..., :1], x[..., -1:]
        if padding == "reflect":
            before = 2.0 * head - x[..., 1 : pad + 1][..., ::-1]
            after = 2.0 * tail - x[..., n - 1 - pad : n - 1][..., ::-1]
        else:
            before = jnp.broadcast_to(head, x.shape[:-1] + (pad,))
            after = jnp.broadcast_to(tail, x.shape[:-1] + (pad,))
        x = jnp.concatenate([before, x, after], axis=-1)
    steady_start = padding != "none"
    time_first = jnp.moveaxis(x, -1, 0)
    forward = _section(time_first, coefficients, reverse=False, steady_start=steady_start)
    both = _section(forward, coefficients, reverse=True, steady_start=steady_start)
    return jnp.moveaxis(both, 0, -1)[..., pad : pad + n]


#: :func:`apply_filter` as one program, with the coefficients as an argument so that one
#: compilation serves every class and sample rate of a given shape and padding.
_filter_program = jax.jit(apply_filter, static_argnums=(2, 3))


def _check_shapes(t: Array, x: Array) -> None:
    if t.ndim != 1 or x.ndim == 0 or t.shape[0] != x.shape[-1]:
        raise SignalError(
            f"t must be 1-D with the length of the signal's last axis, got shapes {t.shape} and {x.shape}",
            SignalKind.SHAPE,
        )


def remove_bias(t: ArrayLike, signal: ArrayLike, window: tuple[float, float] = (-0.010, 0.0)) -> Array:
    """Signal layer: the signal less its mean over the pre-impact window t0 ≤ t < t1.

    Default window: the 10 ms before t = 0 (time zero = first contact), using whatever part of
    it the record holds (a record starting at −3 ms uses those 3 ms). Leading axes of
    ``signal`` are a batch and each channel gets its own mean, in the signal's dtype.

    A window that holds no sample raises when ``t`` is concrete. Under tracing (jit, or vmap
    over ``t``), where no exception can be raised, the result is NaN and the same message is a
    ``checkify.debug_check``: ``jax.experimental.checkify.checkify`` of the traced function
    reports it for the member whose window is empty.

    Args:
        t: times (s), 1-D, the length of the signal's last axis.
        signal: the samples.
        window: (t0, t1), the pre-impact window (s).

    Returns:
        The bias-removed signal.

    Raises:
        SignalError: shapes that do not match (``SignalKind.SHAPE``); no sample in the window
            (``SignalKind.WINDOW``).
    """
    t0, t1 = window
    (x,) = as_inexact(signal)
    (t,) = as_inexact(t)
    _check_shapes(t, x)
    message = f"no sample in the bias window [{t0:g}, {t1:g}) s (record spans "
    if isinstance(t, jax.core.Tracer):  # the NaN of debiased stands for the error; checkify reports it
        count = jnp.sum((t >= t0) & (t < t1))
        checkify.debug_check(count > 0, message + "{first:g} to {last:g} s)", first=t[0], last=t[-1])
        return debiased(t, x, window)
    times = np.asarray(t)
    if not np.any((times >= t0) & (times < t1)):
        raise SignalError(message + f"{times[0]:g} to {times[-1]:g} s)", SignalKind.WINDOW)
    return _debias_program(t, x, window)


def debiased(t: Array, x: Array, window: tuple[float, float]) -> Array:
    """The traced part of :func:`remove_bias` (no check): ``x`` less its mean over the window,
    NaN where the window holds no sample.

    Args:
        t: times (s), 1-D.
        x: the samples, time on the last axis.
        window: (t0, t1), the pre-impact window (s).

    Returns:
        The bias-removed samples.
    """
    inside = (t >= window[0]) & (t < window[1])
    count = jnp.sum(inside)
    total = jnp.sum(jnp.where(inside, x, 0.0), axis=-1, keepdims=True)
    mean = jnp.where(count > 0, total / jnp.maximum(count, 1).astype(x.dtype), jnp.nan)
    return x - mean.astype(x.dtype)


#: :func:`debiased` as one program (the window's times are traced: any window reuses it).
_debias_program = jax.jit(debiased)


def resample(
    t: ArrayLike,
    signal: ArrayLike,
    new_rate_hz: float,
    *,
    t_start: float | None = None,
    n_samples: int | None = None,
) -> tuple[Array, Array]:
    """Signal layer: (t_new, signal_new) on a uniform grid of ``new_rate_hz`` by linear
    interpolation (``jnp.interp``) along the last axis; leading axes of ``signal`` are a batch.

    The grid is t_new[k] = t_start + k/new_rate_hz, k = 0 … n_samples − 1, by default from
    t[0] to the last grid point not after t[-1] (this needs a concrete ``t``; pass ``t_start``
    and ``n_samples`` to jit over ``t`` too). ``t`` must increase; grid points outside it take
    the end values. Linear interpolation is no anti-aliasing filter: when lowering the rate,
    :func:`cfc_filter` first (the CFC's design frequency must lie well below the new Nyquist
    frequency). Differentiable in the signal (and in ``t`` away from the sample points).

    Args:
        t: increasing times (s), 1-D, the length of the signal's last axis.
        signal: the samples.
        new_rate_hz: the new sample rate (Hz), a Python number.
        t_start: the first grid time (s); default t[0].
        n_samples: the grid's length; default up to t[-1] (needs a concrete ``t``).

    Returns:
        (t_new, signal_new).

    Raises:
        SignalError: a bad rate (``SignalKind.SETTING``), shapes that do not match or an
            empty grid (``SignalKind.SHAPE``).
    """
    rate = float(new_rate_hz)
    if not (math.isfinite(rate) and rate > 0):
        raise SignalError(
            f"new_rate_hz must be a positive finite number, got {new_rate_hz!r}", SignalKind.SETTING
        )
    t, x = as_inexact(t, signal)
    _check_shapes(t, x)
    start = t[0] if t_start is None else jnp.asarray(t_start, t.dtype)
    if n_samples is None:
        span = float(t[-1]) - float(start)
        # A relative tolerance keeps t[-1] on the grid when it is a whole number of steps.
        n_samples = math.floor(span * rate * (1 + 1e-9) + 1e-9) + 1
    n_samples = int(n_samples)
    if n_samples < 1:
        raise SignalError(f"the new grid would hold {n_samples} samples", SignalKind.SHAPE)
    t_new = start + jnp.arange(n_samples, dtype=t.dtype) / rate
    flat = x.reshape(-1, x.shape[-1])
    values = jax.vmap(lambda row: jnp.interp(t_new, t, row))(flat)
    return t_new, values.reshape(x.shape[:-1] + (n_samples,))


def cumulative_integral(t: ArrayLike, signal: ArrayLike, initial: ArrayLike = 0.0) -> Array:
    """Signal layer: running trapezoid integral ∫ signal dt along the last axis, same length as
    the signal, starting at ``initial`` (acceleration → velocity → displacement).

    out[0] = initial, out[k] = initial + Σ_{i<k} (t[i+1] − t[i])·(x[i] + x[i+1])/2, by
    ``jnp.cumsum``. ``t`` (s) is 1-D with the length of the last axis (uneven steps allowed);
    ``initial`` broadcasts against the leading (batch) axes, e.g. v0 per channel.

    Args:
        t: times (s), 1-D, the length of the signal's last axis.
        signal: the integrand.
        initial: the value at t[0].

    Returns:
        The running integral, shaped like ``signal``.

    Raises:
        SignalError: shapes that do not match (``SignalKind.SHAPE``).
    """
    t, x, initial = as_inexact(t, signal, initial)
    _check_shapes(t, x)
    increments = 0.5 * jnp.diff(t) * (x[..., 1:] + x[..., :-1])
    running = jnp.concatenate([jnp.zeros_like(x[..., :1]), jnp.cumsum(increments, axis=-1)], axis=-1)
    return jnp.asarray(initial)[..., None] + running
