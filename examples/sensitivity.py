"""Parameter sensitivity of the demo case: d(characteristic)/d(parameter) by autodiff.

For every model of the demo barrier case (1500 kg, 56 km/h, ε = 0.15), prints the elasticities
(p/y)·∂y/∂p of the dynamic crush X, the peak deceleration and ΔV with respect to each model
parameter, computed with one ``jax.jacfwd`` per model. An elasticity of −0.5 means a 1 %
increase of the parameter lowers the quantity by 0.5 %.

    python examples/sensitivity.py
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

from jaxcrash.app.barrier_case import DemoCase  # noqa: E402
from jaxcrash.models import MODELS  # noqa: E402

QUANTITIES = ("dynamic_crush", "peak_accel", "delta_v")


def elasticities(model, params, *, v0, mass):
    """{parameter: {quantity: (p/y)·∂y/∂p}} at ``params``."""

    def quantities(p):
        ch = model.characteristics(p, v0=v0, mass=mass)
        return jnp.stack([ch[q] for q in QUANTITIES])

    values = quantities(params)
    jacobian = jax.jacfwd(quantities)(params)
    return {
        field: {q: float(jacobian[i][j] * params[i] / values[j]) for j, q in enumerate(QUANTITIES)}
        for i, field in enumerate(model.Params._fields)
    }


def main():
    case = DemoCase()
    print(f"{'model':<11}{'parameter':<10}" + "".join(f"{q:>15}" for q in QUANTITIES))
    for name, params in case.model_params().items():
        table = elasticities(MODELS[name], params, v0=case.speed_mps, mass=case.mass_kg)
        for field, row in table.items():
            print(f"{name:<11}{field:<10}" + "".join(f"{row[q]:15.3f}" for q in QUANTITIES))


if __name__ == "__main__":
    main()
