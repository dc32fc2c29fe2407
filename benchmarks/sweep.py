"""Benchmark: sweep throughput, jaxcrash against vectorised NumPy, and two devices against one.

The sweep: a Kelvin front against a rigid barrier at N Latin-hypercube points over stiffness,
damping and speed (ζ < 1 throughout), a whole 0.2 s pulse of 2001 samples per point.

- **jaxcrash**: ``jaxcrash.sweeps.evaluate`` of ``barrier_system("kelvin")``, vmapped in the
  system's chunks (128 points): every characteristic (closed forms and root finds), Kelvin's ζ
  and f, the whole sampled response (``kelvin.response_on_grid``: transition matrices) and its
  OLC — 13 outputs per point.
- **jaxcrash, closed form per sample**: the same system with the pulse from ``kelvin.response``
  at every sample (the sweeps' code before ``response_on_grid``), same chunks.
- **NumPy**: the same points as vectorised NumPy arrays (points × samples), in chunks of 64,
  256, 1024 and 4096 points, the best of them counted: Kelvin's closed-form response
  (3.56–3.58) on the grid, t_X, X, ΔV and ε in closed form (3.60, 3.72), the peak from the grid
  and the OLC from the sampled pulse (the same first-crossing interpolation as
  ``jaxcrash.signal.metrics``) — 5 outputs per point, a subset of jaxcrash's work. The common
  outputs are compared (an oracle both ways).
- **devices**: the jaxcrash sweep in two child processes, one with one host device and one with
  two (``XLA_FLAGS=--xla_force_host_platform_device_count=2``), each timing its warm evaluation.

Both sides run warm (a first call compiles / warms the caches, then the best of three).

    python benchmarks/sweep.py [--points 100000]

Prints a table and writes benchmarks/results/sweep.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results" / "sweep.json"
RANGES = {"k_N_per_m": (3.0e5, 1.2e6), "c_Ns_per_m": (1.0e4, 4.0e4), "speed_kmh": (30.0, 64.0)}
MASS = 1500.0
NUMPY_CHUNKS = (64, 256, 1024, 4096)
OLC_FREE_FLIGHT, OLC_RESTRAINT = 0.065, 0.235


def _first_reach(t, y, level, allowed):
    """Rows' first time y ≥ level among allowed samples, interpolated from the sample before."""
    hit = (y >= level) & allowed
    i = np.argmax(hit, axis=1)
    before = np.maximum(i - 1, 0)
    rows = np.arange(len(y))
    y0, y1 = y[rows, before], y[rows, i]
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = np.clip((level - y0) / (y1 - y0), 0.0, 1.0)
    fraction = np.where(i == before, 1.0, np.nan_to_num(fraction))
    time = t[before] + fraction * (t[i] - t[before])
    return np.where(hit.any(axis=1), time, np.nan)


def _interp_rows(time, t, y):
    dt = t[1] - t[0]
    j = np.clip(np.floor(np.nan_to_num(time) / dt).astype(int), 0, len(t) - 2)
    rows = np.arange(len(y))
    w = (np.nan_to_num(time) - t[j]) / dt
    return np.where(np.isnan(time), np.nan, y[rows, j] * (1 - w) + y[rows, j + 1] * w)


def numpy_sweep(points: np.ndarray, t: np.ndarray) -> np.ndarray:
    """X, ΔV, ε, peak, OLC of each point (k, c, speed km/h), vectorised NumPy, ζ < 1."""
    k, c, v0 = points[:, 0:1], points[:, 1:2], points[:, 2:3] / 3.6
    sigma = c / (2 * MASS)
    wd = np.sqrt(k / MASS - sigma**2)
    t_x = np.arctan2(wd, sigma) / wd
    t_f = 2 * t_x
    tt = t[None, :]
    inside = tt < t_f
    decay = np.exp(-sigma * np.minimum(tt, t_f))
    s, co = np.sin(wd * np.minimum(tt, t_f)) / wd, np.cos(wd * np.minimum(tt, t_f))
    x_c = v0 * decay * s
    v_c = v0 * decay * (co - sigma * s)
    a = np.where(inside, v0 * decay * (-2 * sigma * co + (sigma**2 - wd**2) * s), 0.0)
    v_end = v0 * np.exp(-sigma * t_f) * (np.cos(wd * t_f) - sigma * np.sin(wd * t_f) / wd)
    x_f = v0 * np.exp(-sigma * t_f) * np.sin(wd * t_f) / wd
    v = np.where(inside, v_c, v_end)
    x = np.where(inside, x_c, x_f + v_end * (tt - t_f))
    crush = (v0 * np.exp(-sigma * t_x) * np.sin(wd * t_x) / wd)[:, 0]
    delta_v = (v_end - v0)[:, 0]
    restitution = (-v_end / v0)[:, 0]
    peak = a.min(axis=1)
    after = np.broadcast_to(tt >= 0.0, x.shape)
    t1 = _first_reach(t, v0 * tt - x, OLC_FREE_FLIGHT, after)
    x1 = _interp_rows(t1, t, x)
    relative = (tt - t1[:, None]) * (v0 + v) / 2 - (x - x1[:, None])
    t2 = _first_reach(t, relative, OLC_RESTRAINT, after & (tt > np.nan_to_num(t1, nan=np.inf)[:, None]))
    olc = (v0[:, 0] - _interp_rows(t2, t, v)) / (t2 - t1)
    return np.stack([crush, delta_v, restitution, peak, olc], axis=1)


def _best(fn, repeats: int = 3) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def _points(n: int) -> tuple[np.ndarray, np.ndarray]:
    from jaxcrash import sweeps

    system = sweeps.barrier_system("kelvin", mass_kg=MASS)
    d = sweeps.design("lhs", RANGES, samples=n, seed=0)
    return d.points(), system.full_points(d.names, d.points())


def closed_form_system(system):
    """``system`` with its pulse from ``kelvin.response`` at every sample (the previous code)."""
    import jax.numpy as jnp

    from jaxcrash.models import kelvin
    from jaxcrash.signal.metrics import olc
    from jaxcrash.sweeps.systems import PULSE_DURATION_S, PULSE_STEP_S, System
    from jaxcrash.units import KMH

    t = jnp.arange(round(PULSE_DURATION_S / PULSE_STEP_S) + 1) * PULSE_STEP_S

    def function(x):
        p, mass, speed = kelvin.Params(x[0], x[1]), x[2], x[3] * KMH
        found = {
            **kelvin.characteristics(p, v0=speed, mass=mass),
            **kelvin.extra_quantities(p, v0=speed, mass=mass),
        }
        crush, velocity, _ = kelvin.response(p, t, v0=speed, mass=mass)
        found["olc"] = olc(t, velocity, crush, v0=speed)[0]
        return jnp.stack([found[key] for key in found])

    return System(
        system.title,
        system.inputs,
        system.outputs,
        system.bounds,
        function=function,
        chunk_size=system.chunk_size,
    )


def child(n: int) -> None:
    """Times the warm jaxcrash sweep on this process's devices; prints JSON."""
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxcrash import sweeps

    system = sweeps.barrier_system("kelvin", mass_kg=MASS)
    _, full = _points(n)
    seconds = _best(lambda: sweeps.evaluate(system, full, progress=False))
    print(json.dumps({"devices": len(jax.devices()), "seconds": seconds, "points_per_s": n / seconds}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.points)
        return
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxcrash import sweeps
    from jaxcrash.sweeps.systems import PULSE_DURATION_S, PULSE_STEP_S

    n = args.points
    system = sweeps.barrier_system("kelvin", mass_kg=MASS)
    raw, full = _points(n)
    t = np.arange(round(PULSE_DURATION_S / PULSE_STEP_S) + 1) * PULSE_STEP_S

    def run_numpy(chunk: int) -> np.ndarray:
        return np.concatenate([numpy_sweep(raw[i : i + chunk], t) for i in range(0, n, chunk)])

    previous = closed_form_system(system)
    jax_s = _best(lambda: sweeps.evaluate(system, full, progress=False))
    previous_s = _best(lambda: sweeps.evaluate(previous, full, progress=False))
    numpy_by_chunk = {chunk: _best(lambda chunk=chunk: run_numpy(chunk)) for chunk in NUMPY_CHUNKS}
    numpy_chunk = min(numpy_by_chunk, key=numpy_by_chunk.__getitem__)
    numpy_s = numpy_by_chunk[numpy_chunk]
    ours = sweeps.evaluate(system, full, progress=False)
    before = sweeps.evaluate(previous, full, progress=False)
    theirs = run_numpy(numpy_chunk)
    names = ["dynamic_crush_m", "delta_v_mps", "restitution_1", "peak_accel_mps2", "olc_mps2"]
    agreement = {
        name: float(
            np.nanmax(np.abs(ours[:, system.outputs.index(name)] - theirs[:, i]) / np.abs(theirs[:, i]))
        )
        for i, name in enumerate(names)
    }
    devices = {}
    for count in (1, 2):
        env = {**os.environ, "XLA_FLAGS": f"--xla_force_host_platform_device_count={count}"}
        out = subprocess.run(
            [sys.executable, __file__, "--child", "--points", str(n)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        devices[count] = json.loads(out.strip().splitlines()[-1])
    result = {
        "machine": f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} CPUs".strip(),
        "jax": jax.__version__,
        "points": n,
        "samples_per_pulse": len(t),
        "jaxcrash_chunk": system.chunk_size,
        "jaxcrash_s": jax_s,
        "jaxcrash_points_per_s": n / jax_s,
        "closed_form_per_sample_s": previous_s,
        "closed_form_per_sample_points_per_s": n / previous_s,
        "numpy_s_by_chunk": {str(k): v for k, v in numpy_by_chunk.items()},
        "numpy_chunk": numpy_chunk,
        "numpy_s": numpy_s,
        "numpy_points_per_s": n / numpy_s,
        "speedup_vs_numpy": numpy_s / jax_s,
        "speedup_vs_closed_form_per_sample": previous_s / jax_s,
        "max_relative_difference": agreement,
        "max_relative_difference_vs_closed_form_per_sample": float(
            np.nanmax(np.abs(ours - before) / np.maximum(np.abs(before), 1e-300))
        ),
        "devices": {str(k): v for k, v in devices.items()},
        "two_devices_vs_one": devices[2]["points_per_s"] / devices[1]["points_per_s"],
    }
    print(f"{n} Kelvin barrier points, a {len(t)}-sample pulse each ({result['machine']})")
    print(
        f"  jaxcrash  {jax_s:8.3f} s  {n / jax_s:12,.0f} points/s"
        f"  (13 outputs, chunks of {system.chunk_size})"
    )
    print(f"  jaxcrash, closed form per sample  {previous_s:8.3f} s  {n / previous_s:12,.0f} points/s")
    for chunk, seconds in numpy_by_chunk.items():
        print(f"  NumPy, chunks of {chunk:4d}  {seconds:8.3f} s  {n / seconds:12,.0f} points/s  (5 outputs)")
    print(
        f"  speed-up  {numpy_s / jax_s:8.1f}× NumPy's best,"
        f" {previous_s / jax_s:.1f}× the closed form per sample"
    )
    print(
        "  vs the closed form per sample: max relative difference "
        f"{result['max_relative_difference_vs_closed_form_per_sample']:.1e}"
    )
    print("  agreement (max relative difference): " + ", ".join(f"{k} {v:.1e}" for k, v in agreement.items()))
    for count, found in devices.items():
        print(f"  {count} host device(s): {found['seconds']:.3f} s, {found['points_per_s']:,.0f} points/s")
    print(f"  two devices / one: {result['two_devices_vs_one']:.2f}×")
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
