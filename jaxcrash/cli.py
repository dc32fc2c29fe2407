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
import math
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

import jax

from . import __version__
from .demo import DemoCase, run_demo
from .fit import FitError, fit as fit_pulse, fittable_models
from .fit.problem import LOSSES, SOLVERS
from .inputs import InputFileError, data_root
from .io import DataError, read_test
from .limits import MASS_RANGE_KG, SPEED_RANGE_MPS
from .models import get as get_model
from .outputs import Input, Output, OutputPathError, check_outputs, json_text, test_inputs, write_outputs
from .report import characteristics_table, json_document, plot_comparison
from .units import from_kmh, to_kmh

#: Exit status for bad input, as argparse uses for usage errors.
USAGE_ERROR = 2
#: Exit status when a fit ran but did not converge (results are still written and printed).
NOT_CONVERGED = 3
#: Exit status of an error in jaxcrash itself (a bug: please report it).
INTERNAL_ERROR = 1
#: The most solver steps ``--max-steps`` may ask for.
MAX_SOLVER_STEPS = 100_000


class UsageError(Exception):
    """Bad arguments found after parsing (a --fix value, a window); one line."""


# --------------------------------------------------------------------------- outputs


def _protected(*inputs: Input) -> list[Input]:
    """The inputs of a command, and the data root, which every command may read."""
    return [*inputs, Input(data_root(), "the data root (JAXCRASH_DATA)")]


def _png(figure) -> Callable[[IO[bytes]], None]:
    return lambda stream: figure.savefig(stream, format="png")


def _json(document: dict) -> Callable[[IO[bytes]], None]:
    text = json_text(document)
    return lambda stream: stream.write(text.encode("utf-8"))


def _write(files: Sequence[tuple[Output, Callable[[], Callable[[IO[bytes]], None]]]], notice: IO[str]) -> None:
    """Renders and writes every output at once (none on failure), then says what was written."""
    write_outputs([(output, make()) for output, make in files])
    for output, _ in files:
        print(f"wrote {output.path}", file=notice)


def _show(text: str) -> None:
    """A command's report on stdout (JSON text ends in a newline already)."""
    print(text, end="" if text.endswith("\n") else "\n")


def _output(path: str | None, option: str, suffix: str) -> Output | None:
    return None if path is None else Output(str(path), option, suffix)


def _given(*outputs: Output | None) -> list[Output]:
    return [output for output in outputs if output is not None]


# --------------------------------------------------------------------------- commands


def _run_compare_command(args: argparse.Namespace) -> int:
    plot, json_output = Output(args.plot, "--plot", ".png"), _output(args.json, "--json", ".json")
    check_outputs(_given(plot, json_output), _protected())

    case = DemoCase()
    result = run_demo(case)
    print(
        f"Rigid barrier: {case.mass_kg:.0f} kg at {to_kmh(case.speed_mps):.1f} km/h, "
        f"target restitution {case.restitution:.2f} (dV = {to_kmh(case.delta_v_mps):.1f} km/h)"
    )
    print(characteristics_table({name: run.characteristics for name, run in result.runs.items()}))
    files = [(plot, lambda: _png(plot_comparison(result)))]
    if json_output is not None:
        files.append((json_output, lambda: _json(json_document(result))))
    _write(files, sys.stdout)
    return 0


def _run_info_command(args: argparse.Namespace) -> int:
    from .pulse_report import info_document, info_text

    test = read_test(args.path)
    _show(json_text(info_document(test)) if args.json else info_text(test))
    return 0


def _speed_mps(args: argparse.Namespace) -> float | None:
    return None if args.speed_kmh is None else from_kmh(args.speed_kmh)


def _run_pulse_command(args: argparse.Namespace) -> int:
    from .pulse_report import plot_pulse, pulse_document, pulse_text
    from .signal import barrier_force, condition

    plot = _output(args.plot, "--plot", ".png")
    check_outputs(_given(plot), _protected(*test_inputs(args.path)))
    test = read_test(args.path)
    traces = [test.trace(curve) for curve in args.channel]
    cfc = None if args.cfc == "none" else int(args.cfc)
    pulse = condition(
        traces, cfc=cfc, standard=args.standard, time_zero=args.time_zero,
        remove_pre_impact_bias=not args.no_bias, impact_speed_mps=_speed_mps(args), mass_kg=args.mass_kg,
    )
    # The barrier's load cells belong to a barrier test's vehicle; skip them for a struck car.
    barrier = barrier_force(test, cfc=cfc, standard=args.standard) if test.barrier is not None else None
    _show(json_text(pulse_document(pulse, barrier)) if args.json else pulse_text(pulse, barrier))
    if plot is not None:
        _write([(plot, lambda: _png(plot_pulse(pulse, barrier)))], sys.stderr if args.json else sys.stdout)
    return 0


def _parse_fixed(items: Sequence[str], models: Sequence[str]) -> dict[str, float]:
    """``--fix NAME=VALUE`` items: each a finite number for a parameter of one of ``models``."""
    known = {field: None for name in models for field in get_model(name).Params._fields}
    fixed = {}
    for item in items:
        name, _, value = (part.strip() for part in item.partition("="))
        try:
            number = float(value)
        except ValueError:
            raise UsageError(f"--fix {item!r}: expected NAME=VALUE with a number") from None
        if not math.isfinite(number):
            raise UsageError(f"--fix {item!r}: the value must be finite")
        if name not in known:
            raise UsageError(f"--fix {item!r}: no parameter {name!r} in {', '.join(models)} "
                             f"(parameters: {', '.join(known)})")
        fixed[name] = number
    return fixed


def _fit_all(pulse, models, *, fixed, **options) -> tuple[dict[str, Any], dict[str, str]]:
    """Fits each model; ``(results, refused)``, ``refused`` mapping a model the fitter would not
    set up to its one-line reason. FitError when no model could be fitted."""
    results, refused = {}, {}
    for name in models:
        fields = get_model(name).Params._fields
        try:
            results[name] = fit_pulse(pulse, name, fixed={k: v for k, v in fixed.items() if k in fields}, **options)
        except FitError as error:
            refused[name] = str(error)
    if not results:
        reasons = list(dict.fromkeys(refused.values()))
        raise FitError(reasons[0] if len(reasons) == 1 else "; ".join(f"{m}: {r}" for m, r in refused.items()))
    return results, refused


def _report_fits(results, refused, pulse, *, as_json: bool, json_output, plot_output, title: str,
                 demo: bool = False) -> int:
    """Prints and writes the fits; exit status 3 when one did not converge (the demo, whose
    table shows it, exits 0 and says it in a warning)."""
    from .fit_report import fit_table, fits_document, plot_fits

    document = fits_document(results, pulse, title=title)
    if refused:
        document["not_fitted"] = dict(refused)
    if as_json:
        only = next(iter(results))
        _show(json_text(document if len(results) > 1 or refused else {**document, **document["fits"][only]}))
    else:
        print(title or f"Test {pulse.test_id}, curves {', '.join(map(str, pulse.channels))}")
        print(fit_table(results, pulse))
        for name, reason in refused.items():
            print(f"{name}: not fitted: {reason}")
        if len(results) == 1 and not refused:
            print(next(iter(results.values())).report())
    files = []
    if json_output is not None:
        files.append((json_output, lambda: _json(document)))
    if plot_output is not None:
        files.append((plot_output, lambda: _png(plot_fits(results, pulse, title=title))))
    _write(files, sys.stderr if as_json else sys.stdout)
    failed = [f"{name}: {result.reason}" for name, result in results.items() if not result.converged]
    failed += [f"{name}: not fitted ({reason})" for name, reason in refused.items()]
    if failed:
        print(f"jaxcrash: {'warning: ' if demo else ''}fit did not converge: " + "; ".join(failed), file=sys.stderr)
        return 0 if demo else NOT_CONVERGED
    return 0


def _run_fit_command(args: argparse.Namespace) -> int:
    from .cases import load_case
    from .signal import condition

    if args.window is not None and not args.window[0] < args.window[1]:
        raise UsageError(f"--window {args.window[0]:g} {args.window[1]:g}: T0 must be less than T1")
    if args.path.lower().endswith(".toml"):
        case = load_case(args.path)
        source, channels, cfc, models = case.data, args.channel or list(case.channels), case.cfc, case.models
        window, loss, title = case.window_s, case.loss, case.title
        inputs = [Input(case.path, "the case file"), *test_inputs(case.data)]
        if args.json or args.plot:  # the command line's outputs replace the case's
            json_output, plot_output = None, _output(args.plot, "--plot", ".png")
        else:
            json_output = _output(case.json_path, "[output] json", ".json")
            plot_output = _output(case.plot_path, "[output] plot", ".png")
    else:
        if not args.channel:
            raise UsageError("jaxcrash fit PATH needs --channel N (or give a CASE.toml)")
        source, channels, cfc, models = args.path, args.channel, 60, fittable_models()
        window, loss, title, json_output = None, "linear", "", None
        plot_output = _output(args.plot, "--plot", ".png")
        inputs = test_inputs(args.path)
    check_outputs(_given(json_output, plot_output), _protected(*inputs))
    if args.cfc is not None:
        cfc = None if args.cfc == "none" else int(args.cfc)
    if args.model is not None and args.model != "all":
        if args.model not in fittable_models():
            raise UsageError(f"unknown model {args.model!r}; choose one of {', '.join(fittable_models())} or all")
        models = [args.model]
    fixed = _parse_fixed(args.fix, models)
    window = tuple(args.window) if args.window else window
    loss = args.loss or loss
    test = read_test(source)
    pulse = condition([test.trace(curve) for curve in channels], cfc=cfc, impact_speed_mps=_speed_mps(args),
                      mass_kg=args.mass_kg)
    results, refused = _fit_all(pulse, models, fixed=fixed, window=window, loss=loss, solver=args.solver,
                                max_steps=args.max_steps)
    return _report_fits(results, refused, pulse, as_json=args.json, json_output=json_output,
                        plot_output=plot_output, title=title)


def _run_demo_command(args: argparse.Namespace) -> int:
    from .cases import DEMO_TEST, synthetic_pulse
    from .signal import condition

    plot, json_output = Output(args.plot, "--plot", ".png"), _output(args.json, "--json", ".json")
    check_outputs(_given(plot, json_output), _protected())
    folder, channels, cfc = DEMO_TEST
    if (data_root() / folder).is_dir():
        test = read_test(data_root() / folder)
        pulse = condition([test.trace(curve) for curve in channels], cfc=cfc)
        title = f"NHTSA test {test.test_id}: {test.title} — curves {', '.join(map(str, channels))}, CFC {cfc}"
    else:
        pulse = synthetic_pulse()
        title = (f"SYNTHETIC pulse (no NHTSA 10146 under the data root {data_root()}): "
                 "McHenry bilinear front, 1500 kg, 56 km/h, 1 g noise, CFC 60")
    results, refused = _fit_all(pulse, fittable_models(), fixed={}, window=None, loss="linear", solver="lm")
    return _report_fits(results, refused, pulse, as_json=False, json_output=json_output, plot_output=plot,
                        title=title, demo=True)


def _run_simulate_command(args: argparse.Namespace) -> int:
    from .contour import ContourError
    from .scenarios import ScenarioError, load_scenario, run_scenario, run_sweep
    from .simulate_report import (plot_simulation, plot_sweep, simulate_document, simulate_text, sweep_document,
                                  sweep_text)

    plot = _output(args.plot, "--plot", ".png")
    scenario_input = Input(Path(args.scenario), "the scenario file")
    check_outputs(_given(plot), _protected(scenario_input))
    scenario_file = load_scenario(args.scenario)
    tests = (source for path in scenario_file.tests for source in test_inputs(path))
    check_outputs(_given(plot), _protected(scenario_input, *tests))
    try:
        if scenario_file.sweep is not None:
            batch = run_sweep(scenario_file)
            document = sweep_document(scenario_file, batch)
            text = sweep_text(document)
            figure = lambda: plot_sweep(scenario_file, document)  # noqa: E731
        else:
            run = run_scenario(scenario_file, record_nodes=plot is not None)
            document = simulate_document(scenario_file, run)
            text = simulate_text(document)
            figure = lambda: plot_simulation(scenario_file, run, document)  # noqa: E731
    except ContourError as error:  # the loader checks first; kept as a backstop
        raise ScenarioError(args.scenario, str(error)) from None
    _show(json_text(document) if args.json else text)
    if plot is not None:
        _write([(plot, lambda: _png(figure()))], sys.stderr if args.json else sys.stdout)
    return 0


# --------------------------------------------------------------------------- arguments


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (the usage itself is on ``--help``), exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(USAGE_ERROR, f"jaxcrash: error: {self.prog}: {_one_line(message)} (see '{self.prog} --help')\n")


def _number_in(low: float, high: float, unit: str, to_unit: Callable[[float], float] = float):
    """An argparse type: a finite number within [low, high] (given in SI, shown in ``unit``)."""
    low, high = to_unit(low), to_unit(high)

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must lie in [{low:g}, {high:g}] {unit}, got {text}")
        return value

    return parse


def _count(least: int, most: int):
    """An argparse type: an integer within [least, most]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not least <= value <= most:
            raise argparse.ArgumentTypeError(f"must lie in [{least}, {most}], got {value}")
        return value

    return parse


_finite = _number_in(-math.inf, math.inf, "s")
_speed_kmh = _number_in(*SPEED_RANGE_MPS, "km/h", to_kmh)
_mass_kg = _number_in(*MASS_RANGE_KG, "kg")
_curve = _count(1, 1_000_000)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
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
    fit.add_argument("--channel", type=_curve, action="append", metavar="N",
                     help="curve number; repeat to average channels (needed unless PATH is a case)")
    fit.add_argument("--model", default=None, metavar="NAME",
                     help=f"one of {', '.join(fittable_models())}, or all (default: all)")
    fit.add_argument("--cfc", choices=("60", "180", "600", "1000", "none"), default=None,
                     help="filter class of the measurement (default: 60, or the case's)")
    fit.add_argument("--window", type=_finite, nargs=2, metavar=("T0", "T1"),
                     help="fit window in s (default: 0 to 1.3 x the measured end of the pulse)")
    fit.add_argument("--loss", choices=LOSSES, default=None, help="least squares (linear) or robust")
    fit.add_argument("--solver", choices=SOLVERS, default="lm", help="solver (default: %(default)s)")
    fit.add_argument("--max-steps", type=_count(1, MAX_SOLVER_STEPS), default=200, metavar="N",
                     help="solver step limit (default: %(default)s)")
    fit.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                     help="hold a parameter at a value (SI units); repeatable")
    fit.add_argument("--speed-kmh", type=_speed_kmh, metavar="V", help="impact speed, km/h (default: the header's)")
    fit.add_argument("--mass-kg", type=_mass_kg, metavar="M", help="vehicle mass, kg (default: the header's)")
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
    pulse.add_argument("--channel", type=_curve, action="append", required=True, metavar="N",
                       help="curve number; repeat to average channels (e.g. left and right crossmember)")
    pulse.add_argument("--cfc", choices=("60", "180", "600", "1000", "none"), default="60",
                       help="channel frequency class of the filter (default: %(default)s)")
    pulse.add_argument("--standard", choices=("j211", "iso6487"), default="j211",
                       help="filter design: SAE J211-1 or ISO 6487 (default: %(default)s)")
    pulse.add_argument("--time-zero", choices=("record", "detect"), default="record",
                       help="t = 0 as recorded (first contact) or detected at 1 g (default: %(default)s)")
    pulse.add_argument("--no-bias", action="store_true", help="keep the pre-impact offset")
    pulse.add_argument("--speed-kmh", type=_speed_kmh, metavar="V",
                       help="impact speed, km/h (default: the vehicle's, from the header)")
    pulse.add_argument("--mass-kg", type=_mass_kg, metavar="M",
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


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _run(argv: Sequence[str] | None) -> int:
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_request:  # --help, --version, or a usage error already reported
        return int(exit_request.code or 0)
    jax.config.update("jax_enable_x64", True)
    # Compiled fits are kept between runs, so a second `jaxcrash fit` starts in well under 5 s.
    cache = os.environ.get("JAXCRASH_CACHE") or str(Path.home() / ".cache" / "jaxcrash" / "jax")
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    try:
        return args.run(args)
    except (OutputPathError, DataError, FitError, UsageError, InputFileError) as error:
        problem = _one_line(error)
    except BrokenPipeError:  # stdout closed early (``| head``): nothing more to say
        sys.stderr.close()
        return 0
    except OSError as error:  # a file no reader owns, or a full disk
        problem = _one_line(f"{error.filename or 'jaxcrash'}: {error.strerror or error}")
    except MemoryError:
        problem = "out of memory: the run needs more memory than this machine has"
    except KeyboardInterrupt:
        print("jaxcrash: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # a bug in jaxcrash: one line, the traceback on request
        if os.environ.get("JAXCRASH_DEBUG"):
            raise
        print(f"jaxcrash: internal error: {type(error).__name__}: {_one_line(error)[:300]} "
              "(please report it; JAXCRASH_DEBUG=1 shows the traceback)", file=sys.stderr)
        return INTERNAL_ERROR
    print(f"jaxcrash: error: {problem}", file=sys.stderr)
    return USAGE_ERROR


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command line ``argv`` (default: ``sys.argv[1:]``) and returns the exit status.

    Warnings raised while it runs are one line each (``jaxcrash: warning: …``) after a command
    that ran, and dropped after an input error, whose one line says what matters; NumPy's
    floating-point RuntimeWarnings are never shown (results are checked for finiteness)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("ignore", RuntimeWarning)
        status = _run(argv)
    if status != USAGE_ERROR:
        for message in dict.fromkeys(_one_line(w.message) for w in caught):
            print(f"jaxcrash: warning: {message}", file=sys.stderr)
    return status
