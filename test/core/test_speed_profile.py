"""
Unit tests of the speed profiles (formation_planner_ros.core.speed_profile).

Every timed path is sampled by the test every 0.005 s: speed and
acceleration (from the curve's own derivatives, and from finite differences
of its positions, so that the derivatives cannot lie) must keep the limits.
"""

import math

from formation_planner_ros.core.line_arc import line_arc_path, PathError
from formation_planner_ros.core.speed_profile import (
    fastest, kinks, Limits, max_speed_and_accel, ProfileError)
from formation_planner_ros.safety.dynamics import check_dynamics
from hypothesis import assume, given, settings, strategies as st
import numpy as np
import pytest

SETTINGS = settings(derandomize=True, deadline=None, max_examples=50, database=None)
LIMITS = Limits(25.0, 5.0)
NODES = np.array([[0.0, 0.0], [300.0, 0.0], [300.0, 300.0], [600.0, 450.0]])


def dense_motion(curve, dt=0.005):
    """Return ``(t, speed, accel, finite-difference speed)`` sampled every ``dt`` [s]."""
    t = np.append(np.arange(0.0, curve.arrival_s, dt), curve.arrival_s)
    xy = curve(t)
    speed = np.hypot(*curve.velocity(t).T)
    accel = np.hypot(*curve.acceleration(t).T)
    fd = np.hypot(*np.diff(xy, axis=0).T) / np.maximum(np.diff(t), 1e-12)
    return t, speed, accel, fd


def assert_within(curve, limits, start_speed):
    t, speed, accel, fd = dense_motion(curve)
    assert speed.max() <= limits.max_speed_mps + 1e-6
    assert accel.max() <= limits.max_accel_mps2 * (1.0 + 1e-6)
    assert speed[0] == pytest.approx(start_speed, abs=1e-9)
    assert speed[-1] == pytest.approx(limits.min_speed_mps, abs=1e-6)
    mid = 0.5 * (speed[:-1] + speed[1:])
    assert np.abs(fd - mid).max() < 0.02                    # derivatives match the motion
    v_max, a_max = max_speed_and_accel(curve)
    assert v_max >= speed.max() - 1e-9 and a_max >= accel.max() - 1e-6


@SETTINGS
@given(radius=st.floats(5.0, 150.0), heading=st.floats(-math.pi, math.pi),
       v0=st.floats(0.0, 24.0), arrival=st.floats(30.0, 200.0),
       top=st.floats(8.0, 40.0), accel=st.floats(1.0, 10.0))
def test_timed_paths_keep_speed_and_acceleration_limits(radius, heading, v0, arrival, top,
                                                        accel):
    limits = Limits(top, accel)
    assume(v0 <= top)
    start_radius = 1.02 * limits.turn_radius_m(v0)
    try:
        path = line_arc_path(NODES, [radius] * 4, heading if v0 > 0 else None, start_radius)
        plan = fastest(path, limits, v0)
    except (PathError, ProfileError):
        return
    curve = plan.timed([plan.cruise_cap(plan.cruise_for(arrival))])
    assert_within(curve, limits, v0)
    assert curve.arrival_s == pytest.approx(max(arrival, plan.fastest_s), rel=1e-3)
    if v0 > 0.5:     # the velocity starts along the heading
        v = curve.velocity(np.array([0.0]))[0]
        assert abs(math.remainder(math.atan2(v[1], v[0]) - heading, 2 * math.pi)) < 1e-9


def test_a_slow_down_window_slows_the_drone_there_and_keeps_the_limits():
    path = line_arc_path(NODES, [40.0] * 4)
    plan = fastest(path, LIMITS, 0.0)
    cruise = plan.cruise_cap(15.0)
    base = plan.timed([cruise])
    slowed = plan.timed([cruise, plan.window_cap(300.0, 500.0, 5.0)])
    assert slowed.arrival_s > base.arrival_s + 20.0
    assert_within(slowed, LIMITS, 0.0)
    p, v, _ = slowed.state_at(np.linspace(0.0, slowed.arrival_s, 4001))
    assert v[(p > 300.0) & (p < 500.0)].max() <= 5.0 + 1e-6


def test_a_drone_too_fast_for_its_first_turn_is_refused():
    path = line_arc_path(np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 300.0]]), [0.0, 5.0, 0.0])
    with pytest.raises(ProfileError, match='brake'):
        fastest(path, LIMITS, 20.0)
    assert fastest(path, LIMITS, 2.0).fastest_s > 0.0


def test_a_fixed_wing_never_flies_below_its_least_speed():
    limits = Limits(30.0, 5.0, min_speed_mps=12.0)
    path = line_arc_path(NODES, [60.0] * 4)
    with pytest.raises(ProfileError, match='least speed'):
        fastest(line_arc_path(NODES, [5.0] * 4), limits, 15.0)
    plan = fastest(path, limits, 15.0)
    curve = plan.timed([plan.cruise_cap(plan.cruise_for(1000.0))])   # wants to dawdle
    _, speed, accel, _ = dense_motion(curve)
    assert speed.min() >= 12.0 - 1e-6 and accel.max() <= 5.0 + 1e-6


def test_a_drone_at_rest_can_wait_before_it_starts():
    plan = fastest(line_arc_path(NODES, [40.0] * 4), LIMITS, 0.0)
    curve = plan.timed([plan.cruise_cap(15.0)], delay_s=3.0)
    np.testing.assert_allclose(curve(np.array([0.0, 2.9])), [NODES[0], NODES[0]], atol=1e-12)
    assert np.hypot(*curve(np.array([4.0]))[0]) > 0.1
    with pytest.raises(ValueError):
        fastest(line_arc_path(NODES, [40.0] * 4), LIMITS, 5.0).timed([], delay_s=1.0)


def test_a_reversal_is_flown_to_a_stop_and_back_not_at_speed():
    """Back along the segment it came: no arc between them, so the drone stops to turn."""
    nodes = np.array([[0.0, 0.0], [100.0, 0.0], [40.0, 0.0], [40.0, 100.0]])
    path = line_arc_path(nodes, [0.0, 20.0, 20.0, 0.0])
    at = kinks(path)
    assert len(at) == 1
    assert np.degrees(abs(path.heading0[1] - path.heading0[0])) == pytest.approx(180.0)
    plan = fastest(path, LIMITS)
    curve = plan.timed()
    p, v, _ = curve.state_at(curve.breakpoints_t)
    assert v[np.flatnonzero(p == at[0])].tolist() == [0.0]
    assert check_dynamics('a', curve, LIMITS.max_speed_mps, LIMITS.max_accel_mps2) == []
    # a corner with room for its arc is no kink
    assert len(kinks(line_arc_path(np.array([[0.0, 0.0], [100.0, 0.0], [50.0, 30.0]]),
                                   [0.0, 20.0, 0.0]))) == 0


def test_a_short_path_from_rest_to_rest_takes_its_time_not_forever():
    """1 m, one grid interval at rest at both ends: split, it is flown in 2 sqrt(d / a)."""
    plan = fastest(line_arc_path(np.array([[0.0, 0.0], [0.0, 1.0]]), [0.0, 0.0]), LIMITS)
    assert plan.fastest_s == pytest.approx(2.0 * math.sqrt(1.0 / LIMITS.max_accel_mps2))
