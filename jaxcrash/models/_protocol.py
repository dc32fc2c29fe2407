"""Model layer, the protocol every lumped or pulse model follows, and the pieces they share.

A model is a module with

- ``NAME``: its registry name; ``NEEDS_MASS``: whether ``mass`` is required;
- ``Params``: a NamedTuple (a JAX pytree) of physical parameters in SI units, and
  ``PARAM_UNITS``: the unit of each field;
- ``response(params, t, *, v0, mass=None) -> (x, v, a)``: crush, velocity and acceleration at
  the times ``t`` (s), before, during and after contact;
- ``characteristics(params, *, v0, mass=None) -> dict``: the pulse quantities of
  ``CHARACTERISTIC_UNITS``, closed forms where they exist;
- ``barrier_params(*, v0, mass, restitution) -> Params``: a representative rigid-barrier pulse
  of that impact (``jaxcrash compare`` and the sensitivity examples evaluate every model on it);
- to be fittable, ``BOUNDS`` (the (low, high) domain of each parameter) and
  ``initial_params(measured, *, v0, mass=None) -> Params`` (a physical start from a measured
  pulse's characteristics); optionally ``extra_quantities``/``EXTRA_UNITS``.

Sign convention (the one place it is defined; docs/ARCHITECTURE.md repeats it):
x is the crush, the vehicle's displacement into the barrier along its direction of travel, and
v = ẋ, a = ẍ are signed along that direction, so v(0) = v0 > 0 and a < 0 while the vehicle is
decelerated; ΔV = v(t_end) − v0 < 0 and ``peak_accel`` (the extreme acceleration) is negative.
Model parameters are positive magnitudes: a pulse of peak P decelerates as a = −P·shape(t/T).
Contact starts at t = 0; before it the vehicle approaches at v0 (x = v0·t < 0), after
``t_end`` it moves freely at its rebound velocity (a = 0).

Pure JAX, no I/O, dtype follows the inputs (see docs/ARCHITECTURE.md, "dtype").
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp

Array = jax.Array
Kinematics = tuple[Array, Array, Array]

#: Keys of ``characteristics`` and their units (SI throughout).
CHARACTERISTIC_UNITS: dict[str, str] = {
    "t_dynamic_crush": "s",
    "dynamic_crush": "m",
    "t_end": "s",
    "residual_crush": "m",
    "restitution": "1",
    "centroid_time": "s",
    "centroid_ratio": "1",
    "peak_accel": "m/s^2",
    "t_peak": "s",
    "delta_v": "m/s",
}


class Model(Protocol):
    """Static type of a model module (see the module docstring)."""

    NAME: str
    NEEDS_MASS: bool
    PARAM_UNITS: dict[str, str]
    Params: type[NamedTuple]

    def response(self, params: Any, t: Any, *, v0: Any, mass: Any = None) -> Kinematics: ...

    def characteristics(self, params: Any, *, v0: Any, mass: Any = None) -> dict[str, Array]: ...

    def barrier_params(self, *, v0: float, mass: float, restitution: float) -> Any: ...


class FittableModel(Model, Protocol):
    """A model the registry declares fittable: the protocol plus its fitting parts."""

    BOUNDS: dict[str, tuple[float, float]]

    def initial_params(self, measured: dict[str, Any], *, v0: Any, mass: Any = None) -> Any: ...


def require_mass(model_name: str, mass: Any) -> Array:
    """The mass as an array, or a clear error when a model that needs it did not get it."""
    if mass is None:
        raise ValueError(f"the {model_name} model needs the vehicle mass: pass mass=... in kg")
    return jnp.asarray(mass)


def extend_beyond_contact(contact: Callable[[Array], Kinematics], t: Array, t_end: Array) -> Kinematics:
    """Extends an in-contact solution on [0, t_end] to all times.

    ``contact(tc)`` gives (x, v, a) for 0 ≤ tc ≤ t_end. Before contact the vehicle approaches
    at v(0); after ``t_end`` it leaves at v(t_end) with a = 0. Evaluating the contact solution
    only at clipped times keeps every branch finite (for values and gradients).
    """
    t = jnp.asarray(t)
    clipped = jnp.clip(t, 0.0, t_end)
    x, v, a = contact(clipped)
    in_contact = (t >= 0.0) & (t <= t_end)
    return x + v * (t - clipped), v, jnp.where(in_contact, a, 0.0)


def assemble_characteristics(
    *,
    v0: Array,
    t_dynamic_crush: Array,
    dynamic_crush: Array,
    t_end: Array,
    residual_crush: Array,
    restitution: Array,
    peak_accel: Array,
    t_peak: Array,
) -> dict[str, Array]:
    """The characteristics dict; the quantities that follow from the others are computed here.

    Centroid time t_C = X/V (the time centroid of a(t) on [0, t_X]) and ΔV = −V(1 + ε).
    """
    centroid_time = dynamic_crush / v0
    values = {
        "t_dynamic_crush": t_dynamic_crush,
        "dynamic_crush": dynamic_crush,
        "t_end": t_end,
        "residual_crush": residual_crush,
        "restitution": restitution,
        "centroid_time": centroid_time,
        "centroid_ratio": centroid_time / t_dynamic_crush,
        "peak_accel": peak_accel,
        "t_peak": t_peak,
        "delta_v": -v0 * (1.0 + restitution),
    }
    dtype = jnp.result_type(*values.values())
    return {key: jnp.asarray(value, dtype) for key, value in values.items()}
