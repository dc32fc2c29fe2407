"""Contour layer: the plane geometry of the 2D contour model, MODELS.md §3.4, in one place.

Pure JAX (vmap/jit/grad-able): rotation, the small vector helpers, outward normals, point in
polygon for the contact of step (1) and the ray exits of step (4). NumPy, on concrete values:
the polygon checks of vehicle construction (simple polygon, centroid). And the explicit
stability bound of the leapfrog (3.161) that both the barrier and the collision runs check dt
against.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

# --------------------------------------------------------------------------- vectors (JAX)


def rotate(theta: ArrayLike, points: ArrayLike) -> jax.Array:
    """Points turned by θ anticlockwise.

    Args:
        theta: the angle (rad); broadcasts against the points' leading axes.
        points: (..., 2).

    Returns:
        The turned points (..., 2).
    """
    theta, points = jnp.asarray(theta), jnp.asarray(points)
    c, s = jnp.cos(theta), jnp.sin(theta)
    return jnp.stack(
        [c * points[..., 0] - s * points[..., 1], s * points[..., 0] + c * points[..., 1]], axis=-1
    )


def cross(a: jax.Array, b: jax.Array) -> jax.Array:
    """The 2D cross product a × b.

    Args:
        a: (..., 2).
        b: (..., 2).

    Returns:
        The z component (...).
    """
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def perp(v: jax.Array) -> jax.Array:
    """v turned +90°.

    Args:
        v: (..., 2).

    Returns:
        (−v_y, v_x), (..., 2).
    """
    return jnp.stack([-v[..., 1], v[..., 0]], axis=-1)


def ratio(numerator: ArrayLike, denominator: ArrayLike) -> jax.Array:
    """numerator/denominator, 0 where the denominator is 0 (a double where: finite gradients).

    Args:
        numerator: an array.
        denominator: an array broadcasting against it.

    Returns:
        The safe quotient.
    """
    numerator, denominator = jnp.asarray(numerator), jnp.asarray(denominator)
    ok = denominator != 0.0
    return jnp.where(ok, numerator / jnp.where(ok, denominator, 1.0), 0.0)


def unit(v: jax.Array, fallback: ArrayLike) -> jax.Array:
    """v/|v|, or ``fallback`` where |v| = 0 (a double where keeps the gradient finite).

    Args:
        v: (..., 2).
        fallback: what a zero vector becomes (broadcasts against ``v``).

    Returns:
        The unit vectors (..., 2).
    """
    norm2 = jnp.sum(v**2, axis=-1, keepdims=True)
    ok = norm2 > 0.0
    return jnp.where(ok, v / jnp.sqrt(jnp.where(ok, norm2, 1.0)), fallback)


def outward_normals(nodes: jax.Array) -> jax.Array:
    """The unit outward normal at each node of a counter-clockwise contour, from its neighbours.

    Args:
        nodes: (n, 2).

    Returns:
        (n, 2) unit normals (zero where a node's neighbours coincide).
    """
    chord = jnp.roll(nodes, -1, axis=0) - jnp.roll(nodes, 1, axis=0)
    return unit(jnp.stack([chord[:, 1], -chord[:, 0]], axis=-1), jnp.zeros_like(nodes))


# --------------------------------------------------------------------------- polygons (JAX)


def _edges_seen(points, polygon):
    """Per point (...) and edge (n): whether the +x ray from the point crosses the edge, and the
    offsets and cross product that :func:`in_or_on` reuses. Coordinates are kept apart ((..., n)
    arrays, not (..., n, 2)): it is faster.

    An edge straddles the point's y by its two vertices' own y, half-open, (a_y > p_y) != (b_y >
    p_y) (not a_y + e_y, which rounds away from b_y): a ray through a vertex is then counted once
    only because both edges at it compare the same number. (With a_y + e_y, a point a few 1e-16 m
    above a vertex — a node of one front level with a node of the other, a head-on impact's
    rounding drift — could straddle both edges there, count two crossings and fall outside while
    deep inside.) The ray crosses a straddling edge when x < x_a + o_y·e_x/e_y, i.e. cross·e_y > 0
    (no division)."""
    ax, ay = polygon[:, 0], polygon[:, 1]
    bx, by = jnp.roll(ax, -1), jnp.roll(ay, -1)
    ex, ey = bx - ax, by - ay
    ox, oy = points[..., None, 0] - ax, points[..., None, 1] - ay
    straddle = (ay > points[..., None, 1]) != (by > points[..., None, 1])
    z = ex * oy - ey * ox
    return straddle & (z * ey > 0.0), (ex, ey, ox, oy, z)


def point_in_polygon(points: ArrayLike, polygon: ArrayLike) -> jax.Array:
    """Whether each point lies inside the closed polygon: an odd crossing number of the +x ray
    (the half-open vertex rule of :func:`_edges_seen`). Pure JAX, vectorised over points and edges.

    Args:
        points: (..., 2).
        polygon: (n, 2).

    Returns:
        (...) bools.
    """
    crossed, _ = _edges_seen(jnp.asarray(points), jnp.asarray(polygon))
    return jnp.sum(crossed, axis=-1) % 2 == 1


def in_or_on(points: jax.Array, polygon: jax.Array) -> jax.Array:
    """Point in polygon (:func:`point_in_polygon`) or on its boundary (within 1e-9 of its size):
    a node exactly on the other contour's edge — the corners of two aligned fronts — counts as
    touching from either side, which the half-open crossing rule alone would decide by rounding.

    Args:
        points: (m, 2).
        polygon: (n, 2).

    Returns:
        (m,) bools.
    """
    crossed, (ex, ey, ox, oy, z) = _edges_seen(points, polygon)
    inside = jnp.sum(crossed, axis=-1) % 2 == 1
    length2 = ex**2 + ey**2
    along = ox * ex + oy * ey
    tolerance = 1e-9 * jnp.max(jnp.abs(polygon))
    on_edge = (jnp.abs(z) <= tolerance * jnp.sqrt(length2)) & (along >= 0.0) & (along <= length2)
    return inside | jnp.any(on_edge, axis=-1)


def ray_exits(
    points: jax.Array, direction: jax.Array, polygon: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Where a ray from each point (inside) along ``direction`` leaves the polygon.

    Args:
        points: (m, 2).
        direction: (2,) the ray's direction.
        polygon: (n, 2).

    Returns:
        (distance (m,) to the boundary, the edge (m,) crossed there, the position λ ∈ [0, 1]
        along it from its first node (m,)).
    """
    ax, ay = polygon[:, 0], polygon[:, 1]
    ex, ey = jnp.roll(ax, -1) - ax, jnp.roll(ay, -1) - ay
    dx, dy = direction[0], direction[1]
    denominator = dx * ey - dy * ex
    # An edge along the ray (the side of an aligned front) is not crossed: the ray leaves through
    # the edge at its end, which the rounding of a near-zero cross product could hide.
    ok = jnp.abs(denominator) > 1e-7 * jnp.sqrt(ex**2 + ey**2)
    inverse = 1.0 / jnp.where(ok, denominator, 1.0)
    ox, oy = ax - points[:, None, 0], ay - points[:, None, 1]
    t = (ox * ey - oy * ex) * inverse
    lam = (ox * dy - oy * dx) * inverse
    hit = ok & (t >= 0.0) & (lam >= -1e-9) & (lam <= 1.0 + 1e-9)  # a vertex belongs to both edges
    t = jnp.where(hit, t, jnp.inf)
    distance = jnp.min(t, axis=-1)
    # The first edge at that distance (argmin's answer, by two plain min reductions: XLA's argmin
    # on CPU costs several times as much).
    edges = jnp.arange(t.shape[-1])
    index = jnp.min(jnp.where(t == distance[:, None], edges, t.shape[-1]), axis=-1) % t.shape[-1]
    lam = jnp.take_along_axis(lam, index[:, None], axis=-1)[:, 0]
    return jnp.where(jnp.isfinite(distance), distance, 0.0), index, jnp.clip(lam, 0.0, 1.0)


# --------------------------------------------------------------------------- the stability bound


def stiffest_branch(vehicle: Any, xp: Any = jnp) -> Any:
    """Each node's stiffest branch, max(k_long, k_trans)/u (N/m): at least the node's stiffness
    along any direction, on its stiffer (unloading) branch.

    Args:
        vehicle: a contour vehicle (its k_long, k_trans, unloading (…, n)).
        xp: ``jax.numpy`` or ``numpy``.

    Returns:
        (…, n) N/m.
    """
    return xp.maximum(vehicle.k_long, vehicle.k_trans) / vehicle.unloading


def explicit_time_step(stiffness: Any, mobility: Any, xp: Any = jnp) -> Any:
    """The explicit stability bound 2/ω_max of the leapfrog (3.161), with ω_max² = Σ_i k_i·μ_i:
    k_i a node spring's stiffest branch (:func:`stiffest_branch`) and μ_i = Σ (1/m + r²/I) over
    the bodies it acts on, r a lever arm at least the spring's (the trace of M⁻¹K, which bounds
    its largest eigenvalue).

    Args:
        stiffness: the springs' stiffest branches k_i (N/m).
        mobility: μ_i, broadcasting against them (1/kg).
        xp: ``jax.numpy`` (traced-safe) or ``numpy``.

    Returns:
        The bound (s).
    """
    return 2.0 / xp.sqrt(xp.sum(stiffness * mobility))


# --------------------------------------------------------------------------- polygons (NumPy)


def signed_area(points: np.ndarray) -> float:
    """The signed area of a closed polygon: positive when counter-clockwise.

    Args:
        points: (n, 2).

    Returns:
        The area (m² for points in m).
    """
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_centroid(points: np.ndarray) -> np.ndarray:
    """The area centroid of a closed polygon.

    Args:
        points: (n, 2).

    Returns:
        (2,).
    """
    x, y = points[:, 0], points[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = 0.5 * np.sum(cross)
    cx = np.sum((x + np.roll(x, -1)) * cross) / (6.0 * area)
    cy = np.sum((y + np.roll(y, -1)) * cross) / (6.0 * area)
    return np.array([cx, cy])


def _orientation(p, q, r, scale):
    """Sign of the turn p → q → r, vectorised over leading axes; 0 within 1e-12·scale² (collinear
    up to rounding: ``scale`` is the size of the coordinates)."""
    value = (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
        r[..., 0] - p[..., 0]
    )
    return np.where(np.abs(value) <= 1e-12 * scale**2, 0, np.sign(value))


def _on_segment(p, q, r):
    """r lies within the bounding box of p–q (used for collinear triples)."""
    return (
        (np.minimum(p[..., 0], q[..., 0]) <= r[..., 0])
        & (r[..., 0] <= np.maximum(p[..., 0], q[..., 0]))
        & (np.minimum(p[..., 1], q[..., 1]) <= r[..., 1])
        & (r[..., 1] <= np.maximum(p[..., 1], q[..., 1]))
    )


def _touches(p, q, r, scale):
    """Point r lies on segment p–q (collinear within the tolerance, inside its bounding box)."""
    return (_orientation(p, q, r, scale) == 0) & _on_segment(p, q, r)


def segments_intersect(
    a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray, *, scale: float
) -> np.ndarray:
    """Whether segments a0–a1 and b0–b1 meet (touching and collinear overlap count), vectorised.

    Args:
        a0: (..., 2) the first segments' starts.
        a1: (..., 2) their ends.
        b0: (..., 2) the second segments' starts.
        b1: (..., 2) their ends.
        scale: the size of the coordinates (the collinearity tolerance is 1e-12·scale²).

    Returns:
        (...) bools.
    """
    o1, o2 = _orientation(a0, a1, b0, scale), _orientation(a0, a1, b1, scale)
    o3, o4 = _orientation(b0, b1, a0, scale), _orientation(b0, b1, a1, scale)
    proper = (o1 * o2 < 0) & (o3 * o4 < 0)
    touch = (
        ((o1 == 0) & _on_segment(a0, a1, b0))
        | ((o2 == 0) & _on_segment(a0, a1, b1))
        | ((o3 == 0) & _on_segment(b0, b1, a0))
        | ((o4 == 0) & _on_segment(b0, b1, a1))
    )
    return proper | touch


#: Edge pairs :func:`is_simple_polygon` tests at once: its memory is O(n + PAIR_BLOCK) (a block
#: takes some 30 temporary arrays of this length, ~16 MiB), whatever the polygon's size.
PAIR_BLOCK = 1 << 16
#: The axis the edges are sorted along (skew, so that no usual outline has many edges stacked
#: across it: a vehicle's front and sides are axis-aligned).
_SWEEP_AXIS = np.array([np.cos(0.4), np.sin(0.4)])


def polygon_edges(points: ArrayLike) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The closed polygon's edges, or None when it cannot be simple on its face (fewer than 3
    vertices or an edge of zero length).

    Args:
        points: (n, 2).

    Returns:
        (start (n, 2), end (n, 2), scale: the size of the coordinates, at least 1), or None.
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) < 3:
        return None
    start, end = pts, np.roll(pts, -1, axis=0)
    if np.any(np.all(start == end, axis=1)):
        return None
    return start, end, max(1.0, float(np.abs(pts).max()))


def is_simple_polygon(points: ArrayLike, *, block: int = PAIR_BLOCK) -> bool:
    """Whether the closed polygon (n, 2) is simple: at least 3 vertices, no edge of zero length,
    and edges that meet only where two adjacent ones share their vertex (touching and collinear
    overlap count as meeting, as in :func:`segments_intersect`).

    Only pairs of edges whose bounding boxes overlap can meet. The edges are sorted by their
    boxes' projections onto a skew axis, and the pairs whose projections overlap (found by
    binary search: O(n log n), plus the pairs themselves, O(n) for a vehicle outline) are tested
    ``block`` pairs at a time, so the memory stays bounded whatever n.

    Args:
        points: (n, 2) the vertices.
        block: the edge pairs tested at once.

    Returns:
        Whether the polygon is simple.
    """
    edges = polygon_edges(points)
    if edges is None:
        return False
    start, end, scale = edges
    n = len(start)
    # Adjacent edges u–v, v–w meet beyond v only folded back along one line: w on u–v or u on
    # v–w (for n ≥ 4 that also makes a non-adjacent pair meet; for a triangle it is the only test).
    before = np.roll(start, 1, axis=0)
    if np.any(_touches(before, start, end, scale) | _touches(start, end, before, scale)):
        return False
    low, high = np.minimum(start, end), np.maximum(start, end)
    pad = 1e-12 * scale  # far above the projections' rounding (~1e-16·scale): no pair is missed
    lower, upper = low @ _SWEEP_AXIS - pad, high @ _SWEEP_AXIS + pad
    order = np.argsort(lower, kind="stable")
    # Sorted edge k is paired with the later ones whose projections start within its own.
    counts = np.searchsorted(lower[order], upper[order], side="right") - np.arange(n) - 1
    first = np.cumsum(counts) - counts
    total = int(first[-1] + counts[-1])
    for begin in range(0, total, block):  # over blocks of pairs, not over edges
        pair = np.arange(begin, min(begin + block, total))
        k = np.searchsorted(first, pair, side="right") - 1
        i, j = order[k], order[k + 1 + pair - first[k]]
        gap = (i - j) % n
        keep = (
            (gap != 1)
            & (gap != n - 1)
            & np.all(low[i] <= high[j], axis=1)
            & np.all(low[j] <= high[i], axis=1)
        )
        i, j = i[keep], j[keep]
        if np.any(segments_intersect(start[i], end[i], start[j], end[j], scale=scale)):
            return False
    return True
