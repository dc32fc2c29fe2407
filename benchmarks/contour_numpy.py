"""Benchmark baseline: the two-vehicle contour collision of ``jaxcrash.contour.collision`` in NumPy.

The same algorithm as :func:`jaxcrash.contour.collision.simulate`, stage for stage (see that
module's docstring), written the straightforward way: a Python loop over time steps, each stage
vectorised over the contour nodes with NumPy, no JAX. Per step:

(1) the reference contours in the global frame; point in polygon (crossing number) or on its
    boundary, both ways;
(4) from each intruding node a ray along ∓PDOF (the last step's) out of the other contour:
    intrusion, partner edge and λ;
(5) the least of the four line roots of the bilinear congruence equation (pressure), the
    engagement-weighted blend of both vehicles' quadratures, the partners' deflections
    scatter-maxed onto their edges' nodes, the rods' drag (closed-form fixed point, n × n) and
    their force by virtual work;
(2) the impact centre (centre of the nodal forces, else the intruders' centroid) and the impact
    plane (stiffness-weighted face normals);
(3) the PDOF in the friction cone;
(6) tyre forces on the friction circle (``jaxcrash.contour.tyres``), kick–drift–kick leapfrog,
    crush histories, rest masking, trapezoidal energy accumulation; ΔV and Δω at the sample
    after the last contact.

It exists to keep the benchmark honest (``tests/test_contour_numpy_baseline.py`` checks that it
agrees with the JAX simulation to ~1e-9 in float64), and as the baseline of
``benchmarks/contour.py``. The scenario is the same ``Scenario`` pytree with NumPy leaves
(``jax.tree_util.tree_map(np.asarray, sc)``); any object with the same attribute names works,
so this module imports nothing but NumPy.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# The constants of jaxcrash.contour.collision and .tyres (repeated so this module needs no JAX;
# the baseline test checks they agree).
ROD_TOLERANCE = 0.1
FRICTION_SPEED = 0.5
PLANE_RELAXATION_S = 1e-3
REST_SPEED = 0.05
SLIP_SPEED = 0.05


class NumpyRun(NamedTuple):
    """As ``jaxcrash.contour.collision.CollisionRun`` (same shapes and meanings), without the
    per-node deflection history."""

    time: np.ndarray
    position: np.ndarray
    heading: np.ndarray
    velocity: np.ndarray
    yaw_rate: np.ndarray
    acceleration: np.ndarray
    yaw_acceleration: np.ndarray
    contact_force: np.ndarray
    impact_centre: np.ndarray
    pdof: np.ndarray
    in_contact: np.ndarray
    done: np.ndarray
    kinetic_energy: np.ndarray
    tyre_energy: np.ndarray
    absorbed_energy: np.ndarray
    recovered_energy: np.ndarray
    friction_energy: np.ndarray
    stored_energy: np.ndarray
    max_deflection: np.ndarray
    residual_crush: np.ndarray
    residual_direction: np.ndarray
    delta_v: np.ndarray
    delta_omega: np.ndarray
    end_time: float


# --------------------------------------------------------------------------- geometry


def _next(x):
    """x shifted by one node, the next node's value at each (np.roll(x, -1, axis=0) without its
    generic overhead, which dominates on arrays of 50)."""
    return np.concatenate([x[1:], x[:1]])


def _prev(x):
    """The previous node's value at each (np.roll(x, 1, axis=0))."""
    return np.concatenate([x[-1:], x[:-1]])


def _rotate(theta, points):
    c, s = np.cos(theta), np.sin(theta)
    return np.stack(
        [c * points[..., 0] - s * points[..., 1], s * points[..., 0] + c * points[..., 1]], axis=-1
    )


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _perp(v):
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _unit(v, fallback):
    norm2 = np.sum(v**2, axis=-1, keepdims=True)
    ok = norm2 > 0.0
    return np.where(ok, v / np.sqrt(np.where(ok, norm2, 1.0)), fallback)


def _outward_normals(nodes):
    chord = _next(nodes) - _prev(nodes)
    return _unit(np.stack([chord[:, 1], -chord[:, 0]], axis=-1), np.zeros_like(nodes))


def _in_or_on(points, polygon):
    """Point in polygon (crossing number) or on its boundary (within 1e-9 of its size), for every
    point (n, 2) against the polygon's edges (m, 2): (n,) bool."""
    ax, ay = polygon[:, 0], polygon[:, 1]
    bx, by = _next(ax), _next(ay)
    ex, ey = bx - ax, by - ay
    ox, oy = points[:, None, 0] - ax, points[:, None, 1] - ay
    # Straddling by the vertices' own y, as the JAX step: a vertex compares one number for both
    # of its edges, so a ray through it counts once (a_y + e_y can round away from b_y).
    straddle = (ay > points[:, None, 1]) != (by > points[:, None, 1])
    cross = ex * oy - ey * ox
    inside = np.sum(straddle & (cross * ey > 0.0), axis=-1) % 2 == 1  # x < x_a + o_y·e_x/e_y
    length2 = ex**2 + ey**2
    along = ox * ex + oy * ey
    tolerance = 1e-9 * np.max(np.abs(polygon))
    on_edge = (np.abs(cross) <= tolerance * np.sqrt(length2)) & (along >= 0.0) & (along <= length2)
    return inside | np.any(on_edge, axis=-1)


def _ray_exit(points, direction, polygon):
    """For every point (n, 2): the distance along ``direction`` to the polygon's boundary, the
    edge crossed and λ ∈ [0, 1] along it; (n,) each."""
    ax, ay = polygon[:, 0], polygon[:, 1]
    ex, ey = _next(ax) - ax, _next(ay) - ay
    dx, dy = direction[0], direction[1]
    denominator = dx * ey - dy * ex
    ok = np.abs(denominator) > 1e-7 * np.sqrt(ex**2 + ey**2)
    inverse = 1.0 / np.where(ok, denominator, 1.0)
    ox, oy = ax - points[:, None, 0], ay - points[:, None, 1]  # (n, m)
    t = (ox * ey - oy * ex) * inverse
    lam = (ox * dy - oy * dx) * inverse
    hit = ok & (t >= 0.0) & (lam >= -1e-9) & (lam <= 1.0 + 1e-9)
    t = np.where(hit, t, np.inf)
    index = np.argmin(t, axis=-1)
    rows = np.arange(len(points))
    distance = t[rows, index]
    return np.where(np.isfinite(distance), distance, 0.0), index, np.clip(lam[rows, index], 0.0, 1.0)


# --------------------------------------------------------------------------- nodes


def _ratio(numerator, denominator):
    """numerator/denominator, 0 where the denominator is 0."""
    return numerator / denominator if denominator != 0.0 else 0.0 * numerator


def _pair_pressure(h, *, c_node, set_node, u_node, c_partner, set_partner, u_partner):
    slopes = np.stack(
        [
            c_node + c_partner,
            c_node + u_partner * c_partner,
            u_node * c_node + c_partner,
            u_node * c_node + u_partner * c_partner,
        ]
    )
    offsets = np.stack([0.0 * h, set_partner, set_node, set_node + set_partner])
    p = np.maximum(np.min((h - offsets) / slopes, axis=0), 0.0)
    d_node = np.maximum(p * c_node, set_node + u_node * p * c_node)
    d_partner = np.maximum(p * c_partner, set_partner + u_partner * p * c_partner)
    return p, d_node, d_partner


class _Side(NamedTuple):
    points: np.ndarray
    compliance: np.ndarray
    width: np.ndarray
    permanent_set: np.ndarray
    unloading: np.ndarray
    k_d: np.ndarray
    share: np.ndarray


def _side(vehicle, *, position, heading, x_max, d):
    points = position + _rotate(heading, vehicle.nodes)
    local = _rotate(-heading, d)
    k_d = 1.0 / (local[0] ** 2 / vehicle.k_long + local[1] ** 2 / vehicle.k_trans)
    chord = _next(points) - _prev(points)
    width = 0.5 * np.abs(chord @ _perp(d))
    share = 0.5 * np.linalg.norm(chord, axis=-1)
    compliance = np.maximum(width, 0.1 * share) / k_d
    return _Side(points, compliance, width, (1.0 - vehicle.unloading) * x_max, vehicle.unloading, k_d, share)


def _interpolate(values, edge, lam):
    return (1.0 - lam) * values[edge] + lam * _next(values)[edge]


def _pairs(side, other, inside, direction):
    """Stage (4)–(5) for one vehicle's nodes, all at once: force (N), own and partner deflection,
    partner edge and λ, stored energy, engagement (0 to 1)."""
    h, edge, lam = _ray_exit(side.points, direction, other.points)
    c_p, s_p, u_p = (
        _interpolate(v, edge, lam) for v in (other.compliance, other.permanent_set, other.unloading)
    )
    c, s, u, w = side.compliance, side.permanent_set, side.unloading, side.width
    p, d_node, d_partner = _pair_pressure(
        np.where(inside, h, 0.0),
        c_node=c,
        set_node=s,
        u_node=u,
        c_partner=c_p,
        set_partner=s_p,
        u_partner=u_p,
    )
    p = np.where(inside, p, 0.0)
    stored = 0.5 * w * (u * c + u_p * c_p) * p**2
    bearing = inside & (w > 0.0)
    engaged = np.where(bearing, np.minimum(h, w) / side.share, 0.0)
    return (
        p * w,
        np.where(bearing, d_node, 0.0),
        np.where(bearing, d_partner, 0.0),
        edge,
        lam,
        stored,
        engaged,
    )


def _partner_deflection(n_nodes, edge, lam, deflection):
    """Partner deflections scatter-maxed onto both nodes of their edges: all of it on the nearer,
    2·min(λ, 1 − λ) of it on the farther."""
    near_weight = np.clip(2.0 * (1.0 - lam), 0.0, 1.0)
    far_weight = np.clip(2.0 * lam, 0.0, 1.0)
    out = np.zeros(n_nodes, deflection.dtype)
    np.maximum.at(out, edge, near_weight * deflection)
    np.maximum.at(out, (edge + 1) % n_nodes, far_weight * deflection)
    return out


def _rod_drag(side, deflection, direction, tolerance):
    """The rods' fixed point in closed form: node i dragged to δ_j − G_ji, G_ji the least sum of
    allowed lags from j to i around the contour either way, the largest over all j (n × n)."""
    rod = _next(side.points) - side.points
    length2 = np.sum(rod**2, axis=-1)
    b = rod @ direction
    root = np.sqrt(b**2 + (2.0 * tolerance + tolerance**2) * length2)
    lag_next = root - b
    lag_prev = root + b
    n = deflection.shape[0]
    forward = np.concatenate([[0.0], np.cumsum(lag_next)])
    backward = np.concatenate([[0.0], np.cumsum(lag_prev)])
    j, i = np.arange(n)[:, None], np.arange(n)[None, :]
    up = np.where(i >= j, forward[i] - forward[j], forward[n] - (forward[j] - forward[i]))
    down = np.where(j >= i, backward[j] - backward[i], backward[n] - (backward[i] - backward[j]))
    return np.maximum(deflection, np.max(deflection[:, None] - np.minimum(up, down), axis=0))


def _spring(side, deflection):
    """The bilinear spring force at a deflection."""
    return np.minimum(
        side.k_d * deflection, side.k_d / side.unloading * np.maximum(deflection - side.permanent_set, 0.0)
    )


def _rods(
    side_a, side_b, *, deflection_a, deflection_b, direction, tolerance, pressure_force, work_a, work_b
):
    results = []
    for side, deflection, sign, work in (
        (side_a, deflection_a, 1.0, work_a),
        (side_b, deflection_b, -1.0, work_b),
    ):
        dragged = _rod_drag(side, deflection, sign * direction, tolerance)
        before, after = _spring(side, deflection), _spring(side, dragged)
        share = _ratio(work, work_a + work_b) if pressure_force > 0.0 else 0.0
        stored = 0.5 * side.unloading * (after**2 - before**2) / side.k_d
        results.append((share * np.sum(after - before), np.sum(stored), dragged))
    (fa, sa, da), (fb, sb, db) = results
    return fa + fb, sa + sb, da, db


def _velocity_at(position, velocity, yaw_rate, point):
    return velocity + yaw_rate * _perp(point - position)


def _contact(sc, normals, *, pos, heading, vel, yaw, x_a, x_b, last_normal, last_direction, blend, tolerance):
    """Stages (1)–(5). ``normals``: each vehicle's outward node normals in its own frame."""
    va, vb = sc.vehicle_a, sc.vehicle_b
    points_a = pos[0] + _rotate(heading[0], va.nodes)
    points_b = pos[1] + _rotate(heading[1], vb.nodes)
    inside_a = _in_or_on(points_a, points_b)  # (1)
    inside_b = _in_or_on(points_b, points_a)
    any_inside = bool(np.any(inside_a) or np.any(inside_b))
    # (4)–(5) along the last step's PDOF.
    push = last_direction
    side_a = _side(va, position=pos[0], heading=heading[0], x_max=x_a, d=push)
    side_b = _side(vb, position=pos[1], heading=heading[1], x_max=x_b, d=push)
    force_a, own_a, partner_a, edge_a, lam_a, stored_a, engaged_a = _pairs(side_a, side_b, inside_a, -push)
    force_b, own_b, partner_b, edge_b, lam_b, stored_b, engaged_b = _pairs(side_b, side_a, inside_b, push)
    power_a, power_b = np.sum(engaged_a) ** 4, np.sum(engaged_b) ** 4
    weight_a = _ratio(power_a, power_a + power_b)
    weight_b = _ratio(power_b, power_a + power_b)
    pressure_force = weight_a * np.sum(force_a) + weight_b * np.sum(force_b)
    # (2) the centre of the nodal forces at their contact points, else the intruders' centroid.
    contact_a = side_a.points - own_a[:, None] * push
    contact_b = side_b.points + own_b[:, None] * push
    if pressure_force > 0.0:
        centre = _ratio((weight_a * force_a) @ contact_a + (weight_b * force_b) @ contact_b, pressure_force)
    else:
        centre = _ratio(
            inside_a.astype(points_a.dtype) @ points_a + inside_b.astype(points_b.dtype) @ points_b,
            np.sum(inside_a) + np.sum(inside_b),
        )
    face_a = _unit(force_a @ _rotate(heading[0], normals[0]), np.zeros(2, points_a.dtype))
    face_b = _unit(force_b @ _rotate(heading[1], normals[1]), np.zeros(2, points_b.dtype))
    stiff_a = _ratio(force_a @ (va.k_long / side_a.share), np.sum(force_a))
    stiff_b = _ratio(force_b @ (vb.k_long / side_b.share), np.sum(force_b))
    raw_normal = _unit(stiff_a * face_a - stiff_b * face_b, last_normal)
    normal = _unit(last_normal + blend * (raw_normal - last_normal), raw_normal)  # relaxed
    # (3) the PDOF in the friction cone.
    tangent = _perp(normal)
    relative = _velocity_at(pos[0], vel[0], yaw[0], centre) - _velocity_at(pos[1], vel[1], yaw[1], centre)
    v_n, v_t = relative @ normal, relative @ tangent
    mu = sc.contact_friction
    slope = np.clip(v_t / max(abs(v_n), FRICTION_SPEED), -mu, mu)
    direction = _unit(normal + slope * tangent, normal) if any_inside else last_direction
    # Deflections: an intruding node's own, else the partner points' on its edges; then the rods.
    deflection_a = np.where(inside_a, own_a, _partner_deflection(len(va.nodes), edge_b, lam_b, partner_b))
    deflection_b = np.where(inside_b, own_b, _partner_deflection(len(vb.nodes), edge_a, lam_a, partner_a))
    force_rods, stored_rods, deflection_a, deflection_b = _rods(
        side_a,
        side_b,
        deflection_a=deflection_a,
        deflection_b=deflection_b,
        direction=push,
        tolerance=tolerance,
        pressure_force=pressure_force,
        work_a=weight_a * np.sum(own_a * force_a) + weight_b * np.sum(partner_b * force_b),
        work_b=weight_a * np.sum(partner_a * force_a) + weight_b * np.sum(own_b * force_b),
    )
    magnitude = pressure_force + force_rods if any_inside else 0.0
    stored = weight_a * np.sum(stored_a) + weight_b * np.sum(stored_b) + stored_rods if any_inside else 0.0
    return dict(
        force_on_b=magnitude * direction,
        centre=centre,
        direction=direction,
        push=push,
        normal=normal,
        in_contact=any_inside and magnitude > 0.0,
        stored=stored,
        deflection_a=deflection_a,
        deflection_b=deflection_b,
    )


# --------------------------------------------------------------------------- tyres


def _friction_circle_force(u, capacity, braking, slip_speed):
    ux, uy = u[..., 0], u[..., 1]
    vs2 = slip_speed**2
    q = np.sqrt(ux**2 + uy**2 + vs2)
    r = np.sqrt(uy**2 + vs2)
    braked = braking * capacity / q
    fbx, fby = -braked * ux, -braked * uy
    room = capacity * np.sqrt((1.0 - braking**2) * ux**2 + uy**2 + vs2) / q - np.abs(fby)
    fy = fby - np.maximum(room, 0.0) * uy / r
    return np.stack([fbx, fy], axis=-1)


def _tyre_forces(tyres, velocity, yaw_rate, heading, *, slip_speed):
    """Force (2,) global and moment about the CG of the road on one vehicle."""
    r = tyres.wheels
    u = _rotate(-heading, velocity) + yaw_rate * np.stack([-r[:, 1], r[:, 0]], axis=-1)
    force = _friction_circle_force(u, tyres.mu * tyres.normal_load, tyres.braking, slip_speed)
    moment = np.sum(r[:, 0] * force[:, 1] - r[:, 1] * force[:, 0])
    return _rotate(heading, np.sum(force, axis=0)), moment


# --------------------------------------------------------------------------- the step


def _loads(
    sc,
    normals,
    *,
    pos,
    heading,
    vel,
    yaw,
    x_a,
    x_b,
    last_normal,
    last_direction,
    blend,
    tolerance,
    active,
    slip_speed,
):
    contact = _contact(
        sc,
        normals,
        pos=pos,
        heading=heading,
        vel=vel,
        yaw=yaw,
        x_a=x_a,
        x_b=x_b,
        last_normal=last_normal,
        last_direction=last_direction,
        blend=blend,
        tolerance=tolerance,
    )
    force_b = contact["force_on_b"] if active else np.zeros_like(contact["force_on_b"])
    contact["force_on_b"] = force_b
    arm_a = contact["centre"] - pos[0]
    arm_b = contact["centre"] - pos[1]
    tyre_a, moment_a = _tyre_forces(sc.tyres_a, vel[0], yaw[0], heading[0], slip_speed=slip_speed)
    tyre_b, moment_b = _tyre_forces(sc.tyres_b, vel[1], yaw[1], heading[1], slip_speed=slip_speed)
    tyres = np.stack([tyre_a, tyre_b])
    tyre_moments = np.array([moment_a, moment_b])
    forces = np.stack([-force_b, force_b]) + tyres
    moments = np.array([_cross(arm_a, -force_b), _cross(arm_b, force_b)]) + tyre_moments
    return forces, moments, contact, tyres, tyre_moments


def _powers(contact, *, tyres, tyre_moments, pos, vel, yaw):
    centre, normal, force = contact["centre"], contact["normal"], contact["force_on_b"]
    relative = _velocity_at(pos[0], vel[0], yaw[0], centre) - _velocity_at(pos[1], vel[1], yaw[1], centre)
    tangent = _perp(normal)
    tyre_power = [-(tyres[i] @ vel[i]) - tyre_moments[i] * yaw[i] for i in range(2)]
    return np.array(
        [(force @ normal) * (relative @ normal), (force @ tangent) * (relative @ tangent), *tyre_power]
    )


def _advance(x_max, directions, *, deflection, local_direction, active):
    if not active:
        return x_max, directions
    grow = deflection > x_max
    return np.maximum(x_max, deflection), np.where(grow[:, None], local_direction, directions)


def _accumulate(energy, power, old_power, dt):
    deform, old = power[0], old_power[0]
    return energy + 0.5 * dt * np.concatenate(
        [
            [max(deform, 0.0) + max(old, 0.0), max(-deform, 0.0) + max(-old, 0.0)],
            power[1:] + old_power[1:],
        ]
    )


def simulate_numpy(sc, *, dt, steps, rod_tolerance=ROD_TOLERANCE, slip_speed=SLIP_SPEED) -> NumpyRun:
    """Run ``steps`` leapfrog steps of the scenario ``sc`` (a ``Scenario`` with NumPy leaves), as
    :func:`jaxcrash.contour.collision.simulate` does (no input checks here). Histories have
    ``steps + 1`` samples, t = 0 first; every step is computed, as in the JAX ``lax.scan`` (the
    bodies are frozen once at rest); ΔV and Δω are taken at the sample after the last contact."""
    va, vb = sc.vehicle_a, sc.vehicle_b
    dtype = np.asarray(va.nodes).dtype
    dt = dtype.type(dt)
    tolerance = dtype.type(rod_tolerance)
    slip_speed = dtype.type(slip_speed)
    masses = np.array([va.mass, vb.mass], dtype)
    inertias = np.array([va.yaw_inertia, vb.yaw_inertia], dtype)
    normals = (_outward_normals(va.nodes), _outward_normals(vb.nodes))
    initial_pos = np.stack([sc.initial_a.position, sc.initial_b.position]).astype(dtype)
    initial_heading = np.array([sc.initial_a.heading, sc.initial_b.heading], dtype)
    initial_vel = np.stack([sc.initial_a.velocity, sc.initial_b.velocity]).astype(dtype)
    initial_yaw = np.array([sc.initial_a.yaw_rate, sc.initial_b.yaw_rate], dtype)

    n = len(va.nodes)
    shapes = dict(
        position=(2, 2),
        heading=(2,),
        velocity=(2, 2),
        yaw_rate=(2,),
        acceleration=(2, 2),
        yaw_acceleration=(2,),
        contact_force=(2,),
        impact_centre=(2,),
        pdof=(),
        kinetic_energy=(2,),
        tyre_energy=(2,),
        absorbed_energy=(),
        recovered_energy=(),
        friction_energy=(),
        stored_energy=(),
    )
    history = {key: np.zeros((steps + 1, *shape), dtype) for key, shape in shapes.items()}
    history["in_contact"] = np.zeros(steps + 1, bool)
    history["done"] = np.zeros(steps + 1, bool)

    def record(i, *, pos, heading, vel, yaw, accel, alpha, energy, done, contact, live):
        history["position"][i], history["heading"][i] = pos, heading
        history["velocity"][i], history["yaw_rate"][i] = vel, yaw
        history["acceleration"][i], history["yaw_acceleration"][i] = accel, alpha
        history["contact_force"][i] = contact["force_on_b"] if live else 0.0
        history["impact_centre"][i] = contact["centre"]
        in_contact = live and contact["in_contact"]
        history["pdof"][i] = (
            np.arctan2(contact["direction"][1], contact["direction"][0]) if in_contact else np.nan
        )
        history["in_contact"][i], history["done"][i] = in_contact, done
        history["kinetic_energy"][i] = 0.5 * masses * np.sum(vel**2, axis=-1) + 0.5 * inertias * yaw**2
        history["tyre_energy"][i] = energy[3:]
        history["absorbed_energy"][i], history["recovered_energy"][i], history["friction_energy"][i] = energy[
            :3
        ]
        history["stored_energy"][i] = contact["stored"] if live else 0.0

    pos, heading, vel, yaw = initial_pos, initial_heading, initial_vel, initial_yaw
    x_a, x_b = np.zeros(n, dtype), np.zeros(len(vb.nodes), dtype)
    dir_a = np.tile(np.array([-1.0, 0.0], dtype), (n, 1))
    dir_b = np.tile(np.array([-1.0, 0.0], dtype), (len(vb.nodes), 1))
    first_normal = _unit(pos[1] - pos[0], np.array([1.0, 0.0], dtype))
    forces, moments, contact, tyres, tyre_moments = _loads(
        sc,
        normals,
        pos=pos,
        heading=heading,
        vel=vel,
        yaw=yaw,
        x_a=x_a,
        x_b=x_b,
        last_normal=first_normal,
        last_direction=first_normal,
        blend=1.0,
        tolerance=tolerance,
        active=True,
        slip_speed=slip_speed,
    )
    power = _powers(contact, tyres=tyres, tyre_moments=tyre_moments, pos=pos, vel=vel, yaw=yaw)
    accel, alpha = forces / masses[:, None], moments / inertias
    normal, direction, engaged, done = contact["normal"], contact["direction"], contact["in_contact"], False
    relaxed = min(dt / PLANE_RELAXATION_S, 1.0)  # the impact plane's blend per step once engaged
    energy = np.zeros(5, dtype)
    record(
        0,
        pos=pos,
        heading=heading,
        vel=vel,
        yaw=yaw,
        accel=accel,
        alpha=alpha,
        energy=energy,
        done=done,
        contact=contact,
        live=True,
    )

    for i in range(1, steps + 1):
        live = not done
        # Kick (half), drift.
        half_v = vel + 0.5 * dt * accel
        half_w = yaw + 0.5 * dt * alpha
        moved_pos = pos + dt * half_v
        moved_heading = heading + dt * half_w
        forces, moments, contact, tyres, tyre_moments = _loads(
            sc,
            normals,
            pos=moved_pos,
            heading=moved_heading,
            vel=half_v,
            yaw=half_w,
            x_a=x_a,
            x_b=x_b,
            last_normal=normal,
            last_direction=direction,
            blend=relaxed if engaged else 1.0,
            tolerance=tolerance,
            active=live,
            slip_speed=slip_speed,
        )
        new_accel = forces / masses[:, None]
        new_alpha = moments / inertias
        # Kick (half).
        new_vel = half_v + 0.5 * dt * new_accel
        new_yaw = half_w + 0.5 * dt * new_alpha
        if live:
            new_power = _powers(
                contact, tyres=tyres, tyre_moments=tyre_moments, pos=moved_pos, vel=new_vel, yaw=new_yaw
            )
            in_contact = contact["in_contact"]
            x_a, dir_a = _advance(
                x_a,
                dir_a,
                deflection=contact["deflection_a"],
                local_direction=_rotate(-moved_heading[0], -contact["push"]),
                active=in_contact,
            )
            x_b, dir_b = _advance(
                x_b,
                dir_b,
                deflection=contact["deflection_b"],
                local_direction=_rotate(-moved_heading[1], contact["push"]),
                active=in_contact,
            )
            done = (
                not in_contact
                and bool(np.all(np.sqrt(np.sum(new_vel**2, axis=-1)) < REST_SPEED))
                and bool(np.all(np.abs(new_yaw) < REST_SPEED))
            )  # at rest
            energy = _accumulate(energy, new_power, power, dt)
            pos, heading, vel, yaw = moved_pos, moved_heading, new_vel, new_yaw
            accel, alpha, power = new_accel, new_alpha, new_power
            normal, direction, engaged = contact["normal"], contact["direction"], in_contact
        else:  # frozen
            accel, alpha, power = np.zeros_like(accel), np.zeros_like(alpha), np.zeros_like(power)
        record(
            i,
            pos=pos,
            heading=heading,
            vel=vel,
            yaw=yaw,
            accel=accel,
            alpha=alpha,
            energy=energy,
            done=done,
            contact=contact,
            live=live,
        )

    time = dt * np.arange(steps + 1, dtype=dtype)
    # The impact ends at the sample after the last contact (still in contact at the end: NaN).
    contact = history["in_contact"]
    ended = bool(np.any(contact) and not contact[-1])
    end = steps + 1 - int(np.argmax(contact[::-1])) if ended else steps
    end_time = float(time[end]) if ended else float("nan")
    x_max = np.stack([x_a, x_b])
    return NumpyRun(
        time=time,
        **history,
        max_deflection=x_max,
        residual_crush=np.stack([(1.0 - va.unloading) * x_a, (1.0 - vb.unloading) * x_b]),
        residual_direction=np.stack([dir_a, dir_b]),
        delta_v=history["velocity"][end] - history["velocity"][0],
        delta_omega=history["yaw_rate"][end] - history["yaw_rate"][0],
        end_time=end_time,
    )


__all__ = ["NumpyRun", "simulate_numpy"]
