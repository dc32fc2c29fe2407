"""App layer, ``jaxcrash fit`` with the channels of two vehicles: each vehicle conditioned on
its own, the pair's models fitted to both traces at once (:mod:`jaxcrash.pair.joint`), the
report, the JSON document and the plot."""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

from .. import __version__
from ..fit import FitError, FitKind, fittable_models
from ..models import get as get_model
from ..units import to_g, to_kmh
from .fitting import NOT_CONVERGED
from .inputs import UsageError
from .measured import pulse_document
from .outputs import json_content, json_text, png, show, write_all

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..pair.joint import PairFit
    from ..signal import Pulse


def pair_fits_document(
    fits: dict[str, PairFit], pulses: Sequence[Pulse], *, title: str = ""
) -> dict[str, Any]:
    """The JSON document of joint fits: each model's :meth:`PairFit.as_dict` under ``fits`` and
    each vehicle's pulse document under ``vehicles``.

    Args:
        fits: the joint fits, by model.
        pulses: the two vehicles' pulses.
        title: the case's title.

    Returns:
        The document.
    """
    return {
        "jaxcrash_version": __version__,
        "title": title,
        "test": pulses[0].test_id,
        "vehicles": [pulse_document(pulse) for pulse in pulses],
        "fits": {name: result.as_dict() for name, result in fits.items()},
    }


def plot_pair_fits(fits: dict[str, PairFit], pulses: Sequence[Pulse], *, title: str = "") -> Figure:
    """Each vehicle's measured acceleration (vehicle 1's frame) and every model's fitted one.

    Args:
        fits: the joint fits, by model.
        pulses: the two vehicles' pulses.
        title: the figure's title.

    Returns:
        The figure.
    """
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8.5, 7.0), dpi=130, layout="constrained")
    panels = figure.subplots(2, 1, sharex=True)
    first = next(iter(fits.values()))
    for index, (axes, measured) in enumerate(zip(panels, (first.accel_1_mps2, first.accel_2_mps2))):
        axes.plot(first.time_s * 1e3, to_g(measured), color="0.55", linewidth=1.0, label="measured")
        for colour, (name, result) in enumerate(fits.items()):
            fitted = (result.fitted_1_mps2, result.fitted_2_mps2)[index]
            axes.plot(result.time_s * 1e3, to_g(fitted), color=f"C{colour}", linewidth=1.3, label=name)
        axes.set_ylabel(f"Vehicle {pulses[index].vehicle_number}, vehicle 1's frame [g]")
        axes.grid(True, color="0.88")
        axes.legend(fontsize=8)
    panels[1].set_xlabel("Time after first contact [ms]")
    figure.suptitle(title or f"Test {pulses[0].test_id}: joint fits of both vehicles", fontsize=9)
    return figure


def _shown(value: float, fmt: str, unit: str = "") -> str:
    return f"{value:{fmt}}{unit}" if math.isfinite(value) else "undefined"


def _summary(name: str, result: PairFit) -> str:
    dv_a, _ = result.pair["delta_v_a"]
    dv_b, _ = result.pair["delta_v_b"]
    crush, _ = result.pair["mutual_crush"]
    eps, _ = result.pair["restitution"]
    state = "converged" if result.converged else f"not converged: {result.element.reason}"
    return (
        f"{name}: ΔV {_shown(to_kmh(dv_a), '.2f')} / {_shown(to_kmh(dv_b), '.2f', ' km/h')}, "
        f"mutual crush {_shown(crush * 1e3, '.0f', ' mm')}, ε {_shown(eps, '.3f')}, "
        f"RMSE {result.rmse_g[0]:.3g} / {result.rmse_g[1]:.3g} g ({state})"
    )


def run_pair_fit(
    args: argparse.Namespace,
    test: Any,
    groups: Sequence[Sequence[Any]],
    models: Sequence[str],
    *,
    explicit_model: bool,
    cfc: int | None,
    fixed: dict[str, float],
    window: tuple[float, float] | None,
    json_output: Any,
    plot_output: Any,
    title: str,
    **settings: Any,
) -> int:
    """``jaxcrash fit`` on two vehicles' channels: conditions each vehicle's, fits each model's
    pair to both, reports.

    Args:
        args: the parsed command line.
        test: the test read.
        groups: each vehicle's traces, vehicle 1 first.
        models: the models asked for.
        explicit_model: whether the user named the model (one without a pair form is then an
            error, not skipped).
        cfc: the CFC filter class (None: none).
        fixed: parameters held fixed.
        window: the fit window (s) or None.
        json_output: the JSON output file or None.
        plot_output: the plot output file or None.
        title: the case's title.
        **settings: the other :func:`jaxcrash.fit` settings.

    Returns:
        The exit status: 0, or :data:`NOT_CONVERGED`.
    """
    from ..pair.joint import composite, fit_composite, pair_fittable
    from ..pair.measured import measure
    from ..signal import condition

    unpaired = [name for name in models if not pair_fittable(name)]
    if explicit_model and unpaired:
        raise UsageError(
            f"--model {unpaired[0]}: it has no two-vehicle form to fit to both vehicles' traces; choose one "
            f"of {', '.join(name for name in fittable_models() if pair_fittable(name))}"
        )
    if len(unpaired) == len(models):
        raise UsageError(
            f"{', '.join(models)}: no two-vehicle form to fit to both vehicles' traces; choose one of "
            f"{', '.join(name for name in fittable_models() if pair_fittable(name))}"
        )
    pulses = [condition(list(group), cfc=cfc) for group in groups]
    measured = measure(
        *pulses,
        heading_deg=args.heading_deg,
        impact_angle_deg=test.impact_angle_deg,
        header_closing_speed_mps=test.closing_speed_mps,
    )
    relative = composite(pulses[0], pulses[1], measured)

    def fit_one(name: str) -> PairFit:
        fields = get_model(name).Params._fields
        chosen = {key: value for key, value in fixed.items() if key in fields}
        return fit_composite(
            relative, measured, pulses[0], pulses[1], name, window=window, fixed=chosen, **settings
        )

    # As for one vehicle: the models compile in threads, one per core (XLA releases the lock).
    paired = [name for name in models if pair_fittable(name)]
    with ThreadPoolExecutor(max_workers=max(1, min(len(paired), os.cpu_count() or 1))) as pool:
        futures = {name: pool.submit(fit_one, name) for name in paired}
    fits: dict[str, PairFit] = {}
    refused = {name: "no two-vehicle form (jaxcrash.pair)" for name in unpaired}
    for name, future in futures.items():
        try:
            fits[name] = future.result()
        except FitError as error:
            if len(paired) == 1:
                raise
            refused[name] = str(error)
    if not fits:
        raise FitError("; ".join(f"{name}: {reason}" for name, reason in refused.items()), FitKind.SETUP)
    document = pair_fits_document(fits, pulses, title=title)
    if refused:
        document["not_fitted"] = refused
    if args.json:
        only = next(iter(fits))
        show(json_text({**document, **document["fits"][only]} if len(fits) == 1 else document))
    else:
        print(title or f"Test {pulses[0].test_id}, vehicles 1 and 2 fitted together")
        print(
            f"measured: ΔV {to_kmh(measured.delta_v_1_mps):.2f} / {to_kmh(measured.delta_v_2_mps):.2f} km/h, "
            f"mutual crush {_shown(measured.mutual_crush_m * 1e3, '.0f', ' mm')}, "
            f"ε {_shown(measured.restitution, '.3f')} "
            f"(vehicle 1's frame; vehicle 2's axis at {measured.heading_deg:g}°, {measured.heading_source})"
        )
        if len(fits) == 1:
            print(next(iter(fits.values())).report())
        else:
            for name, result in fits.items():
                print(_summary(name, result))
        for name, reason in refused.items():
            print(f"{name}: not fitted: {reason}")
    files = []
    if json_output is not None:
        files.append((json_output, lambda: json_content(document)))
    if plot_output is not None:
        files.append((plot_output, lambda: png(plot_pair_fits(fits, pulses, title=title))))
    write_all(files, sys.stderr if args.json else sys.stdout)
    failed = [f"{name}: {result.element.reason}" for name, result in fits.items() if not result.converged]
    if failed:
        print("jaxcrash: fit did not converge: " + "; ".join(failed), file=sys.stderr)
        return NOT_CONVERGED
    return 0
