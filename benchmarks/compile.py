"""Benchmark: which XLA programs the first commands compile, and how long each takes, from cold.

Runs each command as a fresh ``python -m jaxcrash …`` process with an EMPTY compilation cache
(``JAXCRASH_CACHE`` and ``JAX_COMPILATION_CACHE_DIR`` pointed at a new temporary folder for
every run) and ``JAX_LOG_COMPILES=1``, and parses the compile log JAX writes on stderr:

    Finished tracing + transforming NAME for jit in T sec   (or "Finished tracing NAME ...")
    Compiling jit(NAME) with global shapes and types (...). ...
    Finished jaxpr to MLIR module conversion jit(NAME) in T sec
    Persistent compilation cache hit for 'jit_NAME' ...       (a program met twice in one run)
    Finished XLA compilation of jit(NAME) in T sec

One record per ``Compiling`` line: the program's name and argument shapes, and its tracing,
lowering (jaxpr to MLIR) and XLA compile times. Where programs compile in several threads at
once (``jaxcrash.fit.precompile``, the models of ``demo``), their times overlap, each includes
waiting for the others, and the sums can exceed the wall time: compare wall times then. Per
command it reports the end-to-end wall time, the total XLA compile time (and tracing and
lowering totals), the number of programs compiled, and the programs that took longest. The commands:

- ``fit``: ``jaxcrash fit <data>/nhtsa/v10146 --channel 93 --channel 94 --model kelvin`` (the
  demo's channels: the mean of the rear-seat crossmembers, jaxcrash.app.fit_cases.DEMO_TEST);
- ``demo``: ``jaxcrash demo --plot <tmp>/demo.png`` (every fittable model);
- ``demo-warm``: the same, run a second time on the persistent cache the first run filled;
- ``pulse``: ``jaxcrash pulse <data>/nhtsa/v10146 --channel 93 --channel 94``;
- ``simulate``: ``jaxcrash simulate examples/head-on.toml``.

``--baseline PATH`` measures another checkout of the repository (e.g. a git worktree of an
older commit: ``git worktree add /tmp/compile-base HEAD~5``) side by side in the same run,
interleaved with this tree's runs, and prints the ratios; its code is run with
``PYTHONPATH=PATH`` and ``cwd=PATH`` (checked: ``import jaxcrash`` must resolve inside PATH).
Prints a table and writes benchmarks/results/compile.json.

    python benchmarks/compile.py [--only fit,demo,demo-warm,pulse,simulate] [--repeats 1] [--baseline PATH]
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).parent / "results" / "compile.json"
ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ("fit", "demo", "demo-warm", "pulse", "simulate")
#: The demo's channels (jaxcrash.app.fit_cases.DEMO_TEST): left and right rear-seat crossmember.
CHANNELS = ("--channel", "93", "--channel", "94")
TOP = 5
TIMEOUT_S = 3600

_SECONDS = r"in\s+(?P<t>[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*s(?:ec)?"
TRACING = re.compile(r"Finished tracing(?: \+ transforming)? (?P<name>\S+) for \S+ " + _SECONDS)
COMPILING = re.compile(r"Compiling (?P<name>\S+) with global shapes and types (?P<shapes>.*?)\. Argument")
COMPILING_BARE = re.compile(r"Compiling (?P<name>\S+?)(?: with|\s*$| for)")
LOWERING = re.compile(r"Finished jaxpr to MLIR module conversion (?P<name>\S+) " + _SECONDS)
XLA = re.compile(r"Finished XLA compilation of (?P<name>\S+) " + _SECONDS)
CACHE_HIT = re.compile(r"Persistent compilation cache hit for '(?P<name>[^']+)'")
SHAPED = re.compile(r"ShapedArray\((?P<dtype>[a-z]+)(?P<bits>\d*)\[(?P<dims>[^\]]*)\](?:, weak_type=True)?\)")


def data_root() -> Path:
    return Path(os.environ.get("JAXCRASH_DATA") or ROOT.parent / "shared" / "data")


def bare(name: str) -> str:
    """``jit(f)`` or ``jit_f`` -> ``f``: the function name the tracing lines use."""
    match = re.fullmatch(r"\w*jit\((.*)\)", name) or re.fullmatch(r"p?jit_(.*)", name)
    return match.group(1) if match else name


def short_shapes(shapes: str) -> str:
    """``(ShapedArray(float64[3500]), ShapedArray(int64[], weak_type=True))`` -> ``(f64[3500], i64[])``."""

    def one(match: re.Match[str]) -> str:
        return f"{match['dtype'][0]}{match['bits']}[{match['dims']}]"

    return SHAPED.sub(one, shapes)


def parse_log(stderr: str) -> tuple[list[dict[str, Any]], dict[str, float]]:
    """The compiled programs in a JAX compile log, in order, and the log's totals.

    Returns one record per ``Compiling`` line (name, shapes, trace_s, lower_s, compile_s,
    cache_hit) and the sums of every tracing line (nested jits included, so tracing totals may
    count an inner function inside its caller's time as well) and of the lowering and compile
    times. A program kept between processes (``jaxcrash.program_cache``) is listed by its
    function's name (its log names it ``f__kept_KEY``).
    """
    stderr = re.sub(r"__kept_[0-9a-f_]+", "", stderr)
    programs: list[dict[str, Any]] = []
    last_trace: tuple[str, float] | None = None  # the tracing line just before a Compiling line
    trace_total, trace_lines = 0.0, 0

    def open_record(name: str, field: str) -> dict[str, Any] | None:
        for record in reversed(programs):
            if record[field] is None and bare(record["name"]) == bare(name):
                return record
        return None

    for line in stderr.splitlines():
        if match := TRACING.search(line):
            seconds = float(match["t"])
            last_trace = (bare(match["name"]), seconds)
            trace_total += seconds
            trace_lines += 1
        elif match := COMPILING.search(line) or COMPILING_BARE.search(line):
            name = match["name"]
            traced = last_trace[1] if last_trace and last_trace[0] == bare(name) else None
            last_trace = None
            shapes = match.groupdict().get("shapes") or ""
            programs.append(
                {
                    "name": name,
                    "shapes": short_shapes(shapes)[:300],
                    "trace_s": traced,
                    "lower_s": None,
                    "compile_s": None,
                    "cache_hit": False,
                }
            )
        else:
            for pattern, field in ((LOWERING, "lower_s"), (CACHE_HIT, "cache_hit"), (XLA, "compile_s")):
                if match := pattern.search(line):
                    # A cache hit comes before its program's XLA line: it marks the open record.
                    record = open_record(match["name"], "compile_s" if field == "cache_hit" else field)
                    if record is not None:
                        record[field] = True if field == "cache_hit" else float(match["t"])
                    break
    totals = {
        "compile_s": sum(p["compile_s"] or 0.0 for p in programs),
        "lower_s": sum(p["lower_s"] or 0.0 for p in programs),
        "trace_s": trace_total,
        "trace_lines": trace_lines,
        "programs": len(programs),
        "cache_hits": sum(p["cache_hit"] for p in programs),
    }
    return programs, totals


def command_line(command: str, tree: Path, scratch: Path) -> list[str]:
    """The ``jaxcrash`` arguments of ``command`` for the checkout ``tree``."""
    test = str(data_root() / "nhtsa" / "v10146")
    example = tree / "examples" / "head-on.toml"
    if not example.is_file():  # an old checkout without it: this tree's scenario
        example = ROOT / "examples" / "head-on.toml"
    return {
        "fit": ["fit", test, *CHANNELS, "--model", "kelvin"],
        "demo": ["demo", "--plot", str(scratch / "demo.png")],
        "pulse": ["pulse", test, *CHANNELS],
        "simulate": ["simulate", str(example)],
    }[command.removesuffix("-warm")]


def environment(tree: Path, cache: Path | None = None) -> dict[str, str]:
    env = {**os.environ, "JAXCRASH_DATA": str(data_root()), "JAX_LOG_COMPILES": "1"}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(tree), os.environ.get("PYTHONPATH")]))
    if cache is not None:
        env["JAXCRASH_CACHE"] = str(cache)
        env["JAX_COMPILATION_CACHE_DIR"] = str(cache)
    return env


def check_imports(tree: Path) -> str:
    """The ``jaxcrash/__init__.py`` a run in ``tree`` imports; an error unless it is in ``tree``."""
    found = subprocess.run(
        [sys.executable, "-c", "import jaxcrash; print(jaxcrash.__file__)"],
        check=True,
        capture_output=True,
        text=True,
        env=environment(tree),
        cwd=tree,
    ).stdout.strip()
    if not Path(found).resolve().is_relative_to(tree.resolve()):
        sys.exit(f"compile.py: a run in {tree} imports {found}, not that tree's jaxcrash")
    return found


def git_state(tree: Path) -> dict[str, Any]:
    def git(*args: str) -> str:
        done = subprocess.run(["git", "-C", str(tree), *args], capture_output=True, text=True)
        return done.stdout.strip() if done.returncode == 0 else ""

    return {
        "commit": git("rev-parse", "HEAD"),
        "subject": git("log", "-1", "--format=%s")[:120],
        "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
    }


def run_once(command: str, tree: Path, scratch: Path) -> dict[str, Any]:
    """One cold run of ``command`` in ``tree``: wall time, exit status and compiled programs."""
    with tempfile.TemporaryDirectory(dir=scratch) as folder:
        cache = Path(folder) / "cache"
        argv = [sys.executable, "-m", "jaxcrash", *command_line(command, tree, Path(folder))]
        if command.endswith("-warm"):  # a first run fills the persistent cache, the second is timed
            subprocess.run(
                argv, capture_output=True, env=environment(tree, cache), cwd=tree, timeout=TIMEOUT_S
            )
        start = time.perf_counter()
        try:
            done = subprocess.run(
                argv,
                capture_output=True,
                text=True,
                env=environment(tree, cache),
                cwd=tree,
                timeout=TIMEOUT_S,
            )
            rc, stderr = done.returncode, done.stderr
        except subprocess.TimeoutExpired as timeout:
            err = timeout.stderr or ""
            rc, stderr = -1, err.decode(errors="replace") if isinstance(err, bytes) else err
        wall = time.perf_counter() - start
    programs, totals = parse_log(stderr)
    problems = [
        line
        for line in stderr.splitlines()
        if line.startswith("jaxcrash:") or "Traceback" in line or "Error" in line[:40]
    ]
    return {
        "argv": ["python", "-m", "jaxcrash", *argv[3:]],
        "rc": rc,
        "wall_s": wall,
        **totals,
        "stderr_problems": problems[:10],
        "programs_list": programs,
    }


def summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Medians over the repeats; the top programs of the first run."""
    keys = ("wall_s", "compile_s", "lower_s", "trace_s", "programs", "cache_hits")
    result: dict[str, Any] = {key: statistics.median(run[key] for run in runs) for key in keys}
    result["rc"] = sorted({run["rc"] for run in runs})
    by_compile = sorted(runs[0]["programs_list"], key=lambda p: p["compile_s"] or 0.0, reverse=True)
    result["top"] = by_compile[:TOP]
    by_name: dict[str, list[float]] = {}
    for program in runs[0]["programs_list"]:
        by_name.setdefault(program["name"], []).append(program["compile_s"] or 0.0)
    result["top_by_name"] = [
        {"name": name, "count": len(times), "compile_s": sum(times)}
        for name, times in sorted(by_name.items(), key=lambda item: -sum(item[1]))[:TOP]
    ]
    return result


def ratio(new: float, old: float) -> str:
    return f"{new / old:.2f}x" if old else "-"


def print_table(results: dict[str, Any], labels: list[str]) -> None:
    head = f"{'command':<10} {'tree':<9} {'wall [s]':>9} {'XLA [s]':>8} {'lower [s]':>9} "
    head += f"{'trace [s]':>9} {'programs':>8} {'hits':>5} {'rc':>4}"
    print(head)
    print("-" * len(head))
    for command, entry in results.items():
        for label in labels:
            s = entry["summary"][label]
            print(
                f"{command:<10} {label:<9} {s['wall_s']:9.1f} {s['compile_s']:8.1f} {s['lower_s']:9.1f} "
                f"{s['trace_s']:9.1f} {s['programs']:8.0f} {s['cache_hits']:5.0f} "
                f"{','.join(map(str, s['rc'])):>4}"
            )
        if len(labels) == 2:
            new, old = (entry["summary"][label] for label in labels)
            print(
                f"{command:<10} {'ratio':<9} {ratio(new['wall_s'], old['wall_s']):>9} "
                f"{ratio(new['compile_s'], old['compile_s']):>8} {ratio(new['lower_s'], old['lower_s']):>9} "
                f"{ratio(new['trace_s'], old['trace_s']):>9} "
                f"{ratio(new['programs'], old['programs']):>8}"
            )
    for command, entry in results.items():
        for label in labels:
            s = entry["summary"][label]
            print(f"\n{command} ({label}): top {TOP} programs by XLA compile time")
            for p in s["top"]:
                parts = [p["compile_s"], p["lower_s"], p["trace_s"]]
                xla, lower, trace = (f"{x:6.2f}" if x is not None else "     -" for x in parts)
                hit = " (cache hit)" if p["cache_hit"] else ""
                print(f"  {xla} s XLA  {lower} s lower  {trace} s trace  {p['name']}{hit} {p['shapes'][:70]}")
            names = ", ".join(f"{n['name']} x{n['count']} {n['compile_s']:.2f} s" for n in s["top_by_name"])
            print(f"  by name: {names}")


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--only", default=",".join(COMMANDS), help="comma-separated subset of %(default)s")
    parser.add_argument("--repeats", type=int, default=1, help="cold runs per command (default: 1)")
    parser.add_argument("--baseline", type=Path, help="another checkout of the repository to compare with")
    parser.add_argument("--output", type=Path, default=RESULTS, help="JSON file (default: %(default)s)")
    args = parser.parse_args()
    commands = [c.strip() for c in args.only.split(",") if c.strip()]
    unknown = set(commands) - set(COMMANDS)
    if unknown or not commands:
        parser.error(f"--only takes a subset of {','.join(COMMANDS)}, got {args.only!r}")
    trees = {"current": ROOT}
    if args.baseline:
        if not (args.baseline / "jaxcrash" / "__init__.py").is_file():
            parser.error(f"--baseline {args.baseline}: no jaxcrash package there")
        trees["baseline"] = args.baseline.resolve()
    labels = list(trees)
    imports = {label: check_imports(tree) for label, tree in trees.items()}
    results: dict[str, Any] = {c: {"runs": {label: [] for label in labels}} for c in commands}
    with tempfile.TemporaryDirectory(prefix="jaxcrash-compile-") as scratch:
        for repeat in range(args.repeats):
            for command in commands:
                for label, tree in trees.items():  # interleaved: both trees meet the same load
                    run = run_once(command, tree, Path(scratch))
                    results[command]["runs"][label].append(run)
                    print(
                        f"[{repeat + 1}/{args.repeats}] {command:<9} {label:<9} wall {run['wall_s']:6.1f} s, "
                        f"XLA {run['compile_s']:6.1f} s, {run['programs']} programs, rc {run['rc']}",
                        file=sys.stderr,
                        flush=True,
                    )
                    for problem in run["stderr_problems"][:3]:
                        print(f"    {problem[:200]}", file=sys.stderr)
    for entry in results.values():
        entry["summary"] = {label: summary(entry["runs"][label]) for label in labels}
    print()
    print_table(results, labels)
    report = {
        "benchmark": "cold compile per command (benchmarks/compile.py)",
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "node": platform.node(),
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "python": platform.python_version(),
            "jax": importlib.metadata.version("jax"),
            "jaxlib": importlib.metadata.version("jaxlib"),
        },
        "repeats": args.repeats,
        "trees": {
            label: {"path": str(tree), "imports": imports[label], **git_state(tree)}
            for label, tree in trees.items()
        },
        "commands": results,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=1) + "\n")
    print(f"\nwrote {args.output}")


if __name__ == "__main__":
    main()
