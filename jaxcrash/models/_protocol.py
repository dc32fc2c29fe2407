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
  pulse's characteristics, traced-safe);
- optionally ``extra_quantities(params, *, v0, mass=None) -> dict`` and ``EXTRA_UNITS``: more
  derived quantities the fitter reports with their errors (Kelvin ζ and f, Macmillan β0, K, K_r);
- optionally ``penalty(params, *, v0, mass=None) -> Array``: residuals (g) the fitter adds to
  the pulse's, a prior on the parameters (forcecrush's smoothness);
- optionally ``LIMITATIONS``: quantity → what the model's form cannot follow there, which a
  fit's report gives where that quantity is its largest discrepancy from the measured pulse;
- optionally ``response_on_grid(params, n, dt, *, v0, mass=None, t=None) -> (x, v, a)``:
  ``response`` at t_k = k·dt, k < n, or at sample times ``t`` in steps of dt, computed faster
  where the model's form allows it (Kelvin's and Campbell's motions are linear: products of
  transition matrices, :func:`linear_grid_states`); callers use :func:`sampled_response`, which
  falls back to ``response``.

:class:`Model`, :class:`FittableModel` and :class:`ModelWithExtras` are those parts as static
types; ``jaxcrash.models.register`` checks them at run time and ``tests/test_model_contract.py``
checks what every registered model computes.

Value checks: a model that needs the mass and gets none raises :class:`ModelError`
(``ModelKind.MISSING_MASS``) from :func:`require_mass`; ``mass is None`` is a Python fact, so
the check runs the same under ``jit`` and ``vmap``. Checks of parameter values that need
concrete numbers (``kelvin.identify``, ``kelvin.params_from_restitution``) run in Python at that
one entry point, before anything is traced, and have traced twins that return NaN.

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

import math
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from ._errors import ModelError, ModelKind

Array = jax.Array
#: Crush x (m), velocity v (m/s) and acceleration a (m/s²), each shaped like the times.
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
    """Static type of a model module (see the module docstring for the contract).

    Attributes:
        NAME: the registry name.
        NEEDS_MASS: whether ``response``/``characteristics`` need ``mass`` (kg).
        Params: the NamedTuple class of the physical parameters (SI), a JAX pytree.
        PARAM_UNITS: the unit of each ``Params`` field.
    """

    NAME: str
    NEEDS_MASS: bool
    PARAM_UNITS: dict[str, str]
    Params: type[NamedTuple]

    def response(
        self, params: Any, t: ArrayLike, *, v0: ArrayLike, mass: ArrayLike | None = None
    ) -> Kinematics:
        """Crush, velocity and acceleration at the times ``t`` (s), before, during and after contact.

        Args:
            params: the model's ``Params``.
            t: times (s); contact starts at t = 0.
            v0: impact speed (m/s, > 0).
            mass: vehicle mass (kg), required when ``NEEDS_MASS``.

        Returns:
            (x, v, a), each shaped like ``t`` (broadcast with the parameters), v(0) = v0.
        """
        ...

    def characteristics(
        self, params: Any, *, v0: ArrayLike, mass: ArrayLike | None = None
    ) -> dict[str, Array]:
        """The pulse quantities of ``CHARACTERISTIC_UNITS``, closed forms where they exist.

        Args:
            params: the model's ``Params``.
            v0: impact speed (m/s, > 0).
            mass: vehicle mass (kg), required when ``NEEDS_MASS``.

        Returns:
            One array per key of ``CHARACTERISTIC_UNITS``, with ΔV = −v0(1 + ε).
        """
        ...

    def barrier_params(self, *, v0: float, mass: float, restitution: float) -> tuple[Any, ...]:
        """A representative rigid-barrier pulse of this impact (``jaxcrash compare``).

        Args:
            v0: impact speed (m/s).
            mass: vehicle mass (kg).
            restitution: the restitution ε the pulse should have (a plastic model ignores it).

        Returns:
            The model's ``Params``.
        """
        ...


class FittableModel(Model, Protocol):
    """A model the registry declares fittable: the protocol plus its fitting parts.

    Attributes:
        BOUNDS: the (low, high) domain of each ``Params`` field; the fitter reparametrises onto it.
    """

    BOUNDS: dict[str, tuple[float, float]]

    def initial_params(
        self, measured: Mapping[str, ArrayLike], *, v0: ArrayLike, mass: ArrayLike | None = None
    ) -> tuple[Any, ...]:
        """A physical start for fitting, traced-safe.

        Args:
            measured: a measured pulse's quantities (the keys of ``CHARACTERISTIC_UNITS``).
            v0: impact speed (m/s).
            mass: vehicle mass (kg), required when ``NEEDS_MASS``.

        Returns:
            The model's ``Params``.
        """
        ...


class ModelWithExtras(Model, Protocol):
    """A model that reports more derived quantities (the optional part of the protocol).

    Attributes:
        EXTRA_UNITS: the unit of each key of ``extra_quantities``.
    """

    EXTRA_UNITS: dict[str, str]

    def extra_quantities(
        self, params: Any, *, v0: ArrayLike, mass: ArrayLike | None = None
    ) -> dict[str, Array]:
        """Derived quantities of the parameters (the keys of ``EXTRA_UNITS``).

        Args:
            params: the model's ``Params``.
            v0: impact speed (m/s).
            mass: vehicle mass (kg).

        Returns:
            One array per key of ``EXTRA_UNITS``.
        """
        ...


def require_mass(model_name: str, mass: ArrayLike | None) -> Array:
    """The mass as an array, or a clear error when a model that needs it did not get it.

    Args:
        model_name: the model's ``NAME``, for the message.
        mass: the vehicle mass (kg) or None.

    Returns:
        ``mass`` as a JAX array.

    Raises:
        ModelError: ``mass`` is None (``ModelKind.MISSING_MASS``).
    """
    if mass is None:
        raise ModelError(
            f"the {model_name} model needs the vehicle mass: pass mass=... in kg", ModelKind.MISSING_MASS
        )
    return jnp.asarray(mass)


def sampled_response(
    model: Model,
    params: Any,
    n: int,
    dt: ArrayLike,
    *,
    v0: ArrayLike,
    mass: ArrayLike | None = None,
    t: ArrayLike | None = None,
) -> Kinematics:
    """``model.response`` at n samples Δt apart: at t_k = k·dt, or at the times ``t`` (steps
    of ``dt`` to rounding): the model's ``response_on_grid`` where it has one (the same values
    to rounding), else ``response`` at those times.

    Args:
        model: the model.
        params: its ``Params``.
        n: the number of samples (static).
        dt: the sample step (s).
        v0: impact speed (m/s).
        mass: vehicle mass (kg), where the model needs it.
        t: the samples' times (s), t_0 + k·dt to rounding (None: k·dt).

    Returns:
        (x, v, a), each of shape (n,).
    """
    on_grid = getattr(model, "response_on_grid", None)
    if on_grid is not None:
        return on_grid(params, n, dt, v0=v0, mass=mass, t=t)
    return model.response(params, jnp.arange(n) * dt if t is None else t, v0=v0, mass=mass)


def linear_grid_states(
    modes: Callable[[Array], Array],
    generator: Array,
    start: Array,
    n: int,
    dt: ArrayLike,
    t_end: Array,
    t: ArrayLike | None = None,
) -> tuple[Array, Array, Array]:
    """(x, v, contact mask) at n samples Δt apart of a linear two-state motion in contact from
    0 until ``t_end``, approaching at w(0) before and moving freely after.

    In contact the state w = (x, v) advances by its transition matrix, which for two states is
    Φ(τ) = g₁(τ)·I + g₂(τ)·M (Cayley–Hamilton): the motion's two modes g and a constant M. The
    contact samples lie at τ_j = τ₀ + j·Δt from the first sample at or after 0, τ₀. With
    j = b·B + i and B ≈ √n, every one is w(τ_j) = Φ(bBΔt)·w(τ₀ + iΔt), w(τ) = Φ(τ)·w(0): the
    modes at about 2√n times instead of n, and a few multiplications per sample (no
    transcendental per sample). Φ(bBΔt) and w(τ₀ + iΔt) = Σ_m g_m·Mᵐ·w(0) are contractions of
    the modes; XLA computes a contraction's output once, where a plain product would be fused
    into every sample's computation and recompute the modes there. t_end rides in the first
    contraction (modes (t_end, 0) give t_end·I), so the contact mask does not recompute it per
    sample either. A record's samples before 0 shift the contact samples into place (one slice);
    the samples' own times decide which are in contact, as ``response`` decides.

    Args:
        modes: τ (m,) → g(τ), shape (2, m).
        generator: M (2, 2).
        start: w(0) = (x, v) at the start of contact (2,).
        n: the number of samples (static).
        dt: the sample step (s).
        t_end: the end of contact (s).
        t: the samples' times (s), t_0 + k·dt to rounding (None: k·dt, from contact on).

    Returns:
        (x, v, in_contact) at the n samples: x and v continued at w(0) before contact and at
        v(t_end) after it, and the contact mask (the caller gives a there).
    """
    block = 1 << math.isqrt(max(n - 1, 0)).bit_length()  # a power of two (<= n): shifts index a block
    blocks = -(-n // block)
    dt = jnp.asarray(dt)
    tau = jnp.arange(n) * dt  # the contact samples' times
    if t is None:
        t, before = tau, None
    else:
        t = jnp.asarray(t, tau.dtype)
        before = jnp.sum(t < 0.0)  # the samples before contact
        tau = t[jnp.minimum(before, n - 1)] + tau
    # Times past t_end are clipped there: their samples are replaced below, and the clip
    # keeps a strongly damped motion's growing modes finite.
    starts = jnp.minimum(jnp.arange(blocks) * (block * dt), t_end)
    offsets = jnp.minimum(tau[:block], t_end)
    g = modes(jnp.concatenate([starts, offsets, t_end[None]]))
    carry = jnp.stack([t_end, jnp.zeros_like(t_end)])[:, None]
    basis = jnp.stack([jnp.eye(2, dtype=g.dtype), generator])
    phi = jnp.einsum("mt,mrs->trs", jnp.concatenate([g[:, :blocks], carry], axis=1), basis)
    phi_start, t_end = phi[:-1], phi[-1, 0, 0]
    # w(τ₀ + iΔt) and w(t_end) = Σ_m g_m·Mᵐ·w(0), likewise computed once.
    w = jnp.einsum("mt,mr->tr", g[:, blocks:], jnp.stack([start, generator @ start]))
    # The products written out: a (2, 2) matmul per point would be a batched dot, far slower.
    x, v = (
        (phi_start[:, r, 0, None] * w[:-1, 0] + phi_start[:, r, 1, None] * w[:-1, 1]).reshape(-1)[:n]
        for r in (0, 1)
    )
    if before is not None:  # sample k is contact sample k − before
        x, v = (
            jax.lax.dynamic_slice(jnp.concatenate([jnp.zeros_like(series), series]), (n - before,), (n,))
            for series in (x, v)
        )
    x_end, v_end = w[-1]
    in_contact = (t >= 0.0) & (t <= t_end)
    approaching = t < 0.0
    x_free = jnp.where(approaching, start[0] + start[1] * t, x_end + v_end * (t - t_end))
    return (
        jnp.where(in_contact, x, x_free),
        jnp.where(in_contact, v, jnp.where(approaching, start[1], v_end)),
        in_contact,
    )


def extend_beyond_contact(
    contact: Callable[[Array], Kinematics], t: ArrayLike, t_end: ArrayLike
) -> Kinematics:
    """Extends an in-contact solution on [0, t_end] to all times.

    Before contact the vehicle approaches at v(0); after ``t_end`` it leaves at v(t_end) with
    a = 0. Evaluating the contact solution only at clipped times keeps every branch finite (for
    values and gradients).

    Args:
        contact: ``contact(tc)`` gives (x, v, a) for 0 ≤ tc ≤ t_end.
        t: times (s).
        t_end: end of contact (s).

    Returns:
        (x, v, a) at ``t``.
    """
    t = jnp.asarray(t)
    clipped = jnp.clip(t, 0.0, t_end)
    x, v, a = contact(clipped)
    in_contact = (t >= 0.0) & (t <= t_end)
    return x + v * (t - clipped), v, jnp.where(in_contact, a, 0.0)


def assemble_characteristics(
    *,
    v0: ArrayLike,
    t_dynamic_crush: ArrayLike,
    dynamic_crush: ArrayLike,
    t_end: ArrayLike,
    residual_crush: ArrayLike,
    restitution: ArrayLike,
    peak_accel: ArrayLike,
    t_peak: ArrayLike,
) -> dict[str, Array]:
    """The characteristics dict; the quantities that follow from the others are computed here.

    Centroid time t_C = X/V (the time centroid of a(t) on [0, t_X], 3.71) and
    ΔV = −V(1 + ε) (3.76).

    Args:
        v0: impact speed V (m/s).
        t_dynamic_crush: t_X (s).
        dynamic_crush: X (m).
        t_end: end of contact (s).
        residual_crush: C (m).
        restitution: ε.
        peak_accel: the extreme (negative) acceleration (m/s²).
        t_peak: its time (s).

    Returns:
        One array per key of ``CHARACTERISTIC_UNITS``, all of one dtype.
    """
    v0, crush, t_x, eps = (jnp.asarray(value) for value in (v0, dynamic_crush, t_dynamic_crush, restitution))
    centroid_time = crush / v0
    values = {
        "t_dynamic_crush": t_x,
        "dynamic_crush": crush,
        "t_end": t_end,
        "residual_crush": residual_crush,
        "restitution": eps,
        "centroid_time": centroid_time,
        "centroid_ratio": centroid_time / t_x,
        "peak_accel": peak_accel,
        "t_peak": t_peak,
        "delta_v": -v0 * (1.0 + eps),
    }
    dtype = jnp.result_type(*values.values())
    return {key: jnp.asarray(value, dtype) for key, value in values.items()}
