"""Fitting layer, solvers: minimise a residual vector's sum of squares (Levenberg–Marquardt) or
a scalar loss (optax Adam and L-BFGS), as pure JAX functions of a residual function and a
start. Solvers are small objects (:class:`LevenbergMarquardt`; :class:`Optax` around any
optax transformation; the names "lm", "lbfgs", "adam" stand for instances) whose tolerances
and step limits are traced arguments. Every solver returns a :class:`SolverOutput` of plain
arrays, so a solver jits and vmaps over a batch of problems as it stands (the batch runs
until its slowest member stops; members that have stopped are held fixed). :class:`Status`
names the stop reasons.

Why a Levenberg–Marquardt of our own: the problems here are small (1–3 parameters, thousands
of residuals) and run in batches of thousands; a dense LM step is a 3×3 solve, the Jacobian
comes from ``jax.jacfwd`` in one pass with the residuals, and the whole loop is one
``lax.while_loop``. ``benchmarks/fit.py`` measures it against optimistix's LevenbergMarquardt
under ``vmap`` and against a SciPy loop.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING, Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from . import small_linalg

if TYPE_CHECKING:  # optax loads with the first Optax solver: "lm" fits never pay its import
    import optax  # type: ignore[import-untyped]

Array = jax.Array
ResidualFunction = Callable[[Array], Array]


class Status(IntEnum):
    """Why a fit stopped (``SolverOutput.reason``, ``FitResult.reason``): positive values are
    convergence, 0 is still running. The solvers set 1 to −2; the fitter sets −3 to −5 for a
    measured pulse it does not fit and −6 to −12 for a solver's optimum that is no physical
    result (``problem.summarise``). Each member carries its one-line ``message``
    (``Status.SMALL_STEP.message``, ``Status(-3).message``)."""

    message: str

    def __new__(cls, code: int, message: str = ""):
        member = int.__new__(cls, code)
        member._value_ = code
        member.message = message
        return member

    @property
    def converged(self) -> bool:
        """Whether this is a convergence (a positive code)."""
        return self.value > 0

    PREDICTED_DECREASE = 1, "predicted decrease below gtol"
    SMALL_GRADIENT = 4, "gradient below sqrt(gtol) x cost"
    SMALL_DECREASE = 2, "relative cost reduction below ftol"
    SMALL_STEP = 3, "step below xtol"
    RUNNING = 0, "running"
    MAX_STEPS = -1, "maximum number of steps reached"
    NONFINITE_RESIDUALS = -2, "non-finite residuals or Jacobian"
    NO_DECELERATION = (
        -3,
        "the measured pulse never decelerates the vehicle (check the channel's sign and axis)",
    )
    INCONSISTENT_PULSE = -4, "the measured pulse is inconsistent with the impact speed (ε > 1 or |ΔV| > 2·v0)"
    EMPTY_WINDOW = -5, "the fit window holds no part of the measured pulse"
    NONFINITE_PARAMS = -6, "fitted parameters not finite"
    NONFINITE_ERRORS = -7, "standard errors not finite: the parameters are not identifiable from the window"
    INFINITE_CHARACTERISTICS = -8, "fitted characteristics infinite"
    BAD_RESTITUTION = -9, "fitted restitution outside [0, 1]"
    NEGATIVE_CRUSH = -10, "fitted residual crush negative"
    EXCESS_DELTA_V = -11, "fitted |ΔV| beyond 2·v0"
    BEYOND_RECORD = -12, "fitted t_X or t_end far beyond the record"


#: ``Status`` as code → message, for reading the integer codes of a ``BatchFitResult``.
REASONS = {int(status): status.message for status in Status}


class Tolerances(NamedTuple):
    """Convergence tolerances, all scale-free (the unknowns are the fitter's log-scaled or
    logit parameters, so a step in z is a relative change of the parameter):

    - ``ftol``: an accepted step decreased the cost by less than ftol × cost;
    - ``xtol``: an accepted step changed no parameter by more than xtol (relative);
    - ``gtol``: the Gauss–Newton model predicts a further decrease (the Newton decrement
      ½·gᵀ(JᵀJ)⁻¹g, g = Jᵀr) below gtol × cost — the quadratic model says this is the minimum,
      so no step needs to be tried.

    The defaults match SciPy's ``least_squares`` (1e-8) for ftol and gtol; xtol = 1e-6 (a
    millionth of each parameter) keeps piecewise-smooth costs, such as a pulse whose end moves
    across samples, from taking many tiny steps for digits no standard error resolves. The
    fields may be numbers or (traced) arrays."""

    ftol: float = 1e-8
    xtol: float = 1e-6
    gtol: float = 1e-8


#: The default tolerances (one shared instance: a NamedTuple of numbers, immutable).
DEFAULT_TOLERANCES = Tolerances()


class SolverOutput(NamedTuple):
    """What a solver returns: the unknowns, the cost ½Σr² there, the steps taken, the stop
    reason (a :class:`Status` code), whether it converged, and JᵀJ at the optimum when the solver
    has it (Levenberg–Marquardt; None from the optax solvers), and the Jacobian of the
    residuals there when the solver carried it (a single Levenberg–Marquardt fit)."""

    z: Array
    cost: Array
    steps: Array
    reason: Array
    converged: Array
    normal_matrix: Array | None = None
    jacobian: Array | None = None


def _cost(r: Array) -> Array:
    return 0.5 * jnp.sum(r * r)


class LMState(NamedTuple):
    """Levenberg–Marquardt state between steps: unknowns, JᵀJ, Jᵀr, cost, damping λ and its
    growth factor ν, steps taken and stop reason (0 while running); unfused, the Jacobian at
    the accepted unknowns too (for the uncertainties, so they need no second Jacobian pass)."""

    z: Array
    a: Array
    g: Array
    cost: Array
    lam: Array
    nu: Array
    steps: Array
    reason: Array
    jacobian: Array | None = None


def _normal_equations(residuals: ResidualFunction, z: Array, fused: bool):
    """(JᵀJ, Jᵀr, ½rᵀr, J) at z.

    ``fused``: the products as sums of elementwise products (p is small and static), which XLA
    fuses with the residual evaluation in one pass over the samples, the faster form under
    ``vmap`` over a chunk of traces. For one problem a matrix product is faster, so single fits
    use it (``benchmarks/fit.py`` measures both)."""
    jacobian, r = jax.jacfwd(lambda z: (residuals(z),) * 2, has_aux=True)(z)
    if not fused:
        return jacobian.T @ jacobian, jacobian.T @ r, _cost(r), jacobian
    p = z.shape[0]
    columns = [jacobian[:, i] for i in range(p)]
    upper = {(i, j): jnp.sum(columns[i] * columns[j]) for i in range(p) for j in range(i, p)}
    a = jnp.stack([jnp.stack([upper[min(i, j), max(i, j)] for j in range(p)]) for i in range(p)])
    g = jnp.stack([jnp.sum(column * r) for column in columns])
    return a, g, _cost(r), None


def _scaled(a: Array, g: Array):
    """Marquardt's scaling: Â = S⁻¹AS⁻¹ (unit diagonal), ĝ = S⁻¹g with S = √diag(A). A
    parameter whose column has vanished (diag below 1e-20 of the largest, e.g. one driven onto
    a bound, where dp/dz → 0) is frozen: its row and column become the identity, its ĝ zero."""
    d = jnp.diag(a)
    live = d > 1e-20 * jnp.max(d)
    scale = jnp.where(live, jnp.sqrt(jnp.where(live, d, 1.0)), 1.0)
    both = live[:, None] & live[None, :]
    a_hat = jnp.where(both, a / jnp.outer(scale, scale), jnp.eye(a.shape[0], dtype=a.dtype))
    return a_hat, jnp.where(live, g / scale, 0.0), scale, live


def _newton_decrement(a: Array, g: Array) -> Array:
    """½·gᵀA⁻¹g: the decrease a full Gauss–Newton step would make, by the quadratic model
    (in Marquardt's scaling, frozen parameters left out, a relative 1e-12 ridge)."""
    a_hat, g_hat, _, _ = _scaled(a, g)
    return 0.5 * g_hat @ small_linalg.solve(a_hat + 1e-12 * jnp.eye(a.shape[0], dtype=a.dtype), g_hat)


def lm_init(z0: Array) -> LMState:
    """The state before the first Levenberg–Marquardt evaluation: ``steps`` is −1, which tells
    :func:`lm_run` to evaluate the residuals and Jacobian at ``z0`` as its first iteration (so
    the compiled loop holds the one evaluation of the model, not a second copy before it).

    Args:
        z0: The start.

    Returns:
        The pending state at ``z0``: steps −1, reason ``RUNNING``.
    """
    z0 = jnp.asarray(z0)
    p = z0.shape[0]
    return LMState(
        z=z0,
        a=jnp.eye(p, dtype=z0.dtype),
        g=jnp.zeros(p, z0.dtype),
        cost=jnp.asarray(jnp.inf, z0.dtype),
        # λ multiplies diag(JᵀJ) (Marquardt scaling), so it is dimensionless: start at 1e-3.
        lam=jnp.asarray(1e-3, z0.dtype),
        nu=jnp.asarray(2.0, z0.dtype),
        steps=jnp.asarray(-1, jnp.int32),
        reason=jnp.asarray(Status.RUNNING, jnp.int32),
    )


def lm_run(
    residuals: ResidualFunction,
    state: LMState,
    *,
    until: Array,
    max_steps: Array | int = 100,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    fused: bool = False,
) -> LMState:
    """Levenberg–Marquardt steps from ``state`` until it stops or has taken ``until`` steps in
    all (so a batch can be advanced a few steps at a time and its finished members set aside).

    Each step solves (JᵀJ + λ·diag(JᵀJ)) δ = −Jᵀr, accepts it when the gain ratio
    ρ = (actual decrease)/(predicted decrease) is positive, and updates λ by
    λ·max(1/3, 1 − (2ρ − 1)³) on acceptance, λ·ν (ν doubling) on rejection
    (Madsen, Nielsen & Tingleff, *Methods for non-linear least squares problems*, 2004, §3.2).
    Fused (a batch), the loop carries only JᵀJ (p × p), Jᵀr (p) and the cost, never the
    residual vector or the Jacobian: each step evaluates both at the candidate in one
    forward-mode pass and reduces them at once, so a batch of long records costs memory traffic
    of the parameters only. Unfused (one fit), it keeps the Jacobian at the accepted unknowns,
    which the uncertainties then use instead of compiling a second Jacobian pass.

    Args:
        residuals: The residual function of the unknowns.
        state: The state to start from (:func:`lm_init`, pending, or an earlier run).
        until: The total number of steps at which to pause.
        max_steps: The step limit (reaching it stops with ``MAX_STEPS``).
        tolerances: The stopping tolerances.
        fused: Form JᵀJ and Jᵀr as sums of elementwise products (for batches).

    Returns:
        The state after the steps taken (``reason`` 0 when paused at ``until``).
    """
    tiny = jnp.finfo(state.z.dtype).tiny
    # Below a few ulps of the cost, changes are rounding (float32 reaches this well before
    # the default tolerances): a step that changes the cost by less has converged.
    floor = 4.0 * float(jnp.finfo(state.z.dtype).eps)
    ftol, gtol = jnp.maximum(tolerances.ftol, floor), jnp.maximum(tolerances.gtol, floor)

    def running(state):
        return (state.reason == 0) & (state.steps < until)

    def step(state):
        z, a, g, cost, lam, nu = state.z, state.a, state.g, state.cost, state.lam, state.nu
        # The pending start (steps −1) is evaluated where it is: no step, always taken.
        first = state.steps < 0
        # (JᵀJ + λ·diag(JᵀJ)) δ = −Jᵀr, solved in the scaled variables.
        a_hat, g_hat, scale, live = _scaled(a, g)
        step_hat = small_linalg.solve(a_hat + lam * jnp.eye(a.shape[0], dtype=a.dtype), -g_hat)
        delta = jnp.where(live & ~first, step_hat / scale, 0.0)
        a_new, g_new, cost_new, jacobian_new = _normal_equations(residuals, z + delta, fused)
        finite = jnp.isfinite(cost_new) & jnp.all(jnp.isfinite(a_new)) & jnp.all(jnp.isfinite(g_new))
        predicted = -(g @ delta) - 0.5 * delta @ (a @ delta)
        rho = (cost - cost_new) / jnp.maximum(predicted, tiny)
        accept = finite & ((rho > 0) | first)

        lam_next = jnp.where(
            first,
            lam,
            jnp.where(accept, lam * jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), lam * nu),
        )
        nu_next = jnp.where(first, nu, jnp.where(accept, 2.0, 2.0 * nu))
        steps = state.steps + 1
        cost_next = jnp.where(accept, cost_new, cost)
        g_next = jnp.where(accept, g_new, g)
        a_next = jnp.where(accept, a_new, a)

        # z is relative by construction (log-scaled or logit parameters, 0 at the start), so
        # the step test is absolute: no parameter moved by more than xtol relative.
        small_step = accept & ~first & (jnp.max(jnp.abs(delta)) <= tolerances.xtol)
        small_decrease = ~first & (
            (accept & ((cost - cost_new) <= ftol * cost)) | (jnp.abs(cost - cost_new) <= floor * cost)
        )
        small_gradient = _newton_decrement(a_next, g_next) <= gtol * cost_next
        reason = jnp.select(
            [
                first & ~finite,
                small_gradient,
                small_decrease,
                small_step,
                steps >= max_steps,
                ~jnp.isfinite(lam_next),
            ],
            [
                Status.NONFINITE_RESIDUALS,
                Status.PREDICTED_DECREASE,
                Status.SMALL_DECREASE,
                Status.SMALL_STEP,
                Status.MAX_STEPS,
                Status.NONFINITE_RESIDUALS,
            ],
            Status.RUNNING,
        ).astype(jnp.int32)
        return LMState(
            z=jnp.where(accept, z + delta, z),
            a=a_next,
            g=g_next,
            cost=cost_next,
            lam=lam_next,
            nu=nu_next,
            steps=steps,
            reason=reason,
            jacobian=None if jacobian_new is None else jnp.where(accept, jacobian_new, state.jacobian),
        )

    if not fused and state.jacobian is None:
        shape = jax.eval_shape(residuals, state.z).shape + state.z.shape
        state = state._replace(jacobian=jnp.zeros(shape, state.z.dtype))
    return lax.while_loop(running, step, state)


def lm_output(state: LMState) -> SolverOutput:
    """The :class:`SolverOutput` of a Levenberg–Marquardt state (converged: a positive reason).

    Args:
        state: The Levenberg–Marquardt state.

    Returns:
        Its unknowns, cost, steps, reason and JᵀJ.
    """
    return SolverOutput(
        z=state.z,
        cost=state.cost,
        steps=jnp.maximum(state.steps, 0),  # −1: a start never evaluated (a refused member)
        reason=state.reason,
        converged=state.reason > 0,
        normal_matrix=state.a,
        jacobian=state.jacobian,
    )


class Solver:
    """A minimiser of ½Σr² (a static part of the compiled fit: instances must hash and compare
    by what they compute). ``name`` is what ``FitResult.solver`` reports."""

    name: str

    def minimise(
        self, residuals: ResidualFunction, z0: Array, *, max_steps: Array, tolerances: Tolerances
    ) -> SolverOutput:
        """Minimises ½Σr² of ``residuals`` from ``z0``.

        Args:
            residuals: The residual function of the unknowns.
            z0: The start.
            max_steps: The step limit (an array or number: traced, so new values do not
                recompile).
            tolerances: The stopping tolerances (traced likewise).

        Returns:
            The :class:`SolverOutput` at the optimum.

        Raises:
            NotImplementedError: Always; subclasses implement it.
        """
        raise NotImplementedError


@dataclass(frozen=True)
class LevenbergMarquardt(Solver):
    """Levenberg–Marquardt from ``z0`` to convergence or ``max_steps`` (:func:`lm_init`,
    :func:`lm_run`)."""

    name: str = "lm"

    def minimise(
        self, residuals: ResidualFunction, z0: Array, *, max_steps: Array, tolerances: Tolerances
    ) -> SolverOutput:
        """Levenberg–Marquardt from ``z0`` (:func:`lm_init`, then :func:`lm_run` to the end).

        Args:
            residuals: The residual function of the unknowns.
            z0: The start.
            max_steps: The step limit (traced).
            tolerances: The stopping tolerances (traced).

        Returns:
            The :class:`SolverOutput` at the optimum, with JᵀJ.
        """
        state = lm_run(
            residuals,
            lm_init(z0),
            until=max_steps,
            max_steps=max_steps,
            tolerances=tolerances,
        )
        return lm_output(state)


@dataclass(frozen=True)
class Optax(Solver):
    """Minimises ½Σr² with any ``optax.GradientTransformation`` (``optax.lbfgs()`` with its
    zoom line search, ``optax.adam(0.05)`` on the log-scaled unknowns, …). Stops when the
    gradient's max norm falls below √gtol × cost (first-order methods do not reach the
    Newton-decrement precision of ``gtol`` in reasonable time), or after max_steps. For losses
    that are not plain least squares the fitter passes robustified residuals, so ½Σr² is the
    robust loss. The transformation is part of the compiled fit's key: build it once and reuse
    the instance (the names "lbfgs" and "adam" do)."""

    transform: optax.GradientTransformation
    name: str = "optax"

    def minimise(
        self, residuals: ResidualFunction, z0: Array, *, max_steps: Array, tolerances: Tolerances
    ) -> SolverOutput:
        """The transformation's steps from ``z0`` until the gradient test or ``max_steps``.

        Args:
            residuals: The residual function of the unknowns.
            z0: The start.
            max_steps: The step limit (traced).
            tolerances: The stopping tolerances (only ``gtol`` is used, as √gtol; traced).

        Returns:
            The :class:`SolverOutput` at the last point (no JᵀJ): ``SMALL_GRADIENT``,
            ``MAX_STEPS`` or ``NONFINITE_RESIDUALS``.
        """
        optax = _optax()
        z0 = jnp.asarray(z0)
        tiny = jnp.finfo(z0.dtype).tiny
        gtol = jnp.sqrt(tolerances.gtol)
        transform = optax.with_extra_args_support(self.transform)

        def loss(z):
            return _cost(residuals(z))

        # Line searches (L-BFGS's) keep the value and gradient at the accepted point in their
        # state; reuse them instead of a second evaluation. Other transformations keep none.
        if optax.tree_utils.tree_get(transform.init(z0), "value") is not None:
            value_and_grad = optax.value_and_grad_from_state(loss)
        else:

            def value_and_grad(z, state):
                return jax.value_and_grad(loss)(z)

        def step(carry):
            z, opt_state, steps, _, _ = carry
            value, grad = value_and_grad(z, state=opt_state)
            updates, opt_state = transform.update(grad, opt_state, z, value=value, grad=grad, value_fn=loss)
            return optax.apply_updates(z, updates), opt_state, steps + 1, value, grad

        def running(carry):
            _, _, steps, value, grad = carry
            small = jnp.max(jnp.abs(grad)) <= gtol * jnp.maximum(value, tiny)
            return (steps < max_steps) & ~small & jnp.isfinite(value)

        value0, grad0 = jax.value_and_grad(loss)(z0)
        z, _, steps, value, grad = lax.while_loop(
            running, step, (z0, transform.init(z0), jnp.asarray(0), value0, jnp.full_like(grad0, jnp.inf))
        )
        final = loss(z)
        small = jnp.max(jnp.abs(jax.grad(loss)(z))) <= gtol * jnp.maximum(final, tiny)
        reason = jnp.where(
            ~jnp.isfinite(final),
            Status.NONFINITE_RESIDUALS,
            jnp.where(small, Status.SMALL_GRADIENT, Status.MAX_STEPS),
        ).astype(jnp.int32)
        return SolverOutput(z=z, cost=final, steps=steps, reason=reason, converged=reason > 0)


def _optax() -> Any:
    """optax, imported on first use."""
    import optax

    return optax


class _Solvers(Mapping[str, Solver]):
    """The solvers by name, one instance each (so a name always finds the same compiled fit),
    built on first use: the optax ones import optax (0.1 s), which a Levenberg–Marquardt fit,
    the default, does not need."""

    def __init__(self, factories: dict[str, Callable[[], Solver]]) -> None:
        self._factories = factories
        self._built: dict[str, Solver] = {}

    def __getitem__(self, name: str) -> Solver:
        if name not in self._built:
            self._built[name] = self._factories[name]()  # KeyError for an unknown name
        return self._built[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._factories)

    def __len__(self) -> int:
        return len(self._factories)


#: The solvers by name.
SOLVERS_BY_NAME: Mapping[str, Solver] = _Solvers(
    {
        "lm": LevenbergMarquardt,
        "lbfgs": lambda: Optax(_optax().lbfgs(), "lbfgs"),
        "adam": lambda: Optax(_optax().adam(0.05), "adam"),
    }
)
