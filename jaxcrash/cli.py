"""CLI layer: the ``jaxcrash`` command line.

- ``jaxcrash demo`` fits every model to NHTSA test 10146 (or a labelled synthetic pulse when
  the data root lacks it) and prints the comparison (:mod:`jaxcrash.cases`,
  :mod:`jaxcrash.fit_report`).
- ``jaxcrash fit PATH --channel N [--model NAME|all]`` or ``jaxcrash fit CASE.toml`` fits
  models to measured data; exit status 3 when a fit does not converge.
- ``jaxcrash compare`` runs every model on the default rigid-barrier case (:mod:`jaxcrash.demo`),
  prints the characteristics table and writes the comparison plot and, on request, a JSON
  file (:mod:`jaxcrash.report`).
- ``jaxcrash info PATH`` summarises a measured test (header, vehicles, channel table).
- ``jaxcrash pulse PATH --channel N [...]`` conditions one channel or the mean of several and
  prints the pulse metrics (:mod:`jaxcrash.signal`, :mod:`jaxcrash.pulse_report`).
- ``jaxcrash simulate SCENARIO.toml [--plot FILE.png] [--json]`` runs a two-vehicle contour
  crash (or the batch of its ``[sweep]``) from a scenario file (:mod:`jaxcrash.scenarios`,
  :mod:`jaxcrash.simulate_report`).

Output paths are checked before anything is computed, and bad data is reported as it is
found; either ends the command with one line ``jaxcrash: error: <file>: <problem>`` on stderr
and exit status 2, with nothing written. The command enables float64 in JAX at start-up.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import jax

from . import __version__
from .demo import DemoCase, DemoResult, run_demo
from .fit import FitError, fit as fit_pulse, fittable_models
from .fit.problem import LOSSES, SOLVERS
from .io import DataError, read_test
from .models import get as get_model
from .report import characteristics_table, plot_comparison, write_json
from .units import from_kmh, to_kmh

#: Exit status for bad input, as argparse uses for usage errors.
USAGE_ERROR = 2
#: Exit status when a fit ran but did not converge (results are still written and printed).
NOT_CONVERGED = 3


class UsageError(Exception):
    """Bad arguments found after parsing (a case file, a --fix value); one line."""


class OutputPathError(Exception):
    """An output path that cannot be written; ``str()`` is ``"<path>: <problem>"``."""

    def __init__(self, path: str, problem: str):
        super().__init__(f"{path}: {problem}")


def _check_output_path(path: str, *, suffix: str | None = None) -> None:
    """Raises OutputPathError unless a file at ``path`` (with ``suffix``, if given) can be created."""
    target = Path(path)
    if suffix is not None and target.suffix.lower() != suffix:
        raise OutputPathError(path, f"file name must end in {suffix}")
    if target.is_dir():
        raise OutputPathError(path, "is a directory")
    directory = target.parent
    if not directory.is_dir():
        raise OutputPathError(path, f"directory {str(directory)!r} does not exist")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise OutputPathError(path, f"directory {str(directory)!r} is not writable")


def _write(write: Callable[[DemoResult, str], None], result: DemoResult, path: str) -> None:
    """Runs a report writer, turning an OSError into an OutputPathError for ``path``."""
    try:
        write(result, path)
    except OSError as error:
        raise OutputPathError(path, error.strerror or str(error)) from error


def _run_compare_command(args: argparse.Namespace) -> int:
    _check_output_path(args.plot, suffix=".png")
    if args.json is not None:
        _check_output_path(args.json)
        if Path(args.json).resolve() == Path(args.plot).resolve():
            raise OutputPathError(args.json, "is also the --plot file")

    case = DemoCase()
    result = run_demo(case)
    print(
        f"Rigid barrier: {case.mass_kg:.0f} kg at {to_kmh(case.speed_mps):.1f} km/h, "
        f"target restitution {case.restitution:.2f} (dV = {to_kmh(case.delta_v_mps):.1f} km/h)"
    )
    print(characteristics_table({name: run.characteristics for name, run in result.runs.items()}))
    _write(plot_comparison, result, args.plot)
    print(f"wrote {args.plot}")
    if args.json is not None:
        _write(write_json, result, args.json)
        print(f"wrote {args.json}")
    return 0


def _print_json(document: dict) -> None:
    print(json.dumps(document, indent=2, allow_nan=False))


def _run_info_command(args: argparse.Namespace) -> int:
    from .pulse_report import info_document, info_text

    test = read_test(args.path)
    if args.json:
        _print_json(info_document(test))
    else:
        print(info_text(test))
    return 0


def _run_pulse_command(args: argparse.Namespace) -> int:
    from .pulse_report import plot_pulse, pulse_document, pulse_text
    from .signal import barrier_force, condition

    if args.plot is not None:
        _check_output_path(args.plot, suffix=".png")
    test = read_test(args.path)
    traces = [test.trace(curve) for curve in args.channel]
    cfc = None if args.cfc == "none" else int(args.cfc)
    pulse = condition(
        traces, cfc=cfc, standard=args.standard, time_zero=args.time_zero,
        remove_pre_impact_bias=not args.no_bias,
        impact_speed_mps=None if args.speed_kmh is None else from_kmh(args.speed_kmh),
        mass_kg=args.mass_kg,
    )
    # The barrier's load cells belong to a barrier test's vehicle; skip them for a struck car.
    barrier = barrier_force(test, cfc=cfc, standard=args.standard) if test.barrier is not None else None
    if args.json:
        _print_json(pulse_document(pulse, barrier))
    else:
        print(pulse_text(pulse, barrier))
    if args.plot is not None:
        try:
            plot_pulse(pulse, args.plot, barrier)
        except OSError as error:
            raise OutputPathError(args.plot, error.strerror or str(error)) from error
        print(f"wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _parse_fixed(items: Sequence[str]) -> dict[str, float]:
    fixed = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            fixed[name.strip()] = float(value)
        except ValueError:
            raise UsageError(f"--fix {item!r}: expected NAME=VALUE with a number") from None
    return fixed


def _fit_all(pulse, models, *, window, loss, solver, fixed, max_steps=200) -> dict:
    results = {}
    for name in models:
        results[name] = fit_pulse(pulse, name, window=window, loss=loss, solver=solver, max_steps=max_steps,
                                  fixed={k: v for k, v in fixed.items() if k in get_model(name).Params._fields})
    return results


def _report_fits(results, pulse, *, as_json: bool, json_path, plot_path, title: str) -> int:
    from .fit_report import fit_table, fits_document, json_text, plot_fits, write_json as write_fit_json

    document = fits_document(results, pulse, title=title)
    if as_json:
        print(json_text(document if len(results) > 1 else {**document, **document["fits"][next(iter(results))]}), end="")
    else:
        print(title or f"Test {pulse.test_id}, curves {', '.join(map(str, pulse.channels))}")
        print(fit_table(results, pulse))
        if len(results) == 1:
            print(next(iter(results.values())).report())
    notice = sys.stderr if as_json else sys.stdout
    for path, write in ((json_path, lambda p: write_fit_json(document, p)),
                        (plot_path, lambda p: plot_fits(results, pulse, p, title=title))):
        if path is not None:
            try:
                write(path)
            except OSError as error:
                raise OutputPathError(str(path), error.strerror or str(error)) from error
            print(f"wrote {path}", file=notice)
    failed = [f"{name}: {result.reason}" for name, result in results.items() if not result.converged]
    if failed:
        print("jaxcrash: fit did not converge: " + "; ".join(failed), file=sys.stderr)
        return NOT_CONVERGED
    return 0


def _run_fit_command(args: argparse.Namespace) -> int:
    from .cases import CaseError, load_case
    from .signal import condition

    if args.plot is not None:
        _check_output_path(args.plot, suffix=".png")
    fixed = _parse_fixed(args.fix)
    if args.path.lower().endswith(".toml"):
        try:
            case = load_case(args.path)
        except CaseError as error:
            raise UsageError(str(error)) from None
        source, channels, cfc, models = case.data, args.channel or list(case.channels), case.cfc, case.models
        window, loss, title = case.window_s, case.loss, case.title
        json_path, plot_path = (case.json_path, case.plot_path) if not (args.json or args.plot) else (None, args.plot)
        for path in (json_path, plot_path):
            if path is not None:
                _check_output_path(str(path))
    else:
        if not args.channel:
            raise UsageError("jaxcrash fit PATH needs --channel N (or give a CASE.toml)")
        source, channels, cfc, models = args.path, args.channel, 60, fittable_models()
        window, loss, title, json_path, plot_path = None, "linear", "", None, args.plot
    if args.cfc is not None:
        cfc = None if args.cfc == "none" else int(args.cfc)
    if args.model is not None and args.model != "all":
        if args.model not in fittable_models():
            raise UsageError(f"unknown model {args.model!r}; choose one of {', '.join(fittable_models())} or all")
        models = [args.model]
    window = tuple(args.window) if args.window else window
    loss = args.loss or loss
    test = read_test(source)
    pulse = condition([test.trace(curve) for curve in channels], cfc=cfc,
                      impact_speed_mps=None if args.speed_kmh is None else from_kmh(args.speed_kmh),
                      mass_kg=args.mass_kg)
    results = _fit_all(pulse, models, window=window, loss=loss, solver=args.solver, fixed=fixed,
                       max_steps=args.max_steps)
    return _report_fits(results, pulse, as_json=args.json, json_path=json_path, plot_path=plot_path, title=title)


def _run_demo_command(args: argparse.Namespace) -> int:
    from .cases import DEMO_TEST, synthetic_pulse
    from .inputs import data_root
    from .signal import condition

    _check_output_path(args.plot, suffix=".png")
    if args.json is not None:
        _check_output_path(args.json)
    folder, channels, cfc = DEMO_TEST
    if (data_root() / folder).is_dir():
        test = read_test(data_root() / folder)
        pulse = condition([test.trace(curve) for curve in channels], cfc=cfc)
        title = f"NHTSA test {test.test_id}: {test.title} — curves {', '.join(map(str, channels))}, CFC {cfc}"
    else:
        pulse = synthetic_pulse()
        title = (f"SYNTHETIC pulse (no NHTSA 10146 under the data root {data_root()}): "
                 "McHenry bilinear front, 1500 kg, 56 km/h, 1 g noise, CFC 60")
    results = _fit_all(pulse, fittable_models(), window=None, loss="linear", solver="lm", fixed={})
    return _report_fits(results, pulse, as_json=False, json_path=args.json, plot_path=args.plot, title=title)


def _run_simulate_command(args: argparse.Namespace) -> int:
    from .contour import ContourError
    from .scenarios import ScenarioError, load_scenario, run_scenario, run_sweep
    from .simulate_report import (plot_simulation, plot_sweep, simulate_document, simulate_text, sweep_document,
                                  sweep_text)

    try:
        if args.plot is not None:
            _check_output_path(args.plot, suffix=".png")
        scenario_file = load_scenario(args.scenario)
        if args.plot is not None and Path(args.plot).resolve() == Path(args.scenario).resolve():
            raise OutputPathError(args.plot, "is the scenario file")
        try:
            if scenario_file.sweep is not None:
                batch = run_sweep(scenario_file)
                document = sweep_document(scenario_file, batch)
                text = sweep_text(document)
                write = lambda path: plot_sweep(scenario_file, document, path)  # noqa: E731
            else:
                run = run_scenario(scenario_file, record_nodes=args.plot is not None)
                document = simulate_document(scenario_file, run)
                text = simulate_text(document)
                write = lambda path: plot_simulation(scenario_file, run, path, document)  # noqa: E731
        except ContourError as error:  # the loader checks first; kept as a backstop
            raise ScenarioError(args.scenario, str(error)) from None
        if args.json:
            _print_json(document)
        else:
            print(text)
        if args.plot is not None:
            try:
                write(args.plot)
            except OSError as error:
                raise OutputPathError(args.plot, error.strerror or str(error)) from error
            print(f"wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    except (ScenarioError, OutputPathError) as error:
        print(f"jaxcrash: error: {error}", file=sys.stderr)
        return USAGE_ERROR
    return 0


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxcrash",
        description="Vehicle crash-pulse models in JAX.",
        epilog=("jaxcrash computes in float64: it enables jax_enable_x64 at start-up, and keeps "
                "compiled code in JAXCRASH_CACHE (default ~/.cache/jaxcrash/jax)."),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo = commands.add_parser(
        "compare",
        help="compare every model on a 1500 kg, 56 km/h rigid-barrier impact",
        description=(
            "Runs every model on a 1500 kg car hitting a rigid barrier at 56 km/h with "
            "restitution 0.15, prints their pulse characteristics and plots the pulses."
        ),
        epilog="Computed in float64 (jax_enable_x64 is enabled at start-up).",
    )
    demo.add_argument(
        "--plot", default="jaxcrash_compare.png", metavar="FILE.png",
        help="comparison plot of acceleration, velocity and crush (default: %(default)s)",
    )
    demo.add_argument(
        "--json", metavar="FILE.json",
        help="also write each model's parameters and characteristics, with units in the keys",
    )
    demo.set_defaults(run=_run_compare_command)

    fit = commands.add_parser(
        "fit", help="fit crash-pulse models to a measured channel, or run a stored fit case",
        description=("Fits one model, or every fittable one (--model all), to the bias-removed, "
                     "CFC-filtered mean of the given channel(s) of PATH, or runs the fit case "
                     "CASE.toml (see fits/README.md). Prints a comparison table; exit status 3 "
                     "when a fit does not converge."))
    fit.add_argument("path", metavar="PATH|CASE.toml")
    fit.add_argument("--channel", type=int, action="append", metavar="N",
                     help="curve number; repeat to average channels (needed unless PATH is a case)")
    fit.add_argument("--model", default=None, metavar="NAME",
                     help=f"one of {', '.join(fittable_models())}, or all (default: all)")
    fit.add_argument("--cfc", choices=("60", "180", "600", "1000", "none"), default=None,
                     help="filter class of the measurement (default: 60, or the case's)")
    fit.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"),
                     help="fit window in s (default: 0 to 1.3 x the measured end of the pulse)")
    fit.add_argument("--loss", choices=LOSSES, default=None, help="least squares (linear) or robust")
    fit.add_argument("--solver", choices=SOLVERS, default="lm", help="solver (default: %(default)s)")
    fit.add_argument("--max-steps", type=int, default=200, metavar="N",
                     help="solver step limit (default: %(default)s)")
    fit.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                     help="hold a parameter at a value (SI units); repeatable")
    fit.add_argument("--speed-kmh", type=_positive, metavar="V", help="impact speed, km/h (default: the header's)")
    fit.add_argument("--mass-kg", type=_positive, metavar="M", help="vehicle mass, kg (default: the header's)")
    fit.add_argument("--json", action="store_true", help="print JSON (SI, units in the keys) instead of the table")
    fit.add_argument("--plot", metavar="FILE.png", help="overlay of measured and fitted pulses with residuals")
    fit.set_defaults(run=_run_fit_command)

    demo = commands.add_parser(
        "demo", help="fit every model to NHTSA test 10146 (or a labelled synthetic pulse)",
        description=("The fitting demo: fits every fittable model to NHTSA test 10146 (rear-seat "
                     "crossmembers, CFC 60) when the data root holds it (JAXCRASH_DATA, default "
                     "../shared/data), otherwise to a synthetic McHenry pulse that jaxcrash "
                     "generates and labels as such; prints the comparison, writes the plot."))
    demo.add_argument("--plot", default="jaxcrash_demo.png", metavar="FILE.png",
                      help="fit overlay plot (default: %(default)s)")
    demo.add_argument("--json", metavar="FILE.json", help="also write every fit's results")
    demo.set_defaults(run=_run_demo_command)

    formats = ("an NHTSA EV5 download (folder, .zip or .EV5), an ISO-MME test (folder, .zip or "
               ".mme) or a CSV/text time series")
    info = commands.add_parser(
        "info", help="summarise a measured crash test: header, vehicles, channel table",
        description=f"Reads PATH, {formats}, and prints its header and channel table.")
    info.add_argument("path", metavar="PATH")
    info.add_argument("--json", action="store_true", help="print JSON (SI, units in the keys) instead")
    info.set_defaults(run=_run_info_command)

    pulse = commands.add_parser(
        "pulse", help="pulse metrics of a measured acceleration channel (dV, crush, OLC, ...)",
        description=(f"Reads PATH, {formats}; removes the pre-impact bias of the channel(s), "
                     "filters them (SAE J211-1 CFC, phaseless), averages several, integrates, "
                     "and prints peak, dV, dynamic and residual crush, restitution, centroid "
                     "time and OLC; for a load-cell barrier test also the barrier force."))
    pulse.add_argument("path", metavar="PATH")
    pulse.add_argument("--channel", type=int, action="append", required=True, metavar="N",
                       help="curve number; repeat to average channels (e.g. left and right crossmember)")
    pulse.add_argument("--cfc", choices=("60", "180", "600", "1000", "none"), default="60",
                       help="channel frequency class of the filter (default: %(default)s)")
    pulse.add_argument("--standard", choices=("j211", "iso6487"), default="j211",
                       help="filter design: SAE J211-1 or ISO 6487 (default: %(default)s)")
    pulse.add_argument("--time-zero", choices=("record", "detect"), default="record",
                       help="t = 0 as recorded (first contact) or detected at 1 g (default: %(default)s)")
    pulse.add_argument("--no-bias", action="store_true", help="keep the pre-impact offset")
    pulse.add_argument("--speed-kmh", type=_positive, metavar="V",
                       help="impact speed, km/h (default: the vehicle's, from the header)")
    pulse.add_argument("--mass-kg", type=_positive, metavar="M",
                       help="vehicle mass, kg (default: the vehicle's test mass)")
    pulse.add_argument("--json", action="store_true", help="print JSON (SI, units in the keys) instead")
    pulse.add_argument("--plot", metavar="FILE.png",
                       help="write acceleration, velocity, crush (and barrier force-crush) plot")
    pulse.set_defaults(run=_run_pulse_command)

    simulate = commands.add_parser(
        "simulate", help="two contour vehicles colliding in the plane, from a scenario file",
        description=("Runs the two-vehicle contour crash model (MODELS.md §3.4) on SCENARIO.toml "
                     "(see examples/head-on.toml and jaxcrash.scenarios): prints each vehicle's ΔV, "
                     "Δω, peak CG acceleration and crush, the peak contact force and PDOF, and the "
                     "energy balance; with a [sweep] table, one row per swept value (a batch "
                     "vmapped in chunks). Bad input ends with one line on stderr and exit status 2."))
    simulate.add_argument("scenario", metavar="SCENARIO.toml")
    simulate.add_argument("--plot", metavar="FILE.png",
                          help="top view with deformed contours, pulses, contact force and PDOF "
                               "(a sweep: ΔV against the swept value)")
    simulate.add_argument("--json", action="store_true", help="print JSON (SI, units in the keys) instead")
    simulate.set_defaults(run=_run_simulate_command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command line ``argv`` (default: ``sys.argv[1:]``) and returns the exit status."""
    jax.config.update("jax_enable_x64", True)
    # Compiled fits are kept between runs, so a second `jaxcrash fit` starts in well under 5 s.
    cache = os.environ.get("JAXCRASH_CACHE") or str(Path.home() / ".cache" / "jaxcrash" / "jax")
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_request:  # --help, --version, or a usage error already reported
        return int(exit_request.code or 0)
    try:
        return args.run(args)
    except (OutputPathError, DataError, FitError, UsageError) as error:
        print(f"jaxcrash: error: {error}", file=sys.stderr)
        return USAGE_ERROR
