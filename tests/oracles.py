"""Independent oracles for the model tests: SciPy integration of each model's own equations."""

import numpy as np
from scipy.integrate import solve_ivp

TIGHT = dict(method="DOP853", rtol=1e-12, atol=1e-14)


def integrate_acceleration(acceleration, v0, breakpoints, t_eval):
    """x and v at t_eval (≥ 0) by integrating ẍ = a(t) from x = 0, v = v0, piece by piece
    between the breakpoints where a(t) has kinks or jumps."""
    t_eval = np.asarray(t_eval, float)
    edges = np.unique(np.concatenate([[0.0], np.asarray(breakpoints, float), [t_eval.max()]]))
    x, v = np.empty_like(t_eval), np.empty_like(t_eval)
    state = np.array([0.0, v0])
    for start, stop in zip(edges[:-1], edges[1:]):
        # Sample each piece's acceleration strictly inside it, so jumps are taken one-sided.
        margin = 1e-12 * (stop - start)

        def rhs(t, y, start=start, stop=stop, margin=margin):
            return [y[1], acceleration(min(max(t, start + margin), stop - margin))]

        piece = solve_ivp(rhs, (start, stop), state, dense_output=True, **TIGHT)
        inside = (t_eval >= start) & (t_eval <= stop)
        x[inside], v[inside] = piece.sol(t_eval[inside])
        state = piece.sol(stop)
    return x, v


def kelvin_ode(k, c, mass, v0, t_eval):
    """m ẍ + c ẋ + k x = 0 (3.49) until the contact force k·x + c·ẋ returns to zero, then free flight."""
    force = lambda t, y: k * y[0] + c * y[1]  # noqa: E731
    force.terminal, force.direction = True, -1
    rhs = lambda t, y: [y[1], -(k * y[0] + c * y[1]) / mass]  # noqa: E731
    # The force starts at c·V > 0: skip the first instant so the event sees only its return to 0.
    contact = solve_ivp(rhs, (0.0, 10.0), [0.0, v0], events=force, dense_output=True, **TIGHT)
    t_end = contact.t_events[0][0]
    return _with_free_flight(contact.sol, t_end, t_eval), t_end


def campbell_ode(k, mass, v0, t_eval):
    """m ẍ + k x = 0 (3.3) until v = 0 (plastic: the vehicle stays at X)."""
    stopped = lambda t, y: y[1]  # noqa: E731
    stopped.terminal, stopped.direction = True, -1
    rhs = lambda t, y: [y[1], -k * y[0] / mass]  # noqa: E731
    contact = solve_ivp(rhs, (0.0, 10.0), [0.0, v0], events=stopped, dense_output=True, **TIGHT)
    t_end = contact.t_events[0][0]
    return _with_free_flight(contact.sol, t_end, t_eval), t_end


def mchenry_ode(k1, k2, residual, mass, v0, t_eval):
    """Load on k1 until v = 0, then unload on k2 about the residual crush until x = C."""
    stopped = lambda t, y: y[1]  # noqa: E731
    stopped.terminal, stopped.direction = True, -1
    load = solve_ivp(
        lambda t, y: [y[1], -k1 * y[0] / mass],
        (0.0, 10.0),
        [0.0, v0],
        events=stopped,
        dense_output=True,
        **TIGHT,
    )
    t_x = load.t_events[0][0]
    released = lambda t, y: y[0] - residual  # noqa: E731
    released.terminal, released.direction = True, -1
    unload = solve_ivp(
        lambda t, y: [y[1], -k2 * (y[0] - residual) / mass],
        (t_x, 10.0),
        load.sol(t_x),
        events=released,
        dense_output=True,
        **TIGHT,
    )
    t_end = unload.t_events[0][0]

    def solution(t):
        t = np.atleast_1d(t)
        return np.where(t <= t_x, load.sol(np.minimum(t, t_x)), unload.sol(np.clip(t, t_x, t_end)))

    return _with_free_flight(solution, t_end, t_eval), t_end


def _with_free_flight(solution, t_end, t_eval):
    t_eval = np.asarray(t_eval, float)
    x_end, v_end = solution(t_end).reshape(2)
    inside = solution(np.clip(t_eval, 0.0, t_end))
    after = t_eval > t_end
    x = np.where(after, x_end + v_end * (t_eval - t_end), inside[0])
    v = np.where(after, v_end, inside[1])
    return x, v
