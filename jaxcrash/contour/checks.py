"""Contour layer: the checks of the contour model's inputs, and its one error type.

Every refusal is a :class:`ContourError` (a :class:`jaxcrash.errors.JaxcrashError`): one line, and
a ``kind`` from :class:`ContourKind`, so a caller adds its own context by the kind, never by
reading the text. The checks come in two sorts:

(1) Structural checks: node counts (``MIN_NODES``, ``MAX_NODES``, A and B alike), array shapes,
    ``steps >= 1``, and the construction of a vehicle (a simple polygon, the CG inside it, the
    outline's node spacing, axles and wheels within the length). They need shapes or plain
    numbers only — static under ``jit`` and ``vmap`` — and stay eager Python at the entry point.
(2) Value checks: positive finite masses, inertias and stiffnesses, unloading ratios in (0, 1],
    finite nodes, dt > 0 and below the explicit stability bound, the travel of one step, contact
    friction >= 0, no overlap at t = 0, the tyres' loads, μ and braking shares. They are written
    once, as traced predicates (:func:`require`: a JAX ``checkify.check`` in debug mode, its
    message a format string of traced values), so the same code checks an eager run and every
    member of a vmapped sweep.

How the value checks are enforced: an entry point (``simulate``, ``simulate_barrier``,
``check_scenario``, ``validate``, ``validate_tyres``, ``tyres_at_axles``) given concrete values
runs its checks through :func:`enforce` (``checkify.checkify`` under ``jit``, compiled once per
shape) and raises the first failure as a ``ContourError``; given traced values (inside a
caller's ``jit``, ``vmap`` or ``grad``) it leaves the checks in the trace, where
:func:`checked` (one call) or :func:`checked_vmap` (a batch) functionalizes them: the latter
raises for the first failing member with the single run's message behind ``"sweep member i: "``
(``ContourError.member`` is i, ``ContourError.detail`` the single run's message). A trace that
nobody functionalizes runs unchecked: compiled code cannot raise a Python error.
"""

from __future__ import annotations

import enum
import functools
from collections.abc import Callable, Sequence
from typing import Any, cast

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import checkify

from ..compilation import quick_jit
from ..errors import JaxcrashError

__all__ = [
    "ContourError",
    "ContourKind",
    "checked",
    "checked_vmap",
    "concrete",
    "enforce",
    "raise_failure",
    "require",
    "require_each",
]


class ContourKind(enum.Enum):
    """What a :class:`ContourError` refuses."""

    NODE_COUNT = "node_count"  # too few or too many contour nodes, or A and B differ
    SHAPE = "shape"  # an array of the wrong shape
    POLYGON = "polygon"  # not a simple polygon, non-finite nodes, the CG outside
    VEHICLE = "vehicle"  # mass, inertia, stiffness, unloading, dimensions, classes, axles
    HEADER = "header"  # a test header's vehicle record is missing or inconsistent
    STEPS = "steps"  # fewer than one step
    SPEED = "speed"  # a barrier impact speed that is not positive
    TIME_STEP = "time_step"  # dt not positive, or above the explicit stability bound
    STEP_TRAVEL = "step_travel"  # a step long enough for contact to be missed
    FRICTION = "friction"  # contact friction below zero
    OVERLAP = "overlap"  # the bodies overlap at t = 0
    TYRES = "tyres"  # tyre positions, loads, μ, braking shares, slip speed, axle layout
    RECORDING = "recording"  # an output the run did not record


_KINDS = tuple(ContourKind)


class ContourError(JaxcrashError):
    """A vehicle or scenario the contour model refuses: one line, and a :class:`ContourKind`.

    Args:
        message: what is wrong (one line).
        kind: the class of failure.
        member: for a batch, the index of the first failing member (else None); the message
            then opens with ``"sweep member i: "``.
    """

    kind: ContourKind

    def __init__(self, message: str, kind: ContourKind, *, member: int | None = None):
        detail = " ".join(str(message).split())
        self.detail = detail
        self.member = member
        super().__init__(detail if member is None else f"sweep member {member}: {detail}", kind)


def concrete(*values: Any) -> bool:
    """Whether no leaf of ``values`` is a tracer, so that their values can be checked now.

    Args:
        values: pytrees.

    Returns:
        True when every leaf is a concrete value.
    """
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(values))


def require(ok: Any, kind: ContourKind, message: str, *values: Any, vehicle: Any = None) -> None:
    """A value check, traced or not: a failure if ``ok`` is false, enforced by :func:`enforce`.

    Args:
        ok: a scalar bool (a traced one under ``jit``/``vmap``).
        kind: the kind of the error a failure raises.
        message: one line, a ``str.format`` template of ``values`` (``{!r}``, ``{:.3g}``...).
        values: the numbers the message shows (arrays or Python numbers; traced is fine).
        vehicle: None, or the index (0 = A, 1 = B; traced is fine) of the vehicle at fault,
            shown as ``"vehicle A: "`` before the message.
    """
    names = {"kind": jnp.asarray(_KINDS.index(kind), jnp.int32)}
    if vehicle is not None:
        names["vehicle"] = jnp.asarray(vehicle, jnp.int32)
    checkify.check(
        jnp.asarray(ok, bool), message, *(jnp.asarray(value) for value in values), debug=True, **names
    )


def require_each(ok: Any, kind: ContourKind, message: str, *values: Any) -> None:
    """:func:`require` over the stacked (A, B) vehicle axis: ``ok`` and ``values`` have a
    leading axis of 2; a failure names the first vehicle at fault and shows its values.

    Args:
        ok: (2,) bools.
        kind: the kind of the error a failure raises.
        message: the one-vehicle message template.
        values: (2, ...) arrays, one row per vehicle.
    """
    bad = jnp.argmax(~jnp.asarray(ok))
    require(jnp.all(ok), kind, message, *(jnp.asarray(value)[bad] for value in values), vehicle=bad)


def _number(value: Any) -> int | float | bool:
    array = np.asarray(value)
    if array.dtype == bool:
        return bool(array)
    if np.issubdtype(array.dtype, np.integer):
        return int(array)
    # The shortest decimal that round-trips in the array's own dtype (0.0002, not 0.000199999994…).
    scalar = cast(np.floating, array[()])
    return float(np.format_float_positional(scalar, unique=True, trim="-"))


def _error(exception: Any, first_member: int = 0) -> ContourError:
    """The ContourError of a failed check (a checkify ``FailedCheckError``, or a batch's
    ``BatchedError``: its first failing member)."""
    member = None
    mapping = getattr(exception, "error_mapping", None)
    if mapping:
        index, exception = min(mapping.items())  # the first failing member (outermost axis first)
        member = first_member + int(index[0])
    names = {key: _number(value) for key, value in exception.kwargs.items()}
    kind = _KINDS[int(names.pop("kind"))]
    prefix = f"vehicle {'AB'[int(names.pop('vehicle'))]}: " if "vehicle" in names else ""
    text = exception.fmt_string.format(*(_number(value) for value in exception.args), **names)
    return ContourError(prefix + text, kind, member=member)


def raise_failure(error: checkify.Error, *, first_member: int = 0) -> None:
    """Raise the first failure an ``error`` holds (concrete) as a :class:`ContourError`.

    Args:
        error: a checkify ``Error`` from :func:`checked`'s or :func:`checked_vmap`'s machinery.
        first_member: the index of the batch's first member in a larger sweep (a chunk's start).
    """
    exception = error.get_exception()
    if exception is not None:
        raise _error(exception, first_member)


@functools.cache
def _functionalized(checks: Callable[..., None]) -> Callable[..., checkify.Error]:
    checked_fn = checkify.checkify(checks, errors=checkify.user_checks)
    # A few hundred cheap operations, run once per call: compiling them fast matters more.
    return quick_jit(lambda *args: checked_fn(*args)[0])


def enforce(checks: Callable[..., None], *args: Any) -> None:
    """Run the value checks ``checks(*args)`` (calls of :func:`require`): with concrete
    ``args`` outside any trace they are functionalized and compiled, and the first failure
    raises; traced, they stay in the caller's trace for :func:`checked` / :func:`checked_vmap`.

    Args:
        checks: a function of arrays that calls :func:`require`; cached by identity, so pass a
            module-level function.
        args: its arguments (pytrees of arrays).

    Raises:
        ContourError: the first check that fails.
    """
    if concrete(args):
        error = _functionalized(checks)(*args)
        if concrete(error):  # else: called while a caller traces, with constants
            raise_failure(error)
            return
    checks(*args)


def checked(fn: Callable[..., Any], *, quick_compile: bool = False) -> Callable[..., Any]:
    """``fn`` with the value checks in it enforced: the first failure raises.

    ``checked(jax.jit(f))(x)`` checks a jitted run; for a batch prefer :func:`checked_vmap`,
    which names the failing member (a ``jax.vmap`` inside ``fn`` reports one member, unnamed).

    Args:
        fn: a function of arrays that calls contour entry points (traced inside).
        quick_compile: compile quickly (``compilation.quick_jit``: for checks alone, not runs).

    Returns:
        A function with ``fn``'s signature and result.

    Raises:
        ContourError: (from the returned function) the first check that fails.
    """
    functionalized = (quick_jit if quick_compile else jax.jit)(
        checkify.checkify(fn, errors=checkify.user_checks)
    )

    def run(*args: Any) -> Any:
        error, out = functionalized(*args)
        raise_failure(error)
        return out

    return run


def checked_vmap(
    fn: Callable[..., Any], in_axes: int | Sequence[Any] | None = 0, *, quick_compile: bool = False
) -> Callable[..., Any]:
    """``jax.vmap(fn, in_axes)``, jitted, with the value checks of every member enforced: the
    first failing member raises its single run's message behind ``"sweep member i: "``.

    Args:
        fn: the function of one member.
        in_axes: as ``jax.vmap``'s.
        quick_compile: compile quickly (``compilation.quick_jit``: for checks alone, not runs).

    Returns:
        The batched function; its keyword ``first_member`` (default 0) numbers the batch's first
        member (a chunk of a longer sweep).

    Raises:
        ContourError: (from the returned function) the first failing member's first failure.
    """
    axes = in_axes if isinstance(in_axes, int) or in_axes is None else tuple(in_axes)
    batched = (quick_jit if quick_compile else jax.jit)(
        jax.vmap(checkify.checkify(fn, errors=checkify.user_checks), in_axes=axes)
    )

    def run(*args: Any, first_member: int = 0) -> Any:
        error, out = batched(*args)
        raise_failure(error, first_member=first_member)
        return out

    return run
