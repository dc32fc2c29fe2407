"""Signal layer: CFC filters against scipy and SAE J211-1, bias removal, resampling, integration."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.signal
from jax.experimental import checkify

from jaxcrash.signal import (
    CFC_CLASSES,
    SignalError,
    SignalKind,
    cfc_coefficients,
    cfc_filter,
    cumulative_integral,
    default_pad_samples,
    minimum_samples,
    remove_bias,
    resample,
)

RATES = (10000, 12500, 20000)


@pytest.mark.parametrize("fs", RATES)
@pytest.mark.parametrize("cfc", CFC_CLASSES)
def test_j211_section_is_scipy_butterworth(cfc, fs):
    b0, b1, b2, a1, a2 = cfc_coefficients(cfc, fs)
    b, a = scipy.signal.butter(2, 2.0775 * cfc, fs=fs)
    np.testing.assert_allclose([b0, b1, b2], b, rtol=1e-12)
    # J211 writes y[n] = … + a1·y[n−1] + a2·y[n−2]; scipy writes a[0]·y[n] + a[1]·y[n−1] + …
    np.testing.assert_allclose([1.0, -a1, -a2], a, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("cfc", CFC_CLASSES)
def test_iso6487_differs_only_in_design_frequency(cfc):
    fs = 20000
    b0, b1, b2, a1, a2 = cfc_coefficients(cfc, fs, standard="iso6487")
    b, a = scipy.signal.butter(2, 1.25 * 5 / 3 * cfc, fs=fs)
    np.testing.assert_allclose([b0, b1, b2, 1.0, -a1, -a2], [*b, *a], rtol=1e-12, atol=1e-15)


def _scipy_section(cfc, fs, standard="j211"):
    b0, b1, b2, a1, a2 = cfc_coefficients(cfc, fs, standard)
    return np.array([b0, b1, b2]), np.array([1.0, -a1, -a2])


@pytest.mark.parametrize(
    "padding, padtype, pad_samples",
    [("reflect", "odd", None), ("reflect", "odd", 37), ("constant", "constant", 150)],
)
@pytest.mark.parametrize("cfc, fs", [(60, 10000), (180, 12500), (1000, 20000)])
def test_forward_backward_matches_filtfilt(padding, padtype, pad_samples, cfc, fs):
    x = np.random.default_rng(cfc + fs).normal(size=(3, 600)).cumsum(axis=-1)
    n = x.shape[-1]
    pad = min(default_pad_samples(cfc, fs), n - 1) if pad_samples is None else pad_samples
    b, a = _scipy_section(cfc, fs)
    expected = scipy.signal.filtfilt(b, a, x, padtype=padtype, padlen=pad, axis=-1)
    got = cfc_filter(x, fs, cfc, padding=padding, pad_samples=pad_samples)
    np.testing.assert_allclose(np.asarray(got), expected, rtol=0, atol=1e-9 * np.abs(x).max())


def test_no_padding_is_zero_state_recursion():
    x = np.random.default_rng(1).normal(size=300)
    b, a = _scipy_section(180, 10000)
    forward = scipy.signal.lfilter(b, a, x)
    expected = scipy.signal.lfilter(b, a, forward[::-1])[::-1]
    got = cfc_filter(x, 10000, 180, padding="none")
    np.testing.assert_allclose(np.asarray(got), expected, atol=1e-12)


def _steady_gains(fs, cfc, freqs, duration=0.2):
    """Steady-state gain of the filter for each frequency: a batch of long sines, amplitude by
    least squares over the middle half of the record (far from the padded ends)."""
    n = int(duration * fs)
    t = np.arange(n) / fs
    sines = jnp.asarray(np.sin(2 * np.pi * freqs[:, None] * t))
    # One padding length for every class (≥ each default) shares one compilation.
    y = np.asarray(cfc_filter(sines, fs, cfc, pad_samples=700))
    middle = slice(n // 4, 3 * n // 4)
    gains = []
    for f, row in zip(freqs, y):
        phase = 2 * np.pi * f * t[middle]
        basis = np.stack([np.sin(phase), np.cos(phase)], axis=1)
        coefficients, *_ = np.linalg.lstsq(basis, row[middle], rcond=None)
        gains.append(np.hypot(*coefficients))
    return np.array(gains)


def test_ideal_design_puts_minus_3db_at_five_thirds_cfc():
    # The phaseless pair is |H|² of a 2-pole Butterworth at f_d = 2.0775·CFC: −3 dB where
    # (f/f_d)⁴ = √2 − 1, i.e. at 2.0775·(√2 − 1)^¼·CFC = 1.6667·CFC, J211's F_N = 5/3·CFC
    # (100, 300, 1000 Hz for CFC 60, 180, 600).
    assert 2.0775 * (math.sqrt(2) - 1) ** 0.25 == pytest.approx(5 / 3, rel=2e-4)


@pytest.mark.parametrize("cfc", CFC_CLASSES)
def test_sine_response(cfc):
    fs = 20000
    # Pass band: flat well below the class, within J211's ±0.5 dB up to F_H = CFC.
    low = np.array([0.05 * cfc, 0.1 * cfc, 0.5 * cfc, cfc])
    freqs = np.linspace(cfc, 3 * cfc, 77)
    all_db = 20 * np.log10(_steady_gains(fs, cfc, np.concatenate([low, freqs])))
    low_db, gains_db = all_db[:4], all_db[4:]
    np.testing.assert_allclose(low_db[:2], 0.0, atol=1e-3)
    assert np.all(np.abs(low_db) < 0.5)
    # −3 dB crossing and a monotone fall above the class.
    assert np.all(np.diff(gains_db) < 0)
    i = int(np.argmax(gains_db < -3.0))
    f3 = np.interp(-3.0, gains_db[[i, i - 1]], freqs[[i, i - 1]])
    # Frequency response of the digital design (bilinear warping moves it up slightly at
    # CFC 600 and 1000: 1004 Hz and 1686 Hz at 20 kHz).
    b, a = _scipy_section(cfc, fs)
    _, h = scipy.signal.freqz(b, a, worN=freqs, fs=fs)
    np.testing.assert_allclose(gains_db, 20 * np.log10(np.abs(h) ** 2), atol=2e-3)
    assert f3 == pytest.approx(5 / 3 * cfc, rel=0.012)


def test_jit_vmap_and_dtype():
    fs, cfc = 10000, 180
    x = np.random.default_rng(2).normal(size=(4, 256))
    direct = cfc_filter(x, fs, cfc)
    jitted = jax.jit(lambda s: cfc_filter(s, fs, cfc))(x)
    mapped = jax.vmap(lambda s: cfc_filter(s, fs, cfc))(x)
    rows = jnp.stack([cfc_filter(row, fs, cfc) for row in x])
    np.testing.assert_allclose(np.asarray(jitted), np.asarray(direct), atol=1e-12)
    np.testing.assert_allclose(np.asarray(mapped), np.asarray(rows), atol=1e-12)
    assert direct.dtype == jnp.float64
    single = cfc_filter(jnp.asarray(x, jnp.float32), fs, cfc)
    assert single.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(single), np.asarray(direct), atol=1e-5)
    assert cfc_filter(np.arange(64), fs, cfc).dtype == jnp.float64  # integers: default float


def test_grad_through_filter_matches_finite_differences():
    fs, cfc = 10000, 60
    t = jnp.arange(400) / fs

    @jax.jit
    def loss(params):
        amplitude, omega = params
        pulse = amplitude * jnp.sin(omega * t) * jnp.exp(-t / 0.01)
        return jnp.sum(cfc_filter(pulse, fs, cfc) ** 2)

    params = jnp.array([3.0, 150.0])
    grad = jax.grad(loss)(params)
    step = 1e-6 * params
    fd = [
        (loss(params.at[k].add(step[k])) - loss(params.at[k].add(-step[k]))) / (2 * step[k]) for k in range(2)
    ]
    np.testing.assert_allclose(np.asarray(grad), np.asarray(fd), rtol=1e-6)
    # The filter is linear: its vector–Jacobian product is the transposed filter.
    x = jnp.asarray(np.random.default_rng(3).normal(size=128))
    w = jnp.asarray(np.random.default_rng(4).normal(size=128))
    g = jax.grad(lambda s: jnp.dot(w, cfc_filter(s, fs, 1000)))(x)
    impulses = cfc_filter(jnp.eye(128), fs, 1000)  # row i: the response to a unit impulse at i
    np.testing.assert_allclose(np.asarray(g), np.asarray(impulses @ w), atol=1e-12)


def test_invalid_settings_raise():
    x = np.zeros(500)
    with pytest.raises(ValueError, match="CFC class 100"):
        cfc_filter(x, 10000, 100)
    with pytest.raises(ValueError, match="CFC class 100"):
        cfc_coefficients(100, 10000)
    short = minimum_samples(60, 10000)
    assert short == math.ceil(10000 / (2.0775 * 60))
    with pytest.raises(ValueError, match="too short"):
        cfc_filter(np.zeros(short - 1), 10000, 60)
    cfc_filter(np.zeros(short), 10000, 60)  # just long enough (padding capped at len − 1)
    with pytest.raises(ValueError, match="too short"):
        cfc_filter(np.zeros(50), 10000, 1000, pad_samples=50)
    with pytest.raises(ValueError, match="Nyquist"):
        cfc_filter(x, 3000, 1000)
    with pytest.raises(ValueError, match="padding"):
        cfc_filter(x, 10000, 60, padding="mirror")
    with pytest.raises(ValueError, match="standard"):
        cfc_coefficients(60, 10000, standard="iso")


def test_remove_bias():
    fs = 10000
    t = np.arange(-200, 800) / fs
    bias = np.array([[0.3], [-1.2]])
    pulse = np.where(t >= 0, -300 * np.sin(np.pi * np.clip(t, 0, 0.08) / 0.08), 0.0)
    x = pulse + bias
    expected = np.broadcast_to(pulse, x.shape)
    np.testing.assert_allclose(np.asarray(remove_bias(t, x)), expected, atol=1e-12)
    # Only what the record holds of the window: a record starting at −3 ms.
    late = t >= -0.003
    got = remove_bias(t[late], x[:, late])
    np.testing.assert_allclose(np.asarray(got), expected[:, late], atol=1e-12)
    assert remove_bias(t, jnp.asarray(x, jnp.float32)).dtype == jnp.float32
    with pytest.raises(ValueError, match="no sample"):
        remove_bias(t, x, window=(1.0, 2.0))
    traced = jax.jit(lambda tt, xx: remove_bias(tt, xx, window=(1.0, 2.0)))(t, x)
    assert np.all(np.isnan(np.asarray(traced)))


def test_bad_input_is_a_signal_error_with_a_kind():
    x = np.zeros(500)
    cases = [
        (lambda: cfc_filter(x, 10000, 100), SignalKind.SETTING),
        (lambda: cfc_filter(x, 3000, 1000), SignalKind.SETTING),
        (lambda: cfc_filter(x, 10000, 60, padding="mirror"), SignalKind.SETTING),
        (lambda: cfc_filter(np.zeros(10), 10000, 60), SignalKind.SHAPE),
        (lambda: remove_bias(np.arange(4.0), np.zeros(5)), SignalKind.SHAPE),
        (lambda: remove_bias(np.arange(500) / 1e4, x, window=(1.0, 2.0)), SignalKind.WINDOW),
        (lambda: resample(np.arange(500) / 1e4, x, -1.0), SignalKind.SETTING),
    ]
    for call, kind in cases:
        with pytest.raises(SignalError) as raised:
            call()
        assert raised.value.kind is kind, raised.value
        assert isinstance(raised.value, ValueError)


def test_remove_bias_rejects_the_bad_member_of_a_vmapped_batch_with_the_same_message():
    """Under vmap over t (and jit) no exception can be raised: the bad member's result is NaN,
    and checkify reports the message a single eager call raises."""
    fs = 10000
    t = np.arange(-200, 800) / fs
    times = np.stack([t, t + 0.05])  # the second record starts at 30 ms: no pre-impact sample
    x = np.ones_like(times)
    with pytest.raises(SignalError) as eager:
        remove_bias(times[1], x[1])
    batched = jax.jit(jax.vmap(remove_bias))
    out = np.asarray(batched(times, x))
    assert np.all(np.isfinite(out[0])) and np.all(np.isnan(out[1]))
    error, checked = checkify.checkify(batched)(times, x)
    np.testing.assert_array_equal(np.asarray(checked), out)
    assert error.get() is not None and error.get().startswith(str(eager.value))
    good, _ = checkify.checkify(batched)(times[:1], x[:1])
    assert good.get() is None


def test_resample_linear():
    t = np.linspace(0.0, 0.1, 101)  # 1 kHz
    x = np.stack([3.0 * t - 1.0, np.sin(40 * t)])
    t_new, x_new = resample(t, x, 2500.0)
    assert t_new.shape == (251,) and x_new.shape == (2, 251)
    np.testing.assert_allclose(np.asarray(t_new[-1]), 0.1, atol=1e-12)
    np.testing.assert_allclose(np.asarray(x_new[0]), 3.0 * np.asarray(t_new) - 1.0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(x_new[1]), np.interp(t_new, t, x[1]), atol=1e-12)
    jitted = jax.jit(lambda tt, xx: resample(tt, xx, 2500.0, t_start=0.0, n_samples=251)[1])(t, x)
    np.testing.assert_allclose(np.asarray(jitted), np.asarray(x_new), atol=1e-12)


def test_cumulative_integral():
    t = np.sort(np.random.default_rng(5).uniform(0, 0.1, 200))
    a = np.stack([np.cos(30 * t), -9.81 * np.ones_like(t)])
    v = cumulative_integral(t, a, initial=jnp.array([0.0, 15.0]))
    expected = np.stack([np.r_[0.0, scipy.integrate.cumulative_trapezoid(row, t)] for row in a])
    np.testing.assert_allclose(np.asarray(v), expected + np.array([[0.0], [15.0]]), atol=1e-12)
    # Exact for a constant acceleration: v = v0 + a·(t − t0), then x by integrating again.
    np.testing.assert_allclose(np.asarray(v[1]), 15.0 - 9.81 * (t - t[0]), atol=1e-12)
    x = cumulative_integral(t, v[1])
    assert x.shape == t.shape and float(x[0]) == 0.0
    single = jnp.asarray(a, jnp.float32)
    assert cumulative_integral(t, single).dtype == jnp.float64  # the common dtype
    assert cumulative_integral(jnp.asarray(t, jnp.float32), single).dtype == jnp.float32
