"""
Unit tests of the cubic trajectories (formation_planner_ros.core.trajectory).

The direct clamped cubic is compared with scipy's CubicSpline; the fitted
curves are checked at their knots, ends and start velocity; the repaired
curves are sampled by the test every 0.01 s against the strike zones, which
is ten times finer than the planner's own check.
"""

import math

from formation_planner_ros.core.model import Bounds
from formation_planner_ros.core.trajectory import (
    clamped_cubic, fit_trajectory, hold_trajectory, initial_rounding, initial_splits,
    knot_times, retime, smooth_path)
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

SETTINGS = settings(derandomize=True, deadline=None, max_examples=40, database=None)
DENSE_DT = 0.01     # the test's own sampling step [s]
NO_CIRCLES = np.zeros((0, 3))


def dense(traj, dt=DENSE_DT):
    """Return ``(t, xy)`` of ``traj`` sampled every ``dt`` [s] up to and at arrival."""
    t = np.append(np.arange(0.0, traj.arrival_s, dt), traj.arrival_s)
    return t, traj(t)


def min_clearance(xy, circles):
    """Return the smallest distance [m] of the points to the circles' boundaries."""
    d = np.hypot(xy[:, None, 0] - circles[None, :, 0], xy[:, None, 1] - circles[None, :, 1])
    return float((d - circles[None, :, 2]).min())


def corner_case(turn_deg, radius, gap, leg_in=400.0, leg_out=400.0, inner=True):
    """
    Return ``(waypoints, circle)``: a corner at (500, 500) and a circle next to it.

    The path turns by ``turn_deg`` at the corner. With ``inner`` the circle
    sits in the wedge the path wraps around (a curve that cuts the corner
    hits it), otherwise beyond the corner on the outer bisector (a curve that
    overshoots hits it); either way the polyline keeps ``gap`` [m] from it.
    """
    c = np.array([500.0, 500.0])
    u_in = np.array([1.0, 0.0])
    ang = math.radians(turn_deg)
    u_out = np.array([math.cos(ang), math.sin(ang)])
    a, b = c - leg_in * u_in, c + leg_out * u_out
    if inner:
        bisector = u_out - u_in
        distance = (radius + gap) / math.sin(0.5 * math.radians(180.0 - turn_deg))
    else:
        bisector = u_in - u_out
        distance = radius + gap
    center = c + distance * bisector / np.hypot(*bisector)
    return np.array([a, c, b]), np.array([[center[0], center[1], radius]])


def polyline_clearance(waypoints, circles):
    """Return the clearance [m] of a polyline to the circles, from dense samples."""
    s = np.linspace(0.0, 1.0, 20001)[:, None]
    pts = np.vstack([p + s * (q - p) for p, q in zip(waypoints[:-1], waypoints[1:])])
    return min_clearance(pts, circles)


# --- clamped_cubic ------------------------------------------------------------

@SETTINGS
@given(data=st.data(), n=st.integers(2, 12))
def test_clamped_cubic_equals_scipy(data, n):
    """The direct construction is scipy's clamped CubicSpline to 1e-9."""
    steps = data.draw(st.lists(st.floats(0.01, 10.0), min_size=n - 1, max_size=n - 1))
    t = np.concatenate([[0.0], np.cumsum(steps)]) + data.draw(st.floats(-5.0, 5.0))
    val = st.floats(-1000.0, 1000.0, allow_nan=False)
    y = np.array(data.draw(st.lists(st.tuples(val, val), min_size=n, max_size=n)))
    v0 = np.array(data.draw(st.tuples(val, val)))
    v1 = np.array(data.draw(st.tuples(val, val)))
    got = clamped_cubic(t, y, v0, v1)
    ref = CubicSpline(t, y, bc_type=((1, v0), (1, v1)))
    tt = np.linspace(t[0], t[-1], 1001)
    for nu in (0, 1, 2, 3):                      # values and derivatives, relative 1e-9
        want = ref(tt, nu)
        np.testing.assert_allclose(got(tt, nu), want, rtol=0.0,
                                   atol=1e-9 * (1.0 + np.abs(want).max()))
    np.testing.assert_allclose(got(t), y, rtol=0.0, atol=1e-9 * (1.0 + np.abs(y).max()))
    ends = np.array([v0, v1])
    np.testing.assert_allclose(got(t[[0, -1]], 1), ends, rtol=0.0,
                               atol=1e-9 * (1.0 + np.abs(ends).max()))


# --- knot_times ---------------------------------------------------------------

@SETTINGS
@given(steps=st.lists(st.floats(0.01, 500.0), min_size=1, max_size=20),
       horizon=st.floats(1.0, 1000.0), lam=st.floats(-0.95, 0.95))
def test_knot_times_monotone_within_the_speed_ratio(steps, horizon, lam):
    """Knot times start at 0, end at T, increase; the speed stays within the ratio bounds."""
    s = np.concatenate([[0.0], np.cumsum(steps)])
    t = knot_times(s, horizon, lam)
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(horizon, rel=1e-12)
    assert np.all(np.diff(t) > 0.0)
    speed = np.diff(s) / np.diff(t) / (s[-1] / horizon)     # relative to nominal
    assert np.all(speed >= 1.0 / (1.0 + abs(lam)) - 1e-9)
    assert np.all(speed <= 1.0 / (1.0 - abs(lam)) + 1e-9)


def test_knot_times_constant_speed_without_warp():
    """No warp (lam = 0) is time proportional to arc length."""
    s = np.array([0.0, 10.0, 30.0, 100.0])
    np.testing.assert_allclose(knot_times(s, 50.0, 0.0), [0.0, 5.0, 15.0, 50.0])


# --- fit_trajectory -----------------------------------------------------------

@SETTINGS
@given(legs=st.lists(st.tuples(st.floats(20.0, 600.0), st.floats(-math.pi, math.pi)),
                     min_size=1, max_size=6),
       horizon=st.floats(20.0, 300.0), lam=st.floats(-0.5, 0.5),
       heading_off=st.one_of(st.none(), st.floats(-1.0, 1.0)))
def test_fit_trajectory_interpolates_the_knots(legs, horizon, lam, heading_off):
    """Every knot (and node) is hit at its time; start at 0, goal at T; start along heading."""
    pts = [np.array([100.0, 200.0])]
    for length, direction in legs:
        pts.append(pts[-1] + length * np.array([math.cos(direction), math.sin(direction)]))
    waypoints = np.array(pts)
    first = waypoints[1] - waypoints[0]
    heading = None if heading_off is None else math.atan2(first[1], first[0]) + heading_off
    traj = fit_trajectory(waypoints, horizon, heading, initial_rounding(waypoints),
                          initial_splits(waypoints), lam)
    assert traj.knots_t[0] == 0.0
    assert traj.arrival_s == pytest.approx(horizon, rel=1e-12)
    assert np.all(np.diff(traj.knots_t) > 0.0)
    np.testing.assert_allclose(traj(traj.knots_t), traj.knots_xy, atol=1e-6)
    np.testing.assert_allclose(traj(0.0), waypoints[0], atol=1e-9)
    np.testing.assert_allclose(traj(horizon), waypoints[-1], atol=1e-6)
    for node in waypoints:                           # every node is one of the knots
        assert np.min(np.hypot(*(traj.knots_xy - node).T)) < 1e-9
    length = float(np.hypot(*np.diff(waypoints, axis=0).T).sum())
    v0 = traj.velocity(0.0)
    want = first / np.hypot(*first) if heading is None else np.array(
        [math.cos(heading), math.sin(heading)])
    np.testing.assert_allclose(v0, want * length / (horizon * (1.0 + lam)), rtol=1e-9,
                               atol=1e-9)
    last = waypoints[-1] - waypoints[-2]
    np.testing.assert_allclose(traj.velocity(horizon),
                               last / np.hypot(*last) * length / (horizon * (1.0 - lam)),
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize('lam', [0.0, 0.4, -0.4])
def test_retime_keeps_the_knots_and_changes_the_times(lam):
    """Re-timing moves no knot, keeps t = 0 and T, and equals a fresh fit with that warp."""
    waypoints = np.array([[0.0, 0.0], [400.0, 0.0], [400.0, 300.0], [900.0, 500.0]])
    rho, splits = initial_rounding(waypoints), initial_splits(waypoints)
    base = fit_trajectory(waypoints, 150.0, 0.2, rho, splits)
    warped = retime(base, 150.0, 0.2, lam)
    np.testing.assert_array_equal(warped.knots_xy, base.knots_xy)
    assert warped.knots_t[0] == 0.0 and warped.arrival_s == pytest.approx(150.0)
    fresh = fit_trajectory(waypoints, 150.0, 0.2, rho, splits, lam)
    np.testing.assert_allclose(warped.knots_t, fresh.knots_t, atol=1e-9)
    t = np.linspace(0.0, 150.0, 301)
    np.testing.assert_allclose(warped(t), fresh(t), atol=1e-6)
    if lam > 0.0:       # slower first: every inner knot is passed later
        assert np.all(warped.knots_t[1:-1] > base.knots_t[1:-1])


def test_hold_trajectory_stays_put():
    """A drone at its goal holds it for the whole horizon."""
    p = np.array([3.0, 4.0])
    traj = hold_trajectory(p, p, 100.0)
    _, xy = dense(traj, 0.5)
    np.testing.assert_allclose(xy, np.broadcast_to(p, xy.shape), atol=1e-12)


# --- smooth_path --------------------------------------------------------------

def assert_safe_or_reason(res, waypoints, circles, horizon, bounds=None, clearance=0.0):
    """Check a result is a safe trajectory (dense check) or None with a reason."""
    if res.trajectory is None:
        assert res.reason
        return False
    traj = res.trajectory
    _, xy = dense(traj)
    if len(circles):
        assert min_clearance(xy, circles) >= clearance
    np.testing.assert_allclose(traj(0.0), waypoints[0], atol=1e-9)
    np.testing.assert_allclose(traj(traj.arrival_s), waypoints[-1], atol=1e-6)
    assert traj.arrival_s == pytest.approx(horizon)
    if bounds is not None:
        assert np.all(xy[:, 0] >= bounds.x_min) and np.all(xy[:, 0] <= bounds.x_max)
        assert np.all(xy[:, 1] >= bounds.y_min) and np.all(xy[:, 1] <= bounds.y_max)
    return True


def test_plain_cubic_through_the_corner_hits_the_circle():
    """The premise: a cubic through just the nodes overshoots into a circle beyond the corner."""
    waypoints, circle = corner_case(150.0, 60.0, 3.0, leg_out=100.0, inner=False)
    assert polyline_clearance(waypoints, circle) == pytest.approx(3.0, abs=1e-3)
    traj = fit_trajectory(waypoints, 150.0, None, np.zeros(3), np.ones(2, dtype=int))
    _, xy = dense(traj)
    assert min_clearance(xy, circle) < 0.0
    res = smooth_path(waypoints, 150.0, None, circle, None, None, 0.1)
    assert assert_safe_or_reason(res, waypoints, circle, 150.0)


@pytest.mark.parametrize('min_clearance_m', [0.0, 1.0])
def test_sharp_corner_next_to_a_circle_is_repaired(min_clearance_m):
    """The repaired curve keeps the clearance on a 0.01 s sampling; the repair was needed."""
    waypoints, circle = corner_case(90.0, 60.0, 3.0, leg_out=100.0, inner=True)
    assert polyline_clearance(waypoints, circle) == pytest.approx(3.0, abs=1e-3)
    first = fit_trajectory(waypoints, 150.0, None, initial_rounding(waypoints),
                           initial_splits(waypoints))
    assert min_clearance(dense(first)[1], circle) < 0.0      # the first fit cuts in
    res = smooth_path(waypoints, 150.0, None, circle, None, None, 0.1,
                      min_clearance_m=min_clearance_m)
    assert res.trajectory is not None, res.reason
    assert res.repairs > 0
    assert assert_safe_or_reason(res, waypoints, circle, 150.0, clearance=min_clearance_m)


@SETTINGS
@given(turn=st.floats(60.0, 165.0), radius=st.floats(10.0, 80.0), gap=st.floats(0.5, 15.0),
       leg_in=st.floats(60.0, 400.0), leg_out=st.floats(60.0, 400.0),
       inner=st.booleans(), horizon=st.floats(60.0, 200.0),
       lam=st.sampled_from([0.0, 0.3, -0.3]), heading=st.sampled_from([None, 0.0, 0.3, -0.3]))
def test_smooth_path_never_returns_an_unsafe_curve(turn, radius, gap, leg_in, leg_out, inner,
                                                   horizon, lam, heading):
    """Random sharp corners by a circle: safe at every 0.01 s sample, or None with a reason."""
    waypoints, circle = corner_case(turn, radius, gap, leg_in, leg_out, inner)
    bounds = Bounds(0.0, 0.0, 1200.0, 1200.0)
    res = smooth_path(waypoints, horizon, heading, circle, bounds, None, 0.1, lam)
    assert_safe_or_reason(res, waypoints, circle, horizon, bounds)


def test_smooth_path_inside_tight_bounds():
    """A corner near the area edge: the repaired curve stays inside the bounds."""
    waypoints = np.array([[10.0, 10.0], [990.0, 10.0], [990.0, 990.0]])
    bounds = Bounds(0.0, 0.0, 1000.0, 1000.0)
    res = smooth_path(waypoints, 150.0, None, NO_CIRCLES, bounds, None, 0.1)
    assert assert_safe_or_reason(res, waypoints, NO_CIRCLES, 150.0, bounds)


def test_path_longer_than_l_max_fails_with_reason():
    """A polyline longer than L_max: no trajectory, and the reason names L_max."""
    waypoints = np.array([[0.0, 0.0], [600.0, 0.0], [600.0, 600.0]])
    res = smooth_path(waypoints, 150.0, None, NO_CIRCLES, None, 1000.0, 0.1)
    assert res.trajectory is None
    assert 'L_max' in res.reason
    ok = smooth_path(waypoints, 150.0, None, NO_CIRCLES, None, 1300.0, 0.1)
    assert ok.trajectory is not None
    _, xy = dense(ok.trajectory)
    assert float(np.hypot(*np.diff(xy, axis=0).T).sum()) <= 1300.0


def test_l_max_holds_for_the_flown_curve_not_only_its_samples():
    """A trajectory returned under L_max is no longer than L_max when measured finely."""
    waypoints = np.array([[0.0, 0.0], [400.0, 0.0], [400.0, 300.0], [0.0, 300.0], [0.0, 600.0]])
    free = smooth_path(waypoints, 60.0, None, NO_CIRCLES, None, None, 0.1)
    _, xy = dense(free.trajectory, 1e-4)
    flown = float(np.hypot(*np.diff(xy, axis=0).T).sum())
    chords = float(np.hypot(*np.diff(free.trajectory.sample(0.1)[1], axis=0).T).sum())
    assert flown > chords + 0.01                    # the 0.1 s chords miss ~0.03 m
    assert free.check.length_m >= flown - 1e-6      # the check does not
    l_max = 0.5 * (flown + chords)
    res = smooth_path(waypoints, 60.0, None, NO_CIRCLES, None, l_max, 0.1)
    if res.trajectory is not None:
        _, xy = dense(res.trajectory, 1e-4)
        assert float(np.hypot(*np.diff(xy, axis=0).T).sum()) <= l_max
    else:
        assert 'L_max' in res.reason


def test_smooth_path_of_a_single_point_holds():
    """Start equal to goal: the drone holds its position."""
    p = np.array([[5.0, 5.0], [5.0, 5.0]])
    res = smooth_path(p, 100.0, None, NO_CIRCLES, None, None, 0.1)
    assert res.trajectory is not None
    _, xy = dense(res.trajectory, 0.5)
    np.testing.assert_allclose(xy, np.broadcast_to(p[0], xy.shape), atol=1e-12)
