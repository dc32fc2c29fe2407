"""Contour layer: the vehicle of the reduced-order 2D contour model, MODELS.md §3.4.

A vehicle is a rigid reference body (mass, yaw inertia, CG at the origin of its frame, x forward,
y left) with n contour nodes, counter-clockwise, each tied to its reference position by a
longitudinal spring (along the vehicle x axis) and a transverse one (along y), of stiffness set
per node class (front, side, rear, corner, wheel). Loading is linear (Campbell-like); unloading
follows the bilinear law of ``jaxcrash.contour.barrier`` with the per-node ratio ``unloading`` =
γ² = Er/Ea (McHenry's γ, §3.1.2, eq. 3.38): 1 is elastic.

Construction and validation run on concrete values (NumPy) and raise :class:`ContourError`;
the geometry (point in polygon, the polygon checks) is ``jaxcrash.contour.geometry``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .geometry import is_simple_polygon, point_in_polygon, polygon_centroid, signed_area

#: Node classes, by index: ``Vehicle.node_class`` holds these indices.
CLASS_NAMES = ("front", "side", "rear", "corner", "wheel")
FRONT, SIDE, REAR, CORNER, WHEEL = range(5)

#: (k_long, k_trans) per metre of contour, N/m per m, for classes given neither per node nor per
#: metre: each node gets these times its share of the perimeter, so a refined contour keeps the
#: same stiffness per unit length (a ~1.5 t car: the front's 4·10⁵ N/m/m over 1.8 m is 7·10⁵ N/m).
DEFAULT_STIFFNESS_PER_METRE = {
    "front": (4.0e5, 2.0e5),
    "side": (1.6e5, 8.0e4),
    "rear": (3.2e5, 1.6e5),
    "corner": (3.2e5, 1.6e5),
    "wheel": (6.0e5, 3.0e5),
}


#: The fewest nodes of a contour vehicle: an outline with a front, a rear and two sides, each
#: of them between two nodes, needs four (a rectangle's corners).
MIN_NODES = 4


class ContourError(ValueError):
    """A vehicle or scenario the contour model refuses; the message is one line."""


class Vehicle(NamedTuple):
    """A contour vehicle (a JAX pytree; every field an array, SI units).

    mass (kg), yaw_inertia (kg·m²), nodes (n, 2) reference positions in the vehicle frame (m, CG
    at the origin, x forward, y left, counter-clockwise), node_class (n,) ints (see
    ``CLASS_NAMES``), k_long and k_trans (n,) N/m per node, unloading (n,) the ratio γ² ∈ (0, 1].
    """

    mass: jax.Array
    yaw_inertia: jax.Array
    nodes: jax.Array
    node_class: jax.Array
    k_long: jax.Array
    k_trans: jax.Array
    unloading: jax.Array

    @property
    def n_nodes(self) -> int:
        return self.nodes.shape[-2]


def _rounded_rectangle(length, width, *, radius, front_x, n_nodes):
    """n points evenly spaced by arc length along a rounded rectangle, counter-clockwise from the
    front centre (so the set is mirror-symmetric in y), and the class of each from its piece."""
    hx, hy = 0.5 * length - radius, 0.5 * width - radius
    cx = front_x - 0.5 * length  # centre of the rectangle in the vehicle frame
    quarter = 0.5 * np.pi * radius
    # (length, class, point(t) for t in [0, piece length])
    pieces = [
        (hy, FRONT, lambda t: (cx + hx + radius + 0 * t, t)),
        (
            quarter,
            CORNER,
            lambda t: (
                cx + hx + radius * np.cos(t / max(radius, 1e-300)),
                hy + radius * np.sin(t / max(radius, 1e-300)),
            ),
        ),
        (2 * hx, SIDE, lambda t: (cx + hx - t, hy + radius + 0 * t)),
        (
            quarter,
            CORNER,
            lambda t: (
                cx - hx - radius * np.sin(t / max(radius, 1e-300)),
                hy + radius * np.cos(t / max(radius, 1e-300)),
            ),
        ),
        (2 * hy, REAR, lambda t: (cx - hx - radius + 0 * t, hy - t)),
        (
            quarter,
            CORNER,
            lambda t: (
                cx - hx - radius * np.cos(t / max(radius, 1e-300)),
                -hy - radius * np.sin(t / max(radius, 1e-300)),
            ),
        ),
        (2 * hx, SIDE, lambda t: (cx - hx + t, -hy - radius + 0 * t)),
        (
            quarter,
            CORNER,
            lambda t: (
                cx + hx + radius * np.sin(t / max(radius, 1e-300)),
                -hy - radius * np.cos(t / max(radius, 1e-300)),
            ),
        ),
        (hy, FRONT, lambda t: (cx + hx + radius + 0 * t, -hy + t)),
    ]
    lengths = np.array([piece[0] for piece in pieces])
    edges = np.concatenate([[0.0], np.cumsum(lengths)])
    perimeter = edges[-1]
    s = np.arange(n_nodes) * perimeter / n_nodes
    which = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, len(pieces) - 1)
    points = np.zeros((n_nodes, 2))
    classes = np.zeros(n_nodes, dtype=int)
    for index, (_, cls, point) in enumerate(pieces):  # over the 9 pieces, not over nodes
        mask = which == index
        x, y = point(s[mask] - edges[index])
        points[mask, 0], points[mask, 1] = x, y
        classes[mask] = cls
    # A node at a vertex of a sharp (radius 0) rectangle is a corner node too.
    vertices = np.array([[cx + hx, hy], [cx - hx, hy], [cx - hx, -hy], [cx + hx, -hy]])
    at_vertex = (
        np.min(np.linalg.norm(points[:, None, :] - vertices[None], axis=-1), axis=1) <= 1e-9 * perimeter
    )
    classes[at_vertex & (radius == 0.0)] = CORNER
    return points, classes


# --------------------------------------------------------------------------- validation


def concrete(*values) -> bool:
    """No leaf of ``values`` is a tracer: their values can be checked now (eagerly)."""
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(values))


def _positive(name: str, value) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise ContourError(f"{name} must be positive and finite, got {value!r}")
    return value


def _check_count(count: int, what: str) -> None:
    if count < MIN_NODES:
        raise ContourError(
            f"a contour vehicle needs at least {MIN_NODES} {what} (an outline with a front, a rear and "
            f"two sides), got {count}"
        )


def validate(vehicle: Vehicle) -> Vehicle:
    """Check a vehicle made by hand (concrete values): at least ``MIN_NODES`` nodes, a simple
    polygon, positive mass, inertia and stiffnesses, unloading ratios in (0, 1]. Returns it unchanged."""
    nodes = np.asarray(vehicle.nodes)
    if nodes.ndim != 2 or nodes.shape[1] != 2:
        raise ContourError(f"contour nodes must have shape (n, 2), got {nodes.shape}")
    _check_count(len(nodes), "nodes")
    if not np.all(np.isfinite(nodes)):
        raise ContourError("contour nodes must be finite")
    if not is_simple_polygon(nodes):
        raise ContourError("the contour is not a simple polygon (its edges intersect or a node repeats)")
    _positive("mass", vehicle.mass)
    _positive("yaw_inertia", vehicle.yaw_inertia)
    for name in ("k_long", "k_trans"):
        values = np.asarray(getattr(vehicle, name), dtype=float)
        if values.shape != (len(nodes),):
            raise ContourError(f"{name} needs one value per node ({len(nodes)}), got shape {values.shape}")
        if not np.all(np.isfinite(values) & (values > 0.0)):
            raise ContourError(
                f"{name} must be positive and finite at every node, smallest is {values.min()!r} N/m"
            )
    unloading = np.asarray(vehicle.unloading, dtype=float)
    if unloading.shape != (len(nodes),) or not np.all((unloading > 0.0) & (unloading <= 1.0)):
        raise ContourError(
            f"unloading ratios must lie in (0, 1] at every node, got range [{unloading.min()!r}, {unloading.max()!r}]"
        )
    return vehicle


# --------------------------------------------------------------------------- construction


def _class_table(name, table, what):
    for cls in table or {}:
        if cls not in CLASS_NAMES:
            raise ContourError(f"unknown node class {cls!r} in {name}: choose from {', '.join(CLASS_NAMES)}")
    return {cls: tuple(float(v) for v in pair) for cls, pair in (table or {}).items()}


def tributary_length(nodes) -> np.ndarray:
    """Each node's share of the closed contour: half the lengths of its two edges (m)."""
    edges = np.linalg.norm(np.roll(nodes, -1, axis=0) - nodes, axis=1)
    return 0.5 * (edges + np.roll(edges, 1))


def _per_class(nodes, classes, *, stiffness, stiffness_per_metre, front_stiffness, unloading):
    """Per-node k_long, k_trans and unloading from the per-class values: a class given per node
    takes those values; otherwise its per-metre values (given or default) × the node's share."""
    per_node = _class_table("stiffness", stiffness, "per node")
    per_metre = dict(DEFAULT_STIFFNESS_PER_METRE)
    per_metre.update(_class_table("stiffness_per_metre", stiffness_per_metre, "per metre"))
    share = tributary_length(np.asarray(nodes))
    k = np.zeros((len(classes), 2))
    for index, name in enumerate(CLASS_NAMES):  # over the five classes
        mask = classes == index
        k[mask] = per_node[name] if name in per_node else np.outer(share[mask], per_metre[name])
    if front_stiffness is not None:
        front = classes == FRONT
        if not np.any(front):
            raise ContourError("front_stiffness given but the contour has no front nodes")
        k[front, 0] = _positive("front_stiffness", front_stiffness) / int(np.sum(front))
    if isinstance(unloading, Mapping):
        ratios = np.ones(5)
        for name, value in unloading.items():
            if name not in CLASS_NAMES:
                raise ContourError(
                    f"unknown node class {name!r} in unloading: choose from {', '.join(CLASS_NAMES)}"
                )
            ratios[CLASS_NAMES.index(name)] = float(value)
        node_unloading = ratios[classes]
    else:
        node_unloading = np.full(len(classes), float(unloading))
    return k[:, 0], k[:, 1], node_unloading


def _assemble(
    nodes, classes, *, mass, yaw_inertia, stiffness, stiffness_per_metre, front_stiffness, unloading
) -> Vehicle:
    k_long, k_trans, node_unloading = _per_class(
        nodes,
        classes,
        stiffness=stiffness,
        stiffness_per_metre=stiffness_per_metre,
        front_stiffness=front_stiffness,
        unloading=unloading,
    )
    vehicle = Vehicle(
        mass=jnp.asarray(float(mass)),
        yaw_inertia=jnp.asarray(float(yaw_inertia)),
        nodes=jnp.asarray(nodes),
        node_class=jnp.asarray(classes, dtype=jnp.int32),
        k_long=jnp.asarray(k_long),
        k_trans=jnp.asarray(k_trans),
        unloading=jnp.asarray(node_unloading),
    )
    return validate(vehicle)


def vehicle_from_dimensions(
    length: float,
    width: float,
    *,
    mass: float,
    yaw_inertia: float | None = None,
    corner_radius: float = 0.0,
    cg_from_front: float | None = None,
    n_nodes: int = 50,
    stiffness: Mapping[str, tuple[float, float]] | None = None,
    stiffness_per_metre: Mapping[str, tuple[float, float]] | None = None,
    front_stiffness: float | None = None,
    unloading: float | Mapping[str, float] = 1.0,
    axles: tuple[float, float] | None = None,
    wheel_radius: float = 0.33,
) -> Vehicle:
    """A rounded-rectangle vehicle, MODELS.md §3.4: n nodes evenly spaced along the perimeter,
    counter-clockwise from the front centre (mirror-symmetric in y).

    Classes from position: nodes on the front/rear edges are front/rear, on the long sides side,
    on the corner arcs (or at a sharp vertex when ``corner_radius`` is 0) corner, and side nodes
    within ``wheel_radius`` of an axle (``axles``: distances of the front and rear axle behind the
    front, m) wheel. ``stiffness`` maps class names to (k_long, k_trans) in N/m **per node**,
    ``stiffness_per_metre`` to (k_long, k_trans) in N/m per metre of contour (each node gets them
    times its share of the perimeter, so a refined contour keeps the structure's stiffness);
    classes in neither take ``DEFAULT_STIFFNESS_PER_METRE``. ``front_stiffness`` (N/m), if given, is the total
    longitudinal stiffness of the front class, split evenly over its nodes (corner nodes are not
    included). ``unloading``: γ² for every node, or per class. The CG lies ``cg_from_front``
    (default L/2) behind the front on the centre line; yaw inertia defaults to m(L² + W²)/12.

    ``n_nodes`` must give every side (front, rear, left, right, with half of each corner arc) at
    least 2 nodes: the nodes at most half the shortest side apart. The axles lie within the
    length, and each wheel (its axle ± ``wheel_radius``) too, the two apart.
    """
    length = _positive("length", length)
    width = _positive("width", width)
    mass = _positive("mass", mass)
    radius = float(corner_radius)
    if not 0.0 <= radius <= 0.5 * min(length, width):
        raise ContourError(
            f"corner_radius must lie in [0, min(L, W)/2] = [0, {0.5 * min(length, width)}] m, got {radius}"
        )
    front_x = 0.5 * length if cg_from_front is None else float(cg_from_front)
    if not 0.0 < front_x < length:
        raise ContourError(f"cg_from_front must lie inside the vehicle (0, {length}) m, got {front_x}")
    n_nodes = int(n_nodes)
    # The contour keeps the outline only if each side (front, rear, left, right, each with half
    # of its corner arcs) carries at least 2 nodes; nodes evenly spaced at most half the shortest
    # side apart guarantee it (a stretch of two spacings holds two of them).
    perimeter = 2.0 * (length + width) - (8.0 - 2.0 * np.pi) * radius
    shortest = min(length, width) - (2.0 - 0.5 * np.pi) * radius
    needed = math.ceil(2.0 * perimeter / shortest)
    if n_nodes < needed:
        raise ContourError(
            f"n_nodes = {n_nodes} is too few for the {length:g} × {width:g} m outline: each side (front, rear, left, "
            f"right, with half of each corner arc) needs 2 nodes, so nodes at most half the shortest side "
            f"({shortest:.3g} m) apart along the {perimeter:.3g} m perimeter; give n_nodes >= {needed}"
        )
    if yaw_inertia is None:
        yaw_inertia = mass * (length**2 + width**2) / 12.0
    _positive("yaw_inertia", yaw_inertia)
    nodes, classes = _rounded_rectangle(length, width, radius=radius, front_x=front_x, n_nodes=n_nodes)
    if axles is not None:
        front, rear = check_axles(axles, length)
        wheel_radius = _positive("wheel_radius", wheel_radius)
        if not (
            wheel_radius <= front and rear + wheel_radius <= length and 2.0 * wheel_radius <= rear - front
        ):
            raise ContourError(
                f"wheel_radius {wheel_radius:g} m: the wheels about the axles at {front:g} and {rear:g} m behind the "
                f"front must lie within the length {length:g} m and apart (each overhang >= wheel_radius, "
                f"the wheelbase >= 2 wheel_radius)"
            )
        axle_x = front_x - np.array([front, rear])
        near = np.min(np.abs(nodes[:, :1] - axle_x[None, :]), axis=1) <= wheel_radius
        classes[(classes == SIDE) & near] = WHEEL
    return _assemble(
        nodes,
        classes,
        mass=mass,
        yaw_inertia=yaw_inertia,
        stiffness=stiffness,
        stiffness_per_metre=stiffness_per_metre,
        front_stiffness=front_stiffness,
        unloading=unloading,
    )


def check_axles(axles, length: float) -> tuple[float, float]:
    """(front, rear): the axles' distances behind the front of a vehicle ``length`` long (m), or
    ``ContourError`` unless 0 <= front < rear <= length (the wheels are on the vehicle)."""
    values = np.asarray(axles, dtype=float)
    if values.shape != (2,):
        raise ContourError(
            f"axles must be (front, rear) distances behind the front, got shape {values.shape}"
        )
    front, rear = float(values[0]), float(values[1])
    if not 0.0 <= front < rear <= length:
        raise ContourError(
            f"axles (front, rear) must lie behind the front and within the length, "
            f"0 <= front < rear <= {length:g} m, got ({front:g}, {rear:g}) m"
        )
    return front, rear


def classify_polygon(nodes: ArrayLike) -> np.ndarray:
    """Classes for a free polygon from position in its bounding box: with u, w the coordinates
    scaled to [−1, 1] over the box, corner if |u| > 0.8 and |w| > 0.8, else front (u > 0.8),
    rear (u < −0.8) or side."""
    pts = np.asarray(nodes, dtype=float)
    low, high = pts.min(axis=0), pts.max(axis=0)
    centre, half = 0.5 * (low + high), 0.5 * (high - low)
    u, w = ((pts - centre) / half).T
    classes = np.full(len(pts), SIDE)
    classes[u > 0.8] = FRONT
    classes[u < -0.8] = REAR
    classes[(np.abs(u) > 0.8) & (np.abs(w) > 0.8)] = CORNER
    return classes


def vehicle_from_polygon(
    points: ArrayLike,
    *,
    mass: float,
    yaw_inertia: float | None = None,
    cg: ArrayLike | None = None,
    node_class: ArrayLike | None = None,
    stiffness: Mapping[str, tuple[float, float]] | None = None,
    stiffness_per_metre: Mapping[str, tuple[float, float]] | None = None,
    front_stiffness: float | None = None,
    unloading: float | Mapping[str, float] = 1.0,
) -> Vehicle:
    """A vehicle whose nodes are the given polygon's vertices (x forward, y left, m), MODELS.md §3.4.

    The nodes are shifted so the CG (default: the polygon's area centroid) is the origin, and put
    counter-clockwise. Classes default to :func:`classify_polygon`; stiffness, stiffness_per_metre,
    front_stiffness and unloading as in :func:`vehicle_from_dimensions`; yaw inertia defaults to m(L² + W²)/12 of the
    bounding box. At least ``MIN_NODES`` points, a simple polygon with the CG inside."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ContourError(f"contour points must have shape (n, 2), got {pts.shape}")
    _check_count(len(pts), "points")
    if not np.all(np.isfinite(pts)):
        raise ContourError("contour points must be finite")
    if not is_simple_polygon(pts):
        raise ContourError("the contour is not a simple polygon (its edges intersect or a point repeats)")
    mass = _positive("mass", mass)
    classes = classify_polygon(pts) if node_class is None else np.asarray(node_class, dtype=int)
    if classes.shape != (len(pts),) or np.any((classes < 0) | (classes >= len(CLASS_NAMES))):
        raise ContourError(f"node_class needs one class index in 0..4 per point ({len(pts)})")
    if signed_area(pts) < 0.0:
        pts, classes = pts[::-1].copy(), classes[::-1].copy()
    centre = polygon_centroid(pts) if cg is None else np.asarray(cg, dtype=float)
    if not bool(point_in_polygon(centre, pts)):
        raise ContourError(f"the CG {tuple(centre)} lies outside the contour")
    if yaw_inertia is None:
        extent = pts.max(axis=0) - pts.min(axis=0)
        yaw_inertia = mass * float(extent @ extent) / 12.0
    return _assemble(
        pts - centre,
        classes,
        mass=mass,
        yaw_inertia=yaw_inertia,
        stiffness=stiffness,
        stiffness_per_metre=stiffness_per_metre,
        front_stiffness=front_stiffness,
        unloading=unloading,
    )


def mirrored(vehicle: Vehicle) -> Vehicle:
    """The vehicle reflected y → −y (node order reversed to stay counter-clockwise)."""
    flip = lambda a: jnp.flip(a, axis=0)
    return vehicle._replace(
        nodes=flip(vehicle.nodes * jnp.array([1.0, -1.0], dtype=vehicle.nodes.dtype)),
        node_class=flip(vehicle.node_class),
        k_long=flip(vehicle.k_long),
        k_trans=flip(vehicle.k_trans),
        unloading=flip(vehicle.unloading),
    )
