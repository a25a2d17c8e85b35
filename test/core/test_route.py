"""Tests of the tangent visibility graph route (formation_planner_ros.core.route)."""

from concurrent.futures import ThreadPoolExecutor
import math

from formation_planner_ros.core.model import Bounds
from formation_planner_ros.core.route import Route, shared_graph, shortest_route, TangentGraph
from hypothesis import assume, given, settings, strategies as st
import numpy as np
import pytest
from scipy.sparse.csgraph import shortest_path

ARC_STEP = 0.2  # default arc_step_rad of TangentGraph [rad]


def seg_circle_dist(a, b, center):
    """Return the distance [m] from ``center`` to segment ``a``-``b`` (written for the test)."""
    a, b, center = (np.asarray(v, dtype=float) for v in (a, b, center))
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0.0 else min(1.0, max(0.0, float((center - a) @ ab) / denom))
    return float(np.linalg.norm(a + t * ab - center))


def assert_valid_route(route, start, goal, circles, bounds=None, radii=None):
    """Check what a path follower relies on: ends, clearance, bounds, length, no corners."""
    circles = np.asarray(circles, dtype=float).reshape(-1, 3)
    radii = circles[:, 2] if radii is None else np.asarray(radii, dtype=float)
    pts = route.points
    assert isinstance(route, Route)
    assert pts.shape[1] == 2 and len(pts) == len(route.s) >= 2
    np.testing.assert_allclose(pts[0], start, atol=1e-9)
    np.testing.assert_allclose(pts[-1], goal, atol=1e-9)
    assert route.s[0] == 0.0
    assert route.s[-1] == pytest.approx(route.length_m, rel=1e-12, abs=1e-12)
    assert route.length_m >= math.dist(start, goal) - 1e-9
    # Each piece: its length is its chord (straight) or slightly more (arc of <= ARC_STEP).
    ds = np.diff(route.s)
    chord = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.all(ds >= chord - 1e-9)
    assert np.all(ds <= chord / np.sinc(ARC_STEP / 2 / np.pi) + 1e-9)
    # Straight pieces stay outside every circle along their whole length.
    for k in np.flatnonzero(np.isclose(ds, chord, rtol=1e-12, atol=1e-12)):
        for cx, cy, r in zip(circles[:, 0], circles[:, 1], radii):
            assert seg_circle_dist(pts[k], pts[k + 1], (cx, cy)) >= r * (1 - 1e-7)
    # The exact curve (densely sampled) is outside every circle and inside the bounds.
    dense = np.array([route.point_at(s) for s in np.linspace(0, route.length_m, 400)])
    for cx, cy, r in zip(circles[:, 0], circles[:, 1], radii):
        assert np.all(np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) >= r * (1 - 1e-7))
        assert np.all(np.hypot(dense[:, 0] - cx, dense[:, 1] - cy) >= r * (1 - 1e-7))
    if bounds is not None:
        for xy in (pts, dense):
            assert np.all(xy[:, 0] >= bounds.x_min - 1e-6)
            assert np.all(xy[:, 0] <= bounds.x_max + 1e-6)
            assert np.all(xy[:, 1] >= bounds.y_min - 1e-6)
            assert np.all(xy[:, 1] <= bounds.y_max + 1e-6)
    # G1: consecutive chords turn by at most one arc step (no corner anywhere).
    dirs = np.diff(pts, axis=0)[chord > 1e-9]
    if len(dirs) > 1:
        cross = dirs[:-1, 0] * dirs[1:, 1] - dirs[:-1, 1] * dirs[1:, 0]
        turn = np.arctan2(cross, np.einsum('ij,ij->i', dirs[:-1], dirs[1:]))
        assert np.all(np.abs(turn) <= ARC_STEP + 1e-6)


def approx_shortest(start, goal, circles, bounds=None, per_circle=64):
    """
    Return an upper bound of the shortest length [m], or None when it finds no path.

    Independent of the module under test: a visibility graph over the
    vertices of polygons circumscribed about the circles (so every graph
    edge is a real safe path), solved by Dijkstra.
    """
    circles = np.asarray(circles, dtype=float).reshape(-1, 3)
    pts = [np.asarray(start, dtype=float), np.asarray(goal, dtype=float)]
    ang = np.arange(per_circle) * 2 * np.pi / per_circle
    for cx, cy, r in circles:
        rho = r / np.cos(np.pi / per_circle) * (1 + 1e-7)
        pts.extend(np.stack((cx + rho * np.cos(ang), cy + rho * np.sin(ang)), axis=1))
    pts = np.array(pts)
    ok = np.ones(len(pts), dtype=bool)
    for cx, cy, r in circles:
        ok &= np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) >= r
    if bounds is not None:
        ok &= ((pts[:, 0] >= bounds.x_min) & (pts[:, 0] <= bounds.x_max)
               & (pts[:, 1] >= bounds.y_min) & (pts[:, 1] <= bounds.y_max))
    ok[:2] = True
    pts = pts[ok]
    a = pts[:, None, :]
    ab = pts[None, :, :] - a
    ab2 = np.maximum((ab ** 2).sum(-1), 1e-300)
    free = np.ones(ab2.shape, dtype=bool)
    for cx, cy, r in circles:
        ac = np.array([cx, cy]) - a
        t = np.clip((ac * ab).sum(-1) / ab2, 0, 1)
        free &= np.linalg.norm(a + t[..., None] * ab - np.array([cx, cy]), axis=-1) >= r
    w = np.where(free, np.sqrt(ab2), 0.0)
    np.fill_diagonal(w, 0.0)
    d = shortest_path(w, directed=False, indices=0)[1]
    return None if not np.isfinite(d) else float(d)


def test_no_obstacle_gives_the_straight_line():
    route = shortest_route((1.0, 2.0), (31.0, -38.0), np.zeros((0, 3)))
    np.testing.assert_allclose(route.points, [[1.0, 2.0], [31.0, -38.0]])
    assert route.length_m == pytest.approx(50.0, abs=1e-12)
    np.testing.assert_allclose(route.point_at(25.0), [16.0, -18.0])


def test_circle_off_the_line_keeps_the_straight_line():
    route = shortest_route((0.0, 0.0), (100.0, 0.0), [[50.0, 20.0, 19.0]])
    assert route.length_m == pytest.approx(100.0, abs=1e-12)
    assert len(route.points) == 2


@pytest.mark.parametrize('d,r', [(50.0, 20.0), (300.0, 150.0), (10.0, 9.9)])
def test_one_circle_between_start_and_goal_has_the_analytic_length(d, r):
    route = shortest_route((-d, 0.0), (d, 0.0), [[0.0, 0.0, r]])
    arc = math.pi - 2.0 * math.acos(r / d)
    assert route.length_m == pytest.approx(2 * math.sqrt(d * d - r * r) + r * arc, abs=1e-6)
    assert_valid_route(route, (-d, 0.0), (d, 0.0), [[0.0, 0.0, r]])
    # The middle of the route is the top or bottom of the circle.
    mid = route.point_at(route.length_m / 2)
    assert abs(mid[1]) == pytest.approx(r, abs=1e-9) and mid[0] == pytest.approx(0, abs=1e-9)


def test_asymmetric_single_circle_length():
    start, goal, c = np.array([0.0, 0.0]), np.array([90.0, 30.0]), np.array([40.0, 15.0, 12.0])
    route = shortest_route(start, goal, [c])
    d1, d2 = np.linalg.norm(start - c[:2]), np.linalg.norm(goal - c[:2])
    r = c[2]
    between = math.acos(np.dot(start - c[:2], goal - c[:2]) / (d1 * d2))
    arc = between - math.acos(r / d1) - math.acos(r / d2)
    expected = math.sqrt(d1 ** 2 - r ** 2) + math.sqrt(d2 ** 2 - r ** 2) + r * arc
    assert route.length_m == pytest.approx(expected, abs=1e-6)
    assert_valid_route(route, start, goal, [c])


def test_s_curve_between_two_circles_uses_the_inner_tangent():
    # Pass above the first circle and below the second: the crossing tangent between them.
    circles = np.array([[30.0, -5.0, 10.0], [70.0, 5.0, 10.0]])
    start, goal = (0.0, 0.0), (100.0, 0.0)
    route = shortest_route(start, goal, circles)
    assert_valid_route(route, start, goal, circles)
    # Symmetric about (50, 0): tangent from the start, arc, crossing tangent, arc, tangent.
    d = math.hypot(30.0, 5.0)
    to_circle = math.sqrt(d * d - 100.0)
    inner = math.sqrt(40.0 ** 2 + 10.0 ** 2 - 20.0 ** 2)
    # Angle (at the first centre) between the two tangent points, walked clockwise.
    a_start = math.atan2(5.0, -30.0) - math.acos(10.0 / d)
    phi = math.atan2(10.0, 40.0)
    a_inner = phi + math.acos(20.0 / math.hypot(40.0, 10.0))
    arc = 10.0 * ((a_start - a_inner) % (2 * math.pi))
    assert route.length_m == pytest.approx(2 * (to_circle + arc) + inner, abs=1e-6)
    assert route.point_at(route.length_m / 2) == pytest.approx([50.0, 0.0], abs=1e-9)


def test_ring_of_overlapping_circles_around_the_goal_has_no_route():
    ang = np.arange(12) * 2 * np.pi / 12
    ring = np.stack((500 + 100 * np.cos(ang), 500 + 100 * np.sin(ang), np.full(12, 30.0)), axis=1)
    graph = TangentGraph(ring)
    assert graph.shortest_route((0.0, 0.0), (500.0, 500.0)) is None
    assert graph.shortest_route((500.0, 510.0), (0.0, 0.0)) is None  # start boxed in
    # Inside the ring to inside the ring, and outside to outside, still work.
    inner = graph.shortest_route((480.0, 500.0), (520.0, 500.0))
    assert inner.length_m == pytest.approx(40.0)
    outer = graph.shortest_route((300.0, 500.0), (700.0, 500.0))
    assert_valid_route(outer, (300.0, 500.0), (700.0, 500.0), ring)
    assert outer.length_m > 400.0


def test_ring_with_a_gap_is_entered_through_the_gap():
    ang = np.arange(12) * 2 * np.pi / 12
    ring = np.stack((500 + 100 * np.cos(ang), 500 + 100 * np.sin(ang), np.full(12, 30.0)), axis=1)
    ring = ring[1:]  # gap at angle 0 (towards +x)
    route = shortest_route((900.0, 500.0), (500.0, 500.0), ring)
    assert route.length_m == pytest.approx(400.0)
    route = shortest_route((100.0, 500.0), (500.0, 500.0), ring)
    assert_valid_route(route, (100.0, 500.0), (500.0, 500.0), ring)
    assert route.length_m == pytest.approx(approx_shortest((100.0, 500.0), (500.0, 500.0), ring),
                                           rel=2e-3)


def test_bounds_that_cut_off_one_side_force_the_other_side():
    circle = [[50.0, 50.0, 10.0]]
    d, r = 30.0, 10.0
    expected = 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))
    for bounds, side in ((Bounds(0, 45, 100, 100), 1.0), (Bounds(0, 0, 100, 55), -1.0)):
        route = shortest_route((20.0, 50.0), (80.0, 50.0), circle, bounds)
        assert_valid_route(route, (20.0, 50.0), (80.0, 50.0), circle, bounds)
        assert np.all(side * (route.points[:, 1] - 50.0) >= -1e-9)
        assert route.length_m == pytest.approx(expected, abs=1e-6)
    # Both sides cut off: no route.
    assert shortest_route((20.0, 50.0), (80.0, 50.0), circle, Bounds(0, 45, 100, 55)) is None


def test_start_or_goal_outside_the_bounds_has_no_route():
    bounds = Bounds(0, 0, 100, 100)
    assert shortest_route((-1.0, 50.0), (50.0, 50.0), np.zeros((0, 3)), bounds) is None
    assert shortest_route((50.0, 50.0), (50.0, 101.0), np.zeros((0, 3)), bounds) is None


def test_circle_crossing_the_wall_is_passed_on_the_free_side():
    # The circle sticks out through the bottom wall: the arc below is outside the bounds.
    circle = [[50.0, 5.0, 20.0]]
    bounds = Bounds(0, 0, 100, 100)
    route = shortest_route((10.0, 5.0), (90.0, 5.0), circle, bounds)
    assert_valid_route(route, (10.0, 5.0), (90.0, 5.0), circle, bounds)
    assert route.point_at(route.length_m / 2)[1] == pytest.approx(25.0)


@pytest.mark.parametrize('circles', [
    [[50, 50, 20], [50, 50, 10]],                   # nested, same centre
    [[50, 50, 20], [55, 50, 10]],                   # nested off centre
    [[50, 50, 20], [60, 50, 10]],                   # nested, internally tangent
    [[50, 50, 20], [50, 50, 20]],                   # identical copies
    [[40, 50, 10], [60, 50, 10]],                   # externally tangent
    [[40, 50, 12], [60, 50, 12], [50, 60, 8]],      # overlapping chain
])
def test_nested_overlapping_and_tangent_circles(circles):
    circles = np.array(circles, dtype=float)
    route = shortest_route((0.0, 50.0), (100.0, 50.0), circles)
    assert_valid_route(route, (0.0, 50.0), (100.0, 50.0), circles)
    approx = approx_shortest((0.0, 50.0), (100.0, 50.0), circles)
    assert route.length_m <= approx + 1e-6
    assert route.length_m >= approx * (1 - 2e-3)


def test_nested_circle_does_not_change_the_route():
    alone = shortest_route((0.0, 50.0), (100.0, 50.0), [[50, 50, 20]])
    nested = shortest_route((0.0, 50.0), (100.0, 50.0), [[50, 52, 10], [50, 50, 20]])
    assert nested.length_m == pytest.approx(alone.length_m, abs=1e-9)


@pytest.mark.parametrize('wall,start,goal', [
    ([[50.0, y, 10.0] for y in range(20, 81, 15)], (40.0, 45.0), (62.0, 58.0)),
    ([[49.81, 20.0, 8.5], [52.62, 35.0, 13.47], [52.09, 50.0, 9.9], [54.13, 65.0, 7.72],
      [51.43, 80.0, 13.52]], (44.71, 65.39), (67.73, 39.99)),
])
def test_wall_of_overlapping_circles_is_gone_around_not_through(wall, start, goal):
    wall = np.array(wall)
    route = shortest_route(start, goal, wall)
    assert_valid_route(route, start, goal, wall)
    # Round an end of the wall: past the centre of its top or bottom circle.
    assert route.points[:, 1].max() > 80.0 or route.points[:, 1].min() < 20.0
    approx = approx_shortest(start, goal, wall)
    assert approx * (1 - 2e-3) <= route.length_m <= approx + 1e-6


def test_wall_standing_on_the_bounds_is_gone_over():
    # The lowest circle sticks out through the bottom wall: no way round below.
    wall = np.array([[50.0, y, 12.0] for y in range(0, 61, 15)])
    bounds = Bounds(0, 0, 100, 100)
    start, goal = (30.0, 20.0), (70.0, 5.0)
    route = shortest_route(start, goal, wall, bounds)
    assert_valid_route(route, start, goal, wall, bounds)
    assert route.points[:, 1].max() > 60.0  # over the centre of the top circle
    approx = approx_shortest(start, goal, wall, bounds)
    assert approx * (1 - 2e-3) <= route.length_m <= approx + 1e-6


def test_wall_from_edge_to_edge_has_no_route():
    wall = np.array([[46.27, 20.0, 23.19], [54.66, 50.0, 23.15], [53.27, 80.0, 21.6]])
    start, goal = (85.83, 45.71), (12.62, 85.2)
    assert shortest_route(start, goal, wall, Bounds(0, 0, 100, 100)) is None
    # Without the area's edges the wall can be gone around.
    route = shortest_route(start, goal, wall)
    assert_valid_route(route, start, goal, wall)


def u_trap():
    """Return circles [m] forming a U open towards -x (the start side)."""
    bottom = [[x, 400.0, 30.0] for x in range(500, 701, 40)]
    top = [[x, 600.0, 30.0] for x in range(500, 701, 40)]
    back = [[700.0, y, 30.0] for y in range(440, 561, 40)]
    return np.array(bottom + top + back, dtype=float)


def test_u_shaped_trap_is_gone_around():
    circles = u_trap()
    start, goal = (300.0, 500.0), (1000.0, 500.0)
    route = shortest_route(start, goal, circles, Bounds(0, 0, 1200, 1000))
    assert_valid_route(route, start, goal, circles, Bounds(0, 0, 1200, 1000))
    # It goes round an arm of the U (above its top or below its bottom), not into it.
    assert route.points[:, 1].max() >= 630.0 - 1e-6 or route.points[:, 1].min() <= 370.0 + 1e-6
    approx = approx_shortest(start, goal, circles, Bounds(0, 0, 1200, 1000))
    assert approx * (1 - 2e-3) <= route.length_m <= approx + 1e-6


def test_u_trap_start_inside_the_pocket_backs_out():
    circles = u_trap()
    start, goal = (600.0, 500.0), (1000.0, 500.0)
    route = shortest_route(start, goal, circles)
    assert_valid_route(route, start, goal, circles)
    assert route.points[:, 0].min() < 500.0  # left the pocket through its mouth
    approx = approx_shortest(start, goal, circles)
    assert approx * (1 - 2e-3) <= route.length_m <= approx + 1e-6


def test_start_between_hard_and_inflated_radius_still_has_a_route():
    circles = np.array([[50.0, 0.0, 20.0], [120.0, 5.0, 15.0]])
    hard = np.array([15.0, 10.0])
    start = (50.0 - 17.0, 0.0)  # 17 m from the first centre: inside 20, outside 15
    goal = (120.0 + 12.0, 5.0)  # inside the second inflated circle, outside its hard radius
    route = shortest_route(start, goal, circles, hard_radii=hard)
    assert route is not None
    assert_valid_route(route, start, goal, np.column_stack((circles[:, :2], hard)))
    # The shrunk circles are just below the ends' distances: the route keeps that clearance.
    dense = np.array([route.point_at(s) for s in np.linspace(0, route.length_m, 500)])
    assert np.hypot(*(dense - circles[0, :2]).T).min() >= 17.0 * (1 - 1e-5)
    assert np.hypot(*(dense - circles[1, :2]).T).min() >= 12.0 * (1 - 1e-5)
    # Inside a hard radius: no route.
    assert shortest_route((50.0 - 14.0, 0.0), goal, circles, hard_radii=hard) is None
    assert shortest_route(start, (120.0, 14.0), circles, hard_radii=hard) is None


def test_graph_is_reusable_across_queries():
    rng = np.random.default_rng(3)
    circles = np.column_stack((rng.uniform(400, 1600, (12, 2)), np.full(12, 155.0)))
    bounds = Bounds(0, 0, 2000, 2000)
    graph = TangentGraph(circles, bounds)
    for start, goal in (((100, 100), (1900, 1900)), ((100, 1900), (1900, 100)),
                        ((1000, 50), (1000, 1950))):
        route = graph.shortest_route(start, goal)
        fresh = shortest_route(start, goal, circles, bounds)
        if fresh is None:
            assert route is None
            continue
        assert route.length_m == pytest.approx(fresh.length_m, rel=1e-12)
        assert_valid_route(route, start, goal, circles, bounds)


def test_point_at_walks_the_exact_curve():
    route = shortest_route((-50.0, 0.0), (50.0, 0.0), [[0.0, 0.0, 20.0]])
    np.testing.assert_allclose(route.point_at(0.0), (-50.0, 0.0))
    np.testing.assert_allclose(route.point_at(route.length_m), (50.0, 0.0))
    np.testing.assert_allclose(route.point_at(1e9), (50.0, 0.0))
    tangent = math.sqrt(50.0 ** 2 - 20.0 ** 2)
    # Any point on the arc is exactly on the circle, not on a chord.
    for s in np.linspace(tangent + 1e-3, route.length_m - tangent - 1e-3, 17):
        assert np.linalg.norm(route.point_at(s)) == pytest.approx(20.0, rel=1e-12)


def test_same_start_and_goal():
    route = shortest_route((5.0, 5.0), (5.0, 5.0), [[50.0, 50.0, 10.0]])
    assert route.length_m == 0.0
    np.testing.assert_allclose(route.point_at(0.0), (5.0, 5.0))


def test_invalid_circles_are_rejected():
    with pytest.raises(ValueError):
        TangentGraph([[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError):
        TangentGraph([[0.0, 0.0, 1.0]], hard_radii=[1.0, 2.0])


circle_st = st.tuples(st.floats(0, 100), st.floats(0, 100), st.floats(2, 25))
point_st = st.tuples(st.floats(0, 100), st.floats(0, 100))


@settings(max_examples=200, deadline=None)
@given(circles=st.lists(circle_st, min_size=0, max_size=6), start=point_st, goal=point_st,
       use_bounds=st.booleans(), margins=st.tuples(*[st.floats(0, 20)] * 4))
def test_random_instances_are_valid_and_near_shortest(circles, start, goal, use_bounds, margins):
    circles = np.array(circles, dtype=float).reshape(-1, 3)
    for cx, cy, r in circles:
        assume(math.dist((cx, cy), start) > r * (1 + 1e-6) + 1e-6)
        assume(math.dist((cx, cy), goal) > r * (1 + 1e-6) + 1e-6)
    bounds = None
    if use_bounds:
        bounds = Bounds(-margins[0], -margins[1], 100 + margins[2], 100 + margins[3])
    route = shortest_route(start, goal, circles, bounds)
    approx = approx_shortest(start, goal, circles, bounds, per_circle=48)
    if approx is not None:
        assert route is not None  # a safe path exists, so a route must be found
    if route is None:
        return
    assert_valid_route(route, start, goal, circles, bounds)
    if approx is not None:
        assert route.length_m <= approx + 1e-6 * max(1.0, approx)


@settings(max_examples=150, deadline=None)
@given(family=st.sampled_from(['cluster', 'wall', 'edge']), seed=st.integers(0, 2 ** 32 - 1),
       use_bounds=st.booleans())
def test_random_overlapping_clusters_walls_and_edges(family, seed, use_bounds):
    """Like the random test above, on threats that overlap or cross the area's edges."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    if family == 'cluster':
        circles = np.column_stack((rng.uniform(35, 65, (n, 2)), rng.uniform(8, 20, n)))
    elif family == 'wall':
        circles = np.column_stack((50 + rng.normal(0, 3, n), np.linspace(20, 80, n),
                                   rng.uniform(36 / n, 72 / n, n)))
    else:
        centres = rng.uniform(0, 100, (n, 2))
        centres[np.arange(n), rng.integers(0, 2, n)] = rng.choice([-5.0, 5.0, 95.0, 105.0], n)
        circles = np.column_stack((centres, rng.uniform(10, 30, n)))
        use_bounds = True
    start, goal = rng.uniform(0, 100, 2), rng.uniform(0, 100, 2)
    for end in (start, goal):
        assume(np.all(np.hypot(*(circles[:, :2] - end).T) > circles[:, 2] * (1 + 1e-6)))
    bounds = Bounds(0, 0, 100, 100) if use_bounds else None
    route = shortest_route(start, goal, circles, bounds)
    approx = approx_shortest(start, goal, circles, bounds, per_circle=48)
    if approx is not None:
        assert route is not None
        assert route.length_m <= approx + 1e-6 * max(1.0, approx)
    if route is not None:
        assert_valid_route(route, start, goal, circles, bounds)


def test_a_shared_graph_answers_every_query_as_a_new_graph_would_from_any_thread():
    """The replan's attempts share one graph per circle set; a query never writes it."""
    rng = np.random.default_rng(5)
    circles = np.column_stack([rng.uniform(200, 1800, (30, 2)), rng.uniform(30, 90, 30)])
    bounds = Bounds(0.0, 0.0, 2000.0, 2000.0)
    graph = shared_graph(circles, bounds)
    assert shared_graph(circles.copy(), bounds) is graph
    assert shared_graph(circles, None) is not graph
    pairs = [(rng.uniform(0, 2000, 2), rng.uniform(0, 2000, 2)) for _ in range(60)]

    def length(g, pair):
        route = g.shortest_route(*pair)
        return None if route is None else route.length_m

    fresh = [length(TangentGraph(circles, bounds), p) for p in pairs]
    with ThreadPoolExecutor(4) as pool:
        shared = list(pool.map(lambda p: length(graph, p), pairs * 4))
    assert shared == fresh * 4
    assert any(f is not None for f in fresh) and any(f is None for f in fresh)
