"""Leaf: compiled programs kept between processes (jaxcrash.program_cache).

A fit runs in fresh processes on one cache folder: the second loads every program of the fit
instead of tracing it, and gives the same numbers; a lost or damaged file is compiled again
(and a program JAX's own cache returns is never what is kept: loaded again it would lack its
kernels); the folder stays under its size limit."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxcrash import compilation, program_cache

#: A fit of a labelled synthetic haversine pulse (Kelvin: its solve calls LAPACK, the case that
#: crashed a loaded program before the runtime was prepared), printed as JSON with the
#: programs JAX traced and the cache-hit events it recorded.
FIT_SCRIPT = r"""
import json, logging, re, sys
import jax
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir", sys.argv[1])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
if "jax-keeps-a-copy" in sys.argv[2:]:  # as under a JAX without the setting that stops it
    import contextlib
    import jaxcrash.program_cache
    jaxcrash.program_cache._not_in_jax_cache = contextlib.nullcontext
traced = []
class Collect(logging.Handler):
    def emit(self, record):
        found = re.match(r"Finished tracing (\S+) for jit", record.getMessage())
        if found:
            traced.append(found.group(1))
handler = Collect(level=logging.DEBUG)
for name in ("jax._src.interpreters.pxla", "jax._src.dispatch", "jax._src.pjit"):
    logging.getLogger(name).addHandler(handler)
jax.config.update("jax_log_compiles", True)
import numpy as np
from jaxcrash.fit import fit_arrays
from jaxcrash.models import haversine
t = np.arange(-100, 2400) * 1e-4
_, _, accel = haversine.response(haversine.Params(400.0, 0.09), t, v0=15.5)
noisy = np.asarray(accel) + 2.0 * np.random.default_rng(3).standard_normal(t.size)
result = fit_arrays(t, noisy, "kelvin", v0=15.5, mass=1500.0, rating=False)
print(json.dumps({"params": list(map(float, result.params)), "cost": float(result.solution.cost),
                  "traced": traced}))
"""


def _fit_in_fresh_process(cache: Path, *, jax_keeps_a_copy: bool = False) -> dict:
    env = {key: value for key, value in os.environ.items() if not key.startswith("JAX_")}
    argv = [sys.executable, "-c", FIT_SCRIPT, str(cache)] + (["jax-keeps-a-copy"] if jax_keeps_a_copy else [])
    done = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def _fit_programs(traced: list[str]) -> list[str]:
    return [name for name in traced if any(part in name for part in ("solve", "initial"))]


def test_a_second_process_loads_the_fit_instead_of_tracing_it_and_gets_the_same_numbers(tmp_path):
    first = _fit_in_fresh_process(tmp_path)
    assert _fit_programs(first["traced"]), first["traced"]  # the first process traced them
    kept = list((tmp_path / program_cache.FOLDER).iterdir())
    assert len(kept) >= 3  # solve, start, fitted curve
    # Kept here, they are not written to JAX's own cache as well (its files are named by the
    # program, which a kept program's name says).
    assert not [path.name for path in tmp_path.iterdir() if "__kept_" in path.name]
    second = _fit_in_fresh_process(tmp_path)
    assert _fit_programs(second["traced"]) == [], second["traced"]
    assert second["params"] == first["params"] and second["cost"] == first["cost"]

    # Programs lost or damaged while JAX's own cache holds copies of them (written by a JAX
    # that does not let them be left out): compiled again under a new name (what JAX's cache
    # returns would not load whole), kept, and the numbers unchanged.
    shutil.rmtree(tmp_path / program_cache.FOLDER)
    copied = _fit_in_fresh_process(tmp_path, jax_keeps_a_copy=True)
    assert copied["params"] == first["params"]
    assert [path.name for path in tmp_path.iterdir() if "__kept_" in path.name]
    kept = list((tmp_path / program_cache.FOLDER).iterdir())
    for index, path in enumerate(sorted(kept)):
        if index % 2:
            path.unlink()
        else:
            path.write_bytes(b"not a program")
    third = _fit_in_fresh_process(tmp_path)
    assert third["params"] == first["params"] and third["cost"] == first["cost"]
    rewritten = list((tmp_path / program_cache.FOLDER).iterdir())
    assert len(rewritten) == len(kept) and all(path.stat().st_size > 1000 for path in rewritten)
    fourth = _fit_in_fresh_process(tmp_path)
    assert _fit_programs(fourth["traced"]) == [], fourth["traced"]
    assert fourth["params"] == first["params"] and fourth["cost"] == first["cost"]


@pytest.fixture
def cache_folder(tmp_path, monkeypatch):
    """JAX's persistent cache on, in a folder of this test's, for the test alone."""
    before = program_cache._setting("jax_compilation_cache_dir")
    jax.config.update("jax_compilation_cache_dir", str(tmp_path))
    program_cache.release()
    yield tmp_path / program_cache.FOLDER
    program_cache.release()
    jax.config.update("jax_compilation_cache_dir", before)


def _scaled_sum(x, *, power):
    return jnp.sum(x**power)


def test_in_one_process_a_kept_program_computes_what_jit_does(cache_folder):
    program = compilation.quick_jit(_scaled_sum, static_argnames="power")
    x = np.linspace(0.0, 1.0, 11)
    assert float(program(x, power=3)) == pytest.approx(float(np.sum(x**3)), rel=1e-12)
    assert float(program(x, power=2)) == pytest.approx(float(np.sum(x**2)), rel=1e-12)
    assert len(list(cache_folder.iterdir())) == 2  # one program per static value


def test_the_key_tells_apart_all_a_program_depends_on():
    x = np.zeros(4)
    base = program_cache._key("f", [("a", 1)], ("s",), (x,), {"s": 2})
    assert base is not None
    others = [
        program_cache._key("g", [("a", 1)], ("s",), (x,), {"s": 2}),  # name
        program_cache._key("f", [("a", 0)], ("s",), (x,), {"s": 2}),  # compile options
        program_cache._key("f", [("a", 1)], ("s",), (x,), {"s": 3}),  # static value
        program_cache._key("f", [("a", 1)], ("s",), (np.zeros(5),), {"s": 2}),  # shape
        program_cache._key("f", [("a", 1)], ("s",), (np.zeros(4, np.float32),), {"s": 2}),  # dtype
        program_cache._key("f", [("a", 1)], ("s",), ((x, x),), {"s": 2}),  # structure
    ]
    with jax.enable_x64(False):  # JAX's numeric settings
        others.append(program_cache._key("f", [("a", 1)], ("s",), (x,), {"s": 2}))
    assert len({base, *others}) == 1 + len(others)
    assert base == program_cache._key("f", [("a", 1)], ("s",), (np.ones(4),), {"s": 2})  # values: no
    # A static argument printed with its address has no stable key: not kept.
    assert program_cache._key("f", [], ("s",), (x,), {"s": object()}) is None


def test_closures_and_lambdas_have_no_name_of_their_own():
    scale = 2.0
    assert program_cache.module_level_name(_scaled_sum) == f"{__name__}._scaled_sum"
    assert program_cache.module_level_name(lambda x: x) is None
    assert program_cache.module_level_name(lambda x: scale * x) is None


def test_the_folder_is_trimmed_to_its_limit_least_recently_used_first(tmp_path, monkeypatch):
    for index in range(6):
        path = tmp_path / f"program{index}"
        path.write_bytes(b"x" * 1000)
        os.utime(path, (1000.0 + index, 1000.0 + index))
    monkeypatch.setattr(program_cache, "MAX_BYTES", 3500)
    program_cache._trim(tmp_path)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["program3", "program4", "program5"]


def test_programs_are_lowered_one_at_a_time_in_the_order_asked():
    """While one thread holds its turn (tracing and lowering a program), the others wait, and
    take theirs in the order they asked; a thread may take its turn again inside its own."""
    import threading
    import time

    turns = program_cache._Turns()
    order: list[str] = []
    holding = threading.Event()

    def take(name: str, hold: float = 0.0) -> None:
        with turns.turn(), turns.turn():  # re-entrant: no deadlock
            order.append(name)
            holding.set()
            time.sleep(hold)

    first = threading.Thread(target=take, args=("first", 1.0))
    first.start()
    holding.wait()
    queued = [threading.Thread(target=take, args=(f"queued {i}",)) for i in range(4)]
    for thread in queued:
        thread.start()
        time.sleep(0.05)  # each asks after the one before
    for thread in (first, *queued):
        thread.join(timeout=10)
        assert not thread.is_alive()
    assert order == ["first", "queued 0", "queued 1", "queued 2", "queued 3"]
