"""Benchmark: model evaluation throughput (the roofline later fits are measured against).

Every model's ``response`` is evaluated for N parameter variants × M samples in one jit-compiled,
vmapped call; two of them (half-sine and underdamped Kelvin) also by a vectorised NumPy
implementation of the same closed form, in the same process, as the baseline.
Prints a table and writes benchmarks/results/models.json.

    python benchmarks/models.py [--variants 1000] [--samples 2000] [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxcrash.app.barrier_case import DemoCase  # noqa: E402
from jaxcrash.models import MODELS  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "models.json"


def timed(function, repeats):
    """Median wall time of ``repeats`` calls, after one warm-up call (s)."""
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def numpy_halfsine(P, T, v0, t):
    phase = np.pi * np.clip(t, 0.0, T) / T
    inside = t <= T
    x_c = v0 * np.minimum(t, T) - P * T / np.pi * (np.minimum(t, T) - T / np.pi * np.sin(phase))
    v = v0 - P * T / np.pi * (1 - np.cos(phase))
    return x_c + v * (t - np.minimum(t, T)), v, np.where(inside, -P * np.sin(phase), 0.0)


def numpy_kelvin(k, c, mass, v0, t):
    """Underdamped branch (3.56–3.58) with the contact end t_f = 2·t_X (3.70, 3.72)."""
    omega = np.sqrt(k / mass)
    zeta = c / (2 * mass * omega)
    wd = omega * np.sqrt(1 - zeta**2)
    t_f = 2 * np.arctan2(np.sqrt(1 - zeta**2), zeta) / wd
    tc = np.clip(t, 0.0, t_f)
    decay = np.exp(-zeta * omega * tc)
    x = v0 * decay * np.sin(wd * tc) / wd
    v = v0 * decay * (np.cos(wd * tc) - zeta / np.sqrt(1 - zeta**2) * np.sin(wd * tc))
    a = (
        v0
        * omega
        * decay
        * (-2 * zeta * np.cos(wd * tc) + (2 * zeta**2 - 1) / np.sqrt(1 - zeta**2) * np.sin(wd * tc))
    )
    return x + v * (t - tc), v, np.where(t <= t_f, a, 0.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=1000)
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    case = DemoCase()
    t = jnp.linspace(0.0, 0.2, args.samples)
    scales = jnp.linspace(0.8, 1.2, args.variants)
    rows = []
    for name, params in case.model_params().items():
        model = MODELS[name]
        if name == "kelvin":  # keep every variant underdamped, the branch the NumPy baseline has
            params = model.Params(k=params.k, c=0.5 * params.c)
        batch = model.Params(*(jnp.asarray(float(p)) * scales for p in params))
        evaluate = jax.jit(
            jax.vmap(
                lambda p, model=model: jnp.stack(model.response(p, t, v0=case.speed_mps, mass=case.mass_kg))
            )
        )
        start = time.perf_counter()
        evaluate(batch).block_until_ready()
        compile_s = time.perf_counter() - start
        warm_s = timed(lambda: evaluate(batch).block_until_ready(), args.repeats)
        row = {
            "model": name,
            "compile_s": compile_s,
            "warm_s": warm_s,
            "samples_per_s": args.variants * args.samples / warm_s,
        }
        baseline = None
        t_np = np.asarray(t)[None, :]
        if name == "halfsine":
            P, T = (np.asarray(p)[:, None] for p in batch)
            baseline = lambda: numpy_halfsine(P, T, case.speed_mps, t_np)  # noqa: E731
        elif name == "kelvin":
            k, c = (np.asarray(p)[:, None] for p in batch)
            baseline = lambda: numpy_kelvin(k, c, case.mass_kg, case.speed_mps, t_np)  # noqa: E731
        if baseline is not None:
            reference = np.stack(baseline(), axis=1)
            np.testing.assert_allclose(np.asarray(evaluate(batch)), reference, rtol=1e-9, atol=1e-9)
            numpy_s = timed(baseline, args.repeats)
            row.update(numpy_warm_s=numpy_s, speedup_vs_numpy=numpy_s / warm_s)
        rows.append(row)

    device = jax.devices()[0].device_kind
    print(f"{args.variants} variants x {args.samples} samples, float64, {device}, {os.cpu_count()} CPUs")
    header = f"{'model':<11}{'compile [s]':>12}{'warm [ms]':>11}{'Msamples/s':>12}"
    print(header + f"{'NumPy [ms]':>12}{'speed-up':>10}")
    for row in rows:
        numpy_ms = f"{1e3 * row['numpy_warm_s']:12.1f}" if "numpy_warm_s" in row else f"{'-':>12}"
        speedup = f"{row['speedup_vs_numpy']:9.1f}x" if "speedup_vs_numpy" in row else f"{'-':>10}"
        timing = f"{row['compile_s']:12.2f}{1e3 * row['warm_s']:11.1f}{row['samples_per_s'] / 1e6:12.1f}"
        print(f"{row['model']:<11}{timing}{numpy_ms}{speedup}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(
        json.dumps(
            {
                "variants": args.variants,
                "samples": args.samples,
                "dtype": "float64",
                "device": jax.devices()[0].device_kind,
                "cpus": os.cpu_count(),
                "machine": platform.machine(),
                "jax": jax.__version__,
                "rows": rows,
            },
            indent=2,
        )
        + "\n"
    )
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
