"""Benchmark: 100 000 traces × 2000 samples streamed through ``fit_batch`` within bounded memory.

The traces are synthetic Kelvin pulses (k, c drawn as in benchmarks/fit.py, 0.5 g white noise),
written once to a float32 ``.npy`` file in a temporary folder (800 MB: the natural storage of
measured traces) and passed to ``jaxcrash.fit_batch`` memory-mapped (``np.load(...,
mmap_mode="r")``): the fit converts and holds ``block_size`` traces at a time, so the process's
resident memory stays far below the file's size plus the batch's results. Each run is a fresh
child process (``--child``), so its peak resident set (``ru_maxrss``) is its own; both dtypes
of the computation are measured. Reported per run: wall time, time per trace, peak RSS (GiB),
the fraction converged and the median relative error of k and c against the truth.

    python benchmarks/stream.py [--traces 100000] [--samples 2000]

Prints a table and writes benchmarks/results/stream.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).parent / "results" / "stream.json"
LIMIT_GIB = 2.0
MASS, SPEED = 1500.0, 15.6
WRITE_CHUNK = 5000


def write_traces(path: Path, n: int, m: int) -> None:
    """n noisy Kelvin traces of m samples (float32) to ``path`` (.npy), their k, c beside it."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np

    from jaxcrash.models import kelvin
    from jaxcrash.units import STANDARD_GRAVITY

    rng = np.random.default_rng(0)
    t = np.arange(m) * 1e-4 - 0.01
    k = rng.uniform(5e5, 1.2e6, n)
    c = rng.uniform(0.6e4, 2.0e4, n)
    out = np.lib.format.open_memmap(path, mode="w+", dtype=np.float32, shape=(n, m))
    response = jax.jit(jax.vmap(lambda k, c: kelvin.response(kelvin.Params(k, c), t, v0=SPEED, mass=MASS)[2]))
    for begin in range(0, n, WRITE_CHUNK):
        part = slice(begin, min(begin + WRITE_CHUNK, n))
        accel = np.asarray(response(k[part], c[part]))
        out[part] = accel + rng.normal(scale=0.5 * STANDARD_GRAVITY, size=accel.shape)
    out.flush()
    del out
    np.save(path.with_suffix(".truth.npy"), np.stack([k, c]))


def child(path: Path, dtype: str) -> None:
    """One streamed fit (the child process): prints its figures as JSON."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np

    import jaxcrash

    accel = np.load(path, mmap_mode="r")
    k, c = np.load(path.with_suffix(".truth.npy"))
    t = np.arange(accel.shape[1]) * 1e-4 - 0.01
    start = time.perf_counter()
    result = jaxcrash.fit_batch(t, accel, v0=SPEED, mass=MASS, model="kelvin", dtype=dtype, progress=False)
    wall = time.perf_counter() - start
    print(
        json.dumps(
            {
                "dtype": dtype,
                "wall_s": wall,
                "per_trace_ms": 1e3 * wall / accel.shape[0],
                "peak_rss_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
                "converged_fraction": float(np.mean(result.converged)),
                "k_median_rel_error": float(np.median(np.abs(result.params["k"] / k - 1))),
                "c_median_rel_error": float(np.median(np.abs(result.params["c"] / c - 1))),
            }
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--traces", type=int, default=100_000)
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--child", nargs=2, metavar=("PATH", "DTYPE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(Path(args.child[0]), args.child[1])
        return
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "traces.npy"
        start = time.perf_counter()
        write_traces(path, args.traces, args.samples)
        written_s = time.perf_counter() - start
        runs = []
        for dtype in ("float64", "float32"):
            done = subprocess.run(
                [sys.executable, __file__, "--child", str(path), dtype],
                capture_output=True,
                text=True,
                check=True,
            )
            runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
        file_gib = path.stat().st_size / 2**30
    size = f"float32 file {file_gib:.2f} GiB (written in {written_s:.1f} s)"
    print(f"{args.traces} traces × {args.samples} samples, {size}")
    print(f"{'dtype':8s} {'wall [s]':>9s} {'per trace [ms]':>15s} {'peak RSS [GiB]':>15s} {'converged':>10s}")
    for run in runs:
        print(
            f"{run['dtype']:8s} {run['wall_s']:9.1f} {run['per_trace_ms']:15.3f} "
            f"{run['peak_rss_gib']:15.2f} {run['converged_fraction']:10.4f}"
        )
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(
        json.dumps(
            {
                "benchmark": "streamed fit_batch (benchmarks/stream.py)",
                "traces": args.traces,
                "samples": args.samples,
                "file_gib": file_gib,
                "limit_gib": LIMIT_GIB,
                "within_limit": all(run["peak_rss_gib"] <= LIMIT_GIB for run in runs),
                "cpus": os.cpu_count(),
                "machine": platform.machine(),
                "runs": runs,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
