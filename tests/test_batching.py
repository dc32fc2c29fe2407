"""The chunked batch map (``jaxcrash.batching``): results equal a plain ``vmap`` over the whole
batch, whatever the chunk size (padding trimmed, row order kept, row selections honoured); one
compilation serves every batch size; the progress bar goes to the stream it is given."""

from __future__ import annotations

import io

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxcrash.batching import map_chunked, progress_bar, wants_progress


def _row(x, y):
    """A per-row function with a pytree result: a scalar, a vector and a nested pair."""
    return {"sum": jnp.sum(x * y), "scaled": 2.0 * x + y, "pair": (jnp.max(x), jnp.arange(3) * y)}


def _inputs(n, m=5, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, m)), rng.standard_normal(n)


def _assert_trees_equal(got, expected):
    flat_got, tree_got = jax.tree_util.tree_flatten(got)
    flat_expected, tree_expected = jax.tree_util.tree_flatten(expected)
    assert tree_got == tree_expected
    for a, b in zip(flat_got, flat_expected):
        assert isinstance(a, np.ndarray) and a.shape == np.shape(b)
        np.testing.assert_allclose(a, np.asarray(b), rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("n, chunk", [(1, 4), (4, 4), (5, 4), (13, 4), (7, 1), (3, 10)])
def test_chunks_equal_one_plain_vmap(n, chunk):
    x, y = _inputs(n)
    batched = jax.jit(jax.vmap(lambda part: _row(*part)))
    got = map_chunked(batched, (x, y), chunk)
    _assert_trees_equal(got, jax.vmap(_row)(x, y))
    assert got["sum"].shape == (n,)  # padding rows trimmed


@pytest.mark.parametrize("in_flight", [None, 1, 2])
def test_row_selection_shared_arguments_and_in_flight(in_flight):
    x, y = _inputs(11)
    rows = np.array([9, 0, 4, 4, 10, 2, 7])
    offset = np.float64(0.5)
    fn = jax.jit(jax.vmap(lambda shift, part: _row(part[0] + shift, part[1]), in_axes=(None, 0)))
    got = map_chunked(fn, (x, y), 3, rows=rows, shared=offset, in_flight=in_flight)
    _assert_trees_equal(got, jax.vmap(_row)(x[rows] + offset, y[rows]))


def test_devices_round_robin_match_the_default_placement():
    x, y = _inputs(9)
    fn = jax.jit(jax.vmap(lambda t, part: _row(part[0] * t, part[1]), in_axes=(None, 0)))
    t = np.float64(3.0)
    devices = jax.local_devices()
    on_devices = map_chunked(fn, (x, y), 2, shared=t, devices=devices * 2)  # a device listed twice
    _assert_trees_equal(on_devices, map_chunked(fn, (x, y), 2, shared=t))


def test_one_compilation_for_any_number_of_chunks():
    traces = []

    def row(x):
        traces.append(1)  # runs once per trace (compilation), not per call
        return jnp.cumsum(x)

    fn = jax.jit(jax.vmap(row))
    for n in (1, 3, 4, 9, 17):
        x = _inputs(n)[0]
        np.testing.assert_allclose(map_chunked(fn, x, 4), np.cumsum(x, axis=1), rtol=1e-12)
    assert len(traces) == 1


def test_empty_selection_and_no_inputs():
    x, _ = _inputs(3)
    fn = jax.jit(jax.vmap(jnp.sum))
    assert map_chunked(fn, x, 2, rows=np.array([], int)) is None
    with pytest.raises(ValueError):
        map_chunked(fn, (), 2)


def test_progress_goes_to_the_given_stream():
    x, _ = _inputs(10)
    fn = jax.jit(jax.vmap(jnp.sum))
    stream = io.StringIO()
    map_chunked(fn, x, 3, label="test batch", progress=True, stream=stream)
    text = stream.getvalue()
    assert "test batch" in text and "10/10" in text
    quiet = io.StringIO()
    map_chunked(fn, x, 3, label="test batch", progress=False, stream=quiet)
    assert quiet.getvalue() == ""


def test_an_open_bar_is_advanced_by_each_map():
    x, _ = _inputs(6)
    fn = jax.jit(jax.vmap(jnp.sum))
    stream = io.StringIO()
    with progress_bar(12, "two maps", enabled=True, stream=stream) as bar:
        map_chunked(fn, x, 4, bar=bar)
        assert bar.n == 6
        map_chunked(fn, x, 4, bar=bar)
        assert bar.n == 12
    assert "12/12" in stream.getvalue()


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_default_is_a_long_batch_on_a_terminal():
    assert wants_progress(None, True, _Terminal())
    assert not wants_progress(None, False, _Terminal())
    assert not wants_progress(None, True, io.StringIO())  # not a terminal
    assert wants_progress(True, False, io.StringIO()) and not wants_progress(False, True, _Terminal())
