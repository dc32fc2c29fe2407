"""The objectives study of fits/README.md ("Objectives"): every fittable model fitted to test
10146 (curves 93 + 94, CFC 60) and to the demo's labelled synthetic pulse (a McHenry front, a
model jaxcrash does not fit, plus 1 g of noise, CFC 60) under each objective, with the fit's
acceleration RMSE and ISO/TS 18571 rating and the errors of its ΔV, X, t_X, C and ε against
the measured pulse's (the synthetic's: against the McHenry front's exact values).

Writes fits/objectives.json and prints the tables. Run from the repository root:
    python fits/objectives.py
"""

import json
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

from jaxcrash.app.fit_cases import DEMO_TEST, SYNTHETIC_CASE, synthetic_pulse  # noqa: E402
from jaxcrash.app.inputs import data_root  # noqa: E402
from jaxcrash.fit import OBJECTIVES, fit, fittable_models  # noqa: E402
from jaxcrash.io import read_test  # noqa: E402
from jaxcrash.models import mchenry  # noqa: E402
from jaxcrash.signal import condition  # noqa: E402

#: The quantities compared, with the error's form: relative (%) or absolute.
QUANTITIES = {
    "delta_v": "%",
    "dynamic_crush": "%",
    "t_dynamic_crush": "%",
    "residual_crush": "%",
    "restitution": "abs",
}


def cases():
    path, channels, cfc = DEMO_TEST
    test = read_test(data_root() / path)
    measured = condition([test.trace(c) for c in channels], cfc=cfc)
    yield "10146", measured, dict(measured.metrics)
    synthetic = synthetic_pulse()
    truth = mchenry.characteristics(
        SYNTHETIC_CASE.model_params()["mchenry"], v0=SYNTHETIC_CASE.speed_mps, mass=SYNTHETIC_CASE.mass_kg
    )
    yield "synthetic", synthetic, {key: float(value) for key, value in truth.items()}


def errors(derived, reference):
    found = {}
    for key, form in QUANTITIES.items():
        value, want = derived[key][0], reference.get(key, math.nan)
        if form == "%":
            found[key] = 100.0 * (value - want) / abs(want) if want else math.nan
        else:
            found[key] = value - want
    return found


def main() -> None:
    rows = []
    for case, pulse, reference in cases():
        for objective in OBJECTIVES:
            for model in fittable_models():
                result = fit(pulse, model, objective=objective)
                row = {
                    "case": case,
                    "objective": objective,
                    "model": model,
                    "converged": result.converged,
                    "rmse_g": result.rmse_g,
                    "iso18571": result.iso18571.overall if result.iso18571 is not None else None,
                    **{f"{key}_error": value for key, value in errors(result.derived, reference).items()},
                }
                rows.append(row)
                print(
                    f"{case:9s} {objective:10s} {model:10s} conv {str(result.converged):5s} "
                    f"RMSE {result.rmse_g:6.2f} g ISO {row['iso18571']:.3f}  "
                    + "  ".join(f"{k} {v:+7.1f}" for k, v in errors(result.derived, reference).items()),
                    flush=True,
                )
    (HERE / "objectives.json").write_text(json.dumps(rows, indent=1, allow_nan=True) + "\n")
    print(f"wrote {HERE / 'objectives.json'}", file=sys.stderr)


if __name__ == "__main__":
    main()
