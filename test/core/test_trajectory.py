"""
Unit tests of the flyable paths (formation_planner_ros.core.line_arc, .trajectory).

The line-arc path is checked against its own dense samples (continuity of
position and heading, length, exact clearance and extent); the repaired
paths are sampled by the test every 0.05 m against the strike zones, far
finer than any check of the planner, which computes clearances in closed
form.
"""

import math

from formation_planner_ros.core.line_arc import line_arc_path, PathError
from formation_planner_ros.core.model import Bounds
from formation_planner_ros.core.self_check import check_path, exit_parameter
from formation_planner_ros.core.trajectory import build_path
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

SETTINGS = settings(derandomize=True, deadline=None, max_examples=60, database=None)
NO_CIRCLES = np.zeros((0, 3))


def dense(path, step=0.05):
    """Return ``(p, xy)`` of ``path`` every ``step`` [m] and at its end."""
    p = np.append(np.arange(0.0, path.total_length, step), path.total_length)
    return p, path(p)


def min_clearance(xy, circles):
    """Return the smallest distance [m] of the points to the circles' boundaries."""
    d = np.hypot(xy[:, None, 0] - circles[None, :, 0], xy[:, None, 1] - circles[None, :, 1])
    return float((d - circles[None, :, 2]).min())


def corner_case(turn_deg, radius, gap, leg_in=400.0, leg_out=400.0):
    """Return ``(waypoints, circle)``: a corner at (500, 500) around a circle ``gap`` off."""
    c = np.array([500.0, 500.0])
    u_in = np.array([1.0, 0.0])
    ang = math.radians(turn_deg)
    u_out = np.array([math.cos(ang), math.sin(ang)])
    a, b = c - leg_in * u_in, c + leg_out * u_out
    bisector = u_out - u_in
    distance = (radius + gap) / math.sin(0.5 * math.radians(180.0 - turn_deg))
    center = c + distance * bisector / np.hypot(*bisector)
    return np.array([a, c, b]), np.array([[center[0], center[1], radius]])


@st.composite
def polylines(draw):
    """Draw a polyline of 2..6 nodes with segments of 20..500 m."""
    n = draw(st.integers(2, 6))
    pts = [np.array([draw(st.floats(0.0, 100.0)), draw(st.floats(0.0, 100.0))])]
    heading = draw(st.floats(-math.pi, math.pi))
    for _ in range(n - 1):
        heading += draw(st.floats(-2.5, 2.5))
        length = draw(st.floats(20.0, 500.0))
        pts.append(pts[-1] + length * np.array([math.cos(heading), math.sin(heading)]))
    return np.array(pts)


@SETTINGS
@given(nodes=polylines(), radius=st.floats(1.0, 150.0),
       start=st.none() | st.tuples(st.floats(-math.pi, math.pi), st.floats(1.0, 80.0)))
def test_a_line_arc_path_is_continuous_exact_and_ends_at_the_nodes(nodes, radius, start):
    heading, start_radius = start if start else (None, 0.0)
    try:
        path = line_arc_path(nodes, [radius] * len(nodes), heading, start_radius)
    except PathError as err:
        assert 'turning circle' in str(err)
        return
    radii = path.arc_radii()
    p, xy = dense(path, min(0.05, 0.1 * float(radii.min(initial=0.5))))
    np.testing.assert_allclose(xy[0], nodes[0], atol=1e-9)
    np.testing.assert_allclose(xy[-1], nodes[-1], atol=1e-6)
    step = np.hypot(*np.diff(xy, axis=0).T)
    assert step.max() <= 0.05 + 1e-9                       # no jump anywhere
    assert float(step.sum()) == pytest.approx(path.total_length, rel=1e-5, abs=1e-3)
    # the heading is continuous where pieces meet (G1) and is the direction of motion
    joints = path.p0[1:]
    before = path.heading(joints - 1e-9)
    assert np.abs(np.angle(np.exp(1j * (path.heading0[1:] - before)))).max(initial=0.0) < 1e-6
    h = path.heading(p)
    moving = step > 1e-3
    motion = np.arctan2(*np.diff(xy, axis=0).T[::-1])
    assert np.abs(np.angle(np.exp(1j * (motion - h[:-1]))))[moving].max(initial=0.0) < 0.06
    if heading is not None:
        assert abs(math.remainder(h[0] - heading, 2 * math.pi)) < 1e-9
    # every arc is at least MIN_RADIUS where its segments leave room for it (all of the
    # room where they leave less: a U-turn after a short segment), never a kink
    assert np.all(radii > 0.0)


@SETTINGS
@given(nodes=polylines(), radius=st.floats(1.0, 150.0), cx=st.floats(-200.0, 800.0),
       cy=st.floats(-200.0, 800.0), r=st.floats(5.0, 200.0))
def test_closed_form_clearance_and_extent_match_dense_samples(nodes, radius, cx, cy, r):
    path = line_arc_path(nodes, [radius] * len(nodes))
    circle = np.array([[cx, cy, r]])
    _, xy = dense(path, 0.02)
    assert path.clearance(circle) == pytest.approx(min_clearance(xy, circle), abs=2e-3)
    x0, y0, x1, y1 = path.extent()
    assert (x0, y0) == pytest.approx(tuple(xy.min(axis=0)), abs=2e-3)
    assert (x1, y1) == pytest.approx(tuple(xy.max(axis=0)), abs=2e-3)


def test_a_node_inside_the_turning_circle_is_reached_by_turning_the_other_way():
    nodes = np.array([[0.0, 0.0], [0.0, 30.0], [500.0, 500.0]])
    path = line_arc_path(nodes, [0.0, 20.0, 0.0], start_heading=0.0, start_radius=100.0)
    assert path.curvature[0] < 0.0                       # the long way round, to the right
    assert path.length[0] > 100.0 * math.pi


def test_a_corner_arc_that_cuts_into_a_circle_is_repaired():
    waypoints, circle = corner_case(90.0, 60.0, 3.0, leg_out=300.0)
    wide = line_arc_path(waypoints, [0.0, 120.0, 0.0])
    assert wide.clearance(circle) < 0.0                     # a wide arc cuts in
    res = build_path(waypoints, None, 0.0, 120.0, circle, None, None, 1.0)
    assert res.path is not None, res.reason
    assert res.repairs > 0
    assert min_clearance(dense(res.path)[1], circle) >= 1.0 - 1e-6


@SETTINGS
@given(turn=st.floats(20.0, 170.0), radius=st.floats(10.0, 80.0), gap=st.floats(0.5, 15.0),
       leg_in=st.floats(30.0, 400.0), leg_out=st.floats(30.0, 400.0),
       wished=st.floats(5.0, 150.0), heading=st.sampled_from([None, 0.0, 0.3, -0.3]),
       start_radius=st.floats(5.0, 60.0))
def test_build_path_never_returns_an_unsafe_path(turn, radius, gap, leg_in, leg_out, wished,
                                                 heading, start_radius):
    waypoints, circle = corner_case(turn, radius, gap, leg_in, leg_out)
    bounds = Bounds(-500.0, -500.0, 1500.0, 1500.0)
    res = build_path(waypoints, heading, start_radius if heading is not None else 0.0, wished,
                     circle, bounds, None, 0.5)
    if res.path is None:
        assert res.reason
        return
    _, xy = dense(res.path)
    assert min_clearance(xy, circle) >= 0.5 - 1e-6
    assert np.all(xy >= -500.0) and np.all(xy <= 1500.0)
    np.testing.assert_allclose(xy[-1], waypoints[-1], atol=1e-6)


def test_a_path_inside_tight_bounds_stays_inside():
    waypoints = np.array([[10.0, 10.0], [990.0, 10.0], [990.0, 990.0]])
    bounds = Bounds(0.0, 0.0, 1000.0, 1000.0)
    res = build_path(waypoints, math.pi, 40.0, 60.0, NO_CIRCLES, bounds, None)
    # turning from west onto the eastward edge at radius 40 m would leave the area
    assert res.path is None and 'bounds' in res.reason
    res = build_path(waypoints, None, 0.0, 60.0, NO_CIRCLES, bounds, None)
    assert res.path is not None
    _, xy = dense(res.path)
    assert np.all(xy >= 0.0) and np.all(xy <= 1000.0)


def test_a_path_longer_than_l_max_fails_with_the_reason():
    waypoints = np.array([[0.0, 0.0], [600.0, 0.0], [600.0, 600.0]])
    res = build_path(waypoints, None, 0.0, 50.0, NO_CIRCLES, None, 1000.0)
    assert res.path is None and 'L_max' in res.reason
    ok = build_path(waypoints, None, 0.0, 50.0, NO_CIRCLES, None, 1200.0)
    assert ok.path is not None
    assert float(np.hypot(*np.diff(dense(ok.path)[1], axis=0).T).sum()) <= 1200.0


def test_a_single_point_is_a_path_of_length_zero():
    res = build_path(np.array([[5.0, 5.0], [5.0, 5.0]]), None, 0.0, 50.0, NO_CIRCLES, None,
                     None)
    assert res.path is not None and res.path.total_length == 0.0
    np.testing.assert_allclose(res.path(np.array([0.0])), [[5.0, 5.0]])


def test_a_way_out_may_cross_a_second_zone_after_the_first_but_never_come_back():
    """Each zone of ``escape_from`` is left out of the check until the path has crossed it."""
    zones = np.array([[0.0, 0.0, 50.0], [150.0, 0.0, 40.0]])   # starts in the first
    nodes = np.array([(0.0, 0.0), (300.0, 0.0), (300.0, 30.0), (120.0, 30.0)])
    straight = line_arc_path(nodes[:2], [0.0, 0.0])
    assert check_path(straight, zones, None, None, 0.5, (0, 1)).ok
    assert not check_path(straight, zones, None, None, 0.5, (0,)).ok
    back = line_arc_path(nodes, [0.0, 5.0, 5.0, 0.0])              # into the second again
    check = check_path(back, zones, None, None, 0.5, (0, 1))
    assert not check.ok and 'at 331 m along' in check.problems[0]


def test_a_path_curving_inside_a_zone_leaves_it_where_it_leaves_it():
    """The exit lies 270 m along a path that starts 90 m from the centre of a 100 m zone."""
    nodes = np.array([(0.0, -90.0), (60.0, -60.0), (80.0, 0.0), (60.0, 60.0), (0.0, 90.0),
                      (0.0, 200.0)])
    path = line_arc_path(nodes, [0.0, 5.0, 5.0, 5.0, 5.0, 0.0])
    zone = np.array([[0.0, 0.0, 100.0]])
    p = np.arange(0.0, path.total_length, 0.01)
    outside = (np.hypot(*path(p).T) >= 100.5) & (p > 100.0)
    assert exit_parameter(path, zone, 0.5) == pytest.approx(p[np.argmax(outside)], abs=0.5)
    assert check_path(path, zone, None, None, 0.5, (0,)).ok
