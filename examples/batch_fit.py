"""Equivalent pulses of a family of crashes: fit_batch on thousands of synthetic tests.

Generates N Macmillan pulses (1500 kg at 56 km/h, shape exponent β from 1 to 3, duration 70 to
110 ms, restitution 0.1 to 0.25) with 1 g of white noise, then fits the triangular pulse to all
of them in one ``jaxcrash.fit_batch`` call. Prints how the equivalent triangle's peak time
k_peak follows Macmillan's peak time T/(β + 1) (3.143), with the fitted standard errors, and
the time per fit.

    python examples/batch_fit.py [--traces 2000]
"""

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxcrash  # noqa: E402
from jaxcrash.models import macmillan  # noqa: E402
from jaxcrash.units import STANDARD_GRAVITY, from_kmh  # noqa: E402

MASS, SPEED = 1500.0, from_kmh(56.0)


def synthetic_family(n, seed=0):
    """(t, accel (n × M), the Macmillan Params of each trace)."""
    rng = np.random.default_rng(seed)
    t = np.arange(-0.01, 0.2, 1e-4)
    params = macmillan.Params(
        beta=rng.uniform(1.0, 3.0, n), T=rng.uniform(0.07, 0.11, n), eps=rng.uniform(0.1, 0.25, n)
    )
    _, _, a = jax.vmap(lambda p: macmillan.response(p, jnp.asarray(t), v0=SPEED))(
        macmillan.Params(*(jnp.asarray(x) for x in params))
    )
    return t, np.asarray(a) + rng.normal(scale=STANDARD_GRAVITY, size=(n, t.size)), params


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--traces", type=int, default=2000)
    args = parser.parse_args()
    t, accel, truth = synthetic_family(args.traces)
    start = time.perf_counter()
    fits = jaxcrash.fit_batch(t, accel, v0=SPEED, mass=MASS, model="triangular")
    elapsed = time.perf_counter() - start
    peak_fraction = 1.0 / (truth.beta + 1.0)  # Macmillan's t_peak/T
    slope, intercept = np.polyfit(peak_fraction, fits.params["k_peak"], 1)
    print(
        f"{args.traces} Macmillan pulses, triangle fits: {fits.converged.mean():.1%} converged, "
        f"{1e3 * elapsed / args.traces:.2f} ms per fit (compilation included)"
    )
    print(
        f"  triangle k_peak = {slope:.3f} · 1/(β + 1) {intercept:+.3f}   (median σ of k_peak "
        f"{np.median(fits.stderr['k_peak']):.4f})"
    )
    print(
        f"  fitted triangle T / Macmillan T: median {np.median(fits.params['T'] / truth.T):.3f}; "
        f"RMSE median {np.median(fits.rmse_g):.2f} g"
    )
    return fits, truth


if __name__ == "__main__":
    main()
