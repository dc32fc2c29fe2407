"""Contour layer: the vehicle of the reduced-order 2D contour model, MODELS.md §3.4.

A vehicle is a rigid reference body (mass, yaw inertia, CG at the origin of its frame, x forward,
y left) with n contour nodes, counter-clockwise, each tied to its reference position by a
longitudinal spring (along the vehicle x axis) and a transverse one (along y), of stiffness set
per node class (front, side, rear, corner, wheel). Loading is linear (Campbell-like); unloading
follows the bilinear law of ``jaxcrash.contour.barrier`` with the per-node ratio ``unloading`` =
γ² = Er/Ea (McHenry's γ, §3.1.2, eq. 3.38): 1 is elastic.

Construction runs on concrete values (NumPy) and raises :class:`ContourError`; :func:`validate`
checks a vehicle made by hand: its shapes and outline eagerly, its values (positive finite mass,
inertia and stiffnesses, unloading ratios in (0, 1], finite nodes) as the traced checks of
``jaxcrash.contour.checks`` (:func:`vehicle_checks`; :func:`vehicle_pair_checks` for the
stacked (A, B) pair of a collision, vmapped over the vehicle axis). The geometry (point in
polygon, the polygon checks) is ``jaxcrash.contour.geometry``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .checks import ContourError, ContourKind, concrete, enforce, require, require_each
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
        """The number of contour nodes."""
        return int(self.nodes.shape[-2])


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


def _positive(name: str, value) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise ContourError(f"{name} must be positive and finite, got {value!r}", ContourKind.VEHICLE)
    return value


def _check_count(count: int, what: str) -> None:
    if count < MIN_NODES:
        raise ContourError(
            f"a contour vehicle needs at least {MIN_NODES} {what} (an outline with a front, a rear and "
            f"two sides), got {count}",
            ContourKind.NODE_COUNT,
        )


def check_vehicle_shapes(vehicle: Vehicle, *, lead: int = 0) -> int:
    """The structural checks of a vehicle (shapes only, so they hold under ``jit`` and ``vmap``):
    nodes (n, 2) with n >= ``MIN_NODES``, one stiffness pair, unloading ratio and class per node,
    scalar mass and inertia.

    Args:
        vehicle: the vehicle; with ``lead`` leading batch axes on every field (2 for a stacked
            (A, B) pair, more for a sweep of pairs).
        lead: the number of leading batch axes.

    Returns:
        n, the number of nodes.

    Raises:
        ContourError: a shape is wrong (``SHAPE``) or the nodes are too few (``NODE_COUNT``).
    """
    shape = tuple(jnp.shape(vehicle.nodes))[lead:]
    if len(shape) != 2 or shape[1] != 2:
        raise ContourError(f"contour nodes must have shape (n, 2), got {shape}", ContourKind.SHAPE)
    n = int(shape[0])
    _check_count(n, "nodes")
    for name in ("k_long", "k_trans", "unloading", "node_class"):
        got = tuple(jnp.shape(getattr(vehicle, name)))[lead:]
        if got != (n,):
            raise ContourError(f"{name} needs one value per node ({n}), got shape {got}", ContourKind.SHAPE)
    for name in ("mass", "yaw_inertia"):
        got = tuple(jnp.shape(getattr(vehicle, name)))[lead:]
        if got != ():
            raise ContourError(f"{name} must be a scalar, got shape {got}", ContourKind.SHAPE)
    return n


#: The value checks of one vehicle, in order: (kind, message template); :func:`_vehicle_facts`
#: gives each one's (ok, values).
_VEHICLE_RULES = (
    (ContourKind.POLYGON, "contour nodes must be finite"),
    (ContourKind.VEHICLE, "mass must be positive and finite, got {!r}"),
    (ContourKind.VEHICLE, "yaw_inertia must be positive and finite, got {!r}"),
    (ContourKind.VEHICLE, "k_long must be positive and finite at every node, smallest is {!r} N/m"),
    (ContourKind.VEHICLE, "k_trans must be positive and finite at every node, smallest is {!r} N/m"),
    (ContourKind.VEHICLE, "unloading ratios must lie in (0, 1] at every node, got range [{!r}, {!r}]"),
)


def _vehicle_facts(v: Vehicle) -> list[tuple[jax.Array, tuple[jax.Array, ...]]]:
    """(ok, values shown) of each of :data:`_VEHICLE_RULES` for one vehicle (pure JAX)."""

    def positive(x):
        return jnp.all(jnp.isfinite(x) & (x > 0.0))

    return [
        (jnp.all(jnp.isfinite(v.nodes)), ()),
        (positive(v.mass), (v.mass,)),
        (positive(v.yaw_inertia), (v.yaw_inertia,)),
        (positive(v.k_long), (jnp.min(v.k_long),)),
        (positive(v.k_trans), (jnp.min(v.k_trans),)),
        (
            jnp.all((v.unloading > 0.0) & (v.unloading <= 1.0)),
            (jnp.min(v.unloading), jnp.max(v.unloading)),
        ),
    ]


def vehicle_checks(vehicle: Vehicle) -> None:
    """The value checks of one vehicle, traced (:func:`~jaxcrash.contour.checks.require`).

    Args:
        vehicle: the vehicle (concrete or traced).
    """
    for (kind, message), (ok, values) in zip(_VEHICLE_RULES, _vehicle_facts(vehicle)):
        require(ok, kind, message, *values)


def vehicle_pair_checks(vehicles: Vehicle) -> None:
    """The value checks of the stacked (A, B) vehicles, vmapped over the vehicle axis; a failure
    names the first vehicle at fault (``"vehicle B: mass must be ..."``).

    Args:
        vehicles: both vehicles, every field with a leading axis of 2.
    """
    facts = jax.vmap(_vehicle_facts)(vehicles)
    for (kind, message), (ok, values) in zip(_VEHICLE_RULES, facts):
        require_each(ok, kind, message, *values)


def validate(vehicle: Vehicle) -> Vehicle:
    """Check a vehicle made by hand: the shapes and node count (:func:`check_vehicle_shapes`),
    the values (:func:`vehicle_checks`: positive mass, inertia and stiffnesses, unloading ratios in
    (0, 1], finite nodes) and, with concrete nodes, a simple polygon.

    Args:
        vehicle: the vehicle.

    Returns:
        The vehicle, unchanged.

    Raises:
        ContourError: the first check that fails.
    """
    check_vehicle_shapes(vehicle)
    enforce(vehicle_checks, vehicle)
    if concrete(vehicle.nodes) and not is_simple_polygon(np.asarray(vehicle.nodes)):
        raise ContourError(
            "the contour is not a simple polygon (its edges intersect or a node repeats)", ContourKind.POLYGON
        )
    return vehicle


# --------------------------------------------------------------------------- construction


def _class_table(name, table, what):
    for cls in table or {}:
        if cls not in CLASS_NAMES:
            raise ContourError(
                f"unknown node class {cls!r} in {name}: choose from {', '.join(CLASS_NAMES)}",
                ContourKind.VEHICLE,
            )
    return {cls: tuple(float(v) for v in pair) for cls, pair in (table or {}).items()}


def tributary_length(nodes: ArrayLike) -> np.ndarray:
    """Each node's share of the closed contour: half the lengths of its two edges.

    Args:
        nodes: (n, 2), m.

    Returns:
        (n,) m.
    """
    nodes = np.asarray(nodes, dtype=float)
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
            raise ContourError(
                "front_stiffness given but the contour has no front nodes", ContourKind.VEHICLE
            )
        k[front, 0] = _positive("front_stiffness", front_stiffness) / int(np.sum(front))
    if isinstance(unloading, Mapping):
        ratios = np.ones(5)
        for name, value in unloading.items():
            if name not in CLASS_NAMES:
                raise ContourError(
                    f"unknown node class {name!r} in unloading: choose from {', '.join(CLASS_NAMES)}",
                    ContourKind.VEHICLE,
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

    Args:
        length: m.
        width: m.
        mass: kg.
        yaw_inertia: kg·m² (default m(L² + W²)/12).
        corner_radius: m, in [0, min(L, W)/2].
        cg_from_front: the CG's distance behind the front, m (default L/2).
        n_nodes: the number of contour nodes.
        stiffness: (k_long, k_trans) N/m per node, by class name.
        stiffness_per_metre: (k_long, k_trans) N/m per metre of contour, by class name.
        front_stiffness: the front class's total longitudinal stiffness, N/m.
        unloading: γ² for every node, or by class name.
        axles: the front and rear axle's distances behind the front, m (wheel nodes).
        wheel_radius: m, the reach of the wheel nodes about each axle.

    Returns:
        The vehicle.

    Raises:
        ContourError: a bad dimension or value (``VEHICLE``), too few nodes (``NODE_COUNT``).
    """
    length = _positive("length", length)
    width = _positive("width", width)
    mass = _positive("mass", mass)
    radius = float(corner_radius)
    if not 0.0 <= radius <= 0.5 * min(length, width):
        raise ContourError(
            f"corner_radius must lie in [0, min(L, W)/2] = [0, {0.5 * min(length, width)}] m, got {radius}",
            ContourKind.VEHICLE,
        )
    front_x = 0.5 * length if cg_from_front is None else float(cg_from_front)
    if not 0.0 < front_x < length:
        raise ContourError(
            f"cg_from_front must lie inside the vehicle (0, {length}) m, got {front_x}", ContourKind.VEHICLE
        )
    n_nodes = int(n_nodes)
    # The contour keeps the outline only if each side (front, rear, left, right, each with half
    # of its corner arcs) carries at least 2 nodes; nodes evenly spaced at most half the shortest
    # side apart guarantee it (a stretch of two spacings holds two of them).
    perimeter = 2.0 * (length + width) - (8.0 - 2.0 * np.pi) * radius
    shortest = min(length, width) - (2.0 - 0.5 * np.pi) * radius
    needed = math.ceil(2.0 * perimeter / shortest)
    if n_nodes < needed:
        raise ContourError(
            f"n_nodes = {n_nodes} is too few for the {length:g} × {width:g} m outline: each side "
            f"(front, rear, left, right, with half of each corner arc) needs 2 nodes, so nodes at most "
            f"half the shortest side ({shortest:.3g} m) apart along the {perimeter:.3g} m perimeter; "
            f"give n_nodes >= {needed}",
            ContourKind.NODE_COUNT,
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
                f"wheel_radius {wheel_radius:g} m: the wheels about the axles at {front:g} and {rear:g} m "
                f"behind the front must lie within the length {length:g} m and apart "
                f"(each overhang >= wheel_radius, the wheelbase >= 2 wheel_radius)",
                ContourKind.VEHICLE,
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


def check_axles(axles: ArrayLike | Sequence[float], length: float) -> tuple[float, float]:
    """The axles of a vehicle ``length`` long, checked: 0 <= front < rear <= length.

    Args:
        axles: (front, rear), their distances behind the front (m).
        length: m.

    Returns:
        (front, rear) as floats.

    Raises:
        ContourError: a bad shape (``SHAPE``) or an axle off the vehicle (``VEHICLE``).
    """
    values = np.asarray(axles, dtype=float)
    if values.shape != (2,):
        raise ContourError(
            f"axles must be (front, rear) distances behind the front, got shape {values.shape}",
            ContourKind.SHAPE,
        )
    front, rear = float(values[0]), float(values[1])
    if not 0.0 <= front < rear <= length:
        raise ContourError(
            f"axles (front, rear) must lie behind the front and within the length, "
            f"0 <= front < rear <= {length:g} m, got ({front:g}, {rear:g}) m",
            ContourKind.VEHICLE,
        )
    return front, rear


def classify_polygon(nodes: ArrayLike) -> np.ndarray:
    """Classes for a free polygon from position in its bounding box: with u, w the coordinates
    scaled to [−1, 1] over the box, corner if |u| > 0.8 and |w| > 0.8, else front (u > 0.8),
    rear (u < −0.8) or side.

    Args:
        nodes: (n, 2).

    Returns:
        (n,) class indices (``CLASS_NAMES``).
    """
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
    front_stiffness and unloading as in :func:`vehicle_from_dimensions`; yaw inertia defaults to
    m(L² + W²)/12 of the bounding box. At least ``MIN_NODES`` points, a simple polygon with the CG
    inside.

    Args:
        points: the polygon's vertices (n, 2), m.
        mass: kg.
        yaw_inertia: kg·m² (default from the bounding box).
        cg: the CG in the points' frame (default the area centroid).
        node_class: one class index per point (default :func:`classify_polygon`).
        stiffness: (k_long, k_trans) N/m per node, by class name.
        stiffness_per_metre: (k_long, k_trans) N/m per metre of contour, by class name.
        front_stiffness: the front class's total longitudinal stiffness, N/m.
        unloading: γ² for every node, or by class name.

    Returns:
        The vehicle.

    Raises:
        ContourError: a bad outline or value (its ``kind`` says which).
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ContourError(f"contour points must have shape (n, 2), got {pts.shape}", ContourKind.SHAPE)
    _check_count(len(pts), "points")
    if not np.all(np.isfinite(pts)):
        raise ContourError("contour points must be finite", ContourKind.POLYGON)
    if not is_simple_polygon(pts):
        raise ContourError(
            "the contour is not a simple polygon (its edges intersect or a point repeats)",
            ContourKind.POLYGON,
        )
    mass = _positive("mass", mass)
    classes = classify_polygon(pts) if node_class is None else np.asarray(node_class, dtype=int)
    if classes.shape != (len(pts),) or np.any((classes < 0) | (classes >= len(CLASS_NAMES))):
        raise ContourError(
            f"node_class needs one class index in 0..4 per point ({len(pts)})", ContourKind.VEHICLE
        )
    if signed_area(pts) < 0.0:
        pts, classes = pts[::-1].copy(), classes[::-1].copy()
    centre = polygon_centroid(pts) if cg is None else np.asarray(cg, dtype=float)
    if not bool(point_in_polygon(centre, pts)):
        raise ContourError(f"the CG {tuple(centre)} lies outside the contour", ContourKind.POLYGON)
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
    """The vehicle reflected y → −y (node order reversed to stay counter-clockwise).

    Args:
        vehicle: the vehicle.

    Returns:
        Its mirror image.
    """
    flip = lambda a: jnp.flip(a, axis=0)
    return vehicle._replace(
        nodes=flip(vehicle.nodes * jnp.array([1.0, -1.0], dtype=vehicle.nodes.dtype)),
        node_class=flip(vehicle.node_class),
        k_long=flip(vehicle.k_long),
        k_trans=flip(vehicle.k_trans),
        unloading=flip(vehicle.unloading),
    )
