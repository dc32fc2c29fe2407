"""Pair layer: any lumped model as a two-vehicle collision (§3.1–3.2's two-vehicle forms).

Two vehicles A and B meet front to front along one line. In the frame used here A moves along
+x at the closing speed V_R and B is at rest before contact; both x are zero at first contact
(translate for other frames: :func:`translated`). Action equals reaction, m_A ẍ_A = −F and
m_B ẍ_B = +F, so the relative motion α = x_A − x_B obeys m_c α̈ = −F with the effective mass
m_c = m_A m_B/(m_A + m_B) (3.17): it is the barrier model of the two fronts' combined element
(each model's ``pair_params``: springs in series for Campbell, McHenry and Kelvin (3.18, 3.80–3.85),
one pulse of the summed peaks for the pulse models, Macmillan's two-vehicle system (3.144–3.148)
of both vehicles' constants) met by m_c at V_R. Each vehicle follows by
the mass reduction factors g_A = m_B/(m_A + m_B), g_B = m_A/(m_A + m_B) (3.23):
ẍ_A = g_A·α̈ and ẍ_B = −g_B·α̈, so momentum holds exactly, m_A ΔV_A + m_B ΔV_B = 0.

Signs follow the barrier models: A decelerates (a_A ≤ 0, ΔV_A < 0), B is pushed (a_B ≥ 0,
ΔV_B > 0); ``mutual_crush`` is the largest α (the sum of both crushes), ``restitution`` the
pair's, −α̇(t_end)/V_R, NaN where the relative motion never stops (never negative).
Pure JAX: jit, vmap and grad work as for the barrier models.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ..compilation import quick_jit
from ..models import ModelError, ModelKind
from ..models import get as get_model
from ..models._protocol import Kinematics

__all__ = ["PAIR_UNITS", "Pair", "characteristics", "element", "reduction_factors", "response", "translated"]

#: Keys of :func:`characteristics` and their units (SI; signs in the module docstring).
PAIR_UNITS: dict[str, str] = {
    "closing_speed": "m/s",
    "delta_v_a": "m/s",
    "delta_v_b": "m/s",
    "common_velocity": "m/s",
    "t_common_velocity": "s",
    "mutual_crush": "m",
    "residual_mutual_crush": "m",
    "restitution": "1",
    "t_end": "s",
    "peak_accel_a": "m/s^2",
    "peak_accel_b": "m/s^2",
    "t_peak": "s",
    "dissipated_energy": "J",
}


class Pair(NamedTuple):
    """Each vehicle's (x, v, a), in one frame (module docstring)."""

    a: Kinematics
    b: Kinematics


class Element(NamedTuple):
    """The barrier element of the relative motion: its model (the pair's model, or the one it
    names as ``PAIR_ELEMENT``), its Params, the effective mass m_c and the mass reduction
    factors (g_A, g_B)."""

    model: Any
    params: Any
    mass: jax.Array
    reduction_a: jax.Array
    reduction_b: jax.Array


def element(
    model: str | ModuleType,
    params_a: Any,
    params_b: Any,
    *,
    mass_a: ArrayLike,
    mass_b: ArrayLike,
    closing_speed: ArrayLike,
) -> Element:
    """The relative motion's barrier element (3.17, 3.23 and the model's ``pair_params``).

    Args:
        model: a registry name or a model module with ``pair_params``.
        params_a: vehicle A's ``Params``.
        params_b: vehicle B's ``Params``.
        mass_a: vehicle A's mass (kg).
        mass_b: vehicle B's mass (kg).
        closing_speed: V_R (m/s), A's speed towards B at first contact.

    Returns:
        The :class:`Element`.

    Raises:
        ModelError: a model without a two-vehicle form (``ModelKind.NO_PAIR_FORM``), a missing
            mass (``ModelKind.MISSING_MASS``), a concrete mass or closing speed that is not
            positive and finite (``ModelKind.NO_SOLUTION``), or two vehicles' parameters that
            describe no collision (``ModelKind.INCONSISTENT_PAIR``).
    """
    module = get_model(model) if isinstance(model, str) else model
    pair_params = getattr(module, "pair_params", None)
    if pair_params is None:
        raise ModelError(
            f"the {module.NAME} model has no two-vehicle form in jaxcrash.pair", ModelKind.NO_PAIR_FORM
        )
    for label, mass in (("mass_a", mass_a), ("mass_b", mass_b)):
        if mass is None:
            raise ModelError(
                f"a {module.NAME} pair needs both vehicles' masses: pass {label}=... in kg",
                ModelKind.MISSING_MASS,
            )
    _require_positive({"mass_a": mass_a, "mass_b": mass_b, "closing_speed": closing_speed}, module.NAME)
    mass_a, mass_b = jnp.asarray(mass_a), jnp.asarray(mass_b)
    combined = pair_params(params_a, params_b, mass_a=mass_a, mass_b=mass_b, closing_speed=closing_speed)
    driven = getattr(module, "PAIR_ELEMENT", module)  # the model itself unless it names another
    return Element(driven, combined, *reduction_factors(mass_a, mass_b))


def reduction_factors(mass_a: Any, mass_b: Any) -> tuple[Any, Any, Any]:
    """The effective mass m_c = m_A m_B/(m_A + m_B) (3.17) and the mass reduction factors
    g_A = m_B/(m_A + m_B), g_B = m_A/(m_A + m_B) (3.23), for numbers or arrays.

    Args:
        mass_a: vehicle A's mass (kg).
        mass_b: vehicle B's mass (kg).

    Returns:
        (m_c, g_A, g_B).
    """
    total = mass_a + mass_b
    return mass_a * mass_b / total, mass_b / total, mass_a / total


def _require_positive(values: dict[str, ArrayLike], name: str) -> None:
    """Concrete masses and closing speed must be positive and finite (traced ones are the
    caller's: a non-positive one gives NaN or nonsense, as for the barrier models)."""
    for label, value in values.items():
        if isinstance(value, jax.core.Tracer):
            continue
        array = np.asarray(value, float)
        if not np.all(np.isfinite(array) & (array > 0)):
            raise ModelError(
                f"a {name} pair needs a positive, finite {label}; got {value!r}"
                + (" (the vehicles must close on each other)" if label == "closing_speed" else ""),
                ModelKind.NO_SOLUTION,
            )


def response(
    model: str | ModuleType,
    params_a: Any,
    params_b: Any,
    t: ArrayLike,
    *,
    mass_a: ArrayLike,
    mass_b: ArrayLike,
    closing_speed: ArrayLike,
) -> Pair:
    """Both vehicles' (x, v, a) at the times ``t``: x_A = V_R t + g_A(α − V_R t),
    x_B = −g_B(α − V_R t), and their derivatives (3.19–3.23), α from the element's barrier
    response at V_R with m_c.

    Args:
        model: a registry name or a model module.
        params_a: vehicle A's ``Params``.
        params_b: vehicle B's ``Params``.
        t: times (s), first contact at 0.
        mass_a: vehicle A's mass (kg).
        mass_b: vehicle B's mass (kg).
        closing_speed: V_R (m/s).

    Returns:
        The :class:`Pair` (A moving +x at V_R, B at rest, before contact).
    """
    pair = element(model, params_a, params_b, mass_a=mass_a, mass_b=mass_b, closing_speed=closing_speed)
    speed, t = jnp.asarray(closing_speed), jnp.asarray(t)
    alpha, alpha_rate, alpha_accel = _element_response(pair.params, t, speed, pair.mass, model=pair.model)
    approach, closing = alpha - speed * t, alpha_rate - speed  # the relative motion's change
    g_a, g_b = pair.reduction_a, pair.reduction_b
    return Pair(
        a=(speed * t + g_a * approach, speed + g_a * closing, g_a * alpha_accel),
        b=(-g_b * approach, -g_b * closing, -g_b * alpha_accel),
    )


def characteristics(
    model: str | ModuleType,
    params_a: Any,
    params_b: Any,
    *,
    mass_a: ArrayLike,
    mass_b: ArrayLike,
    closing_speed: ArrayLike,
) -> dict[str, jax.Array]:
    """The collision's quantities (:data:`PAIR_UNITS`): each vehicle's ΔV and peak, the common
    velocity m_A V_R/(m_A + m_B) and its time, the mutual dynamic and residual crush, the pair's
    restitution and the energy dissipated, ½ m_c V_R² (1 − ε²).

    Args:
        model: a registry name or a model module.
        params_a: vehicle A's ``Params``.
        params_b: vehicle B's ``Params``.
        mass_a: vehicle A's mass (kg).
        mass_b: vehicle B's mass (kg).
        closing_speed: V_R (m/s).

    Returns:
        One array per key of :data:`PAIR_UNITS`; where the relative motion never stops (a pulse
        too weak for V_R) the common-velocity time, the crushes, the restitution and the energy
        are NaN.
    """
    pair = element(model, params_a, params_b, mass_a=mass_a, mass_b=mass_b, closing_speed=closing_speed)
    speed = jnp.asarray(closing_speed)
    found = _element_characteristics(pair.params, speed, pair.mass, model=pair.model)
    restitution = jnp.asarray(found["restitution"])
    stops = jnp.isfinite(found["dynamic_crush"]) & (restitution >= 0.0)
    undefined = jnp.where(stops, 0.0, jnp.nan)
    g_a, g_b = pair.reduction_a, pair.reduction_b
    values = {
        "closing_speed": speed,
        "delta_v_a": g_a * found["delta_v"],
        "delta_v_b": -g_b * found["delta_v"],
        "common_velocity": g_b * speed,
        "t_common_velocity": found["t_dynamic_crush"] + undefined,
        "mutual_crush": found["dynamic_crush"] + undefined,
        "residual_mutual_crush": found["residual_crush"] + undefined,
        "restitution": restitution + undefined,
        "t_end": found["t_end"],
        "peak_accel_a": g_a * found["peak_accel"],
        "peak_accel_b": -g_b * found["peak_accel"],
        "t_peak": found["t_peak"],
        "dissipated_energy": 0.5 * pair.mass * speed**2 * (1.0 - restitution**2) + undefined,
    }
    dtype = jnp.result_type(*values.values())
    return {key: jnp.asarray(value, dtype) * jnp.ones_like(speed, dtype) for key, value in values.items()}


# The element's barrier response and characteristics, each one compiled program per model and
# shapes, compiled quickly (``compilation.quick_jit``: a pair is evaluated a few times per call);
# lambdas, so that they are not kept between processes (``program_cache``): a model module may
# come from outside jaxcrash, whose source the kept program's key does not cover.
_element_response = quick_jit(
    lambda params, t, speed, mass, *, model: model.response(params, t, v0=speed, mass=mass),
    static_argnames=("model",),
)
_element_characteristics = quick_jit(
    lambda params, speed, mass, *, model: model.characteristics(params, v0=speed, mass=mass),
    static_argnames=("model",),
)


def translated(pair: Pair, t: ArrayLike, velocity: ArrayLike) -> Pair:
    """The same collision seen from a frame moving at −``velocity`` along x (every x gains
    velocity·t, every v gains velocity; accelerations are unchanged).

    Args:
        pair: both vehicles' kinematics.
        t: their times (s).
        velocity: the velocity added to both vehicles (m/s); −m_A V_R/(m_A + m_B) puts the
            centre of mass at rest.

    Returns:
        The :class:`Pair` in the new frame.
    """
    t, velocity = jnp.asarray(t), jnp.asarray(velocity)
    return Pair(*((x + velocity * t, v + velocity, a) for x, v, a in pair))
