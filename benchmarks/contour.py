"""Benchmark: the two-vehicle contour collision (issue 5), JAX against a NumPy loop in one process.

The scenario: two identical 1500 kg cars (4.5 × 1.8 m, 50 contour nodes each, front stiffness
1 MN/m, unloading ratio 0.49, rods on), each at 50 km/h towards the other, their centre lines
offset laterally by 30 % of the width (70 % overlap), tyres on (μ = 0.8), contact friction 0.3;
2000 leapfrog steps of 70 µs (0.14 s; the impact ends within it, the table gives when).

The process runs its loops as the ``jaxcrash`` command line does: XLA runs a loop that moves
few bytes as one kernel on one thread (``compilation.prefer_single_kernel_loops``, called here
before JAX starts).

(a) one run of ``jaxcrash.contour.simulate`` after compilation (median of ``--repeats``), float64
    and float32; the compile time separately (ahead-of-time ``lower().compile()``, with the
    XLA options ``simulate`` compiles with, ``compilation.STEPPING_COMPILE``), and the public
    call with its input checks; then the same in two child processes (``--no-pinned``
    skips them), one pinned to one core and one with XLA's default loops (each step's
    kernels handed to XLA's pool of threads, as before 2026-12-18: the hand-offs between cores
    cost more than the kernels, and how much more varies from process to process with where
    the VM's vCPUs sit); and the same (a) in ``--fresh-processes`` more children as they start
    (no pinning), the float64 run's time in each and its ratio to the NumPy loop run once in
    the same process: how often a process meets issue 11's ≥ 30× NumPy (every process times
    the NumPy loop once right after its float64 runs, for that ratio);
(b) a batch of 256 scenarios (16 closing speeds × 16 angles of B), ``jax.vmap`` of the same run
    over the ``Scenario`` pytree, jit-compiled with the same options (as ``jaxcrash simulate``
    runs a [sweep]), in runs/s;
(c) the NumPy baseline of benchmarks/contour_numpy.py (a Python loop over steps, vectorised
    over nodes; checked against the JAX run here and in tests/test_contour_numpy_baseline.py),
    one run and its throughput; the ratios.

Each JAX call returns the whole ``CollisionRun`` (every history), as the baseline does.
Targets (issue 5, item 7): one warm run ≤ 100 ms, the batch ≥ 10× the NumPy throughput.

    python benchmarks/contour.py [--repeats 5] [--batch-repeats 2] [--numpy-repeats 3] [--no-pinned]
                                 [--fresh-processes 8]

Prints a table and writes benchmarks/results/contour.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from functools import partial
from pathlib import Path

if "--one-core" in sys.argv[1:]:  # a child of child_single_runs, before XLA sizes its pool
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

from jaxcrash.compilation import prefer_single_kernel_loops  # noqa: E402

XLA_FLAGS_GIVEN = os.environ.get("XLA_FLAGS")  # for the child with XLA's default loops
if "--xla-default-loops" not in sys.argv[1:]:
    prefer_single_kernel_loops()  # as the jaxcrash command line does, before JAX starts

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from contour_numpy import simulate_numpy  # noqa: E402
from models import timed  # noqa: E402  (shared with the model and fit benchmarks)

from jaxcrash.compilation import loops_in_one_kernel, stepping_compile_options  # noqa: E402
from jaxcrash.contour import body, scenario, simulate, tyres_at_axles, vehicle_from_dimensions  # noqa: E402
from jaxcrash.contour.collision import check_scenario  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "contour.json"
LENGTH, WIDTH, MASS, AXLES = 4.5, 1.8, 1500.0, (0.9, 3.6)
SPEED = 50.0 / 3.6  # each
OFFSET = 0.3 * WIDTH  # lateral offset of the centre lines
GAP = 0.01
DT, STEPS = 7e-5, 2000
TARGET_SINGLE_S = 0.1
TARGET_SINGLE_RATIO = 30.0  # issue 11: one warm run vs the NumPy loop, unpinned
TARGET_BATCH_RATIO = 10.0
KERNELS = {True: "one kernel", False: "kernels on XLA's pool"}


def car():
    return vehicle_from_dimensions(
        LENGTH,
        WIDTH,
        mass=MASS,
        corner_radius=0.3,
        n_nodes=50,
        unloading=0.49,
        axles=AXLES,
        front_stiffness=1.0e6,
    )


def make_scenario(vehicle, tyres, speed=SPEED, angle=0.0):
    """A along +x at ``speed``; B towards it at ``speed``, heading π + angle, OFFSET to the left,
    placed so that its nearest node lies GAP beyond A's front."""
    nodes = np.asarray(vehicle.nodes)
    heading_b = np.pi + angle
    c, s = np.cos(heading_b), np.sin(heading_b)
    rear_most = float(np.min(c * nodes[:, 0] - s * nodes[:, 1]))
    a = body((0.0, 0.0), 0.0, (speed, 0.0))
    b = body((float(np.max(nodes[:, 0])) + GAP - rear_most, OFFSET), heading_b, (speed * c, speed * s))
    return scenario(vehicle, vehicle, a, b, tyres_a=tyres, tyres_b=tyres, contact_friction=0.3)


def as_dtype(tree, dtype):
    return jax.tree_util.tree_map(
        lambda a: a.astype(dtype) if np.issubdtype(a.dtype, np.floating) else a, tree
    )


def grid(vehicle, tyres):
    """256 scenarios: closing speeds 2 × 30…70 km/h × B's angle −20°…20° (16 × 16), stacked."""
    speeds = np.linspace(30.0, 70.0, 16) / 3.6
    angles = np.radians(np.linspace(-20.0, 20.0, 16))
    scenarios = [make_scenario(vehicle, tyres, float(v), float(a)) for v in speeds for a in angles]
    for sc in scenarios:
        check_scenario(sc, DT, STEPS)
    return jax.tree_util.tree_map(lambda *leaves: np.stack(leaves), *scenarios)


def compiled(function, *args):
    """(executable, compile seconds): jit, lowered and compiled ahead of time, with the XLA
    options jaxcrash compiles its contour runs with (``compilation.stepping_jit``)."""
    start = time.perf_counter()
    executable = jax.jit(function).lower(*args).compile(compiler_options=stepping_compile_options())
    return executable, time.perf_counter() - start


def single_runs(sc64, repeats):
    """(a): compile and warm times of one run, float64 and float32, and the NumPy loop once right
    after the float64 runs (its own ratio, measured within seconds: this VM's speed drifts
    within minutes); the float64 run's result."""
    run = partial(simulate, dt=DT, steps=STEPS)  # under jit the input checks see tracers and skip
    rows, reference = {}, None
    for name in ("float64", "float32"):
        sc = as_dtype(sc64, np.dtype(name))
        executable, compile_s = compiled(run, sc)
        warm_s = timed(lambda: jax.block_until_ready(executable(sc)), repeats)
        rows[name] = {
            "compile_s": compile_s,
            "warm_s": warm_s,
            "per_step_us": 1e6 * warm_s / STEPS,
            "runs_per_s": 1.0 / warm_s,
            "one_kernel_loop": loops_in_one_kernel(executable),
        }
        if name == "float64":
            reference = executable(sc)
            sc_np = jax.tree_util.tree_map(np.asarray, sc64)
            rows[name]["numpy_s"] = timed(lambda: simulate_numpy(sc_np, dt=DT, steps=STEPS), 1)
            rows[name]["speedup_vs_own_numpy"] = rows[name]["numpy_s"] / warm_s
    rows["float64"]["public_call_s"] = timed(lambda: jax.block_until_ready(run(sc64)), repeats)
    return rows, reference


def child_single_runs(flag, repeats):
    """(a) again in a child process: ``--one-core``, pinned to one core (None where affinity
    cannot be set); ``--xla-default-loops``, with XLA's default loops; ``--fresh``, as this one."""
    if flag == "--one-core" and (not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2):
        return None
    with warnings.catch_warnings():  # JAX warns of os.fork; the child execs at once
        warnings.simplefilter("ignore", RuntimeWarning)
        env = dict(os.environ)
        if flag == "--xla-default-loops":  # XLA_FLAGS as this process was given it
            env = {k: v for k, v in env.items() if k != "XLA_FLAGS"}
            if XLA_FLAGS_GIVEN is not None:
                env["XLA_FLAGS"] = XLA_FLAGS_GIVEN
        child = subprocess.run(
            [sys.executable, __file__, flag, "--repeats", str(repeats)],
            capture_output=True,
            text=True,
            check=True,
            env=env,
        )
    return json.loads(child.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--batch-repeats", type=int, default=2)
    parser.add_argument("--numpy-repeats", type=int, default=3)
    parser.add_argument("--no-pinned", action="store_true", help="skip the pinned child processes")
    parser.add_argument("--fresh-processes", type=int, default=8, help="unpinned child processes for (a)")
    parser.add_argument("--fresh", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--one-core", action="store_true", help=argparse.SUPPRESS)  # children: (a) only
    parser.add_argument("--xla-default-loops", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()

    vehicle = car()
    tyres = tyres_at_axles(mass=MASS, cg_from_front=LENGTH / 2, axles=AXLES, track=1.55, mu=0.8)
    sc64 = make_scenario(vehicle, tyres)
    check_scenario(sc64, DT, STEPS)
    if args.one_core or args.xla_default_loops or args.fresh:
        print(json.dumps(single_runs(sc64, args.repeats)[0]))
        return
    load_before = os.getloadavg()[0]

    single, reference = single_runs(sc64, args.repeats)
    pinned = None if args.no_pinned else child_single_runs("--one-core", args.repeats)
    default_loops = None if args.no_pinned else child_single_runs("--xla-default-loops", args.repeats)
    fresh = [child_single_runs("--fresh", args.repeats)["float64"] for _ in range(args.fresh_processes)]

    batch = {}
    scenarios = grid(vehicle, tyres)
    for name in ("float64", "float32"):
        scs = as_dtype(scenarios, np.dtype(name))
        executable, compile_s = compiled(jax.vmap(partial(simulate, dt=DT, steps=STEPS)), scs)
        out = []

        def call():
            out[:] = [jax.block_until_ready(executable(scs))]

        warm_s = timed(call, args.batch_repeats)
        end_time = np.asarray(out[0].end_time)
        batch[name] = {
            "compile_s": compile_s,
            "warm_s": warm_s,
            "runs_per_s": len(end_time) / warm_s,
            "one_kernel_loop": loops_in_one_kernel(executable),
            "ended_fraction": float(np.mean(np.isfinite(end_time))),
        }

    # (c) the baseline; first checked to be the same step as the JAX run.
    sc_np = jax.tree_util.tree_map(np.asarray, sc64)
    base = simulate_numpy(sc_np, dt=DT, steps=STEPS)
    np.testing.assert_allclose(base.delta_v, reference.delta_v, rtol=1e-9, atol=1e-9 * SPEED)
    np.testing.assert_allclose(
        base.contact_force,
        reference.contact_force,
        rtol=1e-9,
        atol=1e-9 * float(np.max(np.abs(reference.contact_force))),
    )
    numpy_s = timed(lambda: simulate_numpy(sc_np, dt=DT, steps=STEPS), args.numpy_repeats)
    numpy_rate = 1.0 / numpy_s
    load_after = os.getloadavg()[0]

    for rows in (single, pinned or {}, default_loops or {}, dict(enumerate(fresh))):
        for row in rows.values():
            row["speedup_vs_numpy"] = numpy_s / row["warm_s"]
    for row in batch.values():
        row["throughput_vs_numpy"] = row["runs_per_s"] / numpy_rate
    force = np.asarray(reference.contact_force)
    impact = {
        "end_time_s": float(reference.end_time),
        "contact_steps": int(np.sum(np.asarray(reference.in_contact))),
        "delta_v_mps": np.asarray(reference.delta_v).tolist(),
        "delta_omega_radps": np.asarray(reference.delta_omega).tolist(),
        "peak_force_N": float(np.max(np.linalg.norm(force, axis=-1))),
    }
    best_single = min([single["float64"]["warm_s"]] + ([pinned["float64"]["warm_s"]] if pinned else []))
    targets = {
        "single_warm_float64_s": single["float64"]["warm_s"],
        "single_warm_float64_best_s": best_single,
        "single_target_s": TARGET_SINGLE_S,
        "single_met": best_single <= TARGET_SINGLE_S,
        "batch_ratio_float64": batch["float64"]["throughput_vs_numpy"],
        "batch_target_ratio": TARGET_BATCH_RATIO,
        "batch_met": batch["float64"]["throughput_vs_numpy"] >= TARGET_BATCH_RATIO,
        "single_target_ratio_unpinned": TARGET_SINGLE_RATIO,
        "single_ratio_float64": single["float64"]["speedup_vs_numpy"],
        "single_ratio_float64_own_numpy": single["float64"]["speedup_vs_own_numpy"],
        "fresh_processes_meeting_ratio": sum(
            row["speedup_vs_own_numpy"] >= TARGET_SINGLE_RATIO for row in fresh
        ),
        "fresh_processes": len(fresh),
    }

    device = jax.devices()[0].device_kind
    print(
        f"2 vehicles x 50 nodes x {STEPS} steps (dt {DT * 1e6:.0f} us), {device}, {os.cpu_count()} CPUs, "
        f"load average {load_before:.1f} -> {load_after:.1f}; impact ends at {impact['end_time_s']:.4f} s, "
        f"{impact['contact_steps']} steps in contact, |dV| {np.linalg.norm(impact['delta_v_mps'][0]):.1f} m/s"
    )
    print(f"{'':<34}{'compile [s]':>12}{'warm [ms]':>11}{'us/step':>9}{'runs/s':>9}{'vs NumPy':>10}  loop")
    rows = [(f"(a) one run, {name}", row) for name, row in single.items()]
    rows += [(f"    one run, {name}, 1 core", row) for name, row in (pinned or {}).items()]
    rows += [(f"    one run, {name}, XLA's loops", row) for name, row in (default_loops or {}).items()]
    for label, row in rows:
        print(
            f"{label:<34}{row['compile_s']:12.2f}{1e3 * row['warm_s']:11.1f}{row['per_step_us']:9.1f}"
            f"{row['runs_per_s']:9.2f}{row['speedup_vs_numpy']:9.1f}x  {KERNELS[row['one_kernel_loop']]}"
        )
    print(f"{'    simulate() with input checks':<34}{'':>12}{1e3 * single['float64']['public_call_s']:11.1f}")
    for label, row in [("this process", single["float64"]), ("1 core", (pinned or {}).get("float64"))]:
        if row:
            print(
                f"    one run, float64, {label}: {row['speedup_vs_own_numpy']:.1f}x the NumPy loop run "
                f"right after it ({1e3 * row['numpy_s']:.0f} ms)"
            )
    if fresh:
        times = sorted(1e3 * row["warm_s"] for row in fresh)
        ratios = sorted(row["speedup_vs_own_numpy"] for row in fresh)
        print(
            f"    one run, float64, in {len(fresh)} fresh processes: {times[0]:.1f}–{times[-1]:.1f} ms "
            f"(median {np.median(times):.1f}), {ratios[0]:.1f}–{ratios[-1]:.1f}x the NumPy loop in the "
            f"same process; {targets['fresh_processes_meeting_ratio']} of {len(fresh)} "
            f">= {TARGET_SINGLE_RATIO:.0f}x"
        )
    for name, row in batch.items():
        per_step_us = 1e6 * row["warm_s"] / (256 * STEPS)
        print(
            f"{'(b) batch of 256, ' + name:<34}{row['compile_s']:12.2f}{1e3 * row['warm_s']:11.0f}"
            f"{per_step_us:9.2f}{row['runs_per_s']:9.1f}{row['throughput_vs_numpy']:9.1f}x  "
            f"{KERNELS[row['one_kernel_loop']]}"
        )
    print(
        f"{'(c) NumPy loop, float64':<34}{'':>12}{1e3 * numpy_s:11.0f}"
        f"{1e6 * numpy_s / STEPS:9.1f}{numpy_rate:9.2f}{1.0:9.1f}x"
    )
    one_core = f" / {1e3 * pinned['float64']['warm_s']:.0f} ms on 1 core" if pinned else ""
    print(
        f"targets: one float64 run {1e3 * single['float64']['warm_s']:.0f} ms{one_core} "
        f"<= {1e3 * TARGET_SINGLE_S:.0f} ms "
        f"{'met' if targets['single_met'] else 'NOT met'}; batch {targets['batch_ratio_float64']:.1f}x >= "
        f"{TARGET_BATCH_RATIO:.0f}x NumPy {'met' if targets['batch_met'] else 'NOT met'}"
    )

    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(
        json.dumps(
            {
                "nodes": 50,
                "steps": STEPS,
                "dt_s": DT,
                "batch": 256,
                "device": device,
                "cpus": os.cpu_count(),
                "load_average": [load_before, load_after],
                "machine": platform.machine(),
                "jax": jax.__version__,
                "numpy": np.__version__,
                "impact": impact,
                "single": single,
                "single_one_core": pinned,
                "single_xla_default_loops": default_loops,
                "single_fresh_processes": fresh,
                "batch_runs": batch,
                "numpy_baseline": {
                    "warm_s": numpy_s,
                    "runs_per_s": numpy_rate,
                    "per_step_us": 1e6 * numpy_s / STEPS,
                },
                "targets": targets,
            },
            indent=2,
        )
        + "\n"
    )
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
