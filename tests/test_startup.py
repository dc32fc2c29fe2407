"""The commands that need no JAX start without it: ``jaxcrash --help``, ``jaxcrash info`` on
each format (EV5, ISO-MME, CSV) and ``import jaxcrash`` import neither JAX nor matplotlib
(their timing against a bare ``import numpy`` is measured by benchmarks/startup.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from data_root import nhtsa_test_dir
from test_mme import make_spec, write_mme

HEAVY = ("jax", "jaxlib", "matplotlib", "scipy", "optax")


def loaded_after(*argv: str) -> tuple[int, str, list[str]]:
    """Runs ``jaxcrash argv`` in a fresh interpreter: (status, stdout, heavy modules loaded)."""
    script = (
        "import contextlib, io, json, sys\n"
        "from jaxcrash.app.cli import main\n"
        "out = io.StringIO()\n"
        "with contextlib.redirect_stdout(out):\n"
        "    try:\n"
        f"        status = main({list(argv)!r})\n"
        "    except SystemExit as exit:\n"
        "        status = exit.code\n"
        f"heavy = sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))\n"
        "print(json.dumps([status, out.getvalue(), heavy]))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=True
    )
    status, out, heavy = json.loads(done.stdout.splitlines()[-1])
    return status, out, heavy


def test_import_jaxcrash_loads_no_jax():
    done = subprocess.run(
        [sys.executable, "-c", "import sys, jaxcrash, jaxcrash.io; print('jax' in sys.modules)"],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    assert done.stdout.strip() == "False"


def test_help_starts_without_jax():
    status, out, heavy = loaded_after("--help")
    assert status == 0 and "info" in out and "fit" in out
    assert heavy == []


def test_fit_help_still_lists_the_models_and_solvers():
    status, out, _ = loaded_after("fit", "--help")
    assert status == 0
    assert "kelvin" in out and "macmillan" in out and "lm" in out and "soft_l1" in out


@pytest.fixture(params=["ev5", "mme", "csv"])
def test_path(request, tmp_path) -> Path:
    if request.param == "ev5":
        return nhtsa_test_dir(10146)
    if request.param == "mme":
        return write_mme(tmp_path, make_spec())
    path = tmp_path / "pulse.csv"
    path.write_text("time (s),a (g)\n" + "\n".join(f"{i * 1e-4:.4f},{-(i % 7):.1f}" for i in range(200)))
    return path


def test_info_starts_without_jax(test_path):
    status, out, heavy = loaded_after("info", str(test_path), "--json")
    assert status == 0
    assert json.loads(out)["channels"], out
    assert heavy == []


@pytest.mark.parametrize("setting", ["off", "DIR"])
def test_the_persistent_cache_follows_jaxcrash_cache(setting, tmp_path):
    value = str(tmp_path / "cache") if setting == "DIR" else setting
    script = (
        "from jaxcrash.app.cli import _configure_jax\n"
        "_configure_jax()\n"
        "import jax\n"
        "print(jax.config.jax_compilation_cache_dir, jax.config.jax_enable_x64)\n"
    )
    env = {**os.environ, "JAXCRASH_CACHE": value}
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=True, env=env
    )
    directory, x64 = done.stdout.split()
    assert x64 == "True"
    assert directory == (value if setting == "DIR" else "None")
