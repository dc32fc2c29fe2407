"""Limits of the contour model's inputs, each class of bad input refused by its cause with one
line naming the key (library: ContourError; scenario files: ScenarioError, and through the
command line exit status 2): contours too coarse for their outline or too fine for the n² step,
the simple-polygon test's memory, step counts and history memory, geometry that puts wheels off
the vehicle, masses and speeds out of range, and time steps a contact could pass through."""

from __future__ import annotations

import math
import os
import re
import tracemalloc

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from data_root import nhtsa_test_dir
from hypothesis import given, settings
from hypothesis import strategies as st
from test_cli_simulate import _vehicle_b, small

from jaxcrash.app.cli import main
from jaxcrash.app.scenarios import ScenarioError, load_scenario, run_scenario, run_sweep
from jaxcrash.contour import (
    ContourError,
    ContourKind,
    body,
    checked,
    checked_vmap,
    scenario,
    simulate_barrier,
    tyres_at_axles,
    vehicle_from_dimensions,
    vehicle_from_polygon,
)
from jaxcrash.contour.collision import (
    MAX_NODES,
    MAX_STEP_TRAVEL,
    check_node_count,
    check_scenario,
    check_sweep,
    collision_time_step_bound,
    history_bytes,
    simulate,
)
from jaxcrash.contour.from_test import vehicle_from_test
from jaxcrash.contour.geometry import _touches, is_simple_polygon, polygon_edges, segments_intersect
from jaxcrash.contour.vehicle import MIN_NODES, _rounded_rectangle, validate
from jaxcrash.errors import JaxcrashError
from jaxcrash.io import read_ev5
from jaxcrash.limits import MASS_RANGE_KG, SPEED_RANGE_MPS

MASS = 1500.0
#: The lines of small()'s vehicle B that make it a rounded rectangle (to swap for a polygon).
B_OUTLINE = "length_m = 4.0\nwidth_m = 1.7\ncorner_radius_m = 0.2\nn_nodes = 16\n"


def camry_b(extra: str = "", mass: str = "") -> str:
    """small() with vehicle B the NHTSA 10146 Camry (16 nodes), ``extra`` keys added to it and
    ``mass`` (a mass_kg line) in place of its own."""
    text = _vehicle_b(small(), B_OUTLINE, 'test = "nhtsa/v10146"\nn_nodes = 16\n' + extra)
    return _vehicle_b(text, "mass_kg = 1000\n", mass)


def write(tmp_path, text: str, name: str = "scenario.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def refused(path, *fragments) -> str:
    """load_scenario's one-line ScenarioError for ``path``, which must name the file and contain
    each fragment."""
    with pytest.raises(ScenarioError) as error:
        load_scenario(path)
    message = str(error.value)
    assert "\n" not in message and message.startswith(f"{path}: "), message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


def cli_refuses(capsys, path, *fragments) -> str:
    """``jaxcrash simulate path``: exit status 2, one stderr line naming the file, nothing on stdout."""
    status = main(["simulate", str(path)])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert status == 2 and out == "", (status, out, err)
    assert len(lines) == 1 and lines[0].startswith(f"jaxcrash: error: {path}: "), err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


# --------------------------------------------------------------------------- 1. too few nodes


def test_triangles_are_tested_not_crashed_on():
    """A triangle has no non-adjacent edges: it is simple unless its vertices are collinear."""
    assert is_simple_polygon([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    assert not is_simple_polygon([[0.0, 0.0], [2.0, 0.0], [1.0, 0.0]])  # folded back on itself
    assert not is_simple_polygon([[0.0, 0.0], [1.0, 0.0]]) and not is_simple_polygon(np.zeros((0, 2)))


def test_polygons_and_hand_made_vehicles_need_four_nodes():
    with pytest.raises(
        ContourError, match=f"at least {MIN_NODES} points .*front, a rear and two sides.*got 3"
    ):
        vehicle_from_polygon([[2.0, 0.0], [-2.0, 0.9], [-2.0, -0.9]], mass=MASS)
    square = vehicle_from_polygon([[2.0, 0.9], [-2.0, 0.9], [-2.0, -0.9], [2.0, -0.9]], mass=MASS)
    assert square.n_nodes == 4
    three = square._replace(
        **{key: getattr(square, key)[:3] for key in ("nodes", "node_class", "k_long", "k_trans", "unloading")}
    )
    with pytest.raises(ContourError, match=f"at least {MIN_NODES} nodes"):
        validate(three)


def _sides(nodes, length, width, radius, front_x):
    """How many nodes lie on each side (front, rear, left, right), each side with half of each
    of its corner arcs: beyond the 45° lines through the arcs' centres."""
    x = nodes[:, 0] - (front_x - 0.5 * length)
    y = nodes[:, 1]
    hx, hy, tol = 0.5 * length - radius, 0.5 * width - radius, 1e-9
    return [
        int(np.sum(c))
        for c in (
            x - hx >= np.abs(y) - hy - tol,
            -x - hx >= np.abs(y) - hy - tol,
            y - hy >= np.abs(x) - hx - tol,
            -y - hy >= np.abs(x) - hx - tol,
        )
    ]


@settings(max_examples=25, deadline=None)
@given(
    length=st.floats(0.5, 12.0),
    width=st.floats(0.3, 4.0),
    rounding=st.floats(0.0, 1.0),
    cg=st.floats(0.2, 0.8),
)
def test_the_rounded_rectangle_minimum_puts_two_nodes_on_every_side(length, width, rounding, cg):
    radius = rounding * 0.5 * min(length, width)
    front_x = cg * length
    with pytest.raises(ContourError) as error:
        vehicle_from_dimensions(
            length, width, mass=MASS, corner_radius=radius, cg_from_front=front_x, n_nodes=3
        )
    assert "n_nodes = 3 is too few" in str(error.value)
    needed = int(re.search(r"give n_nodes >= (\d+)", str(error.value)).group(1))
    vehicle = vehicle_from_dimensions(
        length, width, mass=MASS, corner_radius=radius, cg_from_front=front_x, n_nodes=needed
    )
    assert min(_sides(np.asarray(vehicle.nodes), length, width, radius, front_x)) >= 2
    with pytest.raises(ContourError, match=f"n_nodes = {needed - 1} is too few"):
        vehicle_from_dimensions(
            length, width, mass=MASS, corner_radius=radius, cg_from_front=front_x, n_nodes=needed - 1
        )
    # The minimum holds for any placement of the nodes; for a vehicle's plan (longer than wide,
    # up to 5 times) it is also tight: the front, centred on a node, is then left with one. (A
    # sliver 40 times as long as wide still has two on every side with one node fewer.)
    if width < length <= 5.0 * width:
        nodes, _ = _rounded_rectangle(length, width, radius=radius, front_x=front_x, n_nodes=needed - 1)
        assert _sides(nodes, length, width, radius, front_x)[0] == 1


def test_test_vehicles_take_the_same_minimum():
    camry = read_ev5(nhtsa_test_dir(10146))
    with pytest.raises(
        ContourError, match=r"v10146\.EV5: vehicle 1: n_nodes = 3 is too few .*give n_nodes >= "
    ):
        vehicle_from_test(camry, n_nodes=3)


def test_cli_refuses_three_node_contours(tmp_path, capsys):
    cli_refuses(
        capsys,
        write(tmp_path, small().replace("n_nodes = 16", "n_nodes = 3")),
        "vehicle A: n_nodes = 3 is too few",
        "give n_nodes >= 14",
    )
    triangle = _vehicle_b(small(), B_OUTLINE, "polygon_m = [[2.0, 0.0], [-2.0, 0.85], [-2.0, -0.85]]\n")
    cli_refuses(
        capsys, write(tmp_path, triangle, "triangle.toml"), "vehicle B: polygon_m:", "at least 4 points"
    )


# --------------------------------------------------------------------------- 2. too many nodes


def test_node_count_upper_bound_gives_the_n_squared_reason():
    check_node_count(MAX_NODES)
    with pytest.raises(
        ContourError, match=rf"{MAX_NODES + 1} contour nodes: at most {MAX_NODES} per vehicle.*n²"
    ):
        check_node_count(MAX_NODES + 1)
    # A vehicle built by the library (a wall against a barrier may have more) is refused by the run.
    fine = vehicle_from_dimensions(4.5, 1.8, mass=MASS, n_nodes=MAX_NODES + 1)
    sc = scenario(fine, fine, body((-2.3, 0.0)), body((2.3, 0.0), np.pi))
    with pytest.raises(ContourError, match=f"at most {MAX_NODES} per vehicle"):
        check_scenario(sc, 1e-5, 1)


def test_cli_refuses_too_many_nodes_before_building(tmp_path, capsys):
    cli_refuses(
        capsys,
        write(tmp_path, small().replace("n_nodes = 16", "n_nodes = 100000")),
        "vehicle A: n_nodes: 100000 contour nodes: at most",
    )
    t = np.linspace(0.0, 2 * np.pi, MAX_NODES + 1, endpoint=False)
    outline = [[round(2 * math.cos(a), 6), round(0.85 * math.sin(a), 6)] for a in t]
    cli_refuses(
        capsys,
        write(tmp_path, _vehicle_b(small(), B_OUTLINE, f"polygon_m = {outline}\n"), "fine.toml"),
        f"vehicle B: polygon_m: {MAX_NODES + 1} contour nodes: at most {MAX_NODES}",
    )


def _brute_force(points) -> bool:
    """is_simple_polygon's definition on every pair of edges at once, with its own primitives."""
    edges = polygon_edges(points)
    if edges is None:
        return False
    start, end, scale = edges
    n = len(start)
    i, j = np.triu_indices(n, k=1)
    adjacent = (j == i + 1) | ((i == 0) & (j == n - 1))
    # Adjacent edges share one vertex v; u and w are their other ends (i then j, or around the end).
    forward = (j == i + 1)[:, None]
    v = np.where(forward, end[i], start[i])
    u = np.where(forward, start[i], end[i])
    w = np.where(forward, end[j], start[j])
    fold = _touches(u, v, w, scale) | _touches(v, w, u, scale)
    meet = segments_intersect(start[i], end[i], start[j], end[j], scale=scale)
    return not bool(np.any(np.where(adjacent, fold, meet)))


def _exact_simple(points) -> bool:
    """The definition in exact integer arithmetic: at least 3 vertices, no zero-length edge, no
    two edges meeting except adjacent ones at their shared vertex."""
    n = len(points)
    if n < 3:
        return False
    edges = [(points[k], points[(k + 1) % n]) for k in range(n)]
    if any(a == b for a, b in edges):
        return False

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def on(p, q, r):  # r on the closed segment p–q
        return (
            cross(p, q, r) == 0
            and min(p[0], q[0]) <= r[0] <= max(p[0], q[0])
            and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])
        )

    def sign(value):
        return (value > 0) - (value < 0)

    for a in range(n):
        for b in range(a + 1, n):
            (p, q), (r, s) = edges[a], edges[b]
            if b == a + 1 or (a == 0 and b == n - 1):
                # Sharing vertex v, they overlap beyond it when collinear and heading the same way.
                v, u, w = (q, p, s) if b == a + 1 else (p, q, r)
                if cross(v, u, w) == 0 and (u[0] - v[0]) * (w[0] - v[0]) + (u[1] - v[1]) * (w[1] - v[1]) > 0:
                    return False
                continue
            d1, d2, d3, d4 = (
                sign(cross(p, q, r)),
                sign(cross(p, q, s)),
                sign(cross(r, s, p)),
                sign(cross(r, s, q)),
            )
            if (d1 * d2 < 0 and d3 * d4 < 0) or on(p, q, r) or on(p, q, s) or on(r, s, p) or on(r, s, q):
                return False
    return True


grid_points = st.lists(st.tuples(st.integers(0, 4), st.integers(0, 4)), min_size=3, max_size=9)


@settings(max_examples=400, deadline=None)
@given(points=grid_points, block=st.integers(1, 7))
def test_simple_polygon_matches_the_exact_definition_on_a_grid(points, block):
    """Small integer coordinates: every kind of touching, overlap, fold and repeat; the blocks
    split the pairs anywhere."""
    assert is_simple_polygon(np.array(points, dtype=float), block=block) == _exact_simple(points)


@settings(max_examples=300, deadline=None)
@given(
    points=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=3, max_size=14),
    step=st.sampled_from([0.0, 0.1, 0.25]),
    block=st.integers(1, 9),
)
def test_simple_polygon_matches_the_brute_force_on_random_polygons(points, step, block):
    """Random floats, and points rounded to a coarse grid (near-collinear up to rounding)."""
    pts = np.array(points)
    if step:
        pts = np.round(pts / step) * step + 0.1
    assert is_simple_polygon(pts, block=block) == _brute_force(pts)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(4, 120), block=st.integers(1, 64))
def test_simple_polygon_matches_the_brute_force_on_star_polygons(seed, n, block):
    """Star-shaped polygons (simple), and the same with two vertices swapped (mostly not)."""
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    radii = rng.uniform(0.5, 2.0, n)
    star = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
    assert is_simple_polygon(star, block=block) == _brute_force(star)
    swapped = star.copy()
    a, b = rng.choice(n, 2, replace=False)
    swapped[[a, b]] = swapped[[b, a]]
    assert is_simple_polygon(swapped, block=block) == _brute_force(swapped)


def test_simple_polygon_memory_stays_bounded():
    """20000 nodes: the all-pairs test took ~62 bytes per pair (~25 GB here); this one a few MB."""
    nodes = np.asarray(vehicle_from_dimensions(4.5, 1.8, mass=MASS, corner_radius=0.3, n_nodes=20000).nodes)
    crossed = nodes.copy()
    crossed[[100, 10100]] = crossed[[10100, 100]]  # a front node and a rear one: edges across the car
    tracemalloc.start()
    try:
        assert is_simple_polygon(nodes) and not is_simple_polygon(crossed)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20, peak


# --------------------------------------------------------------------------- 3. steps and memory


def test_step_count_is_bounded_before_it_is_computed(tmp_path):
    tiny = small().replace("dt_s = 2e-4\nsteps = 500", "dt_s = 1e-300\nduration_s = 0.1")
    refused(
        write(tmp_path, tiny),
        "[simulation] duration_s:",
        "1e+299 steps",
        "max_steps = 1000000",
        "set [simulation] max_steps",
    )
    # duration/dt overflows to inf: refused the same way, never made an integer.
    overflow = small().replace("dt_s = 2e-4\nsteps = 500", "dt_s = 5e-324\nduration_s = 1.0")
    refused(write(tmp_path, overflow, "overflow.toml"), "inf steps", "max_steps")
    many = write(tmp_path, small().replace("steps = 500", "steps = 1000000000"), "many.toml")
    refused(
        many, "[simulation] steps: 1000000000 is more than max_steps = 1000000", "set [simulation] max_steps"
    )
    # The key raises the bound: 600 steps are refused below it and accepted at it.
    refused(
        write(tmp_path, small().replace("steps = 500", "steps = 600\nmax_steps = 599"), "few.toml"),
        "steps: 600 is more than max_steps = 599",
    )
    assert (
        load_scenario(
            write(tmp_path, small().replace("steps = 500", "steps = 600\nmax_steps = 600"), "enough.toml")
        ).steps
        == 600
    )


def _history_per_sample(run) -> tuple[int, int]:
    """(bytes of the leaves with a time axis per sample, bytes of the rest) of an actual run."""
    samples = run.time.shape[0]
    leaves = [np.asarray(leaf) for leaf in jax.tree_util.tree_leaves(run)]
    timed = sum(leaf.nbytes for leaf in leaves if leaf.ndim and leaf.shape[0] == samples)
    return timed // samples, sum(leaf.nbytes for leaf in leaves) - timed


def test_history_bytes_is_the_size_of_the_run():
    car = vehicle_from_dimensions(4.0, 1.7, mass=MASS, n_nodes=14)
    sc = scenario(car, car, body((-2.01, 0.0), 0.0, (10.0, 0.0)), body((2.01, 0.0), np.pi, (-10.0, 0.0)))
    run = simulate(sc, dt=2e-4, steps=3)
    per_sample, rest = _history_per_sample(run)
    assert history_bytes(sc, 3) == 4 * per_sample + rest
    assert history_bytes(sc, 10**9) == (10**9 + 1) * per_sample + rest
    # record_nodes adds the (T, 2, n, 2) node displacements.
    itemsize = np.dtype(car.nodes.dtype).itemsize
    assert history_bytes(sc, 3, record_nodes=True) - history_bytes(sc, 3) == 4 * 2 * 14 * 2 * itemsize


def _half_memory_gib() -> float:
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 / 2**30


#: 10¹¹ steps: ~23 TiB of histories, more than half of any machine this runs on.
HUGE = small().replace("steps = 500", "steps = 100_000_000_000\nmax_steps = 100_000_000_000")


def test_runs_too_big_for_memory_are_refused_before_running(tmp_path):
    path = write(tmp_path, HUGE)
    scenario_file = load_scenario(path)
    with pytest.raises(ScenarioError) as error:
        run_scenario(scenario_file)
    message = str(error.value)
    need = history_bytes(scenario_file.scenario, scenario_file.steps) / 2**30
    assert message.startswith(f"{path}: [simulation]: the run's history would need {need:.1f} GiB")
    assert f"more than half this machine's memory ({_half_memory_gib():.1f} GiB)" in message
    assert "duration_s" in message and "dt_s" in message and "\n" not in message
    # A sweep keeps every row, and one chunk runs beside them.
    sweep = write(
        tmp_path,
        HUGE + '\n[sweep]\nvehicle = "B"\nparameter = "speed_kmh"\nvalues = [10, 20, 30]\n',
        "sweep.toml",
    )
    sweep_file = load_scenario(sweep)
    with pytest.raises(ScenarioError, match=r"5 runs' histories .* would need (\d+\.\d) GiB") as error:
        run_sweep(sweep_file, chunk_size=2)
    figure = float(re.search(r"would need (\d+\.\d) GiB", str(error.value)).group(1))
    assert figure == pytest.approx(5 * need, abs=0.06)
    assert "sweep fewer values" in str(error.value)


def test_cli_refuses_long_runs(tmp_path, capsys):
    cli_refuses(capsys, write(tmp_path, small().replace("steps = 500", "steps = 1000000000")), "max_steps")
    cli_refuses(
        capsys,
        write(tmp_path, HUGE, "huge.toml"),
        "[simulation]: the run's history would need",
        "more than half this machine's memory",
    )


# --------------------------------------------------------------------------- 4. geometry


def test_axles_and_wheels_lie_on_the_vehicle():
    with pytest.raises(ContourError, match=r"0 <= front < rear <= 4.5 m, got \(0.9, 30\)"):
        vehicle_from_dimensions(4.5, 1.8, mass=MASS, axles=(0.9, 30.0))
    with pytest.raises(ContourError, match="wheel_radius 0.5 m: .*within the length 4.5 m"):
        vehicle_from_dimensions(4.5, 1.8, mass=MASS, axles=(0.4, 3.6), wheel_radius=0.5)
    with pytest.raises(ContourError, match="wheelbase >= 2 wheel_radius"):
        vehicle_from_dimensions(4.5, 1.8, mass=MASS, axles=(1.0, 1.5), wheel_radius=0.3)
    vehicle_from_dimensions(
        4.5, 1.8, mass=MASS, axles=(0.5, 4.0), wheel_radius=0.5
    )  # wheels at the very ends
    camry = read_ev5(nhtsa_test_dir(10146))
    # A header's axles too: no front overhang leaves the front wheel sticking out.
    with pytest.raises(ContourError, match=r"v10146\.EV5: vehicle 1: wheel_radius 0.33 m"):
        vehicle_from_test(camry, front_overhang_m=0.0)
    with pytest.raises(
        ContourError, match="wheel_radius_m sizes the wheels at the axles, and there are none"
    ):
        vehicle_from_test(camry, wheelbase_m=None, wheel_radius_m=0.3)


def test_scenario_geometry_keys_are_checked_against_the_vehicle(tmp_path):
    b = lambda text: write(tmp_path, _vehicle_b(small(), "unloading = 0.1", "unloading = 0.1\n" + text))
    refused(b("axles_m = [0.9, 30.0]"), "vehicle B: axles_m:", "<= 4 m, got (0.9, 30)")
    refused(b("axles_m = [0.8, 3.2]\nwheel_radius_m = 1.0"), "vehicle B: wheel_radius 1 m")
    refused(b("wheel_radius_m = 0.3"), "vehicle B: wheel_radius_m", "give axles_m")
    refused(b("cg_from_front_m = 10.0"), "vehicle B: cg_from_front must lie inside the vehicle (0, 4.0)")
    refused(
        b("axles_m = [0.8, 3.2]\ntyres = { mu = 0.8, track_m = 3.0 }"),
        "vehicle B: tyres.track_m 3 m must be at most the vehicle's width 1.7 m",
    )
    polygon = "polygon_m = [[2.0, 0.85], [-2.0, 0.85], [-2.0, -0.85], [2.0, -0.85], [2.0, 0.0]]\n"
    poly = lambda text: write(tmp_path, _vehicle_b(small(), B_OUTLINE, polygon + text + "\n"))
    refused(poly("axles_m = [0.8, 4.5]"), "vehicle B: axles_m:", "<= 4 m")
    refused(poly("axles_m = [0.8, 3.2]\ntyres = { mu = 0.8, track_m = 1.8 }"), "track_m 1.8 m", "width 1.7 m")
    refused(poly("cg_m = [3.0, 0.0]"), "vehicle B: polygon_m: the CG", "outside the contour")
    refused(
        write(tmp_path, camry_b("tyres = { mu = 0.8, track_m = 2.0 }\n"), "camry.toml"),
        "vehicle B: tyres.track_m 2 m",
        "width 1.837 m",
    )


# --------------------------------------------------------------------------- 5. masses, speeds, steps


def test_masses_and_speeds_out_of_range(tmp_path):
    low, high = MASS_RANGE_KG
    for mass in (0.5 * low, 2 * high):
        refused(
            write(tmp_path, _vehicle_b(small(), "mass_kg = 1000", f"mass_kg = {mass}")),
            f"vehicle B: mass_kg must lie in [{low:g}, {high:g}] kg",
        )
    refused(
        write(tmp_path, camry_b(mass="mass_kg = 1e6\n"), "camry.toml"),
        "vehicle B: mass_kg (override) must lie in",
    )
    top_kmh = SPEED_RANGE_MPS[1] * 3.6
    refused(
        write(tmp_path, _vehicle_b(small(), "speed_kmh = 30.0", "speed_kmh = 1e6")),
        f"vehicle B: speed_kmh must be at most {top_kmh:g} km/h in magnitude",
    )
    refused(
        write(tmp_path, _vehicle_b(small(), "speed_kmh = 30.0", "velocity_mps = [-1000.0, 0.0]")),
        "vehicle B: velocity_mps must be at most",
    )
    # At rest, reversing and at the top speed (500 km/h, as limits.py defines it) are scenarios.
    for speed in (0.0, -20.0, 500.0):
        assert load_scenario(write(tmp_path, small(speed), "fine.toml")).steps == 500


def _car_pair(speed, yaw_rate=0.0):
    car = vehicle_from_dimensions(4.0, 1.7, mass=MASS, n_nodes=16)
    return scenario(
        car, car, body((-2.1, 0.0), 0.0, (speed, 0.0), yaw_rate), body((2.1, 0.0), np.pi, (-speed, 0.0))
    )


def test_a_step_may_not_carry_a_node_past_the_contact():
    """The bound from the contour and the initial state, against its own arithmetic: the relative
    speed |v_A − v_B| plus yaw rate × the largest node radius, the smallest node spacing."""
    for speed, yaw_rate in ((60.0, 0.0), (0.0, 60.0)):
        sc = _car_pair(speed, yaw_rate)
        nodes = np.asarray(sc.vehicle_a.nodes)
        spacing = np.min(np.linalg.norm(np.roll(nodes, -1, axis=0) - nodes, axis=1))
        relative = 2 * speed + yaw_rate * np.max(np.linalg.norm(nodes, axis=1))
        limit = MAX_STEP_TRAVEL * spacing / relative
        assert limit < collision_time_step_bound(sc)  # the stability bound is not what refuses it
        check_scenario(sc, 0.99 * limit, 1)
        with pytest.raises(ContourError, match=rf"time step .* use a time step <= {limit:.3g} s"):
            check_scenario(sc, 1.01 * limit, 1)
    check_scenario(_car_pair(0.0), 1e-3, 1)  # both at rest: any stable step


def test_vehicles_passing_through_each_other_are_refused(tmp_path, capsys):
    # 2.5 ms is stable here; 30 km/h against 40 moves 5 cm a step, 450 km/h against 40 km/h 34 cm:
    # more than half the 0.63 m spacing, so each sweep value is checked.
    coarse = small().replace("dt_s = 2e-4", "dt_s = 2.5e-3")
    assert load_scenario(write(tmp_path, coarse, "coarse.toml")).dt_s == 2.5e-3
    sweep = write(tmp_path, coarse + '[sweep]\nvehicle = "B"\nparameter = "speed_kmh"\nvalues = [30, 450]\n')
    cli_refuses(
        capsys,
        sweep,
        "[sweep] B speed_kmh = 450: [simulation] dt_s: time step 0.0025 s",
        "smallest node spacing",
        "use a time step <=",
    )


# --------------------------------------------------------------------------- 7. checks under jit and vmap


def _stacked(*scenarios):
    return jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *scenarios)


def _single_error(function, *args, **kwargs) -> ContourError:
    with pytest.raises(ContourError) as error:
        function(*args, **kwargs)
    return error.value


def _reads_well(message: str) -> None:
    """One line, plain numbers: no array reprs and no checkify suffix."""
    assert "\n" not in message and "Array(" not in message and "check` failed" not in message, message
    assert "np.float" not in message, message


def test_a_vmapped_sweep_refuses_a_bad_member_as_its_single_run_does():
    good = _car_pair(10.0)
    bad_mass = good._replace(vehicle_b=good.vehicle_b._replace(mass=jnp.asarray(-5.0)))
    single = _single_error(check_scenario, bad_mass, 1e-4, 1)
    assert str(single) == "vehicle B: mass must be positive and finite, got -5.0"
    assert single.kind is ContourKind.VEHICLE and single.member is None
    swept = _single_error(check_sweep, _stacked(good, good, good, bad_mass, good), 1e-4, 1)
    assert str(swept) == f"sweep member 3: {single}"
    assert swept.kind is single.kind and swept.member == 3 and swept.detail == str(single)
    _reads_well(str(swept))
    # The first failing member is named, counted from a chunk's start.
    swept = _single_error(check_sweep, _stacked(good, bad_mass, bad_mass), 1e-4, 1, first_member=32)
    assert swept.member == 33 and str(swept) == f"sweep member 33: {single}"
    check_sweep(_stacked(good, good), 1e-4, 1)  # all good: nothing raised


def test_a_vmapped_simulate_refuses_a_time_step_over_the_bound_as_a_single_run_does():
    sc = _car_pair(0.0)
    bound = collision_time_step_bound(sc)
    single = _single_error(simulate, sc, dt=1.5 * bound, steps=2)
    assert single.kind is ContourKind.TIME_STEP
    assert str(single).startswith(f"time step {1.5 * bound:.3g} s exceeds the explicit stability bound")
    _reads_well(str(single))
    # The checks inside simulate, traced under vmap, enforced for every member.
    batched = checked_vmap(lambda dt: simulate(sc, dt=dt, steps=2).delta_v, quick_compile=True)
    dts = jnp.array([0.5 * bound, 0.9 * bound, 1.5 * bound, 0.2 * bound])
    swept = _single_error(batched, dts)
    assert swept.kind is ContourKind.TIME_STEP and swept.member == 2
    assert str(swept) == f"sweep member 2: {single}"
    assert batched(dts.at[2].set(0.7 * bound)).shape == (4, 2, 2)  # the same program, every member good


def test_tyre_values_are_checked_per_member():
    tyres = tyres_at_axles(mass=MASS, cg_from_front=2.0, axles=(0.9, 3.1), track=1.5)
    good = _car_pair(10.0)._replace(tyres_a=tyres, tyres_b=tyres)
    bad = good._replace(tyres_a=tyres._replace(mu=jnp.full(4, -0.2)))
    single = _single_error(check_scenario, bad, 1e-4, 1)
    assert single.kind is ContourKind.TYRES
    assert str(single) == "vehicle A: mu must be finite and >= 0 at every wheel, smallest is -0.2"
    swept = _single_error(check_sweep, _stacked(good, bad), 1e-4, 1)
    assert str(swept) == f"sweep member 1: {single}"


def test_checks_fire_under_jit():
    sc = _car_pair(10.0)
    bad = sc._replace(contact_friction=jnp.asarray(-0.3))
    single = _single_error(simulate, bad, dt=1e-4, steps=2)
    assert single.kind is ContourKind.FRICTION and str(single) == "contact friction must be ≥ 0, got -0.3"
    jitted = checked(lambda s: simulate(s, dt=1e-4, steps=2).delta_v, quick_compile=True)
    error = _single_error(jitted, bad)
    assert error.kind is single.kind and str(error) == str(single)
    assert jitted(sc).shape == (2, 2)
    # The barrier run's checks too, the speed traced.
    vehicle = sc.vehicle_a
    barrier = checked(
        lambda v: simulate_barrier(vehicle, speed=v, dt=1e-4, steps=2).delta_v, quick_compile=True
    )
    error = _single_error(barrier, -3.0)
    assert error.kind is ContourKind.SPEED and str(error) == "impact speed must be positive, got -3.0 m/s"
    assert str(_single_error(simulate_barrier, vehicle, speed=-3.0, dt=1e-4, steps=2)) == str(error)


@pytest.mark.parametrize(
    "make, kind",
    [
        (lambda sc: check_scenario(sc, 1e-4, 0), ContourKind.STEPS),
        (lambda sc: check_scenario(sc, -1e-4, 1), ContourKind.TIME_STEP),
        (lambda sc: check_scenario(sc, 1.0, 1), ContourKind.TIME_STEP),
        (
            lambda sc: check_scenario(sc._replace(contact_friction=jnp.asarray(-1.0)), 1e-4, 1),
            ContourKind.FRICTION,
        ),
        (
            lambda sc: check_scenario(sc._replace(initial_b=sc.initial_a), 1e-4, 1),
            ContourKind.OVERLAP,
        ),
        (
            lambda sc: check_scenario(
                sc._replace(vehicle_b=sc.vehicle_b._replace(unloading=jnp.zeros(16))), 1e-4, 1
            ),
            ContourKind.VEHICLE,
        ),
        (
            lambda sc: check_scenario(
                sc._replace(vehicle_b=vehicle_from_dimensions(4.0, 1.7, mass=MASS, n_nodes=20)), 1e-4, 1
            ),
            ContourKind.NODE_COUNT,
        ),
        (lambda sc: check_node_count(MAX_NODES + 1), ContourKind.NODE_COUNT),
        (lambda sc: vehicle_from_dimensions(4.0, 1.7, mass=MASS, n_nodes=3), ContourKind.NODE_COUNT),
        (lambda sc: vehicle_from_polygon([[0, 0], [2, 1], [2, 0], [0, 1]], mass=MASS), ContourKind.POLYGON),
        (lambda sc: validate(sc.vehicle_a._replace(k_long=jnp.ones(3))), ContourKind.SHAPE),
        (lambda sc: validate(sc.vehicle_a._replace(mass=jnp.asarray(np.nan))), ContourKind.VEHICLE),
        (
            lambda sc: tyres_at_axles(mass=MASS, cg_from_front=0.5, axles=(0.9, 3.1), track=1.5),
            ContourKind.TYRES,
        ),
        (lambda sc: vehicle_from_test(read_ev5(nhtsa_test_dir(10146)), 2), ContourKind.HEADER),
    ],
)
def test_errors_carry_their_kind(make, kind):
    error = _single_error(make, _car_pair(10.0))
    assert isinstance(error, JaxcrashError) and isinstance(error, ValueError)
    assert error.kind is kind, (error.kind, str(error))
    _reads_well(str(error))
