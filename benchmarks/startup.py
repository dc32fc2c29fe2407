"""Benchmark: how long the first commands a user types take, end to end, as fresh processes.

Each command runs ``--repeats`` times as a new ``python -m jaxcrash …`` process, side by side
with the baseline, a bare ``python -c "import numpy"``, in the same run (this machine's speed
varies between hours, so the ratio is the figure to compare). The compilation cache is pointed
at a fresh empty folder for the cold pulse run, so it measures what a new user meets.
Prints a table and writes benchmarks/results/startup.json.

    python benchmarks/startup.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results" / "startup.json"
ROOT = Path(__file__).resolve().parents[1]


def data_root() -> Path:
    return Path(os.environ.get("JAXCRASH_DATA") or ROOT.parent / "shared" / "data")


def timed(command: list[str], repeats: int, env: dict[str, str]) -> float:
    """Median wall time (s) of ``repeats`` runs of ``command``; a failing run is an error."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True, env=env, cwd=ROOT)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def sample_csv(folder: Path) -> Path:
    """A small two-column CSV pulse (time in s, acceleration in g)."""
    t = np.arange(-0.01, 0.15, 1e-4)
    a = np.where((t >= 0) & (t <= 0.1), -30 * np.sin(np.pi * np.clip(t, 0, 0.1) / 0.1), 0.0)
    path = folder / "pulse.csv"
    path.write_text("time (s),a (g)\n" + "\n".join(f"{x:.5f},{y:.5f}" for x, y in zip(t, a)) + "\n")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    python = sys.executable
    test = data_root() / "nhtsa" / "v10146"
    with tempfile.TemporaryDirectory() as scratch:
        csv = sample_csv(Path(scratch))
        env = {**os.environ, "JAXCRASH_CACHE": str(Path(scratch) / "cache")}
        jaxcrash = [python, "-m", "jaxcrash"]
        commands = {
            "python -c 'import numpy' (baseline)": [python, "-c", "import numpy"],
            "jaxcrash --help": [*jaxcrash, "--help"],
            "jaxcrash info EV5 (v10146)": [*jaxcrash, "info", str(test)],
            "jaxcrash info CSV": [*jaxcrash, "info", str(csv)],
            "jaxcrash pulse EV5 93+94 (cold)": [
                *jaxcrash,
                "pulse",
                str(test),
                "--channel",
                "93",
                "--channel",
                "94",
            ],
        }
        rows = {}
        for label, command in commands.items():
            if label.startswith("jaxcrash pulse"):
                # Cold each time: a fresh, empty compilation cache per run.
                seconds = []
                for index in range(args.repeats):
                    cold = {**env, "JAXCRASH_CACHE": str(Path(scratch) / f"cold{index}")}
                    seconds.append(timed(command, 1, cold))
                rows[label] = statistics.median(seconds)
            else:
                rows[label] = timed(command, args.repeats, env)
    baseline = rows["python -c 'import numpy' (baseline)"]
    print(f"{'command':40s} {'median s':>9s} {'× numpy':>8s}")
    for label, seconds in rows.items():
        print(f"{label:40s} {seconds:9.2f} {seconds / baseline:8.1f}")
    document = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "repeats": args.repeats,
        "median_s": rows,
        "ratio_to_import_numpy": {label: seconds / baseline for label, seconds in rows.items()},
    }
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(document, indent=2) + "\n")
    print(f"wrote {RESULTS.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
