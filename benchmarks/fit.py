"""Benchmark: fitting speed and quality, jaxcrash against SciPy and optimistix in one process.

(a) every fittable model on NHTSA test 10146 (curves 93 + 94, CFC 60): compile time and warm
    time of one fit (one start, no ISO rating, the default objective), against
    ``scipy.optimize.least_squares(method="lm")`` on the same residuals (jaxcrash's own,
    jit-compiled, with their JAX Jacobian) from the same start;
(b) a batch of N synthetic Kelvin traces (M samples, 0.5 g white noise): ``jaxcrash.fit_batch``
    of the acceleration alone (objective ``pulse``) against a SciPy loop (MINPACK LM,
    vectorised NumPy Kelvin residuals of the acceleration, same start, window and loss) and
    against optimistix's LevenbergMarquardt under ``jax.vmap`` (same residuals, start and
    tolerances): time per trace and final costs;
    Both on the traces' uniform clock, where the fit evaluates Kelvin's motion on the grid
    (``response_on_grid``), and on the same clock a ten-millionth of a step off its grid, where
    it evaluates the closed form at every sample (rows ``*_every_sample``: the fit before the
    grid form);
(c) the roofline: forward-mode passes (residuals + Jacobian columns) of the Kelvin model on
    the grid per second alone, and the fraction of that rate the batched fit sustains;
(d) a new number, no new compilation: the time of ``jaxcrash.fit(pulse, "halfsine",
    bounds={"T": (0.03, hi)})`` on test 10146 for three new ``hi``, and of ``fit_batch(...,
    fixed={"T": v})`` for three new ``v``, after a first fit has compiled; beside the times
    measured before bounds, fixed values and the other floats became traced data (each new
    value compiled the fit anew).

    python benchmarks/fit.py [--traces 1000] [--samples 2000] [--repeats 3] [--only-new-numbers]

Prints tables and writes benchmarks/results/fit.json ((a)–(c)) and
benchmarks/results/fit_new_numbers.json ((d)). Needs the data root (JAXCRASH_DATA, default
../shared/data) for (a) and (d) and the ``bench`` extra (optimistix) for (b).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from functools import partial
from pathlib import Path

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy.optimize  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from models import numpy_kelvin, timed  # noqa: E402  (shared with the model benchmark)

import jaxcrash  # noqa: E402
from jaxcrash.fit import DEFAULT_OBJECTIVE, Tolerances  # noqa: E402
from jaxcrash.fit.api import _bounds, _compiled_prepare, _settings  # noqa: E402
from jaxcrash.fit.problem import _problem, compiled_solve, samples_on_grid, unpack_measured  # noqa: E402
from jaxcrash.io import read_test  # noqa: E402
from jaxcrash.models import kelvin  # noqa: E402
from jaxcrash.signal import condition  # noqa: E402
from jaxcrash.units import STANDARD_GRAVITY  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "fit.json"
NEW_NUMBERS = Path(__file__).parent / "results" / "fit_new_numbers.json"
#: (d) before the change (each new float compiled anew), seconds per call, measured here
#: (2 shared CPU cores, float64) on the code of the previous commit with the same calls:
#: the first of each in a fresh process, so it includes that structure's first compilation.
BEFORE_NEW_NUMBERS = {"fit, new bound": [9.22, 8.29, 7.88], "fit_batch, new fixed value": [7.67, 4.28, 9.16]}
REPO = Path(__file__).resolve().parents[1]
DATA_ROOT = Path(os.environ.get("JAXCRASH_DATA", REPO.parent / "shared" / "data"))
TOLERANCES = Tolerances()
#: (a): a fit's default objective, for jaxcrash and for SciPy on jaxcrash's residuals.
SINGLE_OBJECTIVE = DEFAULT_OBJECTIVE
#: (b): the acceleration alone, the residuals of the SciPy loop's NumPy Kelvin model.
BATCH_OBJECTIVE = "pulse"


def _pulse_10146():
    test = read_test(DATA_ROOT / "nhtsa" / "v10146")
    return condition([test.trace(93), test.trace(94)], cfc=60)


def new_numbers():
    """(d): seconds per call with a new bound (fit) and a new fixed value (fit_batch), after
    one call of each has compiled; a call's first compilation is timed apart."""
    pulse = _pulse_10146()

    def timed_once(call):
        start = time.perf_counter()
        call()
        return time.perf_counter() - start

    def fit_with(high):
        return jaxcrash.fit(pulse, "halfsine", bounds={"T": (0.03, high)})

    traces = np.stack([pulse.accel_mps2] * 4)

    def batch_with(value):
        return jaxcrash.fit_batch(
            pulse.time_s, traces, v0=pulse.impact_speed_mps, model="halfsine", fixed={"T": value}
        )

    after = {
        "fit, new bound": (
            timed_once(lambda: fit_with(0.18)),
            [timed_once(lambda h=h: fit_with(h)) for h in (0.2, 0.25, 0.3)],
        ),
        "fit_batch, new fixed value": (
            timed_once(lambda: batch_with(0.095)),
            [timed_once(lambda v=v: batch_with(v)) for v in (0.09, 0.1, 0.11)],
        ),
    }
    return {
        name: {
            "first_call_s": first,
            "new_value_s": times,
            "before_new_value_s": BEFORE_NEW_NUMBERS[name],
            "speedup": float(np.mean(BEFORE_NEW_NUMBERS[name][1:]) / np.mean(times)),
        }
        for name, (first, times) in after.items()
    }


def single_fits(repeats):
    """(a): per model on test 10146."""
    pulse = _pulse_10146()
    rows = []
    for name in jaxcrash.fit.fittable_models():
        start = time.perf_counter()
        result = jaxcrash.fit(pulse, name, multistart=False, rating=False, objective=SINGLE_OBJECTIVE)
        first = time.perf_counter() - start
        warm = timed(
            lambda: jaxcrash.fit(pulse, name, multistart=False, rating=False, objective=SINGLE_OBJECTIVE),
            repeats,
        )

        model = jaxcrash.get(name)
        structure, options = _settings(
            name,
            result.free,
            _bounds(name, None),
            "linear",
            1.0,
            SINGLE_OBJECTIVE,
            None,
            "lm",
            200,
            TOLERANCES,
            t=pulse.time_s,
        )
        data = _measured_of(pulse, result)
        _, _, z0, residuals = _problem(structure, options, jnp.asarray(pulse.time_s), data, result.start)
        fun = jax.jit(residuals)
        jac = jax.jit(jax.jacfwd(residuals))
        fun(z0).block_until_ready(), jac(z0).block_until_ready()

        def scipy_fit():
            return scipy.optimize.least_squares(
                lambda z: np.asarray(fun(z)), np.asarray(z0), jac=lambda z: np.asarray(jac(z)), method="lm"
            )

        scipy_result = scipy_fit()
        scipy_s = timed(scipy_fit, repeats)
        # The compiled solve alone (Levenberg–Marquardt plus the covariance and derived
        # quantities), from the same start: what the SciPy call above does, and more.
        solve = compiled_solve(structure)
        t_host = np.asarray(pulse.time_s)
        jax.block_until_ready(solve(options, t_host, data, result.start))
        solve_s = timed(lambda: jax.block_until_ready(solve(options, t_host, data, result.start)), repeats)
        rows.append(
            {
                "model": name,
                "compile_s": first - warm,
                "warm_s": warm,
                "solve_s": solve_s,
                "scipy_s": scipy_s,
                "speedup_vs_scipy": scipy_s / warm,
                "solve_speedup_vs_scipy": scipy_s / solve_s,
                "cost": result.cost,
                "scipy_cost": float(scipy_result.cost),
                "iterations": result.iterations,
                "scipy_nfev": int(scipy_result.nfev),
                "rmse_g": result.rmse_g,
                "params": dict(result.params._asdict()),
                "n_params": len(model.Params._fields),
            }
        )
    return rows


def _measured_of(pulse, result):
    from jaxcrash.fit.problem import Measured

    return Measured(
        accel=jnp.asarray(pulse.accel_mps2),
        v0=jnp.asarray(pulse.impact_speed_mps),
        mass=jnp.asarray(pulse.mass_kg),
        peak=jnp.asarray(abs(pulse.metrics["peak_accel"])),
        dynamic_crush=jnp.asarray(pulse.metrics["dynamic_crush"]),
        window=jnp.asarray(result.window_s),
        record_end=jnp.asarray(pulse.time_s[-1]),
    )


def synthetic_kelvin(n, m, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(m) * 1e-4 - 0.01
    mass, v0 = 1500.0, 15.6
    k = rng.uniform(5e5, 1.2e6, n)
    c = rng.uniform(0.6e4, 2.0e4, n)
    _, _, a = jax.vmap(lambda k, c: kelvin.response(kelvin.Params(k, c), t, v0=v0, mass=mass))(k, c)
    accel = np.asarray(a) + rng.normal(scale=0.5 * STANDARD_GRAVITY, size=(n, m))
    return t, accel, mass, v0, k, c


def batch_fits(n, m, repeats):
    """(b) and (c)."""
    t, accel, mass, v0, k_true, c_true = synthetic_kelvin(n, m)
    # The same clock a ten-millionth of a step off its grid: the model is evaluated in closed
    # form at every sample (``problem.GRID_RTOL``), as every fit was before the grid form.
    off_grid = t + 1e-7 * (t[1] - t[0]) * np.random.default_rng(1).uniform(-1.0, 1.0, m)
    assert samples_on_grid("kelvin", t) and not samples_on_grid("kelvin", off_grid)
    variants = {}
    for name, dtype, times in (
        ("float64", "float64", t),
        ("float32", "float32", t),
        ("float64_every_sample", "float64", off_grid),
        ("float32_every_sample", "float32", off_grid),
    ):
        run = partial(
            jaxcrash.fit_batch,
            times,
            accel,
            v0=v0,
            mass=mass,
            model="kelvin",
            objective=BATCH_OBJECTIVE,
            tolerances=TOLERANCES,
            dtype=dtype,
        )
        start = time.perf_counter()
        result = run()
        cold = time.perf_counter() - start
        warm = timed(run, repeats)
        variants[name] = (result, cold, warm)
    result, cold, warm = variants["float64"]

    # The same starts and windows as jaxcrash, for both baselines.
    structure, options = _batch_settings(t)
    scalars, start_array, _, _ = _compiled_prepare(structure, True)(
        options,
        np.zeros(0),
        jnp.asarray(t),
        jnp.asarray(accel),
        jnp.full(n, v0),
        jnp.full(n, mass),
        jnp.zeros(2),
    )
    data = jax.vmap(unpack_measured)(jnp.asarray(accel), scalars)
    starts = kelvin.Params(*jnp.asarray(start_array).T)
    windows = np.asarray(data.window)
    masks = (t[None, :] >= windows[:, :1]) & (t[None, :] <= windows[:, 1:])
    k0, c0 = np.asarray(starts.k), np.asarray(starts.c)

    def cost64(k, c):
        """½Σr² of each trace at (k, c), in float64 NumPy: one yardstick for every solver."""
        _, _, a = numpy_kelvin(k[:, None], c[:, None], mass, v0, t[None, :])
        return 0.5 * np.sum(np.where(masks, (a - accel) / STANDARD_GRAVITY, 0.0) ** 2, axis=1)

    def scipy_loop():
        out = []
        for i in range(n):
            tt, ai, s0 = t[masks[i]], accel[i][masks[i]], np.array([k0[i], c0[i]])

            def residuals(z, tt=tt, ai=ai, s0=s0):
                k, c = s0 * np.exp(z)
                return (numpy_kelvin(k, c, mass, v0, tt)[2] - ai) / STANDARD_GRAVITY

            out.append(scipy.optimize.least_squares(residuals, np.zeros(2), method="lm"))
        return out

    start = time.perf_counter()
    scipy_results = scipy_loop()
    scipy_s = time.perf_counter() - start
    scipy_params = np.array([k0, c0]).T * np.exp(np.array([r.x for r in scipy_results]))
    scipy_cost = cost64(scipy_params[:, 0], scipy_params[:, 1])

    optimistix = _optimistix_batch(t, data, starts, n)

    # (c) roofline: forward-mode passes of the Kelvin acceleration, vmapped, alone, in the
    # fit's form (on the record's grid).
    ks, cs = jnp.asarray(result.params["k"]), jnp.asarray(result.params["c"])
    t_device, dt = jnp.asarray(t), (t[-1] - t[0]) / (m - 1)
    passes = jax.jit(
        jax.vmap(
            lambda k, c: jax.jacfwd(
                lambda p: kelvin.response_on_grid(kelvin.Params(*p), m, dt, v0=v0, mass=mass, t=t_device)[2]
            )(jnp.stack([k, c]))
        )
    )
    passes(ks, cs).block_until_ready()
    pass_s = timed(lambda: passes(ks, cs).block_until_ready(), repeats)
    roofline = n * m / pass_s
    # Each trace: one pass at the start, one per step and one for the summary's Jacobian.
    fit_passes = float(np.sum(result.iterations + 2)) * m

    rows = {}
    for name, (fit, cold_s, warm_s) in variants.items():
        ratio = cost64(fit.params["k"], fit.params["c"]) / scipy_cost
        rows[name] = {
            "cold_s": cold_s,
            "warm_s": warm_s,
            "per_trace_ms": 1e3 * warm_s / n,
            "speedup_vs_scipy": scipy_s / warm_s,
            "speedup_vs_optimistix": optimistix.get("warm_s", np.nan) / warm_s,
            "iterations_mean": float(np.mean(fit.iterations)),
            "iterations_max": int(np.max(fit.iterations)),
            "converged_fraction": float(np.mean(fit.converged)),
            "cost_ratio_vs_scipy_median": float(np.median(ratio)),
            "cost_ratio_vs_scipy_max": float(np.max(ratio)),
            "no_worse_than_scipy_fraction": float(np.mean(ratio <= 1 + 1e-6)),
            "k_median_rel_error": float(np.median(np.abs(fit.params["k"] / k_true - 1))),
            "c_median_rel_error": float(np.median(np.abs(fit.params["c"] / c_true - 1))),
        }
    if "cost" in optimistix:
        optimistix["cost_ratio_jaxcrash_over_optimistix_max"] = float(
            np.max(result.cost / optimistix.pop("cost"))
        )
    return {
        "traces": n,
        "samples": m,
        "jaxcrash": rows,
        "scipy_lm_loop": {
            "total_s": scipy_s,
            "per_trace_ms": 1e3 * scipy_s / n,
            "nfev_mean": float(np.mean([r.nfev for r in scipy_results])),
        },
        "optimistix_lm_vmap": optimistix,
        "roofline": {
            "forward_passes_samples_per_s": roofline,
            "fit_samples_per_s": fit_passes / warm,
            "fraction_of_roofline": fit_passes / warm / roofline,
        },
    }


def _batch_settings(t):
    """(structure, options) of the batch's Kelvin fits on the times ``t``, for the baselines'
    starts and residuals (optimistix's are jaxcrash's own, on the same grid)."""
    free, bounds = ("k", "c"), _bounds("kelvin", None)
    return _settings("kelvin", free, bounds, "linear", 1.0, BATCH_OBJECTIVE, None, "lm", 200, TOLERANCES, t=t)


def _optimistix_batch(t, data, starts, n):
    try:
        import optimistix as optx
    except ImportError:
        return {
            "skipped": "optimistix not installed (pip install '.[bench]')",
            "cost": np.nan,
            "warm_s": np.nan,
        }
    structure, options = _batch_settings(t)
    solver = optx.LevenbergMarquardt(rtol=1e-8, atol=1e-8)

    def one(data, start):
        _, _, z0, residuals = _problem(structure, options, jnp.asarray(t), data, start)
        solution = optx.least_squares(lambda z, _: residuals(z), solver, z0, max_steps=200, throw=False)
        r = residuals(solution.value)
        return 0.5 * jnp.sum(r * r), solution.stats["num_steps"], solution.result == optx.RESULTS.successful

    batched = jax.jit(jax.vmap(one))
    start = time.perf_counter()
    cost, steps, ok = jax.block_until_ready(batched(data, starts))
    cold = time.perf_counter() - start
    start = time.perf_counter()
    jax.block_until_ready(batched(data, starts))
    warm = time.perf_counter() - start
    return {
        "cold_s": cold,
        "warm_s": warm,
        "per_trace_ms": 1e3 * warm / n,
        "cost": np.asarray(cost),
        "steps_mean": float(np.mean(steps)),
        "converged_fraction": float(np.mean(ok)),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--traces", type=int, default=1000)
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only-new-numbers", action="store_true", help="run (d) alone")
    args = parser.parse_args()

    numbers = new_numbers()
    print("(d) test 10146, halfsine: seconds per call with a new number (after a first call compiled)")
    for name, row in numbers.items():
        print(
            f"  {name:<28} before {' '.join(f'{s:6.2f}' for s in row['before_new_value_s'])}   "
            f"after {' '.join(f'{s:6.3f}' for s in row['new_value_s'])}   ({row['speedup']:.0f}x; "
            f"first call {row['first_call_s']:.2f} s)"
        )
    NEW_NUMBERS.parent.mkdir(parents=True, exist_ok=True)
    NEW_NUMBERS.write_text(
        json.dumps(
            {
                "dtype": "float64",
                "device": jax.devices()[0].device_kind,
                "cpus": os.cpu_count(),
                "jax": jax.__version__,
                **numbers,
            },
            indent=2,
        )
        + "\n"
    )
    print(f"wrote {NEW_NUMBERS}")
    if args.only_new_numbers:
        return

    # The batch first: in a process that has already run the single fits below (dozens of
    # compiled programs), the same batch measured ~40 % slower here; the cause is not found.
    batch = batch_fits(args.traces, args.samples, args.repeats)
    s, o, r = batch["scipy_lm_loop"], batch["optimistix_lm_vmap"], batch["roofline"]
    print(
        f"\n(b) {args.traces} synthetic Kelvin traces x {args.samples} samples "
        f"(SciPy loop {s['per_trace_ms']:.3f} ms/trace, nfev {s['nfev_mean']:.1f}; "
        + (
            o["skipped"]
            if "skipped" in o
            else f"optimistix LM vmap {o['per_trace_ms']:.3f} ms/trace, {o['steps_mean']:.1f} steps"
        )
        + ")"
    )
    print(
        f"  {'jaxcrash.fit_batch':<28}{'ms/trace':>9}{'vs SciPy':>10}{'vs optx':>9}{'iters':>7}"
        f"{'cost/SciPy med':>16}{'max':>12}{'no worse':>10}"
    )
    for name, row in batch["jaxcrash"].items():
        print(
            f"  {name:<28}{row['per_trace_ms']:9.3f}{row['speedup_vs_scipy']:9.1f}x"
            f"{row['speedup_vs_optimistix']:8.1f}x{row['iterations_mean']:7.2f}"
            f"{row['cost_ratio_vs_scipy_median']:16.10f}{row['cost_ratio_vs_scipy_max']:12.8f}"
            f"{100 * row['no_worse_than_scipy_fraction']:9.1f}%"
        )
    print(
        f"(c) roofline {r['forward_passes_samples_per_s'] / 1e6:.1f} Msamples/s of forward-mode passes; "
        f"the batched fit (float64) sustains {r['fit_samples_per_s'] / 1e6:.1f} "
        f"({100 * r['fraction_of_roofline']:.0f} %)"
    )

    single = single_fits(args.repeats)
    print()
    print(f"(a) one fit of test 10146 curves 93+94 (CFC 60), float64, {os.cpu_count()} CPUs")
    print(
        f"{'model':<11}{'compile [s]':>12}{'fit() [ms]':>11}{'solve [ms]':>11}{'SciPy [ms]':>11}"
        f"{'fit()':>7}{'solve':>7}{'iters':>7}{'cost':>12}{'SciPy cost':>12}"
    )
    for row in single:
        print(
            f"{row['model']:<11}{row['compile_s']:12.2f}{1e3 * row['warm_s']:11.2f}"
            f"{1e3 * row['solve_s']:11.2f}{1e3 * row['scipy_s']:11.2f}{row['speedup_vs_scipy']:6.1f}x"
            f"{row['solve_speedup_vs_scipy']:6.1f}x"
            f"{row['iterations']:7d}{row['cost']:12.4f}{row['scipy_cost']:12.4f}"
        )

    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(
        json.dumps(
            {
                "dtype": "float64",
                "device": jax.devices()[0].device_kind,
                "cpus": os.cpu_count(),
                "machine": platform.machine(),
                "jax": jax.__version__,
                "single": single,
                "batch": batch,
            },
            indent=2,
            default=float,
        )
        + "\n"
    )
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
