"""Contour layer: the reduced-order 2D lumped-mass contour model, MODELS.md §3.4 (issue 5).

``geometry``: rotation, point in polygon, normals, the polygon checks and the explicit stability
bound; ``leapfrog``: the rigid-body state and integrator step (3.161) both runs share, and
``energy_error``; ``vehicle``: the contour vehicle (nodes, classes, per-node stiffness and
unloading ratio); ``tyres``: tyre–road forces (friction circle); ``barrier``: one vehicle against a
rigid wall; ``collision``: two vehicles; ``from_test``: a contour vehicle from a test header (the
one module here that reads through ``jaxcrash.io``); ``checks``: the error type
(:class:`ContourError`, with a :class:`ContourKind`) and the value checks that hold under jit and
vmap (``checked``, ``checked_vmap``). Pure JAX otherwise, no I/O.
"""

from .barrier import BarrierRun, energy_error, simulate_barrier, stable_time_step
from .checks import ContourError, ContourKind, checked, checked_vmap
from .collision import (
    Body,
    CollisionRun,
    Scenario,
    body,
    collision_time_step_bound,
    deformed_contour,
    point_acceleration,
    scenario,
    simulate,
)
from .from_test import vehicle_from_test
from .tyres import Tyres, no_tyres, tyre_forces, tyres_at_axles
from .vehicle import (
    CLASS_NAMES,
    Vehicle,
    point_in_polygon,
    vehicle_from_dimensions,
    vehicle_from_polygon,
)

__all__ = [
    "CLASS_NAMES",
    "BarrierRun",
    "Body",
    "CollisionRun",
    "ContourError",
    "ContourKind",
    "Scenario",
    "Tyres",
    "Vehicle",
    "body",
    "checked",
    "checked_vmap",
    "collision_time_step_bound",
    "deformed_contour",
    "energy_error",
    "no_tyres",
    "point_acceleration",
    "point_in_polygon",
    "scenario",
    "simulate",
    "simulate_barrier",
    "stable_time_step",
    "tyre_forces",
    "tyres_at_axles",
    "vehicle_from_dimensions",
    "vehicle_from_polygon",
    "vehicle_from_test",
]
